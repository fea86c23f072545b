//! The capture as an ink method sees it, with no camera, encoder or decoder in between: every
//! frame rendered straight onto the paper grid (the scan's pixels at about the video's
//! resolution), with the hand, shadow, light and noise of the video, and truth for each stage
//! on the same grid — each cell's arrival frame, each stroke's and element's cells and frames.
//! The stage harness ([`crate::stages`]) runs ink methods on it in seconds.

use opencv::prelude::*;

use super::preset::{PAPER_MM, Plan};
use super::scan::{MASK_DENSITY, paper_to_scan};
use super::stroke::StrokeRaster;
use super::timeline::Timeline;
use super::truth::FrameRange;
use super::video::{self, VIDEO_PX_PER_MM, View};
use super::{Knobs, SynthError, element_windows, frame_at_or_after};
use crate::pipeline::grid::{Grid, GridMask};
use crate::scene::{Point, apply, mul};

/// A cell is ink (or a stroke's) when at least this share of it is covered: the scan stage's
/// own rule ([`crate::pipeline::scan::ScanParams::cell_share`]).
const CELL_SHARE: f64 = 0.25;

/// One stroke's truth on the grid.
#[derive(Clone, Debug)]
pub struct GridTruthStroke {
    /// Index of the element it belongs to.
    pub element: usize,
    pub mask: GridMask,
    pub painted: FrameRange,
}

/// One element's truth on the grid.
#[derive(Clone, Debug)]
pub struct GridTruthElement {
    pub kind: String,
    pub mask: GridMask,
    pub painted: FrameRange,
    pub keyframe_window: FrameRange,
}

/// What each stage should find.
#[derive(Clone, Debug)]
pub struct GridTruth {
    pub fps: f64,
    pub frames: u64,
    /// Per cell, when its ink arrived: from the frame the brush first touched it to the frame
    /// by which half its final darkening was there (`None`: no ink). A cell only grazed by an
    /// early stroke and covered by a later one arrives over that whole span.
    pub arrival: Vec<Option<FrameRange>>,
    pub strokes: Vec<GridTruthStroke>,
    pub elements: Vec<GridTruthElement>,
}

/// A synthetic capture on the paper grid.
pub struct GridCapture {
    pub plan: Plan,
    pub grid: Grid,
    /// The finished painting's ink on the grid: what the scan stage should find…
    pub ink: GridMask,
    /// …and per cell how much the ink darkens it (0–1), as the scan shows.
    pub darkening: Vec<f32>,
    /// Cells on the sheet.
    pub sheet: GridMask,
    pub truth: GridTruth,
    timeline: Timeline,
    rasters: Vec<StrokeRaster>,
    view: View,
}

impl GridCapture {
    /// The grid capture of `preset` at `seed`.
    pub fn new(preset: &str, seed: u64) -> Result<Self, SynthError> {
        Self::with_knobs(preset, seed, &Knobs::default())
    }

    /// The grid capture of `preset` at `seed` as `knobs` change it (as `sumie synth` would).
    pub fn with_knobs(preset: &str, seed: u64, knobs: &Knobs) -> Result<Self, SynthError> {
        let (plan, timeline) = super::plan_with(preset, seed, None, knobs)?;
        let k = VIDEO_PX_PER_MM;
        let (cw, ch) = (
            (PAPER_MM.0 * k).round() as usize,
            (PAPER_MM.1 * k).round() as usize,
        );
        let rasters = super::wet::rasterise(&plan, &timeline.stroke_times, k, cw, ch);
        // The grid the pipeline would choose: the scan scaled to the sheet's size in the video,
        // as a 640×480 camera sees it whatever this camera's size (the harness tests the ink
        // stages, which the frame size does not change, at the speed of the small grid).
        let c = plan.poses[0].corners;
        let in_video = (c[1].0 - c[0].0).hypot(c[1].1 - c[0].1) / plan.camera.scale();
        let in_scan = PAPER_MM.0 * plan.scan.px_per_mm;
        let scale = ((in_scan / in_video.max(1.0)).round() as usize).clamp(1, 16);
        let grid = Grid::new(plan.scan.width as usize, plan.scan.height as usize, scale);
        let mm_to_grid = mul(&grid.from_scan(), &paper_to_scan(&plan));
        let view = View {
            mm_to_image: mm_to_grid,
            width: grid.width,
            height: grid.height,
            channels: 1,
        };
        let frames = timeline.frames(plan.fps);
        let (ink, truth) = truth_on_grid(&plan, &timeline, &rasters, grid, &mm_to_grid, frames);
        let darkening = darkening_on_grid(&rasters, grid, &mm_to_grid);
        let corners = video::paper_corners_mm().map(|(x, y)| apply(&mm_to_grid, Point { x, y }));
        let sheet = GridMask::from_fn(grid.width, grid.height, |x, y| {
            inside(
                &corners,
                Point {
                    x: x as f64,
                    y: y as f64,
                },
            )
        });
        Ok(Self {
            plan,
            grid,
            ink,
            darkening,
            sheet,
            truth,
            timeline,
            rasters,
            view,
        })
    }

