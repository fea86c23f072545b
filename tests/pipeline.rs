//! The main job end to end through the real binary: a good capture makes a session folder in
//! the contract, and every kind of bad input gets a clear message naming the file, a non-zero
//! exit, and nothing left behind that looks complete.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use opencv::core::{Mat, Scalar, Size};
use opencv::prelude::*;
use opencv::videoio::VideoWriter;

use crate::common::capture;

pub(crate) fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

pub(crate) fn sumie(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sumie"))
        .args(args)
        .output()
        .expect("the binary runs")
}

pub(crate) fn auto(video: &Path, scan: &Path, out: &Path) -> Output {
    sumie(&[
        "--auto".as_ref(),
        video.as_os_str(),
        scan.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ])
}

/// `sumie --auto` on the bundled orchid with a parameters file.
fn auto_orchid_with_params(params: &Path, out: &Path) -> Output {
    sumie(&[
        "--auto".as_ref(),
        fixture("orchid/capture.mp4").as_os_str(),
        fixture("orchid/scan.jpg").as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--params".as_ref(),
        params.as_os_str(),
    ])
}

pub(crate) fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts the run failed with a message holding every `needle`, and left no folder behind.
fn fails_cleanly(o: &Output, out: &Path, needles: &[&str]) {
    let err = stderr(o);
    assert!(!o.status.success(), "expected failure, got success: {err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
    assert!(!out.exists(), "{} was left behind", out.display());
    let parent = out.parent().unwrap();
    let partial = std::fs::read_dir(parent)
        .unwrap()
        .flatten()
        .any(|e| e.file_name().to_string_lossy().contains(".partial-"));
    assert!(
        !partial,
        "a partial folder was left in {}",
        parent.display()
    );
}

/// Writes a short MJPG video of `frames` copies of a picture made by `paint`.
fn write_video(path: &Path, frames: usize, paint: impl Fn(&mut Mat)) {
    let fourcc = VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut w = VideoWriter::new(path, fourcc, 30.0, Size::new(640, 480), true).unwrap();
    assert!(w.is_opened().unwrap());
    for _ in 0..frames {
        let mut m =
            Mat::new_rows_cols_with_default(480, 640, opencv::core::CV_8UC3, Scalar::all(90.0))
                .unwrap();
        paint(&mut m);
        w.write(&m).unwrap();
    }
    w.release().unwrap();
}

#[test]
fn the_bundled_fixture_makes_a_session_folder_in_the_contract() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("orchid.sumie");
    let o = auto(
        &fixture("orchid/capture.mp4"),
        &fixture("orchid/scan.jpg"),
        &out,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("elements"),
        "a summary line: {}",
        stderr(&o)
    );
    for f in ["session.json", "registration.json", "elements.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let el: sumie::scene::ElementsFile =
        serde_json::from_str(&std::fs::read_to_string(out.join("elements.json")).unwrap()).unwrap();
    assert_eq!(el.format, "sumie-elements");
    assert_eq!(el.version, 1);
    assert_eq!((el.scan.width, el.scan.height), (1500, 2000));
    assert!(el.elements.len() >= 8, "{} elements", el.elements.len());
    for (k, e) in el.elements.iter().enumerate() {
        assert_eq!(e.order as usize, k);
        let img = image::open(out.join(&e.image)).unwrap();
        assert_eq!(
            (img.width(), img.height()),
            (e.bbox_px.width, e.bbox_px.height),
            "{}",
            e.image
        );
        assert!(img.color().has_alpha(), "{} has no alpha", e.image);
        let b = e.bbox_px.normalised(1500, 2000);
        assert!((b.x - e.bbox.x).abs() < 1e-12 && (b.width - e.bbox.width).abs() < 1e-12);
    }
    assert!((0.0..=1.0).contains(&el.anchor.x) && (0.0..=1.0).contains(&el.anchor.y));
    let reg: sumie::scene::RegistrationFile =
        serde_json::from_str(&std::fs::read_to_string(out.join("registration.json")).unwrap())
            .unwrap();
    assert_eq!(reg.segments.first().unwrap().first_frame, 0);
    // Every frame is registered, the frames the stages skip (every 2nd at 30 fps) and the
    // video's last among them, by exactly one segment.
    for w in reg.segments.windows(2) {
        assert_eq!(w[1].first_frame, w[0].last_frame + 1, "{:?}", reg.segments);
    }
    assert_eq!(
        reg.segments.last().unwrap().last_frame,
        909,
        "the fixture's 910 frames"
    );
    let s = sumie::score::score(&out, &fixture("orchid"));
    assert!(s.recall >= 0.9 && s.precision >= 0.9, "{s:?}");
    // A merged element keeps its strokes apart in proposal/, so the review can split it; the
    // strokes cover the element.
    let session = sumie::runtime::session::read(&out).unwrap();
    let els = &session.proposal.elements;
    let merged: Vec<_> = els
        .iter()
        .filter(|e| e.strokes > 1 && e.part_of.is_none())
        .collect();
    assert!(!merged.is_empty(), "the orchid has a two-stroke leaf");
    for m in merged {
        let parts: Vec<_> = els.iter().filter(|e| e.part_of == Some(m.id)).collect();
        assert_eq!(parts.len(), m.strokes as usize, "element {}", m.id);
        let sum: u64 = parts.iter().map(|p| p.area).sum();
        let off = sum.abs_diff(m.area) as f64 / m.area as f64;
        assert!(
            off < 0.02,
            "strokes cover {sum} px of element {}'s {} px",
            m.id,
            m.area
        );
        for p in parts {
            let img = image::open(out.join(&p.image)).unwrap();
            assert_eq!(
                (img.width(), img.height()),
                (p.bbox_px.width, p.bbox_px.height)
            );
        }
    }
    // timing/bare.png gives the arrival intervals: a cell with a bare frame has ink dated
    // after it, and the hand hid some of the orchid's ink for a while.
    let (w, h) = (session.inputs.scan_width, session.inputs.scan_height);
    let arrival = sumie::timing::ArrivalMap::read(&out.join("timing/arrival.png"), w, h).unwrap();
    let bare = sumie::timing::ArrivalMap::read(&out.join("timing/bare.png"), w, h).unwrap();
    let known: Vec<(u16, u16)> = bare
        .cells
        .iter()
        .zip(&arrival.cells)
        .filter(|(b, _)| **b != 0)
        .map(|(b, a)| (*b, *a))
        .collect();
    assert!(known.iter().all(|(b, a)| b < a), "bare before ink");
    let inked = arrival.cells.iter().filter(|a| **a != 0).count();
    let hidden = known.iter().filter(|(b, a)| a - b > 5).count();
    assert!(
        known.len() * 2 > inked && hidden > 0,
        "{} of {inked} ink cells have a bare frame, {hidden} hidden over 5 frames",
        known.len()
    );
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, mut assets) =
        sumie::runtime::tui::load(&out, &opts, sumie::review::Colours::True).unwrap();
    sumie::runtime::tui::poll_background(&mut r, &mut assets, true);
    assert!(
        r.ink.as_ref().is_some_and(|k| k.bare.is_some()),
        "the review reads the intervals: {}",
        r.status
    );
    // Running again over the same folder keeps the first session as .previous.
    let again = auto(
        &fixture("orchid/capture.mp4"),
        &fixture("orchid/scan.jpg"),
        &out,
    );
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        tmp.path()
            .join("orchid.sumie.previous/session.json")
            .is_file()
    );
}

