//! `sumie score` against a hand-made 200x150 capture and hand-made sessions, each built to give
//! figures worked out by hand in its comments. Also the broken inputs a failing pipeline writes:
//! each must score zero with a problem naming the file, and never panic.

use std::fs;
use std::path::Path;

use image::{GrayImage, Luma, Rgb, RgbImage, Rgba, RgbaImage};
use sumie::scene::{self, BoxPx, ElementEntry, ElementsFile, Mat3, Point, ScanRef};
use sumie::score::{MatchRow, Score, score};
use sumie::synth::truth::{
    FrameRange, Margins, Truth, TruthElement, TruthPaper, TruthScan, TruthSegment, TruthVideo,
};
use tempfile::TempDir;

const SCAN_W: u32 = 200;
const SCAN_H: u32 = 150;

/// A truth element: a filled rectangle.
struct Rect {
    id: u32,
    x: u32,
    y: u32,
    w: u32,
    h: u32,
    order: u32,
    window: (u64, u64),
}

/// Three 20x10 rectangles (200 px each). The third touches the scan's bottom edge, so clipping
/// can be seen.
const RECTS: [Rect; 3] = [
    Rect {
        id: 10,
        x: 30,
        y: 30,
        w: 20,
        h: 10,
        order: 0,
        window: (10, 19),
    },
    Rect {
        id: 11,
        x: 100,
        y: 40,
        w: 20,
        h: 10,
        order: 1,
        window: (30, 39),
    },
    Rect {
        id: 12,
        x: 170,
        y: 140,
        w: 20,
        h: 10,
        order: 2,
        window: (60, 69),
    },
];

/// Segment A, frames 0..=49: video = 0.5 · scan + (5, 3).
const SCAN_TO_FRAME_A: Mat3 = [[0.5, 0.0, 5.0], [0.0, 0.5, 3.0], [0.0, 0.0, 1.0]];
/// Segment B, frames 50..=99 (after a bump): video = 0.5 · scan + (8, -2).
const SCAN_TO_FRAME_B: Mat3 = [[0.5, 0.0, 8.0], [0.0, 0.5, -2.0], [0.0, 0.0, 1.0]];
/// Their exact inverses: scan = 2 · (video - t).
const FRAME_TO_SCAN_A: Mat3 = [[2.0, 0.0, -10.0], [0.0, 2.0, -6.0], [0.0, 0.0, 1.0]];
const FRAME_TO_SCAN_B: Mat3 = [[2.0, 0.0, -16.0], [0.0, 2.0, 4.0], [0.0, 0.0, 1.0]];

fn bbox(x: u32, y: u32, width: u32, height: u32) -> BoxPx {
    BoxPx {
        x,
        y,
        width,
        height,
    }
}

/// Writes the capture: full-scan 8-bit masks under `masks/` and `truth.json`.
fn write_truth(dir: &Path) {
    fs::create_dir_all(dir.join("masks")).unwrap();
    let mut elements = Vec::new();
    for r in &RECTS {
        let mut mask = GrayImage::new(SCAN_W, SCAN_H);
        for y in r.y..r.y + r.h {
            for x in r.x..r.x + r.w {
                mask.put_pixel(x, y, Luma([255]));
            }
        }
        let file = format!("masks/e{}.png", r.id);
        mask.save(dir.join(&file)).unwrap();
        elements.push(TruthElement {
            id: r.id,
            kind: "leaf".into(),
            order: r.order,
            strokes: 1,
            pale: false,
            painted: FrameRange {
                first: r.window.0 - 5,
                last: r.window.0 - 1,
            },
            keyframe_window: FrameRange {
                first: r.window.0,
                last: r.window.1,
            },
            mask: file,
            bbox_px: bbox(r.x, r.y, r.w, r.h),
            role: sumie::scene::Role::Plant,
        });
    }
    let corners_scan = [
        Point { x: 10.0, y: 10.0 },
        Point { x: 190.0, y: 10.0 },
        Point { x: 190.0, y: 140.0 },
        Point { x: 10.0, y: 140.0 },
    ];
    let segment = |first_frame, last_frame, h: Mat3| TruthSegment {
        first_frame,
        last_frame,
        scan_to_frame: h,
        corners_frame: corners_scan.map(|p| scene::apply(&h, p)),
    };
    let truth = Truth {
        format: Truth::FORMAT.into(),
        version: Truth::VERSION,
        preset: "hand-made".into(),
        seed: 0,
        video: TruthVideo {
            file: "video.mp4".into(),
            width: 110,
            height: 80,
            fps: 30.0,
            frames: 100,
            lens: None,
            timestamps_ms: None,
        },
        scan: TruthScan {
            file: "scan.png".into(),
            width: SCAN_W,
            height: SCAN_H,
            quarter_turns: 0,
        },
        paper: TruthPaper {
            width_mm: 180.0,
            height_mm: 130.0,
            paper_to_scan: [[1.0, 0.0, 10.0], [0.0, 1.0, 10.0], [0.0, 0.0, 1.0]],
            corners_scan,
            margins: Margins {
                left: 10.0,
                top: 10.0,
                right: 10.0,
                bottom: 10.0,
            },
            skew_deg: 0.0,
        },
        segments: vec![
            segment(0, 49, SCAN_TO_FRAME_A),
            segment(50, 99, SCAN_TO_FRAME_B),
        ],
        anchor: Point { x: 100.0, y: 140.0 },
        elements,
        specks: Vec::new(),
        wet: None,
        arm: None,
        dip_every: None,
    };
    fs::write(
        dir.join("truth.json"),
        serde_json::to_string_pretty(&truth).unwrap(),
    )
    .unwrap();
}

