//! Domain types shared by the pipeline, the review TUI and the exporters: the session folder's
//! files as `docs/session-folder.md` fixes them. No OpenCV here, so every layer can depend on it.

use serde::{Deserialize, Serialize};

/// The session folder's files, named once for every layer.
pub const SESSION_JSON: &str = "session.json";
pub const REGISTRATION_JSON: &str = "registration.json";
pub const ELEMENTS_JSON: &str = "elements.json";
pub const ELEMENTS_DIR: &str = "elements";
/// The pipeline's own crops, kept apart so exporting decisions never overwrites a proposal.
pub const PROPOSAL_DIR: &str = "proposal";
/// When each bit of ink arrived: a 16-bit grey PNG aligned with the scan ([`crate::timing`]).
pub const ARRIVAL_PNG: &str = "timing/arrival.png";
/// When each bit of ink was last seen bare, in the same format: with [`ARRIVAL_PNG`], the
/// interval in which its ink arrived (the hand hid it in between).
pub const BARE_PNG: &str = "timing/bare.png";

/// A 3×3 matrix, row-major, as the JSON files store it.
pub type Mat3 = [[f64; 3]; 3];

/// The identity homography.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// A point in some image's pixel coordinates (origin top-left, integer = pixel centre).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

impl Point {
    /// Euclidean distance to `o`.
    #[must_use]
    pub fn dist(self, o: Self) -> f64 {
        (self.x - o.x).hypot(self.y - o.y)
    }

    /// The point a fraction `t` of the way to `o`.
    #[must_use]
    pub fn lerp(self, o: Self, t: f64) -> Self {
        Self {
            x: self.x + (o.x - self.x) * t,
            y: self.y + (o.y - self.y) * t,
        }
    }
}

/// A box in whole pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct BoxPx {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

/// A box normalised to [0, 1] of the image it lies in.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxNorm {
    pub x: f64,
    pub y: f64,
    pub width: f64,
    pub height: f64,
}

impl BoxPx {
    /// This box as a fraction of a `width`×`height` image.
    #[must_use]
    pub fn normalised(&self, width: u32, height: u32) -> BoxNorm {
        BoxNorm {
            x: f64::from(self.x) / f64::from(width),
            y: f64::from(self.y) / f64::from(height),
            width: f64::from(self.width) / f64::from(width),
            height: f64::from(self.height) / f64::from(height),
        }
    }
}

/// `elements.json`'s `scan` block.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanRef {
    pub file: String,
    pub width: u32,
    pub height: u32,
}

/// What an element depicts: only plant elements go into the plant; inscriptions are kept for
/// the curator (and may go into a scene as flat decals).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// A leaf, petal, stalk segment or stem: part of the plant (the default when absent).
    #[default]
    Plant,
    /// A signature or inscription: calligraphic strokes, not the plant.
    Text,
    /// A seal pressed in red paste.
    Seal,
}

impl Role {
    /// Whether this is the default role (so files may leave it out).
    #[must_use]
    pub fn is_plant(&self) -> bool {
        *self == Self::Plant
    }

    /// A short word for the TUI and logs.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Text => "text",
            Self::Seal => "seal",
        }
    }
}

/// An inclusive range of video frames, `[first, last]` in JSON.
pub type FrameSpan = [u64; 2];

/// One element of `elements.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElementEntry {
    pub id: u32,
    /// Path of the RGBA crop, relative to the session folder.
    pub image: String,
    /// Painting order, from 0.
    pub order: u32,
    /// Video frame index of the element's keyframe.
    pub keyframe: u64,
    /// How many brush strokes the element merges.
    pub strokes: u32,
    pub bbox_px: BoxPx,
    pub bbox: BoxNorm,
    /// The frames in which its strokes were painted, `[first, last]`; absent in files written
    /// before sumie recorded it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<FrameSpan>,
    /// What it depicts; absent means plant.
    #[serde(default, skip_serializing_if = "Role::is_plant")]
    pub role: Role,
}

