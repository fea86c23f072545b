//! Brush strokes: a Bézier path with a width profile, rasterised by stamping antialiased dabs
//! along it. Each pixel keeps its ink density and the moment (0–1 along the stroke) the brush
//! first reached it, which is what lets the video reveal the stroke progressively and the truth
//! know exactly when every pixel was painted. Pure Rust, so it is testable on tiny canvases.

use noise::{NoiseFn, Perlin};

/// A point on the paper, in millimetres from its top-left corner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mm {
    pub x: f64,
    pub y: f64,
}

impl Mm {
    #[must_use]
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    pub(crate) fn lerp(self, o: Self, t: f64) -> Self {
        Self::new(self.x + (o.x - self.x) * t, self.y + (o.y - self.y) * t)
    }
    #[must_use]
    pub fn dist(self, o: Self) -> f64 {
        (self.x - o.x).hypot(self.y - o.y)
    }
}

/// How the stroke's width varies from its start to its end.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Profile {
    /// Thin at both ends, widest a third of the way: an orchid or bamboo leaf.
    Leaf,
    /// Narrow at the start, round and full at the end: a petal pressed from its base.
    Petal,
    /// Even width with slightly swollen ends: a bamboo stalk segment between knots.
    Stalk,
    /// Pressure that rises and falls: a calligraphic or stem stroke.
    Line,
}

impl Profile {
    /// Relative width (0–1) at `s` along the stroke.
    #[must_use]
    pub fn width_at(self, s: f64) -> f64 {
        let s = s.clamp(0.0, 1.0);
        match self {
            Self::Leaf => {
                // Rises fast from the base, tapers slowly to a sharp tip.
                let rise = (s / 0.3).min(1.0);
                let fall = ((1.0 - s) / 0.7).min(1.0);
                (rise.sqrt() * fall.powf(0.8)).max(0.06)
            }
            // Peaks at s = 0.6, where 0.6^0.45 · 0.4^0.3 ≈ 0.604.
            Self::Petal => (s.powf(0.45) * (1.0 - s).max(0.0).powf(0.3) / 0.604).max(0.15),
            Self::Stalk => {
                let edge = (s.min(1.0 - s) / 0.08).min(1.0);
                0.88 + 0.12 * (1.0 - edge) + 0.02 * (s * 9.0).sin()
            }
            Self::Line => 0.55 + 0.45 * (std::f64::consts::PI * s).sin().powf(0.7),
        }
    }
}

/// Per-channel exponents on ink transmittance (B, G, R): sumi ink is a cool black.
pub const INK_TINT: [f32; 3] = [0.93, 1.0, 1.06];

/// What lays the mark down.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tool {
    /// A brush drawn along the path.
    Brush,
    /// A seal pressed once, centred on the path's middle, `width_mm` a side (or across), with
    /// characters carved out of it.
    Seal { round: bool },
    /// A drop fallen from the loaded brush: a blot `width_mm` across, centred on the path's
    /// middle, with a ragged edge where it splashed; it lands all at once.
    Drop,
}

/// One brush stroke (or seal impression) on the paper.
#[derive(Clone, Debug, PartialEq)]
pub struct Stroke {
    /// Cubic Bézier control points, in paper millimetres; painted from the first to the last.
    pub path: [Mm; 4],
    /// Width at the profile's widest, in millimetres.
    pub width_mm: f64,
    pub profile: Profile,
    /// Ink density at the stroke's heart, 0 (none) to 1 (opaque black); pale ink is ~0.3.
    pub density: f64,
    /// How much the brush runs dry toward the end (white streaks), 0–1.
    pub dryness: f64,
    /// Seeds the stroke's own texture.
    pub seed: u32,
    pub tool: Tool,
    /// Per-channel exponents (B, G, R) on the transmittance `1 − density`: [`INK_TINT`] for
    /// sumi ink; a red seal paste absorbs little red.
    pub tint: [f32; 3],
}

impl Stroke {
    /// The point at parameter `t` of the Bézier.
    #[must_use]
    pub fn bezier(&self, t: f64) -> Mm {
        let [a, b, c, d] = self.path;
        let ab = a.lerp(b, t);
        let bc = b.lerp(c, t);
        let cd = c.lerp(d, t);
        ab.lerp(bc, t).lerp(bc.lerp(cd, t), t)
    }