fn truth() -> TempDir {
    let dir = TempDir::new().unwrap();
    write_truth(dir.path());
    dir
}

/// A session element: its crop and where it sits.
struct Crop {
    id: u32,
    bbox: BoxPx,
    order: u32,
    keyframe: u64,
    image: CropImage,
    role: sumie::scene::Role,
}

enum CropImage {
    Rgba(RgbaImage),
    Rgb(RgbImage),
}

/// An opaque black crop filling `w`x`h`.
fn solid(w: u32, h: u32) -> CropImage {
    CropImage::Rgba(RgbaImage::from_pixel(w, h, Rgba([0, 0, 0, 255])))
}

/// A session element covering exactly truth rectangle `r` moved by (`dx`, `dy`), in its order,
/// with its keyframe at the start of its window. Session ids are truth ids + 90.
fn moved(r: &Rect, dx: u32, dy: u32) -> Crop {
    Crop {
        id: r.id + 90,
        bbox: bbox(r.x + dx, r.y + dy, r.w, r.h),
        order: r.order,
        keyframe: r.window.0,
        image: solid(r.w, r.h),
        role: sumie::scene::Role::Plant,
    }
}

fn perfect() -> Vec<Crop> {
    RECTS.iter().map(|r| moved(r, 0, 0)).collect()
}

fn registration_json(segments: &[(u64, u64, Mat3)]) -> String {
    let segments: Vec<_> = segments
        .iter()
        .map(|(first, last, m)| {
            serde_json::json!({"first_frame": first, "last_frame": last, "frame_to_scan": m})
        })
        .collect();
    serde_json::json!({ "segments": segments }).to_string()
}

fn exact_registration() -> String {
    registration_json(&[(0, 49, FRAME_TO_SCAN_A), (50, 99, FRAME_TO_SCAN_B)])
}

/// Writes `elements.json`, `elements/e<id>.png` and, if given, `registration.json`.
fn write_session(dir: &Path, crops: &[Crop], registration: Option<&str>) {
    fs::create_dir_all(dir.join("elements")).unwrap();
    let mut elements = Vec::new();
    for c in crops {
        let image = format!("elements/e{}.png", c.id);
        match &c.image {
            CropImage::Rgba(i) => i.save(dir.join(&image)).unwrap(),
            CropImage::Rgb(i) => i.save(dir.join(&image)).unwrap(),
        }
        elements.push(ElementEntry {
            id: c.id,
            image,
            order: c.order,
            keyframe: c.keyframe,
            strokes: 1,
            bbox_px: c.bbox,
            bbox: c.bbox.normalised(SCAN_W, SCAN_H),
            frames: None,
            role: c.role,
        });
    }
    let file = ElementsFile {
        format: ElementsFile::FORMAT.into(),
        version: ElementsFile::VERSION,
        scan: ScanRef {
            file: "scan.png".into(),
            width: SCAN_W,
            height: SCAN_H,
        },
        anchor: Point { x: 0.5, y: 0.9 },
        fps: None,
        elements,
    };
    fs::write(
        dir.join("elements.json"),
        serde_json::to_string_pretty(&file).unwrap(),
    )
    .unwrap();
    if let Some(r) = registration {
        fs::write(dir.join("registration.json"), r).unwrap();
    }
}

fn session(crops: &[Crop], registration: Option<&str>) -> TempDir {
    let dir = TempDir::new().unwrap();
    write_session(dir.path(), crops, registration);
    dir
}

