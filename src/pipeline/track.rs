//! Registration over time: the sheet found in the first frame, its edges watched in every
//! frame after, and a new segment (its own homography) whenever the camera or the sheet is
//! bumped. Frames are handed on only once their homography is known, so none is rectified
//! with the wrong one; at the end each segment's corners are averaged over its clean frames
//! and overconstrained by painted features.

use std::collections::VecDeque;

use opencv::core::Mat;
use serde::{Deserialize, Serialize};

use super::PipelineError;
use super::grid::Grid;
use super::register::{self, Grey, Quad, RegisterParams};
use crate::scene::{Mat3, Point, RegistrationSegment};

/// Tunables of tracking the sheet through the video.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackParams {
    /// An edge has moved when its median offset exceeds this (video px): sub-pixel fits
    /// jitter by a few tenths, a bump moves the sheet by several pixels.
    pub bump_px: f64,
    /// A bump is declared when edges have moved for this many frames in a row (a hand
    /// passing over an edge moves it for one or two).
    pub bump_frames: usize,
    /// …on at least this many of the four edges (a hand can hide or drag one).
    pub bump_edges: usize,
    /// Corners are re-fitted every this many frames to average out their noise.
    pub refine_every: u64,
    /// A re-fit counts when every edge rests on at least this many samples…
    pub refine_min_support: usize,
    /// …and no corner moved more than this (video px) from the segment's.
    pub refine_max_step_px: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        Self {
            bump_px: 1.5,
            bump_frames: 4,
            bump_edges: 3,
            refine_every: 5,
            refine_min_support: 20,
            refine_max_step_px: 1.5,
        }
    }
}

/// A frame whose registration is known.
pub struct Registered {
    pub index: u64,
    /// Grey, as decoded.
    pub frame: Mat,
    /// Maps its pixels to the scan's.
    pub frame_to_scan: Mat3,
    /// The registration segment it belongs to.
    pub segment: usize,
}

/// One camera pose while it lasts.
struct Segment {
    first: u64,
    last: u64,
    /// The sheet's corners as first found, which the per-frame work uses.
    quad: Quad,
    frame_to_scan: Mat3,
    /// Sub-pixel corners from every clean frame, averaged at the end.
    sum: [Point; 4],
    count: u32,
    residuals: Vec<f64>,
}

impl Segment {
    fn new(first: u64, quad: Quad, scan_sheet: &Quad) -> Result<Self, PipelineError> {
        Ok(Self {
            first,
            last: first,
            quad,
            frame_to_scan: quad.homography_to(scan_sheet)?,
            sum: quad.0,
            count: 1,
            residuals: Vec::new(),
        })
    }

    fn add(&mut self, q: &Quad) {
        for (s, p) in self.sum.iter_mut().zip(&q.0) {
            s.x += p.x;
            s.y += p.y;
        }
        self.count += 1;
    }

    fn corners(&self) -> Quad {
        let n = f64::from(self.count);
        Quad(self.sum.map(|p| Point {
            x: p.x / n,
            y: p.y / n,
        }))
    }
}

/// The sheet's registration as the video goes on.
pub struct Tracker {
    reg: RegisterParams,
    p: TrackParams,
    scan_sheet: Quad,
    segments: Vec<Segment>,
    /// Frames in a row whose edges have moved.
    moved_for: usize,
    /// Frames that may still belong to a bump being confirmed.
    delay: VecDeque<(u64, Mat)>,
}

impl Tracker {
    /// Finds the sheet in the first frame; `None` when there is none.
    pub fn start(
        first: &Mat,
        scan_sheet: Quad,
        reg: &RegisterParams,
        p: &TrackParams,
    ) -> Result<Option<Self>, PipelineError> {
        let Some((quad, _)) = register::find_paper(first, reg, None)
            .map_err(|e| PipelineError::cv("finding the sheet", e))?
        else {
            return Ok(None);
        };
        Ok(Some(Self {
            reg: *reg,
            p: *p,
            segments: vec![Segment::new(0, quad, &scan_sheet)?],
            scan_sheet,
            moved_for: 0,
            delay: VecDeque::new(),
        }))
    }

