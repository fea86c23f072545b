//! `plant.glb`: the scene as glTF 2.0 for any engine, assembled by hand (serde_json for the JSON
//! chunk, the binary chunk packed here). Each element is its ink's mesh (unlit, alpha blended)
//! on a node at the point where it attaches, under the element it grows from, so a petal rides
//! its stalk; its sway is a morph target that bends it along its own length (the cosine
//! stiffness), weighted in time, under a plant node that leans about the anchor (the living
//! base). With a replay, each element appears when it was painted and the sway follows.

use std::f64::consts::TAU;

use serde_json::{Value, json};

use super::plant::{Element, Plant, Scene};
use super::replay::Timeline;
use super::wind::Sway;

/// The sway loops after this many seconds.
const LOOP_SECONDS: f64 = 8.0;
/// Animation keys per second.
const KEYS_PER_SECOND: f64 = 12.0;
/// Seconds over which the sway rises after the replay.
const RAMP_SECONDS: f64 = 1.0;

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;

/// The channels and samplers of one animation being built.
#[derive(Default)]
struct Animation {
    channels: Vec<Value>,
    samplers: Vec<Value>,
}

impl Animation {
    fn add(&mut self, node: usize, path: &str, input: usize, output: usize, step: bool) {
        self.channels.push(json!({
            "sampler": self.samplers.len(),
            "target": { "node": node, "path": path },
        }));
        self.samplers.push(json!({
            "input": input,
            "output": output,
            "interpolation": if step { "STEP" } else { "LINEAR" },
        }));
    }

    fn json(self, name: String) -> Value {
        json!({ "name": name, "channels": self.channels, "samplers": self.samplers })
    }
}

/// The two animations: the looping sway, and the painting followed by the sway.
#[derive(Default)]
struct Animations {
    looping: Animation,
    painting: Animation,
}

/// The sway's clock: its keys' times in each animation, and the sway's own time at each.
struct Clock {
    /// The looping sway: `0..=LOOP_SECONDS`.
    sway: Vec<f32>,
    sway_accessor: usize,
    /// With a replay: the paint animation's times (0, then from the wind's start on) and the
    /// sway's own time at each (`None` while the painting is still being made).
    paint: Option<(Vec<Option<f64>>, usize)>,
    /// When the wind starts, seconds.
    wind_s: f64,
}

