//! `plant.glb`: the scene as glTF 2.0 for any engine, assembled by hand (serde_json for the JSON
//! chunk, the binary chunk packed here). One textured quad per element with alpha blending, a
//! node per plant at its anchor, the config's fields as extras, a camera, and a looping sway
//! (rotation keys whose swing grows with distance from the anchor: the paper's cosine
//! stiffness) standing in for the wind where there is no soft body.

use std::f64::consts::TAU;

use serde_json::{Value, json};

use super::plant::{Plant, Scene, stiffness};

/// The sway loops after this many seconds.
const LOOP_SECONDS: f64 = 8.0;
/// Rotation keys per second.
const KEYS_PER_SECOND: f64 = 12.0;

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;

/// Writes the GLB for `scene`; `pngs[t]` is texture `t` encoded as PNG.
#[must_use]
pub fn glb(scene: &Scene, pngs: &[Vec<u8>]) -> Vec<u8> {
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
            })
        })
        .collect();
    let sway = scene.wind.sway();
    let frames = (LOOP_SECONDS * KEYS_PER_SECOND).round() as usize;
    let times: Vec<f32> = (0..=frames)
        .map(|i| (i as f64 / KEYS_PER_SECOND) as f32)
        .collect();
    let time_accessor = b.floats(&times, "SCALAR", None, true);
    let mut nodes: Vec<Value> = Vec::new();
    let mut roots: Vec<usize> = Vec::new();
    let mut channels: Vec<Value> = Vec::new();
    let mut samplers: Vec<Value> = Vec::new();
    let mut meshes: Vec<Value> = Vec::new();
    for p in &scene.plants {
        let src = &scene.sources[p.source];
        let mut children = Vec::new();
        for e in &p.elements {
            let se = &src.elements[e.source];
            let mesh = meshes.len();
            meshes.push(quad_mesh(
                &mut b,
                e,
                &format!("{}.element_{:03}", p.name, se.entry.id),
            ));
            let node = nodes.len();
            children.push(node);
            nodes.push(json!({
                "name": format!("{}.element_{:03}", p.name, se.entry.id),
                "mesh": mesh,
                "rotation": quat_z(e.tilt),
                "extras": se.with_config(json!({
                    "stiffness": stiffness(e.centre_m, p.reach_m),
                })),
            }));
            let angles = sway_angles(p, e.centre_m, e.tilt, sway, &times);
            let rotations: Vec<f32> = angles.iter().flat_map(|&a| quat_z(a)).collect();
            let output = b.floats(&rotations, "VEC4", None, false);
            channels.push(json!({
                "sampler": samplers.len(),
                "target": { "node": node, "path": "rotation" },
            }));
            samplers.push(json!({
                "input": time_accessor,
                "output": output,
                "interpolation": "LINEAR",
            }));
        }
        roots.push(nodes.len());
        let [x, y, z] = p.location;
        nodes.push(json!({
            "name": p.name,
            "translation": [x, z, -y],
            "rotation": quat_y(p.yaw),
            "children": children,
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
    let mut root = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("sumie ", env!("CARGO_PKG_VERSION")),
        },
        "scene": 0,
        "scenes": [{
            "name": scene.name,
            "nodes": roots,
            "extras": { "wind": scene.wind.name() },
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
        "cameras": [{
            "name": "Camera",
            "type": "perspective",
            "perspective": {
                "yfov": cam.yfov,
                "aspectRatio": f64::from(cam.resolution[0]) / f64::from(cam.resolution[1]),
                "znear": cam.clip_start,
                "zfar": cam.clip_end,
            },
        }],
        "animations": [{
            "name": format!("sway.{}", scene.wind.name()),
            "channels": channels,
            "samplers": samplers,
        }],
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

/// The sway of an element `centre_m` from its plant's anchor: a lean with the wind plus two
/// swings that both loop in [`LOOP_SECONDS`], scaled by how free the element is (1 − stiffness)
/// and lagging the further it is, so a plant bends from its root.
fn sway_angles(
    p: &Plant,
    centre_m: f64,
    tilt: f64,
    sway: super::wind::Sway,
    times: &[f32],
) -> Vec<f64> {
    let free = 1.0 - stiffness(centre_m, p.reach_m);
    let lag = if p.reach_m > 0.0 {
        1.2 * centre_m / p.reach_m
    } else {
        0.0
    };
    let cycles = (LOOP_SECONDS / sway.period).round().max(1.0);
    let (w1, w2) = (
        TAU * cycles / LOOP_SECONDS,
        TAU * (2.0 * cycles + 1.0) / LOOP_SECONDS,
    );
    times
        .iter()
        .map(|&t| {
            let t = f64::from(t);
            let swing = 0.7 * (w1 * t - lag).sin() + 0.3 * (w2 * t - 1.7 * lag).sin();
            // Clockwise as seen: the wind blows left to right.
            tilt - free * (sway.lean + sway.amplitude * swing)
        })
        .collect()
}

fn quad_mesh(b: &mut Builder, e: &super::plant::Element, name: &str) -> Value {
    let [x0, y0] = e.min;
    let [x1, y1] = e.max;
    let z = e.depth;
    let positions = [x0, y0, z, x1, y0, z, x1, y1, z, x0, y1, z].map(|v| v as f32);
    let normals = [0.0f32, 0.0, 1.0].repeat(4);
    // glTF's texture origin is the image's top-left corner.
    let (ul, ur) = if e.flip_u { (1.0, 0.0) } else { (0.0, 1.0) };
    let uvs = [ul, 1.0, ur, 1.0, ur, 0.0, ul, 0.0];
    let indices: [u16; 6] = [0, 1, 2, 0, 2, 3];
    let pos = b.floats(&positions, "VEC3", Some(ARRAY_BUFFER), true);
    let nrm = b.floats(&normals, "VEC3", Some(ARRAY_BUFFER), false);
    let uv = b.floats(&uvs, "VEC2", Some(ARRAY_BUFFER), false);
    let bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let view = b.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
    let idx = b.accessor(json!({
        "bufferView": view,
        "componentType": UNSIGNED_SHORT,
        "count": indices.len(),
        "type": "SCALAR",
    }));
    json!({
        "name": name,
        "primitives": [{
            "attributes": { "POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv },
            "indices": idx,
            "material": e.texture,
            "mode": 4,
        }],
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

    fn plant(reach_m: f64) -> Plant {
        Plant {
            name: "p".into(),
            source: 0,
            location: [0.0; 3],
            yaw: 0.0,
            height_m: 0.5,
            mirror: false,
            reach_m,
            elements: Vec::new(),
        }
    }

    #[test]
    fn the_sway_loops_and_grows_with_distance_from_the_anchor() {
        let p = plant(0.5);
        let sway = super::super::Wind::Breeze.sway();
        let times: Vec<f32> = (0..=96).map(|i| i as f32 / 12.0).collect();
        let range = |d: f64| {
            let a = sway_angles(&p, d, 0.1, sway, &times);
            assert!((a[0] - a[a.len() - 1]).abs() < 1e-9, "loops");
            let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (lo, hi)
        };
        let (root_lo, root_hi) = range(0.0);
        assert!(
            (root_lo - 0.1).abs() < 1e-12 && (root_hi - 0.1).abs() < 1e-12,
            "the root holds its tilt"
        );
        let (mid_lo, mid_hi) = range(0.25);
        let (tip_lo, tip_hi) = range(0.5);
        assert!(tip_hi - tip_lo > 1.5 * (mid_hi - mid_lo) && mid_hi - mid_lo > 0.0);
        // At the tip the swing is the scenario's: leaning with the wind (clockwise).
        assert!(tip_lo < 0.1 - sway.lean && tip_hi - tip_lo <= 2.0 * sway.amplitude + 1e-9);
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
