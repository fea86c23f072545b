//! `sumie synth`: determinism, and truth that agrees with the pictures it describes.

use std::path::{Path, PathBuf};
use std::process::Command;

use image::GenericImageView;
use sumie::scene::{Point, apply};
use sumie::synth::truth::Truth;

use crate::common::{capture, decode_frame_gray, read_truth};

fn sha(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_same_preset_and_seed_give_the_same_capture_bit_for_bit() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    for d in [a.path(), b.path()] {
        sumie::synth::synthesize("calligraphy", 4, d, &mut |_, _, _| {}).unwrap();
    }
    for f in [
        "truth.json",
        "capture.mp4",
        "scan.png",
        "truth/element_000.png",
        "truth/element_011.png",
    ] {
        assert!(
            sha(&a.path().join(f)) == sha(&b.path().join(f)),
            "{f} differs between two runs"
        );
    }
    let other = tempfile::tempdir().unwrap();
    sumie::synth::synthesize("calligraphy", 5, other.path(), &mut |_, _, _| {}).unwrap();
    assert_ne!(
        sha(&a.path().join("truth.json")),
        sha(&other.path().join("truth.json"))
    );
}

/// Median grey of the paper in the scan, sampled well inside its corners.
fn paper_level(scan: &image::GrayImage, t: &Truth) -> f64 {
    let c = &t.paper.corners_scan;
    let mut v = Vec::new();
    for i in 1..20 {
        for j in 1..20 {
            let (u, w) = (f64::from(i) / 20.0, f64::from(j) / 20.0);
            let x = (1.0 - w) * ((1.0 - u) * c[0].x + u * c[1].x)
                + w * ((1.0 - u) * c[3].x + u * c[2].x);
            let y = (1.0 - w) * ((1.0 - u) * c[0].y + u * c[1].y)
                + w * ((1.0 - u) * c[3].y + u * c[2].y);
            v.push(f64::from(scan.get_pixel(x as u32, y as u32)[0]));
        }
    }
    v.sort_by(f64::total_cmp);
    // Most of the sheet is bare paper, so the upper quartile is paper, not ink.
    v[v.len() * 3 / 4]
}

fn check_masks_lie_on_the_scans_ink(dir: &Path) {
    let t = read_truth(dir);
    let scan = image::open(dir.join(&t.scan.file)).unwrap().to_luma8();
    assert_eq!(scan.dimensions(), (t.scan.width, t.scan.height));
    let paper = paper_level(&scan, &t);
    let ink = |x: u32, y: u32| f64::from(scan.get_pixel(x, y)[0]) < paper - 8.0;
    let mut union = vec![false; (t.scan.width * t.scan.height) as usize];
    for e in &t.elements {
        let m = image::open(dir.join(&e.mask)).unwrap().to_luma8();
        assert_eq!(m.dimensions(), scan.dimensions(), "{}", e.mask);
        let (mut on, mut inked) = (0u64, 0u64);
        for (x, y, p) in m.enumerate_pixels() {
            if p[0] > 0 {
                on += 1;
                inked += u64::from(ink(x, y));
                union[(y * t.scan.width + x) as usize] = true;
            }
        }
        assert!(on > 500, "{}: only {on} pixels", e.mask);
        let frac = inked as f64 / on as f64;
        assert!(
            frac >= 0.99,
            "{}: {:.4} of the mask is ink (paper level {paper})",
            e.mask,
            frac
        );
        let b = e.bbox_px;
        let (bx, by) = m
            .view(b.x, b.y, b.width, b.height)
            .pixels()
            .fold((0, 0), |a, (_, _, p)| (a.0 + u64::from(p[0] > 0), a.1 + 1));
        assert_eq!(bx, on, "{}: bbox {b:?} misses mask pixels", e.mask);
        assert!(by >= on);
    }
    // And the masks account for the ink: nothing dark on the sheet belongs to no element, but
    // for the drops on bare paper the truth lists as specks (their ragged edge reaches 1.2 of
    // their radius).
    let m = &t.paper.paper_to_scan;
    let px_per_mm = (m[0][0] * m[1][1] - m[0][1] * m[1][0]).abs().sqrt();
    for sp in &t.specks {
        let r = sp.diameter_mm / 2.0 * 1.25 * px_per_mm + 1.0;
        let (x0, y0) = (
            (sp.centre.x - r).max(0.0) as u32,
            (sp.centre.y - r).max(0.0) as u32,
        );
        for y in y0..((sp.centre.y + r) as u32).min(t.scan.height) {
            for x in x0..((sp.centre.x + r) as u32).min(t.scan.width) {
                if (f64::from(x) - sp.centre.x).hypot(f64::from(y) - sp.centre.y) <= r {
                    union[(y * t.scan.width + x) as usize] = true;
                }
            }
        }
    }
    let (mut dark, mut covered) = (0u64, 0u64);
    let mut uncovered = Vec::new();
    for y in 0..t.scan.height {
        for x in 0..t.scan.width {
            let p = Point {
                x: f64::from(x),
                y: f64::from(y),
            };
            if inside_by(&t.paper.corners_scan, p, 15.0)
                && f64::from(scan.get_pixel(x, y)[0]) < paper - 25.0
            {
                dark += 1;
                let c = union[(y * t.scan.width + x) as usize];
                covered += u64::from(c);
                if !c && uncovered.len() < 10 {
                    uncovered.push((x, y, scan.get_pixel(x, y)[0]));
                }
            }
        }
    }
    let frac = covered as f64 / dark.max(1) as f64;
    assert!(
        frac > 0.995,
        "{}: only {frac:.4} of the scan's ink is in some mask, e.g. {uncovered:?} (paper {paper})",
        dir.display()
    );
}