    /// Renders every frame, in order, as grey cells handed to `sink`.
    pub fn render(&self, sink: &mut dyn FnMut(u64, Vec<u8>)) -> Result<(), SynthError> {
        let fail = |e| SynthError::Render {
            what: "the grid frames",
            source: e,
        };
        video::composite(
            &self.plan,
            &self.timeline,
            &self.rasters,
            &[self.view],
            &|_| 0,
            &mut |f, grey| {
                sink(f, grey.data_bytes()?.to_vec());
                Ok(())
            },
            &mut |_, _| {},
        )
        .map_err(fail)?;
        Ok(())
    }
}

/// Per cell, the finished ink's mean darkening of the paper (0–1).
fn darkening_on_grid(
    rasters: &[StrokeRaster],
    grid: Grid,
    mm_to_grid: &crate::scene::Mat3,
) -> Vec<f32> {
    let k = VIDEO_PX_PER_MM;
    let (cw, ch) = (
        (PAPER_MM.0 * k).round() as usize,
        (PAPER_MM.1 * k).round() as usize,
    );
    // The grey share of light let through: the channels' weighted by grey's weights (a red
    // seal darkens grey less than ink of its density).
    let mut trans = vec![[1f32; 3]; cw * ch];
    for r in rasters {
        for (x, y, d, _) in r.inked(0.0) {
            for (c, t) in trans[y * cw + x].iter_mut().zip(r.transmits(d)) {
                *c *= t;
            }
        }
    }
    let trans: Vec<f32> = trans
        .iter()
        .map(|t| t.iter().zip(video::GREY).map(|(t, k)| t * k).sum())
        .collect();
    let (mut sum, mut n) = (vec![0f32; grid.len()], vec![0u32; grid.len()]);
    for y in 0..ch {
        for x in 0..cw {
            let p = apply(
                mm_to_grid,
                Point {
                    x: (x as f64 + 0.5) / k,
                    y: (y as f64 + 0.5) / k,
                },
            );
            let (cx, cy) = (p.x.round(), p.y.round());
            if cx >= 0.0 && cy >= 0.0 && (cx as usize) < grid.width && (cy as usize) < grid.height {
                let c = cy as usize * grid.width + cx as usize;
                sum[c] += 1.0 - trans[y * cw + x];
                n[c] += 1;
            }
        }
    }
    sum.iter()
        .zip(&n)
        .map(|(s, n)| if *n > 0 { s / *n as f32 } else { 0.0 })
        .collect()
}

