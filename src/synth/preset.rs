//! Presets: named scenarios turned into a [`Plan`] — what is painted, in which order, by which
//! hand, under which light, seen by which camera, and scanned how. A plan is plain data drawn
//! from a seeded RNG, so the same preset and seed always give the same capture.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::stroke::{INK_TINT, Mm, Profile, Stroke, Tool};
use crate::scene::Role;

/// Paper size in millimetres (portrait).
pub const PAPER_MM: (f64, f64) = (300.0, 400.0);

/// A named scenario and what it exercises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PresetInfo {
    pub name: &'static str,
    pub about: &'static str,
}

/// Every preset `sumie synth` knows.
pub const PRESETS: &[PresetInfo] = &[
    PresetInfo {
        name: "orchid",
        about: "long leaves joined at a common base, two two-stroke leaves, crossing leaves, a pale stem and petals",
    },
    PresetInfo {
        name: "bamboo",
        about: "stalk segments joined at knots, crossing leaf clusters, pale background leaves, dark sleeve, strong shadow",
    },
    PresetInfo {
        name: "flower",
        about: "overlapping wash petals, a stem and leaves, a hand that hovers over finished work",
    },
    PresetInfo {
        name: "bump",
        about: "an orchid whose camera is bumped half-way, under strong light drift",
    },
    PresetInfo {
        name: "skewed-scan",
        about: "an orchid scanned at another resolution with wide uneven margins, a 3.5° skew and a hard tone curve",
    },
    PresetInfo {
        name: "turned-scan",
        about: "a flower scanned turned 90°, 180° or 270°, stored as JPEG (quality 80–95) or 8- or 16-bit TIFF, with vignetting and a colour cast",
    },
    PresetInfo {
        name: "rice-paper",
        about: "a bamboo on heavily grained, fibrous, mottled paper, scanned with vignetting and a colour cast, with a pale wash barely darker than the paper",
    },
    PresetInfo {
        name: "calligraphy",
        about: "many crossing single strokes painted in quick succession; nothing should be merged",
    },
    PresetInfo {
        name: "webcam",
        about: "bamboo through a wide webcam lens at 1280×720: barrel distortion, auto exposure and white balance chasing the dark sleeve, mains flicker, heavy compression",
    },
    PresetInfo {
        name: "drift",
        about: "an orchid whose sheet slides and turns under the resting hand while it is painted, at a frame size (640×480 to 1920×1080) and rate (10–60 fps) drawn per seed, compressed",
    },
    PresetInfo {
        name: "splatter",
        about: "an orchid or a bamboo spattered by the loaded brush: 3–8 drops of 2–10 mm, most on bare paper, some on a leaf's edge",
    },
    PresetInfo {
        name: "signed",
        about: "an orchid or a bamboo, signed with 2–5 small strokes in a column near a free corner and sealed in red paste (square or round, 10–20 mm; colour, size and place drawn per seed)",
    },
    PresetInfo {
        name: "arm",
        about: "the forearm and sleeve rest low over the lower right of the brush, turned toward the stroke's start, hiding fresh ink until they lift 0.05–1.5 s after the stroke; a five-stroke character like 永 (odd seeds) or an orchid (even), shadows that come and go (drawn per seed)",
    },
    PresetInfo {
        name: "wet",
        about: "an orchid or a bamboo in wet ink: it lands 10–35 % denser and dries lighter over 2–12 s, its edge bleeding 1–3 mm into the paper over 0.3–1.5 s (drawn per seed)",
    },
    PresetInfo {
        name: "overlap",
        about: "an orchid or a bamboo with one or two leaves painted last, over a dry earlier leaf: 50–90 % of the later leaf's ink (drawn per seed) lies on the earlier one's",
    },
];

/// One element to paint: one or more strokes laid one right after the other.
#[derive(Clone, Debug)]
pub struct ElementPlan {
    pub kind: &'static str,
    pub strokes: Vec<Stroke>,
    pub pale: bool,
    /// Part of the plant, or the painting's signature or seal.
    pub role: Role,
}

/// A drop of ink fallen from the loaded brush while an element was painted: on bare paper it
/// is a speck, not an element; on an element's edge it is that element's ink.
#[derive(Clone, Debug)]
pub struct DropPlan {
    /// The blot ([`Tool::Drop`]): where, how wide, how dark.
    pub stroke: Stroke,
    /// It falls while this element is painted…
    pub element: usize,
    /// …this share (0–1) of the way from its first stroke's start to its last stroke's end.
    pub at: f64,
    /// The element whose ink it lands on, or `None` on bare paper.
    pub touches: Option<usize>,
}

/// A leaf painted largely over an earlier, dry one ([`overlap`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OverlapPlan {
    /// The earlier leaf's element…
    pub earlier: usize,
    /// …and the later one's, painted over it.
    pub later: usize,
    /// The share (0–1) of the later leaf's truth mask that lies on the earlier leaf's, as the
    /// plan's rasters give it (drawn 0.5–0.9, reached to within a few percent).
    pub share: f64,
}

/// A BGR colour, 0–255.
pub type Bgr = [f64; 3];

/// The painter's hand, sleeve and brush, and the light that casts their shadow.
#[derive(Clone, Debug)]
pub struct HandStyle {
    pub skin: Bgr,
    pub sleeve: Bgr,
    /// How much the shadow darkens what it falls on (0 none, 1 black).
    pub shadow_strength: f64,
    /// Horizontal shadow offset per millimetre of height, on the paper plane.
    pub shadow_dir: (f64, f64),
}

/// Light drift, flicker and sensor noise.
#[derive(Clone, Debug)]
pub struct Lighting {
    /// Amplitude of the slow global gain drift (0.05 = ±5 %).
    pub drift: f64,
    pub drift_period_s: f64,
    /// Amplitude of the drifting left-right / top-bottom gradient.
    pub gradient: f64,
    /// Per-frame random gain, standard deviation.
    pub flicker: f64,
    /// Sensor noise standard deviation, grey levels.
    pub noise: f64,
    pub phase: f64,
}

/// Where the camera sees the sheet's corners (TL, TR, BR, BL), in video pixels, from a time on.
#[derive(Clone, Debug)]
pub struct CameraPose {
    /// The pose holds from this element's completion on (`None`: from the start).
    pub after_element: Option<usize>,
    pub corners: [(f64, f64); 4],
}

/// The camera's automatic exposure and white balance, and the room light's mains flicker.
#[derive(Clone, Debug)]
pub struct Exposure {
    /// How much the camera brightens the frame (0.2 = 20 %) once the sleeve covers
    /// `full_cover` of its view; a sleeve lighter than the scene darkens it as much.
    pub amount: f64,
    pub full_cover: f64,
    /// The exposure follows its target with this time constant, seconds.
    pub lag_s: f64,
    /// White balance swings blue against red by this share of the exposure's change.
    pub white_balance: f64,
    /// Mains flicker as the frame rate aliases it: amplitude (share of the gain) and
    /// frequency, Hz.
    pub flicker: f64,
    pub flicker_hz: f64,
}

/// One slide of the sheet on the table, spread from the start of one element's painting to
/// the end of a later one's (the hand rests on the sheet and drags it, a little at a time).
#[derive(Clone, Copy, Debug)]
pub struct Drift {
    pub element: usize,
    /// The slide lasts through this many elements' painting, from `element` on.
    pub elements: usize,
    /// Movement of the sheet in video pixels (at the camera's resolution) and its turn, degrees.
    pub dx: f64,
    pub dy: f64,
    pub turn_deg: f64,
}

