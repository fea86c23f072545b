//! Reading the capture: OpenCV's decoder on a thread of its own, handing grey frames (with
//! their timestamps) to the stages through a small bounded queue, so decoding and processing
//! keep both cores busy while memory stays flat however long the video is. Videos as people
//! have them are taken as they come: any container OpenCV's FFmpeg reads, rotation metadata
//! applied, variable frame rates timed by each frame's own timestamp, and frames larger than
//! the working size (4K) scaled down as they are decoded. A header claiming an absurd size or
//! length is refused before anything is decoded ([`crate::budget`]).

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, sync_channel};
use std::thread::JoinHandle;

use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::videoio::{
    CAP_ANY, CAP_PROP_FPS, CAP_PROP_FRAME_COUNT, CAP_PROP_FRAME_HEIGHT, CAP_PROP_FRAME_WIDTH,
    CAP_PROP_POS_MSEC, VideoCapture,
};

use serde::{Deserialize, Serialize};

use super::PipelineError;
use crate::budget::{MAX_VIDEO_FRAMES, MAX_VIDEO_PIXELS};

/// The most pixels a frame keeps: larger frames are scaled down by a whole factor until they
/// fit (UHD 3840×2160 becomes 1920×1080), so a 4K capture costs what an HD one does.
pub const WORK_PIXELS: u64 = 2_300_000;

/// How the video's frames are read.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VideoParams {
    /// The stages look at frames at about this rate at most (frames per second; 0: every
    /// frame): a video made faster is read every 2nd, 3rd, … frame, the rest decoded and
    /// timed but not looked at. A brush stroke lasts a second or more, a hand lifts for a
    /// few tenths, and the review still steps through every frame; at 30 fps this halves the
    /// work per frame. Other parameters counted in frames count the frames looked at. (The
    /// paper's literal method, `--method paper`, counts its thresholds in the video's frames
    /// and looks at every one.) Measured 2026-12-23 over the 45 end-to-end quality runs: at 15,
    /// means recall 0.997, precision 0.997 and mean IoU 0.915, as at every frame (0.997 /
    /// 0.997 / 0.915 on 2026-12-20), registration 0.110–0.246 px; `scripts/bench`, 1.42× decode
    /// at 640×480 where every frame took 2.68×. Other rates were not measured.
    pub analysis_fps: f64,
}

impl Default for VideoParams {
    fn default() -> Self {
        Self { analysis_fps: 15.0 }
    }
}

impl VideoParams {
    /// Every how many frames of a `fps` video the stages look at one: the whole number that
    /// brings the rate nearest `analysis_fps` (never below 1).
    #[must_use]
    pub fn stride(&self, fps: f64) -> u64 {
        if self.analysis_fps > 0.0 && fps.is_finite() && fps > 0.0 {
            ((fps / self.analysis_fps).round() as u64).max(1)
        } else {
            1
        }
    }
}

/// Keeps OpenCV's own warnings (a GStreamer backend tried and passed over, say) off stderr:
/// sumie says what went wrong itself, one line per problem.
pub fn quiet_logs() {
    let _ = opencv::core::set_log_level(opencv::core::LogLevel::LOG_LEVEL_ERROR);
}

/// What the container says about the video, at the size the frames are delivered.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VideoInfo {
    /// The frames' size as delivered: the working size ([`WORK_PIXELS`]), rotation applied.
    pub width: u32,
    pub height: u32,
    /// Frames per second as the container has it (its average for a variable frame rate).
    pub fps: f64,
    /// Frames the container claims; the decoder may deliver fewer.
    pub frames: u64,
    /// The frames' size in the file (rotation applied): `width`×`height` times `shrink`.
    pub source_width: u32,
    pub source_height: u32,
    /// The whole factor frames are scaled down by (1 up to HD).
    pub shrink: u32,
}

/// The whole factor that brings a `w`×`h` frame within [`WORK_PIXELS`].
#[must_use]
pub fn shrink_for(w: u32, h: u32) -> u32 {
    (1..=64)
        .find(|n| u64::from(w / n) * u64::from(h / n) <= WORK_PIXELS)
        .unwrap_or(64)
}

fn open(path: &Path) -> Result<VideoCapture, PipelineError> {
    let bad = |why: String| PipelineError::BadVideo {
        path: path.to_owned(),
        why,
    };
    match std::fs::metadata(path) {
        Err(_) => return Err(PipelineError::Missing(path.to_owned())),
        // A pipe or a device would keep the decoder waiting for good.
        Ok(m) if !m.is_file() => {
            return Err(bad(
                "it is not a regular file (a pipe, a device or a folder); give the video file itself"
                    .into(),
            ));
        }
        Ok(_) => {}
    }
    let cap = VideoCapture::from_file(path, CAP_ANY).map_err(|e| bad(e.to_string()))?;
    if !cap.is_opened().unwrap_or(false) {
        return Err(bad(
            "it holds no picture OpenCV can decode: an audio-only file, an unsupported codec, or not a video at all (or truncated)".into(),
        ));
    }
    Ok(cap)
}