/// `elements.json`: the configuration the paper writes (section 3.5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElementsFile {
    pub format: String,
    pub version: u32,
    pub scan: ScanRef,
    /// The plant's root, normalised to the scan.
    pub anchor: Point,
    /// The video's frame rate, so frame numbers can become seconds; absent in older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fps: Option<f64>,
    pub elements: Vec<ElementEntry>,
}

impl ElementsFile {
    pub const FORMAT: &'static str = "sumie-elements";
    pub const VERSION: u32 = 1;
}

/// One stretch of video with a single camera-to-paper homography.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegistrationSegment {
    pub first_frame: u64,
    pub last_frame: u64,
    /// Maps video pixels to scan pixels.
    pub frame_to_scan: Mat3,
}

/// A camera lens's radial distortion, OpenCV's model: focal length max(width, height) px and
/// centre ((width − 1)/2, (height − 1)/2) of the video frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lens {
    pub k1: f64,
    pub k2: f64,
}

impl Lens {
    /// Newton steps that invert the radial model: from 2 % of the width at the corners the
    /// error falls below a thousandth of a pixel within five.
    const UNDISTORT_STEPS: usize = 8;

    /// The model's focal length and centre for a `width`×`height` frame.
    #[must_use]
    pub fn frame(width: u32, height: u32) -> (f64, Point) {
        (
            f64::from(width.max(height)),
            Point {
                x: (f64::from(width) - 1.0) / 2.0,
                y: (f64::from(height) - 1.0) / 2.0,
            },
        )
    }

    /// Where an undistorted (pinhole) pixel of a `size` frame is seen through the lens.
    #[must_use]
    pub fn distort(&self, p: Point, size: (u32, u32)) -> Point {
        let (f, c) = Self::frame(size.0, size.1);
        let (x, y) = ((p.x - c.x) / f, (p.y - c.y) / f);
        let r2 = x * x + y * y;
        let s = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        Point {
            x: c.x + x * s * f,
            y: c.y + y * s * f,
        }
    }

    /// The undistorted pixel a seen pixel `p` of a `size` frame comes from (the inverse of
    /// [`Lens::distort`], by Newton's method on the radius).
    #[must_use]
    pub fn undistort(&self, p: Point, size: (u32, u32)) -> Point {
        let (f, c) = Self::frame(size.0, size.1);
        let (xd, yd) = ((p.x - c.x) / f, (p.y - c.y) / f);
        let rd = xd.hypot(yd);
        if rd == 0.0 {
            return p;
        }
        // Solve r·(1 + k1 r² + k2 r⁴) = rd for r.
        let mut r = rd;
        for _ in 0..Self::UNDISTORT_STEPS {
            let r2 = r * r;
            let g = r * (1.0 + self.k1 * r2 + self.k2 * r2 * r2) - rd;
            let dg = 1.0 + 3.0 * self.k1 * r2 + 5.0 * self.k2 * r2 * r2;
            r -= g / dg.max(1e-6);
        }
        let s = r / rd;
        Point {
            x: c.x + xd * s * f,
            y: c.y + yd * s * f,
        }
    }
}

/// `registration.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegistrationFile {
    pub segments: Vec<RegistrationSegment>,
    /// With a lens, `frame_to_scan` maps undistorted frame pixels; none means no distortion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lens: Option<Lens>,
}

impl RegistrationFile {
    /// The segment that holds `frame`, if any.
    #[must_use]
    pub fn segment_at(&self, frame: u64) -> Option<&RegistrationSegment> {
        self.segments
            .iter()
            .find(|s| (s.first_frame..=s.last_frame).contains(&frame))
    }
}