/// Writes the GLB for `scene`; `pngs[t]` is texture `t` encoded as PNG; `timeline` says when
/// each element appears and when the sway starts.
#[must_use]
pub fn glb(scene: &Scene, pngs: &[Vec<u8>], timeline: &Timeline) -> Vec<u8> {
    let mut b = Builder::default();
    // One material (and image and texture) per distinct texture; clones share them.
    let materials: Vec<Value> = (0..scene.textures.len())
        .map(|t| {
            let view = b.view(&pngs[t], None);
            b.images.push(json!({
                "name": scene.texture_name(t),
                "bufferView": view,
                "mimeType": "image/png",
            }));
            b.textures.push(json!({ "sampler": 0, "source": t }));
            json!({
                "name": scene.texture_name(t).trim_end_matches(".png"),
                "pbrMetallicRoughness": {
                    "baseColorTexture": { "index": t },
                    "metallicFactor": 0.0,
                    "roughnessFactor": 1.0,
                },
                "alphaMode": "BLEND",
                "doubleSided": true,
                // Ink is not lit: at rest the picture is the painting.
                "extensions": { "KHR_materials_unlit": {} },
            })
        })
        .collect();
    let sway = scene.wind.sway();
    let n = (LOOP_SECONDS * KEYS_PER_SECOND).round() as usize;
    let sway_times: Vec<f32> = (0..=n)
        .map(|i| (i as f64 / KEYS_PER_SECOND) as f32)
        .collect();
    let sway_accessor = b.floats(&sway_times, "SCALAR", None, true);
    let wind_s = Timeline::seconds(timeline.wind_start);
    let paint = timeline.replays().then(|| {
        let own: Vec<Option<f64>> = std::iter::once(None)
            .chain(sway_times.iter().map(|&t| Some(f64::from(t))))
            .collect();
        let times: Vec<f32> = own
            .iter()
            .map(|t| t.map_or(0.0, |t| (wind_s + t) as f32))
            .collect();
        (own, b.floats(&times, "SCALAR", None, true))
    });
    let clock = Clock {
        sway: sway_times,
        sway_accessor,
        paint,
        wind_s,
    };
    let mut nodes: Vec<Value> = Vec::new();
    let mut roots: Vec<usize> = Vec::new();
    let mut meshes: Vec<Value> = Vec::new();
    let mut anims = Animations::default();
    for p in &scene.plants {
        let src = &scene.sources[p.source];
        let name =
            |e: &Element| format!("{}.element_{:03}", p.name, src.elements[e.source].entry.id);
        // Pivot nodes first (their indices are needed by children), filled in below.
        let pivot_of: Vec<usize> = (0..p.elements.len()).map(|k| nodes.len() + k).collect();
        nodes.extend((0..p.elements.len()).map(|_| Value::Null));
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); p.elements.len()];
        let mut base_children = Vec::new();
        for &k in &p.growth {
            let e = &p.elements[k];
            let se = &src.elements[e.source];
            let weights = bend(p, e, sway);
            let mesh = meshes.len();
            meshes.push(ink_mesh(&mut b, e, &name(e)));
            let ink = nodes.len();
            nodes.push(json!({
                "name": format!("{}.ink", name(e)),
                "mesh": mesh,
                "extras": se.with_config(json!({
                    "length_m": e.length_m,
                    "grows_from": e.parent.map(|(q, _)| name(&p.elements[q])),
                    "appears_s": appears(timeline, se),
                })),
            }));
            children[k].insert(0, ink);
            animate(
                &mut b,
                &clock,
                &mut anims,
                ink,
                "weights",
                "SCALAR",
                |i, k| vec![i.map_or(0.0, |i| k * weights[i]) as f32],
            );
            appear(&mut b, timeline, &mut anims.painting, ink, se);
            let pivot = e.pivot();
            let here = [pivot[0], pivot[1], e.depth];
            let translation = match e.parent {
                None => here,
                Some((q, tri)) => {
                    let parent = &p.elements[q];
                    let pp = parent.pivot();
                    let t = [here[0] - pp[0], here[1] - pp[1], here[2] - parent.depth];
                    // The child rides the parent's bend at the vertex it hangs from.
                    let reach = 1.0 - parent.stiffness(tri[0] as usize);
                    let lift = bend_reach(parent) * reach;
                    let parent_weights = bend(p, parent, sway);
                    let moved: Vec<[f64; 3]> = parent_weights
                        .iter()
                        .map(|w| [t[0] + w * lift, t[1], t[2]])
                        .collect();
                    animate(
                        &mut b,
                        &clock,
                        &mut anims,
                        pivot_of[k],
                        "translation",
                        "VEC3",
                        |i, k| {
                            let v = i.map_or(t, |i| moved[i]);
                            (0..3).map(|c| (t[c] + k * (v[c] - t[c])) as f32).collect()
                        },
                    );
                    children[q].push(pivot_of[k]);
                    t
                }
            };
            if e.parent.is_none() {
                base_children.push(pivot_of[k]);
            }
            nodes[pivot_of[k]] = json!({ "name": name(e), "translation": translation });
        }
        for (k, c) in children.iter().enumerate() {
            nodes[pivot_of[k]]["children"] = json!(c);
        }
        let base = nodes.len();
        nodes.push(json!({ "name": format!("{}.base", p.name), "children": base_children }));
        let lean: Vec<f64> = clock
            .sway
            .iter()
            .map(|&t| -scene.wind.base_loop(f64::from(t), LOOP_SECONDS))
            .collect();
        animate(
            &mut b,
            &clock,
            &mut anims,
            base,
            "rotation",
            "VEC4",
            |i, k| quat_z(i.map_or(0.0, |i| k * lean[i])).to_vec(),
        );
        let mut plant_children = vec![base];
        for d in &p.decals {
            let se = &src.elements[d.source];
            let dn = format!("{}.{}_{:03}", p.name, se.entry.role.label(), se.entry.id);
            let mesh = meshes.len();
            meshes.push(ink_mesh(&mut b, d, &dn));
            let node = nodes.len();
            let pv = d.pivot();
            nodes.push(json!({
                "name": dn,
                "mesh": mesh,
                "translation": [pv[0], pv[1], d.depth],
                "extras": se.with_config(json!({ "decal": true })),
            }));
            appear(&mut b, timeline, &mut anims.painting, node, se);
            plant_children.push(node);
        }
        roots.push(nodes.len());
        let [x, y, z] = p.location;
        nodes.push(json!({
            "name": p.name,
            "translation": [x, z, -y],
            "rotation": quat_y(p.yaw),
            "children": plant_children,
            "extras": {
                "session": src.dir.display().to_string(),
                "height_m": p.height_m,
                "reach_m": p.reach_m,
                "mirror": p.mirror,
                "anchor": src.config.anchor,
                "scan": src.config.scan,
            },
        }));
    }
    let cam = scene.camera();
    let [cx, cy, cz] = cam.location;
    roots.push(nodes.len());
    nodes.push(json!({ "name": "Camera", "camera": 0, "translation": [cx, cz, -cy] }));
    let camera = match cam.ortho {
        Some([w, h]) => json!({
            "name": "Camera",
            "type": "orthographic",
            "orthographic": { "xmag": w / 2.0, "ymag": h / 2.0, "znear": cam.clip_start, "zfar": cam.clip_end },
        }),
        None => json!({
            "name": "Camera",
            "type": "perspective",
            "perspective": {
                "yfov": cam.yfov,
                "aspectRatio": f64::from(cam.resolution[0]) / f64::from(cam.resolution[1]),
                "znear": cam.clip_start,
                "zfar": cam.clip_end,
            },
        }),
    };
    let mut animations = Vec::new();
    if timeline.replays() {
        animations.push(anims.painting.json(format!("paint.{}", scene.wind.name())));
    }
    animations.push(anims.looping.json(format!("sway.{}", scene.wind.name())));
    let mut root = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("sumie ", env!("CARGO_PKG_VERSION")),
        },
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{
            "name": scene.name,
            "nodes": roots,
            "extras": { "wind": scene.wind.name(), "wind_starts_s": clock.wind_s },
        }],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "samplers": [{
            "magFilter": 9729,
            "minFilter": 9987,
            "wrapS": 33071,
            "wrapT": 33071,
        }],
        "cameras": [camera],
        "animations": animations,
    });
    let obj = root.as_object_mut().expect("an object");
    if !b.images.is_empty() {
        obj.insert("images".into(), Value::Array(std::mem::take(&mut b.images)));
        obj.insert(
            "textures".into(),
            Value::Array(std::mem::take(&mut b.textures)),
        );
    }
    obj.insert(
        "accessors".into(),
        Value::Array(std::mem::take(&mut b.accessors)),
    );
    obj.insert(
        "bufferViews".into(),
        Value::Array(std::mem::take(&mut b.views)),
    );
    obj.insert("buffers".into(), json!([{ "byteLength": b.bin.len() }]));
    pack(&root, &b.bin)
}

