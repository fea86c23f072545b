//! Registration over time: the sheet found in the first frame (through the lens, if the
//! camera has one), its edges fitted to sub-pixel lines in every frame after, and a new segment
//! (its own homography) whenever the camera or the sheet is bumped. A sheet that drifts or turns
//! slowly is followed too: at the end each segment's fits are smoothed in time and cut into
//! pieces as short as the motion needs, each with its own homography. Frames are handed on only
//! once their homography is known, so none is rectified with the wrong one; the features of each
//! segment's last frame overconstrain its corners.

use std::collections::VecDeque;

use opencv::core::Mat;
use serde::{Deserialize, Serialize};

use super::PipelineError;
use super::grid::Grid;
use super::lens::{self, LensParams};
use super::register::{self, Grey, Quad, RegisterParams};
use crate::scene::{Lens, Mat3, Point, RegistrationSegment, invert, mul};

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
    /// Corners are re-fitted every this many frames: every frame, so a drifting sheet is
    /// followed frame by frame (a fit costs a fraction of a millisecond).
    pub refine_every: u64,
    /// A re-fit counts when every edge rests on at least this many samples…
    pub refine_min_support: usize,
    /// …and no corner moved more than this (video px) from the last fit.
    pub refine_max_step_px: f64,
    /// Each fit is smoothed over the fits this many frames either side of it (frames the
    /// stages look at: at 30 fps, every 2nd of the video's), by a trimmed mean: sub-pixel
    /// fits jitter by about a tenth of a pixel frame to frame, while a sheet the hand drags
    /// moves a few hundredths, and a centred window keeps steady motion as it is.
    pub smooth_frames: u64,
    /// The window's lowest and highest quarter of each corner's coordinates are left out of
    /// the mean (0–0.5): one fit pulled by a hand over an edge does not move it.
    pub smooth_trim: f64,
    /// A new piece of registration starts where the smoothed corners have moved this far
    /// from where the piece began (video px): every frame then lies within it (about half of
    /// it while the drift is steady) of its piece's corners, inside the 0.3 px a registration
    /// must keep.
    pub piece_px: f64,
    /// While streaming, frames are rectified with the latest fit once it has moved this far
    /// from the one in use (video px): a cell of the grid is about a video pixel, and the
    /// warp is rebuilt only then.
    pub rectify_step_px: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        Self {
            bump_px: 1.5,
            bump_frames: 4,
            bump_edges: 3,
            refine_every: 1,
            refine_min_support: 20,
            refine_max_step_px: 1.5,
            smooth_frames: 6,
            smooth_trim: 0.25,
            piece_px: 0.25,
            rectify_step_px: 0.5,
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
    /// Where the sheet's edges are looked for: the latest fit.
    reference: Quad,
    /// The corners frames are rectified with while streaming, and their homography.
    streaming: Quad,
    frame_to_scan: Mat3,
    /// Every accepted sub-pixel fit: frame and corners.
    fits: Vec<(u64, Quad)>,
    residuals: Vec<f64>,
}

/// A stretch of frames with one set of corners.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Piece {
    first: u64,
    last: u64,
    corners: Quad,
}

impl Segment {
    fn new(first: u64, quad: Quad, scan_sheet: &Quad) -> Result<Self, PipelineError> {
        Ok(Self {
            first,
            last: first,
            reference: quad,
            streaming: quad,
            frame_to_scan: quad.homography_to(scan_sheet)?,
            fits: vec![(first, quad)],
            residuals: Vec::new(),
        })
    }

    /// The segment's fits smoothed in time and cut into pieces (see [`pieces`]).
    fn pieces(&self, p: &TrackParams) -> Vec<Piece> {
        pieces(&self.fits, self.first, self.last, p)
    }
}

/// Fits `(frame, corners)` in frame order, smoothed by a trimmed mean over `smooth_frames`
/// either side and cut greedily into pieces whose smoothed corners stay within `piece_px` of
/// the piece's first; each piece's corners are the mean of its smoothed ones. The pieces cover
/// `first..=last` without gaps, frames between two pieces' fits split half and half.
fn pieces(fits: &[(u64, Quad)], first: u64, last: u64, p: &TrackParams) -> Vec<Piece> {
    if fits.is_empty() {
        return Vec::new();
    }
    let reach = p.smooth_frames;
    let mut smoothed = Vec::with_capacity(fits.len());
    let (mut lo, mut hi) = (0, 0);
    let mut window: Vec<f64> = Vec::new();
    for &(f, _) in fits {
        while fits[lo].0 + reach < f {
            lo += 1;
        }
        while hi < fits.len() && fits[hi].0 <= f + reach {
            hi += 1;
        }
        let near = &fits[lo..hi];
        let trim = ((near.len() as f64) * p.smooth_trim.clamp(0.0, 0.49)).floor() as usize;
        let corners: [Point; 4] = std::array::from_fn(|c| {
            let mut mean = |coord: fn(&Point) -> f64| {
                window.clear();
                window.extend(near.iter().map(|(_, q)| coord(&q.0[c])));
                window.sort_by(f64::total_cmp);
                let kept = &window[trim..window.len() - trim];
                kept.iter().sum::<f64>() / kept.len() as f64
            };
            Point {
                x: mean(|p| p.x),
                y: mean(|p| p.y),
            }
        });
        smoothed.push(Quad(corners));
    }
    let mut out = Vec::new();
    let mut start = 0;
    let close = |from: usize, to: usize, out: &mut Vec<Piece>| {
        let n = (to - from) as f64;
        let corners = std::array::from_fn(|c| Point {
            x: smoothed[from..to].iter().map(|q| q.0[c].x).sum::<f64>() / n,
            y: smoothed[from..to].iter().map(|q| q.0[c].y).sum::<f64>() / n,
        });
        // Frames no fit saw, between two pieces, go half to each.
        let first = match out.last() {
            None => first,
            Some(_) => u64::midpoint(fits[from - 1].0 + 1, fits[from].0),
        };
        out.push(Piece {
            first,
            last,
            corners: Quad(corners),
        });
    };
    for i in 1..smoothed.len() {
        if smoothed[i].max_distance(&smoothed[start]) > p.piece_px {
            close(start, i, &mut out);
            start = i;
        }
    }
    close(start, smoothed.len(), &mut out);
    for k in 1..out.len() {
        out[k - 1].last = out[k].first - 1;
    }
    out
}

