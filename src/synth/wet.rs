//! Wet ink: ink that lands darker than it dries and whose edge bleeds into the paper.
//!
//! A wet capture ([`Wet`], drawn by [`soak`]: the `wet` preset, or `--wet` on any preset) does
//! two things to every brush stroke, the same at every resolution because both are functions
//! of paper millimetres:
//! - **Bleed** ([`bleed`]): around the brush's footprint the ink creeps `bleed_mm` into the
//!   paper (a feathered edge whose reach varies along the stroke, paler than the core and
//!   fading to nothing). The bleed reaches a pixel `spread_s · u²` seconds after the ink beside
//!   it landed (`u`: its share of the bleed's reach; a spreading stain slows as it grows). The
//!   scan and the truth masks hold the bleed: it is the element's dry ink. Its arrival is
//!   encoded in the raster as a stroke fraction past the source pixel's, which may exceed 1.
//! - **Drying** ([`events`]): ink lands with its density (the share of the paper's light it
//!   takes) raised by `1 / (1 − lighten)` (at most [`WET_MAX`]), and loses that extra over
//!   `dry_s` seconds, fast at first
//!   (the wetness falls as `(1 − τ / dry_s)²`), in [`DRYING_STEPS`] steps of equal density.
//!   The scan shows the dry ink.
//!
//! Seals are pressed in paste, which neither bleeds nor dries lighter.

use noise::{NoiseFn, Perlin};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::preset::Plan;
use super::stroke::{Stroke, StrokeRaster, Tool};

/// How wet a capture's ink is: recorded as drawn in `truth.json` (`wet`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wet {
    /// The share of its depth (density: the share of the paper's light it takes) the ink
    /// loses as it dries (0.10–0.35): the dry ink's density is `1 − lighten` of the wet
    /// ink's, which is at most [`WET_MAX`].
    pub lighten: f64,
    /// Seconds from the ink landing to its being dry (2–12).
    pub dry_s: f64,
    /// How far the edge bleeds into the paper, mm (1–3): the reach along most of the edge,
    /// which varies by ±25 % along it.
    pub bleed_mm: f64,
    /// The bleed reaches its full width this many seconds after the ink lands (0.3–1.5).
    pub spread_s: f64,
    /// The bleed's density just outside the brush's footprint, as a share of the ink's there
    /// (0.35–0.6); it fades to nothing at the bleed's reach.
    pub bleed_tone: f64,
}

/// Drying is rendered in this many steps of equal density: a step is at most 0.015 of
/// density (`(WET_MAX − 0.64) / 24`, the most any ink lightens), 3 grey levels of the paper's
/// ~220.
pub const DRYING_STEPS: usize = 24;

/// Makes `plan`'s ink wet, drawn from a stream of its own (the painting stays what its preset
/// made it): lightening 10–35 %, drying 2–12 s, bleed 1–3 mm over 0.3–1.5 s, bleed tone
/// 0.35–0.6.
pub fn soak(plan: &mut Plan) {
    let mut rng =
        ChaCha8Rng::seed_from_u64(plan.seed ^ super::preset::hash(plan.preset) ^ 0x3E7_1A4C);
    plan.wet = Some(Wet {
        lighten: rng.random_range(0.10..0.35),
        dry_s: rng.random_range(2.0..12.0),
        bleed_mm: rng.random_range(1.0..3.0),
        spread_s: rng.random_range(0.3..1.5),
        bleed_tone: rng.random_range(0.35..0.6),
    });
}

/// Whether `stroke` is laid in wet ink under `wet` (a seal's paste never is).
fn soaks(wet: Option<&Wet>, stroke: &Stroke) -> Option<Wet> {
    wet.filter(|_| stroke.tool == Tool::Brush).copied()
}

/// Every stroke of `plan` (and its drops, [`Plan::strokes`]) rasterised at `k` px/mm on a `width`×`height` canvas, with its bleed
/// when the plan is wet. `times` are the strokes' (start, end) seconds (the timeline's).
#[must_use]
pub fn rasterise(
    plan: &Plan,
    times: &[(f64, f64)],
    k: f64,
    width: usize,
    height: usize,
) -> Vec<StrokeRaster> {
    plan.strokes()
        .zip(times)
        .map(|(s, &(t0, t1))| {
            let r = s.rasterise(k, width, height);
            match soaks(plan.wet.as_ref(), s) {
                Some(w) => bleed(s, &r, &w, k, (width, height), t1 - t0),
                None => r,
            }
        })
        .collect()
}

