//! The stage harness: an ink method run on a synthetic capture rendered straight onto the
//! paper grid ([`crate::synth::grid`]), each of its stages measured against that stage's own
//! truth — arrival times per cell, strokes, elements, overlaps, keyframes and order — so a
//! change that breaks one stage is named by that stage, in seconds, with no video in between.
//! `sumie stages` prints the figures; the test suite holds each to a floor per run.

use serde::Serialize;

use crate::pipeline::grid::GridMask;
use crate::pipeline::ink::{self, Light, MethodOutcome};
use crate::pipeline::scan::InkCells;
use crate::pipeline::{Params, PipelineError};
use crate::score::{MATCH_IOU, assign, order_agreement};
use crate::synth::SynthError;
use crate::synth::grid::{GridCapture, GridTruth};

/// A cell's arrival counts as right when it is found this many frames before the truth at
/// most (the brush and its shadow darken a cell just before the ink does)…
pub const ARRIVAL_EARLY: u64 = 10;
/// …or this many after: the brush itself hides a cell as it paints it, so ink is first seen
/// dark once the brush has moved on, a few frames after it arrived.
pub const ARRIVAL_LATE: u64 = 15;

/// Why a stage run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error(transparent)]
    Synth(#[from] SynthError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

/// Each stage's figures on one capture.
#[derive(Clone, Debug, Serialize)]
pub struct StageFigures {
    pub preset: String,
    pub seed: u64,
    pub method: String,
    /// Arrival: the share of the truth's ink cells the method timed at all…
    pub arrival_timed: f64,
    /// …and the share it timed right ([`ARRIVAL_EARLY`], [`ARRIVAL_LATE`]).
    pub arrival_right: f64,
    /// Intervals: of the truth's ink cells the method gave an interval (last seen bare, first
    /// seen ink), the share whose truth arrival lies in it, with the same tolerances (0 when
    /// the method gives none)…
    pub interval_holds: f64,
    /// …and the median interval's width, frames.
    pub interval_median_frames: f64,
    /// Strokes (before grouping): recall and precision at IoU ≥ 0.5 (0 when the method
    /// reports none).
    pub stroke_recall: f64,
    pub stroke_precision: f64,
    /// Elements: recall, precision and mean IoU of a one-to-one matching at IoU ≥ 0.5.
    pub recall: f64,
    pub precision: f64,
    pub mean_iou: f64,
    /// Per truth stroke, the share of its cells in the one element that holds most of them;
    /// the smallest over the strokes (a stroke split into fragments scores low).
    pub worst_stroke_whole: f64,
    /// Overlaps: of the cells two truth elements share, the share found in every matched
    /// element that should hold them (1 when no cells are shared).
    pub overlap: f64,
    /// Keyframes: the share of matched elements whose keyframe lies in the truth window.
    pub keyframe_in_window: f64,
    /// Order: pairs of matched elements in the truth's painting order.
    pub order: f64,
    /// Grid cells and frames, for scale.
    pub cells: usize,
    pub frames: u64,
}

/// Renders `preset` at `seed` onto the grid once.
pub fn capture(preset: &str, seed: u64) -> Result<GridCapture, StageError> {
    Ok(GridCapture::new(preset, seed)?)
}

/// Renders `preset` at `seed`, changed by `knobs` (`sumie stages --arm`), onto the grid once.
pub fn capture_with(
    preset: &str,
    seed: u64,
    knobs: &crate::synth::Knobs,
) -> Result<GridCapture, StageError> {
    Ok(GridCapture::with_knobs(preset, seed, knobs)?)
}

/// Runs the method `params` names on `capture`, and measures every stage of what it found.
pub fn run(
    capture: &GridCapture,
    params: &Params,
) -> Result<(StageFigures, MethodOutcome), StageError> {
    let grid = capture.grid;
    let cells = InkCells {
        sure: capture.ink.clone(),
        doubtful: GridMask::empty(grid),
        darkening: capture.darkening.clone(),
    };
    let mut method = ink::start(params, grid, &cells, &capture.sheet, 1);
    let mut light = Light::new(grid, params.light);
    let mut failed: Option<PipelineError> = None;
    capture.render(&mut |index, grey| {
        if failed.is_some() {
            return;
        }
        let pushed = light.frame(index, grey).and_then(|f| method.push(&f));
        if let Err(e) = pushed {
            failed = Some(e);
        }
    })?;
    if let Some(e) = failed {
        return Err(e.into());
    }
    let out = method.finish(&crate::pipeline::clock::Clock::constant(capture.truth.fps))?;
    Ok((measure(capture, &out, params), out))
}

/// Every stage's figures for `out` against `capture`'s truth.
#[must_use]
pub fn measure(capture: &GridCapture, out: &MethodOutcome, params: &Params) -> StageFigures {
    let truth = &capture.truth;
    let (arrival_timed, arrival_right) = arrival(truth, &capture.ink, &out.arrival);
    let (interval_holds, interval_median_frames) = intervals(truth, &capture.ink, &out.intervals);
    let truth_masks: Vec<&GridMask> = truth.elements.iter().map(|e| &e.mask).collect();
    // Drops from the brush on bare paper are ink of no element. What the method makes of one
    // alone is for the pipeline's speck step at scan resolution (judged end to end, see
    // `pipeline::specks`), not an element or a stroke here.
    let mut owned = GridMask::empty(capture.grid);
    for e in &truth.elements {
        owned.union_with(&e.mask);
    }
    let drops = capture.ink.minus(&owned.dilate(1));
    let not_a_drop = |m: &GridMask| m.intersection(&drops).count() * 2 <= m.count();
    let kept: Vec<usize> = (0..out.elements.len())
        .filter(|&o| not_a_drop(&out.elements[o].mask))
        .collect();
    let stroke_masks: Vec<&GridMask> = truth.strokes.iter().map(|s| &s.mask).collect();
    let (stroke_recall, stroke_precision, _, _) = matching(
        &stroke_masks,
        &out.strokes
            .iter()
            .map(|s| &s.mask)
            .filter(|m| not_a_drop(m))
            .collect::<Vec<_>>(),
    );
    let found: Vec<&GridMask> = kept.iter().map(|&o| &out.elements[o].mask).collect();
    let (recall, precision, mean_iou, pairs) = matching(&truth_masks, &found);
    let keyframe_in_window = ratio(
        pairs
            .iter()
            .filter(|(t, o)| {
                truth.elements[*t]
                    .keyframe_window
                    .contains(out.elements[kept[*o]].keyframe)
            })
            .count(),
        pairs.len(),
    );
    let orders: Vec<(u32, u32)> = pairs.iter().map(|(t, o)| (*t as u32, *o as u32)).collect();
    StageFigures {
        preset: capture.plan.preset.to_owned(),
        seed: capture.plan.seed,
        method: params.method.name().to_owned(),
        arrival_timed,
        arrival_right,
        interval_holds,
        interval_median_frames,
        stroke_recall,
        stroke_precision,
        recall,
        precision,
        mean_iou,
        worst_stroke_whole: worst_stroke_whole(truth, &found),
        overlap: overlap(truth, &found, &pairs),
        keyframe_in_window,
        order: order_agreement(&orders),
        cells: capture.grid.len(),
        frames: truth.frames,
    }
}

fn ratio(n: usize, d: usize) -> f64 {
    if d == 0 { 0.0 } else { n as f64 / d as f64 }
}

/// Of the truth's ink cells: the share timed, and the share timed within the tolerance.
fn arrival(truth: &GridTruth, ink: &GridMask, found: &[Option<u64>]) -> (f64, f64) {
    let (mut n, mut timed, mut right) = (0, 0, 0);
    for c in ink.cells() {
        let Some(t) = truth.arrival[c] else { continue };
        n += 1;
        if let Some(f) = found.get(c).copied().flatten() {
            timed += 1;
            if f + ARRIVAL_EARLY >= t.first && f <= t.last + ARRIVAL_LATE {
                right += 1;
            }
        }
    }
    (ratio(timed, n), ratio(right, n))
}

/// Of the truth's ink cells with an interval: the share whose truth arrival lies in it (within
/// the arrival tolerances), and the median width in frames.
fn intervals(truth: &GridTruth, ink: &GridMask, found: &[Option<(u64, u64)>]) -> (f64, f64) {
    let (mut holds, mut widths) = (0, Vec::new());
    for c in ink.cells() {
        let (Some(t), Some((since, seen))) = (truth.arrival[c], found.get(c).copied().flatten())
        else {
            continue;
        };
        widths.push(seen - since.min(seen));
        holds += usize::from(t.first <= seen + ARRIVAL_EARLY && t.last + ARRIVAL_LATE >= since);
    }
    let n = widths.len();
    let median = if n == 0 {
        0.0
    } else {
        *widths.select_nth_unstable(n / 2).1 as f64
    };
    (ratio(holds, n), median)
}

/// A picture of the arrival stage: each ink cell coloured by how far its found arrival lies
/// from the truth's span — green inside, red early, blue late (brighter: further, full at a
/// second), grey untimed — beside the found elements, each in its own colour, and the truth's
/// elements, each in the colour of the found element matched to it (grey: none matched), so a
/// split or a merge shows at a glance.
pub fn picture(
    capture: &GridCapture,
    out: &MethodOutcome,
    path: &std::path::Path,
) -> Result<(), String> {
    let (w, h) = (capture.grid.width as u32, capture.grid.height as u32);
    let mut img = image::RgbImage::from_pixel(w * 3 + 16, h, image::Rgb([255, 255, 255]));
    let second = capture.truth.fps.max(1.0);
    for c in capture.ink.cells() {
        let (x, y) = ((c % w as usize) as u32, (c / w as usize) as u32);
        let colour = match (
            capture.truth.arrival[c],
            out.arrival.get(c).copied().flatten(),
        ) {
            (Some(t), Some(f)) => {
                let off = if f < t.first {
                    -((t.first - f) as f64)
                } else if f > t.last {
                    (f - t.last) as f64
                } else {
                    0.0
                };
                let k = (off.abs() / second).min(1.0);
                let v = (80.0 + 175.0 * k) as u8;
                if off == 0.0 {
                    [40, 170, 60]
                } else if off < 0.0 {
                    [v, 30, 30]
                } else {
                    [30, 30, v]
                }
            }
            (_, None) => [150, 150, 150],
            (None, Some(_)) => [0, 0, 0],
        };
        img.put_pixel(x, y, image::Rgb(colour));
    }
    for (k, e) in out.elements.iter().enumerate() {
        let hue = (k as f64 * 0.618_034).fract();
        let colour = hsv(hue);
        for c in e.mask.cells() {
            let (x, y) = ((c % w as usize) as u32, (c / w as usize) as u32);
            img.put_pixel(w + 8 + x, y, image::Rgb(colour));
        }
    }
    let truth: Vec<&GridMask> = capture.truth.elements.iter().map(|e| &e.mask).collect();
    let found: Vec<&GridMask> = out.elements.iter().map(|e| &e.mask).collect();
    let (.., pairs) = matching(&truth, &found);
    for (t, e) in truth.iter().enumerate() {
        let colour = pairs
            .iter()
            .find(|(pt, _)| *pt == t)
            .map_or([150, 150, 150], |(_, f)| {
                hsv((*f as f64 * 0.618_034).fract())
            });
        for c in e.cells() {
            let (x, y) = ((c % w as usize) as u32, (c / w as usize) as u32);
            img.put_pixel(2 * (w + 8) + x, y, image::Rgb(colour));
        }
    }
    img.save(path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// A saturated colour of hue `h` (0–1).
fn hsv(h: f64) -> [u8; 3] {
    let i = (h * 6.0).floor();
    let f = h * 6.0 - i;
    let (p, q, t) = (0.15, 1.0 - 0.85 * f, 0.15 + 0.85 * f);
    let (r, g, b) = match i as i32 % 6 {
        0 => (1.0, t, p),
        1 => (q, 1.0, p),
        2 => (p, 1.0, t),
        3 => (p, q, 1.0),
        4 => (t, p, 1.0),
        _ => (1.0, p, q),
    };
    [(r * 230.0) as u8, (g * 230.0) as u8, (b * 230.0) as u8]
}

fn iou(a: &GridMask, b: &GridMask) -> f64 {
    let (mut inter, mut uni) = (0usize, 0usize);
    for (x, y) in a.data.iter().zip(&b.data) {
        let (x, y) = (*x != 0, *y != 0);
        inter += usize::from(x && y);
        uni += usize::from(x || y);
    }
    ratio(inter, uni)
}

/// One-to-one matching by IoU: recall, precision, mean IoU over the truth, and the matched
/// `(truth, found)` pairs.
fn matching(truth: &[&GridMask], found: &[&GridMask]) -> (f64, f64, f64, Vec<(usize, usize)>) {
    let weights: Vec<Vec<f64>> = truth
        .iter()
        .map(|t| found.iter().map(|f| iou(t, f)).collect())
        .collect();
    let pairs: Vec<(usize, usize)> = assign(&weights)
        .into_iter()
        .filter(|(t, f)| weights[*t][*f] >= MATCH_IOU)
        .collect();
    let sum: f64 = pairs.iter().map(|(t, f)| weights[*t][*f]).sum();
    (
        ratio(pairs.len(), truth.len()),
        ratio(pairs.len(), found.len()),
        if truth.is_empty() {
            0.0
        } else {
            sum / truth.len() as f64
        },
        pairs,
    )
}

/// The smallest, over truth strokes, of the share of the stroke's cells in the one found
/// element holding most of them.
fn worst_stroke_whole(truth: &GridTruth, found: &[&GridMask]) -> f64 {
    truth
        .strokes
        .iter()
        .filter(|s| s.mask.count() > 0)
        .map(|s| {
            let n = s.mask.count();
            let best = found
                .iter()
                .map(|f| s.mask.cells().filter(|&c| f.is_set(c)).count())
                .max()
                .unwrap_or(0);
            ratio(best, n)
        })
        .fold(1.0, f64::min)
}

/// Of the cells two or more truth elements share, the share held by every matched element
/// that should hold them.
fn overlap(truth: &GridTruth, found: &[&GridMask], pairs: &[(usize, usize)]) -> f64 {
    let (mut n, mut held) = (0, 0);
    for c in 0..truth.arrival.len() {
        let owners: Vec<usize> = (0..truth.elements.len())
            .filter(|&e| truth.elements[e].mask.is_set(c))
            .collect();
        if owners.len() < 2 {
            continue;
        }
        for e in owners {
            if let Some((_, f)) = pairs.iter().find(|(t, _)| *t == e) {
                n += 1;
                held += usize::from(found[*f].is_set(c));
            }
        }
    }
    if n == 0 { 1.0 } else { ratio(held, n) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mask;

    #[test]
    fn matching_pairs_masks_one_to_one_above_half_iou() {
        let t = [mask![1, 1, 0, 0], mask![0, 0, 1, 1]];
        let f = [mask![1, 1, 1, 0], mask![0, 0, 0, 1], mask![1, 0, 0, 0]];
        let (recall, precision, mean, pairs) =
            matching(&t.iter().collect::<Vec<_>>(), &f.iter().collect::<Vec<_>>());
        assert_eq!(pairs, vec![(0, 0), (1, 1)]);
        assert!((recall - 1.0).abs() < 1e-12);
        assert!((precision - 2.0 / 3.0).abs() < 1e-12);
        assert!((mean - f64::midpoint(2.0 / 3.0, 0.5)).abs() < 1e-12);
    }
}
