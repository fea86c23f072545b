//! `scene.py`: the Blender script. The script itself is a fixed template (`scene.py` beside
//! this file, readable and testable as Python); this module turns a [`Scene`] into the JSON the
//! template embeds, in Blender's frame (x right, y away from the viewer, z up).

use serde::Serialize;
use serde_json::{Value, json};

use super::plant::{Camera, LENS_MM, SENSOR_MM, Scene};
use super::wind::{FPS, Wind};

/// The script template; `__SUMIE_SCENE__` is replaced by the scene's JSON.
const TEMPLATE: &str = include_str!("scene.py");
const SLOT: &str = "__SUMIE_SCENE__";

/// The scene as the script reads it (also written as `scene.json` beside the script).
#[must_use]
pub fn scene_json(scene: &Scene, texture_dir: &str) -> Value {
    let plants: Vec<Value> = scene
        .plants
        .iter()
        .map(|p| {
            let src = &scene.sources[p.source];
            let elements: Vec<Value> = p
                .elements
                .iter()
                .map(|e| {
                    let se = &src.elements[e.source];
                    let c = e.centre();
                    se.with_config(json!({
                        "name": format!("{}.element_{:03}", p.name, se.entry.id),
                        "texture": format!("{texture_dir}/{}", scene.texture_name(e.texture)),
                        "location": [c[0], -e.depth, c[1]],
                        "rotation_y": -e.tilt,
                        "size": e.size(),
                        "grid": e.grid,
                        "flip_u": e.flip_u,
                        "centre_m": e.centre_m,
                    }))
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
            })
        })
        .collect();
    let scenarios: serde_json::Map<String, Value> = Wind::ALL
        .iter()
        .map(|w| {
            (
                w.name().to_owned(),
                json!({ "frames": w.frames(), "keys": w.keys() }),
            )
        })
        .collect();
    let (lo, hi) = scene.bounds();
    let height = scene.plants.iter().map(|p| p.height_m).fold(0.0, f64::max);
    json!({
        "format": "sumie-scene",
        "version": 1,
        "generator": concat!("sumie ", env!("CARGO_PKG_VERSION")),
        "name": scene.name,
        "wind": scene.wind.name(),
        "fps": FPS,
        "scenarios": scenarios,
        "camera": camera_json(&scene.camera()),
        "wind_origin": [lo[0] - 0.1 * height, lo[1], f64::midpoint(lo[2], hi[2])],
        "plants_height_m": height,
        "plants": plants,
    })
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
    }
    serde_json::to_value(Cam {
        location: c.location,
        target: c.target,
        resolution: c.resolution,
        clip_start: c.clip_start,
        clip_end: c.clip_end,
        lens_mm: LENS_MM,
        sensor_mm: SENSOR_MM,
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