/// Reads the header of an opened video and refuses one that claims an absurd size or length.
fn header(cap: &VideoCapture, path: &Path) -> Result<VideoInfo, PipelineError> {
    let bad = |why: String| PipelineError::BadVideo {
        path: path.to_owned(),
        why,
    };
    let get = |p| cap.get(p).unwrap_or(0.0);
    let (w, h, fps, frames) = (
        get(CAP_PROP_FRAME_WIDTH),
        get(CAP_PROP_FRAME_HEIGHT),
        get(CAP_PROP_FPS),
        get(CAP_PROP_FRAME_COUNT),
    );
    if !(w >= 1.0 && h >= 1.0) {
        return Err(bad(
            "it has no picture (zero width or height): an audio-only file?".into(),
        ));
    }
    if w * h > MAX_VIDEO_PIXELS as f64 {
        return Err(bad(format!(
            "its header says {w}×{h} px; sumie reads videos up to 4096×2304 (4K), so a run stays within {} MB of memory: record at 4K or less",
            crate::budget::PEAK_MB
        )));
    }
    if !(fps.is_finite() && (0.0..=10_000.0).contains(&fps)) {
        return Err(bad(format!(
            "its header says {fps} frames per second, which no camera records: the file is damaged"
        )));
    }
    let too_long = frames > MAX_VIDEO_FRAMES as f64
        || (fps > 0.0 && frames / fps > MAX_VIDEO_FRAMES as f64 / 60.0);
    if !frames.is_finite() || too_long {
        return Err(bad(format!(
            "its header says {frames} frames at {fps:.2} fps, more than the 12 hours sumie reads: the file is damaged, or cut it shorter"
        )));
    }
    let (sw, sh) = (w as u32, h as u32);
    let shrink = shrink_for(sw, sh);
    Ok(VideoInfo {
        width: sw / shrink,
        height: sh / shrink,
        fps,
        frames: frames.max(0.0) as u64,
        source_width: sw,
        source_height: sh,
        shrink,
    })
}

/// Opens `path` and reads its header.
pub fn probe(path: &Path) -> Result<VideoInfo, PipelineError> {
    header(&open(path)?, path)
}

/// Scales a decoded frame to the working size (a no-op up to HD).
fn to_working(frame: Mat, shrink: u32) -> opencv::Result<Mat> {
    if shrink <= 1 {
        return Ok(frame);
    }
    let (w, h) = (frame.cols() / shrink as i32, frame.rows() / shrink as i32);
    let mut small = Mat::default();
    opencv::imgproc::resize(
        &frame,
        &mut small,
        Size::new(w.max(1), h.max(1)),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )?;
    Ok(small)
}

/// One decoded frame.
pub struct Frame {
    /// 0 for the first frame, counting every frame decoded.
    pub index: u64,
    /// When it is shown, in milliseconds from the start: the frame's own timestamp, so a
    /// variable frame rate keeps its real timing.
    pub ms: f64,
    /// Grey `CV_8UC1` at the working size; empty for a frame [`Frames::start_every`] thinned
    /// out (decoded and timed, not converted).
    pub grey: Mat,
}

impl Frame {
    /// Whether the frame was thinned out: timed, with no picture.
    #[must_use]
    pub fn thinned(&self) -> bool {
        self.grey.empty()
    }
}

/// Frames decoded in the background, in order, as grey `CV_8UC1` images at the working size.
pub struct Frames {
    rx: Receiver<Frame>,
    worker: Option<JoinHandle<Result<u64, PipelineError>>>,
    path: PathBuf,
}

impl Frames {
    /// Starts decoding `path`.
    pub fn start(path: &Path) -> Result<Self, PipelineError> {
        Self::start_every(path, 1)
    }

