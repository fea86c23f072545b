//! `scene.py`: the Blender script. The script itself is a fixed template (`scene.py` beside
//! this file, readable and testable as Python); this module turns a [`Scene`] into the JSON the
//! template embeds, in Blender's frame (x right, y away from the viewer, z up): every mesh with
//! its stiffness, what it grows from, its textures and timing, the wind and the replay.

use serde::Serialize;
use serde_json::{Value, json};

use super::plant::{Camera, Element, LENS_MM, Plant, SENSOR_MM, Scene};
use super::replay::{HOLD, LEAD, Replay};
use super::wind::{FPS, Wind};

/// The script template; `__SUMIE_SCENE__` is replaced by the scene's JSON.
const TEMPLATE: &str = include_str!("scene.py");
const SLOT: &str = "__SUMIE_SCENE__";

/// The scene as the script reads it (also written as `scene.json` beside the script).
/// `timeline` is the replay the scene starts with; the script can replay at another speed.
#[must_use]
pub fn scene_json(scene: &Scene, texture_dir: &str, opts: &SceneOptions) -> Value {
    let plants: Vec<Value> = scene
        .plants
        .iter()
        .map(|p| {
            let src = &scene.sources[p.source];
            let name = |e: &Element| format!("{}.element_{:03}", p.name, src.elements[e.source].entry.id);
            let elements: Vec<Value> = p
                .elements
                .iter()
                .map(|e| {
                    let se = &src.elements[e.source];
                    let mut v = element_json(scene, p, e, &name(e), texture_dir);
                    let pivot = e.pivot();
                    let [w, h] = e.size();
                    let cuts = |len: f64| ((len / (p.height_m * PAPER_CELL)).ceil() as u32).clamp(2, 24);
                    let more = json!({
                        "stiffness": (0..e.shape.verts.len()).map(|i| r6(e.stiffness(i))).collect::<Vec<_>>(),
                        // The paper's model as sumie exported it before (`--motion paper`): a
                        // grid over the whole box, stiff by straight-line distance from the anchor.
                        "paper_mesh": {
                            "min": [r6(e.min[0] - pivot[0]), r6(e.min[1] - pivot[1])],
                            "max": [r6(e.max[0] - pivot[0]), r6(e.max[1] - pivot[1])],
                            "grid": [cuts(w), cuts(h)],
                        },
                        "along": e.along.iter().map(|&a| r6(a)).collect::<Vec<_>>(),
                        "length_m": r6(e.length_m),
                        "width_m": r6(e.width_m),
                        "droop": r6(droop(e, p)),
                        "parent": e.parent.map(|(q, tri)| json!({
                            "element": name(&p.elements[q]),
                            "verts": tri,
                        })),
                        "centre_m": r6(e.centre_m),
                    });
                    if let (Some(v), Value::Object(more)) = (v.as_object_mut(), more) {
                        v.extend(more);
                    }
                    se.with_config(v)
                })
                .collect();
            let decals: Vec<Value> = p
                .decals
                .iter()
                .map(|e| {
                    let se = &src.elements[e.source];
                    let n = format!("{}.{}_{:03}", p.name, se.entry.role.label(), se.entry.id);
                    se.with_config(element_json(scene, p, e, &n, texture_dir))
                })
                .collect();
            json!({
                "name": p.name,
                "session": src.dir.display().to_string(),
                "location": p.location,
                "yaw": p.yaw,
                "height_m": p.height_m,
                "reach_m": p.reach_m,
                "mirror": p.mirror,
                "anchor": src.config.anchor,
                "scan": src.config.scan,
                "elements": elements,
                "decals": decals,
            })
        })
        .collect();
    let scenarios: serde_json::Map<String, Value> = Wind::ALL
        .iter()
        .map(|w| {
            (
                w.name().to_owned(),
                json!({
                    "frames": w.frames(),
                    "keys": w.keys(),
                    "base": w.base_keys().iter().map(|&(f, a)| json!([f, r6(a)])).collect::<Vec<_>>(),
                }),
            )
        })
        .collect();
    let (lo, hi) = scene.bounds();
    let height = scene.plants.iter().map(|p| p.height_m).fold(0.0, f64::max);
    let paper = scene
        .sources
        .first()
        .map_or([235, 230, 220], |s| s.paper)
        .map(|c| f64::from(c) / 255.0);
    json!({
        "format": "sumie-scene",
        "version": 2,
        "generator": concat!("sumie ", env!("CARGO_PKG_VERSION")),
        "name": scene.name,
        "wind": scene.wind.name(),
        "fps": FPS,
        "scenarios": scenarios,
        "camera": camera_json(&scene.camera()),
        "wind_origin": [lo[0] - 0.1 * height, lo[1], f64::midpoint(lo[2], hi[2])],
        "plants_height_m": height,
        "paper": paper,
        "floor": { "z": r6(scene.floor_z()), "on": opts.floor },
        "droop": opts.droop,
        "replay": opts.replay.map(|r| json!({
            "speed": match r.replay { Replay::Speed(s) => Some(s), Replay::Off => None },
            "video_fps": r.video_fps,
            "first": r.first,
            "last": r.last,
            "lead": LEAD,
            "hold": HOLD,
        })),
        "notes": opts.notes,
        "plants": plants,
    })
}

