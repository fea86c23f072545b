//! Reading the capture: OpenCV's decoder on a thread of its own, handing grey frames to the
//! stages through a small bounded queue, so decoding and processing keep both cores busy while
//! memory stays flat however long the video is.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, sync_channel};
use std::thread::JoinHandle;

use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{
    CAP_ANY, CAP_PROP_FPS, CAP_PROP_FRAME_COUNT, CAP_PROP_FRAME_HEIGHT, CAP_PROP_FRAME_WIDTH,
    VideoCapture,
};

use super::PipelineError;

/// Keeps OpenCV's own warnings (a GStreamer backend tried and passed over, say) off stderr:
/// sumie says what went wrong itself, one line per problem.
pub fn quiet_logs() {
    let _ = opencv::core::set_log_level(opencv::core::LogLevel::LOG_LEVEL_ERROR);
}

/// What the container says about the video.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VideoInfo {
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// Frames the container claims; the decoder may deliver fewer.
    pub frames: u64,
}

fn open(path: &Path) -> Result<VideoCapture, PipelineError> {
    if !path.is_file() {
        return Err(PipelineError::Missing(path.to_owned()));
    }
    let bad = |why: String| PipelineError::BadVideo {
        path: path.to_owned(),
        why,
    };
    let cap = VideoCapture::from_file(path, CAP_ANY).map_err(|e| bad(e.to_string()))?;
    if !cap.is_opened().unwrap_or(false) {
        return Err(bad(
            "OpenCV cannot decode it (not a video, an unsupported codec, or truncated)".into(),
        ));
    }
    Ok(cap)
}

/// Opens `path` and reads its header.
pub fn probe(path: &Path) -> Result<VideoInfo, PipelineError> {
    let cap = open(path)?;
    let get = |p| cap.get(p).unwrap_or(0.0);
    let info = VideoInfo {
        width: get(CAP_PROP_FRAME_WIDTH) as u32,
        height: get(CAP_PROP_FRAME_HEIGHT) as u32,
        fps: get(CAP_PROP_FPS),
        frames: get(CAP_PROP_FRAME_COUNT).max(0.0) as u64,
    };
    if info.width == 0 || info.height == 0 {
        return Err(PipelineError::BadVideo {
            path: path.to_owned(),
            why: "it has no picture (zero width or height)".into(),
        });
    }
    Ok(info)
}

/// Frames decoded in the background, in order, as grey `CV_8UC1` images.
pub struct Frames {
    rx: Receiver<(u64, Mat)>,
    worker: Option<JoinHandle<Result<u64, PipelineError>>>,
    path: PathBuf,
}

impl Frames {
    /// Starts decoding `path`.
    pub fn start(path: &Path) -> Result<Self, PipelineError> {
        let mut cap = open(path)?;
        let (tx, rx) = sync_channel(8);
        let p = path.to_owned();
        let worker = std::thread::spawn(move || -> Result<u64, PipelineError> {
            let mut n = 0;
            loop {
                let mut bgr = Mat::default();
                match cap.read(&mut bgr) {
                    Ok(true) if !bgr.empty() => {}
                    Ok(_) => return Ok(n),
                    Err(e) => {
                        return Err(PipelineError::BadVideo {
                            path: p.clone(),
                            why: format!("decoding failed after {n} frames: {e}"),
                        });
                    }
                }
                let mut grey = Mat::default();
                opencv::imgproc::cvt_color_def(&bgr, &mut grey, opencv::imgproc::COLOR_BGR2GRAY)
                    .map_err(|e| PipelineError::cv("converting a frame to grey", e))?;
                if tx.send((n, grey)).is_err() {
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

/// Random access to single frames as RGBA, for the review: sequential reads when stepping
/// forward, a seek a little before the frame otherwise, with the frames decoded on the way
/// kept in a small cache so stepping back is cheap too.
pub struct FrameReader {
    cap: VideoCapture,
    path: PathBuf,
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
        Ok(Self {
            cap: open(path)?,
            path: path.to_owned(),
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
            let img = std::sync::Arc::new(to_rgba(&bgr).map_err(|e| self.bad(&e.to_string()))?);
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
