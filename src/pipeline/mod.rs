//! The automated pipeline (section 3 of the paper): registration, ink detection, keyframes,
//! elements and scan projection, streaming once over the video. [`run`] turns a video and a
//! scan into a [`Proposal`]; OpenCV's `Mat` stays inside this module.

pub mod arrival;
pub mod grid;
pub mod paper;
pub mod project;
pub mod register;
pub mod scan;
pub mod video;

use std::path::{Path, PathBuf};

use opencv::core::{Mat, Scalar, Size};
use opencv::prelude::*;

use crate::scene::{KeyframeCandidate, Mat3, Point, RegistrationSegment, apply, invert, mul};
use grid::{Grid, GridElement};
use register::{Grey, Quad, RegisterParams};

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
        "the scan {scan} does not match the video {video}: only {agree:.0}% of the scan's ink is dark in the video's last frames \
         (needs {need:.0}%); is it the scan of this painting, the right way up?"
    )]
    Mismatch {
        scan: PathBuf,
        video: PathBuf,
        agree: f64,
        need: f64,
    },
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

/// Below this share of the scan's ink seen dark at the video's end, the scan is not this painting.
const MIN_AGREEMENT: f64 = 0.5;

/// Which method turns frames into elements.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Per-pixel ink-arrival times, clustered in time (beats the paper on hands, joins and pale ink).
    #[default]
    Arrival,
    /// The paper's literal method: thresholds, temporal AND, Hu moments, four keyframe stages.
    Paper,
}

/// Everything the pipeline can be told.
#[derive(Clone, Copy, Debug, Default)]
pub struct Params {
    pub method: Method,
    pub register: RegisterParams,
    pub scan: scan::ScanParams,
    pub arrival: arrival::ArrivalParams,
    pub paper: paper::PaperParams,
}