/// Whether `p` lies inside the convex quad `q` by at least `margin` pixels.
fn inside_by(q: &[Point; 4], p: Point, margin: f64) -> bool {
    let centre = Point {
        x: q.iter().map(|c| c.x).sum::<f64>() / 4.0,
        y: q.iter().map(|c| c.y).sum::<f64>() / 4.0,
    };
    (0..4).all(|k| {
        let (a, b) = (q[k], q[(k + 1) % 4]);
        let side = |r: Point| {
            ((b.x - a.x) * (r.y - a.y) - (b.y - a.y) * (r.x - a.x)) / (b.x - a.x).hypot(b.y - a.y)
        };
        side(p) * side(centre).signum() >= margin
    })
}

/// Distance (px, signed) from the line `a→b` to where the frame's grey crosses half-way from
/// the table to the paper, sampled at `u` along the line; `None` where no clean edge is seen
/// (a hand or its shadow over the edge).
fn edge_offset(
    frame: &image::GrayImage,
    a: Point,
    b: Point,
    u: f64,
    paper_inside: Point,
    lens: Option<sumie::scene::Lens>,
) -> Option<f64> {
    let size = (frame.width(), frame.height());
    let p = Point {
        x: a.x + (b.x - a.x) * u,
        y: a.y + (b.y - a.y) * u,
    };
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let l = dx.hypot(dy);
    let (mut nx, mut ny) = (-dy / l, dx / l);
    // Point the normal into the paper.
    if (paper_inside.x - p.x) * nx + (paper_inside.y - p.y) * ny < 0.0 {
        (nx, ny) = (-nx, -ny);
    }
    let sample = |s: f64| -> f64 {
        // Along the undistorted edge's normal, seen through the lens.
        let q = Point {
            x: p.x + nx * s,
            y: p.y + ny * s,
        };
        let q = lens.map_or(q, |l| l.distort(q, size));
        let (x, y) = (q.x, q.y);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let g = |xx: f64, yy: f64| f64::from(frame.get_pixel(xx as u32, yy as u32)[0]);
        (1.0 - fy) * ((1.0 - fx) * g(x0, y0) + fx * g(x0 + 1.0, y0))
            + fy * ((1.0 - fx) * g(x0, y0 + 1.0) + fx * g(x0 + 1.0, y0 + 1.0))
    };
    let outside = (3..7).map(|s| sample(-f64::from(s))).sum::<f64>() / 4.0;
    let inside = (3..7).map(|s| sample(f64::from(s))).sum::<f64>() / 4.0;
    if inside - outside < 40.0 {
        return None;
    }
    let mid = f64::midpoint(inside, outside);
    let steps: Vec<f64> = (-40..=40).map(|i| f64::from(i) * 0.1).collect();
    for w in steps.windows(2) {
        let (g0, g1) = (sample(w[0]), sample(w[1]));
        if g0 < mid && g1 >= mid {
            return Some(w[0] + (mid - g0) / (g1 - g0) * (w[1] - w[0]));
        }
    }
    None
}