/// What the script is told besides the scene: the replay (absent when the session cannot
/// replay), the floor, the droop, and notes for the user.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneOptions {
    pub replay: Option<ReplayData>,
    pub floor: bool,
    pub droop: f64,
    pub notes: Vec<String>,
}

/// The painting's clock: the video's frames of the plant's ink and the speed to replay them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayData {
    pub replay: Replay,
    pub video_fps: f64,
    pub first: u64,
    pub last: u64,
}

/// The paper model's grid cell, as a share of the plant's height.
const PAPER_CELL: f64 = 1.0 / 24.0;

/// How much gravity droops an element, 0–1: long thin leaves (slender and reaching far) that
/// arch sideways fully; short, broad or upright ones (a stalk, which gravity only presses on)
/// not at all.
#[must_use]
pub fn droop(e: &Element, p: &Plant) -> f64 {
    let slender = ((e.slenderness() - 6.0) / 14.0).clamp(0.0, 1.0);
    let long = (e.length_m / (0.5 * p.reach_m).max(1e-9)).clamp(0.0, 1.0);
    // How far the tip lies to the side of the attachment, against the element's length.
    let pivot = e.pivot();
    let side = (0..e.along.len())
        .filter(|&v| e.shape.inked[v])
        .map(|v| (e.shape.verts[v][0] - pivot[0]).abs())
        .fold(0.0, f64::max);
    let sideways = (2.0 * side / e.length_m.max(1e-9)).clamp(0.0, 1.0);
    slender * long * sideways
}

/// The fields the script needs to build any textured mesh: its name, textures, where it stands
/// (relative to the plant's anchor, in Blender's frame) and its mesh about that point.
fn element_json(scene: &Scene, p: &Plant, e: &Element, name: &str, texture_dir: &str) -> Value {
    let src = &scene.sources[p.source];
    let se = &src.elements[e.source];
    let pivot = e.pivot();
    let texture = scene.texture_name(e.texture);
    json!({
        "name": name,
        "texture": format!("{texture_dir}/{texture}"),
        "timing": se.timing.as_ref().map(|t| json!({
            "texture": format!("{texture_dir}/{}", timing_name(&texture)),
            "uv_scale": t.uv_scale.map(r6),
            "first": t.first,
            "last": t.last,
            "median": t.median,
        })),
        "location": [r6(pivot[0]), r6(-e.depth), r6(pivot[1])],
        "verts": e.shape.verts.iter().map(|v| [r6(v[0] - pivot[0]), r6(v[1] - pivot[1])]).collect::<Vec<_>>(),
        "uvs": e.shape.uvs.iter().map(|uv| uv.map(r6)).collect::<Vec<_>>(),
        "faces": e.shape.faces,
        "flip_u": e.flip_u,
    })
}

/// The timing texture's file name beside its colour texture `element_007.png`.
#[must_use]
pub fn timing_name(texture: &str) -> String {
    format!("{}.timing.png", texture.trim_end_matches(".png"))
}

/// `v` rounded to a millionth (a micrometre), so the embedded JSON stays short.
fn r6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn camera_json(c: &Camera) -> Value {
    #[derive(Serialize)]
    struct Cam {
        location: [f64; 3],
        target: [f64; 3],
        resolution: [u32; 2],
        clip_start: f64,
        clip_end: f64,
        lens_mm: f64,
        sensor_mm: f64,
        ortho: Option<[f64; 2]>,
    }
    serde_json::to_value(Cam {
        location: c.location,
        target: c.target,
        resolution: c.resolution,
        clip_start: c.clip_start,
        clip_end: c.clip_end,
        lens_mm: LENS_MM,
        sensor_mm: SENSOR_MM,
        ortho: c.ortho,
    })
    .expect("a camera serialises")
}

/// The script for `data` (from [`scene_json`]).
#[must_use]
pub fn script(data: &Value) -> String {
    let text = serde_json::to_string_pretty(data).expect("scene JSON serialises");
    // The JSON sits in a raw ''' string: a quote can only appear inside a JSON string, where
    // its escape means the same to json.loads.
    let text = text.replace('\'', "\\u0027");
    TEMPLATE.replacen(SLOT, &text, 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_embeds_the_scene_once_and_survives_quotes() {
        let data = json!({ "name": "it's '''tricky'''", "plants": [] });
        let s = script(&data);
        assert!(!s.contains(SLOT));
        assert_eq!(s.matches("r'''").count(), 1);
        let start = s.find("r'''").unwrap() + 4;
        let end = start + s[start..].find("'''").unwrap();
        let back: Value = serde_json::from_str(&s[start..end]).unwrap();
        assert_eq!(back, data);
    }
}
