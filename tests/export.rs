//! Export end to end, checked in real Blender: `sumie --auto` exports the orchid fixture, a
//! headless Blender runs the generated script and saves a .blend, and a second Blender process
//! (`export/inspect_blend.py`) measures it — objects, images, goal weights, soft body, wind, the
//! simulation and a render — for the tests below to judge. The glTF file goes through the Khronos
//! validator and back into Blender. Composed scenes and bad input are tested through the binary.
//!
//! Blender and the validator come from `scripts/setup`; without them these tests fail and say so.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use image::{Rgba, RgbaImage};
use serde_json::Value;
use sumie::export::Wind;
use sumie::scene::{BoxPx, ElementEntry, ElementsFile, Point, ScanRef};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn sumie(args: &[&OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sumie"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs Blender headless with `args` after `--background --factory-startup`.
fn blender(args: &[&OsStr]) -> Output {
    let o = Command::new("blender")
        .args([
            "--background",
            "--factory-startup",
            "--python-exit-code",
            "1",
        ])
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run blender ({e}): install it with scripts/setup"));
    assert!(
        o.status.success(),
        "blender {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        stderr(&o)
    );
    o
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// Files in `dir` whose name holds `needle` (leftover temporary folders).
fn leftovers(dir: &Path, needle: &str) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(needle))
        .collect()
}

/// The orchid fixture through `sumie --auto`, which also exports it: made once per run.
fn orchid() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("orchid.sumie");
        let o = sumie(&[
            "--auto".as_ref(),
            root().join("fixtures/orchid/capture.mp4").as_os_str(),
            root().join("fixtures/orchid/scan.jpg").as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains("sumie export:"), "{}", stderr(&o));
        (tmp, out)
    })
    .1
}

fn orchid_elements() -> ElementsFile {
    serde_json::from_str(&std::fs::read_to_string(orchid().join("elements.json")).unwrap()).unwrap()
}

/// What Blender made of the orchid's exported scene, measured in a second Blender process.
struct Built {
    inspection: Value,
    render: PathBuf,
    empty: PathBuf,
    _tmp: tempfile::TempDir,
}

const FRAMES: u32 = 40;

fn built() -> &'static Built {
    static BUILT: OnceLock<Built> = OnceLock::new();
    BUILT.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let blend = tmp.path().join("orchid.blend");
        let render = tmp.path().join("plant.png");
        let empty = tmp.path().join("empty.png");
        let report = tmp.path().join("inspection.json");
        let script = orchid().join("scene/scene.py");
        let o = blender(&[
            "--python".as_ref(),
            script.as_os_str(),
            "--".as_ref(),
            "--save".as_ref(),
            blend.as_os_str(),
            "--render".as_ref(),
            render.as_os_str(),
            "--percent".as_ref(),
            "20".as_ref(),
            "--samples".as_ref(),
            "2".as_ref(),
        ]);
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("sumie scene: built 1 plant(s)"), "{out}");
        assert!(blend.is_file() && render.is_file(), "{out}");
        blender(&[
            "--python".as_ref(),
            root().join("tests/export/inspect_blend.py").as_os_str(),
            "--".as_ref(),
            blend.as_os_str(),
            report.as_os_str(),
            empty.as_os_str(),
            FRAMES.to_string().as_ref(),
        ]);
        Built {
            inspection: read_json(&report),
            render,
            empty,
            _tmp: tmp,
        }
    })
}

fn plant() -> &'static Value {
    let plants = built().inspection["plants"].as_array().unwrap();
    assert_eq!(plants.len(), 1, "one plant collection");
    &plants[0]
}

fn elements() -> &'static [Value] {
    plant()["elements"].as_array().unwrap()
}

#[test]
fn auto_exports_the_session_it_writes() {
    let scene = orchid().join("scene");
    for f in ["scene.py", "plant.glb", "scene.json"] {
        assert!(scene.join(f).is_file(), "{f} missing");
    }
    let data = read_json(&scene.join("scene.json"));
    let n = orchid_elements().elements.len();
    assert_eq!(data["plants"][0]["elements"].as_array().unwrap().len(), n);
    assert_eq!(data["wind"], "breeze");
    assert_eq!(leftovers(orchid(), ".partial-"), Vec::<String>::new());
}

