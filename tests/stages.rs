//! The stage harness in the test suite: every preset at three seeds rendered straight onto the
//! paper grid (no camera, encoder or decoder) and run through each ink method, each stage held
//! to its own floor on every run — not a mean — so a change that breaks one stage fails the
//! test named after that stage, with the captures and figures that fell short.
//!
//! The floors are the measured worst runs less a margin (see `sumie stages`); the issue bars
//! the default method is held to end to end live in tests/quality.rs.

use std::sync::OnceLock;

use sumie::pipeline::{Method, Params};
use sumie::stages::{self, StageFigures};
use sumie::synth::Knobs;
use sumie::synth::preset::PRESETS;

use crate::common::{KNOWN_SHORT, known_short};

const SEEDS: [u64; 3] = [1, 2, 3];

/// Each capture's figures for `method`, made once per test run (two captures at a time).
fn runs(method: Method, seeds: &[u64]) -> Vec<StageFigures> {
    let presets: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
    runs_of(method, &presets, seeds, &Knobs::default())
}

/// The figures of `presets` at `seeds` with `knobs`, two captures at a time.
fn runs_of(method: Method, presets: &[&str], seeds: &[u64], knobs: &Knobs) -> Vec<StageFigures> {
    let params = Params {
        method,
        ..Params::default()
    };
    runs_with(&params, presets, seeds, knobs)
}

/// The figures of `presets` at `seeds` with `knobs`, run with `params`, two captures at a time.
fn runs_with(params: &Params, presets: &[&str], seeds: &[u64], knobs: &Knobs) -> Vec<StageFigures> {
    let jobs: Vec<(&str, u64)> = presets
        .iter()
        .flat_map(|p| seeds.iter().map(move |s| (*p, *s)))
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|sc| {
        for _ in 0..2 {
            sc.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(&(p, s)) = jobs.get(k) else { break };
                    let capture = stages::capture_with(p, s, knobs).expect("the preset renders");
                    let (f, _) = stages::run(&capture, params).expect("the method runs");
                    out.lock().unwrap().push((k, f));
                }
            });
        }
    });
    let mut v = out.into_inner().unwrap();
    v.sort_by_key(|r| r.0);
    v.into_iter().map(|r| r.1).collect()
}

fn arrival_runs() -> &'static [StageFigures] {
    static RUNS: OnceLock<Vec<StageFigures>> = OnceLock::new();
    RUNS.get_or_init(|| runs(Method::Arrival, &SEEDS))
}

fn paper_runs() -> &'static [StageFigures] {
    // The paper's method is several times slower; one seed per preset checks every stage.
    static RUNS: OnceLock<Vec<StageFigures>> = OnceLock::new();
    RUNS.get_or_init(|| runs(Method::Paper, &SEEDS[..1]))
}

/// Asserts `figure` of every run is at least `floor`, naming the stage and each capture below.
fn floor(runs: &[StageFigures], stage: &str, floor: f64, figure: impl Fn(&StageFigures) -> f64) {
    for r in runs
        .iter()
        .filter(|r| known_short(&r.preset) && figure(r) < floor)
    {
        eprintln!(
            "stage {stage}: {}-{} {:.3} below {floor} (known short)",
            r.preset,
            r.seed,
            figure(r)
        );
    }
    let below: Vec<String> = runs
        .iter()
        .filter(|r| figure(r) < floor && !known_short(&r.preset))
        .map(|r| format!("{}-{} ({}): {:.3}", r.preset, r.seed, r.method, figure(r)))
        .collect();
    let worst = runs.iter().map(&figure).fold(f64::INFINITY, f64::min);
    eprintln!(
        "stage {stage}: worst {worst:.3} over {} runs (floor {floor})",
        runs.len()
    );
    assert!(
        below.is_empty(),
        "stage `{stage}` below its floor {floor} on {} of {} runs: {}",
        below.len(),
        runs.len(),
        below.join(", ")
    );
}

