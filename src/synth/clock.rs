//! When the camera takes its frames. A capture is normally recorded at its nominal rate (frame
//! `f` at `f / fps` seconds); with `sumie synth --vfr` the frames come at irregular, seeded
//! times, as a webcam under load or in low light takes them, and the container carries each
//! frame's own timestamp (whole milliseconds, as webcams and Matroska keep them).
//!
//! A variable clock's timestamps are a closed formula in the frame index `i`, so that ffmpeg's
//! `setts` filter can stamp them onto the constant-rate video without re-encoding it
//! ([`FrameTimes::setts_expression`]), and the formula stays short however long the video is:
//!
//! `t(i) = floor(i·1000 / fps) + J(i) + Σ_runs gte(i, s)·(min(i, e) − s)·x`  (ms)
//!
//! - the jitter `J(i) = ((a·i² + c·i + b) mod m) − m/2` moves each frame by up to half of `m`
//!   either way; `m` is [`JITTER_SHARE`] of the nominal period, so a frame's duration varies by
//!   up to that share either way;
//! - slow runs, where the camera lengthens its exposure and drops its rate, add `x` ms to each
//!   frame from `s` to `e`.
//!
//! Everything is whole milliseconds and integer arithmetic apart from the one division by
//! `fps`, which IEEE rounds the same in Rust and in ffmpeg: the video's timestamps are the
//! truth's, exactly.

use std::fmt::Write as _;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A frame's duration varies by up to this share of the nominal period either way (0–1): 0.5
/// gives durations from 0.5× to 1.5× the period between slow runs.
pub const JITTER_SHARE: f64 = 0.5;
/// In a slow run each frame lasts this many more nominal periods (drawn per run): from 1.5×
/// up to 2× the period before jitter, a webcam halving its rate in low light.
pub const SLOW_EXTRA: [f64; 2] = [0.5, 1.0];
/// Slow runs last this long (s, drawn per run)…
pub const SLOW_RUN_S: [f64; 2] = [0.4, 3.0];
/// …and the normal stretches between them this long (s, drawn per gap).
pub const GAP_S: [f64; 2] = [1.0, 6.0];

/// The frames' times of one capture.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameTimes {
    fps: f64,
    frames: u64,
    variable: Option<Variable>,
}

/// A variable clock's drawn parameters (see the module's formula).
#[derive(Clone, Debug, PartialEq)]
struct Variable {
    a: i64,
    b: i64,
    c: i64,
    m: i64,
    /// Slow runs: first and last frame (inclusive), extra ms per frame.
    runs: Vec<(i64, i64, i64)>,
    /// Every frame's timestamp, ms.
    ms: Vec<u64>,
}

impl Variable {
    fn draw(fps: f64, seed: u64) -> Self {
        // Its own stream: the preset's draws are the same with and without `--vfr`.
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5646_525f_636c_6f63);
        let period = 1000.0 / fps;
        let m = ((JITTER_SHARE * period).floor() as i64).max(1);
        Self {
            a: rng.random_range(1..=997),
            b: rng.random_range(0..m),
            c: rng.random_range(0..m),
            m,
            runs: Vec::new(),
            ms: Vec::new(),
        }
    }

    /// The formula at frame `i` (any integer), ms.
    fn at(&self, fps: f64, i: i64) -> i64 {
        let base = ((i * 1000) as f64 / fps).floor() as i64;
        let jitter = (self.a * i * i + self.c * i + self.b).rem_euclid(self.m) - self.m / 2;
        let slow: i64 = self
            .runs
            .iter()
            .filter(|&&(s, _, _)| i >= s)
            .map(|&(s, e, x)| (i.min(e) - s) * x)
            .sum();
        base + jitter + slow
    }
}

impl FrameTimes {
    /// `floor(duration · fps)` frames `1 / fps` apart.
    #[must_use]
    pub fn constant(fps: f64, duration: f64) -> Self {
        Self {
            fps,
            frames: (duration * fps).floor() as u64,
            variable: None,
        }
    }

    /// Frames at irregular times drawn from `seed`, about `fps` on average between slow runs,
    /// for as long as they fall before `duration` seconds.
    #[must_use]
    pub fn variable(fps: f64, duration: f64, seed: u64) -> Self {
        let mut v = Variable::draw(fps, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x736c_6f77_5f72_756e);
        let period = 1000.0 / fps;
        // Runs laid out in nominal frames; the clock is cut at `duration` below.
        let horizon = (duration * fps).ceil() as i64 + 1;
        let mut f = (rng.random_range(GAP_S[0]..GAP_S[1]) * fps) as i64;
        while f < horizon {
            let len = ((rng.random_range(SLOW_RUN_S[0]..SLOW_RUN_S[1]) * fps) as i64).max(1);
            let x = (rng.random_range(SLOW_EXTRA[0]..SLOW_EXTRA[1]) * period).round() as i64;
            v.runs.push((f, f + len, x));
            f += len + (rng.random_range(GAP_S[0]..GAP_S[1]) * fps) as i64;
        }
        let limit = (duration * 1000.0).floor() as i64;
        let t0 = v.at(fps, 0);
        // The formula grows by at least half a period a frame: this ends.
        let mut i = 0;
        while v.at(fps, i) - t0 < limit {
            v.ms.push((v.at(fps, i) - t0) as u64);
            i += 1;
        }
        Self {
            fps,
            frames: v.ms.len() as u64,
            variable: Some(v),
        }
    }

