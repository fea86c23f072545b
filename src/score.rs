//! `sumie score SESSION_DIR TRUTH_DIR`: how close a session folder comes to a synthetic capture's
//! ground truth, as plain figures a benchmark can print and compare. It lives apart from the
//! pipeline because it must read anything a broken pipeline might write without ever failing:
//! every file it cannot use becomes a line in [`Score::problems`] and zeros in the figures.
//!
//! # Inputs
//! - **Truth**: `TRUTH_DIR/truth.json` ([`Truth`], format `sumie-truth` version 1). Each element's
//!   `mask` is a path relative to `TRUTH_DIR` of an image at scan resolution (any colour type). A
//!   pixel belongs to the element when any of its colour channels is nonzero; alpha is ignored.
//!   The element's extent is taken from the mask's pixels, not from `bbox_px`, and a `bbox_px`
//!   that disagrees with them is listed as a problem. A mask whose size differs from the scan is
//!   listed too, and its pixels outside the scan are ignored.
//! - **Session**: `SESSION_DIR/elements.json` ([`ElementsFile`], format `sumie-elements` version
//!   1). Each element's `image` (relative to `SESSION_DIR`) is a crop of exactly `bbox_px`'s size
//!   placed at `bbox_px.x`, `bbox_px.y` in the scan. A pixel is ON when its alpha, scaled to 8
//!   bits, is at least 128. An image with no alpha channel is opaque, so every pixel of its crop is ON
//!   (that is how a renderer would show it); this is listed as a problem. Pixels outside the scan
//!   are clipped away and listed as a problem.
//! - **Registration**: `SESSION_DIR/registration.json` ([`RegistrationFile`]). Each segment's
//!   `frame_to_scan` may be a nested 3×3 array or a flat array of 9 numbers, both row-major.
//!
//! # Figures
//! - **Matching** is one-to-one and maximises the total IoU (Hungarian method on IoU scaled to
//!   integer millionths). An assigned pair counts as a *match* only when its IoU is at least
//!   [`MATCH_IOU`]. IoU is computed over the two masks' bounding-box overlap.
//! - **Roles.** Each element has a role (`plant`, `text` or `seal`; absent means plant, in the
//!   truth as in the session). Matching is over all elements, whatever their roles, but only
//!   the plant counts toward recall, precision and IoU: a *plant match* pairs a truth plant
//!   element with a session plant element.
//! - `recall` = plant matches / truth plant elements, `precision` = plant matches / session
//!   plant elements, and `mean_iou` = sum of the plant matches' IoU / truth plant elements;
//!   each is 0 when its denominator is 0. An element whose pixels could not be read has an
//!   empty mask but still counts. A session plant element matched to a truth signature or seal
//!   counts against precision (it would go into the plant); a truth plant element matched by a
//!   session text or seal counts against recall.
//! - `inscriptions_right`: truth text and seal elements matched by a session element of the
//!   same role, out of `truth_inscriptions`; `plant_as_inscription`: truth plant elements
//!   matched by a session text or seal.
//! - `worst_whole`: over truth plant elements, the smallest share of one's pixels held by the
//!   one session element (of any role) holding most of them; 1 with no truth plant. It is the
//!   stage harness's "whole" at the scan's resolution, where no cell rounds an edge.
//! - `order_accuracy` and `keyframe_in_window` are over all matches, inscriptions included.
//! - `order_accuracy`: the fraction of pairs of matches whose truth `order`s compare the same way
//!   (less, equal or greater) as their session `order`s; 1 with one match, 0 with none.
//! - `keyframe_in_window`: the fraction of matches whose session `keyframe` lies in the truth
//!   element's `keyframe_window` (inclusive); 0 with no match.
//! - **Specks.** `truth_specks` counts the truth's drops on bare paper; `specks_found` those
//!   with a speck in session.json (`proposal.specks`, read leniently: a missing or unreadable
//!   file has none) whose box, grown by [`SPECK_SLACK_PX`], holds the drop's centre;
//!   `specks_as_elements` those whose centre lies on a session element's ink instead (such an
//!   element also counts against precision, as any element the truth lacks); `session_specks`
//!   every speck the session lists.
//! - `registration_error_px`: see [`registration_error`].

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use pathfinding::prelude::{Matrix, kuhn_munkres};
use serde::{Deserialize, Serialize};

use crate::scene::{self, BoxPx, ElementsFile, Mat3, Point, RegistrationFile, RegistrationSegment};
use crate::synth::truth::{Truth, TruthSegment};

/// The lowest IoU at which an assigned pair counts as a match.
pub const MATCH_IOU: f64 = 0.5;

/// How far outside a session speck's box a truth drop's centre may lie and still be found.
pub const SPECK_SLACK_PX: f64 = 3.0;

/// The grid of scan points the registration error is measured on is this many points a side.
pub const GRID_SIDE: usize = 9;

/// How far the grid stays from the paper's edges, as a fraction of its width and height.
pub const GRID_INSET: f64 = 0.02;

/// Weights handed to the Hungarian method are IoUs times this, rounded, because it needs `Ord`.
const IOU_SCALE: f64 = 1e6;

/// How a session folder compares with a synthetic capture's truth. See the module doc for the
/// exact definitions.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct Score {
    /// Matches / truth elements.
    pub recall: f64,
    /// Matches / session elements.
    pub precision: f64,
    /// Sum of the matches' IoU / truth elements (an unmatched truth element counts 0).
    pub mean_iou: f64,
    /// Over truth plant elements, the smallest share of one's pixels that the one session
    /// element holding most of them holds (1 with no truth plant): below 1, the rest of the
    /// element is elsewhere — in an element painted over it, or a fragment of its own.
    pub worst_whole: f64,
    /// Fraction of pairs of matches whose painting order agrees.
    pub order_accuracy: f64,
    /// Fraction of matches whose keyframe lies in the truth keyframe window.
    pub keyframe_in_window: f64,
    /// Median round-trip error of the registration in video pixels; `None` when it could not be
    /// measured (see [`registration_error`]).
    pub registration_error_px: Option<f64>,
    /// The worst frame's median round-trip error, over every frame of the video, in video
    /// pixels; `None` when a frame is uncovered or its mapping is not finite (see
    /// [`registration_error`]).
    pub registration_worst_px: Option<f64>,
    pub truth_elements: usize,
    pub session_elements: usize,
    /// Truth and session elements whose role is plant.
    pub truth_plant: usize,
    pub session_plant: usize,
    /// Plant matches (a truth plant element with a session plant element).
    pub matched: usize,
    /// Truth elements that are text or seal…
    pub truth_inscriptions: usize,
    /// …and how many of them a session element of the same role matches.
    pub inscriptions_right: usize,
    /// Truth plant elements matched by a session text or seal.
    pub plant_as_inscription: usize,
    /// Drops on bare paper in the truth…
    pub truth_specks: usize,
    /// …listed as specks by the session…
    pub specks_found: usize,
    /// …or left as elements.
    pub specks_as_elements: usize,
    /// Every speck the session lists.
    pub session_specks: usize,
    /// The matches (IoU at least [`MATCH_IOU`]), in truth-file order, of every role.
    pub matches: Vec<MatchRow>,
    /// Every reason something could not be read or was read with a repair, each naming its file.
    pub problems: Vec<String>,
}

