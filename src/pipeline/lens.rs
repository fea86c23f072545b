//! Webcam lenses: a wide lens bows the sheet's straight edges (barrel distortion, up to a few
//! percent of the frame at its corners), which no homography can undo. The first frame's edge
//! crossings are sampled once; the radial coefficient that makes them straightest is the lens
//! (OpenCV's model, focal max(w, h), centred: `scene::Lens`), and registration then works in
//! undistorted pixels.
//!
//! Only k1 is estimated (k2 is recorded as 0). A k2 search after k1 (k2 over ±0.06 by 0.005,
//! k1 refit at each) was measured end to end on `webcam` seeds 1–3 and on seed 1 drawn with
//! k2 = +0.06 and −0.05 (three times the preset's largest): the edges' crookedness fell by
//! under 0.5 %, the best k2 sat at the search's edge whatever the true sign, and registration
//! error moved by −0.012 to +0.001 px (0.133/0.145/0.118/0.128/0.115 px with k1 alone). Four
//! edges of one sheet do not tell k2 from k1; even the true (k1, k2) scored 0.132–0.167 px.

use opencv::core::Mat;
use serde::{Deserialize, Serialize};

use super::register::{self, Grey, Line, Quad, RegisterParams};
use crate::scene::{Lens, Point};

/// Tunables of the lens estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LensParams {
    /// Look for a lens at all (`false`: every camera is taken for a pinhole).
    pub estimate: bool,
    /// The radial coefficient k1 is searched over this range: webcams' barrel lenses lie
    /// around −0.03 to −0.15 (2 % of the width at a 16:9 frame's corners is about −0.11); a
    /// little pincushion is allowed.
    pub k1_range: [f64; 2],
    /// The first pass tries k1 at this spacing…
    pub k1_step: f64,
    /// …then narrows the best bracket by golden sections this many times (each to 0.62 of
    /// the last: 20 reach a ten-thousandth).
    pub refine_steps: usize,
    /// Edge crossings farther than this from their edge's line are dropped before the last
    /// fit (px): a fibre or a table's grain at the edge, not the lens.
    pub trim_px: f64,
    /// The lens is kept only when it cuts the edges' mean squared distance from straight
    /// lines by at least this share (0–1): a pinhole camera's edges are straight already, and
    /// noise alone gains a few percent.
    pub min_gain: f64,
    /// …and when |k1| is at least this: smaller bends the sheet's edges by under a tenth of a
    /// pixel, below what registration can see.
    pub min_k1: f64,
}

impl Default for LensParams {
    fn default() -> Self {
        Self {
            estimate: true,
            k1_range: [-0.3, 0.1],
            k1_step: 0.01,
            refine_steps: 20,
            trim_px: 1.0,
            min_gain: 0.25,
            min_k1: 0.01,
        }
    }
}

/// Mean squared distance of each edge's points from its own best line, trimmed.
fn crookedness(edges: &[Vec<Point>], lens: Lens, size: (u32, u32), trim: f64) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for pts in edges {
        let straight: Vec<Point> = pts.iter().map(|p| lens.undistort(*p, size)).collect();
        let Some(line) = Line::fit(&straight) else {
            continue;
        };
        let kept: Vec<Point> = straight
            .iter()
            .copied()
            .filter(|p| line.distance(*p).abs() <= trim)
            .collect();
        let Some(line) = Line::fit(&kept) else {
            continue;
        };
        for p in &kept {
            sum += line.distance(*p).powi(2);
        }
        n += kept.len();
    }
    if n == 0 {
        f64::INFINITY
    } else {
        sum / n as f64
    }
}