/// Whether `p` lies inside the convex quad `q`.
fn inside(q: &[Point; 4], p: Point) -> bool {
    let side = |a: Point, b: Point| (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
    let s: Vec<f64> = (0..4).map(|k| side(q[k], q[(k + 1) % 4])).collect();
    s.iter().all(|v| *v >= 0.0) || s.iter().all(|v| *v <= 0.0)
}

/// The ink, strokes and elements on the grid, from the video's rasters: a canvas pixel counts
/// toward the cell its centre falls in.
fn truth_on_grid(
    plan: &Plan,
    timeline: &Timeline,
    rasters: &[StrokeRaster],
    grid: Grid,
    mm_to_grid: &crate::scene::Mat3,
    frames: u64,
) -> (GridMask, GridTruth) {
    let k = VIDEO_PX_PER_MM;
    let cell_of = |x: usize, y: usize| -> Option<usize> {
        let p = apply(
            mm_to_grid,
            Point {
                x: (x as f64 + 0.5) / k,
                y: (y as f64 + 0.5) / k,
            },
        );
        let (cx, cy) = (p.x.round(), p.y.round());
        (cx >= 0.0 && cy >= 0.0 && (cx as usize) < grid.width && (cy as usize) < grid.height)
            .then(|| cy as usize * grid.width + cx as usize)
    };
    let (cw, ch) = (
        (PAPER_MM.0 * k).round() as usize,
        (PAPER_MM.1 * k).round() as usize,
    );
    let mut total = vec![0u32; grid.len()];
    for y in 0..ch {
        for x in 0..cw {
            if let Some(c) = cell_of(x, y) {
                total[c] += 1;
            }
        }
    }
    let covered =
        |count: u32, c: usize| f64::from(count) >= CELL_SHARE * f64::from(total[c].max(1));
    let mut any = vec![0u32; grid.len()];
    // Per stroke: per cell, how many of its canvas pixels and when the brush reached them.
    let mut per_stroke: Vec<std::collections::HashMap<usize, (u32, Vec<f64>)>> = Vec::new();
    let mut inked_canvas = vec![false; cw * ch];
    for (r, &(t0, t1)) in rasters.iter().zip(&timeline.stroke_times) {
        let mut cells: std::collections::HashMap<usize, (u32, Vec<f64>)> =
            std::collections::HashMap::default();
        for (x, y, _, a) in r.inked(MASK_DENSITY) {
            let Some(c) = cell_of(x, y) else { continue };
            let e = cells.entry(c).or_default();
            e.0 += 1;
            e.1.push(t0 + f64::from(a) * (t1 - t0));
            if !inked_canvas[y * cw + x] {
                inked_canvas[y * cw + x] = true;
                any[c] += 1;
            }
        }
        per_stroke.push(cells);
    }
    let ink = GridMask::from_fn(grid.width, grid.height, |x, y| {
        let c = y * grid.width + x;
        covered(any[c], c)
    });
    let windows = element_windows(plan, timeline, rasters, frames);
    let mut strokes = Vec::with_capacity(rasters.len());
    for ((cells, &e), &(t0, t1)) in per_stroke
        .iter()
        .zip(&timeline.stroke_element)
        .zip(&timeline.stroke_times)
        // A drop on bare paper is ink of no stroke.
        .filter(|((_, e), _)| **e < plan.elements.len())
    {
        let mut mask = GridMask::empty(grid);
        for (&c, (count, _)) in cells {
            if ink.is_set(c) && covered(*count, c) {
                mask.set(c);
            }
        }
        strokes.push(GridTruthStroke {
            element: e,
            mask,
            painted: FrameRange {
                first: frame_at_or_after(t0, plan.fps),
                last: frame_at_or_after(t1, plan.fps),
            },
        });
    }
    let arrival = arrival_spans(rasters, timeline, &ink, &cell_of, (cw, ch), plan.fps);
    let elements = plan
        .elements
        .iter()
        .enumerate()
        .map(|(e, el)| {
            let mut mask = GridMask::empty(grid);
            for s in strokes.iter().filter(|s| s.element == e) {
                mask.union_with(&s.mask);
            }
            GridTruthElement {
                kind: el.kind.to_owned(),
                mask,
                painted: windows[e].0,
                keyframe_window: windows[e].1,
            }
        })
        .collect();
    (
        ink,
        GridTruth {
            fps: plan.fps,
            frames,
            arrival,
            strokes,
            elements,
        },
    )
}

/// Per ink cell, the span over which its ink arrived: from the first ink that touched it to
/// the moment half its final darkening was there, as the video shows the canvas.
fn arrival_spans(
    rasters: &[StrokeRaster],
    timeline: &Timeline,
    ink: &GridMask,
    cell_of: &dyn Fn(usize, usize) -> Option<usize>,
    (cw, ch): (usize, usize),
    fps: f64,
) -> Vec<Option<FrameRange>> {
    // Every darkening of a canvas pixel, as the video renders it, grouped by cell.
    let mut events: Vec<Vec<(f64, u32, f32)>> = vec![Vec::new(); ink.data.len()];
    let mut pixels_in: Vec<u32> = vec![0; ink.data.len()];
    for y in 0..ch {
        for x in 0..cw {
            if let Some(c) = cell_of(x, y) {
                pixels_in[c] += 1;
            }
        }
    }
    for (r, &(t0, t1)) in rasters.iter().zip(&timeline.stroke_times) {
        for (x, y, d, a) in r.inked(0.01) {
            if let Some(c) = cell_of(x, y).filter(|c| ink.is_set(*c)) {
                events[c].push((t0 + f64::from(a) * (t1 - t0), (y * cw + x) as u32, d));
            }
        }
    }
    events
        .into_iter()
        .enumerate()
        .map(|(c, mut ev)| {
            if ev.is_empty() {
                return None;
            }
            ev.sort_by(|a, b| a.0.total_cmp(&b.0));
            let n = f64::from(pixels_in[c].max(1));
            // Darkening = the cell's mean loss of transmittance; the final one first.
            let mut trans: std::collections::HashMap<u32, f32> =
                std::collections::HashMap::default();
            for &(_, p, d) in &ev {
                *trans.entry(p).or_insert(1.0) *= 1.0 - d;
            }
            let total: f64 = trans.values().map(|t| 1.0 - f64::from(*t)).sum::<f64>() / n;
            trans.clear();
            let mut dark = 0.0;
            let mut half = ev.last().map_or(0.0, |e| e.0);
            for &(t, p, d) in &ev {
                let before = *trans.get(&p).unwrap_or(&1.0);
                let after = before * (1.0 - d);
                trans.insert(p, after);
                dark += f64::from(before - after) / n;
                if dark >= 0.5 * total {
                    half = t;
                    break;
                }
            }
            Some(FrameRange {
                first: frame_at_or_after(ev[0].0, fps),
                last: frame_at_or_after(half, fps),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_is_inside_a_quad_whichever_way_round_it_goes() {
        let q = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)].map(|(x, y)| Point { x, y });
        let mut r = q;
        r.reverse();
        for quad in [q, r] {
            assert!(inside(&quad, Point { x: 5.0, y: 5.0 }));
            assert!(!inside(&quad, Point { x: 11.0, y: 5.0 }));
        }
    }
}