fn run(session: &TempDir, truth: &TempDir) -> Score {
    score(session.path(), truth.path())
}

#[track_caller]
fn assert_close(got: f64, want: f64, what: &str) {
    assert!((got - want).abs() < 1e-12, "{what}: got {got}, want {want}");
}

#[track_caller]
fn assert_figures(s: &Score, recall: f64, precision: f64, mean_iou: f64) {
    assert_close(s.recall, recall, "recall");
    assert_close(s.precision, precision, "precision");
    assert_close(s.mean_iou, mean_iou, "mean_iou");
}

/// Asserts that exactly one problem mentions every one of `words`.
#[track_caller]
fn assert_problem(s: &Score, words: &[&str]) {
    let hits = s
        .problems
        .iter()
        .filter(|p| words.iter().all(|w| p.contains(w)))
        .count();
    assert_eq!(hits, 1, "one problem with {words:?} in {:#?}", s.problems);
}

#[test]
fn a_perfect_session_scores_one_everywhere() {
    let truth = truth();
    let s = run(&session(&perfect(), Some(&exact_registration())), &truth);
    assert_eq!(s.problems, Vec::<String>::new());
    assert_figures(&s, 1.0, 1.0, 1.0);
    assert_close(s.order_accuracy, 1.0, "order");
    assert_close(s.keyframe_in_window, 1.0, "keyframe");
    let e = s.registration_error_px.expect("measured");
    assert!(e.abs() < 1e-6, "registration error {e}");
    assert_eq!((s.truth_elements, s.session_elements, s.matched), (3, 3, 3));
    let row = |truth_id, session_id| MatchRow {
        truth_id,
        session_id,
        iou: 1.0,
        truth_role: sumie::scene::Role::Plant,
        session_role: sumie::scene::Role::Plant,
    };
    assert_eq!(s.matches, vec![row(10, 100), row(11, 101), row(12, 102)]);
}

#[test]
fn shifted_masks_and_registration_score_the_hand_computed_errors() {
    // Every 20x10 rectangle moved 5 px right: overlap 15x10 = 150, union 200 + 200 - 150 = 250,
    // IoU = 0.6 >= 0.5, so all three match and mean IoU is 0.6. (The third one, now at x = 175,
    // still fits the 200 px scan.)
    let crops: Vec<Crop> = RECTS.iter().map(|r| moved(r, 5, 0)).collect();
    // Both segments' frame_to_scan land 2 scan px right of the truth: q = s + (2, 0). Through
    // scan_to_frame's scale of 0.5 that is f' = f + (1, 0), an error of exactly 1 video px at
    // every grid point, so the median is 1. Written as flat arrays of 9.
    let registration = r#"{"segments": [
        {"first_frame": 0, "last_frame": 49, "frame_to_scan": [2, 0, -8, 0, 2, -6, 0, 0, 1]},
        {"first_frame": 50, "last_frame": 99, "frame_to_scan": [2, 0, -14, 0, 2, 4, 0, 0, 1]}
    ]}"#;
    let s = run(&session(&crops, Some(registration)), &truth());
    assert_eq!(s.problems, Vec::<String>::new());
    assert_figures(&s, 1.0, 1.0, 0.6);
    for m in &s.matches {
        assert_close(m.iou, 0.6, "match iou");
    }
    let e = s.registration_error_px.expect("measured");
    assert!((e - 1.0).abs() < 1e-9, "registration error {e}");
}

#[test]
fn an_iou_of_exactly_one_half_is_a_match() {
    // A 10x10 crop over the left half of the first 20x10 rectangle: 100 / 200 = 0.5.
    let crops = [Crop {
        image: solid(10, 10),
        bbox: bbox(30, 30, 10, 10),
        ..moved(&RECTS[0], 0, 0)
    }];
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    // One match of IoU 0.5 out of 3 truth and 1 session elements.
    assert_figures(&s, 1.0 / 3.0, 1.0, 0.5 / 3.0);
    assert_eq!(s.matched, 1);
    assert_close(s.order_accuracy, 1.0, "order with one match");
}

#[test]
fn an_iou_just_under_one_half_is_not_a_match() {
    // A 9x10 crop inside the first rectangle: 90 / 200 = 0.45, which the Hungarian method still
    // pairs (it is the only overlap) but the 0.5 threshold rejects.
    let crops = [Crop {
        image: solid(9, 10),
        bbox: bbox(30, 30, 9, 10),
        ..moved(&RECTS[0], 0, 0)
    }];
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_figures(&s, 0.0, 0.0, 0.0);
    assert_eq!((s.matched, s.session_elements), (0, 1));
    assert_eq!(s.matches, vec![]);
    assert_close(s.order_accuracy, 0.0, "order with no match");
    assert_close(s.keyframe_in_window, 0.0, "keyframe with no match");
}