/// The lens that straightens the sheet's edges in `first` (the sheet found at `quad`, in the
/// frame's own pixels), or `None` when the edges are straight already.
pub fn estimate(
    first: &Mat,
    quad: &Quad,
    reg: &RegisterParams,
    p: &LensParams,
) -> opencv::Result<Option<Lens>> {
    if !p.estimate {
        return Ok(None);
    }
    let img = Grey::of(first)?;
    let size = img.size();
    let edges: Vec<Vec<Point>> = (0..4)
        .map(|k| register::edge_crossings(&img, quad, k, reg).0)
        .collect();
    let cost = |k1: f64| crookedness(&edges, Lens { k1, k2: 0.0 }, size, p.trim_px);
    let [lo, hi] = p.k1_range;
    let step = p.k1_step.max(1e-4);
    let mut best = (0.0, cost(0.0));
    let mut k = lo;
    while k <= hi {
        let c = cost(k);
        if c < best.1 {
            best = (k, c);
        }
        k += step;
    }
    // Golden sections inside the best spacing either side.
    let (mut a, mut b) = (best.0 - step, best.0 + step);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..p.refine_steps {
        let (x1, x2) = (b - g * (b - a), a + g * (b - a));
        if cost(x1) < cost(x2) {
            b = x2;
        } else {
            a = x1;
        }
    }
    let k1 = f64::midpoint(a, b);
    let (straight, found) = (cost(0.0), cost(k1));
    let kept = k1.abs() >= p.min_k1 && found < straight * (1.0 - p.min_gain);
    Ok(kept.then_some(Lens { k1, k2: 0.0 }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{CV_8UC1, Scalar};
    use opencv::prelude::*;

    /// A bright sheet with blurred edges at `corners` (undistorted px), seen through `lens`.
    fn sheet(w: usize, h: usize, corners: [Point; 4], lens: Option<Lens>) -> Mat {
        let q = Quad(corners);
        let lines: Vec<(Line, (f64, f64))> = (0..4)
            .map(|k| {
                let (a, b) = q.edge(k);
                let n = q.inward_normal(k);
                let l = Line::fit(&[a, b]).unwrap();
                (l, n)
            })
            .collect();
        let mut m =
            Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8UC1, Scalar::all(0.0)).unwrap();
        let d = m.data_bytes_mut().unwrap();
        for y in 0..h {
            for x in 0..w {
                let seen = Point {
                    x: x as f64,
                    y: y as f64,
                };
                let p = lens.map_or(seen, |l| l.undistort(seen, (w as u32, h as u32)));
                // Signed distance inside each edge; the sheet is bright where all are inside.
                let inside = lines
                    .iter()
                    .map(|(l, n)| {
                        let s = l.distance(p);
                        if l.a * n.0 + l.b * n.1 > 0.0 { s } else { -s }
                    })
                    .fold(f64::INFINITY, f64::min);
                let a = (0.5 + inside / 2.5).clamp(0.0, 1.0);
                d[y * w + x] = (60.0 + 160.0 * a).round() as u8;
            }
        }
        m
    }

    fn corners() -> [Point; 4] {
        [
            (470.0, 95.0),
            (815.0, 100.0),
            (860.0, 630.0),
            (420.0, 625.0),
        ]
        .map(|(x, y)| Point { x, y })
    }

    #[test]
    fn a_barrel_lens_is_found_from_the_sheets_bowed_edges() {
        let truth = Lens { k1: -0.09, k2: 0.0 };
        let img = sheet(1280, 720, corners(), Some(truth));
        let reg = RegisterParams::default();
        let (q, _) = register::find_paper(&img, &reg, None).unwrap().unwrap();
        let got = estimate(&img, &q, &reg, &LensParams::default())
            .unwrap()
            .expect("a lens");
        assert!((got.k1 - truth.k1).abs() < 0.01, "{got:?}");
        // Through it, the sheet's corners come out where they were before the lens bent them.
        let (q, _) = register::find_paper_through(&img, &reg, None, Some(got))
            .unwrap()
            .unwrap();
        assert!(q.max_distance(&Quad(corners())) < 0.3, "{q:?}");
    }

    #[test]
    fn straight_edges_need_no_lens() {
        let img = sheet(1280, 720, corners(), None);
        let reg = RegisterParams::default();
        let (q, _) = register::find_paper(&img, &reg, None).unwrap().unwrap();
        assert_eq!(
            estimate(&img, &q, &reg, &LensParams::default()).unwrap(),
            None
        );
    }
}