fn check_corners_land_on_the_paper_edges(dir: &Path) {
    let t = read_truth(dir);
    // A drifting sheet has a segment a frame: look at a few spread over the video.
    let step = t.segments.len().div_ceil(6).max(1);
    for seg in t.segments.iter().step_by(step) {
        let corners = t.paper.corners_scan.map(|c| apply(&seg.scan_to_frame, c));
        for (c, f) in corners.iter().zip(&seg.corners_frame) {
            // OpenCV fits the homography from f32 points, so agreement is to ~1e-5 px.
            assert!(
                (c.x - f.x).abs() < 1e-3 && (c.y - f.y).abs() < 1e-3,
                "{c:?} vs {f:?}"
            );
        }
        let centre = Point {
            x: corners.iter().map(|p| p.x).sum::<f64>() / 4.0,
            y: corners.iter().map(|p| p.y).sum::<f64>() / 4.0,
        };
        let frame = decode_frame_gray(&dir.join(&t.video.file), seg.first_frame + 2);
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let mut offs: Vec<f64> = (1..20)
                .filter_map(|i| {
                    edge_offset(&frame, a, b, f64::from(i) / 20.0, centre, t.video.lens)
                })
                .collect();
            assert!(
                offs.len() >= 8,
                "{}: edge {k} of segment {} seen at only {} points",
                dir.display(),
                seg.first_frame,
                offs.len()
            );
            offs.sort_by(f64::total_cmp);
            let median = offs[offs.len() / 2];
            // The worst point but one: the hand or sleeve may lie over one point of an edge.
            let mut abs: Vec<f64> = offs.iter().map(|o| o.abs()).collect();
            abs.sort_by(f64::total_cmp);
            let worst = abs[abs.len() - 2];
            assert!(
                median.abs() <= 1.0 && worst <= 1.5,
                "{}: edge {k}: median {median:.2} px, worst {worst:.2} px: {offs:?}",
                dir.display()
            );
        }
    }
}

fn check_preset(name: &str) {
    let dir = capture(name, 1);
    check_masks_lie_on_the_scans_ink(&dir);
    check_corners_land_on_the_paper_edges(&dir);
    let t = read_truth(&dir);
    for w in t.elements.windows(2) {
        assert!(
            w[0].painted.last < w[1].painted.first,
            "elements overlap in time: {w:?}"
        );
        assert_eq!(w[0].keyframe_window.last + 1, w[1].painted.first);
    }
    for e in &t.elements {
        assert!(e.keyframe_window.first <= e.keyframe_window.last, "{e:?}");
        assert_eq!(e.keyframe_window.first, e.painted.last);
    }
    assert_eq!(t.segments.first().unwrap().first_frame, 0);
    assert_eq!(t.segments.last().unwrap().last_frame + 1, t.video.frames);
}

#[test]
fn orchid_truth_agrees_with_its_pictures() {
    check_preset("orchid");
    let t = read_truth(&capture("orchid", 1));
    assert!(
        t.elements.iter().filter(|e| e.strokes == 2).count() >= 2,
        "two two-stroke leaves"
    );
}