#[test]
fn a_missing_video_or_scan_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o.sumie");
    let o = auto(
        &tmp.path().join("nope.mp4"),
        &fixture("orchid/scan.jpg"),
        &out,
    );
    fails_cleanly(&o, &out, &["nope.mp4", "does not exist"]);
    let o = auto(
        &fixture("orchid/capture.mp4"),
        &tmp.path().join("nope.png"),
        &out,
    );
    fails_cleanly(&o, &out, &["nope.png", "does not exist"]);
}

#[test]
fn a_file_that_is_not_a_video_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("notes.mp4");
    std::fs::write(&bad, "these are not frames").unwrap();
    let out = tmp.path().join("o.sumie");
    fails_cleanly(
        &auto(&bad, &fixture("orchid/scan.jpg"), &out),
        &out,
        &["notes.mp4", "cannot use the video"],
    );
}

#[test]
fn a_video_cut_in_half_is_called_truncated() {
    let tmp = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(fixture("orchid/capture.mp4")).unwrap();
    let cut = tmp.path().join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = tmp.path().join("o.sumie");
    fails_cleanly(
        &auto(&cut, &fixture("orchid/scan.jpg"), &out),
        &out,
        &["cut.mp4", "truncated"],
    );
}

#[test]
fn a_video_with_no_frames_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("empty.avi");
    write_video(&empty, 0, |_| {});
    let out = tmp.path().join("o.sumie");
    let o = auto(&empty, &fixture("orchid/scan.jpg"), &out);
    // OpenCV either refuses an empty container or opens it and delivers nothing.
    fails_cleanly(&o, &out, &["empty.avi"]);
    let err = stderr(&o);
    assert!(
        err.contains("no frames") || err.contains("cannot use the video"),
        "{err}"
    );
}

