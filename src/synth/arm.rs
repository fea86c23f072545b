//! A forearm and sleeve that rest low over the paper while a stroke is painted (the `arm`
//! preset, `sumie synth --arm`): a right-handed painter's forearm lies over the lower right of
//! the brush, turned toward where the stroke began, so the stroke's start and the fresh ink
//! around it are hidden while its end is painted, and stay hidden until the arm lifts away a
//! while after the stroke ends; the lamp's shadow of hand and arm comes and goes meanwhile.
//! Only the picture changes: the truth is when the brush laid each bit of ink.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::preset::{Plan, hash};
use super::stroke::Mm;
use super::timeline::{Timeline, Tip};
use super::video::{Piece, add};

/// How the arm rests, and the shadow's swings, drawn per seed ([`rest`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Arm {
    /// The sleeve's colour, BGR (the raised arm's too).
    pub sleeve: [f64; 3],
    /// The sleeve's width at the cuff, mm (at the elbow 1.3 times it).
    pub width_mm: f64,
    /// How high the cuff rests above the paper, mm…
    pub height_mm: f64,
    /// …and how much higher the elbow is.
    pub rise_mm: f64,
    /// From the brush tip to the cuff along the forearm, mm (the hand lies between).
    pub hand_mm: f64,
    /// How far the forearm reaches from the cuff to the elbow, mm.
    pub reach_mm: f64,
    /// The forearm's usual direction on the paper, radians from +x with y down the sheet
    /// (between 0 and π/2: to the lower right)…
    pub angle: f64,
    /// …and how far, at most, it turns toward where the stroke began, radians.
    pub swing: f64,
    /// How long the arm stays resting after a stroke ends, the brush just lifted, seconds
    /// (from a couple of frames to a second and a half).
    pub stay_s: f64,
    /// The shadow's strength swings between these (0 none, 1 black)…
    pub shadow_strength: (f64, f64),
    /// …its offset stretches by up to this share of the hand's…
    pub shadow_stretch: f64,
    /// …over this period, seconds (a cloud, the painter's head, a lamp that sways).
    pub shadow_period_s: f64,
    pub shadow_phase: f64,
}

/// The arm settles onto the paper (or lifts off it) over this long, seconds.
pub const SETTLE_S: f64 = 0.25;
/// The brush is lifted this high while the arm stays resting, mm.
pub const LIFTED_MM: f64 = 4.0;

/// Rests the painter's arm on the paper as `plan` is painted, in a sleeve of a colour drawn
/// with the amounts, from a stream of the plan's own, so the painting stays what its preset
/// made it.
pub fn rest(plan: &mut Plan) {
    let mut rng = ChaCha8Rng::seed_from_u64(plan.seed ^ hash(plan.preset) ^ 0xA4_5EED);
    let mut u = |lo: f64, hi: f64| rng.random_range(lo..hi);
    // The shadow swings from faint to as deep as the deepest the presets cast (bamboo's 0.62).
    let weak = u(0.05, 0.3);
    // From a dark robe to a light shirt, at most 0.85 of the paper's grey: the camera can
    // still tell it from paper (a sleeve as light as the paper hides ink as bare paper would).
    let grey = u(40.0, 180.0);
    let tint = [u(-0.05, 0.05), u(-0.05, 0.05), u(-0.05, 0.05)];
    let sleeve = tint.map(|k| grey * (1.0 + k));
    plan.hand.sleeve = sleeve;
    plan.arm = Some(Arm {
        sleeve,
        width_mm: u(60.0, 130.0),
        height_mm: u(2.0, 25.0),
        rise_mm: u(10.0, 60.0),
        hand_mm: u(35.0, 70.0),
        reach_mm: u(160.0, 300.0),
        angle: u(20.0, 70.0).to_radians(),
        swing: u(20.0, 50.0).to_radians(),
        stay_s: u(0.05, 1.5),
        shadow_strength: (weak, u(0.4, 0.65)),
        shadow_stretch: u(0.5, 2.0),
        shadow_period_s: u(1.5, 6.0),
        shadow_phase: u(0.0, std::f64::consts::TAU),
    });
}