/// How the camera records: frame size, lens, exposure, compression, and the sheet's drift.
#[derive(Clone, Debug)]
pub struct CameraPlan {
    pub width: usize,
    pub height: usize,
    /// Radial distortion (OpenCV's model, focal max(width, height), centred).
    pub lens: Option<crate::scene::Lens>,
    pub exposure: Option<Exposure>,
    /// Each frame is squeezed through JPEG at this quality before the video encoder, for the
    /// blocking of a cheap webcam's compression.
    pub jpeg_quality: Option<i32>,
    pub drift: Vec<Drift>,
    /// Take the frames at irregular, seeded times and store each one's timestamp
    /// ([`super::clock::FrameTimes::variable`]); `false`: frame `f` at `f / fps`.
    pub vfr: bool,
}

impl CameraPlan {
    /// The reference frame the poses are drawn for.
    pub const REFERENCE: (usize, usize) = (640, 480);

    /// The camera's pixels per pixel of the 640×480 frame the poses are drawn in.
    #[must_use]
    pub fn scale(&self) -> f64 {
        self.height as f64 / Self::REFERENCE.1 as f64
    }

    /// A point of the reference frame in this camera's frame: scaled about the centres.
    #[must_use]
    pub fn from_reference(&self, (x, y): (f64, f64)) -> (f64, f64) {
        let (rw, rh) = Self::REFERENCE;
        let s = self.scale();
        (
            self.width as f64 / 2.0 + (x - rw as f64 / 2.0) * s,
            self.height as f64 / 2.0 + (y - rh as f64 / 2.0) * s,
        )
    }
}

/// How the finished sheet is scanned.
#[derive(Clone, Debug)]
pub struct ScanPlan {
    pub width: u32,
    pub height: u32,
    pub px_per_mm: f64,
    pub skew_deg: f64,
    /// Where the sheet's centre lands in the scan.
    pub centre: (f64, f64),
    /// Tone curve: output = black + (white - black) · input^gamma.
    pub gamma: f64,
    pub black: f64,
    pub white: f64,
    /// Paper colour as the scanner sees it.
    pub paper: Bgr,
    /// Scanner light falling off toward the corners (share of brightness lost there).
    pub vignette: f64,
    /// Per-channel gain of the scanner's white balance (B, G, R), about 1.
    pub cast: Bgr,
    /// How the scan is stored.
    pub file: ScanFile,
    /// Quarter turns counter-clockwise the sheet lay on the scanner bed: the file shows the
    /// painting turned by this much (the truth stays upright).
    pub turns: u8,
}

/// A scan's file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScanFile {
    Png,
    /// JPEG at this quality.
    Jpeg(u8),
    Tiff8,
    Tiff16,
}

impl ScanFile {
    /// The scan's file name in a capture folder.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Png => "scan.png",
            Self::Jpeg(_) => "scan.jpg",
            Self::Tiff8 | Self::Tiff16 => "scan.tif",
        }
    }
}

/// Pace of the painter.
#[derive(Clone, Debug)]
pub struct Timing {
    /// Brush speed while painting, mm/s.
    pub speed: f64,
    /// Lift and reposition between strokes of one element, seconds.
    pub between_strokes: f64,
    /// Travel to and from the ink dish, and the dip itself, seconds.
    pub travel: f64,
    pub dip: f64,
    /// The painter dips the brush before every this many elements (1: before each); between
    /// the others of one dip the brush goes straight on to the next element ([`load`]).
    pub dip_every: usize,
    /// After these elements the hand hovers (seconds) over the given point before the dish.
    pub hovers: Vec<(usize, f64, Mm)>,
    /// After each element the painter rests this long, hand out of frame (stretches a capture
    /// to a given length for benchmarks).
    pub rest_after_element: f64,
}

/// Everything a capture needs, as data.
#[derive(Clone, Debug)]
pub struct Plan {
    pub preset: &'static str,
    pub seed: u64,
    pub fps: f64,
    pub elements: Vec<ElementPlan>,
    pub anchor: Mm,
    pub hand: HandStyle,
    pub light: Lighting,
    pub poses: Vec<CameraPose>,
    pub camera: CameraPlan,
    pub scan: ScanPlan,
    pub timing: Timing,
    /// Seeds textures (table, paper).
    pub texture_seed: u32,
    /// The sheet's texture, in the video and the scan.
    pub paper: super::paper::PaperPlan,
    /// Drops from the brush ([`splatter`]).
    pub drops: Vec<DropPlan>,
    /// Wet ink that dries lighter and bleeds ([`super::wet`]); `None`: ink lands as it dries.
    pub wet: Option<super::wet::Wet>,
    /// Leaves painted largely over earlier ones ([`overlap`]).
    pub overlaps: Vec<OverlapPlan>,
    /// The forearm rests on the paper as each stroke is painted ([`super::arm`]); `None`: it
    /// stays raised.
    pub arm: Option<super::arm::Arm>,
}

impl Plan {
    /// Every mark laid on the paper, in the timeline's order: the elements' strokes, then the
    /// drops.
    pub fn strokes(&self) -> impl Iterator<Item = &Stroke> {
        self.elements
            .iter()
            .flat_map(|e| &e.strokes)
            .chain(self.drops.iter().map(|d| &d.stroke))
    }

    /// The same capture seen by a camera of `size` px: the same framing, the drift's
    /// movements scaled with it.
    pub fn resize_camera(&mut self, (width, height): (usize, usize)) {
        let old = self.camera.clone();
        let back = |(x, y): (f64, f64)| {
            let (rw, rh) = CameraPlan::REFERENCE;
            let s = old.scale();
            (
                rw as f64 / 2.0 + (x - old.width as f64 / 2.0) / s,
                rh as f64 / 2.0 + (y - old.height as f64 / 2.0) / s,
            )
        };
        self.camera.width = width;
        self.camera.height = height;
        let ratio = self.camera.scale() / old.scale();
        for pose in &mut self.poses {
            pose.corners = pose.corners.map(|p| self.camera.from_reference(back(p)));
        }
        for d in &mut self.camera.drift {
            d.dx *= ratio;
            d.dy *= ratio;
        }
    }
}