/// The paper's keyframe suppression stages (section 3.3), in the order they run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DropStage {
    /// Stage 1: the frame's ink mask is empty.
    EmptyMask,
    /// Stage 2: fewer ink pixels than the last kept mask (something occludes the ink).
    FewerPixels,
    /// Stage 3: an intermediate state of an element still being painted.
    Intermediate,
    /// Stage 4: a near duplicate of the last kept mask (a hand hovering, then uncovering).
    Duplicate,
    /// Arrival method: the element is complete here but more of it is hidden than in the
    /// frame kept as its keyframe.
    Occluded,
}

impl DropStage {
    /// A short phrase for the TUI and logs.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::EmptyMask => "empty mask",
            Self::FewerPixels => "fewer pixels than the last mask",
            Self::Intermediate => "element still being painted",
            Self::Duplicate => "near duplicate of the last keyframe",
            Self::Occluded => "no clearer than the keyframe",
        }
    }
}

/// A frame the pipeline considered as a keyframe, and what became of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyframeCandidate {
    pub frame: u64,
    /// Ink pixels in the frame's mask.
    pub pixels: u64,
    /// `None`: kept as a keyframe; otherwise the stage that dropped it.
    pub dropped_by: Option<DropStage>,
    /// Why, in words with figures (e.g. "1520 px < 1610 px of frame 212").
    pub reason: String,
}

/// The video and scan a session was made from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SessionInputs {
    pub video: String,
    pub video_width: u32,
    pub video_height: u32,
    pub fps: f64,
    pub frames: u64,
    pub scan: String,
    pub scan_width: u32,
    pub scan_height: u32,
    /// The user's scan, when it lay turned on the scanner and `scan` is the upright copy the
    /// pipeline wrote into the session (`scan-upright.png`)…
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan_turned_from: Option<String>,
    /// …and how many quarter turns clockwise made it upright.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub scan_quarter_turns: u8,
}

#[allow(clippy::trivially_copy_pass_by_ref)] // serde's skip_serializing_if passes a reference
fn is_zero(n: &u8) -> bool {
    *n == 0
}

/// One element as the pipeline proposed it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProposedElement {
    pub id: u32,
    pub order: u32,
    pub keyframe: u64,
    /// First frame in which its ink showed.
    pub first_frame: u64,
    pub strokes: u32,
    pub bbox_px: BoxPx,
    /// Its RGBA crop, relative to the session folder.
    pub image: String,
    /// Ink pixels (alpha above zero) in the crop.
    #[serde(default)]
    pub area: u64,
    /// A stroke of element `part_of` (which the pipeline merged), kept so a curator can split
    /// it; not an element of its own unless split.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part_of: Option<u32>,
    /// The frames in which its strokes were painted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames: Option<FrameSpan>,
    /// What the pipeline thinks it depicts; absent means plant.
    #[serde(default, skip_serializing_if = "Role::is_plant")]
    pub role: Role,
}

/// A drop of ink on bare paper (splatter from a loaded brush): not an element, but listed so the
/// review can show it and a curator can promote it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Speck {
    /// The frame in which it landed.
    pub frame: u64,
    /// Its centre and box, scan pixels.
    pub centre: Point,
    pub bbox_px: BoxPx,
}

/// Everything the pipeline proposed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SessionProposal {
    /// `arrival` or `paper`.
    pub method: String,
    pub merge: bool,
    pub registration: Vec<RegistrationSegment>,
    /// The sheet's corners in the scan (TL, TR, BR, BL).
    pub scan_sheet: [Point; 4],
    pub candidates: Vec<KeyframeCandidate>,
    pub elements: Vec<ProposedElement>,
    /// The plant's root, scan pixels.
    pub anchor: Point,
    /// Share of the scan's ink seen dark at the end of the video.
    pub agreement: f64,
    /// Median distance of the sheet's edges from the registered outline, video px.
    pub residual_px: f64,
    /// The lens distortion the registration undoes, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lens: Option<Lens>,
    /// Ink drops on bare paper, not elements.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub specks: Vec<Speck>,
    /// What the pipeline was unsure of (a marginal scan match, say), in words for the curator.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// Every parameter the run used (the pipeline's `Params`, as `--params` TOML would set
    /// them); absent in sessions made before sumie recorded them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params: Option<serde_json::Value>,
}

