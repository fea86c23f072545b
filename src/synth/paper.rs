//! The sheet's own texture, from smooth to heavily grained: a fine grain, a mottle a few
//! millimetres across, and fibres. It is a function of the position on the paper, so the video
//! and the scan see the same sheet, each at its own resolution (a coarse pixel averages the grain
//! away, as a camera does).

use noise::{NoiseFn, Perlin};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::preset::PAPER_MM;

/// What kind of paper a capture is painted on.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperPlan {
    /// Grain: the standard deviation of the brightness of 0.2 mm spots, as a share of the
    /// paper's brightness (0.03 is about 7 grey levels on a 220 paper).
    pub grain: f64,
    /// Mottle: the amplitude of a cloudy variation, as a share of the brightness…
    pub mottle: f64,
    /// …whose blobs are about this many millimetres across.
    pub mottle_mm: f64,
    /// Fibres per square centimetre…
    pub fibres: f64,
    /// …each darkening the paper under it by this share.
    pub fibre_dark: f64,
}

impl PaperPlan {
    /// Machine-made, smooth paper: the kind a renderer draws by default.
    #[must_use]
    pub fn smooth() -> Self {
        Self {
            grain: 0.003,
            mottle: 0.012,
            mottle_mm: 1.5,
            fibres: 0.0,
            fibre_dark: 0.0,
        }
    }

    /// A paper drawn from the whole range, smooth to heavily grained (log-uniform, so smooth
    /// and rough papers come up about as often).
    pub fn draw(rng: &mut impl Rng) -> Self {
        let log = |rng: &mut dyn rand::RngCore, lo: f64, hi: f64| -> f64 {
            (rng.random_range(lo.ln()..hi.ln())).exp()
        };
        Self {
            grain: log(rng, 0.002, 0.035),
            mottle: log(rng, 0.004, 0.03),
            mottle_mm: rng.random_range(2.0..8.0),
            fibres: if rng.random_bool(0.6) {
                rng.random_range(0.05..0.8)
            } else {
                0.0
            },
            fibre_dark: rng.random_range(0.02..0.1),
        }
    }
}

/// One fibre: a short curved thread lying in the paper.
#[derive(Clone, Debug)]
struct Fibre {
    points: Vec<(f64, f64)>,
    width_mm: f64,
    dark: f64,
}

/// A sheet's texture, ready to be sampled at any resolution.
pub struct PaperTexture {
    plan: PaperPlan,
    mottle: Perlin,
    seed: u32,
    fibres: Vec<Fibre>,
}

impl PaperTexture {
    #[must_use]
    pub fn new(plan: &PaperPlan, seed: u32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(u64::from(seed) ^ 0xF1B3E);
        let count = (plan.fibres * PAPER_MM.0 * PAPER_MM.1 / 100.0).round() as usize;
        let fibres = (0..count)
            .map(|_| {
                let (mut x, mut y) = (
                    rng.random_range(0.0..PAPER_MM.0),
                    rng.random_range(0.0..PAPER_MM.1),
                );
                let len: f64 = rng.random_range(2.0..18.0);
                let mut dir: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                let steps = (len / 0.5).ceil() as usize;
                let mut points = Vec::with_capacity(steps + 1);
                points.push((x, y));
                for _ in 0..steps {
                    dir += rng.random_range(-0.25..0.25);
                    x += 0.5 * dir.cos();
                    y += 0.5 * dir.sin();
                    points.push((x, y));
                }
                Fibre {
                    points,
                    width_mm: rng.random_range(0.06..0.2),
                    dark: plan.fibre_dark * rng.random_range(0.5..1.0),
                }
            })
            .collect();
        Self {
            plan: plan.clone(),
            mottle: Perlin::new(seed.wrapping_add(911)),
            seed,
            fibres,
        }
    }

    /// The paper's brightness (about 1) at every pixel of a `w`×`h` canvas of `k` px per mm,
    /// pixel `(i, j)` centred at `((i + ½)/k, (j + ½)/k)` mm.
    #[must_use]
    pub fn canvas(&self, k: f64, w: usize, h: usize) -> Vec<f32> {
        let p = &self.plan;
        // A pixel of pitch 1/k mm averages (pitch / 0.2 mm)² grain spots.
        let grain = p.grain * (0.2 * k).min(1.0);
        let s = p.mottle_mm.max(0.1);
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let (u, v) = ((x as f64 + 0.5) / k, (y as f64 + 0.5) / k);
                let m = 0.7 * self.mottle.get([u / s, v / s])
                    + 0.3 * self.mottle.get([u / (s * 0.4) + 17.0, v / (s * 0.4)]);
                let g = normal(self.seed, x as u32, y as u32, k.to_bits() as u32);
                out.push((1.0 + p.mottle * m + grain * g) as f32);
            }
        }
        for f in &self.fibres {
            // A thread thinner than a pixel darkens it in proportion to the share it covers.
            let cover = (f.width_mm * k).min(1.0);
            for pair in f.points.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                let len_px = (b.0 - a.0).hypot(b.1 - a.1) * k;
                let n = (len_px * 2.0).ceil().max(1.0) as usize;
                let step = len_px / n as f64;
                for t in 0..n {
                    let q = t as f64 / n as f64;
                    let (cx, cy) = ((a.0 + (b.0 - a.0) * q) * k, (a.1 + (b.1 - a.1) * q) * k);
                    if cx < 0.0 || cy < 0.0 || cx as usize >= w || cy as usize >= h {
                        continue;
                    }
                    let i = cy as usize * w + cx as usize;
                    out[i] *= (1.0 - f.dark * cover * step).max(0.0) as f32;
                }
            }
        }
        out
    }
}

/// A standard normal deviate that depends only on its arguments (a hash, Box–Muller).
fn normal(seed: u32, x: u32, y: u32, salt: u32) -> f64 {
    let h = |n: u64| {
        let mut z = n.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let base =
        (u64::from(seed) << 32) ^ (u64::from(x) << 16) ^ u64::from(y) ^ (u64::from(salt) << 48);
    let (a, b) = (h(base), h(base ^ 0xA5A5_A5A5));
    let u1 = ((a >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let u2 = (b >> 11) as f64 / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spread(v: &[f32]) -> f64 {
        let n = v.len() as f64;
        let mean = v.iter().map(|x| f64::from(*x)).sum::<f64>() / n;
        (v.iter()
            .map(|x| (f64::from(*x) - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }

    #[test]
    fn grained_paper_varies_more_than_smooth_and_less_at_coarse_pixels() {
        let rough = PaperPlan {
            grain: 0.03,
            mottle: 0.0,
            mottle_mm: 4.0,
            fibres: 0.0,
            fibre_dark: 0.0,
        };
        let fine = PaperTexture::new(&rough, 1).canvas(5.0, 200, 200);
        let coarse = PaperTexture::new(&rough, 1).canvas(1.6, 200, 200);
        let smooth = PaperTexture::new(&PaperPlan::smooth(), 1).canvas(5.0, 200, 200);
        let (f, c, s) = (spread(&fine), spread(&coarse), spread(&smooth));
        assert!((f - 0.03).abs() < 0.004, "{f}");
        assert!(c < f * 0.5, "{c} vs {f}");
        assert!(s < f * 0.5, "{s} vs {f}");
    }

    #[test]
    fn the_same_seed_is_the_same_sheet() {
        let p = PaperPlan {
            fibres: 0.5,
            ..PaperPlan::smooth()
        };
        assert_eq!(
            PaperTexture::new(&p, 3).canvas(2.0, 50, 50),
            PaperTexture::new(&p, 3).canvas(2.0, 50, 50)
        );
    }
}