/// Draws a preset's plan for `seed`; `None` for an unknown name.
#[must_use]
pub fn plan(name: &str, seed: u64) -> Option<Plan> {
    let info = PRESETS.iter().find(|p| p.name == name)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ hash(info.name));
    let mut b = Builder { rng: &mut rng };
    let mut plan = Plan {
        preset: info.name,
        seed,
        fps: 30.0,
        elements: Vec::new(),
        anchor: Mm::new(150.0, 360.0),
        hand: HandStyle {
            skin: [120.0, 150.0, 205.0],
            sleeve: [150.0, 120.0, 95.0],
            shadow_strength: 0.42,
            shadow_dir: (-0.35, 0.22),
        },
        light: Lighting {
            drift: 0.04,
            drift_period_s: 20.0,
            gradient: 0.06,
            flicker: 0.006,
            noise: 2.0,
            phase: 0.0,
        },
        poses: vec![CameraPose {
            after_element: None,
            corners: [(0.0, 0.0); 4],
        }],
        camera: CameraPlan {
            width: CameraPlan::REFERENCE.0,
            height: CameraPlan::REFERENCE.1,
            lens: None,
            exposure: None,
            jpeg_quality: None,
            drift: Vec::new(),
            vfr: false,
        },
        scan: ScanPlan {
            width: 1500,
            height: 2000,
            px_per_mm: 4.6,
            skew_deg: 0.6,
            centre: (750.0, 1000.0),
            gamma: 1.12,
            black: 14.0,
            white: 248.0,
            paper: [226.0, 236.0, 242.0],
            vignette: 0.0,
            cast: [1.0, 1.0, 1.0],
            file: ScanFile::Png,
            turns: 0,
        },
        timing: Timing {
            speed: 190.0,
            between_strokes: 0.3,
            travel: 0.5,
            dip: 0.45,
            dip_every: 1,
            hovers: Vec::new(),
            rest_after_element: 0.0,
        },
        texture_seed: (seed as u32).wrapping_mul(2_654_435_761) ^ 0x5EED,
        paper: super::paper::PaperPlan::smooth(),
        drops: Vec::new(),
        wet: None,
        overlaps: Vec::new(),
        arm: None,
    };
    plan.poses[0].corners = b.camera();
    // Every capture's paper is drawn from the whole range, smooth to heavily grained, from a
    // stream of its own so the paintings of the presets stay what they were.
    plan.paper = super::paper::PaperPlan::draw(&mut ChaCha8Rng::seed_from_u64(
        seed ^ hash(info.name) ^ 0x9A9E_5EED,
    ));
    plan.light.phase = b.uniform(0.0, std::f64::consts::TAU);
    plan.scan.skew_deg = b.uniform(0.3, 0.9) * b.sign();
    plan.scan.centre = (750.0 + b.jitter(15.0), 1000.0 + b.jitter(15.0));
    match info.name {
        "orchid" => b.orchid(&mut plan),
        "bamboo" => b.bamboo(&mut plan),
        "flower" => b.flower(&mut plan),
        "bump" => {
            b.orchid(&mut plan);
            plan.elements.truncate(7);
            plan.light.drift = 0.16;
            plan.light.gradient = 0.18;
            plan.light.drift_period_s = 9.0;
            plan.light.flicker = 0.015;
            let after = plan.elements.len() / 2;
            let mut bumped = plan.poses[0].corners;
            let (dx, dy, rot) = (
                b.uniform(9.0, 16.0) * b.sign(),
                b.uniform(5.0, 10.0) * b.sign(),
                b.uniform(0.8, 1.6) * b.sign(),
            );
            let (cx, cy) = (320.0, 240.0);
            let (s, c) = rot.to_radians().sin_cos();
            for p in &mut bumped {
                let (x, y) = (p.0 - cx, p.1 - cy);
                *p = (cx + c * x - s * y + dx, cy + s * x + c * y + dy);
            }
            plan.poses.push(CameraPose {
                after_element: Some(after),
                corners: bumped,
            });
        }
        "skewed-scan" => {
            b.orchid(&mut plan);
            plan.elements.truncate(7);
            plan.scan = ScanPlan {
                width: 1800,
                height: 2250,
                px_per_mm: 5.0,
                skew_deg: 3.5 * b.sign(),
                centre: (930.0 + b.jitter(10.0), 1105.0 + b.jitter(10.0)),
                gamma: 1.45,
                black: 30.0,
                white: 238.0,
                paper: [205.0, 226.0, 238.0],
                vignette: 0.0,
                cast: [1.0, 1.0, 1.0],
                file: ScanFile::Png,
                turns: 0,
            };
        }
        "turned-scan" => {
            b.flower(&mut plan);
            // Put on the scanner turned, stored as people store scans, under an uneven lamp.
            plan.scan.turns = 1 + (b.uniform(0.0, 3.0) as u8).min(2);
            plan.scan.file = match b.uniform(0.0, 3.0) as u8 {
                0 => ScanFile::Jpeg(b.uniform(80.0, 96.0) as u8),
                1 => ScanFile::Tiff8,
                _ => ScanFile::Tiff16,
            };
            plan.scan.vignette = b.uniform(0.0, 0.06);
            plan.scan.cast = [
                1.0 + b.jitter(0.03),
                1.0 + b.jitter(0.015),
                1.0 + b.jitter(0.03),
            ];
        }
        "rice-paper" => {
            b.bamboo(&mut plan);
            // Handmade paper: grain of 6–10 grey levels, fibres and a mottle a few mm across;
            // the scanner's light falls off and its white balance is off.
            plan.paper = super::paper::PaperPlan {
                grain: b.uniform(0.027, 0.045),
                mottle: b.uniform(0.012, 0.03),
                mottle_mm: b.uniform(2.0, 6.0),
                fibres: b.uniform(0.3, 1.0),
                fibre_dark: b.uniform(0.04, 0.1),
            };
            plan.scan.vignette = b.uniform(0.03, 0.09);
            plan.scan.cast = [
                1.0 + b.jitter(0.04),
                1.0 + b.jitter(0.02),
                1.0 + b.jitter(0.04),
            ];
            // The background leaves are a wash barely darker than the paper.
            for e in plan.elements.iter_mut().filter(|e| e.pale) {
                for s in &mut e.strokes {
                    s.density = b.uniform(0.06, 0.1);
                }
            }
        }
        "webcam" => {
            b.bamboo(&mut plan);
            b.webcam(&mut plan);
        }
        "drift" => {
            b.orchid(&mut plan);
            plan.elements.truncate(8);
            b.drift(&mut plan);
        }
        "splatter" => {
            b.orchid_or_bamboo(&mut plan);
            splatter(&mut plan);
        }
        "signed" => {
            b.orchid_or_bamboo(&mut plan);
            sign(&mut plan);
        }
        "wet" => {
            b.orchid_or_bamboo(&mut plan);
            super::wet::soak(&mut plan);
        }
        "overlap" => {
            b.orchid_or_bamboo(&mut plan);
            overlap(&mut plan);
        }
        "arm" => {
            // 永 is where the failure was seen; an orchid's leaves painted from the base up to
            // the left have their base under the forearm while the tip is painted.
            if seed % 2 == 1 {
                b.yong(&mut plan);
            } else {
                b.orchid(&mut plan);
            }
            super::arm::rest(&mut plan);
        }
        _ => b.calligraphy(&mut plan),
    }
    // Poses are drawn for a 640×480 frame; other cameras see the same framing.
    for pose in &mut plan.poses {
        pose.corners = pose.corners.map(|p| plan.camera.from_reference(p));
    }
    Some(plan)
}

/// Signs and seals a planned painting after its last element: 2–5 small calligraphic strokes,
/// each its own element, in a column near the corner farthest from the plant's ink, then a
/// seal pressed in red paste beside them. Drawn from a stream of its own, so the plant stays
/// what the preset made it.
pub fn sign(plan: &mut Plan) {
    let mut rng = ChaCha8Rng::seed_from_u64(plan.seed ^ hash(plan.preset) ^ 0x5164_5EA1);
    let mut b = Builder { rng: &mut rng };
    b.inscription(plan);
}

/// Paints from a loaded brush: one dip in the ink dish for every 2–4 elements (drawn per seed
/// from a stream of its own, so the painting stays as its preset made it), and between the
/// elements of one dip the brush goes straight on from one element's end to the next one's
/// start, as it does between the strokes of one element. With no trip to the dish between
/// them, only what the elements are tells them apart: a stalk's next segment begins where the
/// last one ended, with the hand still there.
pub fn load(plan: &mut Plan) {
    let mut rng = ChaCha8Rng::seed_from_u64(plan.seed ^ hash(plan.preset) ^ 0x0010_ADED);
    plan.timing.dip_every = rng.random_range(2..=4);
}