#[test]
fn stage_arrival_times_most_ink_cells_within_their_span() {
    let r = arrival_runs();
    floor(r, "arrival (timed)", 0.99, |f| f.arrival_timed);
    floor(r, "arrival (right)", 0.6, |f| f.arrival_right);
    // Issue 16's bar. Measured worst 0.993 (drift-2: pale ink at the sheet's moving edge seen
    // bare again); 0.991 before `[arrival] lit_shade_ratio` rose to 0.95. Before `seen_tip_s`
    // the hand's shade ahead of the brush read as pale ink seen: 0.987 (bump-2, drift-2);
    // before `clipped_grey` the over-exposed paper's 255 read as bare over pale ink: 0.946
    // (drift-2); before `bare_share` a reading between paper and ink started the interval:
    // 0.923; before `seen_share` a handle's shade read as ink closed intervals before the ink
    // came: 0.898.
    floor(r, "arrival (truth in interval)", 0.99, |f| f.interval_holds);
}

#[test]
fn stage_strokes_are_found_before_grouping() {
    let r = arrival_runs();
    floor(r, "strokes (recall)", 0.6, |f| f.stroke_recall);
    // Measured worst 0.667 (skewed-scan-3: a two-stroke leaf's junction dated to the second).
    floor(r, "strokes (precision)", 0.6, |f| f.stroke_precision);
}

#[test]
fn stage_elements_match_the_truths_one_to_one() {
    let r = arrival_runs();
    floor(r, "elements (recall)", 0.95, |f| f.recall);
    floor(r, "elements (precision)", 0.85, |f| f.precision);
    floor(r, "elements (mean IoU)", 0.85, |f| f.mean_iou);
}

#[test]
fn stage_elements_hold_each_stroke_mostly_in_one_piece() {
    // Issue 16's bar; measured worst 0.954 (wet-2). Before a leaf's base laid over two older
    // bases held the third layer it darkened by 4 levels or more (`[arrival] darken_levels`,
    // 8 before), webcam-2 gave 0.898, wet-2 0.917 and wet-1 0.944; before a stroke cut in
    // pieces by older ink was closed across it (`crossing_piece_cells`), overlap-3 gave 0.925
    // and bamboo-3 and rice-paper-3 0.947; before a later element held the older ink beside
    // it (`shared_edge`), wet-3 gave 0.802.
    floor(arrival_runs(), "strokes whole", 0.95, |f| {
        f.worst_stroke_whole
    });
}

#[test]
fn stage_overlaps_belong_to_both_elements() {
    floor(arrival_runs(), "overlaps", OVERLAP_FLOOR, |f| f.overlap);
}

/// Issue 12, item 3: a leaf painted largely (50–90 % of its ink) over an earlier one comes out
/// whole, holding the overlap, found by the older ink darkening again as it passes. The
/// overlap runs are held, each on its own, to the bars, and their overlaps to 0.9.
/// Measured (`sumie stages --preset overlap`): recall and precision 1.0 on all three, mean IoU
/// 0.967, 0.961, 0.965, overlaps 0.963, 0.970, 0.962, keyframes and order 1.0; without the
/// rule (`[arrival] redarken_min_cells = 0`) overlap-3 loses a leaf (recall 0.941, IoU 0.911).
#[test]
fn stage_leaves_painted_over_older_ones_come_out_whole() {
    let runs: Vec<StageFigures> = arrival_runs()
        .iter()
        .filter(|r| r.preset == "overlap")
        .cloned()
        .collect();
    assert_eq!(runs.len(), SEEDS.len());
    floor(&runs, "overlap: elements (recall)", 0.9, |f| f.recall);
    floor(&runs, "overlap: elements (precision)", 0.9, |f| f.precision);
    floor(&runs, "overlap: elements (mean IoU)", 0.85, |f| f.mean_iou);
    floor(&runs, "overlap: overlaps", 0.9, |f| f.overlap);
    floor(&runs, "overlap: keyframes", 0.9, |f| f.keyframe_in_window);
    floor(&runs, "overlap: order", 0.95, |f| f.order);
}