#[test]
fn a_video_without_a_sheet_of_paper_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let table = tmp.path().join("table.avi");
    write_video(&table, 20, |m| {
        // A textured table and nothing else.
        opencv::imgproc::circle(
            m,
            opencv::core::Point::new(300, 200),
            60,
            Scalar::new(60.0, 80.0, 110.0, 0.0),
            -1,
            opencv::imgproc::LINE_8,
            0,
        )
        .unwrap();
    });
    let out = tmp.path().join("o.sumie");
    fails_cleanly(
        &auto(&table, &fixture("orchid/scan.jpg"), &out),
        &out,
        &["table.avi", "no sheet of paper"],
    );
}

#[test]
fn the_scan_of_another_painting_is_refused_with_the_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o.sumie");
    let other = capture("calligraphy", 1).join("scan.png");
    let o = auto(&fixture("orchid/capture.mp4"), &other, &out);
    // The figure, the bar, and the best of the turned scan, so a user can tell "another
    // painting" from "turned on the scanner".
    fails_cleanly(
        &o,
        &out,
        &[
            "does not match",
            "scan.png",
            "%",
            "needs 50%",
            "turned",
            "at most",
        ],
    );
}

#[test]
fn a_marginal_match_runs_with_a_warning_in_the_summary_and_session_json() {
    // The bundled orchid's scan agrees with its video at about 95 %; a warning bar above
    // that makes it marginal without inventing a capture for it.
    let tmp = tempfile::tempdir().unwrap();
    let params = tmp.path().join("p.toml");
    std::fs::write(&params, "[check]\nwarn_agreement = 0.99\n").unwrap();
    let out = tmp.path().join("o.sumie");
    let o = auto_orchid_with_params(&params, &out);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: the scan matches the video only marginally"),
        "{err}"
    );
    let session: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("session.json")).unwrap()).unwrap();
    let warnings = session["proposal"]["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].as_str().unwrap().contains("marginally"));
    // With the default bar, the same capture has nothing to warn of.
    let plain = tmp.path().join("plain.sumie");
    let o = auto(
        &fixture("orchid/capture.mp4"),
        &fixture("orchid/scan.jpg"),
        &plain,
    );
    assert!(!stderr(&o).contains("marginally"), "{}", stderr(&o));
}

#[test]
fn a_tiny_or_huge_scan_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o.sumie");
    let tiny = tmp.path().join("tiny.png");
    image::GrayImage::from_pixel(120, 90, image::Luma([240]))
        .save(&tiny)
        .unwrap();
    fails_cleanly(
        &auto(&fixture("orchid/capture.mp4"), &tiny, &out),
        &out,
        &["tiny.png", "120×90"],
    );
    let huge = tmp.path().join("huge.png");
    image::GrayImage::from_pixel(31_000, 400, image::Luma([240]))
        .save(&huge)
        .unwrap();
    fails_cleanly(
        &auto(&fixture("orchid/capture.mp4"), &huge, &out),
        &out,
        &["huge.png", "31000×400"],
    );
    let text = tmp.path().join("scan.png");
    std::fs::write(&text, "not an image").unwrap();
    fails_cleanly(
        &auto(&fixture("orchid/capture.mp4"), &text, &out),
        &out,
        &["scan.png", "not an image"],
    );
}