/// Spatters a planned painting: 3–8 drops of 2–10 mm from the loaded brush, each falling while
/// an element is painted. Most land on bare paper at least 5 mm clear of any ink, painted
/// before or after; about one in five lands on the edge of the element being painted. Drawn
/// from a stream of its own, so the painting stays what the preset made it.
pub fn splatter(plan: &mut Plan) {
    let mut rng = ChaCha8Rng::seed_from_u64(plan.seed ^ hash(plan.preset) ^ 0xD2_0B5E);
    let mut b = Builder { rng: &mut rng };
    b.drops(plan);
}

/// Paints one or two more leaves after the plant's last element, each laid over an earlier
/// dark single-stroke leaf from near its base, so that 50–90 % of the later leaf's ink (drawn
/// per leaf) lies on the earlier one's: a copy of the earlier leaf's path, a little shorter and
/// narrower, turned about its base until that share is reached. The earlier leaf is dry by
/// then (every element is painted in between). Drawn from a stream of its own, so the
/// painting stays what the preset made it; signature, seal and drops keep their places.
pub fn overlap(plan: &mut Plan) {
    let mut rng = ChaCha8Rng::seed_from_u64(plan.seed ^ hash(plan.preset) ^ 0x0E7A_11A9);
    let mut b = Builder { rng: &mut rng };
    b.overlaps(plan);
}

/// The share of `later`'s truth mask (density ≥ [`super::scan::MASK_DENSITY`]) that lies on
/// `earlier`'s, rasterised at 2 px/mm.
#[must_use]
pub fn shared_share(earlier: &Stroke, later: &Stroke) -> f64 {
    const K: f64 = 2.0;
    let (w, h) = (
        (PAPER_MM.0 * K).round() as usize,
        (PAPER_MM.1 * K).round() as usize,
    );
    let cut = super::scan::MASK_DENSITY;
    let mut inked = vec![false; w * h];
    for (x, y, _, _) in earlier.rasterise(K, w, h).inked(cut) {
        inked[y * w + x] = true;
    }
    let (mut all, mut shared) = (0usize, 0usize);
    for (x, y, _, _) in later.rasterise(K, w, h).inked(cut) {
        all += 1;
        shared += usize::from(inked[y * w + x]);
    }
    shared as f64 / all.max(1) as f64
}

/// A stable hash of a preset's name, to seed its streams.
pub(crate) fn hash(s: &str) -> u64 {
    // FNV-1a: stable across builds, unlike std's hasher.
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

struct Builder<'a> {
    rng: &'a mut ChaCha8Rng,
}