    /// The sheet's corners in the first frame.
    #[must_use]
    pub fn first_quad(&self) -> Quad {
        self.segments[0].quad
    }

    /// One decoded frame, in order; returns the frames now known to be registered.
    pub fn push(&mut self, index: u64, grey: Mat) -> Result<Vec<Registered>, PipelineError> {
        let cv = |what| move |e| PipelineError::cv(what, e);
        let img = Grey::of(&grey).map_err(cv("reading a frame"))?;
        let (reg, p) = (self.reg, self.p);
        let seg = self.segments.last_mut().expect("there is always a segment");
        // Has the sheet moved? Enough edges seen and all of them shifted is a bump, not a hand.
        let shift = register::edge_shift(&img, &seg.quad, &reg);
        let seen: Vec<f64> = shift.iter().flatten().copied().collect();
        let moved = seen.len() >= p.bump_edges
            && seen.iter().filter(|s| s.abs() > p.bump_px).count() >= p.bump_edges;
        self.moved_for = if moved { self.moved_for + 1 } else { 0 };
        if self.moved_for >= p.bump_frames {
            if let Some((q, _)) =
                register::find_paper(&grey, &reg, None).map_err(cv("finding the sheet again"))?
            {
                let start = (index + 1).saturating_sub(p.bump_frames as u64);
                seg.last = start.saturating_sub(1);
                self.segments
                    .push(Segment::new(start, q, &self.scan_sheet)?);
                self.moved_for = 0;
            }
        } else if !moved
            && index.is_multiple_of(p.refine_every.max(1))
            && let Some((q, support)) = register::refine(&img, &seg.quad, &reg)
            && support >= p.refine_min_support
            && q.max_distance(&seg.quad) < p.refine_max_step_px
        {
            seg.add(&q);
            seg.residuals
                .extend(shift.iter().flatten().map(|s| s.abs()));
        }
        self.segments
            .last_mut()
            .expect("there is always a segment")
            .last = index;
        self.delay.push_back((index, grey));
        // Frames before a suspected bump go out with the old homography; a confirmed bump's
        // frames stay queued and go out with the new one.
        let mut out = Vec::new();
        while self.delay.len() > p.bump_frames.max(1)
            || (self.moved_for == 0 && self.delay.len() > 1)
        {
            out.push(self.release());
        }
        Ok(out)
    }

    /// Every frame still queued, registered with the current segment.
    pub fn flush(&mut self) -> Vec<Registered> {
        let mut out = Vec::new();
        while !self.delay.is_empty() {
            out.push(self.release());
        }
        out
    }

    fn release(&mut self) -> Registered {
        let (index, frame) = self.delay.pop_front().expect("the queue is not empty");
        let k = self.segments.len() - 1;
        Registered {
            index,
            frame,
            frame_to_scan: self.segments[k].frame_to_scan,
            segment: k,
        }
    }

    /// The registration segments, each overconstrained by the features of its last rectified
    /// frame (`finals[k]`: the frame→grid homography it was rectified with, and the frame), and
    /// the median edge residual (video px).
    pub fn finish(
        self,
        finals: &[Option<(Mat3, Mat)>],
        scan_grid: &Mat,
        grid: Grid,
    ) -> Result<(Vec<RegistrationSegment>, f64), PipelineError> {
        let mut residuals = Vec::new();
        let mut out = Vec::with_capacity(self.segments.len());
        for (k, s) in self.segments.iter().enumerate() {
            residuals.extend(&s.residuals);
            let pairs = match finals.get(k).and_then(Option::as_ref) {
                Some((h, rect)) => {
                    register::feature_pairs(rect, scan_grid, h, &grid.to_scan(), &self.reg)
                        .map_err(|e| PipelineError::cv("matching features", e))?
                }
                None => Vec::new(),
            };
            out.push(RegistrationSegment {
                first_frame: s.first,
                last_frame: s.last,
                frame_to_scan: register::overconstrained(
                    &s.corners(),
                    &self.scan_sheet,
                    &pairs,
                    &self.reg,
                )?,
            });
        }
        residuals.sort_by(f64::total_cmp);
        let median = residuals.get(residuals.len() / 2).copied().unwrap_or(0.0);
        Ok((out, median))
    }
}