#[test]
fn bamboo_truth_agrees_with_its_pictures() {
    check_preset("bamboo");
    let t = read_truth(&capture("bamboo", 1));
    assert!(t.elements.iter().any(|e| e.pale));
    assert!(t.elements.iter().filter(|e| e.kind == "stalk").count() >= 3);
}

#[test]
fn flower_truth_agrees_with_its_pictures() {
    check_preset("flower");
}

#[test]
fn bump_truth_has_two_segments_that_agree_with_their_frames() {
    check_preset("bump");
    let t = read_truth(&capture("bump", 1));
    assert_eq!(t.segments.len(), 2);
    let moved = (t.segments[0].corners_frame[0].x - t.segments[1].corners_frame[0].x).abs()
        + (t.segments[0].corners_frame[0].y - t.segments[1].corners_frame[0].y).abs();
    assert!(moved > 5.0, "the bump moves the sheet by {moved} px");
}

#[test]
fn skewed_scan_truth_agrees_with_its_pictures() {
    check_preset("skewed-scan");
    let t = read_truth(&capture("skewed-scan", 1));
    assert!((t.paper.skew_deg.abs() - 3.5).abs() < 1e-9);
    assert_ne!((t.scan.width, t.scan.height), (1500, 2000));
}

#[test]
fn calligraphy_truth_agrees_with_its_pictures() {
    check_preset("calligraphy");
    let t = read_truth(&capture("calligraphy", 1));
    assert!(t.elements.iter().all(|e| e.strokes == 1));
}

#[test]
fn webcam_truth_agrees_with_its_pictures_through_its_lens() {
    check_preset("webcam");
    let t = read_truth(&capture("webcam", 1));
    assert_eq!((t.video.width, t.video.height), (1280, 720));
    assert!(
        t.video.lens.is_some_and(|l| l.k1 < -0.03),
        "{:?}",
        t.video.lens
    );
}

#[test]
fn drift_truth_follows_the_sheet_frame_by_frame() {
    check_preset("drift");
    let t = read_truth(&capture("drift", 1));
    assert!(t.segments.len() > 20, "{} segments", t.segments.len());
    let (a, b) = (&t.segments[0], t.segments.last().unwrap());
    let moved = a.corners_frame[0].dist(b.corners_frame[0]);
    assert!(moved > 0.5, "the sheet drifts {moved} px");
}

#[test]
fn splatter_truth_lists_its_drops_where_the_scan_and_the_last_frame_are_dark() {
    check_preset("splatter");
    let dir = capture("splatter", 1);
    let t = read_truth(&dir);
    assert!(t.specks.len() >= 2, "{:?}", t.specks);
    let scan = image::open(dir.join(&t.scan.file)).unwrap().to_luma8();
    let paper = paper_level(&scan, &t);
    let masks: Vec<image::GrayImage> = t
        .elements
        .iter()
        .map(|e| image::open(dir.join(&e.mask)).unwrap().to_luma8())
        .collect();
    let last = decode_frame_gray(&dir.join(&t.video.file), t.video.frames - 1);
    let before = |f: u64| decode_frame_gray(&dir.join(&t.video.file), f.saturating_sub(2));
    for s in &t.specks {
        let (x, y) = (s.centre.x as u32, s.centre.y as u32);
        let ink = f64::from(scan.get_pixel(x, y)[0]);
        assert!(
            ink < paper - 60.0,
            "a drop at {:?} is {ink} against paper {paper}",
            s.centre
        );
        assert!(
            masks.iter().all(|m| m.get_pixel(x, y)[0] == 0),
            "a drop on bare paper lies in an element's mask: {s:?}"
        );
        // In the video it is there at the end, and not two frames before it landed.
        let seg = t.segment_at(s.frame).unwrap();
        let v = apply(&seg.scan_to_frame, s.centre);
        let (vx, vy) = (v.x as u32, v.y as u32);
        let around = |img: &image::GrayImage| f64::from(img.get_pixel(vx, vy)[0]);
        assert!(
            around(&before(s.frame)) > around(&last) + 40.0,
            "drop at {:?}: frame {} reads {}, the last {}",
            s.centre,
            s.frame.saturating_sub(2),
            around(&before(s.frame)),
            around(&last)
        );
    }
}

