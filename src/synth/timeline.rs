//! The painter's choreography: when each stroke is laid down and where the brush tip is at any
//! moment — resting out of frame, dipping in the ink dish, travelling in an arc, painting, or
//! hovering over finished work. Pure data and arithmetic, so truth timing is exact.

use super::clock::FrameTimes;
use super::preset::Plan;
use super::stroke::Mm;

/// Where the hand rests out of frame, before the first and after the last stroke.
const REST: (Mm, f64) = (Mm::new(470.0, 560.0), 230.0);
/// The ink dish on the table, right of the sheet.
pub const DISH: Mm = Mm::new(352.0, 318.0);

/// The brush tip: a point on (or above) the paper plane, in millimetres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tip {
    pub at: Mm,
    /// Height above the paper, mm; 0 while painting.
    pub z: f64,
    /// Whether the tip is laying ink down.
    pub painting: bool,
}

#[derive(Clone, Debug)]
enum Motion {
    Hold(Mm, f64),
    Travel {
        from: (Mm, f64),
        to: (Mm, f64),
        arc: f64,
    },
    Paint {
        stroke: usize,
    },
}

#[derive(Clone, Debug)]
struct Span {
    t0: f64,
    t1: f64,
    motion: Motion,
}

/// A stroke the painter's arm rests for ([`super::arm`]): from its start to the end of the
/// stay after it, seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rest {
    pub stroke: usize,
    pub from: f64,
    pub to: f64,
}

/// When each stroke is painted, and the tip's path through the whole capture.
#[derive(Clone, Debug)]
pub struct Timeline {
    spans: Vec<Span>,
    /// Per stroke (elements' strokes in order, flattened): start and end time, seconds.
    pub stroke_times: Vec<(f64, f64)>,
    /// Per stroke: the element it belongs to. The plan's drops follow its strokes here and in
    /// `stroke_times`; a drop on bare paper belongs to none (`usize::MAX`).
    pub stroke_element: Vec<usize>,
    /// Times at which the camera pose changes, with the new pose's index.
    pub pose_changes: Vec<(f64, usize)>,
    /// Total length, seconds.
    pub duration: f64,
    /// With a resting arm ([`Plan::arm`]), each brush stroke's rest; empty without.
    pub rests: Vec<Rest>,
    /// When the camera takes each frame: at the plan's rate, or at a variable one
    /// ([`CameraPlan::vfr`](super::preset::CameraPlan::vfr)).
    pub clock: FrameTimes,
    paths: Vec<Vec<Mm>>,
}