    /// How many frames the video has.
    #[must_use]
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The nominal rate, frames per second.
    #[must_use]
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Whether the rate varies.
    #[must_use]
    pub fn is_variable(&self) -> bool {
        self.variable.is_some()
    }

    /// Each frame's timestamp in ms with a variable rate; `None` for a constant one.
    #[must_use]
    pub fn timestamps_ms(&self) -> Option<&[u64]> {
        self.variable.as_ref().map(|v| v.ms.as_slice())
    }

    /// When frame `f` is taken, seconds.
    #[must_use]
    pub fn time(&self, f: u64) -> f64 {
        match &self.variable {
            None => f as f64 / self.fps,
            Some(v) => {
                v.ms.get(f as usize)
                    .map_or(f as f64 / self.fps, |&ms| ms as f64 / 1000.0)
            }
        }
    }

    /// The first frame taken at or after `t` seconds (past the last frame when none is).
    #[must_use]
    pub fn at_or_after(&self, t: f64) -> u64 {
        match &self.variable {
            None => super::frame_at_or_after(t, self.fps),
            Some(v) => v.ms.partition_point(|&ms| (ms as f64 / 1000.0) < t) as u64,
        }
    }

    /// The `setts` bitstream filter that stamps these times onto a constant-rate video of the
    /// same frames, found by their index `PTS / DURATION` (DTS likewise: the formula grows
    /// with the index, so decode order stays before display). Its values are in the input's
    /// time base `TB` (the filter's own `time_base` option would rescale `PTS` and `DURATION`
    /// before the formula sees them, and spoil the index); a muxer at 1/1000 rounds them back
    /// to the whole milliseconds they were. `None` for a constant rate.
    #[must_use]
    pub fn setts_expression(&self) -> Option<String> {
        let v = self.variable.as_ref()?;
        // ffmpeg's expression of the module's formula in ld(0) = i, in ms; commas are escaped
        // for the filter list.
        let mut t = format!(
            "(floor(ld(0)*1000/{fps})+mod({a}*ld(0)*ld(0)+{c}*ld(0)+{b}\\,{m})-{h}",
            fps = self.fps,
            a = v.a,
            b = v.b,
            c = v.c,
            m = v.m,
            h = v.m / 2,
        );
        for &(s, e, x) in &v.runs {
            let _ = write!(t, "+gte(ld(0)\\,{s})*(min(ld(0)\\,{e})-{s})*{x}");
        }
        let _ = write!(t, "-({}))", v.at(self.fps, 0));
        let at = |what: &str| format!("st(0\\,round({what}/DURATION));{t}/(1000*TB)");
        let next = format!(
            "st(0\\,round(PTS/DURATION)+1);st(1\\,{t});st(0\\,ld(0)-1);(ld(1)-{t})/(1000*TB)"
        );
        Some(format!(
            "setts=pts={}:dts={}:duration={next}",
            at("PTS"),
            at("DTS")
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_clock_is_the_frame_count_over_the_rate() {
        let c = FrameTimes::constant(24.0, 10.0);
        assert_eq!(c.frames(), 240);
        assert!((c.time(30) - 1.25).abs() < 1e-12);
        assert_eq!(c.at_or_after(1.25), 30);
        assert_eq!(c.timestamps_ms(), None);
        assert_eq!(c.setts_expression(), None);
    }

    #[test]
    fn a_variable_clock_varies_within_its_stated_range_and_is_seeded() {
        for fps in [15.0, 24.0, 30.0, 60.0] {
            let c = FrameTimes::variable(fps, 60.0, 7);
            assert_eq!(c, FrameTimes::variable(fps, 60.0, 7));
            assert_ne!(c, FrameTimes::variable(fps, 60.0, 8));
            let ms = c.timestamps_ms().unwrap();
            assert_eq!(ms[0], 0);
            assert!(*ms.last().unwrap() < 60_000);
            let period = 1000.0 / fps;
            let d: Vec<f64> = ms
                .windows(2)
                .map(|w| (w[1] - w[0]) as f64 / period)
                .collect();
            let (lo, hi) = d
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            // Jitter ±0.5 of a period (and a millisecond of rounding), slow runs up to 2×.
            let ms_share = 1.0 / period;
            // Over 60 s the shortest measured 0.60–0.735 periods and the longest 2.16–2.28
            // (15, 24, 30, 60 fps, seed 7).
            assert!(
                lo >= 0.5 - 2.0 * ms_share && lo < 0.8,
                "{fps}: shortest {lo}"
            );
            assert!(
                hi > 2.0 && hi <= 2.5 + 2.0 * ms_share,
                "{fps}: longest {hi}"
            );
            // Not a constant rate in disguise: many different durations.
            let mut distinct: Vec<u64> = ms.windows(2).map(|w| w[1] - w[0]).collect();
            distinct.sort_unstable();
            distinct.dedup();
            assert!(distinct.len() as f64 >= 0.5 * period, "{fps}: {distinct:?}");
            // Times and frames agree both ways.
            for (f, &t) in ms.iter().enumerate() {
                assert!((c.time(f as u64) - t as f64 / 1000.0).abs() < 1e-12);
                assert_eq!(c.at_or_after(t as f64 / 1000.0), f as u64);
                assert_eq!(c.at_or_after(t as f64 / 1000.0 + 1e-4), f as u64 + 1);
            }
        }
    }
}