#[test]
fn a_rectangle_split_in_two_is_held_whole_by_its_larger_piece_only() {
    // The first 20x10 rectangle cut at x = 45 into 15x10 (150 px) and 5x10 (50 px): its larger
    // piece holds 150 / 200 = 0.75 of it, the worst of the three (the others are whole).
    let r = &RECTS[0];
    let mut crops = perfect();
    crops[0] = Crop {
        image: solid(15, 10),
        bbox: bbox(r.x, r.y, 15, 10),
        ..moved(r, 0, 0)
    };
    crops.push(Crop {
        id: 1,
        image: solid(5, 10),
        bbox: bbox(r.x + 15, r.y, 5, 10),
        ..moved(r, 0, 0)
    });
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_close(s.worst_whole, 0.75, "worst whole");
    // It counts the truth's pixels held, wherever the rest went: a crop moved 5 px right
    // holds 150 of them too.
    let crops: Vec<Crop> = RECTS.iter().map(|r| moved(r, 5, 0)).collect();
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_close(s.worst_whole, 0.75, "moved: 150 / 200");
    let s = run(&session(&perfect(), Some(&exact_registration())), &truth());
    assert_close(s.worst_whole, 1.0, "perfect");
}

#[test]
fn missing_elements_lower_recall_only() {
    // Two of three found, both exactly: recall 2/3, precision 2/2, mean IoU (1 + 1 + 0) / 3.
    let crops: Vec<Crop> = RECTS[..2].iter().map(|r| moved(r, 0, 0)).collect();
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_figures(&s, 2.0 / 3.0, 1.0, 2.0 / 3.0);
    assert_eq!((s.matched, s.session_elements), (2, 2));
}

#[test]
fn extra_elements_lower_precision_only() {
    // Two junk squares far from every rectangle: 3 matches of 5 session elements.
    let mut crops = perfect();
    for (id, x, y) in [(1, 150, 100), (2, 150, 10)] {
        crops.push(Crop {
            id,
            bbox: bbox(x, y, 10, 10),
            order: 3 + id,
            keyframe: 90,
            image: solid(10, 10),
            role: sumie::scene::Role::Plant,
        });
    }
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_figures(&s, 1.0, 3.0 / 5.0, 1.0);
    assert_eq!(s.session_elements, 5);
    // The junk is not matched, so the order and keyframe figures stay perfect.
    assert_close(s.order_accuracy, 1.0, "order");
    assert_close(s.keyframe_in_window, 1.0, "keyframe");
}

/// Rewrites the truth's elements' roles (by truth id); `None` takes the key out, as in a
/// truth file written before sumie painted inscriptions.
fn set_truth_roles(truth: &TempDir, roles: &[(u32, Option<&str>)]) {
    let path = truth.path().join("truth.json");
    let mut t: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    for e in t["elements"].as_array_mut().unwrap() {
        for (id, role) in roles {
            if e["id"] == *id {
                let e = e.as_object_mut().unwrap();
                match role {
                    Some(r) => e.insert("role".into(), (*r).into()),
                    None => e.remove("role"),
                };
            }
        }
    }
    fs::write(&path, t.to_string()).unwrap();
}

#[test]
fn a_truth_file_without_roles_is_all_plant() {
    let t = truth();
    set_truth_roles(&t, &[(10, None), (11, None), (12, None)]);
    let s = run(&session(&perfect(), Some(&exact_registration())), &t);
    assert_figures(&s, 1.0, 1.0, 1.0);
    assert_eq!((s.truth_plant, s.truth_inscriptions), (3, 0));
    assert!(s.problems.is_empty(), "{:?}", s.problems);
}