/// When (seconds) the replay shows element `se` whole: halfway through the frames its strokes
/// were painted (or, in files without them, when half its ink had arrived — overlaps arrived
/// with the ink beneath, so that can be earlier).
fn appears(timeline: &Timeline, se: &super::source::SourceElement) -> f64 {
    match &se.timing {
        Some(t) if timeline.replays() => {
            let at = se
                .entry
                .frames
                .map_or(t.median as f64, |[a, b]| f64::midpoint(a as f64, b as f64));
            timeline.seconds_at(at)
        }
        _ => 0.0,
    }
}

/// Makes `node` appear (its scale from 0 to 1, stepped) in the paint animation.
fn appear(
    b: &mut Builder,
    timeline: &Timeline,
    painting: &mut Animation,
    node: usize,
    se: &super::source::SourceElement,
) {
    if !timeline.replays() {
        return;
    }
    let at = appears(timeline, se);
    let (times, scales): (Vec<f32>, Vec<f32>) = if at > 0.0 {
        (vec![0.0, at as f32], vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    } else {
        (vec![0.0], vec![1.0, 1.0, 1.0])
    };
    let input = b.floats(&times, "SCALAR", None, true);
    let output = b.floats(&scales, "VEC3", None, false);
    painting.add(node, "scale", input, output, true);
}

/// How far an element's bend target moves its freest vertex per unit of weight, metres: its
/// length, so a weight reads as the tip's swing in radians.
fn bend_reach(e: &Element) -> f64 {
    e.length_m
}

/// The bend's weight over the looping sway's keys: a lean with the wind plus two swings that
/// both loop in [`LOOP_SECONDS`], lagging the farther the element reaches from the anchor.
fn bend(p: &Plant, e: &Element, sway: Sway) -> Vec<f64> {
    let pivot = e.pivot();
    let reach = pivot[0].hypot(pivot[1]) + e.length_m / 2.0;
    let lag = if p.reach_m > 0.0 {
        1.2 * reach / p.reach_m
    } else {
        0.0
    };
    let cycles = (LOOP_SECONDS / sway.period).round().max(1.0);
    let (w1, w2) = (
        TAU * cycles / LOOP_SECONDS,
        TAU * (2.0 * cycles + 1.0) / LOOP_SECONDS,
    );
    let n = (LOOP_SECONDS * KEYS_PER_SECOND).round() as usize;
    (0..=n)
        .map(|i| {
            let t = i as f64 / KEYS_PER_SECOND;
            let swing = 0.7 * (w1 * t - lag).sin() + 0.3 * (w2 * t - 1.7 * lag).sin();
            sway.lean + sway.amplitude * swing
        })
        .collect()
}

/// The ramp that raises the sway over its first second after the replay.
fn ramp(own: f64) -> f64 {
    (own / RAMP_SECONDS).clamp(0.0, 1.0)
}

/// Keys `node`'s `path` (glTF type `kind`) in the looping animation and, after the replay, in
/// the paint animation: `at(Some(i), k)` is its value at looping key `i` with the sway raised
/// by `k` (0 still, 1 in full, see [`ramp`]), `at(None, _)` its value before the wind.
fn animate(
    b: &mut Builder,
    clock: &Clock,
    anims: &mut Animations,
    node: usize,
    path: &str,
    kind: &str,
    at: impl Fn(Option<usize>, f64) -> Vec<f32>,
) {
    let out: Vec<f32> = (0..clock.sway.len())
        .flat_map(|i| at(Some(i), 1.0))
        .collect();
    let output = b.floats(&out, kind, None, false);
    anims
        .looping
        .add(node, path, clock.sway_accessor, output, false);
    if let Some((own, input)) = &clock.paint {
        // The paint animation's first key is the still painting; key i is looping key i − 1.
        let out: Vec<f32> = own
            .iter()
            .enumerate()
            .flat_map(|(i, t)| t.map_or_else(|| at(None, 0.0), |t| at(Some(i - 1), ramp(t))))
            .collect();
        let output = b.floats(&out, kind, None, false);
        anims.painting.add(node, path, *input, output, false);
    }
}

/// An element's mesh about its pivot, with its bend as a morph target: each vertex moves with
/// the wind (+x) by its freedom (1 − stiffness) times the element's length.
fn ink_mesh(b: &mut Builder, e: &Element, name: &str) -> Value {
    let pivot = e.pivot();
    let positions: Vec<f32> = e
        .shape
        .verts
        .iter()
        .flat_map(|v| [v[0] - pivot[0], v[1] - pivot[1], 0.0])
        .map(|v| v as f32)
        .collect();
    let count = e.shape.verts.len();
    let normals = [0.0f32, 0.0, 1.0].repeat(count);
    // glTF's texture origin is the image's top-left corner.
    let uvs: Vec<f32> = e
        .shape
        .uvs
        .iter()
        .flat_map(|uv| [uv[0], 1.0 - uv[1]])
        .map(|v| v as f32)
        .collect();
    let bend: Vec<f32> = (0..count)
        .flat_map(|v| {
            let free = if e.along.is_empty() {
                0.0
            } else {
                1.0 - e.stiffness(v)
            };
            [(free * bend_reach(e)) as f32, 0.0, 0.0]
        })
        .collect();
    let pos = b.floats(&positions, "VEC3", Some(ARRAY_BUFFER), true);
    let nrm = b.floats(&normals, "VEC3", Some(ARRAY_BUFFER), false);
    let uv = b.floats(&uvs, "VEC2", Some(ARRAY_BUFFER), false);
    let target = b.floats(&bend, "VEC3", Some(ARRAY_BUFFER), true);
    let tris: Vec<u32> = e
        .shape
        .faces
        .iter()
        .flat_map(|f| [f[0], f[1], f[2], f[0], f[2], f[3]])
        .collect();
    let (bytes, kind): (Vec<u8>, u32) = if u16::try_from(count).is_ok() {
        (
            tris.iter()
                .flat_map(|&i| u16::try_from(i).unwrap_or(u16::MAX).to_le_bytes())
                .collect(),
            UNSIGNED_SHORT,
        )
    } else {
        (
            tris.iter().flat_map(|i| i.to_le_bytes()).collect(),
            UNSIGNED_INT,
        )
    };
    let view = b.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
    let idx = b.accessor(json!({
        "bufferView": view,
        "componentType": kind,
        "count": tris.len(),
        "type": "SCALAR",
    }));
    json!({
        "name": name,
        "primitives": [{
            "attributes": { "POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv },
            "indices": idx,
            "material": e.texture,
            "mode": 4,
            "targets": [{ "POSITION": target }],
        }],
        "weights": [0.0],
        "extras": { "targetNames": ["bend"] },
    })
}

/// A rotation by `a` radians about +z, as glTF's `[x, y, z, w]`.
fn quat_z(a: f64) -> [f32; 4] {
    let (s, c) = (a / 2.0).sin_cos();
    [0.0, 0.0, s as f32, c as f32]
}

/// A rotation by `a` radians about +y (up).
fn quat_y(a: f64) -> [f32; 4] {
    let (s, c) = (a / 2.0).sin_cos();
    [0.0, s as f32, 0.0, c as f32]
}

/// The binary chunk and the JSON arrays that point into it.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
    images: Vec<Value>,
    textures: Vec<Value>,
}

impl Builder {
    /// Appends `bytes` as a buffer view, 4-byte aligned; returns its index.
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = json!({
            "buffer": 0,
            "byteOffset": self.bin.len(),
            "byteLength": bytes.len(),
        });
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    fn accessor(&mut self, a: Value) -> usize {
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// Float data of `kind` (SCALAR, VEC2…) in a view of its own; `bounds` adds min and max.
    fn floats(&mut self, data: &[f32], kind: &str, target: Option<u32>, bounds: bool) -> usize {
        let width = match kind {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            _ => 4,
        };
        let bytes: Vec<u8> = data.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let mut a = json!({
            "bufferView": view,
            "componentType": FLOAT,
            "count": data.len() / width,
            "type": kind,
        });
        if bounds {
            let mut lo = vec![f32::INFINITY; width];
            let mut hi = vec![f32::NEG_INFINITY; width];
            for c in data.chunks(width) {
                for (i, &v) in c.iter().enumerate() {
                    lo[i] = lo[i].min(v);
                    hi[i] = hi[i].max(v);
                }
            }
            a["min"] = json!(lo);
            a["max"] = json!(hi);
        }
        self.accessor(a)
    }
}

/// A GLB file: the 12-byte header, the JSON chunk padded with spaces, the binary chunk padded
/// with zeros.
fn pack(root: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(root).expect("glTF JSON serialises");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    let u32le = |v: usize| u32::try_from(v).expect("a GLB under 4 GiB").to_le_bytes();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&u32le(total));
    out.extend_from_slice(&u32le(json.len()));
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&u32le(bin.len()));
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_glb_has_a_header_and_two_aligned_chunks() {
        let out = pack(&json!({ "asset": { "version": "2.0" } }), &[1, 2, 3]);
        assert_eq!(&out[0..4], b"glTF");
        assert_eq!(
            u32::from_le_bytes(out[8..12].try_into().unwrap()) as usize,
            out.len()
        );
        let json_len = u32::from_le_bytes(out[12..16].try_into().unwrap()) as usize;
        assert_eq!(json_len % 4, 0);
        assert_eq!(&out[16..20], b"JSON");
        let bin_at = 20 + json_len;
        assert_eq!(&out[bin_at + 4..bin_at + 8], b"BIN\0");
        assert_eq!(
            u32::from_le_bytes(out[bin_at..bin_at + 4].try_into().unwrap()),
            4
        );
        assert_eq!(out.len() % 4, 0);
    }

    #[test]
    fn the_bend_loops_and_lags_the_farther_an_element_reaches() {
        use crate::export::shape::Shape;
        let img = image::RgbaImage::from_pixel(4, 40, image::Rgba([0, 0, 0, 255]));
        let element = |x: f64| {
            let shape = Shape::over(&img, [x, 0.0], [x + 0.02, 0.2], 0.01, false);
            let along = shape.along(0);
            Element {
                source: 0,
                texture: 0,
                min: [x, 0.0],
                max: [x + 0.02, 0.2],
                depth: 0.0,
                tilt: 0.0,
                centre_m: 0.1,
                flip_u: false,
                attach: 0,
                parent: None,
                length_m: along.iter().copied().fold(0.0, f64::max),
                width_m: 0.02,
                along,
                shape,
            }
        };
        let p = Plant {
            name: "p".into(),
            source: 0,
            location: [0.0; 3],
            yaw: 0.0,
            height_m: 0.5,
            mirror: false,
            reach_m: 0.5,
            scan_rect: [[-0.25, -0.1], [0.25, 0.5]],
            elements: Vec::new(),
            growth: Vec::new(),
            decals: Vec::new(),
        };
        let sway = super::super::Wind::Breeze.sway();
        let (near, far) = (
            bend(&p, &element(0.0), sway),
            bend(&p, &element(0.25), sway),
        );
        for w in [&near, &far] {
            assert!((w[0] - w[w.len() - 1]).abs() < 1e-9, "loops");
            // Leaning with the wind on the whole, and swinging.
            assert!(w.iter().sum::<f64>() / w.len() as f64 > 0.0);
            let lo = w.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert!(hi - lo > sway.amplitude && hi - lo <= 2.0 * sway.amplitude + 1e-9);
        }
        assert!((near[0] - far[0]).abs() > 1e-3, "the farther element lags");
    }

    #[test]
    fn quaternions_are_unit_length() {
        for a in [-3.0, -0.1, 0.0, 0.7, 2.5] {
            let q = quat_z(a);
            let n: f32 = q.iter().map(|v| v * v).sum();
            assert!((n - 1.0).abs() < 1e-6);
        }
    }
}