/// The sheet's registration as the video goes on.
pub struct Tracker {
    reg: RegisterParams,
    p: TrackParams,
    scan_sheet: Quad,
    /// The camera's lens, found in the first frame; registration is in undistorted pixels.
    lens: Option<Lens>,
    segments: Vec<Segment>,
    /// Frames in a row whose edges have moved.
    moved_for: usize,
    /// Frames that may still belong to a bump being confirmed.
    delay: VecDeque<(u64, Mat)>,
    /// The frames pushed are every this many of the video's ([`Tracker::every`]).
    stride: u64,
}

impl Tracker {
    /// Finds the sheet (and the lens) in the first frame; `None` when there is no sheet.
    pub fn start(
        first: &Mat,
        scan_sheet: Quad,
        reg: &RegisterParams,
        p: &TrackParams,
        lens_params: &LensParams,
    ) -> Result<Option<Self>, PipelineError> {
        let cv = |what| move |e| PipelineError::cv(what, e);
        let Some((straight, _)) =
            register::find_paper(first, reg, None).map_err(cv("finding the sheet"))?
        else {
            return Ok(None);
        };
        let mut lens =
            lens::estimate(first, &straight, reg, lens_params).map_err(cv("finding the lens"))?;
        let quad = match lens {
            Some(_) => register::find_paper_through(first, reg, None, lens)
                .map_err(cv("finding the sheet through the lens"))?
                .map(|(q, _)| q),
            None => None,
        }
        .unwrap_or_else(|| {
            // The sheet must be found through the lens too, or the lens is not believed.
            lens = None;
            straight
        });
        Ok(Some(Self {
            reg: *reg,
            p: *p,
            segments: vec![Segment::new(0, quad, &scan_sheet)?],
            scan_sheet,
            lens,
            moved_for: 0,
            delay: VecDeque::new(),
            stride: 1,
        }))
    }

    /// The tracker fed every `stride`-th frame of the video: its windows count the frames
    /// it is given.
    #[must_use]
    pub fn every(self, stride: u64) -> Self {
        Self {
            stride: stride.max(1),
            ..self
        }
    }

    /// The sheet's corners in the first frame (undistorted pixels, with a lens).
    #[must_use]
    pub fn first_quad(&self) -> Quad {
        self.segments[0].streaming
    }

    /// The lens the registration sees through, if any.
    #[must_use]
    pub fn lens(&self) -> Option<Lens> {
        self.lens
    }

