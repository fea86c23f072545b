//! Plants in metres, shared by both exporters: each element's mesh (its ink's shape, see
//! [`shape`](super::shape)) placed around its plant's anchor and layered by painting order; what
//! each element grows from and where it attaches; its stiffness, a cosine along its own length
//! from the attachment to its tip; and a camera that frames the scan (one plant) or the whole
//! scene. The Blender script and the glTF file are two drawings of this one model.

use std::f64::consts::FRAC_PI_2;

use super::shape::Shape;
use super::source::{MAX_TEXTURE_SIDE, Source};
use super::wind::Wind;

/// Depth between two painting-order layers, as a share of the plant's height (1 mm on a
/// 0.5 m plant): far more than any depth buffer resolves, too little for the eye to see.
const LAYER_GAP: f64 = 1.0 / 500.0;

/// A mesh cell's target size, as a share of the plant's height (8 mm on a 0.5 m plant): fine
/// enough that a bent tip is smooth.
const CELL: f64 = 1.0 / 64.0;

/// An element whose end lies this close to the anchor (share of the plant's height) grows
/// from it.
const ROOT_RADIUS: f64 = 0.1;
/// Else an element grows from the element nearer the root that its end lies nearest, within
/// this share of the plant's height: a petal painted a little apart from its stalk must still
/// move with it. Beyond it, it hangs from the anchor.
const FLOAT_RADIUS: f64 = 0.2;

/// The camera's lens and sensor (a normal 50 mm lens on a 36 mm sensor), for composed scenes.
pub const LENS_MM: f64 = 50.0;
pub const SENSOR_MM: f64 = 36.0;

/// A composed scene's rendered picture: its long side, pixels.
const LONG_SIDE: u32 = 1280;

/// How far a composed scene's framing reaches past the plants' edges.
const MARGIN: f64 = 1.12;

/// The paper's stiffness (section 5, figure 12): a cosine from 1 at `distance` 0 to 0 at
/// `reach`, and 0 beyond. [`Element::stiffness`] measures the distance along the element;
/// the paper measured it in a straight line from the plant's anchor.
#[must_use]
pub fn stiffness(distance: f64, reach: f64) -> f64 {
    if reach <= 0.0 {
        return 1.0;
    }
    (FRAC_PI_2 * (distance / reach).clamp(0.0, 1.0)).cos()
}

/// How a scene is framed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Framing {
    /// Orthographic, from the front, exactly the first plant's scan: at rest the render is the
    /// painting.
    Scan,
    /// In perspective, every plant of a composed scene.
    Fit,
}

/// What to do with an inscription (a signature or seal).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Inscriptions {
    /// Leave it out of the scene.
    #[default]
    Omit,
    /// Put it in the scene as a flat decal where it was painted, apart from the plant (it does
    /// not sway).
    Decal,
}

/// A scene: plants standing in the world, their textures, and the wind.
#[derive(Clone, Debug)]
pub struct Scene {
    pub name: String,
    pub wind: Wind,
    pub framing: Framing,
    pub sources: Vec<Source>,
    /// Every texture once: `(source, element)` indices; clones share them.
    pub textures: Vec<(usize, usize)>,
    pub plants: Vec<Plant>,
}

/// One plant standing in the world.
#[derive(Clone, Debug)]
pub struct Plant {
    pub name: String,
    /// Index into [`Scene::sources`].
    pub source: usize,
    /// Where the anchor stands, metres, in the world: x to the right, y away from the viewer,
    /// z up.
    pub location: [f64; 3],
    /// Turn about the vertical, radians, counter-clockwise seen from above.
    pub yaw: f64,
    /// Ink extent top to bottom, metres.
    pub height_m: f64,
    /// Painted the other way round (flipped left to right).
    pub mirror: bool,
    /// Distance from the anchor to the farthest ink, metres (the paper's stiffness reaches 0
    /// there).
    pub reach_m: f64,
    /// The scan's rectangle in the plant's frame, lower-left and upper-right corners.
    pub scan_rect: [[f64; 2]; 2],
    /// In painting order; parents come before their children in [`Plant::growth`].
    pub elements: Vec<Element>,
    /// Indices into `elements`, each element after the one it grows from.
    pub growth: Vec<usize>,
    /// Inscriptions kept as flat decals.
    pub decals: Vec<Element>,
}