#[test]
fn an_out_folder_that_is_not_a_session_is_left_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("photos");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("holiday.jpg"), "precious").unwrap();
    let o = auto(
        &fixture("orchid/capture.mp4"),
        &fixture("orchid/scan.jpg"),
        &out,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not a sumie session"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("holiday.jpg")).unwrap(),
        "precious"
    );
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1);
}

#[test]
fn running_again_over_a_reviewed_session_never_replaces_the_review() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("orchid.sumie");
    let (video, scan) = (fixture("orchid/capture.mp4"), fixture("orchid/scan.jpg"));
    assert!(auto(&video, &scan, &out).status.success());
    // A curator rejects an element.
    let mut s = sumie::runtime::session::read(&out).unwrap();
    s.decisions
        .push(sumie::scene::Decision::Reject { element: 1 });
    sumie::runtime::session::save(&out, &s).unwrap();
    for _ in 0..2 {
        let o = auto(&video, &scan, &out);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let kept = tmp.path().join("orchid.sumie.reviewed-1");
    let review = sumie::runtime::session::read(&kept).expect("the review is kept");
    assert_eq!(
        review.decisions.last(),
        Some(&sumie::scene::Decision::Reject { element: 1 })
    );
    assert!(
        !tmp.path().join("orchid.sumie.reviewed-2").exists(),
        "unreviewed runs go to .previous"
    );
    assert!(
        tmp.path()
            .join("orchid.sumie.previous/session.json")
            .is_file()
    );
}

#[test]
fn a_params_file_changes_the_result_and_session_json_records_it() {
    let tmp = tempfile::tempdir().unwrap();
    let params = tmp.path().join("mine.toml");
    // Merging off: the orchid's two-stroke leaf comes out as its two strokes.
    std::fs::write(&params, "[arrival]\nmerge = false\n").unwrap();
    let (plain, changed) = (
        tmp.path().join("plain.sumie"),
        tmp.path().join("changed.sumie"),
    );
    let (video, scan) = (fixture("orchid/capture.mp4"), fixture("orchid/scan.jpg"));
    assert!(auto(&video, &scan, &plain).status.success());
    let o = sumie(&[
        "--auto".as_ref(),
        video.as_os_str(),
        scan.as_os_str(),
        "--out".as_ref(),
        changed.as_os_str(),
        "--params".as_ref(),
        params.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("parameters changed from the defaults: arrival.merge = false"),
        "the summary names the change: {}",
        stderr(&o)
    );
    let count = |dir: &Path| {
        let s = sumie::runtime::session::read(dir).unwrap();
        let n = s
            .proposal
            .elements
            .iter()
            .filter(|e| e.part_of.is_none())
            .count();
        (n, s.proposal.params.unwrap())
    };
    let ((a, pa), (b, pb)) = (count(&plain), count(&changed));
    assert!(b > a, "{b} elements without merging, {a} with");
    assert_eq!(pa["arrival"]["merge"], true);
    assert_eq!(pb["arrival"]["merge"], false);
}

#[test]
fn a_params_file_with_a_typo_is_refused_by_file_and_line_before_the_video_is_read() {
    let tmp = tempfile::tempdir().unwrap();
    let params = tmp.path().join("typo.toml");
    std::fs::write(&params, "[arrival]\n\ndark_fractoin = 0.1\n").unwrap();
    let out = tmp.path().join("out.sumie");
    let o = auto_orchid_with_params(&params, &out);
    fails_cleanly(&o, &out, &["typo.toml: line 3", "dark_fractoin"]);
}
