//! The ready wind scenarios (the paper's "few ready keyframed wind scenarios", section 5): for
//! Blender, keyframes of a wind force field's strength, turbulence and direction; for glTF, the
//! amplitude and period of a looping sway; for both, how far the whole plant leans about its
//! anchor (its living base). One table, so both outputs blow the same way.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// A ready wind scenario.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Wind {
    /// Barely a breath: the tips stir.
    Calm,
    /// A steady breeze that swells and eases.
    #[default]
    Breeze,
    /// A light wind broken by three strong gusts from shifting directions.
    Gusty,
    /// Strong, turbulent wind that swings from side to side.
    Storm,
}

/// One keyframe of a scenario, at `frame` (frames at [`FPS`], from 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WindKey {
    pub frame: u32,
    /// The force field's strength (Blender's `field.strength`), tuned to the scene's soft
    /// bodies: a breeze moves a 0.5 m plant's tips a few centimetres.
    pub strength: f64,
    /// Turbulence (Blender's `field.noise`).
    pub noise: f64,
    /// Where the wind blows, degrees from +X (left to right across the painting) towards +Y
    /// (away from the viewer).
    pub direction_deg: f64,
}

/// The sway that stands in for the wind where there is no simulation (glTF).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sway {
    /// Peak swing of the freest element, radians.
    pub amplitude: f64,
    /// Mean lean of the freest element with the wind, radians.
    pub lean: f64,
    /// Seconds of the main swing.
    pub period: f64,
}

/// Frames per second of every exported animation.
pub const FPS: u32 = 24;

/// How far the whole plant leans about its anchor per unit of wind strength, radians: a breeze
/// (strength 0.3) leans it about a degree, a storm three.
const BASE_GAIN: f64 = 0.06;
/// Seconds of the base's own slow swing.
const BASE_PERIOD: f64 = 3.3;

impl Wind {
    /// Every scenario, calmest first.
    pub const ALL: [Wind; 4] = [Wind::Calm, Wind::Breeze, Wind::Gusty, Wind::Storm];

    /// The scenario's name, as the command line and layouts spell it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Calm => "calm",
            Self::Breeze => "breeze",
            Self::Gusty => "gusty",
            Self::Storm => "storm",
        }
    }

    /// How long the scenario lasts, in frames: the scene's frame range is `1..=frames()`.
    #[must_use]
    pub fn frames(self) -> u32 {
        10 * FPS
    }

    /// The scenario's keyframes, in frame order, the first at frame 1 and the last at
    /// [`Wind::frames`]. Every scenario has risen to a real wind by frame 24, so a second's
    /// simulation already shows it.
    #[must_use]
    pub fn keys(self) -> Vec<WindKey> {
        // (frame, strength, noise, direction)
        let table: &[(u32, f64, f64, f64)] = match self {
            Self::Calm => &[
                (1, 0.0, 0.005, 0.0),
                (24, 0.04, 0.01, 0.0),
                (96, 0.06, 0.015, 5.0),
                (168, 0.03, 0.01, 0.0),
                (240, 0.05, 0.015, -5.0),
            ],
            Self::Breeze => &[
                (1, 0.0, 0.03, 10.0),
                (20, 0.2, 0.05, 10.0),
                (80, 0.3, 0.06, 0.0),
                (140, 0.18, 0.04, -10.0),
                (200, 0.32, 0.06, 0.0),
                (240, 0.24, 0.05, 10.0),
            ],
            Self::Gusty => &[
                (1, 0.0, 0.08, 0.0),
                (20, 0.15, 0.08, 0.0),
                (35, 0.15, 0.08, 10.0),
                (45, 0.5, 0.15, 25.0),
                (60, 0.15, 0.08, 10.0),
                (100, 0.15, 0.08, -10.0),
                (112, 0.6, 0.15, -25.0),
                (128, 0.15, 0.08, -10.0),
                (170, 0.15, 0.08, 0.0),
                (182, 0.45, 0.15, 20.0),
                (198, 0.15, 0.08, 0.0),
                (240, 0.15, 0.08, 0.0),
            ],
            Self::Storm => &[
                (1, 0.0, 0.2, -20.0),
                (15, 0.5, 0.25, -20.0),
                (40, 0.75, 0.3, 10.0),
                (70, 0.6, 0.25, 30.0),
                (100, 0.85, 0.3, -10.0),
                (130, 0.65, 0.25, -30.0),
                (160, 0.9, 0.3, 0.0),
                (200, 0.7, 0.25, 25.0),
                (240, 0.8, 0.3, -15.0),
            ],
        };
        table
            .iter()
            .map(|&(frame, strength, noise, direction_deg)| WindKey {
                frame,
                strength,
                noise,
                direction_deg,
            })
            .collect()
    }

    /// The field's strength at `frame` (keys interpolated linearly, held past the last).
    #[must_use]
    pub fn strength_at(self, frame: f64) -> f64 {
        let keys = self.keys();
        let Some(i) = keys.iter().position(|k| f64::from(k.frame) >= frame) else {
            return keys.last().map_or(0.0, |k| k.strength);
        };
        if i == 0 {
            return keys[0].strength;
        }
        let (a, b) = (keys[i - 1], keys[i]);
        let t = (frame - f64::from(a.frame)) / f64::from(b.frame - a.frame);
        a.strength + t * (b.strength - a.strength)
    }

    /// The plant's lean about its anchor at `frame`, radians, positive with the wind (the top
    /// towards +x): a lean that follows the wind's strength and a slow swing about it.
    #[must_use]
    pub fn base_angle(self, frame: f64) -> f64 {
        let swing = (std::f64::consts::TAU * frame / (BASE_PERIOD * f64::from(FPS))).sin();
        BASE_GAIN * self.strength_at(frame) * (0.6 + 0.4 * swing)
    }

    /// The base's lean `t` seconds into a sway that loops every `loop_s` seconds (glTF): the
    /// scenario's mean strength, with the same slow swing about it.
    #[must_use]
    pub fn base_loop(self, t: f64, loop_s: f64) -> f64 {
        let mean = (1..=self.frames())
            .map(|f| self.strength_at(f64::from(f)))
            .sum::<f64>()
            / f64::from(self.frames());
        let cycles = (loop_s / BASE_PERIOD).round().max(1.0);
        let swing = (std::f64::consts::TAU * cycles * t / loop_s).sin();
        BASE_GAIN * mean * (0.6 + 0.4 * swing)
    }

    /// The base's lean keyed every other frame over the scenario: `(frame, radians)`.
    #[must_use]
    pub fn base_keys(self) -> Vec<(u32, f64)> {
        (1..=self.frames())
            .step_by(2)
            .chain(std::iter::once(self.frames()))
            .map(|f| (f, self.base_angle(f64::from(f))))
            .collect()
    }

    /// The glTF sway standing in for this wind.
    #[must_use]
    pub fn sway(self) -> Sway {
        let (amplitude_deg, lean_deg, period) = match self {
            Self::Calm => (0.8, 0.3, 4.0),
            Self::Breeze => (3.0, 2.0, 3.0),
            Self::Gusty => (6.0, 3.0, 2.4),
            Self::Storm => (11.0, 7.0, 1.6),
        };
        Sway {
            amplitude: f64::to_radians(amplitude_deg),
            lean: f64::to_radians(lean_deg),
            period,
        }
    }
}

