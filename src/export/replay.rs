//! The paint-on replay's timeline, shared by both exporters: the painting's video frames mapped
//! onto the scene's frames at a chosen speed (1 is the artist's own tempo), a moment of empty
//! paper before the first stroke and of the finished painting after the last, then the wind.
//! `scene.py` computes the same mapping when its own `--replay` overrides the export's.

use std::fmt;
use std::str::FromStr;

use super::wind::FPS;

/// Scene frames of empty paper before the first ink.
pub const LEAD: u32 = 12;
/// Scene frames of the finished painting, still, before the wind rises.
pub const HOLD: u32 = 24;

/// How the scene replays the painting's creation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Replay {
    /// No replay: the plant stands painted from the first frame and the wind blows at once.
    Off,
    /// The painting replayed this many times faster than it was painted.
    Speed(f64),
}

impl Default for Replay {
    /// The artist's own tempo.
    fn default() -> Self {
        Self::Speed(1.0)
    }
}

impl fmt::Display for Replay {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Off => f.write_str("off"),
            Self::Speed(s) => write!(f, "{s}×"),
        }
    }
}

/// A `--replay` value that is neither `off` nor a positive speed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "--replay {0}: give a speed (1 is the artist's tempo, 4 four times faster, 0.5 half as fast) or off"
)]
pub struct BadReplay(pub String);

impl FromStr for Replay {
    type Err = BadReplay;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("off") {
            return Ok(Self::Off);
        }
        match t.trim_end_matches(['x', '×']).parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 && v <= 1000.0 => Ok(Self::Speed(v)),
            _ => Err(BadReplay(s.to_owned())),
        }
    }
}

/// Where the replay and the wind fall on the scene's frames (from 1, at [`FPS`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timeline {
    /// The scene frame at which the painting's clock starts running, and the video frame it
    /// shows then (just before the first ink).
    pub start: (u32, f64),
    /// The scene frame at which the clock stops, and the video frame it shows (just after the
    /// last ink): from here every element is whole.
    pub end: (u32, f64),
    /// The scene frame that plays the wind scenario's frame 1.
    pub wind_start: u32,
}

impl Timeline {
    /// No replay: painted from frame 1, the wind from frame 1.
    pub const OFF: Timeline = Timeline {
        start: (1, f64::MAX),
        end: (1, f64::MAX),
        wind_start: 1,
    };

    /// The timeline replaying video frames `first`–`last` of a `fps` video at `replay`.
    #[must_use]
    pub fn new(replay: Replay, fps: f64, first: u64, last: u64) -> Self {
        let Replay::Speed(speed) = replay else {
            return Self::OFF;
        };
        let seconds = (last.saturating_sub(first)) as f64 / fps / speed;
        let frames = ((seconds * f64::from(FPS)).ceil() as u32).max(1);
        let start = 1 + LEAD;
        let end = start + frames;
        Self {
            start: (start, first as f64 - 0.5),
            end: (end, last as f64 + 0.5),
            wind_start: end + HOLD,
        }
    }

    /// Whether the painting is replayed.
    #[must_use]
    pub fn replays(&self) -> bool {
        self.wind_start > 1
    }

    /// The scene's time, seconds from its start, at scene frame `frame`.
    #[must_use]
    pub fn seconds(frame: u32) -> f64 {
        f64::from(frame.saturating_sub(1)) / f64::from(FPS)
    }

    /// When (seconds from the scene's start) the painting's clock reaches video frame `video`.
    #[must_use]
    pub fn seconds_at(&self, video: f64) -> f64 {
        if !self.replays() {
            return 0.0;
        }
        let (f0, v0) = self.start;
        let (f1, v1) = self.end;
        let share = ((video - v0) / (v1 - v0)).clamp(0.0, 1.0);
        Self::seconds(f0) + share * (Self::seconds(f1) - Self::seconds(f0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replay_values_parse_and_bad_ones_say_what_to_give() {
        assert_eq!("off".parse::<Replay>(), Ok(Replay::Off));
        assert_eq!("4".parse::<Replay>(), Ok(Replay::Speed(4.0)));
        assert_eq!("2x".parse::<Replay>(), Ok(Replay::Speed(2.0)));
        let e = "fast".parse::<Replay>().unwrap_err().to_string();
        assert!(e.contains("fast") && e.contains("off"), "{e}");
        assert!("0".parse::<Replay>().is_err() && "-1".parse::<Replay>().is_err());
    }

    #[test]
    fn the_timeline_plays_the_painting_at_its_speed_then_the_wind() {
        // 300 video frames at 30 fps: 10 s at the artist's tempo, 2.5 s four times faster.
        let t1 = Timeline::new(Replay::Speed(1.0), 30.0, 100, 400);
        assert_eq!(t1.start.0, 1 + LEAD);
        assert_eq!(t1.end.0 - t1.start.0, 10 * FPS);
        assert_eq!(t1.wind_start, t1.end.0 + HOLD);
        let t4 = Timeline::new(Replay::Speed(4.0), 30.0, 100, 400);
        assert_eq!(t4.end.0 - t4.start.0, 60);
        // Half the painting's frames have played halfway through.
        let mid = t1.seconds_at(250.0);
        let (a, b) = (Timeline::seconds(t1.start.0), Timeline::seconds(t1.end.0));
        assert!((mid - f64::midpoint(a, b)).abs() < 0.01, "{mid} {a} {b}");
        assert!(!Timeline::new(Replay::Off, 30.0, 100, 400).replays());
    }
}