impl Params {
    /// Defaults with merging of two-stroke elements switched on or off.
    #[must_use]
    pub fn with_merge(merge: bool) -> Self {
        let mut p = Self::default();
        p.arrival.merge = merge;
        p.paper.merge = merge;
        p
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
    /// When each bit of the elements' ink arrived, on the grid.
    pub arrival: crate::timing::ArrivalMap,
    /// The lens distortion the registration undoes, if any.
    pub lens: Option<crate::scene::Lens>,
    /// Ink drops on bare paper, not elements.
    pub specks: Vec<crate::scene::Speck>,
    /// What the pipeline was unsure of, for the summary, session.json and the review.
    pub warnings: Vec<String>,
    /// The parameters the run used, as session.json records them.
    pub params: Option<serde_json::Value>,
}

/// Long stages report `(stage, done, total)`.
pub type Progress<'a> = &'a mut dyn FnMut(&'static str, u64, u64);

/// One camera pose while it lasts.
struct Segment {
    first: u64,
    last: u64,
    /// The sheet's corners as first found, which the per-frame work uses.
    quad: Quad,
    /// Sub-pixel corners from every clean frame, averaged at the end.
    sum: [Point; 4],
    count: u32,
    residuals: Vec<f64>,
}

impl Segment {
    fn new(first: u64, quad: Quad) -> Self {
        Self {
            first,
            last: first,
            quad,
            sum: quad.0,
            count: 1,
            residuals: Vec::new(),
        }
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

/// Where registered frames go: rectified into the grid and handed to the method's stage.
struct Sink {
    grid: Grid,
    arrival: Option<arrival::Arrival>,
    paper: Option<paper::PaperMethod>,
    /// The last frame rectified, for checking the scan against the video.
    last: Mat,
    /// The warp of the current segment as remap tables.
    maps: Option<(Mat3, Mat, Mat)>,
    /// The paper's brightness, refreshed every few frames.
    light: Mat,
    /// Per segment, the homography its frames were rectified with and its last frame.
    finals: Vec<(Mat3, Mat)>,
}

/// Remap tables for warping a frame into the grid with `to_grid` (frame px → grid px).
fn warp_maps(to_grid: &Mat3, grid: Grid) -> opencv::Result<(Mat3, Mat, Mat)> {
    let inv = invert(to_grid).unwrap_or(crate::scene::IDENTITY);
    let (w, h) = (grid.width, grid.height);
    let mut xy = Mat::new_rows_cols_with_default(
        h as i32,
        w as i32,
        opencv::core::CV_32FC2,
        Scalar::all(0.0),
    )?;
    {
        let d: &mut [opencv::core::Vec2f] = xy.data_typed_mut()?;
        for y in 0..h {
            for x in 0..w {
                let p = apply(
                    &inv,
                    Point {
                        x: x as f64,
                        y: y as f64,
                    },
                );
                d[y * w + x] = opencv::core::Vec2f::from([p.x as f32, p.y as f32]);
            }
        }
    }
    let (mut m1, mut m2) = (Mat::default(), Mat::default());
    opencv::imgproc::convert_maps(
        &xy,
        &opencv::core::no_array(),
        &mut m1,
        &mut m2,
        opencv::core::CV_16SC2,
        false,
    )?;
    Ok((*to_grid, m1, m2))
}

impl Sink {
    fn push(&mut self, index: u64, grey: &Mat, to_grid: &Mat3) -> Result<(), PipelineError> {
        let cv = |what| move |e| PipelineError::cv(what, e);
        // The warp's per-pixel source coordinates change only with the segment: compute them
        // once as fixed-point maps and remap every frame.
        if self.maps.as_ref().is_none_or(|m| m.0 != *to_grid) {
            self.maps = Some(warp_maps(to_grid, self.grid).map_err(cv("building the warp"))?);
        }
        let (_, m1, m2) = self.maps.as_ref().expect("maps were just built");
        let mut rect = Mat::default();
        opencv::imgproc::remap(
            grey,
            &mut rect,
            m1,
            m2,
            opencv::imgproc::INTER_LINEAR,
            opencv::core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .map_err(cv("rectifying a frame"))?;
        if let Some(a) = self.arrival.as_mut() {
            // Room light drifts over seconds: re-estimating it every third frame is plenty.
            if index.is_multiple_of(3)
                || self.light.empty()
                || self.light.size().ok() != rect.size().ok()
            {
                self.light = paper_light(&rect).map_err(cv("estimating the paper's light"))?;
            }
            let light = &self.light;
            a.push(
                rect.data_bytes().map_err(cv("reading a frame"))?,
                light.data_bytes().map_err(cv("reading a frame"))?,
            );
        }
        if let Some(p) = self.paper.as_mut() {
            p.push(index, &rect)
                .map_err(cv("detecting ink (paper method)"))?;
        }
        // Keep each segment's last frame: its painted features overconstrain the corners.
        match self.finals.last_mut() {
            Some((h, r)) if h == to_grid => *r = rect.clone(),
            _ => self.finals.push((*to_grid, rect.clone())),
        }
        self.last = rect;
        Ok(())
    }
}

/// The sheet's corners and matched painted features together: RANSAC keeps the features that
/// agree, and one least-squares fit takes both.
fn overconstrained(
    frame: &Quad,
    scan: &Quad,
    pairs: &[(Point, Point)],
) -> Result<Mat3, PipelineError> {
    const MIN: usize = 12;
    if pairs.len() < MIN {
        return quad_homography(frame, scan);
    }
    let cv = |what| move |e| PipelineError::cv(what, e);
    let pts = |v: &mut dyn Iterator<Item = Point>| -> opencv::core::Vector<opencv::core::Point2f> {
        v.map(|p| opencv::core::Point2f::new(p.x as f32, p.y as f32))
            .collect()
    };
    let (src, dst) = (
        pts(&mut pairs.iter().map(|p| p.0)),
        pts(&mut pairs.iter().map(|p| p.1)),
    );
    let mut mask = Mat::default();
    opencv::calib3d::find_homography(&src, &dst, &mut mask, opencv::calib3d::RANSAC, 6.0)
        .map_err(cv("fitting features"))?;
    let keep: Vec<&(Point, Point)> = pairs
        .iter()
        .zip(mask.data_bytes().map_err(cv("reading inliers"))?)
        .filter(|(_, m)| **m != 0)
        .map(|(p, _)| p)
        .collect();
    if keep.len() < MIN {
        return quad_homography(frame, scan);
    }
    // The sheet's edges are fitted along hundreds of sub-pixel samples, the features only at
    // the grid's resolution: the corners carry three times the features' weight.
    let weight = (3 * keep.len()).div_ceil(4);
    let mut a: Vec<Point> = keep.iter().map(|p| p.0).collect();
    let mut b: Vec<Point> = keep.iter().map(|p| p.1).collect();
    for _ in 0..weight {
        a.extend(frame.0);
        b.extend(scan.0);
    }
    let h = opencv::calib3d::find_homography(
        &pts(&mut a.into_iter()),
        &pts(&mut b.into_iter()),
        &mut Mat::default(),
        0,
        3.0,
    )
    .map_err(cv("fitting corners and features"))?;
    mat3(&h).map_err(cv("reading the homography"))
}

/// A 3×3 `f64` OpenCV matrix as row-major arrays.
fn mat3(h: &Mat) -> opencv::Result<Mat3> {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = *h.at_2d::<f64>(i as i32, j as i32)?;
        }
    }
    Ok(m)
}

/// The homography taking `from`'s corners to `to`'s.
fn quad_homography(from: &Quad, to: &Quad) -> Result<Mat3, PipelineError> {
    let pts = |q: &Quad| -> opencv::core::Vector<opencv::core::Point2f> {
        q.0.iter()
            .map(|p| opencv::core::Point2f::new(p.x as f32, p.y as f32))
            .collect()
    };
    let h = opencv::calib3d::find_homography(&pts(from), &pts(to), &mut Mat::default(), 0, 3.0)
        .map_err(|e| PipelineError::cv("fitting the homography", e))?;
    mat3(&h).map_err(|e| PipelineError::cv("reading the homography", e))
}

/// The local brightness of bare paper: a max filter (the sheet is the brightest thing on the
/// table, so hands and ink do not pull it down), smoothed, at a quarter resolution.
fn paper_light(grey: &Mat) -> opencv::Result<Mat> {
    let (w, h) = (grey.cols(), grey.rows());
    let mut small = Mat::default();
    opencv::imgproc::resize(
        grey,
        &mut small,
        Size::new((w / 4).max(1), (h / 4).max(1)),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )?;
    let k = opencv::imgproc::get_structuring_element(
        opencv::imgproc::MORPH_RECT,
        Size::new(7, 7),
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
        3.0,
        3.0,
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

/// Runs the whole pipeline on `video_path` and `scan_path`.
pub fn run(
    video_path: &Path,
    scan_path: &Path,
    params: &Params,
    progress: Progress,
) -> Result<Proposal, PipelineError> {
    let cv = |what| move |e| PipelineError::cv(what, e);
    let scan = scan::load(scan_path, &params.scan, &params.register)?;
    let info = video::probe(video_path)?;
    let mut frames = video::Frames::start(video_path)?;

    // The first frame fixes the grid and the first segment.
    let Some((_, first)) = frames.next_frame() else {
        frames.finish()?;
        return Err(PipelineError::EmptyVideo(video_path.to_owned()));
    };
    let no_paper = |why: &str| PipelineError::NoPaper {
        path: video_path.to_owned(),
        why: why.to_owned(),
    };
    let (quad, _) = register::find_paper(&first, &params.register, None)
        .map_err(cv("finding the sheet"))?
        .ok_or_else(|| no_paper("no bright four-sided region with straight edges"))?;
    let scale = {
        let frame_w = (quad.0[1].x - quad.0[0].x).hypot(quad.0[1].y - quad.0[0].y);
        let scan_w =
            (scan.sheet.0[1].x - scan.sheet.0[0].x).hypot(scan.sheet.0[1].y - scan.sheet.0[0].y);
        ((scan_w / frame_w.max(1.0)).round() as usize).clamp(1, 16)
    };
    let grid = Grid::new(scan.width, scan.height, scale);
    let ink = scan
        .ink_on(grid)
        .map_err(cv("putting the scan's ink on the grid"))?;
    let sheet = scan.sheet_on(grid);
    let arrival = (params.method == Method::Arrival)
        .then(|| arrival::Arrival::new(grid, &ink, &sheet, params.arrival));
    let paper = (params.method == Method::Paper)
        .then(|| paper::PaperMethod::new(grid, &sheet, params.paper));

    let mut segments = vec![Segment::new(0, quad)];
    let mut to_grid = mul(&grid.from_scan(), &quad_homography(&quad, &scan.sheet)?);
    let mut moved_for = 0usize;
    let sink = Sink {
        grid,
        arrival,
        paper,
        last: Mat::default(),
        maps: None,
        light: Mat::default(),
        finals: Vec::new(),
    };
    // Rectifying and the method's per-frame work run on a thread of their own, beside the
    // decoder's and this one's registration, so both cores stay busy.
    let (to_sink, sink_rx) = std::sync::mpsc::sync_channel::<(u64, Mat, Mat3)>(8);
    let worker = std::thread::spawn(move || -> Result<Sink, PipelineError> {
        let mut sink = sink;
        for (i, g, h) in sink_rx {
            sink.push(i, &g, &h)?;
        }
        Ok(sink)
    });
    let join = |worker: std::thread::JoinHandle<Result<Sink, PipelineError>>| {
        worker.join().unwrap_or_else(|_| {
            Err(PipelineError::cv(
                "processing frames",
                opencv::Error::new(opencv::core::StsError, "the worker thread panicked"),
            ))
        })
    };
    // Frames wait here until they are known not to belong to a bump still being confirmed,
    // so no frame is ever rectified with the wrong homography.
    let mut delay: std::collections::VecDeque<(u64, Mat)> = std::collections::VecDeque::new();
    let mut pending = Some((0u64, first));
    let total = info.frames.max(1);
    let mut sink_failed = false;
    loop {
        let (index, grey) = match pending.take() {
            Some(f) => f,
            None => match frames.next_frame() {
                Some(f) => f,
                None => break,
            },
        };
        let img = Grey::of(&grey).map_err(cv("reading a frame"))?;
        let seg = segments.last_mut().expect("there is always a segment");
        // Has the sheet moved? Three edges seen and all shifted means a bump, not a hand.
        let shift = register::edge_shift(&img, &seg.quad, &params.register);
        let seen_edges: Vec<f64> = shift.iter().flatten().copied().collect();
        let moved = seen_edges.len() >= 3
            && seen_edges
                .iter()
                .filter(|s| s.abs() > params.register.bump_px)
                .count()
                >= 3;
        moved_for = if moved { moved_for + 1 } else { 0 };
        if moved_for >= params.register.bump_frames {
            if let Some((q, _)) = register::find_paper(&grey, &params.register, None)
                .map_err(cv("finding the sheet again"))?
            {
                let start = index + 1 - params.register.bump_frames as u64;
                seg.last = start.saturating_sub(1);
                segments.push(Segment::new(start, q));
                to_grid = mul(&grid.from_scan(), &quad_homography(&q, &scan.sheet)?);
                moved_for = 0;
            }
        } else if !moved
            && index % 5 == 0
            && let Some((q, support)) = register::refine(&img, &seg.quad, &params.register)
            && support >= 20
            && q.max_distance(&seg.quad) < 1.5
        {
            seg.add(&q);
            seg.residuals
                .extend(shift.iter().flatten().map(|s| s.abs()));
        }
        segments.last_mut().expect("there is always a segment").last = index;
        delay.push_back((index, grey));
        // Frames before a suspected bump go out with the old homography; a confirmed bump's
        // frames stay queued and go out with the new one.
        while delay.len() > params.register.bump_frames.max(1)
            || (moved_for == 0 && delay.len() > 1)
        {
            let (i, g) = delay.pop_front().expect("the queue is not empty");
            if to_sink.send((i, g, to_grid)).is_err() {
                // The frame worker stopped on an error; joining it below reports it.
                sink_failed = true;
                break;
            }
        }
        if sink_failed {
            break;
        }
        progress("frames", index + 1, total);
    }
    while let Some((i, g)) = delay.pop_front() {
        if to_sink.send((i, g, to_grid)).is_err() {
            break;
        }
    }
    drop(to_sink);
    let sink = join(worker)?;
    let Sink {
        arrival,
        paper,
        last: last_grid,
        finals,
        ..
    } = sink;
    let decoded = frames.finish()?;
    if decoded == 0 {
        return Err(PipelineError::EmptyVideo(video_path.to_owned()));
    }
    if info.frames > 30 && decoded * 100 < info.frames * 97 {
        return Err(PipelineError::Truncated {
            path: video_path.to_owned(),
            got: decoded,
            expected: info.frames,
        });
    }

    // How much of the scan's ink the video's last frame shows dark: a wrong scan shows little.
    let agreement = {
        let light = paper_light(&last_grid).map_err(cv("estimating the paper's light"))?;
        let (g, l) = (
            last_grid.data_bytes().map_err(cv("reading a frame"))?,
            light.data_bytes().map_err(cv("reading a frame"))?,
        );
        let (mut n, mut dark) = (0u64, 0u64);
        for i in (0..grid.len()).filter(|&i| ink.data[i] != 0 && sheet.data[i] != 0 && g[i] != 0) {
            n += 1;
            dark +=
                u64::from(f32::from(g[i]) < f32::from(l[i]) * (1.0 - params.arrival.dark_fraction));
        }
        if n == 0 { 0.0 } else { dark as f64 / n as f64 }
    };
    if agreement < MIN_AGREEMENT {
        return Err(PipelineError::Mismatch {
            scan: scan_path.to_owned(),
            video: video_path.to_owned(),
            agree: agreement * 100.0,
            need: MIN_AGREEMENT * 100.0,
        });
    }

    let fps = if info.fps > 0.0 { info.fps } else { 30.0 };
    let (elements, candidates, arrived): (Vec<GridElement>, Vec<KeyframeCandidate>, Vec<_>) =
        match (arrival, paper) {
            (Some(a), _) => {
                progress("elements", 0, 1);
                let out = a.finish(fps);
                (out.elements, out.candidates, out.arrival)
            }
            (None, Some(p)) => {
                let out = p.finish().map_err(cv("finishing the paper method"))?;
                (out.elements, out.candidates, out.arrival)
            }
            (None, None) => (Vec::new(), Vec::new(), Vec::new()),
        };
    let mut arrival_map =
        crate::timing::ArrivalMap::empty(scan.width as u32, scan.height as u32, grid.scale as u32);
    for (i, t) in arrived.iter().enumerate() {
        if let Some(t) = t {
            arrival_map.set(i, *t);
        }
    }
    progress("project", 0, elements.len() as u64);
    let how = if params.method == Method::Paper {
        project::Inflate::Interpolate
    } else {
        project::Inflate::ToScanInk
    };
    let projected = project::project(&elements, grid, &scan, how)
        .map_err(cv("projecting elements to the scan"))?;
    progress("project", elements.len() as u64, elements.len() as u64);
    let anchor = project::anchor(&projected);

    let mut residuals = Vec::new();
    let scan_grid = scan
        .grey_on(grid)
        .map_err(cv("putting the scan on the grid"))?;
    let registration = segments
        .iter()
        .enumerate()
        .map(|(k, s)| {
            residuals.extend(&s.residuals);
            let pairs = match finals.get(k) {
                Some((h, rect)) => {
                    register::feature_pairs(rect, &scan_grid, h, &grid.to_scan(), 2.0)
                        .map_err(cv("matching features"))?
                }
                None => Vec::new(),
            };
            let h = overconstrained(&s.corners(), &scan.sheet, &pairs)?;
            Ok(RegistrationSegment {
                first_frame: s.first,
                last_frame: s.last,
                frame_to_scan: h,
            })
        })
        .collect::<Result<Vec<_>, PipelineError>>()?;
    residuals.sort_by(f64::total_cmp);
    Ok(Proposal {
        video: video::VideoInfo {
            frames: decoded,
            ..info
        },
        scan_width: scan.width as u32,
        scan_height: scan.height as u32,
        scan_sheet: scan.sheet.0,
        scan_sheet_found: scan.sheet_found,
        segments: registration,
        candidates,
        elements: projected,
        anchor,
        agreement,
        residual_px: residuals.get(residuals.len() / 2).copied().unwrap_or(0.0),
        arrival: arrival_map,
        lens: None,
        specks: Vec::new(),
        warnings: Vec::new(),
        params: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn features_and_corners_fit_one_homography_and_outliers_are_ignored() {
        let h: Mat3 = [[5.8, 0.3, -1100.0], [-0.05, 5.9, -90.0], [0.0, 0.0007, 1.0]];
        let frame = Quad([
            Point { x: 190.0, y: 50.0 },
            Point { x: 430.0, y: 48.0 },
            Point { x: 475.0, y: 444.0 },
            Point { x: 165.0, y: 446.0 },
        ]);
        let scan = frame.map(&h);
        let mut pairs: Vec<(Point, Point)> = (0..40)
            .map(|k| {
                let p = Point {
                    x: 200.0 + f64::from(k % 8) * 30.0,
                    y: 80.0 + f64::from(k / 8) * 70.0,
                };
                (p, apply(&h, p))
            })
            .collect();
        // Five bad matches, far off.
        for k in 0..5 {
            let p = Point {
                x: 250.0 + f64::from(k) * 20.0,
                y: 300.0,
            };
            let q = apply(&h, p);
            pairs.push((
                p,
                Point {
                    x: q.x + 80.0,
                    y: q.y - 60.0,
                },
            ));
        }
        let fit = overconstrained(&frame, &scan, &pairs).unwrap();
        for p in [Point { x: 300.0, y: 250.0 }, Point { x: 180.0, y: 420.0 }] {
            let (a, b) = (apply(&fit, p), apply(&h, p));
            assert!((a.x - b.x).hypot(a.y - b.y) < 0.05, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn too_few_features_leave_the_corners_alone() {
        let frame = Quad([
            Point { x: 0.0, y: 0.0 },
            Point { x: 100.0, y: 0.0 },
            Point { x: 100.0, y: 100.0 },
            Point { x: 0.0, y: 100.0 },
        ]);
        let scan = frame.map(&[[2.0, 0.0, 5.0], [0.0, 2.0, 7.0], [0.0, 0.0, 1.0]]);
        let junk = vec![(Point { x: 10.0, y: 10.0 }, Point { x: 900.0, y: 900.0 }); 3];
        let fit = overconstrained(&frame, &scan, &junk).unwrap();
        let q = apply(&fit, Point { x: 50.0, y: 50.0 });
        assert!(
            (q.x - 105.0).abs() < 1e-6 && (q.y - 107.0).abs() < 1e-6,
            "{q:?}"
        );
    }
}