/// `r` (the raster of `stroke` at `k` px/mm) with the bleed of `wet` around it, on a canvas of
/// `size`; the stroke takes `duration` seconds to paint (the bleed's delay is stored as a
/// fraction of it added to its source's arrival).
#[must_use]
pub fn bleed(
    stroke: &Stroke,
    r: &StrokeRaster,
    wet: &Wet,
    k: f64,
    (width, height): (usize, usize),
    duration: f64,
) -> StrokeRaster {
    let reach = wet.bleed_mm * 1.25;
    let m = (reach * k).ceil() as usize + 2;
    let x0 = r.x0.saturating_sub(m);
    let y0 = r.y0.saturating_sub(m);
    let x1 = (r.x0 + r.width + m).min(width);
    let y1 = (r.y0 + r.height + m).min(height);
    let (bw, bh) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
    let mut density = vec![0f32; bw * bh];
    let mut arrival = vec![f32::INFINITY; bw * bh];
    for y in 0..r.height {
        for x in 0..r.width {
            let (i, o) = (y * r.width + x, (y + r.y0 - y0) * bw + x + r.x0 - x0);
            density[o] = r.density[i];
            arrival[o] = r.arrival[i];
        }
    }
    let source = nearest(&arrival, bw, bh);
    let edge = Perlin::new(stroke.seed.wrapping_add(0x0B1E));
    let mottle = Perlin::new(stroke.seed.wrapping_add(0x0B1F));
    let unit = |p: &Perlin, x: f64, y: f64| p.get([x, y]) * 0.5 + 0.5;
    let per_s = 1.0 / duration.max(1e-6);
    let mut out_density = density.clone();
    let mut out_arrival = arrival.clone();
    for y in 0..bh {
        for x in 0..bw {
            let o = y * bw + x;
            if arrival[o].is_finite() {
                continue;
            }
            let Some(s) = source[o] else { continue };
            let s = s as usize;
            let d = ((x as f64 - (s % bw) as f64).hypot(y as f64 - (s / bw) as f64)) / k;
            let (mx, my) = ((x0 + x) as f64 / k, (y0 + y) as f64 / k);
            let w = wet.bleed_mm * (0.75 + 0.5 * unit(&edge, mx / 1.8, my / 1.8));
            let u = d / w;
            if u >= 1.0 {
                continue;
            }
            let b = f64::from(density[s])
                * wet.bleed_tone
                * (1.0 - u).powf(1.5)
                * (0.85 + 0.3 * unit(&mottle, mx / 0.6, my / 0.6));
            let b = b.min(0.98) as f32;
            if b > out_density[o] {
                out_density[o] = b;
            }
            if out_density[o] > 0.0 {
                out_arrival[o] = arrival[s] + (wet.spread_s * u * u * per_s) as f32;
            }
        }
    }
    StrokeRaster {
        x0,
        y0,
        width: bw,
        height: bh,
        density: out_density,
        arrival: out_arrival,
        tint: r.tint,
    }
}

/// Per pixel of a `w`×`h` box, the nearest pixel with a finite arrival (the brush's
/// footprint), by two passes that carry each neighbour's nearest source on (exact to a
/// fraction of a pixel, which the bleed's feathering hides).
fn nearest(arrival: &[f32], w: usize, h: usize) -> Vec<Option<u32>> {
    let mut src: Vec<Option<u32>> = arrival
        .iter()
        .enumerate()
        .map(|(i, a)| a.is_finite().then_some(i as u32))
        .collect();
    let d2 = |i: usize, s: u32| {
        let s = s as usize;
        let (dx, dy) = (
            (i % w) as i64 - (s % w) as i64,
            (i / w) as i64 - (s / w) as i64,
        );
        dx * dx + dy * dy
    };
    let relax = |i: usize, j: usize, src: &mut Vec<Option<u32>>| {
        if let Some(s) = src[j]
            && src[i].is_none_or(|c| d2(i, s) < d2(i, c))
        {
            src[i] = Some(s);
        }
    };
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if x > 0 {
                relax(i, i - 1, &mut src);
            }
            if y > 0 {
                relax(i, i - w, &mut src);
                if x > 0 {
                    relax(i, i - w - 1, &mut src);
                }
                if x + 1 < w {
                    relax(i, i - w + 1, &mut src);
                }
            }
        }
    }
    for y in (0..h).rev() {
        for x in (0..w).rev() {
            let i = y * w + x;
            if x + 1 < w {
                relax(i, i + 1, &mut src);
            }
            if y + 1 < h {
                relax(i, i + w, &mut src);
                if x + 1 < w {
                    relax(i, i + w + 1, &mut src);
                }
                if x > 0 {
                    relax(i, i + w - 1, &mut src);
                }
            }
        }
    }
    src
}

/// The video's darkenings of one stroke's raster `r`, painted from `t0` to `t1` s on a canvas
/// `width` px wide, as `(time, pixel, transmittance factor per channel)`: one as each pixel's
/// ink lands and, when `wet` applies to `stroke`, the drying steps that lighten it after.
pub fn events(
    wet: Option<&Wet>,
    stroke: &Stroke,
    r: &StrokeRaster,
    (t0, t1): (f64, f64),
    width: usize,
    out: &mut Vec<(f64, u32, [f32; 3])>,
) {
    let wet = soaks(wet, stroke);
    for (x, y, d, a) in r.inked(0.01) {
        let t = t0 + f64::from(a) * (t1 - t0);
        let i = (y * width + x) as u32;
        let dry = r.transmits(d);
        let Some(w) = wet else {
            out.push((t, i, dry));
            continue;
        };
        // The wet ink's extra density is lost in equal steps of density.
        let wet_d = wet_density(&w, d);
        let at = |s: usize| r.transmits(wet_d + (d - wet_d) * s as f32 / DRYING_STEPS as f32);
        out.push((t, i, at(0)));
        for s in 1..=DRYING_STEPS {
            // Wetness (1 − τ / dry_s)² falls to 1 − s / N at this τ.
            let tau = w.dry_s * (1.0 - (1.0 - s as f64 / DRYING_STEPS as f64).sqrt());
            let (before, after) = (at(s - 1), at(s));
            let step = std::array::from_fn(|c| after[c] / before[c].max(1e-6));
            out.push((t + tau, i, step));
        }
    }
}