/// A loaded brush (issue 12): one dip for every 2–4 elements, the brush going straight on
/// between them, so only the brush's fronts tell one element's end from the next one's start
/// ([`sumie::pipeline::arrival::ArrivalParams::front_cells`]). Each preset's runs are held to
/// floors under their measured worst (`sumie stages --preset P --loaded`, seeds 1–3): recall
/// orchid 0.7, bamboo 0.333, flower 0.3, wet 0.467 and stroke recall 0.533 at worst (0.333–0.7
/// and 0.333 without the fronts: orchid-1 and wet-1 fall below the recall floors, wet-1 and
/// bamboo-3 below the stroke floor). Calligraphy's
/// strokes still come out as one per dip (recall 0) and is not held here; the issue stays open.
#[test]
fn stage_a_loaded_brushs_elements_come_apart() {
    let floors = [
        ("orchid", 0.65),
        ("bamboo", 0.3),
        ("flower", 0.25),
        ("wet", 0.4),
    ];
    let presets: Vec<&str> = floors.iter().map(|f| f.0).collect();
    let knobs = Knobs {
        loaded: true,
        ..Knobs::default()
    };
    let runs = &runs_of(Method::Arrival, &presets, &SEEDS, &knobs);
    assert_eq!(runs.len(), floors.len() * SEEDS.len());
    for (preset, recall) in floors {
        let of: Vec<StageFigures> = runs
            .iter()
            .filter(|r| r.preset == preset)
            .cloned()
            .collect();
        floor(
            &of,
            &format!("{preset}+loaded: elements (recall)"),
            recall,
            |f| f.recall,
        );
    }
    floor(runs, "loaded: strokes (recall)", 0.5, |f| f.stroke_recall);
}

/// With the arm resting on the paper (`--arm`), the arm lifting off ink makes no element of its
/// own: a light sleeve reads lighter than the ink it lies on, so that ink darkens again as it
/// lifts, as older ink does under a leaf painted over it. Issue 16's bars for precision and
/// mean IoU hold on every run of the presets where such elements were made; strokes whole is
/// held to 0.9, under its 0.95 (flower+arm-1 is at 0.918). Measured worst: precision 1.0,
/// mean IoU 0.960 (calligraphy+arm-1), whole 0.918 (flower+arm-1). With
/// `[arrival] log_shade_ratio` at 0: precision 0.857 (calligraphy+arm-3) and whole 0.718
/// (turned-scan+arm-3).
#[test]
fn stage_the_arm_lifting_off_ink_makes_no_element() {
    let presets = ["calligraphy", "bamboo", "flower", "turned-scan"];
    let knobs = Knobs {
        arm: true,
        ..Knobs::default()
    };
    let runs = &runs_of(Method::Arrival, &presets, &SEEDS, &knobs);
    assert_eq!(runs.len(), presets.len() * SEEDS.len());
    floor(runs, "arm: elements (precision)", 0.9, |f| f.precision);
    floor(runs, "arm: elements (mean IoU)", 0.9, |f| f.mean_iou);
    floor(runs, "arm: strokes whole", 0.9, |f| f.worst_stroke_whole);
}

/// The stage runs of these presets at these seeds with the arm resting on the paper
/// (`--arm`), one per pair.
fn arm_runs(pairs: &[(&str, u64)]) -> Vec<StageFigures> {
    arm_runs_with(&Params::default(), pairs)
}

/// [`arm_runs`] with `params`.
fn arm_runs_with(params: &Params, pairs: &[(&str, u64)]) -> Vec<StageFigures> {
    let knobs = Knobs {
        arm: true,
        ..Knobs::default()
    };
    let runs: Vec<StageFigures> = pairs
        .iter()
        .flat_map(|(p, s)| runs_with(params, &[p], &[*s], &knobs))
        .collect();
    assert_eq!(runs.len(), pairs.len());
    runs
}

