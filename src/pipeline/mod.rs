//! The automated pipeline (section 3 of the paper): registration, ink detection, keyframes,
//! elements and scan projection, streaming once over the video. [`run`] turns a video and a
//! scan into a [`Proposal`]; OpenCV's `Mat` stays inside this module.

pub mod arrival;
pub mod check;
pub mod clock;
pub mod grid;
pub mod ink;
pub mod lens;
pub mod paper;
pub mod params;
pub mod project;
pub mod rectify;
pub mod register;
pub mod roles;
pub mod scan;
pub mod scan_ink;
pub mod specks;
pub mod track;
pub mod video;

use std::path::{Path, PathBuf};

use opencv::core::Mat;

use crate::scene::{KeyframeCandidate, Point, RegistrationSegment};
use clock::Clock;
use grid::Grid;
use ink::{GridFrame, InkMethod};
pub use params::{Method, Params, ParamsError};
use rectify::Rectifier;
use track::{Registered, Tracker};

/// Why the pipeline stopped. Each names the file and says what to do.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("{0} does not exist or is not a file")]
    Missing(PathBuf),
    #[error("cannot use the video {path}: {why}")]
    BadVideo { path: PathBuf, why: String },
    #[error("the video {0} has no frames")]
    EmptyVideo(PathBuf),
    #[error(
        "the video {path} ends after {got} of the {expected} frames its header promises: it looks truncated; copy it again"
    )]
    Truncated {
        path: PathBuf,
        got: u64,
        expected: u64,
    },
    #[error("cannot use the scan {path}: {why}")]
    BadScan { path: PathBuf, why: String },
    #[error(
        "no sheet of paper found in the video {path} ({why}); the whole sheet must be visible, brighter than the table, in the first frames"
    )]
    NoPaper { path: PathBuf, why: String },
    #[error(
        "the scan {scan} does not match the video {video}: only {agree:.1}% of the scan's ink is dark in the video's last frames \
         (needs {need:.0}%; turned a quarter or half turn, at most {turned:.1}%); is it the scan of this painting, \
         and of the finished painting?"
    )]
    Mismatch {
        scan: PathBuf,
        video: PathBuf,
        agree: f64,
        need: f64,
        /// The best agreement with the scan turned by one, two or three quarter turns.
        turned: f64,
    },
    #[error(transparent)]
    Params(#[from] ParamsError),
    /// A scan too large to decode within the memory budget, or one sumie cannot size.
    #[error(transparent)]
    Budget(#[from] crate::budget::BudgetError),
    #[error("OpenCV failed while {what}: {source}")]
    Cv {
        what: &'static str,
        source: opencv::Error,
    },
}

impl PipelineError {
    pub(crate) fn cv(what: &'static str, source: opencv::Error) -> Self {
        Self::Cv { what, source }
    }
}

/// What the pipeline proposes for a curator (or `--auto`) to accept.
pub struct Proposal {
    pub video: video::VideoInfo,
    pub scan_width: u32,
    pub scan_height: u32,
    /// Where the sheet lies in the scan, and whether a bed showed around it.
    pub scan_sheet: [Point; 4],
    pub scan_sheet_found: bool,
    pub segments: Vec<RegistrationSegment>,
    pub candidates: Vec<KeyframeCandidate>,
    pub elements: Vec<project::ScanElement>,
    /// The plant's root, scan pixels.
    pub anchor: Point,
    /// Share of the scan's ink that is dark in the video's last frames.
    pub agreement: f64,
    /// Median distance (video px) between the sheet's edges and the registered outline.
    pub residual_px: f64,
    /// When each bit of the elements' ink arrived, on the grid…
    pub arrival: crate::timing::ArrivalMap,
    /// …and the last frame its paper was seen bare before that, where the method knows (the
    /// frames between were hidden by the hand, the arm or a shadow).
    pub bare: crate::timing::ArrivalMap,
    /// The lens distortion the registration undoes, if any.
    pub lens: Option<crate::scene::Lens>,
    /// Ink drops on bare paper, not elements.
    pub specks: Vec<crate::scene::Speck>,
    /// What the pipeline was unsure of, for the summary, session.json and the review.
    pub warnings: Vec<String>,
    /// The parameters the run used, as session.json records them.
    pub params: Option<serde_json::Value>,
    /// The scan lay turned on the scanner: this many quarter turns clockwise make it upright,
    /// and every scan figure here is of the upright scan.
    pub scan_turns: u8,
}

/// Long stages report `(stage, done, total)`.
pub type Progress<'a> = &'a mut dyn FnMut(&'static str, u64, u64);

/// Runs the whole pipeline on `video_path` and `scan_path`: the scan, then one pass over the
/// video (decode → track → rectify → ink method), then the checks, the elements at scan
/// resolution, and the registration.
pub fn run(
    video_path: &Path,
    scan_path: &Path,
    params: &Params,
    progress: Progress,
) -> Result<Proposal, PipelineError> {
    let scan = scan::load(scan_path, &params.scan, &params.scan_ink, &params.register)?;
    match run_on(video_path, scan_path, scan, true, params, progress)? {
        Run::Done(p) => Ok(*p),
        Run::Turned(turns, scan) => {
            // The scan lay turned on the scanner: once more, with it upright.
            let scan = scan
                .turned(turns)
                .map_err(|e| PipelineError::cv("turning the scan upright", e))?;
            match run_on(video_path, scan_path, scan, false, params, progress)? {
                Run::Done(mut p) => {
                    p.scan_turns = turns;
                    Ok(*p)
                }
                Run::Turned(..) => unreachable!("an upright scan is not turned again"),
            }
        }
    }
}

/// What one pass made: the proposal, or the finding that the scan lies turned by this many
/// quarter turns clockwise (and the scan, to turn).
enum Run {
    Done(Box<Proposal>),
    Turned(u8, scan::Scan),
}

fn run_on(
    video_path: &Path,
    scan_path: &Path,
    scan: scan::Scan,
    may_turn: bool,
    params: &Params,
    progress: Progress,
) -> Result<Run, PipelineError> {
    let cv = |what| move |e| PipelineError::cv(what, e);
    let info = video::probe(video_path)?;
    // The stages look at every stride-th frame; the rest are decoded and timed only. The
    // paper's literal method counts its thresholds in the video's frames: it sees them all.
    let stride = match params.method {
        Method::Arrival => params.video.stride(info.fps),
        Method::Paper => 1,
    };
    let mut frames = video::Frames::start_every(video_path, stride)?;
    let Some(first) = frames.next_timed() else {
        frames.finish()?;
        return Err(PipelineError::EmptyVideo(video_path.to_owned()));
    };
    let tracker = Tracker::start(
        &first.grey,
        scan.sheet,
        &params.register,
        &params.track,
        &params.lens,
    )?
    .ok_or_else(|| PipelineError::NoPaper {
        path: video_path.to_owned(),
        why: "no bright four-sided region with straight edges".to_owned(),
    })?
    .every(stride);
    let lens = tracker.lens();
    let grid = grid_for(
        &tracker.first_quad(),
        &scan.sheet,
        (scan.width, scan.height),
        params.register.max_grid_scale,
    );
    let ink = scan
        .ink_on(grid, params.scan.cell_share)
        .map_err(cv("putting the scan's ink on the grid"))?;
    let sheet = scan.sheet_on(grid);
    let method = ink::start(params, grid, &ink, &sheet, stride);
    let rectifier = Rectifier::new(grid, params.light, lens);

    let total = info.frames.max(1);
    let mut streamed = stream(&mut frames, first, tracker, rectifier, method, &mut |i| {
        progress("frames", i + 1, total);
    })?;
    let decoded = frames.finish()?;
    if decoded == 0 {
        return Err(PipelineError::EmptyVideo(video_path.to_owned()));
    }
    if check::truncated(decoded, info.frames, &params.check) {
        return Err(PipelineError::Truncated {
            path: video_path.to_owned(),
            got: decoded,
            expected: info.frames,
        });
    }
    let agreement = streamed.last.as_ref().map_or(0.0, |last| {
        check::agreement(last, &ink.sure, &sheet, params.arrival.dark_fraction)
    });
    if agreement < params.check.min_agreement {
        let mut best_turned = 0.0;
        if let Some(last) = &streamed.last {
            let turned = check::agreement_turned(
                last,
                (grid.width, grid.height),
                &ink.sure,
                &sheet,
                params.arrival.dark_fraction,
            );
            let best = (1..4u8)
                .max_by(|a, b| turned[*a as usize].total_cmp(&turned[*b as usize]))
                .expect("three turns");
            best_turned = turned[best as usize];
            if may_turn && best_turned >= params.check.min_agreement {
                return Ok(Run::Turned(best, scan));
            }
        }
        return Err(PipelineError::Mismatch {
            scan: scan_path.to_owned(),
            video: video_path.to_owned(),
            agree: agreement * 100.0,
            need: params.check.min_agreement * 100.0,
            turned: best_turned * 100.0,
        });
    }
    let mut warnings = Vec::new();
    if agreement < params.check.warn_agreement {
        warnings.push(format!(
            "the scan matches the video only marginally: {:.0}% of its ink is dark in the video's last frames \
             (a scan of the very painting measured at least {:.0}%, one of another painting of the same subject \
             up to {:.0}%); check that it is the scan of this painting, finished, and look at the registration",
            agreement * 100.0,
            check::MEASURED_WORST_MATCH * 100.0,
            check::MEASURED_BEST_SAME_SUBJECT * 100.0
        ));
    }

    let fps = if info.fps > 0.0 {
        info.fps
    } else {
        params.check.fallback_fps
    };
    progress("elements", 0, 1);
    // A variable frame rate is timed by the frames' own timestamps.
    let clock = Clock::from_timestamps(fps, std::mem::take(&mut streamed.ms));
    let found = streamed.method.finish(&clock)?;
    progress("project", 0, found.elements.len() as u64);
    let how = match params.method {
        Method::Paper => project::Inflate::Interpolate,
        Method::Arrival => project::Inflate::ToScanInk,
    };
    let mut elements = project::project(&found.elements, grid, &scan, how)
        .map_err(cv("projecting elements to the scan"))?;
    let proposed = roles::propose(&elements, &scan.sheet.0, &params.roles);
    for (e, role) in elements.iter_mut().zip(proposed) {
        e.role = role;
    }
    progress(
        "project",
        found.elements.len() as u64,
        found.elements.len() as u64,
    );
    let mut arrival =
        crate::timing::ArrivalMap::empty(scan.width as u32, scan.height as u32, grid.scale as u32);
    // Still empty: the bare-paper frames go on a map of the same size.
    let mut bare = arrival.clone();
    for (i, t) in found.arrival.iter().enumerate() {
        if let Some(t) = t {
            arrival.set(i, *t);
            if let Some(Some((since, _))) = found.intervals.get(i)
                && since < t
            {
                bare.set(i, *since);
            }
        }
    }
    // Drops from the brush: specks on bare paper, or the ink of the element they touch.
    let (elements, specks) =
        specks::sort_out(elements, &scan.sheet.0, &arrival, &clock, &params.specks);
    // The plant's root, from the plant alone: a signature or seal may lie lower on the sheet.
    let anchor = project::anchor(
        elements
            .iter()
            .filter(|e| e.role == crate::scene::Role::Plant),
        &params.project,
    );

    let scan_grid = scan
        .grey_on(grid)
        .map_err(cv("putting the scan on the grid"))?;
    let (segments, residual_px) = streamed
        .tracker
        .finish(&streamed.finals, &scan_grid, grid)?;
    Ok(Run::Done(Box::new(Proposal {
        video: video::VideoInfo {
            frames: decoded,
            ..info
        },
        scan_width: scan.width as u32,
        scan_height: scan.height as u32,
        scan_sheet: scan.sheet.0,
        scan_sheet_found: scan.sheet_found,
        segments,
        candidates: found.candidates,
        elements,
        anchor,
        agreement,
        residual_px,
        arrival,
        bare,
        lens,
        specks,
        warnings,
        params: Some(serde_json::to_value(params).expect("params serialise")),
        scan_turns: 0,
    })))
}

/// The paper grid: the scan's pixels scaled down by the whole number that brings the sheet to
/// about its size in the video, so neither is resampled much.
fn grid_for(
    frame_sheet: &register::Quad,
    scan_sheet: &register::Quad,
    (w, h): (usize, usize),
    max_scale: usize,
) -> Grid {
    let ratio = scan_sheet.top_width() / frame_sheet.top_width().max(1.0);
    Grid::new(w, h, (ratio.round() as usize).clamp(1, max_scale.max(1)))
}

/// What streaming the video leaves.
struct Streamed {
    tracker: Tracker,
    method: Box<dyn InkMethod>,
    finals: Vec<Option<(crate::scene::Mat3, Mat)>>,
    /// The last frame on the grid.
    last: Option<GridFrame>,
    /// Each frame's timestamp (ms), by index.
    ms: Vec<f64>,
}

/// One pass over the video. Tracking runs here, beside the decoder's thread; rectifying and
/// the method's per-frame work run on a thread of their own, so both cores stay busy.
fn stream(
    frames: &mut video::Frames,
    first: video::Frame,
    mut tracker: Tracker,
    mut rectifier: Rectifier,
    mut method: Box<dyn InkMethod>,
    progress: &mut dyn FnMut(u64),
) -> Result<Streamed, PipelineError> {
    type Done = (Box<dyn InkMethod>, Rectifier, Option<GridFrame>);
    let (to_worker, from_tracker) = std::sync::mpsc::sync_channel::<Registered>(8);
    let worker = std::thread::spawn(move || -> Result<Done, PipelineError> {
        let mut last = None;
        for r in from_tracker {
            let f = rectifier.rectify(&r)?;
            method.push(&f)?;
            last = Some(f);
        }
        Ok((method, rectifier, last))
    });
    let mut pending = Some(first);
    let mut worker_gone = false;
    let mut ms = Vec::new();
    'frames: loop {
        let Some(frame) = pending.take().or_else(|| frames.next_timed()) else {
            break;
        };
        let thinned = frame.thinned();
        let video::Frame { index, ms: t, grey } = frame;
        if index as usize == ms.len() {
            ms.push(t);
        }
        if thinned {
            // Timed, not looked at; registered with the frames around it.
            tracker.skip(index);
            progress(index);
            continue;
        }
        for r in tracker.push(index, grey)? {
            if to_worker.send(r).is_err() {
                // The worker stopped on an error; joining it below reports it.
                worker_gone = true;
                break 'frames;
            }
        }
        progress(index);
    }
    if !worker_gone {
        for r in tracker.flush() {
            if to_worker.send(r).is_err() {
                break;
            }
        }
    }
    drop(to_worker);
    let (method, rectifier, last) = worker.join().unwrap_or_else(|_| {
        Err(PipelineError::cv(
            "processing frames",
            opencv::Error::new(opencv::core::StsError, "the worker thread panicked"),
        ))
    })?;
    Ok(Streamed {
        tracker,
        method,
        finals: rectifier.finals(),
        last,
        ms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Point;

    #[test]
    fn the_grid_brings_the_sheet_to_about_its_size_in_the_video() {
        let q = |w: f64| {
            register::Quad([
                Point { x: 0.0, y: 0.0 },
                Point { x: w, y: 0.0 },
                Point { x: w, y: w },
                Point { x: 0.0, y: w },
            ])
        };
        let g = grid_for(&q(250.0), &q(1380.0), (1500, 2000), 16);
        assert_eq!((g.scale, g.width, g.height), (6, 250, 334));
        // A scan smaller than the video's sheet is not upsampled.
        assert_eq!(grid_for(&q(500.0), &q(300.0), (320, 320), 16).scale, 1);
    }
}
