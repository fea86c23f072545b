//! When each frame was shown. A phone or a webcam under load records at a variable rate, so a
//! frame count is not a time: the methods measure their gaps (a brush lift, a trip to the ink
//! dish) between frames' own timestamps, counted in frames at the video's nominal rate so that
//! a constant-rate video gives exactly its frame differences.

/// The frames' times, and the nominal rate the methods count in.
#[derive(Clone, Debug, PartialEq)]
pub struct Clock {
    /// The video's nominal (container) rate, frames per second.
    pub fps: f64,
    /// Each frame's timestamp (ms), by index; empty for a constant rate.
    ms: Vec<f64>,
}

/// Timestamps that stray from a constant rate by less than this share of a frame's period are
/// that rate's, rounded by the container (an MP4 at 30 fps stores multiples of 1/15360 s).
const CONSTANT_WITHIN: f64 = 0.5;

impl Clock {
    /// Frames `fps` apart in time.
    #[must_use]
    pub fn constant(fps: f64) -> Self {
        Self {
            fps,
            ms: Vec::new(),
        }
    }

    /// The frames' own timestamps (`ms[i]`: frame `i`'s, in ms), at nominal rate `fps`; a rate
    /// that is constant within rounding, or timestamps that go backwards, give
    /// [`Clock::constant`].
    #[must_use]
    pub fn from_timestamps(fps: f64, ms: Vec<f64>) -> Self {
        let period = 1000.0 / fps;
        let Some(&t0) = ms.first() else {
            return Self::constant(fps);
        };
        let constant = ms
            .iter()
            .enumerate()
            .all(|(i, t)| (t - t0 - i as f64 * period).abs() < CONSTANT_WITHIN * period);
        let ordered = ms.windows(2).all(|w| w[1] > w[0]) && ms.iter().all(|t| t.is_finite());
        if constant || !ordered || !fps.is_finite() || fps <= 0.0 {
            return Self::constant(fps);
        }
        Self { fps, ms }
    }

    /// How many frames at the nominal rate make `seconds` (none for a negative time).
    #[must_use]
    pub fn frames(&self, seconds: f64) -> u32 {
        (seconds * self.fps).round().max(0.0) as u32
    }

    /// The clock of every `stride`-th frame (frames 0, stride, 2·stride, … numbered 0, 1, 2, …),
    /// at a nominal rate `stride` times slower: what a method that sees only those frames
    /// counts in.
    #[must_use]
    pub fn every(&self, stride: u64) -> Self {
        let stride = stride.max(1);
        Self {
            fps: self.fps / stride as f64,
            ms: self.ms.iter().step_by(stride as usize).copied().collect(),
        }
    }

    /// Whether frames are timed by their own timestamps (a variable rate).
    #[must_use]
    pub fn variable(&self) -> bool {
        !self.ms.is_empty()
    }

    /// Frame `f`'s time (ms); past the last timestamp, on at the nominal rate.
    fn at(&self, f: u64) -> f64 {
        let period = 1000.0 / self.fps;
        match self.ms.get(f as usize) {
            Some(t) => *t,
            None => match self.ms.last() {
                Some(last) => last + (f as f64 - (self.ms.len() - 1) as f64) * period,
                None => f as f64 * period,
            },
        }
    }

    /// The time from frame `a` to frame `b`, in frames at the nominal rate: `b − a` for a
    /// constant rate (negative when `b` comes first).
    #[must_use]
    pub fn span(&self, a: u64, b: u64) -> f64 {
        if self.ms.is_empty() {
            return b as f64 - a as f64;
        }
        (self.at(b) - self.at(a)) * self.fps / 1000.0
    }

    /// The time from frame `a` to frame `b`, in seconds.
    #[must_use]
    pub fn seconds(&self, a: u64, b: u64) -> f64 {
        self.span(a, b) / self.fps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_rate_counts_frames_and_a_variable_one_counts_time() {
        // 30 fps stored in 1/15360 s ticks: constant.
        let ticks: Vec<f64> = (0..90)
            .map(|i| (f64::from(i) * 512.0).round() / 15.36)
            .collect();
        let c = Clock::from_timestamps(30.0, ticks);
        assert!(!c.variable());
        assert!((c.span(10, 18) - 8.0).abs() < 1e-12);
        // Every third frame shown twice as long, at a nominal 22.5 fps: 3 frames last 4/30 s.
        let vfr: Vec<f64> = (0..90u64)
            .map(|i| (i + i / 3) as f64 * 1000.0 / 30.0)
            .collect();
        let v = Clock::from_timestamps(22.5, vfr);
        assert!(v.variable());
        assert!((v.seconds(0, 3) - 4.0 / 30.0).abs() < 1e-9);
        assert!((v.seconds(0, 2) - 2.0 / 30.0).abs() < 1e-9);
        assert!((v.span(0, 3) - 3.0).abs() < 1e-9, "22.5 fps × 4/30 s");
        // Past the last timestamp, on at the nominal rate.
        assert!((v.seconds(89, 91) - 2.0 / 22.5).abs() < 1e-9);
        // Timestamps that go backwards are not trusted.
        assert!(!Clock::from_timestamps(30.0, vec![0.0, 40.0, 30.0, 100.0]).variable());
        assert!((Clock::constant(25.0).seconds(0, 50) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn every_other_frame_is_a_clock_at_half_the_rate_with_the_same_times() {
        let c = Clock::constant(30.0).every(2);
        assert!((c.fps - 15.0).abs() < 1e-12);
        assert!((c.seconds(0, 15) - 1.0).abs() < 1e-12);
        // A variable rate keeps the kept frames' own times: frame 2k's.
        let ms: Vec<f64> = (0..90u64)
            .map(|i| (i + i / 3) as f64 * 1000.0 / 30.0)
            .collect();
        let v = Clock::from_timestamps(22.5, ms.clone());
        let half = v.every(2);
        assert!(half.variable());
        for k in [0u64, 7, 20, 44] {
            assert!(
                (half.seconds(0, k) - v.seconds(0, 2 * k)).abs() < 1e-9,
                "frame {k}"
            );
        }
        assert_eq!(Clock::constant(30.0).every(1), Clock::constant(30.0));
    }
}