    /// The path as `n + 1` points evenly spaced in arc length, with their arc-length fraction.
    #[must_use]
    pub fn samples(&self, n: usize) -> Vec<(Mm, f64)> {
        const DENSE: usize = 512;
        let dense: Vec<Mm> = (0..=DENSE)
            .map(|i| self.bezier(i as f64 / DENSE as f64))
            .collect();
        let mut cum = vec![0.0];
        for w in dense.windows(2) {
            cum.push(cum.last().copied().unwrap_or(0.0) + w[0].dist(w[1]));
        }
        let total = cum.last().copied().unwrap_or(0.0).max(1e-9);
        let mut out = Vec::with_capacity(n + 1);
        let mut j = 0;
        for i in 0..=n {
            let target = total * i as f64 / n.max(1) as f64;
            while j + 1 < DENSE && cum[j + 1] < target {
                j += 1;
            }
            let seg = (cum[j + 1] - cum[j]).max(1e-12);
            let t = ((target - cum[j]) / seg).clamp(0.0, 1.0);
            out.push((dense[j].lerp(dense[j + 1], t), target / total));
        }
        out
    }

    /// Length of the path in millimetres.
    #[must_use]
    pub fn length_mm(&self) -> f64 {
        let s = self.samples(64);
        s.windows(2).map(|w| w[0].0.dist(w[1].0)).sum()
    }

    /// The start and end points.
    #[must_use]
    pub fn ends(&self) -> (Mm, Mm) {
        (self.path[0], self.path[3])
    }

    /// Rasterises the stroke at `px_per_mm`, with pixel `(i, j)`'s centre at `((i + 0.5) / k,
    /// (j + 0.5) / k)` mm, clipped to a `width`×`height` canvas.
    #[must_use]
    pub fn rasterise(&self, px_per_mm: f64, width: usize, height: usize) -> StrokeRaster {
        match self.tool {
            Tool::Seal { round } => return self.press(round, px_per_mm, width, height),
            Tool::Drop => return self.blot(px_per_mm, width, height),
            Tool::Brush => {}
        }
        let k = px_per_mm;
        let len_px = self.length_mm() * k;
        let steps = ((len_px / 0.35).ceil() as usize).max(2);
        let pts = self.samples(steps);
        let max_r = self.width_mm * 0.5 * k + 2.0;
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for (p, _) in &pts {
            x0 = x0.min(p.x * k - max_r);
            y0 = y0.min(p.y * k - max_r);
            x1 = x1.max(p.x * k + max_r);
            y1 = y1.max(p.y * k + max_r);
        }
        let bx0 = (x0.floor().max(0.0) as usize).min(width);
        let by0 = (y0.floor().max(0.0) as usize).min(height);
        let bx1 = (x1.ceil().max(0.0) as usize + 1).min(width);
        let by1 = (y1.ceil().max(0.0) as usize + 1).min(height);
        let (bw, bh) = (bx1.saturating_sub(bx0), by1.saturating_sub(by0));
        let mut density = vec![0f32; bw * bh];
        let mut arrival = vec![f32::INFINITY; bw * bh];

        let grain = Perlin::new(self.seed);
        let streaks = Perlin::new(self.seed.wrapping_add(7919));
        for (i, &(c, s)) in pts.iter().enumerate() {
            let r = self.width_mm * 0.5 * self.profile.width_at(s) * k;
            let r = r.max(0.6);
            let prev = pts[i.saturating_sub(1)].0;
            let next = pts[(i + 1).min(pts.len() - 1)].0;
            let (tx, ty) = (next.x - prev.x, next.y - prev.y);
            let tl = tx.hypot(ty).max(1e-9);
            let (nx, ny) = (-ty / tl, tx / tl);
            let dry = self.dryness * smoothstep(0.55, 1.0, s);
            let (cx, cy) = (c.x * k, c.y * k);
            let px0 = ((cx - r - 1.0).floor().max(bx0 as f64) as usize).max(bx0);
            let py0 = ((cy - r - 1.0).floor().max(by0 as f64) as usize).max(by0);
            let px1 = ((cx + r + 1.0).ceil() as usize).min(bx1);
            let py1 = ((cy + r + 1.0).ceil() as usize).min(by1);
            for py in py0..py1 {
                for px in px0..px1 {
                    let (fx, fy) = (px as f64 + 0.5, py as f64 + 0.5);
                    let d = (fx - cx).hypot(fy - cy);
                    let coverage = (r + 0.5 - d).clamp(0.0, 1.0);
                    if coverage <= 0.0 {
                        continue;
                    }
                    let idx = (py - by0) * bw + (px - bx0);
                    if coverage > 0.5 && arrival[idx].is_infinite() {
                        arrival[idx] = s as f32;
                    }
                    let rho = (d / r).min(1.0);
                    let (mx, my) = (fx / k, fy / k);
                    let mut v = self.density * (0.86 + 0.14 * rho * rho);
                    v *= 1.0 - 0.12 * (grain.get([mx / 2.5, my / 2.5]) * 0.5 + 0.5);
                    if dry > 0.0 {
                        let off = ((fx - cx) * nx + (fy - cy) * ny) / r;
                        let st = streaks.get([off * 3.5, s * 1.5]);
                        if st > 0.1 {
                            v *= 1.0 - dry * 0.8;
                        }
                    }
                    let v = (v * coverage) as f32;
                    if v > density[idx] {
                        density[idx] = v;
                    }
                }
            }
        }
        StrokeRaster {
            x0: bx0,
            y0: by0,
            width: bw,
            height: bh,
            density,
            arrival,
            tint: self.tint,
        }
    }