/// One element in its plant's frame: metres from the anchor, x to the right, y up, z towards
/// the viewer.
#[derive(Clone, Debug)]
pub struct Element {
    /// Index into the source's elements.
    pub source: usize,
    /// Index into [`Scene::textures`].
    pub texture: usize,
    /// The crop's box before the tilt.
    pub min: [f64; 2],
    pub max: [f64; 2],
    /// Towards the viewer: later painting order lies in front.
    pub depth: f64,
    /// Turn about the anchor in the painting's plane, radians, counter-clockwise as seen.
    pub tilt: f64,
    /// Distance from the anchor to the middle of the element's ink, metres.
    pub centre_m: f64,
    /// Texture u runs right to left (the plant is mirrored).
    pub flip_u: bool,
    /// The mesh, after the tilt.
    pub shape: Shape,
    /// The vertex where it attaches: its midline's end nearest what it grows from.
    pub attach: usize,
    /// What it grows from: `None` for the anchor, else an index into [`Plant::elements`] and
    /// the triangle of that element's vertices it hangs from.
    pub parent: Option<(usize, [u32; 3])>,
    /// Per vertex, the distance along the element from its attachment, metres.
    pub along: Vec<f64>,
    /// The element's length: the farthest inked vertex along it.
    pub length_m: f64,
    /// Its mean width (inked area over length), metres: long thin leaves droop.
    pub width_m: f64,
}

impl Element {
    /// Where it attaches, in the plant's frame.
    #[must_use]
    pub fn pivot(&self) -> [f64; 2] {
        self.shape.verts[self.attach]
    }

    /// Vertex `v`'s stiffness: a cosine from 1 at the attachment to 0 at the tip, along the
    /// element.
    #[must_use]
    pub fn stiffness(&self, v: usize) -> f64 {
        stiffness(self.along[v], self.length_m)
    }

    /// How slender it is: length over mean width.
    #[must_use]
    pub fn slenderness(&self) -> f64 {
        self.length_m / self.width_m.max(1e-9)
    }

    /// The quad's centre after the tilt, in the plant's frame `(x, y)`.
    #[must_use]
    pub fn centre(&self) -> [f64; 2] {
        let c = [
            f64::midpoint(self.min[0], self.max[0]),
            f64::midpoint(self.min[1], self.max[1]),
        ];
        rotate(c, self.tilt)
    }

    /// Width and height, metres.
    #[must_use]
    pub fn size(&self) -> [f64; 2] {
        [self.max[0] - self.min[0], self.max[1] - self.min[1]]
    }
}