#[test]
fn blender_builds_one_plane_per_element_on_an_empty_at_the_anchor() {
    let n = orchid_elements().elements.len();
    assert_eq!(
        elements().len(),
        n,
        "mesh objects in the plant's collection"
    );
    let anchor = plant()["anchor"].as_str().unwrap();
    for e in elements() {
        assert_eq!(e["parent"].as_str(), Some(anchor), "{}", e["name"]);
        // A subdivided grid, so it can bend.
        assert!(e["faces"].as_u64().unwrap() >= 4, "{}", e["name"]);
    }
    let i = &built().inspection;
    assert_eq!(i["camera"], "Camera");
    assert_eq!(i["lights"].as_array().unwrap().len(), 1);
}

#[test]
fn every_plane_shows_its_packed_image_with_alpha_blended_and_double_sided() {
    for e in elements() {
        let name = &e["name"];
        assert!(e["image"].is_string(), "{name} has no image");
        assert_eq!(e["image_packed"], true, "{name}");
        assert_eq!(e["image_channels"], 4, "{name}");
        assert_eq!(e["image_alpha_mode"], "STRAIGHT", "{name}");
        assert_eq!(e["base_color_from"], "Color", "{name}");
        assert_eq!(e["alpha_from"], "Alpha", "{name}");
        assert_eq!(e["blend_method"], "BLEND", "{name}");
        assert_eq!(e["backface_culling"], false, "{name}");
    }
}

#[test]
fn layers_follow_painting_order_without_touching() {
    let order: Vec<(u32, f64)> = elements()
        .iter()
        .map(|e| {
            let id: u32 = e["name"]
                .as_str()
                .unwrap()
                .rsplit('_')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            (id, e["depth"].as_f64().unwrap())
        })
        .collect();
    let el = orchid_elements();
    let mut by_order: Vec<(u32, f64)> = order
        .iter()
        .map(|&(id, d)| (el.elements.iter().find(|e| e.id == id).unwrap().order, d))
        .collect();
    by_order.sort_by_key(|p| p.0);
    for w in by_order.windows(2) {
        // Nearer the camera (smaller world y, larger depth) when painted later, by 0.5 mm at least.
        assert!(w[1].1 - w[0].1 >= 0.0005, "{by_order:?}");
    }
}

#[test]
fn goal_weights_are_a_cosine_from_one_at_the_anchor_to_zero_at_the_farthest_tip() {
    let reach = plant()["reach_m"].as_f64().unwrap();
    let height = plant()["height_m"].as_f64().unwrap();
    let verts: Vec<(f64, f64, bool)> = elements()
        .iter()
        .flat_map(|e| e["verts"].as_array().unwrap())
        .map(|v| {
            (
                v["distance"].as_f64().unwrap(),
                v["weight"]
                    .as_f64()
                    .expect("every vertex is in the goal group"),
                v["inked"].as_bool().unwrap(),
            )
        })
        .collect();
    let cmp = |a: &&(f64, f64, bool), b: &&(f64, f64, bool)| a.0.total_cmp(&b.0);
    let nearest = verts.iter().min_by(cmp).unwrap();
    let farthest = verts.iter().max_by(cmp).unwrap();
    let tip = verts.iter().filter(|v| v.2).max_by(cmp).unwrap();
    assert!(nearest.1 >= 0.98, "weight at the anchor {nearest:?}");
    assert!(
        farthest.1 <= 0.02,
        "weight at the farthest vertex {farthest:?}"
    );
    // The reach is the farthest ink: the farthest inked vertex lies within a grid cell of it.
    let cell = height / 24.0;
    assert!(
        (tip.0 - reach).abs() <= cell,
        "reach {reach} vs inked tip {tip:?}"
    );
    assert!(tip.1 <= 0.1, "weight at the farthest inked vertex {tip:?}");
    let mut worst = 0.0f64;
    for &(d, w, _) in &verts {
        let want = (std::f64::consts::FRAC_PI_2 * (d / reach).min(1.0)).cos();
        worst = worst.max((w - want).abs());
    }
    assert!(worst <= 0.02, "weights leave the cosine by {worst}");
    // Weights fall with distance: the cosine, not a constant.
    assert!(verts.iter().any(|v| (0.3..0.7).contains(&v.1)));
}