    /// A seal's impression: a square or disc of paste, mottled where the paste ran thin, with
    /// a few strokes of characters carved out (paper shows through them) inside a solid rim.
    /// It arrives as the seal is rocked across, from its left edge to its right.
    fn press(&self, round: bool, k: f64, width: usize, height: usize) -> StrokeRaster {
        let c = self.bezier(0.5);
        let (d0, d1) = (self.path[0], self.path[3]);
        let turn = (d1.y - d0.y).atan2(d1.x - d0.x);
        let (sn, cs) = turn.sin_cos();
        let half = self.width_mm / 2.0;
        let reach = half * std::f64::consts::SQRT_2 + 1.0 / k + 0.5;
        // The carved strokes: segments in the seal's own frame (mm from its centre), inside
        // the rim, drawn from the stroke's seed.
        let mut state = u64::from(self.seed) | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let rim = (0.14 * half).max(0.8);
        let inner = half - rim * 1.6;
        let cut_w = (0.07 * self.width_mm).max(0.5);
        let carved: Vec<((f64, f64), (f64, f64))> = (0..3 + (next() * 3.0) as usize)
            .map(|_| {
                let mut p = || (inner * (2.0 * next() - 1.0), inner * (2.0 * next() - 1.0));
                let (a, mut b) = (p(), p());
                // Carved strokes run mostly across or down, as characters do.
                if next() < 0.5 {
                    b.1 = a.1 + (b.1 - a.1) * 0.15;
                } else {
                    b.0 = a.0 + (b.0 - a.0) * 0.15;
                }
                (a, b)
            })
            .collect();
        let mottle = Perlin::new(self.seed.wrapping_add(31));
        self.stamp(c, reach, k, (width, height), |mx, my| {
            let (dx, dy) = (mx - c.x, my - c.y);
            let (u, v) = (cs * dx + sn * dy, -sn * dx + cs * dy);
            // Distance inside the outline, mm (negative outside).
            let inside = if round {
                half - u.hypot(v)
            } else {
                half - u.abs().max(v.abs())
            };
            let coverage = (inside * k + 0.5).clamp(0.0, 1.0);
            if coverage <= 0.0 {
                return None;
            }
            let cut = carved
                .iter()
                .map(|&(a, b)| segment_distance((u, v), a, b))
                .fold(f64::MAX, f64::min);
            let carve = ((cut - cut_w / 2.0) * k + 0.5).clamp(0.0, 1.0);
            let thin = mottle.get([mx / 1.3, my / 1.3]) * 0.5 + 0.5;
            let v = self.density * (1.0 - 0.22 * thin) * coverage * carve;
            Some((v as f32, ((u / self.width_mm + 0.5).clamp(0.0, 1.0)) as f32))
        })
    }

