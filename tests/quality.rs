//! The pipeline's quality end to end (synth → H.264 → decode → pipeline → score) on every
//! synthetic preset at three seeds, against exact truth: each run held to its floors; the
//! paper's literal method's table printed beside them for comparison.

use std::path::Path;

use sumie::pipeline::{Method, Params};
use sumie::runtime::session::{self, Sources};
use sumie::score::Score;
use sumie::synth::preset::PRESETS;

use crate::common::capture;

const SEEDS: [u64; 3] = [1, 2, 3];

fn run(dir: &Path, method: Method, out: &Path) -> Score {
    let truth = crate::common::read_truth(dir);
    let (video, scan) = (dir.join(&truth.video.file), dir.join(&truth.scan.file));
    let params = Params {
        method,
        ..Params::default()
    };
    match sumie::pipeline::run(&video, &scan, &params, &mut |_, _, _| {}) {
        Ok(p) => {
            let src = Sources {
                video: &video,
                scan: &scan,
                method,
                merge: true,
            };
            session::write(out, &src, &p, vec![sumie::scene::Decision::AcceptAll])
                .expect("the session is written");
        }
        // A failed run scores zero: the scorer reports the missing session.
        Err(e) => eprintln!("{}: {e}", dir.display()),
    }
    sumie::score::score(out, dir)
}

struct Row {
    name: String,
    s: Score,
}

/// The default method's table, made once and shared by the tests that read it.
fn arrival_rows() -> &'static [Row] {
    static ROWS: std::sync::OnceLock<Vec<Row>> = std::sync::OnceLock::new();
    ROWS.get_or_init(|| table(Method::Arrival))
}

fn table(method: Method) -> Vec<Row> {
    let jobs: Vec<(&str, u64)> = PRESETS
        .iter()
        .flat_map(|p| SEEDS.iter().map(move |s| (p.name, *s)))
        .collect();
    let out = tempfile::tempdir().unwrap();
    // Two workers: the machine has two cores and each capture is made once for all tests.
    let rows = std::sync::Mutex::new(Vec::new());
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|sc| {
        for _ in 0..2 {
            sc.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(&(p, seed)) = jobs.get(k) else { break };
                    let dir = capture(p, seed);
                    let s = run(&dir, method, &out.path().join(format!("{p}-{seed}.sumie")));
                    rows.lock().unwrap().push((
                        k,
                        Row {
                            name: format!("{p}-{seed}"),
                            s,
                        },
                    ));
                }
            });
        }
    });
    let mut rows = rows.into_inner().unwrap();
    rows.sort_by_key(|r| r.0);
    let rows: Vec<Row> = rows.into_iter().map(|r| r.1).collect();
    eprintln!(
        "{method:?} method:\n{:<16} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>7}",
        "capture", "recall", "prec", "mIoU", "whole", "order", "kf-win", "reg-px"
    );
    for r in &rows {
        let s = &r.s;
        eprintln!(
            "{:<16} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>7}",
            r.name,
            s.recall,
            s.precision,
            s.mean_iou,
            s.worst_whole,
            s.order_accuracy,
            s.keyframe_in_window,
            s.registration_error_px
                .map_or("none".into(), |v| format!("{v:.3}"))
        );
    }
    rows
}

fn mean(rows: &[Row], f: impl Fn(&Score) -> f64) -> f64 {
    rows.iter().map(|r| f(&r.s)).sum::<f64>() / rows.len() as f64
}

/// The preset of a row named `preset-seed`.
fn preset_of(name: &str) -> &str {
    name.rsplit_once('-').map_or(name, |n| n.0)
}

/// The runs whose `figure` falls short of `ok`, as "capture: figure" lines.
fn short(
    rows: &[Row],
    what: &str,
    figure: impl Fn(&Score) -> f64,
    ok: impl Fn(f64) -> bool,
) -> Vec<String> {
    rows.iter()
        .filter(|r| !ok(figure(&r.s)))
        .filter(|r| !crate::common::known_short_end_to_end(preset_of(&r.name)))
        .map(|r| format!("{} {what} {:.3}", r.name, figure(&r.s)))
        .collect()
}

/// Every run's floors, end to end: issue 12's bars for recall (0.9), precision (0.9) and mean
/// IoU (0.85), met by every run not excused. Precision's floor was 0.85 while bump-2 measured
/// 0.875: the rims of its ink read dark for a frame at the camera's bump and made an element
/// of dust (`[arrival] dust_piece_cells`).
const RECALL_FLOOR: f64 = 0.9;
const PRECISION_FLOOR: f64 = 0.9;
const MEAN_IOU_FLOOR: f64 = 0.85;
/// The smallest share of a truth element one session element holds (`worst_whole`), per run.
/// Issue 16 asks 0.95 per stroke of the stage harness; end to end, measured 2026-12-24: 0.814
/// (rice-paper-3: a pale wash the scan's ink cut leaves out) to 0.997, 0.885 at worst outside
/// rice-paper (wet-3).
const WHOLE_FLOOR: f64 = 0.75;
/// Issue 11's registration bar (video px, the mean over the run's frames). Measured
/// 2026-12-23: 0.110–0.246 over the 45 runs (0.197 at most outside `drift`).
const REGISTRATION_FLOOR_PX: f64 = 0.3;