    /// One decoded frame, in order; returns the frames now known to be registered.
    pub fn push(&mut self, index: u64, grey: Mat) -> Result<Vec<Registered>, PipelineError> {
        let cv = |what| move |e| PipelineError::cv(what, e);
        let img = Grey::of(&grey)
            .map_err(cv("reading a frame"))?
            .through(self.lens);
        let (reg, p) = (self.reg, self.p);
        let seg = self.segments.last_mut().expect("there is always a segment");
        // Has the sheet jumped? Enough edges seen and all of them shifted is a bump, not a hand.
        let shift = register::edge_shift(&img, &seg.reference, &reg);
        let seen: Vec<f64> = shift.iter().flatten().copied().collect();
        let moved = seen.len() >= p.bump_edges
            && seen.iter().filter(|s| s.abs() > p.bump_px).count() >= p.bump_edges;
        self.moved_for = if moved { self.moved_for + 1 } else { 0 };
        if self.moved_for >= p.bump_frames {
            if let Some((q, _)) = register::find_paper_through(&grey, &reg, None, self.lens)
                .map_err(cv("finding the sheet again"))?
            {
                // The moved frames: this one and the queue's last bump_frames − 1 (frames
                // the stages skip lie between them).
                let queued = p.bump_frames.saturating_sub(1).min(self.delay.len());
                let start = match queued {
                    0 => index,
                    k => self.delay[self.delay.len() - k].0,
                };
                seg.last = start.saturating_sub(1);
                seg.fits.retain(|(f, _)| *f < start);
                self.segments
                    .push(Segment::new(start, q, &self.scan_sheet)?);
                self.moved_for = 0;
            }
        } else if !moved
            && index.is_multiple_of(p.refine_every.max(1))
            && let Some((q, support)) = register::refine(&img, &seg.reference, &reg)
            && support >= p.refine_min_support
            && q.max_distance(&seg.reference) < p.refine_max_step_px
        {
            seg.fits.push((index, q));
            seg.reference = q;
            seg.residuals
                .extend(shift.iter().flatten().map(|s| s.abs()));
            // A drifting sheet: rectify with where it is now, once that is a cell away.
            if q.max_distance(&seg.streaming) > p.rectify_step_px {
                seg.streaming = q;
                seg.frame_to_scan = q.homography_to(&self.scan_sheet)?;
            }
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

    /// A frame the stages skip ([`Tracker::every`]): it belongs to the segment in use, so
    /// the registration covers every frame of the video to its last.
    pub fn skip(&mut self, index: u64) {
        let seg = self.segments.last_mut().expect("there is always a segment");
        seg.last = seg.last.max(index);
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

    /// The registration, piece by piece: each segment's fits smoothed and cut where the sheet
    /// drifted, all of a segment's pieces corrected by the features of its last rectified
    /// frame (`finals[k]`: the frame→grid homography it was rectified with, and the frame).
    /// Also the median edge residual (video px).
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
            // The fits are every stride-th frame's: the window reaches as many fits.
            let pieces = s.pieces(&TrackParams {
                smooth_frames: self.p.smooth_frames * self.stride,
                ..self.p
            });
            let Some(last) = pieces.last() else { continue };
            // The features see the last piece's pose; what they correct (the corners' own
            // bias, in the scan) holds for every piece of the segment.
            let corners = last.corners.homography_to(&self.scan_sheet)?;
            let fitted =
                register::overconstrained(&last.corners, &self.scan_sheet, &pairs, &self.reg)?;
            let correction = mul(&fitted, &invert(&corners).unwrap_or(crate::scene::IDENTITY));
            for piece in &pieces {
                out.push(RegistrationSegment {
                    first_frame: piece.first,
                    last_frame: piece.last,
                    frame_to_scan: if pieces.len() == 1 {
                        fitted
                    } else {
                        mul(&correction, &piece.corners.homography_to(&self.scan_sheet)?)
                    },
                });
            }
        }
        residuals.sort_by(f64::total_cmp);
        let median = residuals.get(residuals.len() / 2).copied().unwrap_or(0.0);
        Ok((out, median))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: f64, y: f64) -> Quad {
        Quad(
            [(0.0, 0.0), (200.0, 0.0), (200.0, 300.0), (0.0, 300.0)]
                .map(|(a, b)| Point { x: a + x, y: b + y }),
        )
    }

    #[test]
    fn a_still_sheet_is_one_piece_whatever_its_jitter() {
        // Fits jitter by ±0.1 px about one place.
        let fits: Vec<(u64, Quad)> = (0..300u64)
            .map(|f| {
                let j = ((f * 7919) % 21) as f64 / 100.0 - 0.1;
                (f, square(10.0 + j, 20.0 - j))
            })
            .collect();
        let p = pieces(&fits, 0, 299, &TrackParams::default());
        assert_eq!(p.len(), 1, "{p:?}");
        assert_eq!((p[0].first, p[0].last), (0, 299));
        assert!(p[0].corners.max_distance(&square(10.0, 20.0)) < 0.02);
    }

    #[test]
    fn a_drifting_sheet_is_cut_into_pieces_that_each_stay_close() {
        // Still for 100 frames, then 4 px over 200 frames, then still; one fit every frame
        // but for 20 frames a hand hid.
        let at = |f: u64| 4.0 * ((f as f64 - 100.0) / 200.0).clamp(0.0, 1.0);
        let fits: Vec<(u64, Quad)> = (0..400u64)
            .filter(|f| !(150..170).contains(f))
            .map(|f| (f, square(at(f), 0.0)))
            .collect();
        let params = TrackParams::default();
        let p = pieces(&fits, 0, 399, &params);
        assert!(p.len() > 10, "{}", p.len());
        assert_eq!(p[0].first, 0);
        assert_eq!(p.last().unwrap().last, 399);
        for w in p.windows(2) {
            assert_eq!(w[0].last + 1, w[1].first, "{w:?}");
        }
        for piece in &p {
            for f in piece.first..=piece.last {
                let off = piece.corners.max_distance(&square(at(f), 0.0));
                // Frames the hand hid lie up to 10 frames (0.2 px) from a fit.
                let hidden = (150..170).contains(&f);
                assert!(
                    off < if hidden { 0.5 } else { params.piece_px },
                    "frame {f}: {off}"
                );
            }
        }
        // Still stretches are one piece each.
        assert!(p[0].last >= 95 && p.last().unwrap().first <= 305, "{p:?}");
    }
}