#[test]
fn the_soft_body_uses_the_goal_group() {
    for e in elements() {
        assert_eq!(e["soft_body"], true, "{}", e["name"]);
        assert_eq!(e["use_goal"], true, "{}", e["name"]);
        assert_eq!(e["goal_group"], "goal", "{}", e["name"]);
    }
}

#[test]
fn the_wind_field_carries_the_scenarios_keyframes() {
    let i = &built().inspection;
    let wind = &i["wind"];
    assert_eq!(wind["action"], "wind.breeze");
    let actions: Vec<&str> = wind["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    for w in Wind::ALL {
        assert!(
            actions.contains(&format!("wind.{w}").as_str()),
            "{actions:?}"
        );
    }
    let keys = wind["keys"]["field.strength[0]"].as_array().unwrap();
    let want = Wind::Breeze.keys();
    assert_eq!(keys.len(), want.len());
    for (k, w) in keys.iter().zip(&want) {
        assert!(
            (k[0].as_f64().unwrap() - f64::from(w.frame)).abs() < 1e-6,
            "{k:?} {w:?}"
        );
        assert!(
            (k[1].as_f64().unwrap() - w.strength).abs() < 1e-6,
            "{k:?} {w:?}"
        );
    }
    let dir = wind["keys"]["rotation_euler[2]"].as_array().unwrap();
    for (k, w) in dir.iter().zip(&want) {
        assert!((k[1].as_f64().unwrap() - w.direction_deg.to_radians()).abs() < 1e-6);
    }
    assert!(wind["keys"]["field.noise[0]"].is_array());
    assert_eq!(i["frame_start"], 1);
    assert_eq!(i["frame_end"], Wind::Breeze.frames());
}

#[test]
fn the_soft_body_moves_the_tips_in_the_wind_but_not_the_root() {
    let m = &built().inspection["motion"];
    let height = plant()["height_m"].as_f64().unwrap();
    let far = m["far"]["moved"].as_f64().unwrap();
    let near = m["near"]["moved"].as_f64().unwrap();
    // At frame 40 a breeze has bent the farthest tip by more than 1% of the plant's height…
    assert!(
        far > 0.01 * height,
        "the farthest vertex moved {far} m: {m}"
    );
    // …while the vertex at the anchor stays within a tenth of a millimetre,
    assert!(
        near < 0.0001,
        "the vertex nearest the anchor moved {near} m: {m}"
    );
    // and nothing flew off.
    assert!(m["max_moved"].as_f64().unwrap() < 0.5 * height, "{m}");
}