#[test]
fn inscriptions_are_not_plant_elements_and_their_roles_are_counted() {
    use sumie::scene::Role;
    let t = truth();
    set_truth_roles(&t, &[(11, Some("text")), (12, Some("seal"))]);
    // The text is called text, the seal is left as plant.
    let mut crops = perfect();
    crops[1].role = Role::Text;
    let s = run(&session(&crops, None), &t);
    // One truth plant element, matched; two session plant elements, one of them the seal.
    assert_figures(&s, 1.0, 0.5, 1.0);
    assert_eq!(
        (s.truth_plant, s.session_plant, s.matched),
        (1, 2, 1),
        "{s:?}"
    );
    assert_eq!((s.truth_inscriptions, s.inscriptions_right), (2, 1));
    assert_eq!(s.plant_as_inscription, 0);
    // Order and keyframes are over every match.
    assert_close(s.order_accuracy, 1.0, "order");
    assert_eq!(s.matches.len(), 3);
    // Now the plant's element is called a seal and the seal a seal.
    crops[0].role = Role::Seal;
    crops[2].role = Role::Seal;
    let s = run(&session(&crops, None), &t);
    assert_figures(&s, 0.0, 0.0, 0.0);
    assert_eq!((s.inscriptions_right, s.plant_as_inscription), (2, 1));
}

#[test]
fn reversed_order_scores_zero_order_accuracy() {
    // Session orders 2, 1, 0 against truth 0, 1, 2: all three pairs disagree.
    let mut crops = perfect();
    for c in &mut crops {
        c.order = 2 - c.order;
    }
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_close(s.order_accuracy, 0.0, "order");
    assert_figures(&s, 1.0, 1.0, 1.0);
}

#[test]
fn one_swap_in_order_scores_two_thirds() {
    // Session orders 1, 0, 2: pair (0, 1) disagrees; (0, 2) and (1, 2) agree.
    let mut crops = perfect();
    crops[0].order = 1;
    crops[1].order = 0;
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_close(s.order_accuracy, 2.0 / 3.0, "order");
}

#[test]
fn a_keyframe_just_outside_its_window_scores_two_thirds() {
    // Windows are inclusive: 10 in 10..=19 and 69 in 60..=69 count, 40 in 30..=39 does not.
    let mut crops = perfect();
    crops[0].keyframe = 10;
    crops[1].keyframe = 40;
    crops[2].keyframe = 69;
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_close(s.keyframe_in_window, 2.0 / 3.0, "keyframe");
    assert_figures(&s, 1.0, 1.0, 1.0);
}

#[test]
fn alpha_of_128_is_on_and_127_is_off() {
    // The first crop is 30 px wide: its left 20 columns (the rectangle) have alpha 128, the
    // right 10 alpha 127. If 127 counted, IoU would be 200 / 300; if 128 did not, 0.
    let mut crops = perfect();
    crops[0].bbox = bbox(30, 30, 30, 10);
    crops[0].image = CropImage::Rgba(RgbaImage::from_fn(30, 10, |x, _| {
        Rgba([0, 0, 0, if x < 20 { 128 } else { 127 }])
    }));
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_eq!(s.problems, Vec::<String>::new());
    assert_figures(&s, 1.0, 1.0, 1.0);
}

#[test]
fn a_crop_without_alpha_counts_as_fully_on_and_is_reported() {
    // An RGB 30x10 crop over the first rectangle is all ON: IoU 200 / 300 = 2/3, still a match.
    // Mean IoU = (2/3 + 1 + 1) / 3 = 8/9.
    let mut crops = perfect();
    crops[0].bbox = bbox(30, 30, 30, 10);
    crops[0].image = CropImage::Rgb(RgbImage::from_pixel(30, 10, Rgb([255, 255, 255])));
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_figures(&s, 1.0, 1.0, 8.0 / 9.0);
    assert_problem(&s, &["e100.png", "no alpha"]);
    assert_eq!(s.problems.len(), 1, "{:#?}", s.problems);
}

#[test]
fn a_bbox_leaving_the_scan_is_clipped_and_reported() {
    // The third crop is 40x20 at (170, 140) in a 200x150 scan: clipped to 30x10, over the 20x10
    // truth rectangle: IoU 200 / 300 = 2/3, a match. Unclipped it would be 200 / 800 = 0.25, no
    // match. Mean IoU = (1 + 1 + 2/3) / 3 = 8/9.
    let mut crops = perfect();
    crops[2].bbox = bbox(170, 140, 40, 20);
    crops[2].image = solid(40, 20);
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_figures(&s, 1.0, 1.0, 8.0 / 9.0);
    assert_problem(&s, &["elements.json", "element 102", "clipped"]);
    assert_eq!(s.problems.len(), 1, "{:#?}", s.problems);
}

#[test]
fn a_crop_of_the_wrong_size_counts_as_empty() {
    // The first crop is 19x10 but its bbox_px says 20x10: it is empty, so 2 matches of 3 and 3.
    let mut crops = perfect();
    crops[0].image = solid(19, 10);
    let s = run(&session(&crops, Some(&exact_registration())), &truth());
    assert_figures(&s, 2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0);
    assert_eq!(s.session_elements, 3);
    assert_problem(&s, &["e100.png", "19x10", "20x10"]);
}