#[test]
fn overlap_truth_gives_both_leaves_the_drawn_share_on_every_seed() {
    // The plan draws 50–90 % per leaf and reaches it to within the bisection's step.
    for seed in 1..=12 {
        let plan = sumie::synth::preset::plan("overlap", seed).unwrap();
        assert!(
            (1..=2).contains(&plan.overlaps.len()),
            "seed {seed}: {:?}",
            plan.overlaps
        );
        let plant = plan
            .elements
            .iter()
            .filter(|e| e.role == sumie::scene::Role::Plant)
            .count();
        for o in &plan.overlaps {
            assert!(o.earlier < o.later && o.later < plant, "seed {seed}: {o:?}");
            assert!((0.47..=0.93).contains(&o.share), "seed {seed}: {o:?}");
        }
    }
    // The truth masks, at the scan's resolution, hold the shared ink in both elements: the
    // later leaf's share on the earlier one's is the drawn one (measured within 0.03 of it).
    for seed in 1..=3 {
        let dir = capture("overlap", seed);
        if seed == 1 {
            check_preset("overlap");
        }
        let t = read_truth(&dir);
        let mask = |e: usize| {
            image::open(dir.join(&t.elements[e].mask))
                .unwrap()
                .to_luma8()
        };
        for o in &sumie::synth::preset::plan("overlap", seed)
            .unwrap()
            .overlaps
        {
            let (a, b) = (mask(o.earlier), mask(o.later));
            let later = b.pixels().filter(|p| p[0] != 0).count();
            let both = a
                .pixels()
                .zip(b.pixels())
                .filter(|(p, q)| p[0] != 0 && q[0] != 0)
                .count();
            let share = both as f64 / later.max(1) as f64;
            eprintln!("overlap-{seed}: {o:?}, truth share {share:.3}");
            assert!(
                share >= 0.47 && (share - o.share).abs() < 0.05,
                "overlap-{seed}: the later leaf {} holds {share:.3} of the earlier {}'s ink, \
                 drawn {:.3}",
                o.later,
                o.earlier,
                o.share
            );
        }
    }
}

#[test]
fn arm_truth_agrees_with_its_pictures_and_records_the_arm() {
    check_preset("arm");
    let t = read_truth(&capture("arm", 1));
    // Seed 1 is the five-stroke character; its truth is when the brush laid the ink, not
    // when the camera first saw it (the masks and windows above are checked the same way).
    assert_eq!(t.elements.len(), 5);
    assert!(t.elements.iter().all(|e| e.strokes == 1));
    let arm = t.arm.expect("truth.json records the resting arm");
    assert!((0.05..1.5).contains(&arm.stay_s), "{arm:?}");
    // The arm's stay after each stroke is rest, not painting: every element's frames end
    // before the next one's begin by at least it.
    let stay = (arm.stay_s * t.video.fps).floor() as u64;
    for w in t.elements.windows(2) {
        assert!(w[1].painted.first > w[0].painted.last + stay, "{w:?}");
    }
}

fn sumie() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sumie"))
}

