//! The scan's ink, measured against the paper around it. Real paper is not one grey: it has
//! grain, fibres, a mottle a few millimetres across, and the scanner adds vignetting and a
//! colour cast. So the paper's level and spread are estimated locally, and a pixel is ink by its
//! distance below the local paper in units of the local spread: far below is sure ink, a little
//! below is doubtful (pale wash, or grain), and the video settles the doubtful ones.

use opencv::core::{Mat, Size};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

/// How sure the scan is that a pixel is ink.
pub const PAPER: u8 = 0;
/// A little darker than the local paper: pale wash or grain; the video decides.
pub const PALE: u8 = 1;
/// Far darker than the local paper: ink.
pub const SURE: u8 = 2;

/// Tunables of the scan's ink.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanInkParams {
    /// The paper is measured in blocks this share of the sheet's width (0–1): 1/300 is about
    /// a millimetre, finer than the mottle, coarse enough to average the grain.
    pub block_share: f64,
    /// The first guess at the paper is the brightest block within this share of the sheet's
    /// width (0–1): wider than the widest stroke (a bamboo stalk is ~5 % of a sheet), so a
    /// stroke's middle still sees paper.
    pub window_share: f64,
    /// The paper's level follows the blocks judged bare, smoothed over this many blocks: the
    /// mottle is a few millimetres across, vignetting and uneven light far wider.
    pub level_sigma: f64,
    /// The paper's spread (RMS of bare pixels about its level) is smoothed over this many
    /// blocks: grain and fibres vary over centimetres, not millimetres.
    pub spread_sigma: f64,
    /// Blocks more than this many spreads below the paper are left out of its level.
    pub exclude_z: f64,
    /// Pixels are compared after a Gaussian blur of this sigma (px): it takes single-pixel
    /// grain down by more than half and keeps a stroke's edge.
    pub pixel_blur: f64,
    /// A pixel this many spreads below the paper is sure ink: grain reaches 6 spreads in one
    /// pixel of a million; the palest wash on smooth paper is over 10.
    pub sure_z: f64,
    /// A pixel this many spreads below is doubtful: pale wash on grained paper (15 grey levels
    /// under a paper whose blurred spread is 3–5) is 3–5 spreads down; the video decides.
    pub pale_z: f64,
    /// The spread is never taken below this (grey levels): sensor noise and 8-bit steps.
    pub min_spread: f64,
    /// Where the bare blocks under the `level_sigma` Gaussian weigh less than this (0–1: the
    /// Gaussian's share of bare blocks, as under a wide stroke), the local paper is unknown…
    pub min_bare_weight: f64,
    /// …and is taken from a Gaussian this many times wider, which reaches the paper beside
    /// the widest stroke.
    pub wide_level_factor: f64,
}

impl Default for ScanInkParams {
    fn default() -> Self {
        Self {
            block_share: 1.0 / 300.0,
            window_share: 1.0 / 12.0,
            level_sigma: 4.0,
            spread_sigma: 12.0,
            exclude_z: 3.0,
            pixel_blur: 1.0,
            sure_z: 6.0,
            pale_z: 3.0,
            min_spread: 0.5,
            min_bare_weight: 0.05,
            wide_level_factor: 4.0,
        }
    }
}

/// Per scan pixel: its ink level and how much darker it is than the local paper.
pub struct ScanInk {
    /// [`PAPER`], [`PALE`] or [`SURE`] per pixel, row-major.
    pub level: Vec<u8>,
    /// Darkening below the local paper, 0 (paper) to 255 (black), per pixel.
    pub darkening: Vec<u8>,
    /// The paper's median grey level over the sheet.
    pub paper_level: f64,
    /// The median spread of bare pixels about the paper (grey levels, after the blur).
    pub spread: f64,
}

/// A row-major float grid of blocks, `w`×`h`.
struct Blocks {
    w: usize,
    h: usize,
    v: Vec<f32>,
}

impl Blocks {
    /// Per block, `sum / n` (0 where a block has nothing).
    fn means(w: usize, h: usize, sum: &[f64], n: &[u32]) -> Self {
        let v = sum
            .iter()
            .zip(n)
            .map(|(s, n)| {
                if *n > 0 {
                    (*s / f64::from(*n)) as f32
                } else {
                    0.0
                }
            })
            .collect();
        Self { w, h, v }
    }