#[test]
fn a_truncated_png_counts_as_empty_and_names_the_file() {
    // The second crop loses the second half of its bytes: 2 matches of 3 truth and 3 session.
    let truth = truth();
    let session = session(&perfect(), Some(&exact_registration()));
    let png = session.path().join("elements/e101.png");
    let bytes = fs::read(&png).unwrap();
    fs::write(&png, &bytes[..bytes.len() / 2]).unwrap();
    let s = run(&session, &truth);
    assert_figures(&s, 2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0);
    assert_eq!(s.session_elements, 3);
    assert_problem(&s, &["e101.png"]);
    assert_eq!(s.problems.len(), 1, "{:#?}", s.problems);
    assert_eq!(
        s.matches.iter().map(|m| m.truth_id).collect::<Vec<_>>(),
        vec![10, 12]
    );
}

#[test]
fn a_missing_crop_counts_as_empty_and_names_the_file() {
    let truth = truth();
    let session = session(&perfect(), Some(&exact_registration()));
    fs::remove_file(session.path().join("elements/e102.png")).unwrap();
    let s = run(&session, &truth);
    assert_figures(&s, 2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0);
    assert_problem(&s, &["e102.png", "cannot read"]);
}

#[test]
fn elements_json_that_is_not_json_scores_zero_but_keeps_the_registration() {
    let truth = truth();
    let session = session(&perfect(), Some(&exact_registration()));
    fs::write(session.path().join("elements.json"), "not json").unwrap();
    let s = run(&session, &truth);
    assert_figures(&s, 0.0, 0.0, 0.0);
    assert_close(s.order_accuracy, 0.0, "order");
    assert_close(s.keyframe_in_window, 0.0, "keyframe");
    assert_eq!((s.truth_elements, s.session_elements, s.matched), (3, 0, 0));
    assert_problem(&s, &["elements.json", "malformed"]);
    assert_eq!(s.problems.len(), 1, "{:#?}", s.problems);
    let e = s
        .registration_error_px
        .expect("registration is independent");
    assert!(e.abs() < 1e-6, "registration error {e}");
}

#[test]
fn elements_json_of_another_format_scores_zero() {
    let truth = truth();
    let session = session(&perfect(), Some(&exact_registration()));
    let path = session.path().join("elements.json");
    let text = fs::read_to_string(&path)
        .unwrap()
        .replace("\"version\": 1", "\"version\": 2");
    fs::write(&path, text).unwrap();
    let s = run(&session, &truth);
    assert_figures(&s, 0.0, 0.0, 0.0);
    assert_problem(&s, &["elements.json", "version 2"]);
}

#[test]
fn a_missing_registration_gives_no_figure_but_keeps_the_element_figures() {
    let s = run(&session(&perfect(), None), &truth());
    assert_eq!(s.registration_error_px, None);
    assert_figures(&s, 1.0, 1.0, 1.0);
    assert_problem(&s, &["registration.json", "cannot read"]);
    assert_eq!(s.problems.len(), 1, "{:#?}", s.problems);
}

#[test]
fn a_malformed_registration_gives_no_figure() {
    // Eight numbers are neither a 3x3 nor a flat 9.
    let registration = serde_json::json!({"segments": [
        {"first_frame": 0, "last_frame": 99, "frame_to_scan": [1, 0, 0, 0, 1, 0, 0, 0]}
    ]});
    let s = run(
        &session(&perfect(), Some(&registration.to_string())),
        &truth(),
    );
    assert_eq!(s.registration_error_px, None);
    assert_problem(&s, &["registration.json", "malformed"]);
    assert_figures(&s, 1.0, 1.0, 1.0);
}

#[test]
fn a_degenerate_registration_matrix_counts_as_infinite_error() {
    // Segment A's frame_to_scan has a zero bottom row, so every point goes to infinity (or NaN):
    // 3 frames x 81 points are infinite, and B's 3 x 81 are exact (0). With an even count of 486,
    // the median is the mean of the 243rd and 244th values, 0 and infinity: not measurable.
    let zero_row = [[2.0, 0.0, -10.0], [0.0, 2.0, -6.0], [0.0, 0.0, 0.0]];
    let registration = registration_json(&[(0, 49, zero_row), (50, 99, FRAME_TO_SCAN_B)]);
    let s = run(&session(&perfect(), Some(&registration)), &truth());
    assert_eq!(s.registration_error_px, None);
    for frame in [0, 24, 49] {
        assert_problem(
            &s,
            &[
                "registration.json",
                &format!("frame {frame} "),
                "81 grid points",
            ],
        );
    }
    assert_eq!(s.problems.len(), 3, "{:#?}", s.problems);
}