impl Timeline {
    /// Lays out the plan's strokes in time.
    #[must_use]
    pub fn new(plan: &Plan) -> Self {
        let tm = &plan.timing;
        let mut tl = Self {
            spans: Vec::new(),
            stroke_times: Vec::new(),
            stroke_element: Vec::new(),
            pose_changes: Vec::new(),
            duration: 0.0,
            rests: Vec::new(),
            clock: FrameTimes::constant(plan.fps, 0.0),
            paths: Vec::new(),
        };
        let mut t = 0.0;
        let mut at = REST;
        let push = |tl: &mut Self, t: &mut f64, dur: f64, motion: Motion| {
            tl.spans.push(Span {
                t0: *t,
                t1: *t + dur,
                motion,
            });
            *t += dur;
        };
        push(&mut tl, &mut t, 1.2, Motion::Hold(at.0, at.1));
        let dish = (DISH, 6.0);
        // The trip to the ink dish from `at`, and the dip; `during` runs as the dip begins.
        let to_dish =
            |tl: &mut Self, t: &mut f64, at: (Mm, f64), during: &mut dyn FnMut(&mut Self, f64)| {
                push(
                    tl,
                    t,
                    tm.travel * 1.4,
                    Motion::Travel {
                        from: at,
                        to: dish,
                        arc: 40.0,
                    },
                );
                during(tl, *t);
                push(tl, t, tm.dip, Motion::Hold(dish.0, dish.1));
            };
        for (e, el) in plan.elements.iter().enumerate() {
            // A loaded brush goes on to the next element without the dish.
            if e % tm.dip_every.max(1) == 0 {
                to_dish(&mut tl, &mut t, at, &mut |_, _| {});
                at = dish;
            }
            for (k, s) in el.strokes.iter().enumerate() {
                let start = (s.path[0], 0.0);
                let (dur, arc) = if k == 0 {
                    (tm.travel, 45.0)
                } else {
                    (tm.between_strokes, 12.0)
                };
                push(
                    &mut tl,
                    &mut t,
                    dur,
                    Motion::Travel {
                        from: at,
                        to: start,
                        arc,
                    },
                );
                let paint = match s.tool {
                    // A seal is pressed in a frame or two.
                    super::stroke::Tool::Seal { .. } | super::stroke::Tool::Drop => 1.5 / plan.fps,
                    super::stroke::Tool::Brush => (s.length_mm() / tm.speed).max(0.35),
                };
                let idx = tl.paths.len();
                tl.paths
                    .push(s.samples(256).into_iter().map(|(p, _)| p).collect());
                tl.stroke_times.push((t, t + paint));
                tl.stroke_element.push(e);
                let from = t;
                push(&mut tl, &mut t, paint, Motion::Paint { stroke: idx });
                at = (s.path[3], 0.0);
                // A resting arm stays on the paper a while, the brush just lifted.
                if let Some(arm) = plan
                    .arm
                    .as_ref()
                    .filter(|_| s.tool == super::stroke::Tool::Brush)
                {
                    at = (s.path[3], super::arm::LIFTED_MM);
                    push(&mut tl, &mut t, arm.stay_s, Motion::Hold(at.0, at.1));
                    tl.rests.push(Rest {
                        stroke: idx,
                        from,
                        to: t,
                    });
                }
            }
            for &(_, secs, over) in tm.hovers.iter().filter(|h| h.0 == e) {
                let hover = (over, 55.0);
                push(
                    &mut tl,
                    &mut t,
                    tm.travel,
                    Motion::Travel {
                        from: at,
                        to: hover,
                        arc: 25.0,
                    },
                );
                push(&mut tl, &mut t, secs, Motion::Hold(hover.0, hover.1));
                at = hover;
            }
            if tm.rest_after_element > 0.0 {
                push(
                    &mut tl,
                    &mut t,
                    tm.travel * 2.0,
                    Motion::Travel {
                        from: at,
                        to: REST,
                        arc: 30.0,
                    },
                );
                push(
                    &mut tl,
                    &mut t,
                    tm.rest_after_element,
                    Motion::Hold(REST.0, REST.1),
                );
                at = REST;
            }
            // A bump happens while the hand is away at the dish, between elements.
            for (i, pose) in plan.poses.iter().enumerate() {
                if pose.after_element == Some(e) {
                    to_dish(&mut tl, &mut t, at, &mut |tl, t| {
                        tl.pose_changes.push((t + tm.dip * 0.5, i));
                    });
                    at = dish;
                }
            }
        }
        push(
            &mut tl,
            &mut t,
            1.0,
            Motion::Travel {
                from: at,
                to: REST,
                arc: 30.0,
            },
        );
        push(&mut tl, &mut t, 1.6, Motion::Hold(REST.0, REST.1));
        tl.duration = t;
        tl.drop_times(plan);
        tl.clock = if plan.camera.vfr {
            FrameTimes::variable(plan.fps, t, plan.seed)
        } else {
            FrameTimes::constant(plan.fps, t)
        };
        tl
    }

    /// Drops from the brush, after every painted stroke: each lands at once, part of the way
    /// through its element's painting; one on bare paper belongs to no element (`usize::MAX`).
    fn drop_times(&mut self, plan: &Plan) {
        let painted = self.stroke_times.len();
        for d in &plan.drops {
            let spans: Vec<(f64, f64)> = self.stroke_times[..painted]
                .iter()
                .zip(&self.stroke_element)
                .filter(|(_, e)| **e == d.element)
                .map(|(s, _)| *s)
                .collect();
            // One time per drop, always: the drops' rasters follow the strokes' one for one.
            let t = match (spans.first(), spans.last()) {
                (Some(first), Some(last)) => first.0 + d.at.clamp(0.0, 1.0) * (last.1 - first.0),
                _ => self.duration / 2.0,
            };
            self.stroke_times.push((t, t));
            self.stroke_element.push(d.touches.unwrap_or(usize::MAX));
        }
    }

    /// Number of video frames at `fps`.
    #[must_use]
    pub fn frames(&self, fps: f64) -> u64 {
        (self.duration * fps).floor() as u64
    }

