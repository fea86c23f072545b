//! Export end to end, checked in real Blender: `sumie --auto` exports the orchid fixture, a
//! headless Blender runs the generated script and saves a .blend, and other Blender processes
//! measure it — `export/inspect_blend.py` (objects, materials, goal weights, soft bodies, wind,
//! and the motion 40 frames into a breeze), `export/fidelity.py` (the rest frame against the
//! scan, the replay against the arrival map) and `export/winds.py` (every wind scenario) — for
//! the tests below to judge. The glTF file goes through the Khronos validator and back into
//! Blender. Composed scenes, inscriptions, old sessions and bad input are tested through the
//! binary. The figures print with `-- --nocapture`.
//!
//! Blender and the validator come from `scripts/setup`; without them these tests fail and say so.

use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use image::{Rgba, RgbaImage};
use serde_json::{Value, json};
use sumie::export::Wind;
use sumie::scene::{BoxPx, ElementEntry, ElementsFile, Point, Role, ScanRef};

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

/// Builds the scene `script` with its `options` and saves it to `blend`; returns the script's
/// result line.
fn build(script: &Path, blend: &Path, options: &[&str]) -> String {
    let mut args: Vec<&OsStr> = vec![
        "--python".as_ref(),
        script.as_os_str(),
        "--".as_ref(),
        "--save".as_ref(),
        blend.as_os_str(),
    ];
    args.extend(options.iter().map(OsStr::new));
    let o = blender(&args);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let line = out
        .lines()
        .find(|l| l.starts_with("sumie scene:"))
        .unwrap_or_else(|| panic!("no result line in {out}"))
        .to_owned();
    assert!(blend.is_file(), "{out}");
    line
}

/// Runs one of the measuring scripts in `tests/export/` with `args`.
fn measure(script: &str, args: &[&OsStr]) -> Output {
    let path = root().join("tests/export").join(script);
    let mut all: Vec<&OsStr> = vec!["--python".as_ref(), path.as_os_str(), "--".as_ref()];
    all.extend_from_slice(args);
    blender(&all)
}

/// What `inspect_blend.py` finds in `blend`, `frames` frames into the wind.
fn inspect(blend: &Path, frames: u32, points: Option<&Value>) -> Value {
    let out = blend.with_extension("json");
    let pts = blend.with_extension("points.json");
    let frames = frames.to_string();
    let mut args: Vec<&OsStr> = vec![blend.as_os_str(), out.as_os_str(), frames.as_ref()];
    if let Some(p) = points {
        std::fs::write(&pts, p.to_string()).unwrap();
        args.push(pts.as_os_str());
    }
    measure("inspect_blend.py", &args);
    read_json(&out)
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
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

fn scene_json(session: &Path) -> Value {
    read_json(&session.join("scene/scene.json"))
}

/// How far into the breeze the motion is measured.
const FRAMES: u32 = 40;

/// The orchid's exported scene built in Blender (replay on, as exported) and measured; and the
/// same scene under the paper's motion (`--motion paper`, sumie's model before), measured at
/// the same tips.
struct Built {
    blend: PathBuf,
    inspection: Value,
    paper: Value,
    _tmp: tempfile::TempDir,
}

fn built() -> &'static Built {
    static BUILT: OnceLock<Built> = OnceLock::new();
    BUILT.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let script = orchid().join("scene/scene.py");
        let blend = tmp.path().join("orchid.blend");
        let line = build(&script, &blend, &[]);
        assert!(
            line.contains("built 1 plant(s)") && line.contains("replay 1×"),
            "{line}"
        );
        let inspection = inspect(&blend, FRAMES, None);
        let tips: serde_json::Map<String, Value> = inspection["motion"]["elements"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| {
                (
                    e["name"].as_str().unwrap().to_owned(),
                    json!([e["tip_rest"]]),
                )
            })
            .collect();
        let paper_blend = tmp.path().join("paper.blend");
        build(
            &script,
            &paper_blend,
            &["--motion", "paper", "--replay", "off"],
        );
        let paper = inspect(&paper_blend, FRAMES, Some(&Value::Object(tips)));
        Built {
            blend,
            inspection,
            paper,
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

/// The orchid's rest frame against the scan and its replay against the arrival map.
fn fidelity() -> &'static Value {
    static FIDELITY: OnceLock<(tempfile::TempDir, Value)> = OnceLock::new();
    &FIDELITY
        .get_or_init(|| {
            let tmp = tempfile::tempdir().unwrap();
            let out = tmp.path().join("fidelity.json");
            let pngs = tmp.path().join("png");
            measure(
                "fidelity.py",
                &[
                    built().blend.as_os_str(),
                    orchid().as_os_str(),
                    out.as_os_str(),
                    pngs.as_os_str(),
                    "100".as_ref(),
                    "52".as_ref(),
                ],
            );
            let v = read_json(&out);
            (tmp, v)
        })
        .1
}

/// The element with the longest midline, and its motion summary.
fn longest(motion: &Value) -> &Value {
    motion["elements"]
        .as_array()
        .unwrap()
        .iter()
        .max_by(|a, b| f(&a["length_m"]).total_cmp(&f(&b["length_m"])))
        .expect("elements moved")
}

/// The cosine profile of item 1: how far a point `share` of the way along an element moves
/// against its tip, when its stiffness is cos(π/2 · share).
fn cosine_profile(share: f64) -> f64 {
    1.0 - (FRAC_PI_2 * share).cos()
}

/// A binned displacement profile against the tip's displacement, and its largest departure from
/// the cosine profile at the bins' middles.
fn against_cosine(profile: &[Value], tip: f64) -> (Vec<f64>, Vec<f64>, f64) {
    let bins: Vec<f64> = profile.iter().map(f).collect();
    let n = bins.len() as f64;
    let ours: Vec<f64> = bins.iter().map(|b| b / tip).collect();
    let want: Vec<f64> = (0..bins.len())
        .map(|k| cosine_profile((k as f64 + 0.5) / n))
        .collect();
    let worst = ours
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    (ours, want, worst)
}

fn rounded(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| (x * 100.0).round() / 100.0).collect()
}