/// A curator's decision, in the order made. Elements are named by their proposed `id`; a
/// merged element by any of its members.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "decision", rename_all = "snake_case")]
pub enum Decision {
    /// Every proposal accepted as it stands (`--auto`).
    AcceptAll,
    /// The element (and its keyframe) accepted.
    Accept { element: u32 },
    /// The element (and its keyframe) rejected: it is not exported.
    Reject { element: u32 },
    /// The element back to the pipeline's proposal, neither accepted nor rejected.
    Restore { element: u32 },
    /// Two elements made one (a two-stroke leaf).
    Merge { element: u32, with: u32 },
    /// A merged element back into its members.
    Split { element: u32 },
    /// A dropped keyframe candidate made the keyframe of the element painted at that time,
    /// overriding the stage that dropped it.
    Promote { frame: u64 },
    /// The plant's root moved, in scan pixels.
    SetAnchor { anchor: Point },
    /// One registration segment's homography corrected by hand.
    SetRegistration { segment: usize, frame_to_scan: Mat3 },
    /// The element's role changed (plant, text or seal).
    SetRole { element: u32, role: Role },
    /// The element's ink split in time: what arrived before `frame` stays with it, what
    /// arrived from `frame` on becomes the new element `into` (timing/arrival.png says when).
    SplitAtFrame { element: u32, frame: u64, into: u32 },
    /// The ink inside `region` (a polygon in scan pixels; a box is four points) taken from
    /// whatever element held it and given to element `to`, a new element when none has that id.
    /// With `copy`, the ink stays where it was too (strokes painted over one another share it).
    /// `frame` is where the review's cursor was: a new element whose ink the video timed only
    /// as other elements' (painted over them) is dated there.
    GiveInk {
        to: u32,
        region: Vec<Point>,
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        copy: bool,
        frame: u64,
    },
    /// The ink speck `speck` (its index in the proposal's `specks`) made the new element `into`.
    PromoteSpeck { speck: usize, into: u32 },
}

/// Where the curator was, so reopening a session lands on the same screen.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReviewPlace {
    pub frame: u64,
    pub element: usize,
}

/// `session.json`: the inputs, every proposal and every decision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SessionFile {
    pub format: String,
    pub version: u32,
    pub inputs: SessionInputs,
    pub proposal: SessionProposal,
    pub decisions: Vec<Decision>,
    /// Decisions undone and not yet redone (newest last), so redo survives a reopen.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub undone: Vec<Decision>,
    #[serde(default)]
    pub place: ReviewPlace,
    /// How many decisions there were when the review last exported (a session list shows it
    /// as exported while that is all of them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exported: Option<usize>,
}

impl SessionFile {
    pub const FORMAT: &'static str = "sumie-session";
    pub const VERSION: u32 = 1;
}

/// Applies a homography to a point.
#[must_use]
pub fn apply(h: &Mat3, p: Point) -> Point {
    let w = h[2][0] * p.x + h[2][1] * p.y + h[2][2];
    Point {
        x: (h[0][0] * p.x + h[0][1] * p.y + h[0][2]) / w,
        y: (h[1][0] * p.x + h[1][1] * p.y + h[1][2]) / w,
    }
}

/// `a · b`.
#[must_use]
pub fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// The inverse of `m`, or `None` when it is singular.
#[must_use]
pub fn invert(m: &Mat3) -> Option<Mat3> {
    let [[a, b, c], [d, e, f], [g, h, i]] = *m;
    let co = [
        [e * i - f * h, c * h - b * i, b * f - c * e],
        [f * g - d * i, a * i - c * g, c * d - a * f],
        [d * h - e * g, b * g - a * h, a * e - b * d],
    ];
    let det = a * co[0][0] + b * co[1][0] + c * co[2][0];
    if det.abs() < 1e-12 || !det.is_finite() {
        return None;
    }
    Some(co.map(|row| row.map(|v| v / det)))
}