#[test]
fn frames_no_segment_covers_count_as_infinite_error() {
    // Truth probes frames 0, 24, 49 (segment A) and 50, 74, 99 (segment B). The session covers
    // 0..=49 two scan px off (error 1, as in the shifted test) and 50..=74 exactly (error 0), but
    // not 99. Sorted errors: 162 zeros, 243 ones, 81 infinities; the two middle values of 486
    // (indices 242 and 243) are both 1.
    let off_a = [[2.0, 0.0, -8.0], [0.0, 2.0, -6.0], [0.0, 0.0, 1.0]];
    let registration = registration_json(&[(0, 49, off_a), (50, 74, FRAME_TO_SCAN_B)]);
    let s = run(&session(&perfect(), Some(&registration)), &truth());
    let e = s.registration_error_px.expect("median is finite");
    assert!((e - 1.0).abs() < 1e-9, "registration error {e}");
    assert_problem(&s, &["registration.json", "covers frame 99;"]);
    assert_eq!(s.problems.len(), 1, "{:#?}", s.problems);
}

#[test]
fn half_the_frames_uncovered_gives_no_registration_figure() {
    // Only segment A is covered: 243 exact points and 243 infinite ones, so the median is
    // (0 + infinity) / 2. Each of frames 50, 74 and 99 is reported.
    let registration = registration_json(&[(0, 49, FRAME_TO_SCAN_A)]);
    let s = run(&session(&perfect(), Some(&registration)), &truth());
    assert_eq!(s.registration_error_px, None);
    for frame in [50, 74, 99] {
        assert_problem(
            &s,
            &["registration.json", &format!("covers frame {frame};")],
        );
    }
    assert_figures(&s, 1.0, 1.0, 1.0);
}

#[test]
fn a_missing_session_folder_scores_zero_and_names_it() {
    let truth = truth();
    let parent = TempDir::new().unwrap();
    let missing = parent.path().join("nowhere.sumie");
    let s = score(&missing, truth.path());
    assert_figures(&s, 0.0, 0.0, 0.0);
    assert_eq!(s.registration_error_px, None);
    assert_eq!((s.truth_elements, s.session_elements), (3, 0));
    assert_eq!(
        s.problems,
        vec![format!("{}: not a folder", missing.display())]
    );
}

#[test]
fn a_missing_truth_json_scores_zero_and_names_it() {
    let truth = truth();
    fs::remove_file(truth.path().join("truth.json")).unwrap();
    let s = run(&session(&perfect(), Some(&exact_registration())), &truth);
    assert_figures(&s, 0.0, 0.0, 0.0);
    assert_close(s.order_accuracy, 0.0, "order");
    assert_close(s.keyframe_in_window, 0.0, "keyframe");
    assert_eq!(s.registration_error_px, None);
    // The session is still read, so its size is known.
    assert_eq!((s.truth_elements, s.session_elements), (0, 3));
    assert_problem(&s, &["truth.json", "cannot read"]);
    assert_eq!(s.problems.len(), 1, "{:#?}", s.problems);
}

#[test]
fn a_truth_json_that_is_not_json_scores_zero() {
    let truth = truth();
    fs::write(truth.path().join("truth.json"), "{\"format\": ").unwrap();
    let s = run(&session(&perfect(), Some(&exact_registration())), &truth);
    assert_figures(&s, 0.0, 0.0, 0.0);
    assert_problem(&s, &["truth.json", "malformed"]);
}

#[test]
fn a_missing_truth_mask_leaves_its_element_unmatched() {
    // Truth element 11 has no pixels: 2 matches of 3 truth and 3 session elements.
    let truth = truth();
    fs::remove_file(truth.path().join("masks/e11.png")).unwrap();
    let s = run(&session(&perfect(), Some(&exact_registration())), &truth);
    assert_figures(&s, 2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0);
    assert_eq!(s.truth_elements, 3);
    assert_problem(&s, &["e11.png", "cannot read"]);
}

#[test]
fn a_truth_bbox_that_disagrees_with_its_mask_is_reported_and_the_mask_wins() {
    let truth = truth();
    let path = truth.path().join("truth.json");
    let mut t: Truth = serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    t.elements[0].bbox_px.width = 21;
    fs::write(&path, serde_json::to_string(&t).unwrap()).unwrap();
    let s = run(&session(&perfect(), Some(&exact_registration())), &truth);
    assert_figures(&s, 1.0, 1.0, 1.0);
    assert_problem(&s, &["truth.json", "element 10", "bbox_px"]);
}