    /// Starts decoding `path`, with a picture for every `stride`-th frame only (frames 0,
    /// stride, 2·stride, …): the others are decoded (a video cannot skip them) and timed, but
    /// not converted, and come with an empty picture.
    pub fn start_every(path: &Path, stride: u64) -> Result<Self, PipelineError> {
        let stride = stride.max(1);
        let mut cap = open(path)?;
        let info = header(&cap, path)?;
        let (tx, rx) = sync_channel(8);
        let p = path.to_owned();
        let worker = std::thread::spawn(move || -> Result<u64, PipelineError> {
            let mut n: u64 = 0;
            let mut last_ms = f64::NEG_INFINITY;
            loop {
                // A thinned-out frame is only grabbed: decoded, not converted.
                let pictured = n.is_multiple_of(stride);
                let mut bgr = Mat::default();
                let got = if pictured {
                    cap.read(&mut bgr).map(|ok| ok && !bgr.empty())
                } else {
                    cap.grab()
                };
                match got {
                    Ok(true) => {}
                    Ok(false) => return Ok(n),
                    Err(e) => {
                        return Err(PipelineError::BadVideo {
                            path: p.clone(),
                            why: format!("decoding failed after {n} frames: {e}"),
                        });
                    }
                }
                let ms = frame_ms(cap.get(CAP_PROP_POS_MSEC).ok(), last_ms, n, info.fps);
                last_ms = ms;
                let mut grey = Mat::default();
                if pictured {
                    opencv::imgproc::cvt_color_def(
                        &bgr,
                        &mut grey,
                        opencv::imgproc::COLOR_BGR2GRAY,
                    )
                    .map_err(|e| PipelineError::cv("converting a frame to grey", e))?;
                    drop(bgr);
                    grey = to_working(grey, info.shrink)
                        .map_err(|e| PipelineError::cv("scaling a frame to the working size", e))?;
                }
                if tx.send(Frame { index: n, ms, grey }).is_err() {
                    return Ok(n);
                }
                n += 1;
            }
        });
        Ok(Self {
            rx,
            worker: Some(worker),
            path: path.to_owned(),
        })
    }

    /// The next frame: `(index, grey)`.
    pub fn next_frame(&mut self) -> Option<(u64, Mat)> {
        self.next_timed().map(|f| (f.index, f.grey))
    }

    /// The next frame with its timestamp.
    pub fn next_timed(&mut self) -> Option<Frame> {
        self.rx.recv().ok()
    }

    /// Waits for the decoder and returns how many frames it delivered.
    pub fn finish(mut self) -> Result<u64, PipelineError> {
        // Drain so the worker is never blocked on a full queue.
        while self.rx.try_recv().is_ok() {}
        drop(std::mem::replace(&mut self.rx, sync_channel(1).1));
        match self.worker.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            _ => Err(PipelineError::BadVideo {
                path: self.path.clone(),
                why: "the decoder thread stopped unexpectedly".into(),
            }),
        }
    }
}

/// A frame's time in ms: the decoder's timestamp when it has a sane one (after the previous
/// frame's), else one nominal period after the previous frame (the first frame: 0). OpenCV
/// gives the last frames of a video with B-frames no timestamp; at a variable rate, their
/// place at the nominal rate (`index / fps`) can lie a second or more from where the frames
/// before them are.
fn frame_ms(decoder: Option<f64>, last: f64, index: u64, fps: f64) -> f64 {
    match decoder {
        Some(ms) if ms.is_finite() && ms > last && (index == 0 || ms > 0.0) => ms,
        _ => {
            let nominal = if fps > 0.0 {
                fps
            } else {
                super::params::FALLBACK_FPS
            };
            if last.is_finite() {
                last + 1000.0 / nominal
            } else {
                index as f64 * 1000.0 / nominal
            }
        }
    }
}

/// Random access to single frames as RGBA, for the review: sequential reads when stepping
/// forward, a seek a little before the frame otherwise, with the frames decoded on the way
/// kept in a small cache so stepping back is cheap too.
pub struct FrameReader {
    cap: VideoCapture,
    path: PathBuf,
    /// Frames come at the working size, as the pipeline saw them.
    shrink: u32,
    /// The index the next `read` delivers.
    next: u64,
    cache: std::collections::VecDeque<(u64, std::sync::Arc<image::RgbaImage>)>,
}

/// Frames kept for stepping back (640×480 RGBA: 1.2 MB each).
const CACHE: usize = 48;
/// How far before a missed frame a seek lands, so the frames before it get cached too.
const LEAD: u64 = 24;

impl FrameReader {
    pub fn open(path: &Path) -> Result<Self, PipelineError> {
        let cap = open(path)?;
        let shrink = header(&cap, path)?.shrink;
        Ok(Self {
            cap,
            path: path.to_owned(),
            shrink,
            next: 0,
            cache: std::collections::VecDeque::with_capacity(CACHE),
        })
    }