#[test]
fn auto_exports_the_session_it_writes_with_its_timing() {
    let scene = orchid().join("scene");
    for f in ["scene.py", "plant.glb", "scene.json"] {
        assert!(scene.join(f).is_file(), "{f} missing");
    }
    let data = scene_json(orchid());
    let el = orchid_elements();
    let n = el.elements.len();
    let exported = data["plants"][0]["elements"].as_array().unwrap();
    assert_eq!(exported.len(), n);
    assert_eq!(data["wind"], "breeze");
    assert_eq!(data["replay"]["speed"], 1.0);
    assert_eq!(data["camera"]["ortho"].as_array().unwrap().len(), 2);
    for e in exported {
        // Every element's timing texture is written beside its ink.
        let t = e["timing"]["texture"].as_str().unwrap();
        assert!(scene.join(t).is_file(), "{t}");
        let (first, last) = (
            e["timing"]["first"].as_u64().unwrap(),
            e["timing"]["last"].as_u64().unwrap(),
        );
        let window = el
            .elements
            .iter()
            .find(|x| u64::from(x.id) == e["id"].as_u64().unwrap())
            .unwrap()
            .frames
            .unwrap();
        // Its ink had begun to arrive by the time its strokes began (overlaps came with the
        // ink beneath, earlier) and was all there when they ended.
        assert!(first <= window[0] + 2 && last + 2 >= window[1], "{e:#}");
    }
    assert_eq!(leftovers(orchid(), ".partial-"), Vec::<String>::new());
}

#[test]
fn blender_builds_one_mesh_per_element_each_growing_from_the_anchor_or_another_element() {
    let n = orchid_elements().elements.len();
    assert_eq!(
        elements().len(),
        n,
        "mesh objects in the plant's collection"
    );
    let anchor = plant()["anchor"].as_str().unwrap();
    let names: Vec<&str> = elements()
        .iter()
        .map(|e| e["name"].as_str().unwrap())
        .collect();
    let mut hanging = 0;
    for e in elements() {
        let name = &e["name"];
        match e["parent_type"].as_str().unwrap() {
            "OBJECT" => assert_eq!(e["parent"].as_str(), Some(anchor), "{name}"),
            "VERTEX_3" => {
                hanging += 1;
                let p = e["parent"].as_str().unwrap();
                assert!(
                    names.contains(&p) && e["grows_from"] == p,
                    "{name} hangs from {p}"
                );
            }
            other => panic!("{name} is parented as {other}"),
        }
        // A mesh over its ink, fine enough to bend smoothly; the floor after the soft body.
        assert!(e["faces"].as_u64().unwrap() >= 16, "{name}");
        assert_eq!(e["modifiers"], json!(["SOFT_BODY", "NODES"]), "{name}");
    }
    println!("{hanging} of {n} orchid elements grow from another element");
    assert!(
        hanging >= 1,
        "the petals grow from the stalk, not from the anchor"
    );
    let i = &built().inspection;
    assert_eq!(i["camera"], "Camera");
    assert_eq!(i["lights"].as_array().unwrap().len(), 1);
}

#[test]
fn every_mesh_shows_its_packed_ink_unlit_with_the_replay_in_its_material() {
    for e in elements() {
        let name = &e["name"];
        assert!(e["image"].is_string(), "{name} has no image");
        assert_eq!(e["image_packed"], true, "{name}");
        assert_eq!(e["image_channels"], 4, "{name}");
        assert_eq!(e["image_alpha_mode"], "STRAIGHT", "{name}");
        assert_eq!(e["emission_from"], "TEX_IMAGE.Color", "{name}");
        // Alpha times the reveal: the mix is driven by a product, not the alpha alone.
        assert_eq!(e["mix_from"], "MATH.Value", "{name}");
        assert!(e["timing"].is_string(), "{name}");
        assert_eq!(e["timing_colorspace"], "Non-Color", "{name}");
        assert_eq!(e["blend_method"], "BLEND", "{name}");
        assert_eq!(e["backface_culling"], false, "{name}");
        let size = e["image_size"].as_array().unwrap();
        assert!(
            size.iter().all(|s| s.as_u64().unwrap() <= 4096),
            "{name} {size:?}"
        );
    }
}

#[test]
fn layers_follow_painting_order_without_touching() {
    let el = orchid_elements();
    let mut by_order: Vec<(u32, f64)> = elements()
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
            let order = el.elements.iter().find(|x| x.id == id).unwrap().order;
            (order, f(&e["depth"]))
        })
        .collect();
    by_order.sort_by_key(|p| p.0);
    for w in by_order.windows(2) {
        // Nearer the camera (smaller world y, larger depth) when painted later, by 0.5 mm at least.
        assert!(w[1].1 - w[0].1 >= 0.0005, "{by_order:?}");
    }
}

#[test]
fn goals_are_a_cosine_along_each_element_from_its_attachment_over_the_full_range() {
    let mut worst = 0.0f64;
    let mut middling = 0;
    for e in elements() {
        let name = &e["name"];
        assert_eq!(e["soft_body"], true, "{name}");
        assert_eq!(e["use_goal"], true, "{name}");
        assert_eq!(e["goal_group"], "goal", "{name}");
        assert!(
            f(&e["goal_min"]).abs() < 1e-9 && (f(&e["goal_max"]) - 1.0).abs() < 1e-9,
            "{name}: the full range"
        );
        let length = f(&e["length_m"]);
        let verts = e["verts"].as_array().unwrap();
        let mut at_start = false;
        let mut at_tip = false;
        for v in verts {
            let along = f(&v["along"]);
            let w = f(&v["weight"]);
            // Blender springs with the goal to the 4th power: that is the cosine.
            let goal = w.powi(4);
            let want = (FRAC_PI_2 * (along / length).min(1.0)).cos();
            worst = worst.max((goal - want).abs());
            at_start |= along.abs() < 1e-9 && (w - 1.0).abs() < 1e-6;
            at_tip |= (along - length).abs() < 1e-5 && goal < 1e-3;
            if (0.3..0.7).contains(&goal) {
                middling += 1;
            }
        }
        assert!(at_start, "{name} is pinned where it attaches");
        assert!(at_tip, "{name}'s tip is free");
    }
    assert!(worst <= 0.02, "goals leave the cosine by {worst}");
    assert!(
        middling > 100,
        "the cosine falls along each element, not in a step"
    );
}

#[test]
fn long_thin_leaves_droop_under_gravity_and_short_petals_do_not() {
    let data = scene_json(orchid());
    let knob = f(&data["droop"]);
    let mut drooping = Vec::new();
    for e in elements() {
        let name = e["name"].as_str().unwrap();
        let exported = data["plants"][0]["elements"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["name"] == name)
            .unwrap();
        let (droop, length, width) = (
            f(&exported["droop"]),
            f(&exported["length_m"]),
            f(&exported["width_m"]),
        );
        // The soft body feels 1 % of gravity per unit of droop, scaled by the knob.
        assert!(
            (f(&e["gravity"]) - 0.01 * knob * droop).abs() < 1e-6,
            "{name}"
        );
        if droop > 0.0 {
            drooping.push(name);
            assert!(length > 5.0 * width, "{name} is not long and thin");
        }
        if length < 0.1 {
            assert!(droop.abs() < 1e-12, "{name}, a petal, droops");
        }
    }
    println!("drooping at --droop {knob}: {drooping:?}");
    assert!(drooping.len() >= 4, "the long leaves droop: {drooping:?}");
}