/// Turns `p` about the origin by `a` radians, counter-clockwise.
#[must_use]
pub fn rotate(p: [f64; 2], a: f64) -> [f64; 2] {
    let (s, c) = a.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// How to stand one plant from a source.
#[derive(Clone, Debug)]
pub struct PlantSpec {
    pub name: String,
    pub location: [f64; 3],
    pub yaw: f64,
    pub height_m: f64,
    pub mirror: bool,
    /// Per source element: whether it is in this plant.
    pub include: Vec<bool>,
    /// Per source element: its tilt about the anchor, radians.
    pub tilts: Vec<f64>,
    /// Inscriptions as decals, or left out.
    pub inscriptions: Inscriptions,
}

impl PlantSpec {
    /// The whole plant (its plant elements; inscriptions left out), upright at the origin,
    /// `height_m` tall.
    #[must_use]
    pub fn whole(source: &Source, height_m: f64) -> Self {
        let n = source.elements.len();
        Self {
            name: source.name.clone(),
            location: [0.0; 3],
            yaw: 0.0,
            height_m,
            mirror: false,
            include: source
                .elements
                .iter()
                .map(|e| e.entry.role == crate::scene::Role::Plant)
                .collect(),
            tilts: vec![0.0; n],
            inscriptions: Inscriptions::Omit,
        }
    }
}

impl Scene {
    /// An empty scene.
    #[must_use]
    pub fn new(name: &str, wind: Wind, framing: Framing) -> Self {
        Self {
            name: name.to_owned(),
            wind,
            framing,
            sources: Vec::new(),
            textures: Vec::new(),
            plants: Vec::new(),
        }
    }

    /// Adds a source; returns its index.
    pub fn add_source(&mut self, source: Source) -> usize {
        self.sources.push(source);
        self.sources.len() - 1
    }

    /// Stands a plant from source `s` as `spec` says: its plant elements (those `include`d
    /// whose role is plant) and, as decals if asked, its inscriptions.
    pub fn add_plant(&mut self, s: usize, spec: &PlantSpec) {
        let role = |k: usize| self.sources[s].elements[k].entry.role;
        let mut order: Vec<usize> = (0..self.sources[s].elements.len())
            .filter(|&k| spec.include.get(k).copied().unwrap_or(true))
            .filter(|&k| role(k) == crate::scene::Role::Plant)
            .collect();
        order.sort_by_key(|&k| {
            let e = &self.sources[s].elements[k].entry;
            (e.order, e.id)
        });
        let decal_ids: Vec<usize> = if spec.inscriptions == Inscriptions::Decal {
            (0..self.sources[s].elements.len())
                .filter(|&k| role(k) != crate::scene::Role::Plant)
                .collect()
        } else {
            Vec::new()
        };
        let textures: Vec<usize> = order.iter().map(|&k| self.texture(s, k)).collect();
        let decal_textures: Vec<usize> = decal_ids.iter().map(|&k| self.texture(s, k)).collect();
        let src = &self.sources[s];
        let scan_w = f64::from(src.config.scan.width);
        let scan_h = f64::from(src.config.scan.height);
        let mpp = spec.height_m / src.extent_px();
        let (ax, ay) = (src.config.anchor.x * scan_w, src.config.anchor.y * scan_h);
        let sign = if spec.mirror { -1.0 } else { 1.0 };
        // A point normalised to the scan, in the plant's frame (metres, y up).
        let to_m = |u: f64, v: f64| [sign * (u * scan_w - ax) * mpp, (ay - v * scan_h) * mpp];
        let reach_m = order
            .iter()
            .flat_map(|&k| src.elements[k].ink.iter())
            .map(|&[u, v]| dist(to_m(u, v), [0.0, 0.0]))
            .fold(0.0, f64::max);
        let cell = spec.height_m * CELL;
        let place = |k: usize, texture: usize, rank: usize| {
            let e = &src.elements[k];
            let a = to_m(e.bbox.x, e.bbox.y + e.bbox.height);
            let b = to_m(e.bbox.x + e.bbox.width, e.bbox.y);
            let (min, max) = ([a[0].min(b[0]), a[1]], [a[0].max(b[0]), b[1]]);
            let n = e.ink.len().max(1) as f64;
            let mean = e.ink.iter().fold([0.0, 0.0], |m, &[u, v]| {
                let p = to_m(u, v);
                [m[0] + p[0] / n, m[1] + p[1] / n]
            });
            let tilt = spec.tilts.get(k).copied().unwrap_or(0.0);
            let mut shape = Shape::over(&e.texture, min, max, cell, spec.mirror);
            for v in &mut shape.verts {
                *v = rotate(*v, tilt);
            }
            Element {
                source: k,
                texture,
                min,
                max,
                depth: rank as f64 * LAYER_GAP * spec.height_m,
                tilt,
                centre_m: dist(rotate(mean, tilt), [0.0, 0.0]),
                flip_u: spec.mirror,
                along: vec![0.0; shape.verts.len()],
                shape,
                attach: 0,
                parent: None,
                length_m: 0.0,
                width_m: 0.0,
            }
        };
        let mut elements: Vec<Element> = order
            .iter()
            .enumerate()
            .map(|(rank, &k)| place(k, textures[rank], rank))
            .collect();
        let growth = grow(&mut elements, spec.height_m);
        // Inscriptions lie behind the plant, on the paper.
        let decals = decal_ids
            .iter()
            .zip(&decal_textures)
            .map(|(&k, &t)| {
                let mut d = place(k, t, 0);
                d.depth = -LAYER_GAP * spec.height_m;
                d
            })
            .collect();
        let corner = |u: f64, v: f64| to_m(u, v);
        let (c0, c1) = (corner(0.0, 1.0), corner(1.0, 0.0));
        self.plants.push(Plant {
            name: spec.name.clone(),
            source: s,
            location: spec.location,
            yaw: spec.yaw,
            height_m: spec.height_m,
            mirror: spec.mirror,
            reach_m,
            scan_rect: [[c0[0].min(c1[0]), c0[1]], [c0[0].max(c1[0]), c1[1]]],
            elements,
            growth,
            decals,
        });
    }

    fn texture(&mut self, s: usize, k: usize) -> usize {
        if let Some(i) = self.textures.iter().position(|&t| t == (s, k)) {
            return i;
        }
        self.textures.push((s, k));
        self.textures.len() - 1
    }

    /// A texture's file name, unique in the scene.
    #[must_use]
    pub fn texture_name(&self, t: usize) -> String {
        let (s, k) = self.textures[t];
        let src = &self.sources[s];
        let id = src.elements[k].entry.id;
        if self.sources.len() == 1 {
            format!("element_{id:03}.png")
        } else {
            format!("{}_{s}_element_{id:03}.png", src.name)
        }
    }

    /// How many elements all plants hold.
    #[must_use]
    pub fn element_count(&self) -> usize {
        self.plants.iter().map(|p| p.elements.len()).sum()
    }

    /// The world position (x right, y away, z up) of a point `(x, y_up, z_towards_viewer)` of
    /// `plant`'s frame.
    #[must_use]
    pub fn world(plant: &Plant, p: [f64; 3]) -> [f64; 3] {
        let local = [p[0], -p[2], p[1]];
        let (s, c) = plant.yaw.sin_cos();
        [
            plant.location[0] + c * local[0] - s * local[1],
            plant.location[1] + s * local[0] + c * local[1],
            plant.location[2] + local[2],
        ]
    }

    /// Lower and upper corners of a box around every vertex of every plant, world metres.
    #[must_use]
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &self.plants {
            for e in p.elements.iter().chain(&p.decals) {
                for &[x, y] in &e.shape.verts {
                    let w = Self::world(p, [x, y, e.depth]);
                    for i in 0..3 {
                        lo[i] = lo[i].min(w[i]);
                        hi[i] = hi[i].max(w[i]);
                    }
                }
            }
        }
        if lo[0] > hi[0] {
            return ([-0.1, -0.1, 0.0], [0.1, 0.1, 0.2]);
        }
        (lo, hi)
    }

    /// The floor's height: the lowest vertex of any plant at rest, so nothing starts below it.
    #[must_use]
    pub fn floor_z(&self) -> f64 {
        self.bounds().0[2]
    }

    /// The camera: for [`Framing::Scan`], orthographic from the front, framing the first
    /// plant's scan exactly; for [`Framing::Fit`], in perspective, framing every plant. Both
    /// look away from the viewer, along +y.
    #[must_use]
    pub fn camera(&self) -> Camera {
        let (lo, hi) = self.bounds();
        if let (Framing::Scan, Some(p)) = (self.framing, self.plants.first()) {
            let [[x0, y0], [x1, y1]] = p.scan_rect;
            let a = Self::world(p, [x0, y0, 0.0]);
            let b = Self::world(p, [x1, y1, 0.0]);
            let (w, h) = ((x1 - x0).abs(), (y1 - y0).abs());
            let target = [
                f64::midpoint(a[0], b[0]),
                f64::midpoint(a[1], b[1]),
                f64::midpoint(a[2], b[2]),
            ];
            let dist = h.max(w) * 2.0;
            let scan = &self.sources[p.source].config.scan;
            let resolution = scan_resolution(scan.width, scan.height);
            return Camera {
                location: [target[0], lo[1].min(target[1]) - dist, target[2]],
                target,
                resolution,
                clip_start: dist / 100.0,
                clip_end: dist * 4.0 + (hi[1] - lo[1]) * 2.0,
                yfov: 0.0,
                ortho: Some([w, h]),
            };
        }
        let (w, h) = ((hi[0] - lo[0]).max(1e-3), (hi[2] - lo[2]).max(1e-3));
        let aspect = (w / h).clamp(0.5, 2.0);
        let resolution = if aspect < 1.0 {
            [even(f64::from(LONG_SIDE) * aspect), LONG_SIDE]
        } else {
            [LONG_SIDE, even(f64::from(LONG_SIDE) / aspect)]
        };
        // Blender fits the sensor to the longer side of the picture.
        let half = SENSOR_MM / 2.0 / LENS_MM;
        let ratio = f64::from(resolution[0]) / f64::from(resolution[1]);
        let (tan_x, tan_y) = if ratio >= 1.0 {
            (half, half / ratio)
        } else {
            (half * ratio, half)
        };
        let dist = (w / 2.0 * MARGIN / tan_x).max(h / 2.0 * MARGIN / tan_y);
        let target = [
            f64::midpoint(lo[0], hi[0]),
            f64::midpoint(lo[1], hi[1]),
            f64::midpoint(lo[2], hi[2]),
        ];
        Camera {
            location: [target[0], lo[1] - dist, target[2]],
            target,
            resolution,
            clip_start: (dist / 100.0).max(0.001),
            clip_end: dist * 10.0 + (hi[1] - lo[1]) * 2.0,
            yfov: 2.0 * tan_y.atan(),
            ortho: None,
        }
    }
}