/// With the arm resting on the paper, fresh ink a light sleeve lay over, reading as paper in
/// the sleeve's faint light, goes back to its stroke when the sleeve lifts
/// ([`sumie::pipeline::arrival::ArrivalParams::lit_shade_ratio`]): those readings no longer
/// say the paper was seen bare. Before, the intervals started after the ink came (truth in
/// interval 0.917 on bump+arm-2, 0.921 on skewed-scan+arm-2) and the hidden ink came out as
/// an element of its own (precision 0.923 calligraphy+arm-3, 0.875 skewed-scan+arm-2, 0.889
/// drift+arm-2). At 0.93 a sleeve reading 0.930–0.932 of the usual light still said so
/// (truth in interval 0.948 on overlap+arm-3, 0.957 on bump+arm-2). Measured now: precision
/// 1.0 on the first three, truth in interval 0.996 (bump+arm-2, overlap+arm-3) to 0.998:
/// issue 16's 0.99.
#[test]
fn stage_ink_a_light_sleeve_hid_goes_back_to_its_stroke() {
    let split = arm_runs(&[("calligraphy", 3), ("skewed-scan", 2), ("drift", 2)]);
    floor(&split, "sleeve: elements (precision)", 0.95, |f| {
        f.precision
    });
    let mut late = split;
    late.extend(arm_runs(&[("bump", 2), ("overlap", 3)]));
    floor(&late, "sleeve: truth in interval", 0.99, |f| {
        f.interval_holds
    });
}

/// With the arm resting over ink where no bare paper shows it (a flower's centre), its dark
/// spell is not the ink's arrival once the paper there is seen bare after it
/// ([`sumie::pipeline::arrival::ArrivalParams::rebare_readings`]). Before, the spell outlasted
/// the bare paper seen after it, and the step fit dated 100 cells of a later petal 96 frames
/// early: flower+arm-1's truth in interval was 0.984 and its mean IoU 0.963. Measured now:
/// 0.998 and 0.974.
#[test]
fn stage_paper_seen_bare_after_the_arm_undoes_its_dark() {
    let runs = arm_runs(&[("flower", 1)]);
    floor(&runs, "arm's dark spell: truth in interval", 0.99, |f| {
        f.interval_holds
    });
    floor(&runs, "arm's dark spell: mean IoU", 0.97, |f| f.mean_iou);
}

/// With the arm resting on the paper, older ink it lay over through one element's quiet
/// window is not taken by the next element, and ink it hid there is still seen darkening under
/// a later leaf ([`sumie::pipeline::arrival::ArrivalParams::quiet_faint_share`]). The runs are
/// those where it broke strokes apart: strokes whole was 0.547–0.812 on them before (mean IoU
/// 0.807 on skewed-scan+arm-2). Measured now: whole 0.968 (wet+arm-3) to 0.985, mean IoU
/// 0.883 (bump+arm-3) to 0.949. Held to issue 16's whole bar, and mean IoU to issue 12's.
#[test]
fn stage_older_ink_the_arm_lay_over_stays_with_its_leaf() {
    let mut runs = arm_runs(&[
        ("orchid", 2),
        ("bump", 3),
        ("skewed-scan", 1),
        ("skewed-scan", 2),
        ("wet", 3),
    ]);
    let arm_6 = runs_of(Method::Arrival, &["arm"], &[6], &Knobs::default());
    assert_eq!(arm_6.len(), 1);
    runs.extend(arm_6);
    floor(&runs, "arm over older ink: strokes whole", WHOLE_BAR, |f| {
        f.worst_stroke_whole
    });
    floor(
        &runs,
        "arm over older ink: elements (mean IoU)",
        0.85,
        |f| f.mean_iou,
    );
}

/// With the arm over a two-stroke leaf's turn, the second stroke's first cells go into the
/// first (their interval reaches back into it), so the second starts farther from the first's
/// end than 3 widths; it still lies far nearer that end than the first's start
/// ([`sumie::pipeline::arrival::ArrivalParams::merge_end_ratio`]). The runs are those where such
/// a leaf came out as two elements: precision 0.800 (drift+arm-3) to 0.938 before, strokes whole
/// 0.880 (overlap+arm-2) to 0.983. Measured now: precision 1.0 on each, whole 0.978 to 0.989.
#[test]
fn stage_a_leaf_whose_turn_the_arm_hid_stays_one_element() {
    let runs = arm_runs(&[
        ("orchid", 2),
        ("bump", 2),
        ("drift", 3),
        ("signed", 2),
        ("overlap", 2),
    ]);
    floor(&runs, "arm over a turn: elements (precision)", 0.95, |f| {
        f.precision
    });
    floor(&runs, "arm over a turn: strokes whole", WHOLE_BAR, |f| {
        f.worst_stroke_whole
    });
}