#[test]
fn the_wind_field_carries_the_scenarios_keyframes_after_the_replay() {
    let i = &built().inspection;
    let wind = &i["wind"];
    let start = f(&i["wind_start"]);
    assert!(
        start > 100.0,
        "the replay comes first: the wind starts at frame {start}"
    );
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
            (f(&k[0]) - (start - 1.0 + f64::from(w.frame))).abs() < 1e-6,
            "{k:?} {w:?}"
        );
        assert!((f(&k[1]) - w.strength).abs() < 1e-6, "{k:?} {w:?}");
    }
    // The wind turns within the painting's plane, where the camera sees the plant sway.
    let dir = wind["keys"]["rotation_euler[1]"].as_array().unwrap();
    for (k, w) in dir.iter().zip(&want) {
        assert!((f(&k[1]) - (FRAC_PI_2 - w.direction_deg.to_radians())).abs() < 1e-6);
    }
    assert!(wind["keys"]["field.noise[0]"].is_array());
    assert_eq!(i["frame_start"], 1);
    assert!((f(&i["frame_end"]) - (start - 1.0 + f64::from(Wind::Breeze.frames()))).abs() < 1e-9);
}

#[test]
fn the_whole_plant_sways_about_its_anchor_with_the_wind() {
    let i = &built().inspection;
    let start = f(&i["wind_start"]);
    let keys = plant()["base_keys"]
        .as_array()
        .expect("the anchor is keyed");
    assert!(
        keys.iter().all(|k| f(&k[0]) >= start),
        "still during the replay"
    );
    assert!(f(&keys[0][1]).abs() < 1e-9);
    let peak = keys
        .iter()
        .map(|k| f(&k[1]))
        .fold(0.0, f64::max)
        .to_degrees();
    println!("the breeze leans the orchid up to {peak:.2}° about its anchor");
    assert!((0.5..3.0).contains(&peak), "{peak}°");
    // The anchor's own vertex stays at the anchor: the base sways, the root does not slide.
    let m = &i["motion"];
    assert!(f(&m["near"]["distance"]) < 0.005, "{m}");
    assert!(f(&m["near"]["moved"]) < 0.001, "{m}");
}

#[test]
fn a_long_leaf_bends_progressively_and_its_tip_moves_twice_as_far_as_before() {
    let m = &built().inspection["motion"];
    let leaf = longest(m);
    let (ours, want, worst) = against_cosine(
        leaf["profile_plant"].as_array().unwrap(),
        f(&leaf["tip_plant"]),
    );
    let name = leaf["name"].as_str().unwrap();
    println!(
        "{name} ({:.3} m, the longest) at frame {FRAMES} of a breeze, displacement along it against its tip's (in the plant's frame):\n  measured {:?}\n  cosine   {:?}\n  largest difference {worst:.3}",
        f(&leaf["length_m"]),
        rounded(&ours),
        rounded(&want)
    );
    assert!(
        ours.windows(2).all(|w| w[1] >= w[0]),
        "rises from attachment to tip: {ours:?}"
    );
    assert!(worst <= 0.1, "follows the cosine within 10 %: {worst}");
    let tip = f(&leaf["tip_world"]);
    let before = f(&built().paper["points"][name][0]["world"]);
    println!(
        "its tip moved {:.1} mm; under the paper's motion (sumie before) {:.1} mm: {:.1}×",
        tip * 1000.0,
        before * 1000.0,
        tip / before
    );
    assert!(tip >= 2.0 * before, "{tip} vs {before}");
    let clearance = f(&m["floor_clearance"]);
    println!(
        "lowest any vertex came to the floor: {:.2} mm",
        clearance * 1000.0
    );
    assert!(
        clearance >= -1e-6,
        "a vertex went {clearance} m through the floor"
    );
    let height = f(&plant()["height_m"]);
    assert!(f(&m["max_moved"]) < 0.5 * height, "nothing flies off: {m}");
    assert_eq!(m["finite"], true);
}

#[test]
fn every_wind_scenario_stays_stable_and_above_the_floor() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("winds.json");
    let script = orchid().join("scene/scene.py");
    measure(
        "winds.py",
        &[script.as_os_str(), out.as_os_str(), "72".as_ref()],
    );
    let r = read_json(&out);
    let height = f(&built().inspection["plants"][0]["height_m"]);
    for w in Wind::ALL {
        let s = &r[w.name()];
        println!(
            "{w:>6}: over 3 s, the longest leaf's tip moved up to {:.1} mm, any vertex up to {:.1} mm; closest to the floor {:.2} mm",
            f(&s["tip_max"]) * 1000.0,
            f(&s["max_moved"]) * 1000.0,
            f(&s["floor_clearance"]) * 1000.0
        );
        assert_eq!(s["finite"], true, "{w}");
        assert!(f(&s["max_moved"]) < 0.6 * height, "{w}: {s}");
        assert!(
            f(&s["tip_max"]) < 0.5 * f(&s["longest_length_m"]),
            "{w}: {s}"
        );
        assert!(f(&s["floor_clearance"]) >= -1e-6, "{w}: {s}");
    }
    assert!(
        f(&r["storm"]["tip_max"]) > 2.0 * f(&r["calm"]["tip_max"]),
        "{r}"
    );
}

#[test]
fn at_rest_the_render_is_the_scan_over_the_plants_ink() {
    let r = &fidelity()["rest"];
    println!(
        "rest frame ({}×{}) against the scan over the plant's {} ink pixels: mean absolute difference {:.2} grey levels (inside the edge {:.2}); overlaps ({} px) {:+.2} on average; the root ({} px) at most {:.1} levels paler in its core ({} px, 2 px inside every edge), {:.1} as a 3×3 tone, {:.1} at its palest single pixel ({} px over 20), on average {:+.2}",
        r["size"][0],
        r["size"][1],
        r["ink_pixels"],
        f(&r["mean_abs_diff"]),
        f(&r["inside_mean_abs_diff"]),
        r["overlap_pixels"],
        f(&r["overlap_mean_diff"]),
        r["root_pixels"],
        f(&r["root_core_palest_pixel"]),
        r["root_core_pixels"],
        f(&r["root_palest"]),
        f(&r["root_palest_pixel"]),
        r["root_pale_pixels"],
        f(&r["root_mean_diff"]),
    );
    assert!(f(&r["mean_abs_diff"]) <= 6.0, "{r:#}");
    assert!(f(&r["root_core_palest_pixel"]) <= 20.0, "{r:#}");
    assert!(f(&r["root_palest"]) <= 20.0, "{r:#}");
    // The rest camera renders the scan's own pixels, one texel each: no pixel of the root, its
    // edges included, is paler than the scan by more than 20 levels.
    assert!(f(&r["root_palest_pixel"]) <= 20.0, "{r:#}");
    assert_eq!(r["root_pale_pixels"], 0, "{r:#}");
    assert_eq!(
        r["size"],
        json!([1500, 2000]),
        "the scan's resolution: {r:#}"
    );
    assert!(r["root_core_pixels"].as_u64().unwrap() > 1000, "{r:#}");
    assert!(r["root_pixels"].as_u64().unwrap() > 100, "{r:#}");
    // Overlaps neither darkened twice nor paled.
    assert!(f(&r["overlap_mean_diff"]).abs() <= 6.0, "{r:#}");
    assert!(r["overlap_pixels"].as_u64().unwrap() > 100, "{r:#}");
    assert!(
        r["shown_away"].as_u64().unwrap() < 50,
        "ink away from the plant: {r:#}"
    );
}