#[test]
fn the_arrival_method_holds_its_floors_on_every_run() {
    let rows = arrival_rows();
    eprintln!(
        "mean recall {:.3}, precision {:.3}, IoU {:.3}, order {:.3}, keyframe-in-window {:.3}",
        mean(rows, |s| s.recall),
        mean(rows, |s| s.precision),
        mean(rows, |s| s.mean_iou),
        mean(rows, |s| s.order_accuracy),
        mean(rows, |s| s.keyframe_in_window)
    );
    // Floors per run, not means: every capture must clear each one.
    let mut failures = Vec::new();
    failures.extend(short(rows, "recall", |s| s.recall, |v| v >= RECALL_FLOOR));
    failures.extend(short(
        rows,
        "precision",
        |s| s.precision,
        |v| v >= PRECISION_FLOOR,
    ));
    failures.extend(short(
        rows,
        "mean IoU",
        |s| s.mean_iou,
        |v| v >= MEAN_IOU_FLOOR,
    ));
    failures.extend(short(
        rows,
        "whole",
        |s| s.worst_whole,
        |v| v >= WHOLE_FLOOR,
    ));
    failures.extend(short(rows, "order", |s| s.order_accuracy, |v| v >= 0.95));
    failures.extend(short(
        rows,
        "keyframe-in-window",
        |s| s.keyframe_in_window,
        |v| v >= 0.9,
    ));
    failures.extend(short(
        rows,
        "registration px",
        |s| s.registration_error_px.unwrap_or(f64::INFINITY),
        |v| v <= REGISTRATION_FLOOR_PX,
    ));
    assert!(
        failures.is_empty(),
        "runs below their floors: {}",
        failures.join("; ")
    );
    // The excused presets must still be short, or they go back under the floors.
    for (preset, why) in crate::common::KNOWN_SHORT_END_TO_END {
        let short = rows
            .iter()
            .filter(|r| preset_of(&r.name) == *preset)
            .any(|r| {
                r.s.recall < RECALL_FLOOR
                    || r.s.precision < PRECISION_FLOOR
                    || r.s.mean_iou < MEAN_IOU_FLOOR
            });
        assert!(
            short,
            "{preset} now clears the floors end to end: take it out of KNOWN_SHORT_END_TO_END \
             (it was there because {why})"
        );
    }
}

/// The spattered paintings' runs: each drop on bare paper becomes a speck in session.json,
/// not an element; and on every run of every preset, no ink the truth has no drop for is
/// taken for one.
#[test]
fn drops_on_bare_paper_are_specks_and_nothing_else_is() {
    let rows = arrival_rows();
    let (mut drops, mut found) = (0, 0);
    for r in rows {
        let s = &r.s;
        eprintln!(
            "{}: {} drops on bare paper, {} found as specks, {} left as elements; {} specks listed",
            r.name, s.truth_specks, s.specks_found, s.specks_as_elements, s.session_specks
        );
        if preset_of(&r.name) == "splatter" {
            assert!(
                s.truth_specks >= 2,
                "{}: the preset spatters: {s:?}",
                r.name
            );
            // Measured: every drop found on every run (14 of 14 over seeds 1–3), none left in
            // an element. Floor per run: three in four.
            assert!(
                s.specks_found * 4 >= s.truth_specks * 3,
                "{}: {} of {} drops found",
                r.name,
                s.specks_found,
                s.truth_specks
            );
            assert!(s.specks_as_elements <= 1, "{}: {s:?}", r.name);
            drops += s.truth_specks;
            found += s.specks_found;
        }
        // A speck where the truth has no drop is ink taken out of the plant.
        assert_eq!(
            s.session_specks.saturating_sub(s.specks_found),
            0,
            "{}: a speck where no drop fell",
            r.name
        );
    }
    eprintln!("drops on bare paper found as specks across the splatter runs: {found}/{drops}");
}

