//! `truth.json`: what a synthetic capture really contains, written by `sumie synth` and read by
//! `sumie score`. Kept free of OpenCV so the scorer and tests can use it anywhere.

use serde::{Deserialize, Serialize};

use crate::scene::{BoxPx, Mat3, Point};

/// An inclusive range of video frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameRange {
    pub first: u64,
    pub last: u64,
}

impl FrameRange {
    #[must_use]
    pub fn contains(&self, frame: u64) -> bool {
        (self.first..=self.last).contains(&frame)
    }
}

/// The video file and its geometry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthVideo {
    pub file: String,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    pub frames: u64,
    /// The camera's radial distortion (OpenCV's model, as in `registration.json`): the
    /// segments' `scan_to_frame` map to undistorted pixels, which the lens then bends into the
    /// video's. None: a pinhole camera.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lens: Option<crate::scene::Lens>,
    /// A variable frame rate (`sumie synth --vfr`): each frame's timestamp in ms, as the
    /// container stores it (frame `f` is the `f`-th a decoder reads). None: frame `f` is shown
    /// at `f / fps` seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timestamps_ms: Option<Vec<u64>>,
}

/// The scan file and its size, upright.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthScan {
    pub file: String,
    /// The upright scan's size; everything else in the truth is relative to it.
    pub width: u32,
    pub height: u32,
    /// The file shows the upright scan turned this many quarter turns counter-clockwise (the
    /// sheet lay turned on the bed); turning it back clockwise gives the upright scan.
    #[serde(default)]
    pub quarter_turns: u8,
}

/// Scanner margins: how far the paper's axis-aligned bounds lie from the scan's edges, in scan px.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    pub left: f64,
    pub top: f64,
    pub right: f64,
    pub bottom: f64,
}

/// The sheet of paper and how the scanner saw it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthPaper {
    /// Physical size of the sheet, in millimetres.
    pub width_mm: f64,
    pub height_mm: f64,
    /// Maps paper millimetres (origin at the sheet's top-left corner) to scan pixels.
    pub paper_to_scan: Mat3,
    /// The sheet's corners in the scan: top-left, top-right, bottom-right, bottom-left.
    pub corners_scan: [Point; 4],
    pub margins: Margins,
    /// Rotation of the sheet on the scanner bed, degrees, counter-clockwise positive.
    pub skew_deg: f64,
}

/// A stretch of video with one registration: between camera bumps, or one step of a sheet
/// that drifts (then as short as a frame).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthSegment {
    pub first_frame: u64,
    pub last_frame: u64,
    /// Maps scan pixels to video pixels (undistorted ones, when the video has a lens).
    pub scan_to_frame: Mat3,
    /// The sheet's corners in the video, in the order of `corners_scan`.
    pub corners_frame: [Point; 4],
}

/// One painted element (a leaf, a petal, a stalk segment, a calligraphic stroke).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthElement {
    pub id: u32,
    /// What it depicts: `leaf`, `petal`, `stalk`, `stem`, `stroke`, …
    pub kind: String,
    /// Painting order, from 0.
    pub order: u32,
    pub strokes: u32,
    /// Whether it was painted with diluted (pale) ink.
    pub pale: bool,
    /// The frames in which its strokes were laid down.
    pub painted: FrameRange,
    /// The frames after it is complete and before the next element starts.
    pub keyframe_window: FrameRange,
    /// Binary mask at scan resolution, relative to the capture folder.
    pub mask: String,
    pub bbox_px: BoxPx,
    /// Part of the plant, or the signature (`text`) or seal; truth files written before
    /// sumie painted inscriptions have none, and every element there is the plant's.
    #[serde(default)]
    pub role: crate::scene::Role,
}

/// A drop of ink from the brush that landed on bare paper: a speck, not an element (a drop on
/// an element's edge is that element's ink and is in its mask instead).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthSpeck {
    /// The first frame that shows it.
    pub frame: u64,
    /// Its centre in scan pixels.
    pub centre: Point,
    /// Across, millimetres on the paper.
    pub diameter_mm: f64,
}

/// The whole ground truth of one synthetic capture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    pub format: String,
    pub version: u32,
    pub preset: String,
    pub seed: u64,
    pub video: TruthVideo,
    pub scan: TruthScan,
    pub paper: TruthPaper,
    pub segments: Vec<TruthSegment>,
    /// The plant's root in scan pixels.
    pub anchor: Point,
    pub elements: Vec<TruthElement>,
    /// Drops on bare paper; truth files written before sumie spattered have none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub specks: Vec<TruthSpeck>,
    /// How wet the ink was, when it was ([`super::wet`]): truth files of dry captures, and
    /// those written before sumie painted wet ink, have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wet: Option<super::wet::Wet>,
    /// How the painter's arm rested on the paper, when it did ([`super::arm`]; `angle` and
    /// `swing` in radians): other captures' truth files have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<super::arm::Arm>,
    /// With a loaded brush ([`super::preset::load`]), how many elements each dip paints:
    /// other captures' truth files have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dip_every: Option<usize>,
}

impl Truth {
    pub const FORMAT: &'static str = "sumie-truth";
    pub const VERSION: u32 = 1;

    /// The segment that holds `frame`, if any.
    #[must_use]
    pub fn segment_at(&self, frame: u64) -> Option<&TruthSegment> {
        self.segments
            .iter()
            .find(|s| (s.first_frame..=s.last_frame).contains(&frame))
    }
}