/// One matched pair of elements.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct MatchRow {
    pub truth_id: u32,
    pub session_id: u32,
    pub iou: f64,
    pub truth_role: scene::Role,
    pub session_role: scene::Role,
}

/// Why something in the inputs could not be used as the contract says. Only its text leaves the
/// module, in [`Score::problems`].
#[derive(Debug, thiserror::Error)]
enum Problem {
    #[error("{}: not a folder", .0.display())]
    NoFolder(PathBuf),
    #[error("{}: cannot read ({source})", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: malformed ({source})", path.display())]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{}: format {found:?} version {version}, expected {expected:?} version {expected_version}", path.display())]
    Format {
        path: PathBuf,
        found: String,
        version: u32,
        expected: &'static str,
        expected_version: u32,
    },
    #[error("{}: not a decodable image ({source}); element {id} counts as empty", path.display())]
    Image {
        path: PathBuf,
        id: u32,
        source: image::ImageError,
    },
    #[error("{}: cannot read element {id}'s mask {} ({why}); the element counts as empty", truth.display(), path.display())]
    TruthMask {
        truth: PathBuf,
        id: u32,
        path: PathBuf,
        why: String,
    },
    #[error("{}: image is {found_w}x{found_h} but bbox_px is {want_w}x{want_h}; element {id} counts as empty", path.display())]
    CropSize {
        path: PathBuf,
        id: u32,
        found_w: u32,
        found_h: u32,
        want_w: u32,
        want_h: u32,
    },
    #[error("{}: no alpha channel; every pixel of element {id}'s crop counts as ON", path.display())]
    NoAlpha { path: PathBuf, id: u32 },
    #[error("{}: element {id}'s bbox_px {bbox:?} leaves the {width}x{height} scan; clipped", path.display())]
    Clipped {
        path: PathBuf,
        id: u32,
        bbox: BoxPx,
        width: u32,
        height: u32,
    },
    #[error("{}: mask is {found_w}x{found_h} but the scan is {width}x{height}; pixels outside the scan ignored", path.display())]
    MaskSize {
        path: PathBuf,
        found_w: u32,
        found_h: u32,
        width: u32,
        height: u32,
    },
    #[error("{}: element {id}'s bbox_px {given:?} differs from its mask's pixels {actual:?}; the mask wins", path.display())]
    TruthBbox {
        path: PathBuf,
        id: u32,
        given: BoxPx,
        actual: Option<BoxPx>,
    },
    #[error("{}: scan is {found_w}x{found_h} but truth's scan is {width}x{height}", path.display())]
    ScanSize {
        path: PathBuf,
        found_w: u32,
        found_h: u32,
        width: u32,
        height: u32,
    },
    #[error("{}: no segment covers frame {frame}; its grid points count as infinite error", path.display())]
    Uncovered { path: PathBuf, frame: u64 },
    #[error("{}: the segment covering frame {frame} sends {count} grid points to non-finite points", path.display())]
    Degenerate {
        path: PathBuf,
        frame: u64,
        count: usize,
    },
    #[error("{}: segment {index}'s scan_to_frame sends grid points to non-finite points", path.display())]
    TruthDegenerate { path: PathBuf, index: usize },
}