#[test]
fn a_rendered_frame_shows_the_plant() {
    let b = built();
    let plant = image::open(&b.render).unwrap().to_rgb8();
    let empty = image::open(&b.empty).unwrap().to_rgb8();
    assert_eq!(plant.dimensions(), empty.dimensions());
    let (w, h) = plant.dimensions();
    let res = &b.inspection["resolution"];
    assert_eq!(
        (w, h),
        (
            res[0].as_u64().unwrap() as u32,
            res[1].as_u64().unwrap() as u32
        )
    );
    let bx: Vec<f64> = b.inspection["picture_box"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    // Camera-view coordinates have y up; images have rows down. One pixel of slack.
    let inside = |x: u32, y: u32| {
        let (u, v) = (
            (f64::from(x) + 0.5) / f64::from(w),
            1.0 - (f64::from(y) + 0.5) / f64::from(h),
        );
        let s = 1.0 / f64::from(w.min(h));
        u >= bx[0] - s && u <= bx[2] + s && v >= bx[1] - s && v <= bx[3] + s
    };
    let (mut changed_in, mut all_in, mut changed_out, mut darker) = (0u32, 0u32, 0u32, 0u32);
    for (x, y, p) in plant.enumerate_pixels() {
        let q = empty.get_pixel(x, y);
        let diff = (0..3)
            .map(|c| i32::from(p[c]).abs_diff(i32::from(q[c])))
            .max()
            .unwrap();
        if inside(x, y) {
            all_in += 1;
            if diff > 40 {
                changed_in += 1;
                let lum = |c: &image::Rgb<u8>| c.0.iter().map(|&v| u32::from(v)).sum::<u32>();
                if lum(p) < lum(q) {
                    darker += 1;
                }
            }
        } else if diff > 40 {
            changed_out += 1;
        }
    }
    let share = f64::from(changed_in) / f64::from(all_in.max(1));
    assert!(
        share > 0.03,
        "only {:.1}% of the plant's box differs from the empty scene",
        share * 100.0
    );
    assert!(
        f64::from(darker) > 0.9 * f64::from(changed_in),
        "ink is darker than paper"
    );
    assert!(
        changed_out <= (w * h) / 1000,
        "{changed_out} pixels changed outside the plant"
    );
}

/// The GLB's JSON chunk and binary chunk.
fn read_glb(path: &Path) -> (Value, Vec<u8>) {
    let b = std::fs::read(path).unwrap();
    let u = |at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap()) as usize;
    assert_eq!(&b[0..4], b"glTF");
    assert_eq!(u(4), 2);
    assert_eq!(u(8), b.len());
    let json_len = u(12);
    assert_eq!(&b[16..20], b"JSON");
    let json: Value = serde_json::from_slice(&b[20..20 + json_len]).unwrap();
    let at = 20 + json_len;
    let bin_len = u(at);
    assert_eq!(&b[at + 4..at + 8], b"BIN\0");
    (json, b[at + 8..at + 8 + bin_len].to_vec())
}

fn validate(glb: &Path) -> Value {
    let script = root().join("scripts/gltf-validate/validate.mjs");
    assert!(
        root()
            .join("scripts/gltf-validate/node_modules/gltf-validator")
            .is_dir(),
        "the glTF validator is not installed: run scripts/setup"
    );
    let o = Command::new("node")
        .arg(&script)
        .arg("--json")
        .arg(glb)
        .output()
        .expect("node runs");
    let text = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("validator said {text} {} ({e})", stderr(&o)))
}

#[test]
fn the_glb_passes_the_khronos_validator_with_zero_errors() {
    let report = validate(&orchid().join("scene/plant.glb"));
    let issues = &report["issues"];
    assert_eq!(issues["numErrors"], 0, "{issues:#}");
    assert_eq!(issues["numWarnings"], 0, "{issues:#}");
    let info = &report["info"];
    assert_eq!(info["animationCount"], 1, "{info:#}");
    assert_eq!(
        info["materialCount"].as_u64().unwrap() as usize,
        orchid_elements().elements.len()
    );
    assert_eq!(info["hasTextures"], true);
}

#[test]
fn the_glb_is_a_hierarchy_rooted_at_the_anchor_with_the_configs_fields() {
    let (json, _) = read_glb(&orchid().join("scene/plant.glb"));
    let el = orchid_elements();
    let nodes = json["nodes"].as_array().unwrap();
    let scene_nodes = json["scenes"][0]["nodes"].as_array().unwrap();
    let root_node = &nodes[scene_nodes[0].as_u64().unwrap() as usize];
    let children = root_node["children"].as_array().unwrap();
    assert_eq!(children.len(), el.elements.len());
    assert!(root_node["extras"]["reach_m"].as_f64().unwrap() > 0.0);
    assert_eq!(
        root_node["extras"]["anchor"]["x"],
        serde_json::json!(el.anchor.x)
    );
    for c in children {
        let n = &nodes[c.as_u64().unwrap() as usize];
        let id = n["extras"]["id"].as_u64().unwrap() as u32;
        let e = el.elements.iter().find(|e| e.id == id).unwrap();
        assert_eq!(n["extras"]["order"], e.order);
        assert_eq!(n["extras"]["image"], e.image.as_str());
        assert_eq!(n["extras"]["bbox_px"]["width"], e.bbox_px.width);
        let mesh = &json["meshes"][n["mesh"].as_u64().unwrap() as usize];
        let mat = &json["materials"][mesh["primitives"][0]["material"].as_u64().unwrap() as usize];
        assert_eq!(mat["alphaMode"], "BLEND");
        assert_eq!(mat["doubleSided"], true);
    }
}