    fn mat(&self) -> opencv::Result<Mat> {
        Mat::new_rows_cols_with_data(self.h as i32, self.w as i32, &self.v)?.try_clone()
    }

    fn from_mat(m: &Mat) -> opencv::Result<Self> {
        Ok(Self {
            w: m.cols() as usize,
            h: m.rows() as usize,
            v: m.data_typed::<f32>()?.to_vec(),
        })
    }

    /// Bilinear sample at block coordinates `(x, y)` (block centres at integers).
    fn at(&self, x: f32, y: f32) -> f32 {
        let x = x.clamp(0.0, (self.w - 1) as f32);
        let y = y.clamp(0.0, (self.h - 1) as f32);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.w - 1), (y0 + 1).min(self.h - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let g = |xx: usize, yy: usize| self.v[yy * self.w + xx];
        (1.0 - fy) * ((1.0 - fx) * g(x0, y0) + fx * g(x1, y0))
            + fy * ((1.0 - fx) * g(x0, y1) + fx * g(x1, y1))
    }
}

fn gauss(m: &Mat, sigma: f64) -> opencv::Result<Mat> {
    let mut out = Mat::default();
    opencv::imgproc::gaussian_blur(
        m,
        &mut out,
        Size::new(0, 0),
        sigma.max(0.1),
        sigma.max(0.1),
        opencv::core::BORDER_REPLICATE,
    )?;
    Ok(out)
}

/// `sum(v·w) / sum(w)` under a Gaussian of `sigma`: the weighted local mean; `None` where the
/// weights are too thin to say.
fn weighted_mean(
    v: &Blocks,
    w: &[f32],
    sigma: f64,
    min_weight: f64,
) -> opencv::Result<Vec<Option<f32>>> {
    let vw = Blocks {
        w: v.w,
        h: v.h,
        v: v.v.iter().zip(w).map(|(a, b)| a * b).collect(),
    };
    let ww = Blocks {
        w: v.w,
        h: v.h,
        v: w.to_vec(),
    };
    let (num, den) = (gauss(&vw.mat()?, sigma)?, gauss(&ww.mat()?, sigma)?);
    let (num, den) = (num.data_typed::<f32>()?, den.data_typed::<f32>()?);
    Ok(num
        .iter()
        .zip(den)
        .map(|(n, d)| (f64::from(*d) > min_weight).then(|| n / d))
        .collect())
}

fn median(mut v: Vec<f32>) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f32::total_cmp).1
}

