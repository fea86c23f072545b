//! Checks on the inputs as a whole, each a small function of data: was the video decoded
//! whole, and does the scan show this painting? They turn a wrong input into a clear message
//! instead of a plausible-looking, wrong session.

use super::grid::GridMask;
use super::ink::GridFrame;
use super::params::CheckParams;

/// Whether `decoded` frames fall short of the `claimed` ones by more than containers do.
#[must_use]
pub fn truncated(decoded: u64, claimed: u64, p: &CheckParams) -> bool {
    claimed > p.min_frames_for_truncation && (decoded as f64) < claimed as f64 * p.min_decoded_share
}

/// The share of the scan's `ink` (on the `sheet`) that `last` shows dark: a cell `dark_fraction`
/// darker than its paper. A scan of another painting shows little.
#[must_use]
pub fn agreement(last: &GridFrame, ink: &GridMask, sheet: &GridMask, dark_fraction: f32) -> f64 {
    let (mut n, mut dark) = (0u64, 0u64);
    for i in (0..ink.data.len()).filter(|&i| ink.is_set(i) && sheet.is_set(i) && last.grey[i] != 0)
    {
        n += 1;
        dark +=
            u64::from(f32::from(last.grey[i]) < f32::from(last.paper[i]) * (1.0 - dark_fraction));
    }
    if n == 0 { 0.0 } else { dark as f64 / n as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mask;

    #[test]
    fn a_few_frames_missing_is_not_truncation_but_a_fifth_is() {
        let p = CheckParams::default();
        assert!(!truncated(999, 1000, &p));
        assert!(truncated(800, 1000, &p));
        // Short videos' headers are too rough to judge.
        assert!(!truncated(10, 20, &p));
    }

    #[test]
    fn agreement_is_the_share_of_the_scans_ink_seen_dark() {
        let ink = mask![1, 1, 1, 1, 0];
        let sheet = mask![1, 1, 1, 1, 1];
        let last = GridFrame {
            index: 0,
            grey: vec![50, 60, 200, 0, 50],
            paper: vec![200; 5],
        };
        // Three ink cells seen (one unseen), two of them dark; the bare cell does not count.
        let a = agreement(&last, &ink, &sheet, 0.12);
        assert!((a - 2.0 / 3.0).abs() < 1e-12, "{a}");
    }
}