    /// The tip at time `t` seconds.
    #[must_use]
    pub fn tip(&self, t: f64) -> Tip {
        let span = self
            .spans
            .iter()
            .find(|s| t < s.t1)
            .or(self.spans.last())
            .expect("a timeline always has spans");
        let u = ((t - span.t0) / (span.t1 - span.t0).max(1e-9)).clamp(0.0, 1.0);
        match &span.motion {
            Motion::Hold(at, z) => {
                // A resting hand is never perfectly still.
                let wob = (t * 2.3).sin() * 0.8;
                Tip {
                    at: Mm::new(at.x + wob, at.y + (t * 1.7).cos() * 0.6),
                    z: *z,
                    painting: false,
                }
            }
            Motion::Travel { from, to, arc } => {
                let e = u * u * (3.0 - 2.0 * u);
                Tip {
                    at: Mm::new(
                        from.0.x + (to.0.x - from.0.x) * e,
                        from.0.y + (to.0.y - from.0.y) * e,
                    ),
                    z: from.1 + (to.1 - from.1) * e + arc * (std::f64::consts::PI * u).sin(),
                    painting: false,
                }
            }
            Motion::Paint { stroke } => {
                let path = &self.paths[*stroke];
                let f = u * (path.len() - 1) as f64;
                let i = (f.floor() as usize).min(path.len() - 2);
                let w = f - i as f64;
                let (a, b) = (path[i], path[i + 1]);
                Tip {
                    at: Mm::new(a.x + (b.x - a.x) * w, a.y + (b.y - a.y) * w),
                    z: 0.0,
                    painting: true,
                }
            }
        }
    }

    /// Where painted stroke `k` (an index of `stroke_times`, not a drop) starts and ends.
    #[must_use]
    pub fn stroke_ends(&self, k: usize) -> (Mm, Mm) {
        let p = &self.paths[k];
        (p[0], p[p.len() - 1])
    }

    /// The camera pose in force at time `t`.
    #[must_use]
    pub fn pose_at(&self, t: f64) -> usize {
        self.pose_changes
            .iter()
            .take_while(|(at, _)| *at <= t)
            .last()
            .map_or(0, |(_, i)| *i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::preset::plan;

    #[test]
    fn strokes_follow_each_other_without_overlap_in_time() {
        let p = plan("orchid", 3).unwrap();
        let tl = Timeline::new(&p);
        let n: usize = p.elements.iter().map(|e| e.strokes.len()).sum();
        assert_eq!(tl.stroke_times.len(), n);
        for w in tl.stroke_times.windows(2) {
            assert!(w[0].1 < w[1].0, "{w:?}");
        }
        assert!(tl.duration > tl.stroke_times.last().unwrap().1 + 2.0);
    }

    #[test]
    fn the_tip_touches_the_paper_only_while_painting() {
        let p = plan("flower", 1).unwrap();
        let tl = Timeline::new(&p);
        let (t0, t1) = tl.stroke_times[2];
        let mid = tl.tip(f64::midpoint(t0, t1));
        assert!(mid.painting && mid.z == 0.0);
        let before = tl.tip(t0 - 0.05);
        assert!(!before.painting && before.z > 0.0);
        assert!(tl.tip(0.0).z > 100.0, "starts out of frame, high up");
    }

    #[test]
    fn a_loaded_brush_dips_once_for_every_two_to_four_elements_and_paints_the_same() {
        let dips = |tl: &Timeline| {
            tl.spans
                .iter()
                .filter(|s| matches!(s.motion, Motion::Hold(at, _) if at == DISH))
                .count()
        };
        let mut every = Vec::new();
        for seed in 1..=8 {
            let dry = plan("bamboo", seed).unwrap();
            let mut loaded = dry.clone();
            crate::synth::preset::load(&mut loaded);
            let n = loaded.timing.dip_every;
            assert!((2..=4).contains(&n), "seed {seed}: {n}");
            every.push(n);
            let (a, b) = (Timeline::new(&dry), Timeline::new(&loaded));
            assert_eq!(dips(&a), dry.elements.len());
            assert_eq!(dips(&b), dry.elements.len().div_ceil(n), "seed {seed}");
            // The same strokes, each painted as long, the capture shorter by the trips saved.
            let lengths = |tl: &Timeline| -> Vec<f64> {
                tl.stroke_times.iter().map(|(t0, t1)| t1 - t0).collect()
            };
            let (la, lb) = (lengths(&a), lengths(&b));
            assert_eq!(la.len(), lb.len());
            assert!(
                la.iter().zip(&lb).all(|(x, y)| (x - y).abs() < 1e-9),
                "{la:?} {lb:?}"
            );
            assert_eq!(a.paths, b.paths);
            assert!(b.duration < a.duration - 1.0, "seed {seed}");
        }
        every.sort_unstable();
        every.dedup();
        assert_eq!(every, vec![2, 3, 4], "every amount drawn over 8 seeds");
    }

    #[test]
    fn a_bump_changes_pose_between_elements() {
        let p = plan("bump", 2).unwrap();
        let tl = Timeline::new(&p);
        assert_eq!(tl.pose_changes.len(), 1);
        let (t, pose) = tl.pose_changes[0];
        assert_eq!(pose, 1);
        assert!(tl.stroke_times.iter().all(|(a, b)| t < *a || t > *b));
        assert_eq!(tl.pose_at(t - 0.01), 0);
        assert_eq!(tl.pose_at(t + 0.01), 1);
    }
}