impl Arm {
    /// The forearm's direction on the paper while a stroke from `start` to `end` is painted:
    /// its usual one, turned toward the start as far as it may.
    #[must_use]
    pub fn aim(&self, start: Mm, end: Mm) -> (f64, f64) {
        let (dx, dy) = (start.x - end.x, start.y - end.y);
        let a = if dx.hypot(dy) < 8.0 {
            self.angle
        } else {
            let off = dy.atan2(dx) - self.angle;
            let off = (off + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            self.angle + off.clamp(-self.swing, self.swing)
        };
        (a.cos(), a.sin())
    }

    /// The hand, sleeve and brush resting with the tip at `tip`, the forearm along `u`; in
    /// the order and colours of [`super::video::body`]'s pieces.
    fn pieces(&self, tip: Tip, u: (f64, f64), plan: &Plan) -> Vec<Piece> {
        let t = [tip.at.x, tip.at.y, tip.z];
        let lean = {
            let d = [0.22 * u.0, 0.22 * u.1, 1.0];
            let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            d.map(|v| v / l)
        };
        let cuff = [
            tip.at.x + self.hand_mm * u.0,
            tip.at.y + self.hand_mm * u.1,
            self.height_mm + tip.z * 0.5,
        ];
        let elbow = [
            cuff[0] + self.reach_mm * u.0,
            cuff[1] + self.reach_mm * u.1,
            self.height_mm + self.rise_mm,
        ];
        let grip = add(t, lean, 45.0);
        let knuckles = [0, 1, 2].map(|i| cuff[i] + (grip[i] - cuff[i]) * 0.35);
        vec![
            Piece {
                a: cuff,
                b: elbow,
                wa: self.width_mm,
                wb: self.width_mm * 1.3,
                colour: plan.hand.sleeve,
            },
            Piece {
                a: add(t, lean, 22.0),
                b: add(t, lean, 200.0),
                wa: 8.0,
                wb: 9.0,
                colour: super::video::BAMBOO,
            },
            Piece {
                a: cuff,
                b: knuckles,
                wa: 52.0,
                wb: 56.0,
                colour: plan.hand.skin,
            },
            Piece {
                a: knuckles,
                b: grip,
                wa: 40.0,
                wb: 24.0,
                colour: plan.hand.skin,
            },
            Piece {
                a: t,
                b: add(t, lean, 24.0),
                wa: 1.0,
                wb: 9.5,
                colour: super::video::HAIR,
            },
        ]
    }

    /// The shadow's strength and direction at `t` seconds.
    #[must_use]
    pub fn shadow(&self, plan: &Plan, t: f64) -> (f64, (f64, f64)) {
        let wave = std::f64::consts::TAU * t / self.shadow_period_s + self.shadow_phase;
        let (lo, hi) = self.shadow_strength;
        let strength = lo + (hi - lo) * (0.5 + 0.5 * wave.sin());
        let stretch = 1.0 + self.shadow_stretch * (0.5 + 0.5 * (0.61 * wave + 1.0).sin());
        let (dx, dy) = plan.hand.shadow_dir;
        (strength, (dx * stretch, dy * stretch))
    }
}

/// Which stroke the arm rests for at `t`, and how far it has settled (0–1): fully from the
/// stroke's start to the end of its stay, settling over [`SETTLE_S`] before and lifting over
/// as long after.
#[must_use]
pub fn resting(timeline: &Timeline, t: f64) -> Option<(usize, f64)> {
    timeline
        .rests
        .iter()
        .filter_map(|r| {
            let w = if t < r.from {
                1.0 - (r.from - t) / SETTLE_S
            } else if t > r.to {
                1.0 - (t - r.to) / SETTLE_S
            } else {
                1.0
            };
            (w > 0.0).then_some((r.stroke, w))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// The body at `t`: [`super::video::body`] for a plan without an arm; with one, the arm at
/// rest for the stroke being painted, blended from and back to the raised arm as it settles
/// and lifts.
#[must_use]
pub(crate) fn body_at(plan: &Plan, timeline: &Timeline, t: f64, tip: Tip) -> Vec<Piece> {
    let raised = super::video::body(tip, plan);
    let (Some(arm), Some((k, w))) = (plan.arm.as_ref(), resting(timeline, t)) else {
        return raised;
    };
    let (start, end) = timeline.stroke_ends(k);
    let rested = arm.pieces(tip, arm.aim(start, end), plan);
    let s = w * w * (3.0 - 2.0 * w);
    let mix = |a: f64, b: f64| a + (b - a) * s;
    let mix3 = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|i| mix(a[i], b[i]));
    raised
        .iter()
        .zip(&rested)
        .map(|(r, q)| Piece {
            a: mix3(r.a, q.a),
            b: mix3(r.b, q.b),
            wa: mix(r.wa, q.wa),
            wb: mix(r.wb, q.wb),
            colour: q.colour,
        })
        .collect()
}

/// The shadow's strength and direction at `t`: the hand's, or with an arm, swinging.
#[must_use]
pub fn shadow_at(plan: &Plan, t: f64) -> (f64, (f64, f64)) {
    plan.arm
        .as_ref()
        .map_or((plan.hand.shadow_strength, plan.hand.shadow_dir), |a| {
            a.shadow(plan, t)
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::preset::plan;
    use crate::synth::stroke::Tool;
    use crate::synth::video::{View, draw_body, mm_to_canvas};
    use crate::synth::{Knobs, cv, frame_at_or_after, plan_with};
    use opencv::prelude::*;

    /// Per brush stroke of `plan`, for points evenly along it: the frame it was painted in,
    /// and the first frame after that in which nothing of the painter covered it, as the
    /// camera sees the sheet (`None`: never).
    fn first_seen(plan: &Plan, tl: &Timeline) -> Vec<Vec<(u64, Option<u64>)>> {
        let (w, h) = (300, 400);
        let view = View {
            mm_to_image: mm_to_canvas(1.0),
            width: w,
            height: h,
            channels: 1,
        };
        let mut mask = cv::zeros(w, h, 1).unwrap();
        let strokes: Vec<(Vec<(Mm, u64)>, usize)> = plan
            .elements
            .iter()
            .flat_map(|e| &e.strokes)
            .zip(&tl.stroke_times)
            .enumerate()
            .filter(|(_, (s, _))| s.tool == Tool::Brush)
            .map(|(k, (s, &(t0, t1)))| {
                let pts = s
                    .samples(40)
                    .into_iter()
                    .map(|(p, a)| (p, frame_at_or_after(t0 + a * (t1 - t0), plan.fps)))
                    .collect();
                (pts, k)
            })
            .collect();
        let mut seen: Vec<Vec<(u64, Option<u64>)>> = strokes
            .iter()
            .map(|(pts, _)| pts.iter().map(|&(_, f)| (f, None)).collect())
            .collect();
        for f in 0..tl.frames(plan.fps) {
            let t = f as f64 / plan.fps;
            let pieces = body_at(plan, tl, t, tl.tip(t));
            mask.set_to(&opencv::core::Scalar::all(0.0), &opencv::core::no_array())
                .unwrap();
            draw_body(&mut mask, &view, &pieces, None).unwrap();
            let m = mask.data_bytes().unwrap();
            for ((pts, _), seen) in strokes.iter().zip(&mut seen) {
                for ((p, _), s) in pts.iter().zip(seen.iter_mut()) {
                    if s.1.is_none() && f > s.0 {
                        let (x, y) = ((p.x - 0.5).round() as usize, (p.y - 0.5).round() as usize);
                        if m[y.min(h - 1) * w + x.min(w - 1)] == 0 {
                            s.1 = Some(f);
                        }
                    }
                }
            }
        }
        seen
    }

    #[test]
    fn the_resting_arm_hides_fresh_ink_until_it_lifts() {
        let mut starts_hidden = 0;
        for seed in 1..=8 {
            let p = plan("arm", seed).unwrap();
            let arm = p.arm.unwrap();
            let tl = Timeline::new(&p);
            let strokes: usize = p.elements.iter().map(|e| e.strokes.len()).sum();
            assert_eq!(tl.rests.len(), strokes, "seed {seed}");
            // N, drawn per seed: the arm's stay after each stroke, in frames.
            let stay = (arm.stay_s * p.fps).floor() as u64;
            let seen = first_seen(&p, &tl);
            // Per stroke: the share of its ink first seen only once the arm had stayed its
            // whole stay after the stroke's end (so at least N frames after it was painted),
            // and the share of its first quarter, the stroke's start.
            let (mut most, mut start_most) = (0.0f64, 0.0f64);
            for (k, pts) in seen.iter().enumerate() {
                let end = frame_at_or_after(tl.stroke_times[k].1, p.fps);
                let late = |pts: &[(u64, Option<u64>)]| {
                    let n = pts
                        .iter()
                        .filter(|(f, s)| {
                            assert!(*f <= end, "seed {seed}: painted after its stroke");
                            s.is_none_or(|s| s >= end + stay)
                        })
                        .count();
                    n as f64 / pts.len() as f64
                };
                let (share, start) = (late(pts), late(&pts[..pts.len() / 4]));
                eprintln!(
                    "arm-{seed} stroke {k}: {:.0} % hidden until the arm lifted, {stay} frames \
                     after the stroke's end; of its first quarter {:.0} %",
                    share * 100.0,
                    start * 100.0,
                );
                most = most.max(share);
                start_most = start_most.max(start);
            }
            // Measured over seeds 1–8: the most hidden stroke of each has 44 % (arm-3, arm-5)
            // to 100 % of its ink hidden so; floor 30 %.
            assert!(
                most >= 0.3,
                "arm-{seed}: at most {most:.2} of a stroke hidden"
            );
            if start_most >= 0.9 {
                starts_hidden += 1;
            }
        }
        // A stroke's start (nine tenths of its first quarter) hidden while its end was painted
        // and until the arm lifted: measured on 6 of the 8 seeds (not arm-3, arm-5, whose
        // characters' strokes run away from the forearm); floor half of them.
        assert!(starts_hidden >= 4, "{starts_hidden} of 8 seeds");
    }

    #[test]
    fn the_knob_rests_the_arm_over_any_painting_and_leaves_the_painting_as_it_was() {
        let paths = |p: &Plan| -> Vec<[Mm; 4]> {
            p.elements
                .iter()
                .flat_map(|e| e.strokes.iter().map(|s| s.path))
                .collect()
        };
        let knobs = Knobs {
            arm: true,
            ..Knobs::default()
        };
        let (bare, bare_tl) = plan_with("orchid", 2, None, &Knobs::default()).unwrap();
        let (rested, tl) = plan_with("orchid", 2, None, &knobs).unwrap();
        assert!(bare.arm.is_none() && bare_tl.rests.is_empty());
        assert_eq!(paths(&bare), paths(&rested));
        let strokes: usize = rested.elements.iter().map(|e| e.strokes.len()).sum();
        assert_eq!(tl.rests.len(), strokes);
        // Each stroke keeps its length in time; the arm's stay only comes after it.
        let arm = rested.arm.unwrap();
        for (a, b) in bare_tl.stroke_times.iter().zip(&tl.stroke_times) {
            assert!(((a.1 - a.0) - (b.1 - b.0)).abs() < 1e-9);
        }
        assert!(tl.duration > bare_tl.duration + strokes as f64 * arm.stay_s - 1e-6);
        // The amounts vary by seed over their ranges.
        let arms: Vec<Arm> = (1..=8)
            .map(|s| plan("arm", s).unwrap().arm.unwrap())
            .collect();
        let spread = |f: fn(&Arm) -> f64| {
            let v: Vec<f64> = arms.iter().map(f).collect();
            v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
        };
        assert!(spread(|a| a.width_mm) > 20.0 && spread(|a| a.stay_s) > 0.4);
        assert!(spread(|a| a.height_mm) > 5.0 && spread(|a| a.reach_mm) > 40.0);
    }

    #[test]
    fn the_shadow_comes_and_goes() {
        let p = plan("arm", 3).unwrap();
        let arm = p.arm.unwrap();
        let s: Vec<f64> = (0..600)
            .map(|i| shadow_at(&p, f64::from(i) * 0.02).0)
            .collect();
        let (lo, hi) = (
            s.iter().copied().fold(f64::MAX, f64::min),
            s.iter().copied().fold(f64::MIN, f64::max),
        );
        assert!(lo < arm.shadow_strength.0 + 0.02 && hi > arm.shadow_strength.1 - 0.02);
        // Without an arm the hand's shadow is the preset's, always.
        let q = plan("orchid", 3).unwrap();
        assert_eq!(
            shadow_at(&q, 4.2),
            (q.hand.shadow_strength, q.hand.shadow_dir)
        );
    }
}