impl fmt::Display for Wind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A wind name that is none of the scenarios.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown wind `{0}`: choose calm, breeze, gusty or storm")]
pub struct UnknownWind(pub String);

impl FromStr for Wind {
    type Err = UnknownWind;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|w| w.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownWind(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scenario_spans_its_frame_range_in_order() {
        for w in Wind::ALL {
            let keys = w.keys();
            assert_eq!(keys[0].frame, 1, "{w}");
            assert_eq!(keys.last().unwrap().frame, w.frames(), "{w}");
            assert!(keys.windows(2).all(|k| k[0].frame < k[1].frame), "{w}");
        }
    }

    #[test]
    fn stronger_scenarios_blow_harder_and_sway_more() {
        let peak = |w: Wind| w.keys().iter().map(|k| k.strength).fold(0.0, f64::max);
        for pair in Wind::ALL.windows(2) {
            assert!(peak(pair[0]) < peak(pair[1]), "{pair:?}");
            assert!(
                pair[0].sway().amplitude < pair[1].sway().amplitude,
                "{pair:?}"
            );
        }
    }

    #[test]
    fn the_base_leans_with_the_wind_and_more_in_a_storm() {
        for w in Wind::ALL {
            let keys = w.base_keys();
            assert_eq!(keys[0].0, 1);
            assert_eq!(keys.last().unwrap().0, w.frames());
            // Still before the wind rises, never against it.
            assert!(keys[0].1.abs() < 1e-9, "{w}");
            assert!(keys.iter().all(|k| k.1 >= 0.0), "{w}");
        }
        let peak = |w: Wind| w.base_keys().iter().map(|k| k.1).fold(0.0, f64::max);
        assert!(peak(Wind::Breeze).to_degrees() > 0.5 && peak(Wind::Breeze).to_degrees() < 2.0);
        assert!(peak(Wind::Storm) > 2.0 * peak(Wind::Breeze));
        assert!((Wind::Breeze.strength_at(50.0) - 0.25).abs() < 1e-9);
    }

    #[test]
    fn wind_names_parse_and_unknown_ones_say_the_choices() {
        assert_eq!("Storm".parse::<Wind>(), Ok(Wind::Storm));
        let e = "hurricane".parse::<Wind>().unwrap_err();
        assert!(e.to_string().contains("hurricane") && e.to_string().contains("gusty"));
    }
}
