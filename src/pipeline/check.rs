//! Checks on the inputs as a whole, each a small function of data: was the video decoded
//! whole, and does the scan show this painting? They turn a wrong input into a clear message
//! instead of a plausible-looking, wrong session.

use super::grid::GridMask;
use super::ink::GridFrame;
use super::params::CheckParams;

/// The lowest agreement `scripts/bench-mismatch` measured between a capture and its own scan,
/// over every preset × seeds 1–3 (rice-paper-1).
pub const MEASURED_WORST_MATCH: f64 = 0.868;
/// The highest it measured with the scan of another painting of the same subject (another
/// seed's flower): such a scan is not refused but warned of, `warn_agreement` sitting between
/// this and [`MEASURED_WORST_MATCH`].
pub const MEASURED_BEST_SAME_SUBJECT: f64 = 0.804;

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

/// `cells` (`w`×`h`, row-major) turned clockwise by `turns` quarter turns, and the new width
/// and height.
#[must_use]
pub fn turn_cw<T: Copy>(cells: &[T], w: usize, h: usize, turns: u8) -> (Vec<T>, usize, usize) {
    let turns = turns % 4;
    let (nw, nh) = if turns % 2 == 1 { (h, w) } else { (w, h) };
    let mut out = Vec::with_capacity(cells.len());
    for y in 0..nh {
        for x in 0..nw {
            let (sx, sy) = match turns {
                0 => (x, y),
                1 => (y, h - 1 - x),
                2 => (w - 1 - x, h - 1 - y),
                _ => (w - 1 - y, x),
            };
            out.push(cells[sy * w + sx]);
        }
    }
    (out, nw, nh)
}

/// [`agreement`] of `last` turned counter-clockwise by each number of quarter turns (0–3)
/// and stretched back onto the grid: a scan put on the scanner turned shows its ink where
/// the frame, turned the same way, is dark. The sheet's corners were matched in order, so
/// the frame and a turned scan agree up to that stretch.
#[must_use]
pub fn agreement_turned(
    last: &GridFrame,
    (w, h): (usize, usize),
    ink: &GridMask,
    sheet: &GridMask,
    dark_fraction: f32,
) -> [f64; 4] {
    let mut out = [0.0; 4];
    for (k, a) in out.iter_mut().enumerate() {
        let turn = |cells: &[u8]| {
            let (t, tw, th) = turn_cw(cells, w, h, (4 - k as u8) % 4);
            // Nearest-cell stretch from tw×th back to w×h.
            (0..w * h)
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    t[(y * th / h) * tw + x * tw / w]
                })
                .collect::<Vec<u8>>()
        };
        let turned = GridFrame {
            index: last.index,
            grey: turn(&last.grey),
            paper: turn(&last.paper),
        };
        *a = agreement(&turned, ink, sheet, dark_fraction);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mask;

    #[test]
    fn four_quarter_turns_are_the_identity_and_one_moves_the_corner() {
        let cells: Vec<u8> = (0..6).collect(); // 3×2: 0 1 2 / 3 4 5
        let (one, w, h) = turn_cw(&cells, 3, 2, 1);
        assert_eq!((w, h), (2, 3));
        // Turned clockwise, the bottom-left corner comes to the top-left.
        assert_eq!(one, vec![3, 0, 4, 1, 5, 2]);
        let mut back = cells.clone();
        let (mut bw, mut bh) = (3, 2);
        for _ in 0..4 {
            (back, bw, bh) = turn_cw(&back, bw, bh, 1);
        }
        assert_eq!((back, bw, bh), (cells, 3, 2));
    }

    #[test]
    fn a_frame_turned_like_the_scan_agrees_only_that_way() {
        // Ink in the top-left corner of the scan; the frame shows it bottom-right (180°).
        let (w, h) = (8, 8);
        let ink = GridMask::from_fn(w, h, |x, y| x < 3 && y < 3);
        let sheet = GridMask::from_fn(w, h, |_, _| true);
        let last = GridFrame {
            index: 0,
            grey: (0..w * h)
                .map(|i| if i % w >= 5 && i / w >= 5 { 30 } else { 220 })
                .collect(),
            paper: vec![220; w * h],
        };
        let a = agreement_turned(&last, (w, h), &ink, &sheet, 0.12);
        assert!(a[0] < 0.01 && a[2] > 0.99, "{a:?}");
        assert!(a[1] < 0.01 && a[3] < 0.01, "{a:?}");
    }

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