/// Scores the session folder `session_dir` against the synthetic capture in `truth_dir`.
///
/// Never panics and never fails: whatever cannot be read is listed in [`Score::problems`] and
/// scores zero (or `None` for the registration). The element figures and the registration figure
/// are independent, so a broken `registration.json` leaves the element figures intact and
/// vice versa.
#[must_use]
pub fn score(session_dir: &Path, truth_dir: &Path) -> Score {
    let mut problems = Vec::new();

    let truth = read_truth(truth_dir, &mut problems);
    let truth_masks = truth
        .as_ref()
        .map(|t| truth_masks(t, truth_dir, &mut problems))
        .unwrap_or_default();

    let session_ok = session_dir.is_dir();
    if !session_ok {
        problems.push(Problem::NoFolder(session_dir.to_path_buf()).to_string());
    }
    let elements = session_ok
        .then(|| read_elements(session_dir, &mut problems))
        .flatten();
    let session_masks = elements
        .as_ref()
        .map(|e| session_masks(e, session_dir, truth.as_ref(), &mut problems))
        .unwrap_or_default();
    let registration = session_ok
        .then(|| read_registration(session_dir, &mut problems))
        .flatten();

    let truth_elements = truth.as_ref().map_or(0, |t| t.elements.len());
    let session_elements = elements.as_ref().map_or(0, |e| e.elements.len());

    let inters: Vec<Vec<u64>> = truth_masks
        .iter()
        .map(|t| session_masks.iter().map(|s| shared(t, s)).collect())
        .collect();
    let ious: Vec<Vec<f64>> = truth_masks
        .iter()
        .zip(&inters)
        .map(|(t, row)| {
            session_masks
                .iter()
                .zip(row)
                .map(|(s, &n)| iou_of(t, s, n))
                .collect()
        })
        .collect();
    let pairs: Vec<(usize, usize, f64)> = assign(&ious)
        .into_iter()
        .map(|(t, s)| (t, s, ious[t][s]))
        .filter(|&(_, _, v)| v >= MATCH_IOU)
        .collect();

    let truth_roles: Vec<scene::Role> = truth
        .as_ref()
        .map(|t| t.elements.iter().map(|e| e.role).collect())
        .unwrap_or_default();
    let session_roles: Vec<scene::Role> = elements
        .as_ref()
        .map(|e| e.elements.iter().map(|e| e.role).collect())
        .unwrap_or_default();
    let plant = scene::Role::Plant;
    let plant_pairs: Vec<(usize, usize, f64)> = pairs
        .iter()
        .copied()
        .filter(|&(t, s, _)| truth_roles[t] == plant && session_roles[s] == plant)
        .collect();
    let truth_plant = truth_roles.iter().filter(|r| **r == plant).count();
    let worst_whole = truth_masks
        .iter()
        .zip(&inters)
        .zip(&truth_roles)
        .filter(|((t, _), r)| **r == plant && t.count > 0)
        .map(|((t, row), _)| row.iter().copied().max().unwrap_or(0) as f64 / t.count as f64)
        .fold(1.0, f64::min);
    let session_plant = session_roles.iter().filter(|r| **r == plant).count();
    let inscriptions_right = pairs
        .iter()
        .filter(|&&(t, s, _)| truth_roles[t] != plant && truth_roles[t] == session_roles[s])
        .count();
    let plant_as_inscription = pairs
        .iter()
        .filter(|&&(t, s, _)| truth_roles[t] == plant && session_roles[s] != plant)
        .count();

    let (mut order_accuracy, mut keyframe_in_window) = (0.0, 0.0);
    let mut matches = Vec::new();
    if let (Some(truth), Some(elements)) = (&truth, &elements) {
        let matched: Vec<_> = pairs
            .iter()
            .map(|&(t, s, _)| (&truth.elements[t], &elements.elements[s]))
            .collect();
        let orders: Vec<(u32, u32)> = matched.iter().map(|(t, s)| (t.order, s.order)).collect();
        order_accuracy = order_agreement(&orders);
        let inside = matched
            .iter()
            .filter(|(t, s)| t.keyframe_window.contains(s.keyframe))
            .count();
        keyframe_in_window = ratio(inside, matched.len());
        matches = pairs
            .iter()
            .map(|&(t, s, v)| MatchRow {
                truth_id: truth.elements[t].id,
                session_id: elements.elements[s].id,
                iou: v,
                truth_role: truth_roles[t],
                session_role: session_roles[s],
            })
            .collect();
    }

    let (registration_error_px, registration_worst_px) = match (&truth, &registration) {
        (Some(truth), Some(registration)) => registration_error(
            truth,
            registration,
            &truth_dir.join("truth.json"),
            &session_dir.join("registration.json"),
            &mut problems,
        ),
        _ => (None, None),
    };

    let session_specks = if session_ok {
        read_specks(session_dir)
    } else {
        Vec::new()
    };
    let truth_specks = truth.as_ref().map_or(&[][..], |t| &t.specks[..]);
    let specks_found = truth_specks
        .iter()
        .filter(|t| {
            session_specks.iter().any(|s| {
                let b = s.bbox_px;
                let (x0, y0) = (
                    f64::from(b.x) - SPECK_SLACK_PX,
                    f64::from(b.y) - SPECK_SLACK_PX,
                );
                let (x1, y1) = (
                    f64::from(b.x + b.width) + SPECK_SLACK_PX,
                    f64::from(b.y + b.height) + SPECK_SLACK_PX,
                );
                (x0..=x1).contains(&t.centre.x) && (y0..=y1).contains(&t.centre.y)
            })
        })
        .count();
    let specks_as_elements = truth_specks
        .iter()
        .filter(|t| session_masks.iter().any(|m| m.holds(t.centre)))
        .count();

    let iou_sum: f64 = plant_pairs.iter().map(|&(_, _, v)| v).sum();
    Score {
        recall: ratio(plant_pairs.len(), truth_plant),
        precision: ratio(plant_pairs.len(), session_plant),
        mean_iou: if truth_plant == 0 {
            0.0
        } else {
            // `+ 0.0` turns the empty sum's -0.0 into 0.
            iou_sum / truth_plant as f64 + 0.0
        },
        worst_whole,
        order_accuracy,
        keyframe_in_window,
        registration_error_px,
        registration_worst_px,
        truth_elements,
        session_elements,
        truth_plant,
        session_plant,
        matched: plant_pairs.len(),
        truth_inscriptions: truth_elements - truth_plant,
        inscriptions_right,
        plant_as_inscription,
        truth_specks: truth_specks.len(),
        specks_found,
        specks_as_elements,
        session_specks: session_specks.len(),
        matches,
        problems,
    }
}

/// Colours of matched pairs in [`overlay`].
const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [188, 189, 34],
    [23, 190, 207],
    [57, 59, 121],
    [99, 121, 57],
];

/// A picture of a score: the truth's elements (left) and the session's (right) on the scan at
/// a quarter size, each matched pair in the same colour, unmatched session elements in red
/// and unmatched truth elements in grey.
pub fn overlay(session_dir: &Path, truth_dir: &Path, out: &Path) -> Result<(), String> {
    let mut problems = Vec::new();
    let truth = read_truth(truth_dir, &mut problems).ok_or_else(|| problems.join("; "))?;
    let tm = truth_masks(&truth, truth_dir, &mut problems);
    let elements = read_elements(session_dir, &mut problems).ok_or_else(|| problems.join("; "))?;
    let sm = session_masks(&elements, session_dir, Some(&truth), &mut problems);
    let ious: Vec<Vec<f64>> = tm
        .iter()
        .map(|t| sm.iter().map(|s| iou(t, s)).collect())
        .collect();
    let pairs: Vec<(usize, usize)> = assign(&ious)
        .into_iter()
        .filter(|&(t, s)| ious[t][s] >= MATCH_IOU)
        .collect();

    let (w, h) = (
        (truth.scan.width / 4).max(1),
        (truth.scan.height / 4).max(1),
    );
    let mut img = image::RgbImage::from_pixel(w * 2 + 8, h, image::Rgb([250, 250, 250]));
    let mut paint = |m: &Mask, dx: u32, c: [u8; 3]| {
        for yy in 0..m.height {
            for xx in 0..m.width {
                if m.on[(yy * m.width + xx) as usize] {
                    let (x, y) = ((m.x + xx) / 4, (m.y + yy) / 4);
                    if x < w && y < h {
                        let p = img.get_pixel_mut(x + dx, y);
                        // Overlaps mix, so crossings stay visible.
                        for k in 0..3 {
                            p[k] = u16::midpoint(u16::from(p[k]), u16::from(c[k])) as u8;
                        }
                    }
                }
            }
        }
    };
    for (t, m) in tm.iter().enumerate() {
        let c = pairs
            .iter()
            .position(|p| p.0 == t)
            .map_or([150, 150, 150], |k| PALETTE[k % PALETTE.len()]);
        paint(m, 0, c);
    }
    for (s, m) in sm.iter().enumerate() {
        let c = pairs
            .iter()
            .position(|p| p.1 == s)
            .map_or([220, 30, 30], |k| PALETTE[k % PALETTE.len()]);
        paint(m, w + 8, c);
    }
    img.save(out).map_err(|e| format!("{}: {e}", out.display()))
}