#[test]
fn the_glb_sway_loops_and_swings_the_freest_elements_most() {
    let (json, bin) = read_glb(&orchid().join("scene/plant.glb"));
    let floats = |accessor: usize| -> Vec<f32> {
        let a = &json["accessors"][accessor];
        let v = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
        let at = v["byteOffset"].as_u64().unwrap_or(0) as usize;
        let len = v["byteLength"].as_u64().unwrap() as usize;
        bin[at..at + len]
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let anim = &json["animations"][0];
    let mut swings: Vec<(f64, f64)> = Vec::new();
    for ch in anim["channels"].as_array().unwrap() {
        assert_eq!(ch["target"]["path"], "rotation");
        let s = &anim["samplers"][ch["sampler"].as_u64().unwrap() as usize];
        let q = floats(s["output"].as_u64().unwrap() as usize);
        let angles: Vec<f64> = q
            .chunks(4)
            .map(|c| 2.0 * f64::from(c[2]).atan2(f64::from(c[3])))
            .collect();
        assert!(
            (angles[0] - angles[angles.len() - 1]).abs() < 1e-5,
            "the sway loops"
        );
        let (lo, hi) = angles
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let node = &json["nodes"][ch["target"]["node"].as_u64().unwrap() as usize];
        swings.push((node["extras"]["stiffness"].as_f64().unwrap(), hi - lo));
    }
    assert_eq!(swings.len(), orchid_elements().elements.len());
    swings.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (freest, stiffest) = (swings[0], swings[swings.len() - 1]);
    assert!(
        freest.1 > 0.02,
        "the freest element swings {} rad",
        freest.1
    );
    assert!(freest.1 > 2.0 * stiffest.1, "{swings:?}");
}

#[test]
fn the_glb_reimports_into_blender_with_the_same_node_count() {
    let glb = orchid().join("scene/plant.glb");
    let (json, _) = read_glb(&glb);
    let nodes = json["nodes"].as_array().unwrap().len();
    let expr = format!(
        "import bpy\nbpy.ops.wm.read_factory_settings(use_empty=True)\n\
         bpy.ops.import_scene.gltf(filepath={:?}, import_shading='SMOOTH')\n\
         print('SUMIE', len(bpy.data.objects), len([o for o in bpy.data.objects if o.type == 'MESH']), len(bpy.data.actions))",
        glb.display().to_string()
    );
    let o = blender(&["--python-expr".as_ref(), expr.as_ref()]);
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out
        .lines()
        .find_map(|l| l.strip_prefix("SUMIE "))
        .unwrap_or_else(|| panic!("no counts in {out}"));
    let counts: Vec<usize> = line.split(' ').map(|v| v.parse().unwrap()).collect();
    assert_eq!(counts[0], nodes, "objects after import: {line}");
    assert_eq!(counts[1], orchid_elements().elements.len(), "{line}");
    assert!(counts[2] >= 1, "the sway came in as an action: {line}");
}

#[test]
fn export_takes_the_wind_and_height_it_is_given() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("orchid.sumie");
    copy_dir(orchid(), &dir);
    let o = sumie(&[
        "export".as_ref(),
        dir.as_os_str(),
        "--wind".as_ref(),
        "storm".as_ref(),
        "--height".as_ref(),
        "0.8".as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = stderr(&o);
    assert!(
        line.contains("wind storm") && line.contains("plant.glb"),
        "{line}"
    );
    let data = read_json(&dir.join("scene/scene.json"));
    assert_eq!(data["wind"], "storm");
    assert!((data["plants"][0]["height_m"].as_f64().unwrap() - 0.8).abs() < 1e-12);
    // Exporting again replaces scene/ whole and leaves nothing behind.
    assert_eq!(leftovers(&dir, ".scene."), Vec::<String>::new());
}

// ---- composed scenes and bad input, on small hand-made sessions ----

/// A small session: a stalk from the anchor, a leaf and a petal (ids 0, 1, 2).
fn tiny_session(dir: &Path) {
    std::fs::create_dir_all(dir.join("elements")).unwrap();
    let (scan_w, scan_h) = (400u32, 600u32);
    let shapes: [(BoxPx, [u8; 3]); 3] = [
        (
            BoxPx {
                x: 190,
                y: 100,
                width: 20,
                height: 450,
            },
            [30, 30, 30],
        ),
        (
            BoxPx {
                x: 200,
                y: 300,
                width: 150,
                height: 120,
            },
            [60, 60, 60],
        ),
        (
            BoxPx {
                x: 160,
                y: 60,
                width: 80,
                height: 60,
            },
            [110, 110, 110],
        ),
    ];
    let mut entries = Vec::new();
    for (k, (b, c)) in shapes.iter().enumerate() {
        // An ellipse filling the box.
        let img = RgbaImage::from_fn(b.width, b.height, |x, y| {
            let u = (f64::from(x) + 0.5) / f64::from(b.width) * 2.0 - 1.0;
            let v = (f64::from(y) + 0.5) / f64::from(b.height) * 2.0 - 1.0;
            if u * u + v * v <= 1.0 {
                Rgba([c[0], c[1], c[2], 255])
            } else {
                Rgba([0, 0, 0, 0])
            }
        });
        let image = format!("elements/element_{k:03}.png");
        img.save(dir.join(&image)).unwrap();
        entries.push(ElementEntry {
            id: k as u32,
            image,
            order: k as u32,
            keyframe: 10 * k as u64,
            strokes: 1,
            bbox_px: *b,
            bbox: b.normalised(scan_w, scan_h),
            frames: None,
            role: sumie::scene::Role::Plant,
        });
    }
    let file = ElementsFile {
        format: ElementsFile::FORMAT.into(),
        version: ElementsFile::VERSION,
        scan: ScanRef {
            file: "scan.png".into(),
            width: scan_w,
            height: scan_h,
        },
        anchor: Point {
            x: 0.5,
            y: 550.0 / 600.0,
        },
        fps: None,
        elements: entries,
    };
    std::fs::write(
        dir.join("elements.json"),
        serde_json::to_string_pretty(&file).unwrap(),
    )
    .unwrap();
}

fn export_fails(dir: &Path, needles: &[&str]) {
    let o = sumie(&["export".as_ref(), dir.as_os_str()]);
    let err = stderr(&o);
    assert!(!o.status.success(), "expected failure: {err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    if dir.is_dir() {
        assert_eq!(leftovers(dir, ".scene."), Vec::<String>::new());
    }
}

#[test]
fn a_missing_elements_json_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    export_fails(tmp.path(), &["elements.json", "is missing", "sumie --auto"]);
}

#[test]
fn an_invalid_elements_json_is_named_with_its_line() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(tmp.path());
    std::fs::write(
        tmp.path().join("elements.json"),
        "{\n  \"format\": \"sumie-elements\",\n  oops\n}",
    )
    .unwrap();
    export_fails(tmp.path(), &["elements.json", "not a valid", "line 3"]);
    let mut f: ElementsFile = {
        tiny_session(tmp.path());
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("elements.json")).unwrap())
            .unwrap()
    };
    f.version = 9;
    std::fs::write(
        tmp.path().join("elements.json"),
        serde_json::to_string(&f).unwrap(),
    )
    .unwrap();
    export_fails(tmp.path(), &["elements.json", "version 9"]);
}