#[test]
fn synth_list_names_every_preset() {
    let out = sumie().args(["synth", "--list"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for p in sumie::synth::preset::PRESETS.iter().map(|p| p.name) {
        assert!(
            text.lines().any(|l| l.starts_with(p)),
            "{p} missing from:\n{text}"
        );
    }
}

#[test]
fn an_unknown_preset_is_a_clear_error() {
    let dir: PathBuf = tempfile::tempdir().unwrap().path().join("x");
    let out = sumie()
        .args(["synth", "--preset", "tulip"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("unknown preset `tulip`") && err.contains("--list"),
        "{err}"
    );
}

/// `sumie synth --vfr`: the container carries each frame's own time, the decoder reads exactly
/// the truth's frames at exactly the truth's timestamps, and the capture runs through `--auto`
/// within the same bars as its constant-rate twin (the same painting, the same seed).
///
/// Measured (orchid seed 1, `sumie synth --preset orchid --seed 1 [--vfr] D; sumie --auto
/// D/capture.mp4 D/scan.png --out S; sumie score S D`), constant → variable rate: recall
/// 1.0 → 1.0, precision 0.909 → 0.909 (eleven elements for ten, both), mean IoU 0.908 → 0.910,
/// keyframe-in-window 1.0 → 1.0, registration 0.136 → 0.121 px (worst frame 0.218 → 0.223).
/// webcam seed 1 likewise: 1.0/1.0/0.930/1.0/0.133 px → 1.0/1.0/0.930/1.0/0.122 px.
#[test]
fn a_variable_frame_rate_capture_stamps_each_frame_and_scores_like_its_constant_twin() {
    use sumie::pipeline::video::Frames;
    let dir = tempfile::tempdir().unwrap();
    let knobs = sumie::synth::Knobs {
        vfr: true,
        ..sumie::synth::Knobs::default()
    };
    let truth =
        sumie::synth::synthesize_with("orchid", 1, None, &knobs, dir.path(), &mut |_, _, _| {})
            .unwrap();
    let cfr = read_truth(&capture("orchid", 1));
    let ms = truth
        .video
        .timestamps_ms
        .clone()
        .expect("timestamps in truth.json");
    assert_eq!(ms.len() as u64, truth.video.frames);
    assert_eq!(cfr.video.timestamps_ms, None);
    // The same painting in about the same time, at a rate that really varies.
    assert_eq!(truth.elements.len(), cfr.elements.len());
    let period = 1000.0 / truth.video.fps;
    let gaps: Vec<f64> = ms
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64 / period)
        .collect();
    let (lo, hi) = gaps
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &g| (a.min(g), b.max(g)));
    assert!(lo < 0.8 && hi > 2.0, "frame gaps {lo}–{hi} periods");
    let length = |t: &Truth| t.video.frames as f64 / t.video.fps;
    assert!(
        (*ms.last().unwrap() as f64 / 1000.0 - length(&cfr)).abs() < 1.0,
        "{} frames over {} ms vs {} s",
        ms.len(),
        ms.last().unwrap(),
        length(&cfr)
    );
    // Every frame the decoder reads is the truth's, at the truth's time to the millisecond.
    let video = dir.path().join(&truth.video.file);
    let mut frames = Frames::start(&video).unwrap();
    let mut n = 0usize;
    let mut wrong = Vec::new();
    while let Some(f) = frames.next_timed() {
        let want = ms[f.index as usize] as f64;
        if (f.ms - want).abs() >= 1e-6 {
            wrong.push((f.index, f.ms, want));
        }
        n += 1;
    }
    // Known limit of the reader, not of the file: OpenCV gives the last frames it drains from
    // the decoder's B-frame delay (two, `has_b_frames`) no timestamp of their own, and
    // `pipeline::video` places each a nominal period after the frame before (ffprobe reads
    // them exact).
    let tail = ms.len() as u64 - 2;
    assert!(
        wrong.iter().all(|w| w.0 >= tail),
        "{} frames: {:?}",
        wrong.len(),
        &wrong[..wrong.len().min(12)]
    );
    assert_eq!(frames.finish().unwrap(), truth.video.frames);
    assert_eq!(n, ms.len());
    // Through --auto, within the quality bars its twin meets.
    let out = dir.path().join("vfr.sumie");
    sumie::runtime::auto::process(
        &video,
        &dir.path().join(&truth.scan.file),
        &out,
        &sumie::pipeline::Params::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    let s = sumie::score::score(&out, dir.path());
    assert!(s.recall >= 0.9 && s.precision >= 0.9, "{s:?}");
    assert!(s.mean_iou >= 0.85 && s.keyframe_in_window >= 0.9, "{s:?}");
    assert!(s.registration_error_px.is_some_and(|e| e <= 0.3), "{s:?}");
}