#[test]
fn the_replay_shows_the_ink_that_had_arrived_by_each_moment() {
    let r = &fidelity()["replay"];
    // The replay is judged against the rest frame's cells: those must be the plant's.
    println!(
        "rest frame's cells against the plant's: IoU {:.3}",
        f(&r["rest_iou"])
    );
    assert!(f(&r["rest_iou"]) >= 0.85, "{r:#}");
    let samples = r["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 5);
    for s in samples {
        println!(
            "replay frame {:>4} (video frame {:>6.1}): {:>5} cells shown, {:>5} arrived, IoU {:.3}",
            s["frame"],
            f(&s["video_frame"]),
            s["shown_cells"],
            s["arrived_cells"],
            f(&s["iou"])
        );
        // Measured 0.994–1.000 on the bundled orchid.
        assert!(f(&s["iou"]) >= 0.97, "{s}");
    }
    // The painting grows: each moment shows more than the last.
    let shown: Vec<u64> = samples
        .iter()
        .map(|s| s["shown_cells"].as_u64().unwrap())
        .collect();
    assert!(shown.windows(2).all(|w| w[1] > w[0]), "{shown:?}");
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

/// The floats of glTF accessor `accessor`.
fn floats(json: &Value, bin: &[u8], accessor: usize) -> Vec<f32> {
    let a = &json["accessors"][accessor];
    let v = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let at = v["byteOffset"].as_u64().unwrap_or(0) as usize;
    let len = v["byteLength"].as_u64().unwrap() as usize;
    bin[at..at + len]
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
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
fn the_glb_passes_the_khronos_validator_with_no_errors_and_no_warnings() {
    let report = validate(&orchid().join("scene/plant.glb"));
    let issues = &report["issues"];
    println!(
        "plant.glb: {} errors, {} warnings, {} infos",
        issues["numErrors"], issues["numWarnings"], issues["numInfos"]
    );
    assert_eq!(issues["numErrors"], 0, "{issues:#}");
    assert_eq!(issues["numWarnings"], 0, "{issues:#}");
    let info = &report["info"];
    // The painting, then the sway; and the sway alone, to loop.
    assert_eq!(info["animationCount"], 2, "{info:#}");
    assert_eq!(
        info["materialCount"].as_u64().unwrap() as usize,
        orchid_elements().elements.len()
    );
    assert_eq!(info["hasTextures"], true);
    assert_eq!(info["hasMorphTargets"], true);
}

#[test]
fn the_glb_is_a_hierarchy_from_the_anchor_with_each_element_where_it_grows() {
    let (json, _) = read_glb(&orchid().join("scene/plant.glb"));
    let el = orchid_elements();
    let nodes = json["nodes"].as_array().unwrap();
    let scene_nodes = json["scenes"][0]["nodes"].as_array().unwrap();
    let root_node = &nodes[scene_nodes[0].as_u64().unwrap() as usize];
    assert_eq!(root_node["extras"]["anchor"]["x"], json!(el.anchor.x));
    let base = &nodes[root_node["children"][0].as_u64().unwrap() as usize];
    assert_eq!(
        base["name"].as_str().unwrap().rsplit('.').next(),
        Some("base")
    );
    // Every element's ink node, with the config's fields, under its pivot; pivots under the
    // base or under the pivot of the element they grow from.
    let mut seen = 0;
    let mut nested = 0;
    let mut stack: Vec<(usize, usize)> = base["children"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c.as_u64().unwrap() as usize, 0))
        .collect();
    while let Some((n, depth)) = stack.pop() {
        let node = &nodes[n];
        let kids = node["children"].as_array().unwrap();
        let ink = &nodes[kids[0].as_u64().unwrap() as usize];
        let id = ink["extras"]["id"].as_u64().unwrap() as u32;
        let e = el.elements.iter().find(|e| e.id == id).unwrap();
        assert_eq!(ink["extras"]["order"], e.order);
        assert_eq!(ink["extras"]["image"], e.image.as_str());
        let mesh = &json["meshes"][ink["mesh"].as_u64().unwrap() as usize];
        assert_eq!(mesh["extras"]["targetNames"], json!(["bend"]));
        let mat = &json["materials"][mesh["primitives"][0]["material"].as_u64().unwrap() as usize];
        assert_eq!(mat["alphaMode"], "BLEND");
        assert_eq!(mat["doubleSided"], true);
        assert!(mat["extensions"]["KHR_materials_unlit"].is_object());
        seen += 1;
        if depth > 0 {
            nested += 1;
            assert!(ink["extras"]["grows_from"].is_string(), "{ink}");
        }
        stack.extend(
            kids[1..]
                .iter()
                .map(|c| (c.as_u64().unwrap() as usize, depth + 1)),
        );
    }
    assert_eq!(seen, el.elements.len());
    assert!(nested >= 1, "the petals ride the stalk");
    assert_eq!(json["cameras"][0]["type"], "orthographic");
}

#[test]
fn in_the_glb_each_element_appears_when_painted_and_the_sway_follows() {
    let (json, bin) = read_glb(&orchid().join("scene/plant.glb"));
    let painted: HashMap<u64, u64> = orchid_elements()
        .elements
        .iter()
        .map(|e| (u64::from(e.id), e.frames.unwrap()[0] + e.frames.unwrap()[1]))
        .collect();
    let paint = &json["animations"][0];
    assert_eq!(paint["name"], "paint.breeze");
    let wind_s = f(&json["scenes"][0]["extras"]["wind_starts_s"]);
    let mut appear: Vec<(u64, f64)> = Vec::new();
    let mut bends = 0;
    for ch in paint["channels"].as_array().unwrap() {
        let s = &paint["samplers"][ch["sampler"].as_u64().unwrap() as usize];
        let node = &json["nodes"][ch["target"]["node"].as_u64().unwrap() as usize];
        let times = floats(&json, &bin, s["input"].as_u64().unwrap() as usize);
        let values = floats(&json, &bin, s["output"].as_u64().unwrap() as usize);
        match ch["target"]["path"].as_str().unwrap() {
            "scale" if node["extras"]["decal"].is_null() => {
                assert_eq!(s["interpolation"], "STEP");
                assert_eq!(
                    &values[..3],
                    &[0.0, 0.0, 0.0],
                    "hidden before it is painted"
                );
                assert_eq!(&values[3..], &[1.0, 1.0, 1.0]);
                assert!(f64::from(times[1]) < wind_s);
                appear.push((node["extras"]["id"].as_u64().unwrap(), f64::from(times[1])));
            }
            "weights" => {
                bends += 1;
                // Still until the wind, then bending.
                for (t, w) in times.iter().zip(&values) {
                    if f64::from(*t) <= wind_s + 1e-6 {
                        assert!(w.abs() < 1e-6, "{t} {w}");
                    }
                }
                assert!(values.iter().any(|w| w.abs() > 0.01), "{values:?}");
            }
            _ => {}
        }
    }
    assert_eq!(appear.len(), orchid_elements().elements.len());
    assert_eq!(bends, appear.len());
    appear.sort_by(|a, b| a.1.total_cmp(&b.1));
    println!(
        "glTF: elements appear at {:?} s; the sway starts at {wind_s:.2} s",
        appear
            .iter()
            .map(|a| (a.0, (a.1 * 100.0).round() / 100.0))
            .collect::<Vec<_>>()
    );
    // In the order they were painted.
    assert!(
        appear
            .windows(2)
            .all(|w| painted[&w[0].0] <= painted[&w[1].0]),
        "{appear:?}"
    );
    let sway = &json["animations"][1];
    assert_eq!(sway["name"], "sway.breeze");
    for ch in sway["channels"].as_array().unwrap() {
        assert_ne!(
            ch["target"]["path"], "scale",
            "the looping sway shows every element"
        );
        let s = &sway["samplers"][ch["sampler"].as_u64().unwrap() as usize];
        let v = floats(&json, &bin, s["output"].as_u64().unwrap() as usize);
        let width = v.len() / floats(&json, &bin, s["input"].as_u64().unwrap() as usize).len();
        for c in 0..width {
            assert!(
                (v[c] - v[v.len() - width + c]).abs() < 1e-5,
                "the sway loops"
            );
        }
    }
}

#[test]
fn the_glb_reimports_into_blender_with_the_same_node_count() {
    let glb = orchid().join("scene/plant.glb");
    let (json, _) = read_glb(&glb);
    let nodes = json["nodes"].as_array().unwrap().len();
    let expr = format!(
        "import bpy\nbpy.ops.wm.read_factory_settings(use_empty=True)\n\
         bpy.ops.import_scene.gltf(filepath={:?}, import_shading='SMOOTH')\n\
         print('SUMIE', len(bpy.data.objects), len([o for o in bpy.data.objects if o.type == 'MESH']), len(bpy.data.actions), sum(1 for o in bpy.data.objects if o.type == 'MESH' and o.data.shape_keys))",
        glb.display().to_string()
    );
    let o = blender(&["--python-expr".as_ref(), expr.as_ref()]);
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out
        .lines()
        .find_map(|l| l.strip_prefix("SUMIE "))
        .unwrap_or_else(|| panic!("no counts in {out}"));
    println!(
        "plant.glb re-imported into Blender: objects, meshes, actions, meshes with a bend shape key = {line}"
    );
    let counts: Vec<usize> = line.split(' ').map(|v| v.parse().unwrap()).collect();
    assert_eq!(counts[0], nodes, "objects after import: {line}");
    let n = orchid_elements().elements.len();
    assert_eq!(counts[1], n, "{line}");
    assert!(counts[2] >= 1, "the animations came in as actions: {line}");
    assert_eq!(counts[3], n, "the bend came in as a shape key: {line}");
}

#[test]
fn export_takes_the_wind_height_replay_droop_and_floor_it_is_given() {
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
        "--replay".as_ref(),
        "4".as_ref(),
        "--droop".as_ref(),
        "2".as_ref(),
        "--no-floor".as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = stderr(&o);
    assert!(
        line.contains("wind storm, replay 4×") && line.contains("plant.glb"),
        "{line}"
    );
    let data = scene_json(&dir);
    assert_eq!(data["wind"], "storm");
    assert_eq!(data["replay"]["speed"], 4.0);
    assert_eq!(data["droop"], 2.0);
    assert_eq!(data["floor"]["on"], false);
    assert!((f(&data["plants"][0]["height_m"]) - 0.8).abs() < 1e-12);
    // Exporting again replaces scene/ whole and leaves nothing behind.
    assert_eq!(leftovers(&dir, ".scene."), Vec::<String>::new());
    let o = sumie(&[
        "export".as_ref(),
        dir.as_os_str(),
        "--replay".as_ref(),
        "fast".as_ref(),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("off"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_reviews_decisions_carry_into_the_replay_merged_reveal_as_painted_rejected_never_appear() {
    use sumie::scene::Decision;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("decided.sumie");
    copy_dir(orchid(), &dir);
    let session = sumie::runtime::session::read(&dir).unwrap();
    let proposed = orchid_elements();
    // Merge the two outer leaves (painted one after the other) and reject a third.
    let by_order = |o: u32| proposed.elements.iter().find(|e| e.order == o).unwrap().id;
    let (a, b, rejected) = (by_order(0), by_order(1), by_order(2));
    let decisions = vec![
        Decision::AcceptAll,
        Decision::Merge {
            element: a,
            with: b,
        },
        Decision::Reject { element: rejected },
    ];
    let derived = sumie::review::derive::derive(&session, &decisions, None);
    let n = sumie::runtime::decided::write(&dir, &session, &derived, None).unwrap();
    assert_eq!(n, proposed.elements.len() - 2);
    let o = sumie(&["export".as_ref(), dir.as_os_str()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let data = scene_json(&dir);
    let exported = data["plants"][0]["elements"].as_array().unwrap();
    assert_eq!(exported.len(), n);
    let frames = |id: u32| {
        proposed
            .elements
            .iter()
            .find(|e| e.id == id)
            .unwrap()
            .frames
            .unwrap()
    };
    let centre = |id: u32| {
        let b = proposed
            .elements
            .iter()
            .find(|e| e.id == id)
            .unwrap()
            .bbox_px;
        (b.x + b.width / 2, b.y + b.height / 2)
    };
    let holds = |e: &&Value, (x, y): (u32, u32)| {
        let b = &e["bbox_px"];
        let (bx, by) = (
            b["x"].as_u64().unwrap() as u32,
            b["y"].as_u64().unwrap() as u32,
        );
        (bx..bx + b["width"].as_u64().unwrap() as u32).contains(&x)
            && (by..by + b["height"].as_u64().unwrap() as u32).contains(&y)
    };
    let merged = exported
        .iter()
        .find(|e| holds(e, centre(a)) && holds(e, centre(b)) && e["strokes"].as_u64().unwrap() >= 2)
        .expect("the merged leaves");
    assert!(
        merged["timing"]["first"].as_u64().unwrap() <= frames(a)[1],
        "{merged:#}"
    );
    // One element, timed by both strokes.
    assert!(
        merged["timing"]["last"].as_u64().unwrap() >= frames(b)[0],
        "{merged:#}"
    );
    let blend = tmp.path().join("decided.blend");
    build(&dir.join("scene/scene.py"), &blend, &[]);
    let out = tmp.path().join("fidelity.json");
    measure(
        "fidelity.py",
        &[
            blend.as_os_str(),
            dir.as_os_str(),
            out.as_os_str(),
            tmp.path().join("png").as_os_str(),
            "25".as_ref(),
            "52".as_ref(),
        ],
    );
    let r = read_json(&out);
    assert!(f(&r["replay"]["rest_iou"]) >= 0.85, "{:#}", r["replay"]);
    for s in r["replay"]["samples"].as_array().unwrap() {
        println!(
            "decided session, replay frame {}: IoU {:.3}, {} cells shown away from the kept plant",
            s["frame"],
            f(&s["iou"]),
            s["shown_away"]
        );
        assert!(f(&s["iou"]) >= 0.9, "{s}");
        assert!(
            s["shown_away"].as_u64().unwrap() <= 3,
            "the rejected leaf shows: {s}"
        );
    }
    assert!(
        r["rest"]["shown_away"].as_u64().unwrap() < 50,
        "{:#}",
        r["rest"]
    );
}

// ---- small hand-made sessions: a hooked leaf, inscriptions, old sessions, bad input ----

/// One element of a hand-made session: its box in the scan, its crop and its role.
struct Made {
    bbox: BoxPx,
    crop: RgbaImage,
    role: Role,
}

/// Writes a session folder of `elements` over a `scan` (width, height) with its `anchor` in
/// scan pixels: elements.json and elements/, no timing (like a session from before sumie
/// recorded it).
fn write_session(dir: &Path, scan: (u32, u32), anchor: (f64, f64), elements: &[Made]) {
    std::fs::create_dir_all(dir.join("elements")).unwrap();
    let mut entries = Vec::new();
    for (k, m) in elements.iter().enumerate() {
        let image = format!("elements/element_{k:03}.png");
        m.crop.save(dir.join(&image)).unwrap();
        entries.push(ElementEntry {
            id: k as u32,
            image,
            order: k as u32,
            keyframe: 10 * k as u64,
            strokes: 1,
            bbox_px: m.bbox,
            bbox: m.bbox.normalised(scan.0, scan.1),
            frames: None,
            role: m.role,
        });
    }
    let file = ElementsFile {
        format: ElementsFile::FORMAT.into(),
        version: ElementsFile::VERSION,
        scan: ScanRef {
            file: "scan.png".into(),
            width: scan.0,
            height: scan.1,
        },
        anchor: Point {
            x: anchor.0 / f64::from(scan.0),
            y: anchor.1 / f64::from(scan.1),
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

/// An ellipse filling `b` in `grey`.
fn ellipse(b: BoxPx, grey: u8, role: Role) -> Made {
    let crop = RgbaImage::from_fn(b.width, b.height, |x, y| {
        let u = (f64::from(x) + 0.5) / f64::from(b.width) * 2.0 - 1.0;
        let v = (f64::from(y) + 0.5) / f64::from(b.height) * 2.0 - 1.0;
        if u * u + v * v <= 1.0 {
            Rgba([grey, grey, grey, 255])
        } else {
            Rgba([0, 0, 0, 0])
        }
    });
    Made {
        bbox: b,
        crop,
        role,
    }
}

/// A small session: a stalk from the anchor, a leaf and a petal (ids 0, 1, 2); `petal` is the
/// third element's role.
fn tiny_session_with(dir: &Path, petal: Role) {
    let b = |x, y, width, height| BoxPx {
        x,
        y,
        width,
        height,
    };
    write_session(
        dir,
        (400, 600),
        (200.0, 550.0),
        &[
            ellipse(b(190, 100, 20, 450), 30, Role::Plant),
            ellipse(b(200, 300, 150, 120), 60, Role::Plant),
            ellipse(b(160, 60, 80, 60), 110, petal),
        ],
    );
}

fn tiny_session(dir: &Path) {
    tiny_session_with(dir, Role::Plant);
}

/// A leaf that rises from the anchor, hooks over and comes back down: its tip is nearer the
/// anchor in a straight line than its middle, but far along the leaf.
fn hooked_session(dir: &Path) {
    let (w, h) = (600u32, 800u32);
    let (anchor, top, radius, tip) = ((300.0, 750.0), 250.0, 100.0, 450.0);
    let mut path: Vec<(f64, f64)> = Vec::new();
    let mut y = anchor.1;
    while y > top {
        path.push((anchor.0, y));
        y -= 2.0;
    }
    for k in 0..=180 {
        let a = std::f64::consts::PI * (1.0 - f64::from(k) / 180.0);
        path.push((anchor.0 + radius + radius * a.cos(), top - radius * a.sin()));
    }
    let mut y = top;
    while y <= tip {
        path.push((anchor.0 + 2.0 * radius, y));
        y += 2.0;
    }
    let crop = RgbaImage::from_fn(w, h, |x, y| {
        let (px, py) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
        let near = path.iter().any(|&(cx, cy)| (px - cx).hypot(py - cy) <= 9.0);
        if near {
            Rgba([35, 35, 35, 255])
        } else {
            Rgba([0, 0, 0, 0])
        }
    });
    let bbox = BoxPx {
        x: 0,
        y: 0,
        width: w,
        height: h,
    };
    write_session(
        dir,
        (w, h),
        anchor,
        &[Made {
            bbox,
            crop,
            role: Role::Plant,
        }],
    );
}

#[test]
fn a_hooked_leaf_bends_along_its_own_length() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("hook.sumie");
    hooked_session(&dir);
    let o = sumie(&["export".as_ref(), dir.as_os_str()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let script = dir.join("scene/scene.py");
    let blend = tmp.path().join("hook.blend");
    build(&script, &blend, &[]);
    let ours = inspect(&blend, FRAMES, None);
    let leaf = &ours["motion"]["elements"][0];
    let name = leaf["name"].as_str().unwrap().to_owned();
    let bins: Vec<f64> = leaf["profile_plant"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .collect();
    println!(
        "hooked leaf at frame {FRAMES} of a breeze, displacement along it (mm): {:?}",
        rounded(&bins.iter().map(|b| b * 1000.0).collect::<Vec<_>>())
    );
    // All the way round the hook and down to the tip, each part moves more than the last.
    assert!(bins.windows(2).all(|w| w[1] >= w[0]), "{bins:?}");
    let points = json!({ name.clone(): [leaf["tip_rest"], leaf["middle_rest"]] });
    let paper_blend = tmp.path().join("paper.blend");
    build(&script, &paper_blend, &["--motion", "paper"]);
    let paper = inspect(&paper_blend, FRAMES, Some(&points));
    let (tip, middle) = (f(&leaf["tip_plant"]), f(&leaf["middle_plant"]));
    let (paper_tip, paper_middle) = (
        f(&paper["points"][&name][0]["plant"]),
        f(&paper["points"][&name][1]["plant"]),
    );
    println!(
        "hooked leaf: tip {:.1} mm, middle {:.1} mm; under the paper's straight-line stiffness tip {:.1} mm, middle {:.1} mm",
        tip * 1000.0,
        middle * 1000.0,
        paper_tip * 1000.0,
        paper_middle * 1000.0
    );
    assert!(tip > 1.5 * middle, "the hook's tip is its freest part");
    assert!(
        paper_tip < paper_middle,
        "the paper's stiffness held the hook's tip, near the anchor"
    );
}

#[test]
fn inscriptions_stay_out_of_the_plant_and_can_be_flat_decals() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("sealed.sumie");
    tiny_session_with(&dir, Role::Seal);
    let o = sumie(&["export".as_ref(), dir.as_os_str()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 inscription") && stderr(&o).contains("--inscriptions decal"),
        "{}",
        stderr(&o)
    );
    let data = scene_json(&dir);
    assert_eq!(data["plants"][0]["elements"].as_array().unwrap().len(), 2);
    assert_eq!(data["plants"][0]["decals"].as_array().unwrap().len(), 0);
    let o = sumie(&[
        "export".as_ref(),
        dir.as_os_str(),
        "--inscriptions".as_ref(),
        "decal".as_ref(),
    ]);
    assert!(
        o.status.success() && stderr(&o).contains("1 inscription decal"),
        "{}",
        stderr(&o)
    );
    let data = scene_json(&dir);
    let ids = |k: &str| -> Vec<u64> {
        data["plants"][0][k]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["id"].as_u64().unwrap())
            .collect()
    };
    assert_eq!((ids("elements"), ids("decals")), (vec![0, 1], vec![2]));
    let (json, _) = read_glb(&dir.join("scene/plant.glb"));
    let decal = json["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["extras"]["decal"] == true)
        .expect("a decal node");
    assert!(decal["name"].as_str().unwrap().contains("seal"));
    assert_eq!(
        validate(&dir.join("scene/plant.glb"))["issues"]["numErrors"],
        0
    );
    let blend = tmp.path().join("sealed.blend");
    build(&dir.join("scene/scene.py"), &blend, &[]);
    let i = inspect(&blend, 2, None);
    let p = &i["plants"][0];
    assert_eq!(p["elements"].as_array().unwrap().len(), 2);
    let decals = p["decals"].as_array().unwrap();
    assert_eq!(decals.len(), 1);
    assert_eq!(decals[0]["soft_body"], false, "a decal does not sway");
}

#[test]
fn a_session_from_before_the_timing_exports_with_the_replay_off_and_says_why() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_session(tmp.path());
    let o = sumie(&[
        "export".as_ref(),
        tmp.path().as_os_str(),
        "--replay".as_ref(),
        "2".as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("replay off") && err.contains("arrival.png") && err.contains("sumie --auto"),
        "{err}"
    );
    let data = scene_json(tmp.path());
    assert!(data["replay"].is_null());
    let line = build(
        &tmp.path().join("scene/scene.py"),
        &tmp.path().join("old.blend"),
        &[],
    );
    assert!(line.contains("replay off"), "{line}");
    let (json, _) = read_glb(&tmp.path().join("scene/plant.glb"));
    assert_eq!(
        json["animations"].as_array().unwrap().len(),
        1,
        "the sway alone"
    );
}

#[test]
fn the_preview_renders_the_replay_then_the_breeze_without_blenders_ui() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("orchid.sumie");
    copy_dir(orchid(), &dir);
    let started = std::time::Instant::now();
    let o = sumie(&["export".as_ref(), dir.as_os_str(), "--preview".as_ref()]);
    let took = started.elapsed().as_secs_f64();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("sumie export --preview:") && l.contains("rendered by Blender"))
        .unwrap_or_else(|| panic!("{err}"));
    println!("{line} (the whole command: {took:.1} s)");
    let video = std::fs::read(dir.join("scene/preview.mp4")).unwrap();
    assert!(
        video.len() > 10_000 && &video[4..8] == b"ftyp",
        "an MP4 of {} bytes",
        video.len()
    );
    let strip = image::open(dir.join("scene/preview.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(strip.height(), 240);
    let tile = (strip.width() - 5 * 6) / 6;
    let ink = |k: u32| -> usize {
        let x0 = k * (tile + 6);
        (0..strip.height())
            .flat_map(|y| (x0..x0 + tile).map(move |x| (x, y)))
            .filter(|&(x, y)| strip.get_pixel(x, y).0[1] < 120)
            .count()
    };
    let amounts: Vec<usize> = (0..6).map(ink).collect();
    println!(
        "preview strip {}×{}: dark pixels per frame {amounts:?}",
        strip.width(),
        strip.height()
    );
    // The painting grows over the first four frames, then the wind moves it.
    assert!(
        amounts[0] < amounts[1] && amounts[1] < amounts[2] && amounts[2] < amounts[3],
        "{amounts:?}"
    );
    let differs = |a: u32, b: u32| {
        let x = |k: u32| k * (tile + 6);
        (0..strip.height())
            .flat_map(|y| (0..tile).map(move |i| (i, y)))
            .filter(|&(i, y)| {
                strip.get_pixel(x(a) + i, y).0[1].abs_diff(strip.get_pixel(x(b) + i, y).0[1]) > 40
            })
            .count()
    };
    let moved = [differs(3, 4), differs(3, 5)];
    println!("pixels the breeze changed against the painted frame: {moved:?}");
    assert!(
        moved.iter().all(|&m| m > 50),
        "the breeze moved the plant: {moved:?}"
    );
    // The strip kept in fixtures (and shown in the README) is this one.
    let kept_path = root().join("fixtures/orchid-preview.png");
    let kept = image::open(&kept_path).unwrap().to_rgb8();
    assert_eq!(
        kept.dimensions(),
        strip.dimensions(),
        "{}",
        kept_path.display()
    );
    let off: u64 = kept
        .as_raw()
        .iter()
        .zip(strip.as_raw())
        .map(|(a, b)| u64::from(a.abs_diff(*b)))
        .sum();
    let mean = off as f64 / kept.as_raw().len() as f64;
    println!(
        "against {}: mean absolute difference {mean:.2} levels",
        kept_path.display()
    );
    if mean > 3.0 {
        let seen = std::env::temp_dir().join("sumie-orchid-preview.png");
        strip.save(&seen).unwrap();
        panic!(
            "the preview no longer matches {} (by {mean:.2} levels): look at {} and keep it there if it is right",
            kept_path.display(),
            seen.display()
        );
    }
}

#[test]
fn export_help_shows_scene_py_options_and_what_happens_to_inscriptions() {
    let o = sumie(&["export".as_ref(), "--help".as_ref()]);
    let help = String::from_utf8_lossy(&o.stdout).into_owned();
    let script = orchid().join("scene/scene.py");
    let o = blender(&[
        "--python".as_ref(),
        script.as_os_str(),
        "--".as_ref(),
        "--help".as_ref(),
    ]);
    let own = String::from_utf8_lossy(&o.stdout);
    let options: Vec<&str> = own
        .lines()
        .filter_map(|l| {
            l.trim_start()
                .strip_prefix("--")
                .map(|r| r.split([' ', ','].as_ref()).next().unwrap())
        })
        .filter(|o| *o != "help")
        .collect();
    assert!(options.len() >= 10, "{own}");
    for opt in &options {
        assert!(
            help.contains(&format!("--{opt} ")),
            "sumie export --help does not show scene.py's --{opt}:\n{help}"
        );
    }
    assert!(
        help.contains("[default: omit]") && help.contains("decal"),
        "{help}"
    );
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

/// Pixels of an RGB image that are seal-red: red well above green and blue.
fn red_pixels(img: &image::RgbImage) -> usize {
    img.pixels()
        .filter(|p| i32::from(p[0]) - i32::from(p[1].max(p[2])) > 60)
        .count()
}

#[test]
fn a_signed_capture_exports_a_plant_without_its_signature_or_seal() {
    let capture = crate::common::capture("signed", 1);
    let truth = crate::common::read_truth(&capture);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("signed.sumie");
    let o = sumie(&[
        "--auto".as_ref(),
        capture.join(&truth.video.file).as_os_str(),
        capture.join(&truth.scan.file).as_os_str(),
        "--out".as_ref(),
        dir.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let elements: ElementsFile =
        serde_json::from_str(&std::fs::read_to_string(dir.join("elements.json")).unwrap()).unwrap();
    let of = |role: Role| -> Vec<u64> {
        elements
            .elements
            .iter()
            .filter(|e| e.role == role)
            .map(|e| u64::from(e.id))
            .collect()
    };
    let (plant, text, seal) = (of(Role::Plant), of(Role::Text), of(Role::Seal));
    println!(
        "signed-1: {} plant elements, {} text, {} seal",
        plant.len(),
        text.len(),
        seal.len()
    );
    assert!(!text.is_empty() && seal.len() == 1, "{text:?} {seal:?}");
    // The scene's plant holds the plant's elements and no inscription.
    let data = scene_json(&dir);
    let ids: Vec<u64> = data["plants"][0]["elements"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_u64().unwrap())
        .collect();
    assert_eq!(ids, plant);
    assert_eq!(data["plants"][0]["decals"].as_array().unwrap().len(), 0);
    // So does Blender's, and its render at rest has no red in it.
    let blend = tmp.path().join("signed.blend");
    let render = tmp.path().join("signed.png");
    let script = dir.join("scene/scene.py");
    blender(&[
        "--python".as_ref(),
        script.as_os_str(),
        "--".as_ref(),
        "--save".as_ref(),
        blend.as_os_str(),
        "--render".as_ref(),
        render.as_os_str(),
        "--percent".as_ref(),
        "25".as_ref(),
        "--frame".as_ref(),
        "rest".as_ref(),
    ]);
    let i = inspect(&blend, 2, None);
    let names: Vec<&str> = i["plants"][0]["elements"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["name"].as_str())
        .collect();
    assert_eq!(names.len(), plant.len(), "{names:?}");
    assert!(
        names
            .iter()
            .all(|n| !n.contains("text") && !n.contains("seal")),
        "{names:?}"
    );
    let img = image::open(&render).unwrap().to_rgb8();
    let red = red_pixels(&img);
    println!(
        "render {}×{}: {red} seal-red pixels",
        img.width(),
        img.height()
    );
    assert_eq!(red, 0, "the seal is in the render");
    // The scan itself has the seal in colour (the pipeline read it in colour too).
    let scan = image::open(capture.join(&truth.scan.file))
        .unwrap()
        .to_rgb8();
    assert!(red_pixels(&scan) > 500, "{}", red_pixels(&scan));
    // The same scene with its inscriptions as decals shows the seal: the check above can fail.
    let o = sumie(&[
        "export".as_ref(),
        dir.as_os_str(),
        "--inscriptions".as_ref(),
        "decal".as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let decals = tmp.path().join("decals.png");
    blender(&[
        "--python".as_ref(),
        script.as_os_str(),
        "--".as_ref(),
        "--render".as_ref(),
        decals.as_os_str(),
        "--percent".as_ref(),
        "25".as_ref(),
        "--frame".as_ref(),
        "rest".as_ref(),
    ]);
    let with = red_pixels(&image::open(&decals).unwrap().to_rgb8());
    println!("with the inscriptions as decals: {with} seal-red pixels");
    assert!(with > 20, "{with}");
    // The render kept in fixtures is this one.
    let kept_path = root().join("fixtures/signed-render.png");
    let kept = image::open(&kept_path).map(|k| k.to_rgb8()).ok();
    let mean = kept
        .as_ref()
        .filter(|k| k.dimensions() == img.dimensions())
        .map(|k| {
            let off: u64 = k
                .as_raw()
                .iter()
                .zip(img.as_raw())
                .map(|(a, b)| u64::from(a.abs_diff(*b)))
                .sum();
            off as f64 / k.as_raw().len() as f64
        });
    println!(
        "against {}: mean absolute difference {mean:?}",
        kept_path.display()
    );
    if mean.is_none_or(|m| m > 3.0) {
        let seen = std::env::temp_dir().join("sumie-signed-render.png");
        img.save(&seen).unwrap();
        panic!(
            "the render no longer matches {}: look at {} and keep it there if it is right",
            kept_path.display(),
            seen.display()
        );
    }
}