    /// Rasterises a mark centred on `c` (mm) that reaches `reach` mm from it, at `k` px per
    /// mm on a `width`×`height` canvas: `at(x, y)` (a pixel centre, mm) gives its density and
    /// arrival, or `None` off the mark.
    fn stamp(
        &self,
        c: Mm,
        reach: f64,
        k: f64,
        (width, height): (usize, usize),
        at: impl Fn(f64, f64) -> Option<(f32, f32)>,
    ) -> StrokeRaster {
        let bx0 = (((c.x - reach) * k).floor().max(0.0) as usize).min(width);
        let by0 = (((c.y - reach) * k).floor().max(0.0) as usize).min(height);
        let bx1 = ((((c.x + reach) * k).ceil().max(0.0)) as usize + 1).min(width);
        let by1 = ((((c.y + reach) * k).ceil().max(0.0)) as usize + 1).min(height);
        let (bw, bh) = (bx1.saturating_sub(bx0), by1.saturating_sub(by0));
        let mut density = vec![0f32; bw * bh];
        let mut arrival = vec![f32::INFINITY; bw * bh];
        let px = 1.0 / k;
        for y in 0..bh {
            for x in 0..bw {
                let (mx, my) = (
                    (bx0 + x) as f64 * px + px / 2.0,
                    (by0 + y) as f64 * px + px / 2.0,
                );
                if let Some((d, a)) = at(mx, my) {
                    density[y * bw + x] = d;
                    arrival[y * bw + x] = a;
                }
            }
        }
        StrokeRaster {
            x0: bx0,
            y0: by0,
            width: bw,
            height: bh,
            density,
            arrival,
            tint: self.tint,
        }
    }
}

impl Stroke {
    /// A drop's blot: a disc whose edge wanders by up to a fifth of its radius (the splash),
    /// a little darker at its rim where the ink pooled as it dried; every pixel arrives at once.
    fn blot(&self, k: f64, width: usize, height: usize) -> StrokeRaster {
        let c = self.bezier(0.5);
        let r = self.width_mm / 2.0;
        let edge = Perlin::new(self.seed);
        self.stamp(c, r * 1.25 + 1.0 / k + 0.5, k, (width, height), |mx, my| {
            let (dx, dy) = (mx - c.x, my - c.y);
            let angle = dy.atan2(dx);
            let ragged = r * (1.0 + 0.2 * edge.get([angle.cos() * 1.7, angle.sin() * 1.7]));
            let d = dx.hypot(dy);
            let coverage = ((ragged - d) * k + 0.5).clamp(0.0, 1.0);
            if coverage <= 0.0 {
                return None;
            }
            let rho = (d / ragged).min(1.0);
            Some((
                (self.density * (0.88 + 0.12 * rho * rho) * coverage) as f32,
                0.0,
            ))
        })
    }

    /// How far `p` lies outside the stroke's ink, mm (negative inside): near enough for
    /// placing a drop on bare paper or on the stroke's edge.
    #[must_use]
    pub fn clearance(&self, p: Mm) -> f64 {
        match self.tool {
            Tool::Brush => self
                .samples(96)
                .iter()
                .map(|&(c, s)| c.dist(p) - self.width_mm / 2.0 * self.profile.width_at(s))
                .fold(f64::INFINITY, f64::min),
            // A seal's square reaches √2 of its half side; a drop's ragged edge 1.2 of its radius.
            Tool::Seal { .. } => {
                self.bezier(0.5).dist(p) - self.width_mm / 2.0 * std::f64::consts::SQRT_2
            }
            Tool::Drop => self.bezier(0.5).dist(p) - self.width_mm / 2.0 * 1.2,
        }
    }
}

/// Distance from `p` to the segment `a`–`b`.
fn segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let l2 = (dx * dx + dy * dy).max(1e-12);
    let t = (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0);
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A stroke rasterised into the box `x0, y0, width, height` of a canvas.
#[derive(Clone, Debug)]
pub struct StrokeRaster {
    pub x0: usize,
    pub y0: usize,
    pub width: usize,
    pub height: usize,
    /// Ink density per pixel, 0–1.
    pub density: Vec<f32>,
    /// Fraction of the stroke (0–1) at which the brush first covered the pixel; infinite where
    /// it never did.
    pub arrival: Vec<f32>,
    /// The stroke's [`Stroke::tint`].
    pub tint: [f32; 3],
}

impl StrokeRaster {
    /// The share of light of each channel (B, G, R) that `density` of this ink lets through.
    #[must_use]
    pub fn transmits(&self, density: f32) -> [f32; 3] {
        let t = (1.0 - density).max(0.0);
        self.tint.map(|e| t.powf(e))
    }
}