impl Builder<'_> {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.rng.random_range(lo..hi)
    }
    fn jitter(&mut self, amp: f64) -> f64 {
        self.rng.random_range(-amp..amp)
    }
    fn sign(&mut self) -> f64 {
        if self.rng.random_bool(0.5) { 1.0 } else { -1.0 }
    }
    fn near(&mut self, p: Mm, amp: f64) -> Mm {
        Mm::new(p.x + self.jitter(amp), p.y + self.jitter(amp))
    }

    /// An orchid or a bamboo, by a coin the seed tosses.
    fn orchid_or_bamboo(&mut self, plan: &mut Plan) {
        if self.rng.random_bool(0.5) {
            self.orchid(plan);
        } else {
            self.bamboo(plan);
        }
    }

    /// The sheet seen from the near side, in perspective: the far edge is narrower.
    fn camera(&mut self) -> [(f64, f64); 4] {
        let (cx, cy) = (320.0 + self.jitter(12.0), 245.0 + self.jitter(8.0));
        let (top_half, bottom_half) = (118.0 + self.jitter(6.0), 150.0 + self.jitter(6.0));
        let (top, bottom) = (cy - 200.0 + self.jitter(6.0), cy + 205.0 + self.jitter(6.0));
        let skew = self.jitter(10.0);
        let rot = self.jitter(3.0).to_radians();
        let (s, c) = rot.sin_cos();
        [
            (cx - top_half + skew, top),
            (cx + top_half + skew, top + self.jitter(4.0)),
            (cx + bottom_half, bottom),
            (cx - bottom_half, bottom + self.jitter(4.0)),
        ]
        .map(|(x, y)| {
            let (dx, dy) = (x - cx, y - cy);
            (cx + c * dx - s * dy, cy + s * dx + c * dy)
        })
    }

    /// A stroke from `a` to `b` bowed sideways by `bend` mm (positive: to the left of travel).
    fn stroke(
        &mut self,
        a: Mm,
        b: Mm,
        bend: f64,
        width: f64,
        profile: Profile,
        density: f64,
    ) -> Stroke {
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len = dx.hypot(dy).max(1e-9);
        let (nx, ny) = (dy / len, -dx / len);
        let bend1 = bend * self.uniform(0.8, 1.2);
        let bend2 = bend * self.uniform(0.5, 1.0);
        let width = width * self.uniform(0.9, 1.1);
        // A Bézier stays inside its control points' hull, so keeping them on the sheet keeps
        // the whole stroke there.
        let m = width / 2.0 + 6.0;
        let keep = |p: Mm| Mm::new(p.x.clamp(m, PAPER_MM.0 - m), p.y.clamp(m, PAPER_MM.1 - m));
        Stroke {
            path: [
                keep(a),
                keep(Mm::new(
                    a.x + dx / 3.0 + nx * bend1,
                    a.y + dy / 3.0 + ny * bend1,
                )),
                keep(Mm::new(
                    a.x + 2.0 * dx / 3.0 + nx * bend2,
                    a.y + 2.0 * dy / 3.0 + ny * bend2,
                )),
                keep(b),
            ],
            width_mm: width,
            profile,
            density: (density + self.jitter(0.04)).clamp(0.05, 0.97),
            dryness: if density > 0.6 {
                self.uniform(0.2, 0.6)
            } else {
                0.0
            },
            seed: self.rng.random(),
            tool: Tool::Brush,
            tint: INK_TINT,
        }
    }

    fn one(kind: &'static str, s: Stroke) -> ElementPlan {
        let pale = s.density < 0.5;
        ElementPlan {
            kind,
            strokes: vec![s],
            pale,
            role: Role::Plant,
        }
    }

    /// The leaves of [`overlap`].
    fn overlaps(&mut self, plan: &mut Plan) {
        let at = plan
            .elements
            .iter()
            .position(|e| e.role != Role::Plant)
            .unwrap_or(plan.elements.len());
        let mut leaves: Vec<usize> = (0..at)
            .filter(|&e| {
                let el = &plan.elements[e];
                el.kind == "leaf" && !el.pale && el.strokes.len() == 1
            })
            .collect();
        let n = self.rng.random_range(1..=2usize).min(leaves.len());
        for k in 0..n {
            let earlier = leaves.swap_remove(self.rng.random_range(0..leaves.len()));
            let old = plan.elements[earlier].strokes[0].clone();
            let target = self.uniform(0.5, 0.9);
            // The earlier leaf's own curve up to `shorter` of the way (de Casteljau), from a
            // point beside its base.
            let shorter = self.uniform(0.8, 0.95);
            let [p0, p1, p2, p3] = old.path;
            let (a, b, c) = (
                p0.lerp(p1, shorter),
                p1.lerp(p2, shorter),
                p2.lerp(p3, shorter),
            );
            let (ab, bc) = (a.lerp(b, shorter), b.lerp(c, shorter));
            let tip = ab.lerp(bc, shorter);
            let from = self.near(p0, 1.5);
            let width = old.width_mm * self.uniform(0.8, 0.95);
            let density = self.uniform(0.84, 0.92);
            let mut s = self.stroke(from, tip, 0.0, width, Profile::Leaf, density);
            let path = [from, a, ab, tip];
            let side = self.sign();
            let m = s.width_mm / 2.0 + 6.0;
            let turned = |ang: f64| {
                let (sn, cs) = (ang * side).sin_cos();
                let o = path[0];
                path.map(|p| {
                    let (dx, dy) = (p.x - o.x, p.y - o.y);
                    Mm::new(
                        (o.x + cs * dx - sn * dy).clamp(m, PAPER_MM.0 - m),
                        (o.y + sn * dx + cs * dy).clamp(m, PAPER_MM.1 - m),
                    )
                })
            };
            // The share falls as the leaf turns away from the earlier one: bisect for it.
            let (mut lo, mut hi) = (0.0f64, 0.8f64);
            for _ in 0..16 {
                let mid = f64::midpoint(lo, hi);
                s.path = turned(mid);
                if shared_share(&old, &s) > target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            s.path = turned(lo);
            let share = shared_share(&old, &s);
            let later = at + k;
            plan.elements.insert(
                later,
                ElementPlan {
                    kind: "leaf",
                    strokes: vec![s],
                    pale: false,
                    role: Role::Plant,
                },
            );
            for d in &mut plan.drops {
                if d.element >= later {
                    d.element += 1;
                }
                if let Some(t) = d.touches.as_mut().filter(|t| **t >= later) {
                    *t += 1;
                }
            }
            for h in &mut plan.timing.hovers {
                if h.0 >= later {
                    h.0 += 1;
                }
            }
            for p in &mut plan.poses {
                if let Some(e) = p.after_element.as_mut().filter(|e| **e >= later) {
                    *e += 1;
                }
            }
            for d in &mut plan.camera.drift {
                if d.element >= later {
                    d.element += 1;
                }
            }
            plan.overlaps.push(OverlapPlan {
                earlier,
                later,
                share,
            });
        }
    }

    /// The signature and seal ([`sign`]).
    fn drops(&mut self, plan: &mut Plan) {
        let plant: Vec<usize> = (0..plan.elements.len())
            .filter(|&e| plan.elements[e].role == Role::Plant)
            .collect();
        if plant.is_empty() {
            return;
        }
        let n = self.rng.random_range(3..=8usize);
        let mut placed: Vec<(Mm, f64)> = Vec::new();
        for k in 0..n {
            let element = plant[self.rng.random_range(0..plant.len())];
            let diameter = self.uniform(2.0, 10.0);
            let r = diameter / 2.0;
            let touches = self.rng.random_bool(0.2);
            let clear_of_ink = |p: Mm, plan: &Plan| {
                plan.elements
                    .iter()
                    .flat_map(|e| &e.strokes)
                    .map(|s| s.clearance(p))
                    .fold(f64::INFINITY, f64::min)
            };
            let mut at = None;
            for _ in 0..400 {
                let p = if touches {
                    // On the edge of one of the element's strokes: its centre just outside the
                    // stroke, so the blot overlaps the ink by about half its radius.
                    let strokes = &plan.elements[element].strokes;
                    let s = &strokes[self.rng.random_range(0..strokes.len())];
                    let t = self.uniform(0.2, 0.8);
                    let pts = s.samples(64);
                    let i = ((t * 64.0) as usize).min(63);
                    let (c, n) = (pts[i].0, pts[i + 1].0);
                    let (tx, ty) = (n.x - c.x, n.y - c.y);
                    let tl = tx.hypot(ty).max(1e-9);
                    let side = self.sign();
                    let off = s.width_mm / 2.0 * s.profile.width_at(pts[i].1) + r * 0.5;
                    Mm::new(c.x - ty / tl * off * side, c.y + tx / tl * off * side)
                } else {
                    Mm::new(
                        self.uniform(20.0, PAPER_MM.0 - 20.0),
                        self.uniform(20.0, PAPER_MM.1 - 20.0),
                    )
                };
                let ink = clear_of_ink(p, plan);
                let ok_ink = if touches {
                    ink > 0.1 * r && ink < 0.9 * r
                } else {
                    ink > r + 5.0
                };
                let ok_drops = placed.iter().all(|&(q, rq)| q.dist(p) > r + rq + 5.0);
                let on_sheet = p.x > r + 8.0
                    && p.x < PAPER_MM.0 - r - 8.0
                    && p.y > r + 8.0
                    && p.y < PAPER_MM.1 - r - 8.0;
                if ok_ink && ok_drops && on_sheet {
                    at = Some(p);
                    break;
                }
            }
            let Some(p) = at else { continue };
            placed.push((p, r));
            let density = self.uniform(0.7, 0.95);
            plan.drops.push(DropPlan {
                stroke: Stroke {
                    path: [p, p, p, p],
                    width_mm: diameter,
                    profile: Profile::Line,
                    density,
                    dryness: 0.0,
                    seed: self.rng.random::<u32>() ^ k as u32,
                    tool: Tool::Drop,
                    tint: INK_TINT,
                },
                element,
                at: self.uniform(0.1, 0.9),
                touches: touches.then_some(element),
            });
        }
    }

    fn inscription(&mut self, plan: &mut Plan) {
        let (pw, ph) = PAPER_MM;
        // The plant's ink, sampled along its strokes, with each sample's half width.
        let ink: Vec<(Mm, f64)> = plan
            .elements
            .iter()
            .flat_map(|e| &e.strokes)
            .flat_map(|s| {
                s.samples(48)
                    .into_iter()
                    .map(|(p, t)| (p, s.width_mm * 0.5 * s.profile.width_at(t)))
            })
            .collect();
        let strokes = self.rng.random_range(2..=5usize);
        let lengths: Vec<f64> = (0..strokes).map(|_| self.uniform(5.0, 15.0)).collect();
        let gaps: Vec<f64> = (0..strokes).map(|_| self.uniform(2.5, 5.0)).collect();
        let seal = self.uniform(10.0, 20.0);
        let seal_gap = self.uniform(3.0, 8.0);
        let density = self.uniform(0.78, 0.95);
        let width = self.uniform(1.8, 3.2);
        // Each stroke's vertical extent in the column: a vertical stroke its length, others
        // less (the extent is found from the drawn stroke below, this only sizes the column).
        let column_h: f64 = lengths
            .iter()
            .zip(&gaps)
            .map(|(l, g)| l + g + width)
            .sum::<f64>()
            + seal_gap
            + seal;
        let column_w = seal.max(16.0);
        let margin = self.uniform(14.0, 30.0);
        // The corner whose column lies farthest from the plant's ink.
        let corners = [
            (margin, margin),
            (pw - margin - column_w, margin),
            (margin, ph - margin - column_h),
            (pw - margin - column_w, ph - margin - column_h),
        ];
        let clearance = |(x, y): (f64, f64)| {
            ink.iter()
                .map(|(p, r)| {
                    let dx = (x - p.x).max(p.x - x - column_w).max(0.0);
                    let dy = (y - p.y).max(p.y - y - column_h).max(0.0);
                    dx.hypot(dy) - r
                })
                .fold(f64::MAX, f64::min)
        };
        let free: Vec<(f64, f64)> = corners
            .iter()
            .copied()
            .filter(|c| clearance(*c) > 18.0)
            .collect();
        let (x0, y0) = if free.is_empty() {
            corners
                .iter()
                .copied()
                .max_by(|a, b| clearance(*a).total_cmp(&clearance(*b)))
                .expect("four corners")
        } else {
            free[self.rng.random_range(0..free.len())]
        };
        let cx = x0 + column_w / 2.0;
        let mut y = y0;
        for (l, g) in lengths.iter().zip(&gaps) {
            // Across, down, or slanting, as the strokes of a character go.
            let ang: f64 = match self.rng.random_range(0..3) {
                0 => self.jitter(0.25),
                1 => std::f64::consts::FRAC_PI_2 + self.jitter(0.2),
                _ => 0.8 * self.sign() + self.jitter(0.2),
            };
            let (dx, dy) = (l * ang.cos(), l * ang.sin().abs());
            let a = Mm::new(cx - dx / 2.0 + self.jitter(1.5), y);
            let b = Mm::new(a.x + dx, y + dy);
            let bend = self.jitter(1.5);
            let mut s = self.stroke(a, b, bend, width, Profile::Line, density);
            s.dryness = self.uniform(0.0, 0.4);
            plan.elements.push(ElementPlan {
                kind: "signature",
                strokes: vec![s],
                pale: false,
                role: Role::Text,
            });
            y += dy + width + g;
        }
        // The seal, below the signature, in red paste: RGB about (190, 40, 40), each channel
        // drawn over a wide range; its exponents are such that the paste at its density gives
        // that colour on white paper.
        let centre = Mm::new(cx + self.jitter(2.0), y + seal_gap + seal / 2.0);
        let rgb = [
            self.uniform(160.0, 215.0),
            self.uniform(22.0, 70.0),
            self.uniform(22.0, 65.0),
        ];
        let paste = self.uniform(0.8, 0.92);
        let lost = (1.0 - paste).ln();
        let tint = [rgb[2], rgb[1], rgb[0]].map(|c| ((c / 245.0).ln() / lost) as f32);
        let turn = self.jitter(0.08);
        let (dx, dy) = (0.5 * turn.cos(), 0.5 * turn.sin());
        let round = self.rng.random_bool(0.4);
        plan.elements.push(ElementPlan {
            kind: "seal",
            strokes: vec![Stroke {
                path: [
                    Mm::new(centre.x - dx, centre.y - dy),
                    Mm::new(centre.x - dx / 3.0, centre.y - dy / 3.0),
                    Mm::new(centre.x + dx / 3.0, centre.y + dy / 3.0),
                    Mm::new(centre.x + dx, centre.y + dy),
                ],
                width_mm: seal,
                profile: Profile::Stalk,
                density: paste,
                dryness: 0.0,
                seed: self.rng.random(),
                tool: Tool::Seal { round },
                tint,
            }],
            pale: false,
            role: Role::Seal,
        });
    }

    /// A leaf painted in two strokes: the second picks up where the first ends and turns.
    fn turning_leaf(&mut self, base: Mm, mid: Mm, tip: Mm, bend: f64, width: f64) -> ElementPlan {
        let first = self.stroke(base, mid, bend, width, Profile::Leaf, 0.9);
        let (dx, dy) = (tip.x - mid.x, tip.y - mid.y);
        let l = dx.hypot(dy).max(1e-9);
        // Start a little back along the first stroke so the two overlap, as a brush would.
        let start = Mm::new(mid.x - dx / l * 4.0, mid.y - dy / l * 4.0);
        let second = self.stroke(start, tip, -bend * 0.6, width * 0.9, Profile::Leaf, 0.88);
        ElementPlan {
            kind: "leaf",
            strokes: vec![first, second],
            pale: false,
            role: Role::Plant,
        }
    }

    fn orchid(&mut self, plan: &mut Plan) {
        let base = self.near(Mm::new(150.0, 362.0), 6.0);
        plan.anchor = base;
        let b = |s: &mut Self| s.near(base, 2.5);
        let mut els = Vec::new();
        let (p, q) = (b(self), self.near(Mm::new(42.0, 118.0), 10.0));
        let s = self.stroke(p, q, 38.0, 10.0, Profile::Leaf, 0.9);
        els.push(Self::one("leaf", s));
        let (p, q) = (b(self), self.near(Mm::new(268.0, 96.0), 10.0));
        let s = self.stroke(p, q, -36.0, 9.0, Profile::Leaf, 0.88);
        els.push(Self::one("leaf", s));
        // A turning leaf that crosses the first one.
        let p = b(self);
        let (m, t) = (
            self.near(Mm::new(112.0, 214.0), 6.0),
            self.near(Mm::new(196.0, 158.0), 8.0),
        );
        els.push(self.turning_leaf(p, m, t, 14.0, 10.0));
        let (p, q) = (b(self), self.near(Mm::new(232.0, 238.0), 8.0));
        let s = self.stroke(p, q, -18.0, 9.0, Profile::Leaf, 0.86);
        els.push(Self::one("leaf", s));
        let p = b(self);
        let (m, t) = (
            self.near(Mm::new(176.0, 252.0), 6.0),
            self.near(Mm::new(108.0, 176.0), 8.0),
        );
        els.push(self.turning_leaf(p, m, t, -10.0, 9.0));
        let (p, q) = (b(self), self.near(Mm::new(84.0, 276.0), 8.0));
        let s = self.stroke(p, q, 12.0, 8.0, Profile::Leaf, 0.9);
        els.push(Self::one("leaf", s));
        // A pale stem rising to a flower of three petals.
        let head = self.near(Mm::new(168.0, 112.0), 6.0);
        let p = b(self);
        let s = self.stroke(
            p,
            Mm::new(head.x, head.y + 14.0),
            -8.0,
            3.2,
            Profile::Line,
            0.42,
        );
        els.push(Self::one("stem", s));
        for (i, ang) in [-2.2f64, -1.3, -0.3].iter().enumerate() {
            let a = ang + self.jitter(0.15);
            let from = Mm::new(head.x + 4.0 * a.cos(), head.y + 4.0 * a.sin());
            let len = 30.0 + self.jitter(4.0) + 4.0 * i as f64;
            let to = Mm::new(head.x + len * a.cos(), head.y + len * a.sin());
            let s = self.stroke(from, to, 4.0, 13.0, Profile::Petal, 0.55);
            els.push(Self::one("petal", s));
        }
        plan.elements = els;
    }

    fn bamboo(&mut self, plan: &mut Plan) {
        plan.hand.sleeve = [38.0, 34.0, 32.0];
        plan.hand.shadow_strength = 0.62;
        plan.hand.shadow_dir = (-0.5, 0.3);
        let mut els = Vec::new();
        let x0 = 118.0 + self.jitter(8.0);
        let mut y = 392.0;
        let mut knots = Vec::new();
        for i in 0..4 {
            let len = 84.0 + self.jitter(6.0) - 4.0 * f64::from(i);
            let lean = 3.0 + self.jitter(1.5);
            let a = Mm::new(x0 + lean * f64::from(i), y);
            let b = Mm::new(x0 + lean * (f64::from(i) + 1.0), y - len);
            let bend = self.jitter(2.0);
            let s = self.stroke(a, b, bend, 14.0, Profile::Stalk, 0.84);
            els.push(Self::one("stalk", s));
            // The next segment starts just above this one's swollen end, touching it.
            y -= len + 1.2;
            knots.push(b);
        }
        plan.anchor = Mm::new(x0, 392.0);
        // Two dark clusters of crossing leaves, hung from twigs at two knots.
        for (k, (dir, angles)) in [(1.0, [-0.9f64, -0.35, 0.25]), (-1.0, [-2.3, -2.9, 2.8])]
            .iter()
            .enumerate()
        {
            let knot = knots[1 + k];
            let twig_end = Mm::new(
                knot.x + dir * (48.0 + self.jitter(6.0)),
                knot.y - 22.0 + self.jitter(5.0),
            );
            let twig = self.stroke(
                Mm::new(knot.x + dir * 5.0, knot.y + 2.0),
                twig_end,
                dir * 5.0,
                3.0,
                Profile::Line,
                0.8,
            );
            els.push(Self::one("stem", twig));
            for ang in angles {
                let a = ang + self.jitter(0.12);
                let len = 78.0 + self.jitter(14.0);
                let from = self.near(twig_end, 3.0);
                let to = Mm::new(from.x + len * a.cos(), from.y + len * a.sin());
                let bend = 10.0 * self.sign();
                let s = self.stroke(from, to, bend, 13.0, Profile::Leaf, 0.88);
                els.push(Self::one("leaf", s));
            }
        }
        // Pale leaves behind, crossing the stalk.
        let hub = self.near(Mm::new(190.0, 250.0), 8.0);
        for ang in [-0.6f64, 0.2, 2.6] {
            let a = ang + self.jitter(0.15);
            let len = 72.0 + self.jitter(10.0);
            let to = Mm::new(hub.x + len * a.cos(), hub.y + len * a.sin());
            let (from, bend) = (self.near(hub, 3.0), 8.0 * self.sign());
            let s = self.stroke(from, to, bend, 12.0, Profile::Leaf, 0.3);
            els.push(Self::one("leaf", s));
        }
        plan.elements = els;
    }

    fn flower(&mut self, plan: &mut Plan) {
        let head = self.near(Mm::new(150.0, 135.0), 8.0);
        let mut els = Vec::new();
        let turn = self.uniform(0.0, 1.0);
        // Seven broad wash petals: neighbours overlap, darker where they do.
        for i in 0..7 {
            let a = turn + f64::from(i) * std::f64::consts::TAU / 7.0 + self.jitter(0.1);
            let from = Mm::new(head.x + 5.0 * a.cos(), head.y + 5.0 * a.sin());
            let len = 50.0 + self.jitter(6.0);
            let to = Mm::new(head.x + len * a.cos(), head.y + len * a.sin());
            let s = self.stroke(from, to, 3.0, 34.0, Profile::Petal, 0.48);
            els.push(Self::one("petal", s));
        }
        let bottom = self.near(Mm::new(150.0, 388.0), 5.0);
        plan.anchor = bottom;
        let s = self.stroke(
            Mm::new(head.x, head.y + 40.0),
            bottom,
            12.0,
            4.5,
            Profile::Line,
            0.82,
        );
        els.push(Self::one("stem", s));
        for (dir, y) in [(-1.0, 300.0), (1.0, 270.0)] {
            let from = Mm::new(bottom.x + self.jitter(3.0), y + self.jitter(8.0));
            let to = Mm::new(
                from.x + dir * (95.0 + self.jitter(10.0)),
                from.y - 55.0 + self.jitter(10.0),
            );
            let s = self.stroke(from, to, -dir * 16.0, 16.0, Profile::Leaf, 0.78);
            els.push(Self::one("leaf", s));
        }
        // The painter hovers over the finished flower and over the first leaf.
        plan.timing.hovers = vec![
            (6, 1.6, head),
            (8, 1.2, self.near(Mm::new(100.0, 280.0), 10.0)),
        ];
        plan.elements = els;
    }

    /// A wide webcam at 1280×720: barrel distortion up to about 2 % of the width at the
    /// corners, auto exposure with a lag, mains flicker, heavy compression.
    fn webcam(&mut self, plan: &mut Plan) {
        plan.camera.width = 1280;
        plan.camera.height = 720;
        plan.fps = [15.0, 24.0, 25.0, 30.0][self.rng.random_range(0..4)];
        plan.camera.lens = Some(crate::scene::Lens {
            k1: -self.uniform(0.04, 0.11),
            k2: self.uniform(-0.01, 0.02),
        });
        plan.camera.exposure = Some(self.exposure(plan.fps));
        plan.camera.jpeg_quality = Some(self.rng.random_range(30..=50));
    }

    /// Auto exposure and white balance that chase the sleeve, and flicker.
    fn exposure(&mut self, fps: f64) -> Exposure {
        // 100 Hz (50 Hz mains) or 120 Hz light, aliased by the frame rate.
        let mains = if self.rng.random_bool(0.5) {
            100.0
        } else {
            120.0
        };
        let alias = (mains - (mains / fps).round() * fps).abs();
        Exposure {
            amount: self.uniform(0.15, 0.3),
            full_cover: self.uniform(0.12, 0.25),
            lag_s: self.uniform(0.6, 1.5),
            white_balance: self.uniform(0.1, 0.4),
            flicker: self.uniform(0.005, 0.025),
            flicker_hz: alias.max(0.5),
        }
    }

    /// The sheet slides and turns under the resting hand while three or four elements are
    /// painted: a few pixels and up to a degree over the capture, at a size and rate drawn
    /// per seed, with auto exposure and compression.
    fn drift(&mut self, plan: &mut Plan) {
        let sizes = [
            (640, 480),
            (800, 600),
            (960, 540),
            (1280, 720),
            (1920, 1080),
        ];
        let (w, h) = sizes[self.rng.random_range(0..sizes.len())];
        plan.camera.width = w;
        plan.camera.height = h;
        plan.fps = self.uniform(10.0, 60.0).round();
        plan.camera.exposure = Some(self.exposure(plan.fps));
        plan.camera.jpeg_quality = Some(self.rng.random_range(35..=60));
        let n = plan.elements.len();
        let episodes = self.rng.random_range(3..=4);
        let mut chosen: Vec<(usize, usize)> = Vec::new();
        while chosen.len() < episodes {
            // Each slide lasts two to four elements, all of them painted.
            let span = self.rng.random_range(2..=4);
            let e = self.rng.random_range(0..=n - span);
            if !chosen.iter().any(|c| c.0 == e) {
                chosen.push((e, span));
            }
        }
        chosen.sort_unstable();
        let total_turn = self.uniform(0.3, 1.0) * self.sign();
        let scale = plan.camera.scale();
        plan.camera.drift = chosen
            .into_iter()
            .map(|(element, elements)| Drift {
                element,
                elements,
                dx: self.jitter(2.5) * scale,
                dy: self.jitter(2.5) * scale,
                turn_deg: total_turn / episodes as f64 * self.uniform(0.5, 1.5),
            })
            .collect();
    }

    /// A large character of five strokes laid out like 永 and painted in its order: the dot,
    /// the vertical with its hook flicked up to the left, the horizontal turning into a
    /// left-falling sweep, the short left-falling stroke on the right and the long
    /// right-falling one. Its size, place and every control point vary by seed.
    fn yong(&mut self, plan: &mut Plan) {
        plan.hand.sleeve = [70.0, 60.0, 55.0];
        plan.timing.travel = 0.35;
        plan.timing.dip = 0.25;
        plan.timing.speed = 200.0;
        let c = self.near(Mm::new(150.0, 195.0), 10.0);
        let k = self.uniform(1.1, 1.5);
        // Control points relative to the centre (before scaling), and width.
        let strokes: [([(f64, f64); 4], f64); 5] = [
            (
                [(-8.0, -92.0), (-3.0, -88.0), (2.0, -80.0), (6.0, -72.0)],
                12.0,
            ),
            (
                [(10.0, -66.0), (13.0, 20.0), (16.0, 94.0), (-14.0, 72.0)],
                10.0,
            ),
            (
                [
                    (-66.0, -26.0),
                    (-22.0, -30.0),
                    (-16.0, -14.0),
                    (-74.0, 44.0),
                ],
                9.0,
            ),
            (
                [(64.0, -46.0), (48.0, -30.0), (34.0, -16.0), (20.0, -4.0)],
                9.0,
            ),
            (
                [(22.0, -2.0), (40.0, 26.0), (60.0, 58.0), (88.0, 78.0)],
                11.0,
            ),
        ];
        let mut els = Vec::new();
        for (pts, width) in strokes {
            let path = pts.map(|(x, y)| self.near(Mm::new(c.x + k * x, c.y + k * y), 3.0));
            let mut s = self.stroke(path[0], path[3], 0.0, width, Profile::Line, 0.9);
            s.path = path;
            els.push(Self::one("stroke", s));
        }
        plan.anchor = Mm::new(150.0, 380.0);
        plan.elements = els;
    }

    fn calligraphy(&mut self, plan: &mut Plan) {
        plan.hand.sleeve = [70.0, 60.0, 55.0];
        plan.timing.travel = 0.35;
        plan.timing.dip = 0.25;
        plan.timing.speed = 240.0;
        let mut els = Vec::new();
        // Two characters stacked, each a few crossing horizontals, verticals and sweeps.
        for (cx, cy) in [(150.0, 110.0), (150.0, 270.0)] {
            let c = self.near(Mm::new(cx, cy), 6.0);
            let strokes: [(f64, f64, f64, f64, f64); 6] = [
                (-60.0, -35.0, 60.0, -40.0, 4.0),
                (-50.0, 5.0, 55.0, 0.0, -3.0),
                (-5.0, -70.0, 2.0, 70.0, 3.0),
                (-45.0, -60.0, -20.0, 60.0, 8.0),
                (50.0, -55.0, -40.0, 65.0, -10.0),
                (-65.0, 45.0, 65.0, 50.0, 5.0),
            ];
            for (x1, y1, x2, y2, bend) in strokes {
                let a = self.near(Mm::new(c.x + x1, c.y + y1), 4.0);
                let b = self.near(Mm::new(c.x + x2, c.y + y2), 4.0);
                let s = self.stroke(a, b, bend, 8.5, Profile::Line, 0.9);
                els.push(Self::one("stroke", s));
            }
        }
        plan.anchor = Mm::new(150.0, 380.0);
        plan.elements = els;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_plans_and_the_same_seed_plans_the_same() {
        for p in PRESETS {
            let a = plan(p.name, 7).unwrap();
            let b = plan(p.name, 7).unwrap();
            assert!(!a.elements.is_empty(), "{}", p.name);
            let paths = |pl: &Plan| -> Vec<[Mm; 4]> {
                pl.elements
                    .iter()
                    .flat_map(|e| e.strokes.iter().map(|s| s.path))
                    .collect()
            };
            assert_eq!(paths(&a), paths(&b), "{}", p.name);
            assert_ne!(paths(&a), paths(&plan(p.name, 8).unwrap()), "{}", p.name);
        }
    }

    #[test]
    fn a_signed_plan_ends_with_small_text_strokes_and_a_red_seal_of_its_size() {
        for seed in 0..6 {
            let p = plan("signed", seed).unwrap();
            let roles: Vec<Role> = p.elements.iter().map(|e| e.role).collect();
            let text = roles.iter().filter(|r| **r == Role::Text).count();
            assert!((2..=5).contains(&text), "seed {seed}: {roles:?}");
            assert_eq!(roles.last(), Some(&Role::Seal), "seed {seed}");
            let first = roles.iter().position(|r| *r != Role::Plant).unwrap();
            assert!(
                roles[first..].iter().all(|r| *r != Role::Plant),
                "seed {seed}"
            );
            for e in &p.elements[first..] {
                let s = &e.strokes[0];
                if e.role == Role::Text {
                    assert!(
                        (5.0..=16.0).contains(&s.length_mm()),
                        "seed {seed}: {}",
                        s.length_mm()
                    );
                } else {
                    assert!((10.0..=20.0).contains(&s.width_mm), "seed {seed}");
                    // Red passes, green and blue are absorbed.
                    assert!(
                        s.tint[2] < 0.4 && s.tint[0] > 0.7 && s.tint[1] > 0.7,
                        "{:?}",
                        s.tint
                    );
                }
            }
        }
        // The knob signs another preset the same way.
        let mut p = plan("flower", 2).unwrap();
        let n = p.elements.len();
        sign(&mut p);
        assert!(p.elements.len() >= n + 3);
        assert_eq!(p.elements.last().unwrap().role, Role::Seal);
    }

    #[test]
    fn splatter_lands_drops_of_2_to_10_mm_on_bare_paper_or_on_a_leafs_edge() {
        let (mut bare, mut touching) = (0, 0);
        for seed in 1..=12 {
            let p = plan("splatter", seed).unwrap();
            assert!(
                (2..=8).contains(&p.drops.len()),
                "seed {seed}: {}",
                p.drops.len()
            );
            let ink = |at: Mm| {
                p.elements
                    .iter()
                    .flat_map(|e| &e.strokes)
                    .map(|s| s.clearance(at))
                    .fold(f64::INFINITY, f64::min)
            };
            for d in &p.drops {
                let r = d.stroke.width_mm / 2.0;
                assert!((1.0..=5.0).contains(&r), "{r}");
                assert_eq!(d.stroke.tool, Tool::Drop);
                let c = d.stroke.bezier(0.5);
                match d.touches {
                    None => {
                        bare += 1;
                        assert!(
                            ink(c) > r + 5.0,
                            "seed {seed}: a bare drop {} mm from ink",
                            ink(c)
                        );
                    }
                    Some(e) => {
                        touching += 1;
                        assert_eq!(e, d.element);
                        assert!(ink(c) < r, "seed {seed}: a touching drop clear of the ink");
                    }
                }
            }
        }
        assert!(
            bare > 30 && touching > 3,
            "{bare} bare, {touching} touching"
        );
    }

    #[test]
    fn unknown_preset_has_no_plan() {
        assert!(plan("tulip", 1).is_none());
    }

    #[test]
    fn strokes_stay_on_the_paper() {
        for p in PRESETS {
            for seed in 0..5 {
                let pl = plan(p.name, seed).unwrap();
                for s in pl.elements.iter().flat_map(|e| &e.strokes) {
                    for i in 0..=20 {
                        let q = s.bezier(f64::from(i) / 20.0);
                        let m = s.width_mm;
                        assert!(
                            q.x > m / 2.0
                                && q.x < PAPER_MM.0 - m / 2.0
                                && q.y > m / 2.0
                                && q.y < PAPER_MM.1 - m / 2.0,
                            "{} seed {seed}: {q:?}",
                            p.name
                        );
                    }
                }
            }
        }
    }
}