#[test]
fn a_missing_image_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(tmp.path());
    std::fs::remove_file(tmp.path().join("elements/element_001.png")).unwrap();
    export_fails(tmp.path(), &["element_001.png", "is missing", "element 1"]);
}

#[test]
fn an_image_without_alpha_is_refused_as_not_rgba() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(tmp.path());
    image::RgbImage::new(80, 60)
        .save(tmp.path().join("elements/element_002.png"))
        .unwrap();
    export_fails(tmp.path(), &["element_002.png", "not RGBA"]);
}

#[test]
fn an_image_of_the_wrong_size_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(tmp.path());
    RgbaImage::new(5, 5)
        .save(tmp.path().join("elements/element_000.png"))
        .unwrap();
    export_fails(tmp.path(), &["element_000.png", "5×5", "20×450"]);
}

#[test]
fn an_unknown_wind_lists_the_choices() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(tmp.path());
    let o = sumie(&[
        "export".as_ref(),
        tmp.path().as_os_str(),
        "--wind".as_ref(),
        "hurricane".as_ref(),
    ]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("hurricane") && err.contains("breeze") && err.contains("storm"),
        "{err}"
    );
    assert!(!tmp.path().join("scene").exists());
}

#[test]
fn a_failed_export_keeps_the_previous_scene() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(tmp.path());
    let o = sumie(&["export".as_ref(), tmp.path().as_os_str()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(tmp.path().join("scene/plant.glb")).unwrap();
    std::fs::remove_file(tmp.path().join("elements/element_002.png")).unwrap();
    export_fails(tmp.path(), &["element_002.png"]);
    assert_eq!(
        std::fs::read(tmp.path().join("scene/plant.glb")).unwrap(),
        before
    );
    let o = sumie(&[
        "export".as_ref(),
        tmp.path().as_os_str(),
        "--height=-1".as_ref(),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("positive"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_stray_speck_is_trimmed_off_the_exported_element() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(tmp.path());
    // A 3×3 speck in the leaf's empty corner, as pale late elements pick up.
    let p = tmp.path().join("elements/element_001.png");
    let mut img = image::open(&p).unwrap().to_rgba8();
    for (x, y) in (0..3).flat_map(|x| (0..3).map(move |y| (x, y))) {
        img.put_pixel(x, y, Rgba([0, 0, 0, 255]));
    }
    img.save(&p).unwrap();
    let o = sumie(&["export".as_ref(), tmp.path().as_os_str()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 trimmed"), "{}", stderr(&o));
}

fn write_layout(dir: &Path, seed: u64) -> PathBuf {
    tiny_session(&dir.join("tiny.sumie"));
    copy_dir(orchid(), &dir.join("orchid.sumie"));
    let layout = dir.join("garden.toml");
    std::fs::write(
        &layout,
        format!(
            "wind = \"gusty\"\nseed = {seed}\n\n\
             [[plant]]\nsession = \"orchid.sumie\"\nposition = [0.0, 0.0]\ndrop = [7, 8, 9]\nclones = 2\nspread = 0.5\nvary = 0.2\n\n\
             [[plant]]\nsession = \"tiny.sumie\"\nposition = [0.6, 0.3]\nheight = 0.3\nmirror = true\nkeep = [0, 1]\n"
        ),
    )
    .unwrap();
    layout
}

fn compose(layout: &Path, out: &Path) -> Output {
    sumie(&[
        "scene".as_ref(),
        "compose".as_ref(),
        layout.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ])
}

#[test]
fn compose_places_clones_with_seeded_variation_and_drops_elements() {
    let tmp = tempfile::tempdir().unwrap();
    let layout = write_layout(tmp.path(), 7);
    let out = tmp.path().join("garden");
    let o = compose(&layout, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("in 4 plants"), "{}", stderr(&o));
    let data = read_json(&out.join("scene.json"));
    assert_eq!(data["wind"], "gusty");
    let plants = data["plants"].as_array().unwrap();
    let names: Vec<&str> = plants.iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["orchid", "orchid.2", "orchid.3", "tiny"]);
    let ids = |p: &Value| -> Vec<u64> {
        p["elements"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["id"].as_u64().unwrap())
            .collect()
    };
    let n = orchid_elements().elements.len() as u64;
    let kept: Vec<u64> = (0..n).filter(|i| ![7, 8, 9].contains(i)).collect();
    for p in &plants[..3] {
        assert_eq!(ids(p), kept, "{}", p["name"]);
    }
    assert_eq!(ids(&plants[3]), [0, 1]);
    assert_eq!(plants[3]["mirror"], true);
    // The original stands where it is told; clones vary within the layout's bounds.
    assert_eq!(plants[0]["location"], serde_json::json!([0.0, 0.0, 0.0]));
    assert!((plants[0]["height_m"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    for c in &plants[1..3] {
        let l = c["location"].as_array().unwrap();
        let r = l[0].as_f64().unwrap().hypot(l[1].as_f64().unwrap());
        assert!(r <= 0.5 + 1e-9, "{l:?}");
        let h = c["height_m"].as_f64().unwrap();
        assert!((0.4..=0.6).contains(&h) && (h - 0.5).abs() > 1e-6, "{h}");
    }
    assert_ne!(plants[1]["location"], plants[2]["location"]);
    // The same seed gives the same scene; another seed another.
    let again = tmp.path().join("again");
    assert!(compose(&layout, &again).status.success());
    assert_eq!(
        read_json(&again.join("scene.json"))["plants"],
        data["plants"]
    );
    let other = write_layout(&tmp.path().join("other"), 8);
    let o = compose(&other, &tmp.path().join("other-out"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(
        read_json(&tmp.path().join("other-out/scene.json"))["plants"][1]["location"],
        plants[1]["location"]
    );
    // Same two outputs: the glTF validates, Blender builds every plant.
    let report = validate(&out.join("scene.glb"));
    assert_eq!(report["issues"]["numErrors"], 0, "{:#}", report["issues"]);
    let expected: usize = plants
        .iter()
        .map(|p| p["elements"].as_array().unwrap().len())
        .sum();
    let blend = tmp.path().join("garden.blend");
    let o = blender(&[
        "--python".as_ref(),
        out.join("scene.py").as_os_str(),
        "--".as_ref(),
        "--save".as_ref(),
        blend.as_os_str(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(&format!(
            "built 4 plant(s), {expected} elements, wind gusty"
        )),
        "{text}"
    );
}

#[test]
fn a_layout_naming_a_missing_session_names_both() {
    let tmp = tempfile::tempdir().unwrap();
    let layout = tmp.path().join("garden.toml");
    std::fs::write(&layout, "[[plant]]\nsession = \"nowhere.sumie\"\n").unwrap();
    let out = tmp.path().join("out");
    let o = compose(&layout, &out);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("garden.toml")
            && err.contains("nowhere.sumie")
            && err.contains("elements.json"),
        "{err}"
    );
    assert!(!out.exists());
    assert_eq!(leftovers(tmp.path(), ".partial-"), Vec::<String>::new());
}

#[test]
fn a_bad_layout_is_named_with_its_line() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(&tmp.path().join("tiny.sumie"));
    let layout = tmp.path().join("garden.toml");
    std::fs::write(
        &layout,
        "wind = \"breeze\"\n[[plant]]\nsession = \"tiny.sumie\"\ndrop = [42]\n",
    )
    .unwrap();
    let o = compose(&layout, &tmp.path().join("out"));
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("garden.toml") && err.contains("element 42"),
        "{err}"
    );
    std::fs::write(
        &layout,
        "wind = \"hurricane\"\n[[plant]]\nsession = \"tiny.sumie\"\n",
    )
    .unwrap();
    let o = compose(&layout, &tmp.path().join("out"));
    let err = stderr(&o);
    assert!(
        !o.status.success()
            && err.contains("garden.toml")
            && err.contains("hurricane")
            && err.contains("line 1"),
        "{err}"
    );
}

#[test]
fn compose_refuses_an_out_folder_holding_other_files() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(&tmp.path().join("tiny.sumie"));
    let layout = tmp.path().join("garden.toml");
    std::fs::write(&layout, "[[plant]]\nsession = \"tiny.sumie\"\n").unwrap();
    let out = tmp.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = compose(&layout, &out);
    assert!(
        !o.status.success() && stderr(&o).contains("not a sumie scene"),
        "{}",
        stderr(&o)
    );
    assert!(out.join("notes.txt").is_file());
}