/// Finds the ink of `grey` (8-bit) inside the sheet (`inside`, per pixel), whose width is
/// `sheet_px` pixels.
pub fn find(
    grey: &Mat,
    inside: &[bool],
    sheet_px: f64,
    p: &ScanInkParams,
) -> opencv::Result<ScanInk> {
    let (w, h) = (grey.cols() as usize, grey.rows() as usize);
    let b = ((sheet_px * p.block_share).round() as usize).max(1);
    let (bw, bh) = (w.div_ceil(b), h.div_ceil(b));
    let g = grey.data_bytes()?;

    // Block means and how much of each block is on the sheet.
    let mut sum = vec![0f64; bw * bh];
    let mut on = vec![0u32; bw * bh];
    for y in 0..h {
        for x in 0..w {
            if inside[y * w + x] {
                let k = (y / b) * bw + x / b;
                sum[k] += f64::from(g[y * w + x]);
                on[k] += 1;
            }
        }
    }
    let full = (b * b) as f32;
    let sheet: Vec<f32> = on.iter().map(|n| *n as f32 / full).collect();
    let means = Blocks::means(bw, bh, &sum, &on);

    // First guess: the brightest block nearby (off-sheet blocks are 0 and never win).
    let window = ((sheet_px * p.window_share / b as f64).round() as i32).max(1) | 1;
    let kernel = opencv::imgproc::get_structuring_element(
        opencv::imgproc::MORPH_RECT,
        Size::new(window, window),
        opencv::core::Point::new(-1, -1),
    )?;
    let mut bright = Mat::default();
    opencv::imgproc::dilate(
        &means.mat()?,
        &mut bright,
        &kernel,
        opencv::core::Point::new(-1, -1),
        1,
        opencv::core::BORDER_CONSTANT,
        opencv::core::Scalar::all(0.0),
    )?;
    let mut level = Blocks::from_mat(&gauss(&bright, f64::from(window) / 2.0)?)?;
    // Leave out what is clearly ink before measuring the paper: blocks far below the first
    // guess, by a robust global spread (ink is a minority of a sumi-e sheet).
    let on_sheet: Vec<f32> = level
        .v
        .iter()
        .zip(&means.v)
        .zip(&sheet)
        .filter(|(_, s)| **s > 0.5)
        .map(|((l, m), _)| l - m)
        .collect();
    let mid = median(on_sheet.clone());
    let mad = median(on_sheet.iter().map(|r| (r - mid).abs()).collect()) * 1.4826;
    let first_cut = mid + p.exclude_z as f32 * mad.max(p.min_spread as f32);
    let mut weight: Vec<f32> = level
        .v
        .iter()
        .zip(&means.v)
        .zip(&sheet)
        .map(|((l, m), s)| {
            if *s > 0.5 && l - m < first_cut {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    // Twice: the paper's level from the blocks judged bare, its spread there, then judge them
    // again against that.
    for _ in 0..2 {
        let near = weighted_mean(&means, &weight, p.level_sigma, p.min_bare_weight)?;
        let wide = weighted_mean(
            &means,
            &weight,
            p.level_sigma * p.wide_level_factor,
            p.min_bare_weight,
        )?;
        for (i, l) in level.v.iter_mut().enumerate() {
            if let Some(v) = near[i].or(wide[i]) {
                *l = v;
            }
        }
        let resid: Vec<f32> = level.v.iter().zip(&means.v).map(|(l, m)| l - m).collect();
        let sq = Blocks {
            w: bw,
            h: bh,
            v: resid.iter().map(|r| r * r).collect(),
        };
        let var = weighted_mean(&sq, &weight, p.spread_sigma, p.min_bare_weight)?;
        let floor = p.min_spread as f32;
        for (k, wt) in weight.iter_mut().enumerate() {
            let spread = var[k].map_or(floor, |v| v.max(0.0).sqrt().max(floor));
            *wt = if sheet[k] > 0.5 && resid[k] < p.exclude_z as f32 * spread {
                1.0
            } else {
                0.0
            };
        }
    }
    // Pixels: blurred grey against the level, in units of the pixels' own spread about it.
    let mut blurred = Mat::default();
    opencv::imgproc::gaussian_blur(
        grey,
        &mut blurred,
        Size::new(0, 0),
        p.pixel_blur.max(0.1),
        p.pixel_blur.max(0.1),
        opencv::core::BORDER_REPLICATE,
    )?;
    let gb = blurred.data_bytes()?;
    let to_block = |x: usize, y: usize| {
        (
            (x as f32 + 0.5) / b as f32 - 0.5,
            (y as f32 + 0.5) / b as f32 - 0.5,
        )
    };
    let mut sq_sum = vec![0f64; bw * bh];
    let mut sq_n = vec![0u32; bw * bh];
    for y in 0..h {
        for x in 0..w {
            let k = (y / b) * bw + x / b;
            if inside[y * w + x] && weight[k] > 0.0 {
                let (fx, fy) = to_block(x, y);
                let r = f64::from(level.at(fx, fy) - f32::from(gb[y * w + x]));
                sq_sum[k] += r * r;
                sq_n[k] += 1;
            }
        }
    }
    let px_var = Blocks::means(bw, bh, &sq_sum, &sq_n);
    let has: Vec<f32> = sq_n
        .iter()
        .map(|n| if *n > 0 { 1.0 } else { 0.0 })
        .collect();
    let local = weighted_mean(&px_var, &has, p.spread_sigma, p.min_bare_weight)?;
    let global = median(
        px_var
            .v
            .iter()
            .zip(&has)
            .filter(|(_, h)| **h > 0.0)
            .map(|(v, _)| *v)
            .collect(),
    );
    let px_spread = Blocks {
        w: bw,
        h: bh,
        v: local
            .iter()
            .map(|v| v.unwrap_or(global).max(0.0).sqrt().max(p.min_spread as f32))
            .collect(),
    };

    let mut out_level = vec![PAPER; w * h];
    let mut darkening = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !inside[i] {
                continue;
            }
            let (fx, fy) = to_block(x, y);
            let paper = level.at(fx, fy).max(1.0);
            let r = paper - f32::from(gb[i]);
            let z = r / px_spread.at(fx, fy);
            out_level[i] = if z >= p.sure_z as f32 {
                SURE
            } else if z >= p.pale_z as f32 {
                PALE
            } else {
                PAPER
            };
            let raw = paper - f32::from(g[i]);
            darkening[i] = (raw / paper * 255.0).clamp(0.0, 255.0) as u8;
        }
    }
    let paper_level = f64::from(median(
        level
            .v
            .iter()
            .zip(&sheet)
            .filter(|(_, s)| **s > 0.5)
            .map(|(l, _)| *l)
            .collect(),
    ));
    let spread = f64::from(median(
        px_spread
            .v
            .iter()
            .zip(&sheet)
            .filter(|(_, s)| **s > 0.5)
            .map(|(l, _)| *l)
            .collect(),
    ));
    Ok(ScanInk {
        level: out_level,
        darkening,
        paper_level,
        spread,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 600×600 crop of a sheet four times as wide (a block is 4 px): paper at 220 with a
    /// slow gradient, a mottle and grain of `grain` levels, a dark bar and a pale bar 15 levels
    /// down.
    fn sheet(grain: f64) -> (Mat, Vec<bool>) {
        let (w, h) = (600usize, 600usize);
        let mut px = vec![0u8; w * h];
        let mut state = 12345u64;
        let mut noise = || {
            // A cheap normal-ish deviate: the sum of four uniforms, centred.
            let mut s = 0.0;
            for _ in 0..4 {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1);
                s += (state >> 33) as f64 / (1u64 << 31) as f64;
            }
            (s - 2.0) * (3.0f64).sqrt()
        };
        for y in 0..h {
            for x in 0..w {
                let (u, v) = (x as f64 / 2.0, y as f64 / 2.0);
                let mut g = 220.0 - 0.05 * u + 3.0 * ((u / 9.0).sin() * (v / 11.0).cos());
                if (60.0..75.0).contains(&u) && (40.0..260.0).contains(&v) {
                    g -= 150.0;
                }
                if (200.0..230.0).contains(&u) && (40.0..260.0).contains(&v) {
                    g -= 15.0;
                }
                px[y * w + x] = (g + grain * noise()).round().clamp(0.0, 255.0) as u8;
            }
        }
        let m = Mat::new_rows_cols_with_data(h as i32, w as i32, &px)
            .unwrap()
            .try_clone()
            .unwrap();
        (m, vec![true; w * h])
    }

    /// The share of the pixels in a box (in the sheet's half-size coordinates) at `at_least`.
    fn share(
        ink: &ScanInk,
        xs: std::ops::Range<usize>,
        ys: std::ops::Range<usize>,
        at_least: u8,
    ) -> f64 {
        let (mut n, mut hit) = (0usize, 0usize);
        for y in ys.start * 2..ys.end * 2 {
            for x in xs.start * 2..xs.end * 2 {
                n += 1;
                hit += usize::from(ink.level[y * 600 + x] >= at_least);
            }
        }
        hit as f64 / n as f64
    }

    #[test]
    fn on_grained_paper_ink_is_sure_pale_wash_is_doubtful_and_paper_is_paper() {
        let (m, inside) = sheet(7.0);
        let ink = find(&m, &inside, 1200.0, &ScanInkParams::default()).unwrap();
        assert!(share(&ink, 62..73, 50..250, SURE) > 0.99, "the dark bar");
        assert!(share(&ink, 203..227, 50..250, PALE) > 0.9, "the pale bar");
        let bare = share(&ink, 110..180, 20..280, PALE);
        assert!(bare < 0.02, "bare paper flagged: {bare}");
        assert!(share(&ink, 110..180, 20..280, SURE) < 0.0005);
    }

    #[test]
    fn on_smooth_paper_a_pale_wash_is_sure_ink() {
        let (m, inside) = sheet(0.5);
        let ink = find(&m, &inside, 1200.0, &ScanInkParams::default()).unwrap();
        assert!(share(&ink, 203..227, 50..250, SURE) > 0.95);
        assert!(share(&ink, 110..180, 20..280, PALE) < 0.01);
    }
}