/// A burst left mostly as rims of older ink (the arm lifting off a leaf whose edge bled under
/// it, light drifting over older edges) is no element: what is left of it joins the stroke it
/// touches ([`sumie::pipeline::arrival::ArrivalParams::fold_rimmed`]). Before, it took the
/// older ink it darkened again as an element of its own: precision 0.889 and whole 0.790 on
/// drift+arm-1, precision 0.833 on wet+arm-3. Measured now: 1.0 / 0.973 and 0.909 / 0.968.
#[test]
fn stage_a_burst_left_mostly_as_rims_is_no_element() {
    let runs = arm_runs(&[("drift", 1), ("wet", 3)]);
    floor(&runs, "rims' burst: elements (precision)", 0.9, |f| {
        f.precision
    });
    floor(&runs, "rims' burst: strokes whole", WHOLE_BAR, |f| {
        f.worst_stroke_whole
    });
}

/// Asked to ([`sumie::pipeline::arrival::ArrivalParams::tip_arrival_s`] at 0.8 s), ink a
/// sleeve's shade lay over until the brush's tip came arrives with the tip, and a stem whose
/// lower half the shade reached first is one element. Off (the default), the shade's early
/// dates are a burst of their own: whole 0.753 on splatter+arm-2 and 0.803 on signed+arm-3,
/// precision 0.909 and 0.933. Measured on: whole 0.987 and 0.977, precision 1.0. It stays off
/// for what it costs elsewhere (its documentation).
#[test]
fn stage_ink_under_a_shade_arrives_with_the_tip_when_asked() {
    let mut params = Params::default();
    params.arrival.tip_arrival_s = 0.8;
    let runs = arm_runs_with(&params, &[("splatter", 2), ("signed", 3)]);
    floor(&runs, "tip arrival: elements (precision)", 0.95, |f| {
        f.precision
    });
    floor(&runs, "tip arrival: strokes whole", WHOLE_BAR, |f| {
        f.worst_stroke_whole
    });
}

#[test]
fn stage_keyframes_lie_in_their_windows() {
    floor(arrival_runs(), "keyframes", 0.9, |f| f.keyframe_in_window);
}

#[test]
fn stage_order_follows_the_painting() {
    floor(arrival_runs(), "order", 0.95, |f| f.order);
}

/// Overlaps held by both their elements, on every run: measured worst 0.918 (skewed-scan-2)
/// now that both touching elements hold the cell beside their own, 0.904 when only the later
/// one did, 0.784 before `[arrival] shared_edge`.
const OVERLAP_FLOOR: f64 = 0.9;
/// Issue 16's bar: the largest element holds this share of every stroke.
const WHOLE_BAR: f64 = 0.95;

#[test]
fn known_short_presets_are_still_short() {
    for (preset, why) in KNOWN_SHORT {
        let short = arrival_runs()
            .iter()
            .filter(|r| r.preset == *preset)
            .any(|r| {
                r.recall < 0.95
                    || r.precision < 0.85
                    || r.mean_iou < 0.85
                    || r.overlap < OVERLAP_FLOOR
                    || r.worst_stroke_whole < WHOLE_BAR
            });
        assert!(
            short,
            "{preset} now clears the element and overlap floors and issue 16's whole-stroke bar \
             on every seed: take it out of KNOWN_SHORT \
             (it was there because {why})"
        );
    }
}

#[test]
fn the_papers_method_runs_every_stage_on_every_preset() {
    // The baseline the default method beats: held to what it does today, so it keeps running
    // and keeps its figures, not to the bar.
    let r = paper_runs();
    floor(r, "paper: elements (recall)", 0.1, |f| f.recall);
    floor(r, "paper: elements (precision)", 0.5, |f| f.precision);
    floor(r, "paper: keyframes", 0.7, |f| f.keyframe_in_window);
    floor(r, "paper: order", 0.9, |f| f.order);
}
