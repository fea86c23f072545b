//! One interface for every ink method: frames rectified to the paper grid go in, one at a
//! time, and elements, keyframe candidates and per-cell arrival times come out. The arrival
//! method and the paper's literal method sit behind it, so the main loop, the stage harness
//! and any new method are wired the same way.

use opencv::core::{Mat, Scalar, Size};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use super::clock::Clock;
use super::grid::{Grid, GridElement, GridMask, GridStroke};
use super::scan::InkCells;
use super::{Method, Params, PipelineError};
use crate::scene::KeyframeCandidate;

/// How the local brightness of bare paper is estimated in each rectified frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightParams {
    /// Re-estimate the light every this many frames: room light drifts over seconds.
    pub every_frames: u64,
    /// Work at 1/this of the grid's resolution: light varies over centimetres.
    pub downscale: i32,
    /// The max filter's side at that resolution (cells): wider than the widest stroke, so
    /// ink and hands do not pull the paper's level down.
    pub window: i32,
    /// Then smoothed by a Gaussian of this sigma (cells at that resolution).
    pub blur_sigma: f64,
    /// Between estimates, follow the whole frame's brightness every frame: a webcam's auto
    /// exposure and the room's flicker move the frame by a few percent from one frame to the
    /// next, which a light three frames old would read as ink arriving or leaving.
    pub follow_gain: bool,
    /// The gain is read from every this many cells of the grid…
    pub gain_sample_every: usize,
    /// …of those that were bare paper when the light was estimated: at least this share of
    /// it (0–1; sensor noise is a percent or two, the palest wash a quarter darker)…
    pub gain_bare_share: f32,
    /// …as the median of their brightening (a hand over some of them pulls a few down), and
    /// only when this many of them are seen.
    pub gain_min_cells: usize,
}

impl Default for LightParams {
    fn default() -> Self {
        Self {
            every_frames: 3,
            downscale: 4,
            window: 7,
            blur_sigma: 3.0,
            follow_gain: true,
            gain_sample_every: 7,
            gain_bare_share: 0.95,
            gain_min_cells: 32,
        }
    }
}

/// One frame on the paper grid: what a method sees.
#[derive(Clone, Debug, PartialEq)]
pub struct GridFrame {
    /// The video frame's index.
    pub index: u64,
    /// Grey level per cell, row-major; 0 where the frame did not see the cell.
    pub grey: Vec<u8>,
    /// The local brightness of bare paper per cell.
    pub paper: Vec<u8>,
}

/// Turns grid-sized grey images into [`GridFrame`]s, re-estimating the paper's light every
/// [`LightParams::every_frames`] frames (and whenever the grid's size changes).
pub struct Light {
    params: LightParams,
    grid: Grid,
    paper: Option<Vec<u8>>,
    /// Sampled cells that were bare paper at the last estimate, with their grey then.
    bare: Vec<(u32, u8)>,
    /// Scratch for the gain's ratios.
    ratios: Vec<f32>,
}

impl Light {
    #[must_use]
    pub fn new(grid: Grid, params: LightParams) -> Self {
        Self {
            params,
            grid,
            paper: None,
            bare: Vec::new(),
            ratios: Vec::new(),
        }
    }

    /// How much brighter the frame is than at the last estimate, from the bare cells.
    fn gain(&mut self, grey: &[u8]) -> Option<f32> {
        self.ratios.clear();
        self.ratios.extend(
            self.bare
                .iter()
                .filter(|(i, _)| grey[*i as usize] != 0)
                .map(|&(i, g)| f32::from(grey[i as usize]) / f32::from(g)),
        );
        if self.ratios.len() < self.params.gain_min_cells.max(1) {
            return None;
        }
        let mid = self.ratios.len() / 2;
        let (_, m, _) = self.ratios.select_nth_unstable_by(mid, f32::total_cmp);
        Some(*m)
    }

    /// Frame `index`, grey per grid cell.
    pub fn frame(&mut self, index: u64, grey: Vec<u8>) -> Result<GridFrame, PipelineError> {
        if grey.len() != self.grid.len() {
            return Err(PipelineError::cv(
                "reading a grid frame",
                opencv::Error::new(
                    opencv::core::StsBadArg,
                    format!(
                        "frame {index} has {} cells, the grid {}",
                        grey.len(),
                        self.grid.len()
                    ),
                ),
            ));
        }
        if self.paper.is_none() || index.is_multiple_of(self.params.every_frames.max(1)) {
            let m = Mat::new_rows_cols_with_data(
                self.grid.height as i32,
                self.grid.width as i32,
                &grey,
            )
            .and_then(|m| m.try_clone())
            .map_err(|e| PipelineError::cv("reading a grid frame", e))?;
            let paper = paper_light(&m, &self.params)
                .and_then(|l| l.data_bytes().map(<[u8]>::to_vec))
                .map_err(|e| PipelineError::cv("estimating the paper's light", e))?;
            let share = self.params.gain_bare_share;
            self.bare = (0..grey.len())
                .step_by(self.params.gain_sample_every.max(1))
                .filter(|&i| grey[i] != 0 && f32::from(grey[i]) >= f32::from(paper[i]) * share)
                .map(|i| (i as u32, grey[i]))
                .collect();
            self.paper = Some(paper);
        } else if self.params.follow_gain
            && let Some(g) = self.gain(&grey)
        {
            let paper = self.paper.as_ref().expect("the light was estimated");
            // One gain for the whole frame: each of the 256 levels is scaled once.
            let scaled: [u8; 256] =
                std::array::from_fn(|v| (v as f32 * g).round().min(255.0) as u8);
            return Ok(GridFrame {
                index,
                paper: paper.iter().map(|&v| scaled[usize::from(v)]).collect(),
                grey,
            });
        }
        Ok(GridFrame {
            index,
            grey,
            paper: self.paper.clone().expect("the light was just estimated"),
        })
    }
}