#[test]
fn a_session_with_nothing_in_it_scores_zero_without_problems() {
    let s = run(&session(&[], Some(&exact_registration())), &truth());
    assert_figures(&s, 0.0, 0.0, 0.0);
    assert_eq!(s.problems, Vec::<String>::new());
    assert_eq!((s.truth_elements, s.session_elements), (3, 0));
}

#[test]
fn a_session_made_for_another_scan_size_is_reported() {
    // The crops are still placed in truth's 200x150 scan, so the figures stay perfect.
    let truth = truth();
    let session = session(&perfect(), Some(&exact_registration()));
    let path = session.path().join("elements.json");
    let mut file: ElementsFile = serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    file.scan.width = 400;
    fs::write(&path, serde_json::to_string(&file).unwrap()).unwrap();
    let s = run(&session, &truth);
    assert_figures(&s, 1.0, 1.0, 1.0);
    assert_problem(&s, &["elements.json", "400x150", "200x150"]);
    assert_eq!(s.problems.len(), 1, "{:#?}", s.problems);
}

#[test]
fn drops_are_found_as_specks_by_their_box_or_counted_as_left_in_an_element() {
    let t = truth();
    let path = t.path().join("truth.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    let drop = |x: f64, y: f64| serde_json::json!({"frame": 5, "centre": {"x": x, "y": y}, "diameter_mm": 4.0});
    // Two on bare paper, one where the session has element 11's ink.
    v["specks"] = serde_json::json!([drop(10.0, 100.0), drop(60.0, 120.0), drop(105.0, 45.0)]);
    fs::write(&path, v.to_string()).unwrap();
    let s = session(&perfect(), Some(&exact_registration()));
    let speck = |x: u32, y: u32, w: u32| serde_json::json!({"frame": 5, "centre": {"x": x, "y": y}, "bbox_px": {"x": x, "y": y, "width": w, "height": w}});
    // The first drop inside a box, the second 2 px outside one (within the slack), and a
    // speck where no drop fell.
    let listed = serde_json::json!({"proposal": {"specks": [speck(5, 95, 10), speck(62, 122, 6), speck(150, 10, 5)]}});
    fs::write(s.path().join("session.json"), listed.to_string()).unwrap();
    let got = run(&s, &t);
    assert_eq!(
        (
            got.truth_specks,
            got.specks_found,
            got.specks_as_elements,
            got.session_specks
        ),
        (3, 2, 1, 3),
        "{got:?}"
    );
    // Without a session.json the session lists none, and that is no problem.
    fs::remove_file(s.path().join("session.json")).unwrap();
    let got = run(&s, &t);
    assert_eq!((got.specks_found, got.session_specks), (0, 0));
    assert!(got.problems.is_empty(), "{:?}", got.problems);
}

#[test]
fn a_truth_segment_claiming_trillions_of_frames_is_scored_at_once() {
    // Found by the fuzzer: a truth.json whose segment ends at frame 4·10¹² had `sumie score`
    // step through every frame. The error is worked out once per run of frames that one session
    // segment covers, so it is the same figure, at once.
    let huge: u64 = 4_000_000_000_000;
    let truth = truth();
    let path = truth.path().join("truth.json");
    let mut t: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    t["segments"][1]["last_frame"] = huge.into();
    fs::write(&path, t.to_string()).unwrap();

    let covered = registration_json(&[(0, 49, FRAME_TO_SCAN_A), (50, huge, FRAME_TO_SCAN_B)]);
    let s = run(&session(&perfect(), Some(&covered)), &truth);
    assert_eq!(s.registration_error_px, Some(0.0), "{:#?}", s.problems);
    assert_eq!(s.registration_worst_px, Some(0.0));
    assert!(s.problems.is_empty(), "{:#?}", s.problems);

    // Covered only to frame 74: the worst frame is unknown, and the probed last frame is named.
    let short = registration_json(&[(0, 49, FRAME_TO_SCAN_A), (50, 74, FRAME_TO_SCAN_B)]);
    let s = run(&session(&perfect(), Some(&short)), &truth);
    assert_eq!(s.registration_worst_px, None);
    assert_problem(&s, &["registration.json", &format!("covers frame {huge};")]);
    assert_problem(
        &s,
        &[
            "registration.json",
            &format!("covers frame {};", 50 + (huge - 50) / 2),
        ],
    );
}