/// `n / d`, or 0 when `d` is 0.
fn ratio(n: usize, d: usize) -> f64 {
    if d == 0 { 0.0 } else { n as f64 / d as f64 }
}

/// Reads and parses a JSON file, naming it in the problem when it cannot.
fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, Problem> {
    let bytes = std::fs::read(path).map_err(|source| Problem::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_slice(&bytes).map_err(|source| Problem::Json {
        path: path.to_path_buf(),
        source,
    })
}

fn check_format(
    path: &Path,
    found: &str,
    version: u32,
    expected: &'static str,
    expected_version: u32,
) -> Result<(), Problem> {
    if found == expected && version == expected_version {
        Ok(())
    } else {
        Err(Problem::Format {
            path: path.to_path_buf(),
            found: found.to_owned(),
            version,
            expected,
            expected_version,
        })
    }
}

fn read_truth(truth_dir: &Path, problems: &mut Vec<String>) -> Option<Truth> {
    let path = truth_dir.join("truth.json");
    let truth = read_json::<Truth>(&path).and_then(|t| {
        check_format(&path, &t.format, t.version, Truth::FORMAT, Truth::VERSION).map(|()| t)
    });
    truth.map_err(|p| problems.push(p.to_string())).ok()
}

fn read_elements(session_dir: &Path, problems: &mut Vec<String>) -> Option<ElementsFile> {
    let path = session_dir.join("elements.json");
    let elements = read_json::<ElementsFile>(&path).and_then(|e| {
        check_format(
            &path,
            &e.format,
            e.version,
            ElementsFile::FORMAT,
            ElementsFile::VERSION,
        )
        .map(|()| e)
    });
    elements.map_err(|p| problems.push(p.to_string())).ok()
}

/// `registration.json` as written by hand or by other tools: the matrix may be flat.
#[derive(Deserialize)]
struct LenientRegistration {
    segments: Vec<LenientSegment>,
    #[serde(default)]
    lens: Option<scene::Lens>,
}

#[derive(Deserialize)]
struct LenientSegment {
    first_frame: u64,
    last_frame: u64,
    frame_to_scan: LenientMat3,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum LenientMat3 {
    Nested(Mat3),
    Flat([f64; 9]),
}

impl From<LenientMat3> for Mat3 {
    fn from(m: LenientMat3) -> Self {
        match m {
            LenientMat3::Nested(m) => m,
            LenientMat3::Flat([a, b, c, d, e, f, g, h, i]) => [[a, b, c], [d, e, f], [g, h, i]],
        }
    }
}

/// The specks session.json lists, leniently: none when it is missing or unreadable.
fn read_specks(session_dir: &Path) -> Vec<scene::Speck> {
    std::fs::read_to_string(session_dir.join("session.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| serde_json::from_value(v["proposal"]["specks"].clone()).ok())
        .unwrap_or_default()
}

fn read_registration(session_dir: &Path, problems: &mut Vec<String>) -> Option<RegistrationFile> {
    let path = session_dir.join("registration.json");
    match read_json::<LenientRegistration>(&path) {
        Ok(raw) => Some(RegistrationFile {
            segments: raw
                .segments
                .into_iter()
                .map(|s| RegistrationSegment {
                    first_frame: s.first_frame,
                    last_frame: s.last_frame,
                    frame_to_scan: s.frame_to_scan.into(),
                })
                .collect(),
            lens: raw.lens,
        }),
        Err(p) => {
            problems.push(p.to_string());
            None
        }
    }
}

/// A binary mask stored as its box in the scan and the bits inside it, row-major, so IoU only
/// touches the overlap of two boxes.
#[derive(Clone, Debug, Default, PartialEq)]
struct Mask {
    x: u32,
    y: u32,
    width: u32,
    height: u32,
    on: Vec<bool>,
    count: u64,
}

impl Mask {
    /// Whether the pixel holding scan point `p` is on.
    fn holds(&self, p: Point) -> bool {
        let (x, y) = (p.x.floor(), p.y.floor());
        if !(x >= f64::from(self.x) && y >= f64::from(self.y) && x.is_finite() && y.is_finite()) {
            return false;
        }
        let (i, j) = ((x as u32 - self.x) as usize, (y as u32 - self.y) as usize);
        i < self.width as usize && j < self.height as usize && self.on[j * self.width as usize + i]
    }

    /// A mask from a `width`×`height` grid of bits placed at `x`, `y`; `None` when `on` has the
    /// wrong length.
    fn new(x: u32, y: u32, width: u32, height: u32, on: Vec<bool>) -> Option<Self> {
        if on.len() as u64 != u64::from(width) * u64::from(height) {
            return None;
        }
        let count = on.iter().filter(|&&b| b).count() as u64;
        Some(Self {
            x,
            y,
            width,
            height,
            on,
            count,
        })
    }

    fn get(&self, x: u32, y: u32) -> bool {
        self.on[(y - self.y) as usize * self.width as usize + (x - self.x) as usize]
    }

    /// The part of this mask that lies inside `width`×`height`, and whether anything was cut.
    fn clipped(self, width: u32, height: u32) -> (Self, bool) {
        let right = (u64::from(self.x) + u64::from(self.width)).min(u64::from(width));
        let bottom = (u64::from(self.y) + u64::from(self.height)).min(u64::from(height));
        let w = right.saturating_sub(u64::from(self.x)) as u32;
        let h = bottom.saturating_sub(u64::from(self.y)) as u32;
        if w == self.width && h == self.height {
            return (self, false);
        }
        let mut on = Vec::with_capacity(w as usize * h as usize);
        for row in 0..h as usize {
            let start = row * self.width as usize;
            on.extend_from_slice(&self.on[start..start + w as usize]);
        }
        let (x, y) = (self.x.min(width), self.y.min(height));
        (Self::new(x, y, w, h, on).unwrap_or_default(), true)
    }

    /// The smallest mask holding every ON bit of this one, or an empty mask.
    fn tight(self) -> Self {
        let (w, h) = (self.width as usize, self.height as usize);
        let rows: Vec<usize> = (0..h)
            .filter(|&r| self.on[r * w..(r + 1) * w].iter().any(|&b| b))
            .collect();
        let cols: Vec<usize> = (0..w)
            .filter(|&c| (0..h).any(|r| self.on[r * w + c]))
            .collect();
        let (Some(&r0), Some(&r1), Some(&c0), Some(&c1)) =
            (rows.first(), rows.last(), cols.first(), cols.last())
        else {
            return Self::default();
        };
        let mut on = Vec::with_capacity((r1 - r0 + 1) * (c1 - c0 + 1));
        for r in r0..=r1 {
            on.extend_from_slice(&self.on[r * w + c0..=r * w + c1]);
        }
        Self::new(
            self.x + c0 as u32,
            self.y + r0 as u32,
            (c1 - c0 + 1) as u32,
            (r1 - r0 + 1) as u32,
            on,
        )
        .unwrap_or_default()
    }

    fn bbox(&self) -> Option<BoxPx> {
        (self.count > 0).then_some(BoxPx {
            x: self.x,
            y: self.y,
            width: self.width,
            height: self.height,
        })
    }
}

/// How many pixels `a` and `b` share.
fn shared(a: &Mask, b: &Mask) -> u64 {
    let x0 = a.x.max(b.x);
    let y0 = a.y.max(b.y);
    let x1 = (u64::from(a.x) + u64::from(a.width)).min(u64::from(b.x) + u64::from(b.width));
    let y1 = (u64::from(a.y) + u64::from(a.height)).min(u64::from(b.y) + u64::from(b.height));
    let mut inter = 0u64;
    for y in u64::from(y0)..y1 {
        for x in u64::from(x0)..x1 {
            let (x, y) = (x as u32, y as u32);
            if a.get(x, y) && b.get(x, y) {
                inter += 1;
            }
        }
    }
    inter
}

/// Intersection over union of `a` and `b`, which share `inter` pixels; 0 when both are empty.
fn iou_of(a: &Mask, b: &Mask, inter: u64) -> f64 {
    let union = a.count + b.count - inter;
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}

/// Intersection over union of two masks, 0 when both are empty.
fn iou(a: &Mask, b: &Mask) -> f64 {
    iou_of(a, b, shared(a, b))
}

/// Reads every truth mask; an unreadable one is an empty mask, so the element still counts.
fn truth_masks(truth: &Truth, truth_dir: &Path, problems: &mut Vec<String>) -> Vec<Mask> {
    let truth_json = truth_dir.join("truth.json");
    truth
        .elements
        .iter()
        .map(|e| {
            let path = truth_dir.join(&e.mask);
            let Some(mask) = read_truth_mask(&path, e.id, truth, &truth_json, problems) else {
                return Mask::default();
            };
            if mask.bbox() != Some(e.bbox_px) {
                problems.push(
                    Problem::TruthBbox {
                        path: truth_json.clone(),
                        id: e.id,
                        given: e.bbox_px,
                        actual: mask.bbox(),
                    }
                    .to_string(),
                );
            }
            mask
        })
        .collect()
}

/// Element `id`'s mask at `path`; a problem naming `truth_json` too when it cannot be read
/// (the mask's path is what truth.json says, so that is where to fix it).
fn read_truth_mask(
    path: &Path,
    id: u32,
    truth: &Truth,
    truth_json: &Path,
    problems: &mut Vec<String>,
) -> Option<Mask> {
    let image = match decode(path) {
        Ok(image) => image,
        Err(e) => {
            let why = match e {
                DecodeError::Io(e) => e.to_string(),
                DecodeError::Image(e) => format!("not a decodable image: {e}"),
            };
            problems.push(
                Problem::TruthMask {
                    truth: truth_json.to_owned(),
                    id,
                    path: path.to_path_buf(),
                    why,
                }
                .to_string(),
            );
            return None;
        }
    };
    let (w, h) = (image.width(), image.height());
    let on: Vec<bool> = if let image::DynamicImage::ImageLuma8(buf) = &image {
        buf.as_raw().iter().map(|&v| v != 0).collect()
    } else {
        image
            .to_rgb16()
            .pixels()
            .map(|p| p.0.iter().any(|&v| v != 0))
            .collect()
    };
    let (scan_w, scan_h) = (truth.scan.width, truth.scan.height);
    if (w, h) != (scan_w, scan_h) {
        problems.push(
            Problem::MaskSize {
                path: path.to_path_buf(),
                found_w: w,
                found_h: h,
                width: scan_w,
                height: scan_h,
            }
            .to_string(),
        );
    }
    let mask = Mask::new(0, 0, w, h, on)?.clipped(scan_w, scan_h).0;
    Some(mask.tight())
}

enum DecodeError {
    Io(std::io::Error),
    Image(image::ImageError),
}

/// Decodes an image by its content, not its name.
fn decode(path: &Path) -> Result<image::DynamicImage, DecodeError> {
    image::ImageReader::open(path)
        .and_then(image::ImageReader::with_guessed_format)
        .map_err(DecodeError::Io)?
        .decode()
        .map_err(DecodeError::Image)
}

/// Reads every session crop; an unreadable one is an empty mask, so it still lowers precision.
fn session_masks(
    elements: &ElementsFile,
    session_dir: &Path,
    truth: Option<&Truth>,
    problems: &mut Vec<String>,
) -> Vec<Mask> {
    let elements_json = session_dir.join("elements.json");
    let (scan_w, scan_h) = match truth {
        Some(t) => {
            if (elements.scan.width, elements.scan.height) != (t.scan.width, t.scan.height) {
                problems.push(
                    Problem::ScanSize {
                        path: elements_json.clone(),
                        found_w: elements.scan.width,
                        found_h: elements.scan.height,
                        width: t.scan.width,
                        height: t.scan.height,
                    }
                    .to_string(),
                );
            }
            (t.scan.width, t.scan.height)
        }
        None => (elements.scan.width, elements.scan.height),
    };
    elements
        .elements
        .iter()
        .map(|e| {
            let path = session_dir.join(&e.image);
            let Some(mask) = read_crop(&path, e.id, e.bbox_px, problems) else {
                return Mask::default();
            };
            let (mask, cut) = mask.clipped(scan_w, scan_h);
            if cut {
                problems.push(
                    Problem::Clipped {
                        path: elements_json.clone(),
                        id: e.id,
                        bbox: e.bbox_px,
                        width: scan_w,
                        height: scan_h,
                    }
                    .to_string(),
                );
            }
            mask
        })
        .collect()
}

fn read_crop(path: &Path, id: u32, bbox: BoxPx, problems: &mut Vec<String>) -> Option<Mask> {
    let problem = match decode(path) {
        Err(DecodeError::Io(source)) => Problem::Io {
            path: path.to_path_buf(),
            source,
        },
        Err(DecodeError::Image(source)) => Problem::Image {
            path: path.to_path_buf(),
            id,
            source,
        },
        Ok(image) if (image.width(), image.height()) != (bbox.width, bbox.height) => {
            Problem::CropSize {
                path: path.to_path_buf(),
                id,
                found_w: image.width(),
                found_h: image.height(),
                want_w: bbox.width,
                want_h: bbox.height,
            }
        }
        Ok(image) => {
            let on: Vec<bool> = if image.color().has_alpha() {
                image.to_rgba8().pixels().map(|p| p.0[3] >= 128).collect()
            } else {
                problems.push(
                    Problem::NoAlpha {
                        path: path.to_path_buf(),
                        id,
                    }
                    .to_string(),
                );
                vec![true; bbox.width as usize * bbox.height as usize]
            };
            return Mask::new(bbox.x, bbox.y, bbox.width, bbox.height, on);
        }
    };
    problems.push(problem.to_string());
    None
}

/// One-to-one assignment of rows to columns maximising the total weight, for any shape of
/// matrix (rows must all have the same length). Returns `(row, column)` pairs sorted by row; the
/// smaller side is fully assigned. Non-finite weights count as 0.
pub(crate) fn assign(weights: &[Vec<f64>]) -> Vec<(usize, usize)> {
    let rows = weights.len();
    let cols = weights.first().map_or(0, Vec::len);
    if rows == 0 || cols == 0 || weights.iter().any(|r| r.len() != cols) {
        return Vec::new();
    }
    let scaled = |r: usize, c: usize| {
        let w = weights[r][c];
        if w.is_finite() {
            (w * IOU_SCALE).round() as i64
        } else {
            0
        }
    };
    // kuhn_munkres assigns every row, so it needs rows <= columns.
    let mut pairs: Vec<(usize, usize)> = if rows <= cols {
        let m = Matrix::from_fn(rows, cols, |(r, c)| scaled(r, c));
        let (_, cols_of_rows) = kuhn_munkres(&m);
        cols_of_rows.into_iter().enumerate().collect()
    } else {
        let m = Matrix::from_fn(cols, rows, |(c, r)| scaled(r, c));
        let (_, rows_of_cols) = kuhn_munkres(&m);
        rows_of_cols
            .into_iter()
            .enumerate()
            .map(|(c, r)| (r, c))
            .collect()
    };
    pairs.sort_unstable();
    pairs
}

/// The fraction of pairs `i < j` whose truth orders compare the same way as their session
/// orders; 1 for a single element and 0 for none.
pub(crate) fn order_agreement(orders: &[(u32, u32)]) -> f64 {
    match orders.len() {
        0 => 0.0,
        1 => 1.0,
        n => {
            let mut agree = 0;
            for (i, a) in orders.iter().enumerate() {
                for b in &orders[i + 1..] {
                    if a.0.cmp(&b.0) == a.1.cmp(&b.1) {
                        agree += 1;
                    }
                }
            }
            ratio(agree, n * (n - 1) / 2)
        }
    }
}

/// The median, with NaN counted as +infinity; for an even count, the mean of the two middle
/// values. `None` when empty or when the median is infinite, which happens as soon as more than
/// half the values are infinite (or exactly half, for an even count).
fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values
        .iter()
        .map(|&x| if x.is_nan() { f64::INFINITY } else { x })
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len();
    let m = if n % 2 == 1 {
        v[n / 2]
    } else {
        f64::midpoint(v[n / 2 - 1], v[n / 2])
    };
    m.is_finite().then_some(m)
}

/// `GRID_SIDE`² points spanning the paper: bilinear between its four scan corners (top-left,
/// top-right, bottom-right, bottom-left), from `GRID_INSET` to `1 - GRID_INSET` of the way along
/// each side.
fn paper_grid(corners: &[Point; 4]) -> Vec<Point> {
    let [tl, tr, br, bl] = *corners;
    let step = |i: usize| GRID_INSET + (1.0 - 2.0 * GRID_INSET) * i as f64 / (GRID_SIDE - 1) as f64;
    let mut grid = Vec::with_capacity(GRID_SIDE * GRID_SIDE);
    for j in 0..GRID_SIDE {
        let v = step(j);
        for i in 0..GRID_SIDE {
            let u = step(i);
            let (a, b, c, d) = ((1.0 - u) * (1.0 - v), u * (1.0 - v), u * v, (1.0 - u) * v);
            grid.push(Point {
                x: a * tl.x + b * tr.x + c * br.x + d * bl.x,
                y: a * tl.y + b * tr.y + c * br.y + d * bl.y,
            });
        }
    }
    grid
}

/// The first, middle (rounded down) and last frame of a truth segment, without repeats.
fn probe_frames(s: &TruthSegment) -> BTreeSet<u64> {
    let mid = s.first_frame + s.last_frame.saturating_sub(s.first_frame) / 2;
    [s.first_frame, mid, s.last_frame].into_iter().collect()
}

/// The first frame of each run of `segment`'s frames over which the session segment covering a
/// frame (the first of `session` that does) stays the same and no frame is probed: the frames
/// the error has to be worked out at, however many frames the truth claims.
fn pieces(
    segment: &TruthSegment,
    session: &[RegistrationSegment],
    probes: &BTreeSet<u64>,
) -> BTreeSet<u64> {
    let (first, last) = (segment.first_frame, segment.last_frame);
    let cuts = session
        .iter()
        .flat_map(|s| [s.first_frame, s.last_frame.saturating_add(1)])
        .chain(probes.iter().flat_map(|&p| [p, p.saturating_add(1)]));
    std::iter::once(first)
        .chain(cuts.filter(|&c| c > first && c <= last))
        .filter(|_| first <= last)
        .collect()
}

/// The registration's median round-trip error, and its worst frame's, in video pixels.
///
/// Points `p` are the [`paper_grid`] of `truth.paper.corners_scan`. At a frame, the truth
/// segment covering it sees `p` at `f = L(truth scan_to_frame(p))`, where `L` is the truth's lens
/// (`truth.video.lens`; none: the identity); the session maps it back to
/// `q = session frame_to_scan(U(f))` with the session segment covering that frame and `U` the
/// session's lens undone (`registration.json`'s `lens`; none: the identity); and the error is
/// `|L(truth scan_to_frame(q)) - f|`. The first figure is the [`median`] of every such error at
/// each truth segment's first, middle (rounded down) and last frame. A probed frame no session
/// segment covers gives +infinity for each of its points and a problem, so does a non-finite
/// mapping; the figure is `None` when the median is infinite or there are no points at all.
/// The second is the largest, over every frame of every truth segment, of that frame's median
/// error: `None` when any frame is uncovered or infinite (problems are only reported for the
/// probed frames).
fn registration_error(
    truth: &Truth,
    registration: &RegistrationFile,
    truth_path: &Path,
    registration_path: &Path,
    problems: &mut Vec<String>,
) -> (Option<f64>, Option<f64>) {
    let grid = paper_grid(&truth.paper.corners_scan);
    let size = (truth.video.width, truth.video.height);
    let seen = |p: Point| truth.video.lens.map_or(p, |l| l.distort(p, size));
    let unseen = |p: Point| registration.lens.map_or(p, |l| l.undistort(p, size));
    let finite = |p: Point| p.x.is_finite() && p.y.is_finite();
    let mut errors = Vec::new();
    let mut worst = Some(0.0_f64);
    for (index, segment) in truth.segments.iter().enumerate() {
        let h = &segment.scan_to_frame;
        let frames_of_grid: Vec<Point> = grid.iter().map(|&p| seen(scene::apply(h, p))).collect();
        if !frames_of_grid.iter().all(|&f| finite(f)) {
            problems.push(
                Problem::TruthDegenerate {
                    path: truth_path.to_path_buf(),
                    index,
                }
                .to_string(),
            );
        }
        let probes = probe_frames(segment);
        let mut last: Option<usize> = None;
        for frame in pieces(segment, &registration.segments, &probes) {
            let probed = probes.contains(&frame);
            let Some((k, session)) = registration
                .segments
                .iter()
                .enumerate()
                .find(|(_, s)| (s.first_frame..=s.last_frame).contains(&frame))
            else {
                worst = None;
                if probed {
                    problems.push(
                        Problem::Uncovered {
                            path: registration_path.to_path_buf(),
                            frame,
                        }
                        .to_string(),
                    );
                    errors.extend(std::iter::repeat_n(f64::INFINITY, grid.len()));
                }
                continue;
            };
            // Frames of one truth segment that one session segment covers err alike.
            if !probed && last == Some(k) {
                continue;
            }
            let mut bad = 0;
            let mut here = Vec::with_capacity(grid.len());
            for &f in &frames_of_grid {
                let q = scene::apply(&session.frame_to_scan, unseen(f));
                let back = seen(scene::apply(h, q));
                let e = (back.x - f.x).hypot(back.y - f.y);
                if e.is_finite() {
                    here.push(e);
                } else {
                    if finite(f) {
                        bad += 1;
                    }
                    here.push(f64::INFINITY);
                }
            }
            worst = match (worst, median(&here)) {
                (Some(w), Some(m)) => Some(w.max(m)),
                _ => None,
            };
            if probed {
                if bad > 0 {
                    problems.push(
                        Problem::Degenerate {
                            path: registration_path.to_path_buf(),
                            frame,
                            count: bad,
                        }
                        .to_string(),
                    );
                }
                errors.extend(&here);
            }
            last = Some(k);
        }
    }
    (median(&errors), worst.filter(|_| !errors.is_empty()))
}

#[cfg(test)]
mod tests {
    use std::fmt::Write as _;

    use super::*;

    /// Renders a mask as rows of `#` and `.`, so a failing test shows the figure.
    fn picture(m: &Mask) -> String {
        let mut s = format!("at ({}, {}):\n", m.x, m.y);
        for r in 0..m.height as usize {
            for c in 0..m.width as usize {
                s.push(if m.on[r * m.width as usize + c] {
                    '#'
                } else {
                    '.'
                });
            }
            let _ = writeln!(s);
        }
        s
    }

    /// A mask at `x`, `y` drawn as rows of 0s and 1s.
    fn mask(x: u32, y: u32, rows: &[&[u8]]) -> Mask {
        let h = rows.len() as u32;
        let w = rows.first().map_or(0, |r| r.len()) as u32;
        let on = rows
            .iter()
            .flat_map(|r| r.iter().map(|&b| b != 0))
            .collect();
        Mask::new(x, y, w, h, on).expect("rows of equal length")
    }

    fn assert_mask_eq(got: &Mask, want: &Mask) {
        assert_eq!(got, want, "\ngot\n{}want\n{}", picture(got), picture(want));
    }

    #[test]
    fn iou_counts_only_the_overlap_of_offset_bitmaps() {
        // a covers (0,0)-(2,1), 6 px. b at (1,1) covers (1,1),(2,1),(1,2),(2,2): 4 px.
        // Overlap is (1,1) and (2,1): 2 px; union 6 + 4 - 2 = 8; IoU = 1/4.
        let a = mask(0, 0, &[&[1, 1, 1], &[1, 1, 1]]);
        let b = mask(1, 1, &[&[1, 1], &[1, 1]]);
        assert!((iou(&a, &b) - 0.25).abs() < 1e-12);
        assert!((iou(&b, &a) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn iou_ignores_off_bits_inside_the_boxes() {
        // Both boxes are the same 2x2 square, but a's ON bits are a diagonal and b's the other
        // diagonal: nothing in common.
        let a = mask(5, 5, &[&[1, 0], &[0, 1]]);
        let b = mask(5, 5, &[&[0, 1], &[1, 0]]);
        assert!(iou(&a, &b).abs() < 1e-12);
        assert!((iou(&a, &a) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn iou_of_disjoint_or_empty_masks_is_zero() {
        let a = mask(0, 0, &[&[1, 1]]);
        let far = mask(10, 10, &[&[1]]);
        assert!(iou(&a, &far).abs() < 1e-12);
        assert!(iou(&Mask::default(), &Mask::default()).abs() < 1e-12);
        assert!(iou(&a, &Mask::default()).abs() < 1e-12);
    }

    #[test]
    fn tight_shrinks_a_mask_to_its_on_bits() {
        let m = mask(10, 20, &[&[0, 0, 0, 0], &[0, 1, 0, 0], &[0, 1, 1, 0]]);
        assert_mask_eq(&m.tight(), &mask(11, 21, &[&[1, 0], &[1, 1]]));
        assert_eq!(mask(0, 0, &[&[0, 0]]).tight(), Mask::default());
    }

    #[test]
    fn clipping_keeps_the_part_inside_the_scan() {
        // A 3x2 mask at (3, 4) in a 5x5 scan keeps columns 3..5 and row 4.
        let m = mask(3, 4, &[&[1, 0, 1], &[1, 1, 1]]);
        let (c, cut) = m.clone().clipped(5, 5);
        assert!(cut);
        assert_mask_eq(&c, &mask(3, 4, &[&[1, 0]]));
        assert_eq!(m.clone().clipped(6, 6), (m, false));
        let (gone, cut) = mask(9, 9, &[&[1]]).clipped(5, 5);
        assert!(cut);
        assert_eq!(gone.count, 0);
    }

    #[test]
    fn assignment_maximises_the_total_on_a_square_matrix() {
        // Greedy would take (0,0)=0.9 and then (1,1)=0.1: 1.0. The best is 0.8 + 0.7 = 1.5.
        let w = vec![vec![0.9, 0.8], vec![0.7, 0.1]];
        assert_eq!(assign(&w), vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn assignment_handles_more_columns_than_rows() {
        let w = vec![vec![0.0, 0.2, 0.9]];
        assert_eq!(assign(&w), vec![(0, 2)]);
    }

    #[test]
    fn assignment_handles_more_rows_than_columns() {
        // Three rows, one column: only row 1 gets it.
        let w = vec![vec![0.3], vec![0.6], vec![0.1]];
        assert_eq!(assign(&w), vec![(1, 0)]);
        // Three rows, two columns: best is (0,1) + (2,0) = 0.8 + 0.9.
        let w = vec![vec![0.5, 0.8], vec![0.4, 0.7], vec![0.9, 0.1]];
        assert_eq!(assign(&w), vec![(0, 1), (2, 0)]);
    }

    #[test]
    fn assignment_of_an_empty_or_ragged_matrix_is_empty() {
        assert!(assign(&[]).is_empty());
        assert!(assign(&[vec![], vec![]]).is_empty());
        assert!(assign(&[vec![1.0, 2.0], vec![1.0]]).is_empty());
    }

    #[test]
    fn assignment_treats_nan_as_zero() {
        let w = vec![vec![f64::NAN, 0.5], vec![0.6, f64::INFINITY]];
        assert_eq!(assign(&w), vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn median_takes_the_middle_or_the_mean_of_the_two_middles() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn median_survives_infinities_until_they_reach_the_middle() {
        // Sorted: 1, 2, inf: the middle is finite.
        assert_eq!(median(&[f64::INFINITY, 1.0, 2.0]), Some(2.0));
        // Sorted: 1, inf, inf.
        assert_eq!(median(&[f64::INFINITY, 1.0, f64::NAN]), None);
        // Exactly half infinite with an even count: the upper middle is infinite.
        assert_eq!(median(&[1.0, f64::INFINITY]), None);
    }

    #[test]
    fn order_agreement_counts_pairs_that_compare_alike() {
        assert!(order_agreement(&[]).abs() < 1e-12);
        assert!((order_agreement(&[(4, 9)]) - 1.0).abs() < 1e-12);
        assert!((order_agreement(&[(0, 0), (1, 1), (2, 2)]) - 1.0).abs() < 1e-12);
        assert!(order_agreement(&[(0, 2), (1, 1), (2, 0)]).abs() < 1e-12);
        // Pairs (0,1) disagrees, (0,2) and (1,2) agree.
        assert!((order_agreement(&[(0, 1), (1, 0), (2, 2)]) - 2.0 / 3.0).abs() < 1e-12);
        // A session tie where the truth differs disagrees.
        assert!(order_agreement(&[(0, 5), (1, 5)]).abs() < 1e-12);
    }

    #[test]
    fn grid_spans_the_paper_inset_by_two_percent() {
        let corners = [
            Point { x: 0.0, y: 0.0 },
            Point { x: 100.0, y: 0.0 },
            Point { x: 100.0, y: 50.0 },
            Point { x: 0.0, y: 50.0 },
        ];
        let g = paper_grid(&corners);
        assert_eq!(g.len(), 81);
        // First point 2% in: (2, 1). Last 98%: (98, 49). Centre (50, 25).
        assert!((g[0].x - 2.0).abs() < 1e-9 && (g[0].y - 1.0).abs() < 1e-9);
        assert!((g[80].x - 98.0).abs() < 1e-9 && (g[80].y - 49.0).abs() < 1e-9);
        assert!((g[40].x - 50.0).abs() < 1e-9 && (g[40].y - 25.0).abs() < 1e-9);
    }

    #[test]
    #[allow(clippy::float_cmp)] // Small integers are exact in f64.
    fn flat_and_nested_matrices_read_the_same() {
        let nested: LenientMat3 = serde_json::from_str("[[1,2,3],[4,5,6],[7,8,9]]").unwrap();
        let flat: LenientMat3 = serde_json::from_str("[1,2,3,4,5,6,7,8,9]").unwrap();
        let (a, b): (Mat3, Mat3) = (nested.into(), flat.into());
        assert_eq!(a, b);
        assert_eq!(a[1], [4.0, 5.0, 6.0]);
        assert!(serde_json::from_str::<LenientMat3>("[1,2,3]").is_err());
    }
}