/// Finds what each element grows from, where it attaches, and its distance along itself;
/// returns the order in which they grow (each after its parent). Elements are taken nearest
/// the anchor first, so a parent is always nearer the root than its children.
fn grow(elements: &mut [Element], height_m: f64) -> Vec<usize> {
    let ends: Vec<[usize; 2]> = elements.iter().map(|e| e.shape.ends()).collect();
    let root = |k: usize| {
        elements[k]
            .shape
            .verts
            .iter()
            .zip(&elements[k].shape.inked)
            .filter(|(_, i)| **i)
            .map(|(v, _)| dist(*v, [0.0, 0.0]))
            .fold(f64::INFINITY, f64::min)
    };
    let mut todo: Vec<usize> = (0..elements.len()).collect();
    todo.sort_by(|&a, &b| root(a).total_cmp(&root(b)));
    let mut placed: Vec<usize> = Vec::new();
    for &k in &todo {
        let at = |v: usize| elements[k].shape.verts[v];
        // An end at the root grows from the anchor (the end nearest it).
        let nearest_anchor = ends[k]
            .into_iter()
            .min_by(|&a, &b| dist(at(a), [0.0; 2]).total_cmp(&dist(at(b), [0.0; 2])))
            .unwrap_or(0);
        let mut choice: (usize, Option<(usize, usize)>) = (nearest_anchor, None);
        if dist(at(nearest_anchor), [0.0; 2]) > ROOT_RADIUS * height_m {
            // Else the end nearest an element already placed, if within reach.
            let mut best: Option<(f64, usize, usize, usize)> = None;
            for end in ends[k] {
                for &p in &placed {
                    if let Some((pv, gap)) = elements[p].shape.nearest_inked(at(end))
                        && best.is_none_or(|b| gap < b.0)
                    {
                        best = Some((gap, end, p, pv));
                    }
                }
            }
            if let Some((gap, end, p, pv)) = best
                && gap <= FLOAT_RADIUS * height_m
            {
                choice = (end, Some((p, pv)));
            }
        }
        let (end, parent) = choice;
        let parent = parent.map(|(p, pv)| (p, elements[p].shape.triangle(pv)));
        let e = &mut elements[k];
        e.attach = end;
        e.along = e.shape.along(end);
        e.length_m = (0..e.along.len())
            .filter(|&v| e.shape.inked[v])
            .map(|v| e.along[v])
            .fold(0.0, f64::max);
        let inked_faces = e
            .shape
            .faces
            .iter()
            .filter(|f| f.iter().all(|&v| e.shape.inked[v as usize]))
            .count();
        let cell_area = {
            let [nx, ny] = e.shape.cells;
            let [w, h] = e.size();
            (w / f64::from(nx)) * (h / f64::from(ny))
        };
        e.width_m = inked_faces as f64 * cell_area / e.length_m.max(1e-9);
        e.parent = parent;
        placed.push(k);
    }
    placed
}