/// The signed paintings' runs: the plant without its inscriptions, and every signature stroke
/// and seal found with its role; on every run of every preset, no plant element called text or
/// a seal.
#[test]
fn signatures_and_seals_are_found_with_their_roles_and_kept_out_of_the_plant() {
    let rows = arrival_rows();
    let signed: Vec<&Row> = rows
        .iter()
        .filter(|r| preset_of(&r.name) == "signed")
        .collect();
    assert_eq!(signed.len(), SEEDS.len());
    let (mut right, mut all) = (0, 0);
    let mut failures = Vec::new();
    for r in &signed {
        let s = &r.s;
        eprintln!(
            "{}: plant recall {:.3}, precision {:.3}, IoU {:.3}; inscriptions right {}/{}, plant called text/seal {}",
            r.name,
            s.recall,
            s.precision,
            s.mean_iou,
            s.inscriptions_right,
            s.truth_inscriptions,
            s.plant_as_inscription
        );
        right += s.inscriptions_right;
        all += s.truth_inscriptions;
        // Measured: recall 1.0 on all three; precision 1.0, 1.0 and 0.909 (signed-3's orchid
        // gains a fragment of a leaf, with the inscription's roles or without: 0.009 over).
        if s.recall < 0.9 || s.precision < 0.9 {
            failures.push(format!(
                "{} plant recall {:.3} precision {:.3}",
                r.name, s.recall, s.precision
            ));
        }
        // A signed painting has a signature and a seal, and each is found with its role.
        if s.truth_inscriptions < 3 || s.inscriptions_right != s.truth_inscriptions {
            let wrong: Vec<String> = s
                .matches
                .iter()
                .filter(|m| m.truth_role != m.session_role)
                .map(|m| {
                    format!(
                        "truth {} ({:?}) as {:?}",
                        m.truth_id, m.truth_role, m.session_role
                    )
                })
                .collect();
            failures.push(format!(
                "{} inscriptions right {}/{} ({})",
                r.name,
                s.inscriptions_right,
                s.truth_inscriptions,
                wrong.join(", ")
            ));
        }
    }
    eprintln!("inscription roles right across the signed runs: {right}/{all}");
    for r in rows.iter().filter(|r| r.s.plant_as_inscription > 0) {
        failures.push(format!(
            "{}: {} plant elements called text or seal",
            r.name, r.s.plant_as_inscription
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

/// Wet ink (issue 12, item 1): drying lighter and a bleeding edge are not new strokes and join
/// no elements. The `wet` runs are held, each on its own, to the bars. Measured
/// 2026-12-20 (`sumie --auto` + `sumie score` on `sumie synth --preset wet --seed N`): recall
/// 1.0, 1.0, 1.0; precision 0.938, 0.938, 0.909; mean IoU 0.908, 0.905, 0.872; keyframes and
/// order 1.0. wet-3 was 0.833 / 0.865 before `[arrival] shade_ratio` 0.9 (a late fragment of
/// dried bleed).
#[test]
fn wet_ink_holds_its_floors_on_every_run() {
    let failures = below_the_bars(arrival_rows(), "wet", 0.9);
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

/// A sheet that slides and turns while it is painted (issue 11, item 6): each `drift` run is
/// held, on its own, to the issues' bars and the registration bar, 0.3 video px. Its
/// figures once differed from machine to machine: a change of light at the end darkens the
/// rims of the older leaves, and on one machine the last element took them (drift-1 0.875 /
/// 0.875 / 0.773 there, 1.0 / 1.0 / 0.908 on another). Those rims now go back to their
/// leaves (`[arrival] rims_to_older`). Measured 2026-12-23: drift-1 1.0 / 1.0 / 0.901,
/// drift-2 1.0 / 1.0 / 0.897, drift-3 1.0 / 1.0 / 0.919; registration 0.137–0.246 px.
#[test]
fn a_drifting_sheet_holds_the_bars_on_every_run() {
    let rows = arrival_rows();
    let mut failures = below_the_bars(rows, "drift", 0.9);
    for r in rows.iter().filter(|r| preset_of(&r.name) == "drift") {
        let px = r.s.registration_error_px.unwrap_or(f64::INFINITY);
        if px > REGISTRATION_FLOOR_PX {
            failures.push(format!("{} registration {px:.3} px", r.name));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

/// Each of `preset`'s runs against the bars on its own (precision's is `precision`):
/// recall 0.9, mean IoU 0.85, keyframe-in-window 0.9, order 0.95; the figures below them.
fn below_the_bars(rows: &[Row], preset: &str, precision: f64) -> Vec<String> {
    let runs: Vec<&Row> = rows
        .iter()
        .filter(|r| preset_of(&r.name) == preset)
        .collect();
    assert_eq!(runs.len(), SEEDS.len(), "{preset}");
    let mut failures = Vec::new();
    for r in &runs {
        let s = &r.s;
        for (what, v, bar) in [
            ("recall", s.recall, 0.9),
            ("precision", s.precision, precision),
            ("mean IoU", s.mean_iou, 0.85),
            ("keyframe-in-window", s.keyframe_in_window, 0.9),
            ("order", s.order_accuracy, 0.95),
        ] {
            if v < bar {
                failures.push(format!("{} {what} {v:.3} < {bar}", r.name));
            }
        }
    }
    failures
}

#[test]
fn the_papers_method_runs_on_every_preset_and_is_tabled() {
    let rows = table(Method::Paper);
    // The paper's method is the baseline to beat, not held to the bar; it must run, register
    // as well as the default (registration is shared), and never crash.
    for r in &rows {
        assert!(
            r.s.registration_error_px.is_some_and(|e| e <= 0.5),
            "{}: {:?}",
            r.name,
            r.s.registration_error_px
        );
    }
    eprintln!(
        "paper method means: recall {:.3}, precision {:.3}, IoU {:.3}",
        mean(&rows, |s| s.recall),
        mean(&rows, |s| s.precision),
        mean(&rows, |s| s.mean_iou)
    );
}