impl StrokeRaster {
    /// Canvas pixels whose density reaches `min_density`, as `(x, y, density, arrival)`.
    pub fn inked(&self, min_density: f32) -> impl Iterator<Item = (usize, usize, f32, f32)> + '_ {
        self.density
            .iter()
            .zip(&self.arrival)
            .enumerate()
            .filter(move |(_, (d, _))| **d >= min_density)
            .map(move |(i, (d, a))| {
                // A pixel covered only by dab fringes gets the stroke's end as its arrival.
                let a = if a.is_finite() { *a } else { 1.0 };
                (self.x0 + i % self.width, self.y0 + i / self.width, *d, a)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(density: f64) -> Stroke {
        Stroke {
            path: [
                Mm::new(2.0, 5.0),
                Mm::new(6.0, 5.0),
                Mm::new(14.0, 5.0),
                Mm::new(18.0, 5.0),
            ],
            width_mm: 4.0,
            profile: Profile::Stalk,
            density,
            dryness: 0.0,
            seed: 1,
            tool: Tool::Brush,
            tint: INK_TINT,
        }
    }

    #[test]
    fn samples_are_even_in_arc_length() {
        let s = line(0.9).samples(16);
        assert_eq!(s.len(), 17);
        for w in s.windows(2) {
            assert!((w[0].0.dist(w[1].0) - 1.0).abs() < 1e-3, "{w:?}");
        }
        assert!((s[16].1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_straight_stroke_covers_its_width_and_arrives_in_order() {
        let r = line(0.9).rasterise(2.0, 40, 20);
        let at = |x: usize, y: usize| {
            let i = (y - r.y0) * r.width + (x - r.x0);
            (r.density[i], r.arrival[i])
        };
        // Centre line (y = 5 mm = pixel 9.5) is inked all along, and arrival grows with x.
        let (d_start, a_start) = at(6, 10);
        let (d_end, a_end) = at(34, 10);
        assert!(d_start > 0.6 && d_end > 0.6, "{d_start} {d_end}");
        // The brush reaches a pixel one radius (~2 mm of 16) before its centre passes it.
        assert!(
            a_start < 0.15 && a_end > 0.75 && a_end < 0.9,
            "{a_start} {a_end}"
        );
        // 4 mm wide (~7 px at the stalk profile's 0.88): row 12 (2.5 px off the centre line at
        // y = 10 px) is ink, row 16 (6.5 px off) is paper.
        assert!(at(20, 12).0 > 0.5);
        assert!(at(20, 16).0 < 0.01);
    }

    #[test]
    fn leaf_profile_is_pointed_at_both_ends_and_widest_early() {
        let p = Profile::Leaf;
        assert!(p.width_at(0.0) < 0.1 && p.width_at(1.0) < 0.1);
        let widest = (0..=100)
            .map(|i| (i, p.width_at(f64::from(i) / 100.0)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!((20..=40).contains(&widest.0), "{widest:?}");
    }

    #[test]
    fn a_seal_is_a_square_of_paste_with_carved_strokes_pressed_at_once() {
        let seal = Stroke {
            path: [
                Mm::new(9.5, 10.0),
                Mm::new(9.8, 10.0),
                Mm::new(10.2, 10.0),
                Mm::new(10.5, 10.0),
            ],
            width_mm: 12.0,
            tool: Tool::Seal { round: false },
            tint: [1.0, 1.0, 0.1],
            ..line(0.85)
        };
        let r = seal.rasterise(4.0, 80, 80);
        let inked: Vec<_> = r.inked(0.05).collect();
        // 12 mm a side at 4 px/mm is 2304 px; the carving takes some of it.
        assert!((1400..2350).contains(&inked.len()), "{}", inked.len());
        let centre = |x: usize, y: usize| {
            (x as f64 / 4.0 - 10.0)
                .abs()
                .max((y as f64 / 4.0 - 10.0).abs())
        };
        assert!(inked.iter().all(|&(x, y, _, _)| centre(x, y) <= 6.3));
        assert!(inked.iter().all(|&(_, _, _, a)| (0.0..=1.0).contains(&a)));
        // Red light passes the paste, green is absorbed.
        let t = r.transmits(0.85);
        assert!(t[2] > 0.8 && t[1] < 0.2, "{t:?}");
    }

    #[test]
    fn raster_is_clipped_to_the_canvas() {
        let r = line(0.9).rasterise(2.0, 10, 10);
        assert!(r.x0 + r.width <= 10 && r.y0 + r.height <= 10);
    }
}