/// The density of ink that dries to `dry` (0–1), as it lands: `dry / (1 − lighten)`, short
/// of [`WET_MAX`].
#[must_use]
pub fn wet_density(wet: &Wet, dry: f32) -> f32 {
    (dry / (1.0 - wet.lighten as f32)).min(WET_MAX).max(dry)
}

/// Wet ink is no denser than this: ink that dries nearly black lightens less than
/// [`Wet::lighten`] of its depth.
pub const WET_MAX: f32 = 0.985;

/// How wet the ink is at `tau` seconds after it landed: 1 as it lands, 0 once dry.
#[must_use]
pub fn wetness(wet: &Wet, tau: f64) -> f64 {
    (1.0 - (tau / wet.dry_s).clamp(0.0, 1.0)).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::stroke::{INK_TINT, Mm, Profile};

    fn stroke() -> Stroke {
        Stroke {
            path: [
                Mm::new(5.0, 10.0),
                Mm::new(10.0, 10.0),
                Mm::new(20.0, 10.0),
                Mm::new(25.0, 10.0),
            ],
            width_mm: 4.0,
            profile: Profile::Stalk,
            density: 0.8,
            dryness: 0.0,
            seed: 3,
            tool: Tool::Brush,
            tint: INK_TINT,
        }
    }

    const WET: Wet = Wet {
        lighten: 0.3,
        dry_s: 5.0,
        bleed_mm: 2.0,
        spread_s: 1.0,
        bleed_tone: 0.5,
    };

    #[test]
    fn the_bleed_is_paler_than_the_core_reaches_past_it_and_arrives_later() {
        let k = 4.0;
        let s = stroke();
        let r = s.rasterise(k, 200, 100);
        let b = bleed(&s, &r, &WET, k, (200, 100), 0.5);
        let at = |r: &StrokeRaster, x: usize, y: usize| {
            if x < r.x0 || y < r.y0 || x >= r.x0 + r.width || y >= r.y0 + r.height {
                return (0.0, f32::INFINITY);
            }
            let i = (y - r.y0) * r.width + (x - r.x0);
            (r.density[i], r.arrival[i])
        };
        // The stalk is ~3.5 mm wide about y = 10 mm: its edge is near y = 11.8 mm (47 px).
        let core = at(&b, 60, 40);
        assert_eq!(core, at(&r, 60, 40), "the footprint is unchanged");
        let (near, a_near) = at(&b, 60, 50);
        let (far, _) = at(&b, 60, 62);
        assert!(
            at(&r, 60, 50).0 < 0.01,
            "outside the stroke before the bleed"
        );
        assert!(near > 0.05 && near < core.0 * 0.6, "{near} vs {}", core.0);
        assert!(far < near, "{far} {near}");
        assert!(
            a_near > at(&b, 60, 46).1,
            "the bleed arrives after the ink beside it"
        );
        // Nothing beyond the widest reach (2 mm · 1.25 past the footprint).
        assert!(at(&b, 60, 47 + 11).0 < 0.01);
    }

    #[test]
    fn wet_ink_lands_darker_and_dries_to_the_scan_s_density() {
        let s = stroke();
        let r = s.rasterise(2.0, 100, 50);
        let mut ev = Vec::new();
        events(Some(&WET), &s, &r, (1.0, 1.5), 100, &mut ev);
        let (_, px, _) = ev[0];
        let mine: Vec<_> = ev.iter().filter(|e| e.1 == px).collect();
        assert_eq!(mine.len(), DRYING_STEPS + 1);
        let landed = mine[0].2[1];
        let dried: f32 = mine.iter().map(|e| e.2[1]).product();
        let (_, _, d, _) = r.inked(0.01).next().unwrap();
        let dry = r.transmits(d)[1];
        assert!(landed < dry, "{landed} {dry}");
        assert!((dried - dry).abs() < 1e-4, "{dried} {dry}");
        // Dry after dry_s, and most of the lightening in its first half.
        let last = mine.last().unwrap().0 - mine[0].0;
        assert!((last - WET.dry_s).abs() < 1e-9);
        assert!(wetness(&WET, WET.dry_s / 2.0) < 0.3);
        // A dry capture lands once.
        let mut dry_ev = Vec::new();
        events(None, &s, &r, (1.0, 1.5), 100, &mut dry_ev);
        assert_eq!(dry_ev.len() * (DRYING_STEPS + 1), ev.len());
    }
}