/// The rest camera's picture: the scan's own pixels, one for one, so that each render pixel
/// samples exactly the texel of the scan pixel it shows; scaled down (as the textures are) to
/// [`MAX_TEXTURE_SIDE`] on the long side.
fn scan_resolution(width: u32, height: u32) -> [u32; 2] {
    let long = width.max(height).max(1);
    if long <= MAX_TEXTURE_SIDE {
        return [width.max(1), height.max(1)];
    }
    let s = f64::from(MAX_TEXTURE_SIDE) / f64::from(long);
    [
        ((f64::from(width) * s).round() as u32).max(1),
        ((f64::from(height) * s).round() as u32).max(1),
    ]
}

fn even(v: f64) -> u32 {
    ((v / 2.0).round() as u32 * 2).max(2)
}

/// A camera looking along +y at `target`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub location: [f64; 3],
    pub target: [f64; 3],
    pub resolution: [u32; 2],
    pub clip_start: f64,
    pub clip_end: f64,
    /// The vertical field of view, radians (perspective cameras).
    pub yfov: f64,
    /// An orthographic camera's view, width and height in metres.
    pub ortho: Option<[f64; 2]>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::source::SourceElement;
    use crate::scene::{BoxNorm, BoxPx, ElementEntry, ElementsFile, Point, ScanRef};

    /// A source with one element per box (normalised), ink filling each box.
    fn source(boxes: &[BoxNorm], anchor: Point) -> Source {
        let elements = boxes
            .iter()
            .enumerate()
            .map(|(k, &b)| SourceElement {
                entry: ElementEntry {
                    id: k as u32,
                    image: format!("elements/element_{k:03}.png"),
                    order: (boxes.len() - 1 - k) as u32,
                    keyframe: 0,
                    strokes: 1,
                    bbox_px: BoxPx {
                        x: 0,
                        y: 0,
                        width: 1,
                        height: 1,
                    },
                    bbox: b,
                    frames: None,
                    role: crate::scene::Role::Plant,
                },
                texture: image::RgbaImage::from_pixel(8, 8, image::Rgba([0, 0, 0, 255])),
                bbox: b,
                trimmed: false,
                timing: None,
                paper: [230, 225, 215],
                ink: vec![
                    [b.x, b.y],
                    [b.x + b.width, b.y + b.height],
                    [b.x + b.width / 2.0, b.y + b.height / 2.0],
                ],
            })
            .collect();
        Source {
            dir: "/no/such".into(),
            name: "test".into(),
            config: ElementsFile {
                format: ElementsFile::FORMAT.into(),
                version: 1,
                scan: ScanRef {
                    file: "scan.png".into(),
                    width: 1000,
                    height: 1000,
                },
                anchor,
                fps: None,
                elements: vec![],
            },
            elements,
            fps: None,
            no_replay: None,
            paper: [230, 225, 215],
        }
    }

    #[test]
    fn stiffness_is_a_cosine_from_one_at_the_anchor_to_zero_at_the_tip() {
        assert!((stiffness(0.0, 2.0) - 1.0).abs() < 1e-12);
        assert!((stiffness(1.0, 2.0) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        assert!(stiffness(2.0, 2.0).abs() < 1e-12);
        assert!(stiffness(3.0, 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_plant_is_scaled_to_its_height_with_the_origin_at_the_anchor() {
        // A stalk from the anchor (0.5, 0.9) up to 0.1, and a leaf beside it.
        let stalk = BoxNorm {
            x: 0.45,
            y: 0.1,
            width: 0.1,
            height: 0.8,
        };
        let leaf = BoxNorm {
            x: 0.55,
            y: 0.5,
            width: 0.2,
            height: 0.2,
        };
        let mut scene = Scene::new("t", Wind::Breeze, Framing::Fit);
        let s = scene.add_source(source(&[stalk, leaf], Point { x: 0.5, y: 0.9 }));
        let spec = PlantSpec::whole(&scene.sources[s], 0.4);
        scene.add_plant(s, &spec);
        let p = &scene.plants[0];
        // 0.8 of the scan is 0.4 m: 0.5 m per scan height.
        let e = p
            .elements
            .iter()
            .find(|e| e.source == 0)
            .expect("the stalk");
        assert!((e.min[0] + 0.025).abs() < 1e-9 && (e.max[0] - 0.025).abs() < 1e-9);
        assert!(e.min[1].abs() < 1e-9 && (e.max[1] - 0.4).abs() < 1e-9);
        // The farthest ink is the stalk's top corner.
        assert!((p.reach_m - 0.025f64.hypot(0.4)).abs() < 1e-9);
    }

    #[test]
    fn later_elements_lie_in_front_without_touching() {
        let b = BoxNorm {
            x: 0.4,
            y: 0.4,
            width: 0.2,
            height: 0.2,
        };
        let mut scene = Scene::new("t", Wind::Breeze, Framing::Fit);
        let s = scene.add_source(source(&[b, b, b], Point { x: 0.5, y: 0.6 }));
        let spec = PlantSpec::whole(&scene.sources[s], 0.5);
        scene.add_plant(s, &spec);
        let p = &scene.plants[0];
        // source() paints them in reverse: element 2 first.
        let depth = |k: usize| p.elements.iter().find(|e| e.source == k).unwrap().depth;
        assert!(depth(2) < depth(1) && depth(1) < depth(0));
        assert!(depth(1) - depth(2) >= 0.0009);
    }

    #[test]
    fn a_mirrored_plant_flips_its_quads_and_textures() {
        let b = BoxNorm {
            x: 0.5,
            y: 0.4,
            width: 0.3,
            height: 0.2,
        };
        let mut scene = Scene::new("t", Wind::Breeze, Framing::Fit);
        let s = scene.add_source(source(&[b], Point { x: 0.5, y: 0.6 }));
        let mut spec = PlantSpec::whole(&scene.sources[s], 0.5);
        spec.mirror = true;
        scene.add_plant(s, &spec);
        let e = &scene.plants[0].elements[0];
        assert!(e.max[0] <= 1e-9 && e.min[0] < -0.1 && e.flip_u);
    }

    #[test]
    fn a_petal_above_its_stalk_grows_from_it_and_leaves_from_the_anchor() {
        // A stalk from the anchor (0.5, 0.9) up to 0.3, a leaf beside it from the anchor, and a
        // petal a little above the stalk's top.
        let stalk = BoxNorm {
            x: 0.49,
            y: 0.3,
            width: 0.02,
            height: 0.6,
        };
        let leaf = BoxNorm {
            x: 0.5,
            y: 0.5,
            width: 0.2,
            height: 0.4,
        };
        let petal = BoxNorm {
            x: 0.48,
            y: 0.2,
            width: 0.04,
            height: 0.08,
        };
        let mut scene = Scene::new("t", Wind::Breeze, Framing::Scan);
        let s = scene.add_source(source(&[stalk, leaf, petal], Point { x: 0.5, y: 0.9 }));
        let spec = PlantSpec::whole(&scene.sources[s], 0.5);
        scene.add_plant(s, &spec);
        let p = &scene.plants[0];
        let by = |k: usize| p.elements.iter().position(|e| e.source == k).unwrap();
        assert!(p.elements[by(0)].parent.is_none() && p.elements[by(1)].parent.is_none());
        let (parent, _) = p.elements[by(2)]
            .parent
            .expect("the petal grows from something");
        assert_eq!(parent, by(0), "from the stalk");
        // Parents come first in the order of growth.
        let at = |k: usize| p.growth.iter().position(|&g| g == k).unwrap();
        assert!(at(by(0)) < at(by(2)));
        // The petal attaches at its lower end, and its stiffness falls to its top.
        let e = &p.elements[by(2)];
        // Its box runs from 0.443 m to 0.5 m up (0.7 of the scan is the plant's 0.5 m).
        assert!(e.pivot()[1] < 0.46, "{:?}", e.pivot());
        let top = (0..e.along.len())
            .max_by(|&a, &b| e.shape.verts[a][1].total_cmp(&e.shape.verts[b][1]))
            .unwrap();
        assert!(e.stiffness(e.attach) > 0.999 && e.stiffness(top) < 0.2);
    }

    #[test]
    fn one_plant_is_framed_orthographically_exactly_on_its_scan() {
        let b = BoxNorm {
            x: 0.4,
            y: 0.2,
            width: 0.2,
            height: 0.7,
        };
        let mut scene = Scene::new("t", Wind::Breeze, Framing::Scan);
        let s = scene.add_source(source(&[b], Point { x: 0.5, y: 0.9 }));
        let spec = PlantSpec::whole(&scene.sources[s], 0.7);
        scene.add_plant(s, &spec);
        let cam = scene.camera();
        // The scan is 1000×1000 and 0.7 of it is 0.7 m: one metre a side.
        let [w, h] = cam.ortho.expect("orthographic");
        assert!((w - 1.0).abs() < 1e-9 && (h - 1.0).abs() < 1e-9, "{w} {h}");
        assert_eq!(cam.resolution[0], cam.resolution[1]);
        // Centred on the scan's middle: 0.4 m above the anchor, on it left to right.
        assert!(
            cam.target[0].abs() < 1e-9 && (cam.target[2] - 0.4).abs() < 1e-9,
            "{:?}",
            cam.target
        );
    }

    #[test]
    fn the_camera_sees_every_corner() {
        let b = BoxNorm {
            x: 0.2,
            y: 0.1,
            width: 0.6,
            height: 0.8,
        };
        let mut scene = Scene::new("t", Wind::Breeze, Framing::Fit);
        let s = scene.add_source(source(&[b], Point { x: 0.5, y: 0.9 }));
        let spec = PlantSpec::whole(&scene.sources[s], 0.5);
        scene.add_plant(s, &spec);
        let cam = scene.camera();
        let aspect = f64::from(cam.resolution[0]) / f64::from(cam.resolution[1]);
        let tan_y = (cam.yfov / 2.0).tan();
        let p = &scene.plants[0];
        for e in &p.elements {
            for &[x, y] in &e.shape.verts {
                let w = Scene::world(p, [x, y, e.depth]);
                let d = w[1] - cam.location[1];
                assert!((w[0] - cam.location[0]).abs() / d < tan_y * aspect, "{w:?}");
                assert!((w[2] - cam.location[2]).abs() / d < tan_y, "{w:?}");
            }
        }
    }
}