/// The homography taking each `from` point to its `to` point (four pairs, no three collinear),
/// or `None` when they are degenerate.
#[must_use]
pub fn homography(from: &[Point; 4], to: &[Point; 4]) -> Option<Mat3> {
    // Eight equations in h00..h21 with h22 = 1, solved by Gaussian elimination.
    let mut a = [[0.0f64; 9]; 8];
    for (k, (p, q)) in from.iter().zip(to).enumerate() {
        a[2 * k] = [p.x, p.y, 1.0, 0.0, 0.0, 0.0, -q.x * p.x, -q.x * p.y, q.x];
        a[2 * k + 1] = [0.0, 0.0, 0.0, p.x, p.y, 1.0, -q.y * p.x, -q.y * p.y, q.y];
    }
    for col in 0..8 {
        let pivot = (col..8).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, pivot);
        for row in 0..8 {
            if row != col {
                let f = a[row][col] / a[col][col];
                let pivot_row = a[col];
                for (v, p) in a[row].iter_mut().zip(pivot_row).skip(col) {
                    *v -= f * p;
                }
            }
        }
    }
    let h: Vec<f64> = (0..8).map(|i| a[i][8] / a[i][i]).collect();
    let m = [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], 1.0]];
    m.iter().flatten().all(|v| v.is_finite()).then_some(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lens_undoes_what_it_does_and_bends_the_corners_by_the_amount_asked() {
        let lens = Lens {
            k1: -0.11,
            k2: 0.01,
        };
        let size = (1280, 720);
        let corner = Point { x: 0.0, y: 0.0 };
        let seen = lens.distort(corner, size);
        // Barrel: the corner is pulled towards the centre by about 2 % of the width.
        let moved = seen.dist(corner);
        assert!(moved > 20.0 && moved < 30.0, "{moved}");
        for p in [
            corner,
            Point { x: 900.0, y: 100.0 },
            Point { x: 639.5, y: 359.5 },
        ] {
            let back = lens.undistort(lens.distort(p, size), size);
            assert!(back.dist(p) < 1e-6, "{p:?} → {back:?}");
        }
    }

    #[test]
    fn four_points_give_back_the_homography_that_moved_them() {
        let h = [[1.2, 0.1, 5.0], [-0.05, 0.9, 7.0], [0.0003, -0.0002, 1.0]];
        let from =
            [(0.0, 0.0), (600.0, 10.0), (620.0, 470.0), (5.0, 460.0)].map(|(x, y)| Point { x, y });
        let to = from.map(|p| apply(&h, p));
        let got = homography(&from, &to).unwrap();
        for (r, g) in h.iter().flatten().zip(got.iter().flatten()) {
            assert!((r - g).abs() < 1e-9, "{got:?}");
        }
        let line = [0.0, 1.0, 2.0, 3.0].map(|x| Point { x, y: x });
        assert!(homography(&line, &to).is_none());
    }

    #[test]
    fn inverse_undoes_a_homography() {
        let h = [[1.2, 0.1, 5.0], [-0.05, 0.9, 7.0], [0.0003, -0.0002, 1.0]];
        let inv = invert(&h).unwrap();
        let p = Point { x: 123.0, y: 45.0 };
        let q = apply(&inv, apply(&h, p));
        assert!(
            (q.x - p.x).abs() < 1e-9 && (q.y - p.y).abs() < 1e-9,
            "{q:?}"
        );
        let id = mul(&h, &inv);
        for (i, row) in id.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-9, "{id:?}");
            }
        }
    }

    #[test]
    fn singular_matrix_has_no_inverse() {
        assert!(invert(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]).is_none());
    }
}