/// What a method proposes once the frames end.
#[derive(Clone, Debug, Default)]
pub struct MethodOutcome {
    /// In painting order.
    pub elements: Vec<GridElement>,
    pub candidates: Vec<KeyframeCandidate>,
    /// Per grid cell, the frame its ink arrived (`None`: no ink timed there).
    pub arrival: Vec<Option<u64>>,
    /// The strokes before grouping (empty when a method has no such stage).
    pub strokes: Vec<GridStroke>,
    /// Per grid cell, the interval its ink arrived in (last seen bare, first dated ink), where
    /// the method knows it (empty otherwise).
    pub intervals: Vec<Option<(u64, u64)>>,
}

/// A method: frames in order, then the outcome.
pub trait InkMethod: Send {
    /// One frame, in order.
    fn push(&mut self, frame: &GridFrame) -> Result<(), PipelineError>;
    /// Ends the stream. `clock` says when each frame was shown, turning the method's times in
    /// seconds into frames.
    fn finish(self: Box<Self>, clock: &Clock) -> Result<MethodOutcome, PipelineError>;
}

/// The method `params` names, over `grid`, knowing the scan's `ink` and the `sheet`, fed
/// every `stride`-th frame of the video ([`GridFrame::index`] is the video's).
#[must_use]
pub fn start(
    params: &Params,
    grid: Grid,
    ink: &InkCells,
    sheet: &GridMask,
    stride: u64,
) -> Box<dyn InkMethod> {
    match params.method {
        Method::Arrival => {
            Box::new(super::arrival::Arrival::new(grid, ink, sheet, params.arrival).every(stride))
        }
        Method::Paper => Box::new(super::paper::PaperMethod::new(grid, sheet, params.paper)),
    }
}

/// The local brightness of bare paper: a max filter (the sheet is the brightest thing on the
/// table, so hands and ink do not pull it down), smoothed, at a fraction of the resolution.
pub fn paper_light(grey: &Mat, p: &LightParams) -> opencv::Result<Mat> {
    let (w, h) = (grey.cols(), grey.rows());
    let d = p.downscale.max(1);
    let mut small = Mat::default();
    opencv::imgproc::resize(
        grey,
        &mut small,
        Size::new((w / d).max(1), (h / d).max(1)),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )?;
    let k = opencv::imgproc::get_structuring_element(
        opencv::imgproc::MORPH_RECT,
        Size::new(p.window.max(1), p.window.max(1)),
        opencv::core::Point::new(-1, -1),
    )?;
    let mut dil = Mat::default();
    opencv::imgproc::dilate(
        &small,
        &mut dil,
        &k,
        opencv::core::Point::new(-1, -1),
        1,
        opencv::core::BORDER_REPLICATE,
        Scalar::all(0.0),
    )?;
    let mut blur = Mat::default();
    opencv::imgproc::gaussian_blur(
        &dil,
        &mut blur,
        Size::new(0, 0),
        p.blur_sigma,
        p.blur_sigma,
        opencv::core::BORDER_REPLICATE,
    )?;
    let mut big = Mat::default();
    opencv::imgproc::resize(
        &blur,
        &mut big,
        Size::new(w, h),
        0.0,
        0.0,
        opencv::imgproc::INTER_LINEAR,
    )?;
    Ok(big)
}

impl InkMethod for super::arrival::Arrival {
    fn push(&mut self, frame: &GridFrame) -> Result<(), PipelineError> {
        self.push_cells(&frame.grey, &frame.paper);
        Ok(())
    }

    fn finish(self: Box<Self>, clock: &Clock) -> Result<MethodOutcome, PipelineError> {
        let out = (*self).finish_stream(clock);
        Ok(MethodOutcome {
            elements: out.elements,
            candidates: out.candidates,
            arrival: out.arrival,
            strokes: out.strokes,
            intervals: out.intervals,
        })
    }
}

impl InkMethod for super::paper::PaperMethod {
    fn push(&mut self, frame: &GridFrame) -> Result<(), PipelineError> {
        let (w, h) = self.size();
        let m = Mat::new_rows_cols_with_data(h as i32, w as i32, &frame.grey)
            .and_then(|m| m.try_clone())
            .map_err(|e| PipelineError::cv("reading a grid frame", e))?;
        self.push_mat(frame.index, &m)
            .map_err(|e| PipelineError::cv("detecting ink (paper method)", e))
    }

    fn finish(self: Box<Self>, _clock: &Clock) -> Result<MethodOutcome, PipelineError> {
        let out = (*self)
            .finish_stream()
            .map_err(|e| PipelineError::cv("finishing the paper method", e))?;
        Ok(MethodOutcome {
            elements: out.elements,
            candidates: out.candidates,
            arrival: out.arrival,
            strokes: out.strokes,
            intervals: Vec::new(),
        })
    }
}