    /// Frame `index`, decoded (or from the cache).
    pub fn frame(&mut self, index: u64) -> Result<std::sync::Arc<image::RgbaImage>, PipelineError> {
        if let Some((_, img)) = self.cache.iter().find(|(i, _)| *i == index) {
            return Ok(img.clone());
        }
        if index < self.next || index > self.next + LEAD {
            let start = index.saturating_sub(LEAD);
            self.cap
                .set(opencv::videoio::CAP_PROP_POS_FRAMES, start as f64)
                .map_err(|e| self.bad(&e.to_string()))?;
            // Some containers land on a keyframe before the one asked for; ask where we are.
            let at = self
                .cap
                .get(opencv::videoio::CAP_PROP_POS_FRAMES)
                .unwrap_or(start as f64);
            self.next = if at >= 0.0 { at as u64 } else { start };
        }
        loop {
            let mut bgr = Mat::default();
            let ok = self
                .cap
                .read(&mut bgr)
                .map_err(|e| self.bad(&e.to_string()))?;
            if !ok || bgr.empty() {
                return Err(self.bad(&format!("frame {index} is past the end of the video")));
            }
            let i = self.next;
            self.next += 1;
            let img = to_working(bgr, self.shrink)
                .and_then(|bgr| to_rgba(&bgr))
                .map_err(|e| self.bad(&e.to_string()))?;
            let img = std::sync::Arc::new(img);
            if self.cache.len() == CACHE {
                self.cache.pop_front();
            }
            self.cache.push_back((i, img.clone()));
            if i >= index {
                return Ok(img);
            }
        }
    }

    fn bad(&self, why: &str) -> PipelineError {
        PipelineError::BadVideo {
            path: self.path.clone(),
            why: why.to_owned(),
        }
    }
}

fn to_rgba(bgr: &Mat) -> opencv::Result<image::RgbaImage> {
    let mut rgba = Mat::default();
    opencv::imgproc::cvt_color_def(bgr, &mut rgba, opencv::imgproc::COLOR_BGR2RGBA)?;
    let (w, h) = (rgba.cols() as u32, rgba.rows() as u32);
    let bytes = rgba.data_bytes()?.to_vec();
    Ok(image::RgbaImage::from_raw(w, h, bytes).expect("an RGBA Mat has w·h·4 bytes"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stages_look_at_about_fifteen_frames_a_second_and_at_every_frame_of_a_slow_video() {
        let p = VideoParams::default();
        assert_eq!(
            [10.0, 15.0, 20.0, 24.0, 25.0, 30.0, 50.0, 60.0].map(|fps| p.stride(fps)),
            [1, 1, 1, 2, 2, 2, 3, 4]
        );
        // A rate the container does not give, or 0 (every frame) asked for: every frame.
        assert_eq!(p.stride(0.0), 1);
        assert_eq!(p.stride(f64::NAN), 1);
        assert_eq!(VideoParams { analysis_fps: 0.0 }.stride(60.0), 1);
    }

    #[test]
    fn frames_above_the_working_size_shrink_by_a_whole_factor() {
        assert_eq!(shrink_for(640, 480), 1);
        assert_eq!(shrink_for(1920, 1080), 1);
        assert_eq!(shrink_for(2048, 1080), 1);
        assert_eq!(shrink_for(3840, 2160), 2);
        assert_eq!(shrink_for(4096, 2160), 2);
        assert_eq!(shrink_for(2160, 3840), 2, "a phone held upright");
        assert_eq!(shrink_for(4096, 2304), 3);
    }

    #[test]
    #[allow(clippy::float_cmp)] // exact: the timestamps are given or whole multiples
    fn a_frame_without_a_sane_timestamp_is_placed_a_nominal_period_after_the_last() {
        assert_eq!(frame_ms(Some(0.0), f64::NEG_INFINITY, 0, 25.0), 0.0);
        assert_eq!(
            frame_ms(Some(120.0), 40.0, 2, 25.0),
            120.0,
            "the decoder's own"
        );
        assert_eq!(frame_ms(None, 40.0, 2, 25.0), 80.0);
        assert_eq!(frame_ms(Some(f64::NAN), 40.0, 2, 25.0), 80.0);
        // A timestamp that goes back (or stays) is not taken.
        assert_eq!(frame_ms(Some(30.0), 40.0, 2, 25.0), 80.0);
        assert!(
            frame_ms(Some(10.0), 200.0, 3, 25.0) > 200.0,
            "time never runs back"
        );
        assert_eq!(
            frame_ms(Some(0.0), 0.0, 1, 0.0),
            1000.0 / 30.0,
            "no rate: 30 fps"
        );
        // At a variable rate the frames before it set the pace, not the frame count: frame 702
        // of 23 fps is at 30 522 ms by count, but follows its predecessor at 30 200 ms.
        assert_eq!(
            frame_ms(None, 30_200.0, 702, 23.0),
            30_200.0 + 1000.0 / 23.0
        );
    }
}
