//! What sumie promises about data, each promise tried the way it breaks (issue 15): a session
//! folder naming files outside itself, pictures too large for the memory budget, a disk that
//! fills up mid-write (fault injection at every file, and a real tiny file system), and videos
//! as people have them (other containers, rotation, variable frame rates, audio only, 4K),
//! made here with ffmpeg. README.md's "Guarantees" lists which test proves which promise.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::pipeline::{auto, stderr, sumie};
use std::sync::OnceLock;

use opencv::prelude::{MatTraitConst, MatTraitConstManual};
use sumie::pipeline::video::{FrameReader, Frames};
use sumie::publish::fault;
use sumie::runtime::session;
use sumie::scene::{Decision, SessionFile};

/// The stderr of a command that must fail.
fn fails(o: &Output) -> String {
    let e = stderr(o);
    assert!(!o.status.success(), "it did not fail: {e}");
    e
}

/// A file of the orchid fixture.
fn fixture(name: &str) -> PathBuf {
    crate::pipeline::fixture("orchid").join(name)
}

/// `cp -a from to`.
pub fn copy_dir(from: &Path, to: &Path) {
    let ok = Command::new("cp")
        .arg("-a")
        .arg(from)
        .arg(to)
        .status()
        .unwrap();
    assert!(ok.success(), "copying {}", from.display());
}

/// The orchid fixture through `--auto` (in this process), once per run: a session folder to
/// copy and break.
pub fn orchid_session() -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    let root = DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        sumie::runtime::auto::process(
            &fixture("capture.mp4"),
            &fixture("scan.jpg"),
            &d.path().join("orchid.sumie"),
            &sumie::pipeline::Params::default(),
            &mut |_, _, _| {},
        )
        .expect("the fixture makes a session");
        d
    });
    root.path().join("orchid.sumie")
}

/// A fresh copy of the orchid session in `tmp`.
fn orchid_copy(tmp: &Path) -> PathBuf {
    let dir = tmp.join("orchid.sumie");
    copy_dir(&orchid_session(), &dir);
    dir
}

/// Every file under `dir` (relative) with the hash of its bytes: what "unchanged" compares.
fn tree(dir: &Path) -> BTreeMap<PathBuf, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                out.insert(
                    p.strip_prefix(dir).unwrap().to_owned(),
                    blake3::hash(&bytes).to_hex().to_string(),
                );
            }
        }
    }
    out
}

/// Names in `dir` that start with a dot: the temporary siblings a failed write must not leave.
fn hidden(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && !n.starts_with(".sumie-review.lock"))
        .collect()
}

fn edit_json(path: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(path, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

// ---------------------------------------------------------------------------------------------
// 2. A session folder is self-contained.

#[test]
fn export_refuses_an_element_image_outside_the_session_naming_the_file_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = orchid_copy(tmp.path());
    let scene_before = tree(&dir.join("scene"));
    let elements = dir.join("elements.json");
    let original = std::fs::read(&elements).unwrap();
    // The repro of issue 15: an `image` that climbs out of the folder.
    edit_json(&elements, |v| {
        v["elements"][0]["image"] = "../../../etc/hostname".into();
    });
    let e = fails(&sumie(&["export".as_ref(), dir.as_os_str()]));
    assert!(
        e.contains("orchid.sumie/elements.json: elements[0].image is \"../../../etc/hostname\"")
            && e.contains("through `..`"),
        "{e}"
    );
    // A crop that is a symlink to a picture elsewhere is refused the same way.
    std::fs::write(&elements, &original).unwrap();
    let crop = dir.join("elements/element_000.png");
    let elsewhere = tmp.path().join("private.png");
    std::fs::rename(&crop, &elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, &crop).unwrap();
    let e = fails(&sumie(&["export".as_ref(), dir.as_os_str()]));
    assert!(
        e.contains("elements.json: elements[0].image") && e.contains("through a symlink"),
        "{e}"
    );
    assert_eq!(
        tree(&dir.join("scene")),
        scene_before,
        "nothing was exported"
    );
    // The review reads proposal crops through session.json: the same rule.
    edit_json(&dir.join("session.json"), |v| {
        v["proposal"]["elements"][1]["image"] = "/etc/hostname".into();
    });
    let e = session::read(&dir).unwrap_err().to_string();
    assert!(
        e.contains("session.json: proposal.elements[1].image") && e.contains("absolute"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------------
// 3. Pixel budgets before decoding.

#[test]
fn a_scan_over_the_pixel_budget_is_refused_from_its_header_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let big = tmp.path().join("big.png");
    image::GrayImage::from_pixel(5_000, 4_100, image::Luma([240]))
        .save(&big)
        .unwrap();
    let out = tmp.path().join("o.sumie");
    let e = fails(&auto(&fixture("capture.mp4"), &big, &out));
    for needle in [
        "big.png",
        "5000×4100",
        "20.5 megapixels",
        "up to 12 megapixels",
        "600 MB",
    ] {
        assert!(e.contains(needle), "{needle:?} not in {e}");
    }
    assert!(
        !e.contains("frames"),
        "refused before the video was read: {e}"
    );
    assert!(!out.exists());
    let help = sumie(&["--help".as_ref()]);
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("12 megapixels") && help.contains("600 MB"),
        "--help states the budget:\n{help}"
    );
}

/// A BMP header claiming `w`×`h` 24-bit pixels, with none of them: 54 bytes that OpenCV would
/// try to decode into `3·w·h` bytes.
fn lying_bmp(path: &Path, w: u32, h: u32) {
    let mut b = b"BM".to_vec();
    b.extend_from_slice(&(54 + 3 * w * h).to_le_bytes());
    b.extend_from_slice(&[0; 4]);
    b.extend_from_slice(&54u32.to_le_bytes());
    b.extend_from_slice(&40u32.to_le_bytes());
    b.extend_from_slice(&w.to_le_bytes());
    b.extend_from_slice(&h.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&24u16.to_le_bytes());
    b.extend_from_slice(&[0; 24]);
    std::fs::write(path, b).unwrap();
}

#[test]
fn a_scan_sumie_cannot_size_from_its_header_is_never_decoded() {
    // The image crate here reads PNG, JPEG and TIFF headers; OpenCV would decode more (BMP,
    // WebP, PPM…) with no budget. 20000×20000 px would be 1.2 GB.
    let tmp = tempfile::tempdir().unwrap();
    let bmp = tmp.path().join("scan.bmp");
    lying_bmp(&bmp, 20_000, 20_000);
    let out = tmp.path().join("o.sumie");
    let e = fails(&auto(&fixture("capture.mp4"), &bmp, &out));
    assert!(
        e.contains("scan.bmp is not an image sumie can read (PNG, JPEG or TIFF)"),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn an_element_image_over_the_pixel_budget_is_refused_by_export() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = orchid_copy(tmp.path());
    image::GrayImage::new(5_000, 4_100)
        .save(dir.join("elements/element_003.png"))
        .unwrap();
    let e = fails(&sumie(&["export".as_ref(), dir.as_os_str()]));
    assert!(
        e.contains("element_003.png is 5000×4100") && e.contains("element images up to 12"),
        "{e}"
    );
}

/// Runs ffmpeg (`scripts/setup` installs it) with `args`, quietly, overwriting.
fn ffmpeg(args: &[&str]) {
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-y"])
        .args(args)
        .output()
        .expect("ffmpeg is missing: run scripts/setup");
    assert!(
        out.status.success(),
        "ffmpeg {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_video_header_beyond_the_budget_is_refused_before_decoding() {
    let tmp = tempfile::tempdir().unwrap();
    let huge = tmp.path().join("8k.mp4");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "color=c=white:s=7680x4320:d=0.04",
        "-c:v",
        "libx264",
        "-preset",
        "ultrafast",
        s(&huge),
    ]);
    let e = fails(&sumie(&["probe".as_ref(), huge.as_os_str()]));
    assert!(
        e.contains("8k.mp4") && e.contains("7680×4320") && e.contains("up to 4096×2304"),
        "{e}"
    );
    // An AVI whose header claims more frames than twelve hours hold.
    let avi = tmp.path().join("long.avi");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "color=c=white:s=64x48:d=0.2",
        "-c:v",
        "mjpeg",
        s(&avi),
    ]);
    let mut bytes = std::fs::read(&avi).unwrap();
    let at = bytes.windows(4).position(|w| w == b"avih").unwrap();
    // avih: 'avih', size, then µs per frame, bytes/s, padding, flags, total frames.
    bytes[at + 8 + 16..at + 8 + 20].copy_from_slice(&2_000_000_000u32.to_le_bytes());
    let strh = (0..bytes.len() - 12)
        .find(|&i| &bytes[i..i + 4] == b"strh" && &bytes[i + 8..i + 12] == b"vids")
        .unwrap();
    // strh: 'strh', size, 'vids', handler, flags, priority+language, initial frames, scale,
    // rate, start, length.
    bytes[strh + 8 + 32..strh + 8 + 36].copy_from_slice(&2_000_000_000u32.to_le_bytes());
    std::fs::write(&avi, &bytes).unwrap();
    let e = fails(&sumie(&["probe".as_ref(), avi.as_os_str()]));
    assert!(
        e.contains("long.avi") && e.contains("more than the 12 hours"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------------------------
// 4. A full disk loses nothing.

/// A folder for tests that write a lot: in memory where the machine has /dev/shm (each failed
/// write syncs; on a disk that makes thousands of them slow).
pub fn scratch() -> tempfile::TempDir {
    tempfile::tempdir_in("/dev/shm")
        .or_else(|_| tempfile::tempdir())
        .unwrap()
}

/// The byte counts to fail a write at: every one when `total` is small (or SUMIE_FAULT_EVERY is
/// set, as `scripts/disk-faults` does), else the start of every file, one byte in, its middle,
/// and the very end.
fn fault_points(total: u64, starts: &[u64]) -> Vec<u64> {
    if total <= 64 * 1024 || std::env::var_os("SUMIE_FAULT_EVERY").is_some() {
        return (0..total).collect();
    }
    let mut ends: Vec<u64> = starts.iter().skip(1).copied().collect();
    ends.push(total);
    let mut v: Vec<u64> = starts
        .iter()
        .zip(&ends)
        .flat_map(|(&a, &b)| [a, a + 1, a.midpoint(b), b - 1])
        .filter(|&n| n < total)
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

#[test]
fn saving_a_decision_on_a_full_disk_keeps_the_previous_session_json_at_every_byte() {
    let tmp = scratch();
    let dir = orchid_copy(tmp.path());
    let path = dir.join("session.json");
    let before = std::fs::read(&path).unwrap();
    let mut s = session::read(&dir).unwrap();
    s.decisions.push(Decision::Reject { element: 1 });
    let counted = fault::count();
    session::save(&dir, &s).unwrap();
    let total = counted.written();
    drop(counted);
    std::fs::write(&path, &before).unwrap();
    assert!(total > 10_000, "a whole session.json: {total}");
    for n in 0..total {
        let _fault = fault::fail_after(n);
        let e = session::save(&dir, &s).unwrap_err();
        assert!(e.is_full(), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains(&path.display().to_string()) && msg.contains("disk is full"),
            "{msg}"
        );
        assert!(
            std::fs::read(&path).unwrap() == before,
            "changed after {n} bytes"
        );
        assert!(hidden(&dir).is_empty(), "after {n}: {:?}", hidden(&dir));
    }
    // The review keeps the decision and tries again: once there is room, it is saved.
    session::save(&dir, &s).unwrap();
    assert_eq!(session::read(&dir).unwrap().decisions, s.decisions);
}

/// The orchid capture through the pipeline with its scan at half size (a smaller session
/// folder, so writing it many times stays quick), once per run.
fn small_proposal() -> &'static (sumie::pipeline::Proposal, PathBuf, tempfile::TempDir) {
    static P: OnceLock<(sumie::pipeline::Proposal, PathBuf, tempfile::TempDir)> = OnceLock::new();
    P.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        let scan = d.path().join("half.png");
        image::open(fixture("scan.jpg"))
            .unwrap()
            .resize(750, 1000, image::imageops::FilterType::Triangle)
            .save(&scan)
            .unwrap();
        let p = sumie::pipeline::run(
            &fixture("capture.mp4"),
            &scan,
            &sumie::pipeline::Params::default(),
            &mut |_, _, _| {},
        )
        .unwrap();
        (p, scan, d)
    })
}

fn write_small(out: &Path) -> anyhow::Result<Option<PathBuf>> {
    let (p, scan, _) = small_proposal();
    let video = fixture("capture.mp4");
    let src = session::Sources {
        video: &video,
        scan,
        method: sumie::pipeline::Method::Arrival,
        merge: true,
    };
    session::write(out, &src, p, vec![Decision::AcceptAll])
}

#[test]
fn writing_a_session_on_a_full_disk_leaves_the_old_one_whole_and_nothing_half_written() {
    let tmp = scratch();
    let out = tmp.path().join("o.sumie");
    write_small(&out).unwrap();
    let before = tree(&out);
    let counted = fault::count();
    let kept = write_small(&out).unwrap();
    let (total, starts) = (counted.written(), counted.file_starts());
    drop(counted);
    // Back to one session and no kept copy, as before the counting write.
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::rename(kept.unwrap(), &out).unwrap();
    let points = fault_points(total, &starts);
    assert!(
        starts.len() >= 10 && points.len() >= 40,
        "{} files",
        starts.len()
    );
    for &n in &points {
        let _fault = fault::fail_after(n);
        let e = format!("{:#}", write_small(&out).unwrap_err());
        assert!(
            e.contains("o.sumie") && e.contains("disk is full"),
            "{n}: {e}"
        );
        assert!(
            tree(&out) == before,
            "the old session changed after {n} bytes"
        );
        let names: Vec<String> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["o.sumie"], "after {n} bytes");
    }
}

#[test]
fn exporting_on_a_full_disk_leaves_the_old_scene_whole() {
    let tmp = scratch();
    let out = tmp.path().join("o.sumie");
    write_small(&out).unwrap();
    let opts = sumie::export::ExportOptions::default();
    sumie::export::export(&out, &opts, &mut |_, _, _| {}).unwrap();
    let before = tree(&out);
    let counted = fault::count();
    sumie::export::export(&out, &opts, &mut |_, _, _| {}).unwrap();
    let (total, starts) = (counted.written(), counted.file_starts());
    drop(counted);
    assert_eq!(tree(&out), before, "the same export twice");
    for n in fault_points(total, &starts) {
        let _fault = fault::fail_after(n);
        let e = sumie::export::export(&out, &opts, &mut |_, _, _| {})
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("o.sumie/scene/") && e.contains("no space left"),
            "{n}: {e}"
        );
        assert!(tree(&out) == before, "the session changed after {n} bytes");
        assert!(hidden(&out).is_empty(), "after {n}: {:?}", hidden(&out));
    }
}

#[test]
fn the_reviews_export_of_its_decisions_on_a_full_disk_leaves_elements_whole() {
    let tmp = scratch();
    let out = tmp.path().join("o.sumie");
    write_small(&out).unwrap();
    let mut s: SessionFile = session::read(&out).unwrap();
    s.decisions.push(Decision::Reject { element: 0 });
    let derived = sumie::review::derive::derive(&s, &s.decisions, None);
    let before = tree(&out);
    let counted = fault::count();
    sumie::runtime::decided::write(&out, &s, &derived, None).unwrap();
    let (total, starts) = (counted.written(), counted.file_starts());
    drop(counted);
    let after = tree(&out);
    assert_ne!(after, before, "the decision changed elements/");
    // Back to the state before, from a fresh copy.
    std::fs::remove_dir_all(&out).unwrap();
    write_small(&out).unwrap();
    let before = tree(&out);
    for n in fault_points(total, &starts) {
        let _fault = fault::fail_after(n);
        let e = format!(
            "{:#}",
            sumie::runtime::decided::write(&out, &s, &derived, None).unwrap_err()
        );
        // The export writes elements/, elements.json and the corrected registration.json
        // together: the message names whichever the disk refused.
        let named = ["o.sumie/elements", "o.sumie/registration.json"]
            .iter()
            .any(|f| e.contains(f));
        assert!(named && e.contains("disk is full"), "{n}: {e}");
        assert!(tree(&out) == before, "elements changed after {n} bytes");
        assert!(hidden(&out).is_empty(), "after {n}: {:?}", hidden(&out));
    }
}

/// Runs `script` as root of a user and mount namespace of its own (`unshare -rm`), where it may
/// mount a tmpfs; `None` when this machine allows no such thing.
fn in_own_mounts(script: &str) -> Option<Output> {
    let probe = Command::new("unshare")
        .args(["-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt 2>/dev/null || mount -t tmpfs -o size=64k tmpfs \"$TMPDIR\""])
        .output()
        .ok()?;
    if !probe.status.success() {
        return None;
    }
    Command::new("unshare")
        .args(["-rm", "sh", "-c", script])
        .output()
        .ok()
}

#[test]
fn on_a_real_full_file_system_export_and_auto_fail_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = orchid_copy(tmp.path());
    let mnt = tmp.path().join("mnt");
    std::fs::create_dir_all(&mnt).unwrap();
    let size_kb = tree(&dir)
        .keys()
        .map(|p| std::fs::metadata(dir.join(p)).unwrap().len())
        .sum::<u64>()
        / 1024
        + 2_048;
    let bin = env!("CARGO_BIN_EXE_sumie");
    // In a tmpfs a little larger than the session: the export's new scene cannot fit beside
    // the old one, and a new session cannot fit at all.
    let script = format!(
        "set -u; mount -t tmpfs -o size={size_kb}k tmpfs '{m}' || exit 90
         cp -a '{d}' '{m}/s.sumie' || exit 91
         head -c $(( $(df --output=avail -k '{m}' | tail -1) * 1024 - 600000 )) /dev/zero > '{m}/filler' 2>/dev/null
         (cd '{m}/s.sumie' && find scene -type f | sort | xargs sha256sum) > '{t}/before'
         '{bin}' export '{m}/s.sumie' 2> '{t}/export.err'; echo \"export=$?\"
         (cd '{m}/s.sumie' && find scene -type f | sort | xargs sha256sum) > '{t}/after'
         ls -A '{m}/s.sumie' > '{t}/inside'
         '{bin}' --auto '{v}' '{sc}' --out '{m}/new.sumie' 2> '{t}/auto.err'; echo \"auto=$?\"
         ls -A '{m}' > '{t}/root'",
        m = mnt.display(),
        d = dir.display(),
        t = tmp.path().display(),
        v = fixture("capture.mp4").display(),
        sc = fixture("scan.jpg").display(),
    );
    let Some(o) = in_own_mounts(&script) else {
        eprintln!(
            "skipped: this machine lets no test mount a tmpfs (unshare -rm failed); the fault-injection tests cover the same paths"
        );
        return;
    };
    let out = String::from_utf8_lossy(&o.stdout);
    let read = |n: &str| std::fs::read_to_string(tmp.path().join(n)).unwrap_or_default();
    assert!(out.contains("export=1"), "{out}\n{}", read("export.err"));
    let e = read("export.err");
    assert!(
        e.contains("s.sumie/scene") && e.contains("No space left on device"),
        "{e}"
    );
    assert!(!read("before").is_empty());
    assert_eq!(read("before"), read("after"), "the old scene is whole");
    let inside = read("inside");
    assert!(!inside.lines().any(|l| l.starts_with(".scene")), "{inside}");
    assert!(out.contains("auto=1"), "{out}\n{}", read("auto.err"));
    let e = read("auto.err");
    assert!(
        e.contains("new.sumie") && e.contains("No space left on device"),
        "{e}"
    );
    assert_eq!(
        read("root").split_whitespace().collect::<Vec<_>>(),
        ["filler", "s.sumie"]
    );
}

// ---------------------------------------------------------------------------------------------
// 5. Two curators on one session (the lock itself: `lock` unit tests; in a terminal:
// tests/tui.rs).

#[test]
fn a_review_told_it_is_read_only_refuses_every_edit_and_still_quits() {
    use sumie::review::{Action, Effect, update};
    let mut r = crate::review::review();
    let who =
        "a sumie review (pid 4242 on capture-1, since 2026-01-01T10:00:00Z) has this session open";
    assert!(update(&mut r, Action::ReadOnly(who.into())).is_empty());
    assert!(
        r.status.starts_with("READ-ONLY: a sumie review (pid 4242"),
        "{}",
        r.status
    );
    let before = r.session.decisions.clone();
    for edit in Action::BINDABLE.iter().filter(|a| a.edits()) {
        let fx = update(&mut r, edit.clone());
        assert!(
            !fx.contains(&Effect::Save) && !fx.contains(&Effect::Export),
            "{edit:?}: {fx:?}"
        );
        assert!(
            r.status.contains("read-only: a sumie review"),
            "{edit:?}: {}",
            r.status
        );
    }
    assert_eq!(r.session.decisions, before, "nothing was decided");
    // Browsing still works, and quitting saves nothing.
    update(&mut r, Action::NextFrame);
    assert_eq!(r.frame, 1);
    assert_eq!(update(&mut r, Action::Quit), [Effect::Quit]);
}

// ---------------------------------------------------------------------------------------------
// 8. Videos as people have them.

/// The orchid capture as `name` with ffmpeg `args` between input and output.
fn orchid_as(dir: &Path, name: &str, args: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let input = fixture("capture.mp4");
    let mut all = vec!["-i", s(&input)];
    all.extend_from_slice(args);
    all.push(out.to_str().unwrap());
    ffmpeg(&all);
    out
}

/// `--auto` on `video` with the orchid scan, scored against the fixture's truth.
fn auto_score(video: &Path, out: &Path) -> sumie::score::Score {
    sumie::runtime::auto::process(
        video,
        &fixture("scan.jpg"),
        out,
        &sumie::pipeline::Params::default(),
        &mut |_, _, _| {},
    )
    .unwrap_or_else(|e| panic!("{}: {e:#}", video.display()));
    sumie::score::score(out, &fixture(""))
}

/// Every frame of `video` as the pipeline reads it (grey, working size), flattened.
fn grey_frames(video: &Path) -> Vec<Vec<u8>> {
    let mut frames = Frames::start(video).unwrap();
    let mut out = Vec::new();
    while let Some((_, m)) = frames.next_frame() {
        out.push(m.data_bytes().unwrap().to_vec());
    }
    frames.finish().unwrap();
    out
}

#[test]
fn videos_in_mkv_webm_and_avi_are_read_like_mp4() {
    let tmp = tempfile::tempdir().unwrap();
    let mp4 = grey_frames(&fixture("capture.mp4"));
    assert_eq!(mp4.len(), 910);
    for (name, args, tolerance) in [
        // The same H.264 stream in another container: the very same frames.
        ("remux.mkv", &["-c", "copy"][..], 0.0),
        ("mjpeg.avi", &["-c:v", "mjpeg", "-q:v", "3"][..], 3.0),
        (
            "vp8.webm",
            &[
                "-c:v",
                "libvpx",
                "-crf",
                "10",
                "-b:v",
                "4M",
                "-deadline",
                "realtime",
                "-cpu-used",
                "16",
            ][..],
            3.0,
        ),
    ] {
        let video = orchid_as(tmp.path(), name, args);
        let frames = grey_frames(&video);
        assert_eq!(frames.len(), mp4.len(), "{name}");
        // Re-encoded frames differ by the codec's loss only (mean grey levels per pixel).
        let worst = frames
            .iter()
            .zip(&mp4)
            .map(|(a, b)| {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| f64::from(x.abs_diff(*y)))
                    .sum::<f64>()
                    / a.len() as f64
            })
            .fold(0.0, f64::max);
        assert!(
            worst <= tolerance,
            "{name}: a frame differs by {worst:.2} grey levels"
        );
        if name == "vp8.webm" {
            // And end to end: the fixture itself scores 1.0 and 1.0; VP8's loss costs one
            // element split in two (0.91 precision measured), the pipeline's, not the reader's.
            let score = auto_score(&video, &tmp.path().join("webm.sumie"));
            assert!(
                score.recall >= 0.9 && score.precision >= 0.85,
                "{name}: {score:?}"
            );
        }
    }
}

#[test]
fn a_phone_video_with_rotation_metadata_is_turned_upright() {
    let tmp = tempfile::tempdir().unwrap();
    // The sensor's frames on their side, and the tag that tells players to turn them.
    let sideways = orchid_as(
        tmp.path(),
        "sensor.mp4",
        &[
            "-vf",
            "transpose=2",
            "-c:v",
            "libx264",
            "-preset",
            "ultrafast",
            "-crf",
            "18",
        ],
    );
    let phone = tmp.path().join("phone.mp4");
    ffmpeg(&[
        "-i",
        s(&sideways),
        "-c",
        "copy",
        "-metadata:s:v:0",
        "rotate=90",
        s(&phone),
    ]);
    let info = sumie::pipeline::video::probe(&phone).unwrap();
    assert_eq!((info.width, info.height), (640, 480), "upright");
    let mut frames = Frames::start(&phone).unwrap();
    let f = frames.next_timed().unwrap();
    assert_eq!((f.grey.cols(), f.grey.rows()), (640, 480));
    drop(frames);
    let score = auto_score(&phone, &tmp.path().join("phone.sumie"));
    assert!(score.recall >= 0.9 && score.precision >= 0.9, "{score:?}");
    // Without the tag the sheet lies on its side: the scan is turned to match, and the
    // summary says so.
    let o = auto(
        &sideways,
        &fixture("scan.jpg"),
        &tmp.path().join("side.sumie"),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("the scan lay turned"), "{}", stderr(&o));
}

#[test]
fn a_variable_frame_rate_video_gives_each_frame_its_own_time() {
    let tmp = tempfile::tempdir().unwrap();
    // Every third frame shown twice as long: 910 frames over 40 s instead of 30.
    let vfr = orchid_as(
        tmp.path(),
        "vfr.mp4",
        &[
            "-vf",
            "setpts='(N+floor(N/3))/30/TB'",
            "-fps_mode",
            "vfr",
            "-c:v",
            "libx264",
            "-preset",
            "ultrafast",
            "-crf",
            "18",
        ],
    );
    let mut frames = Frames::start(&vfr).unwrap();
    let mut n = 0u64;
    while let Some(f) = frames.next_timed() {
        let want = (f.index + f.index / 3) as f64 * 1000.0 / 30.0;
        assert!(
            (f.ms - want).abs() < 1.0,
            "frame {}: {} ms, not {want}",
            f.index,
            f.ms
        );
        n += 1;
    }
    assert_eq!(frames.finish().unwrap(), 910);
    assert_eq!(n, 910);
    // Read as the stages read a fast video (every 3rd frame pictured): every frame still
    // comes, with the same time; only every 3rd has a picture.
    let mut thinned = Frames::start_every(&vfr, 3).unwrap();
    let mut pictured = 0;
    while let Some(f) = thinned.next_timed() {
        let want = (f.index + f.index / 3) as f64 * 1000.0 / 30.0;
        assert!((f.ms - want).abs() < 1.0, "frame {}: {} ms", f.index, f.ms);
        assert_eq!(f.thinned(), f.index % 3 != 0, "frame {}", f.index);
        if !f.thinned() {
            assert_eq!((f.grey.cols(), f.grey.rows()), (640, 480));
            pictured += 1;
        }
    }
    assert_eq!(thinned.finish().unwrap(), 910);
    assert_eq!(pictured, 304);
    let score = auto_score(&vfr, &tmp.path().join("vfr.sumie"));
    // Strokes are timed by the frames' own timestamps (`pipeline::clock`): 1.0 and 0.909 (one
    // element more than the truth's ten); timed by the average rate (22.5 fps here) it was 0.9 and 0.75, with
    // two strokes of one leaf kept apart. The same frames at a constant rate score 1.0 and 1.0.
    assert!(score.recall >= 0.95 && score.precision >= 0.9, "{score:?}");
}

#[test]
fn an_audio_only_file_is_named_as_such() {
    let tmp = tempfile::tempdir().unwrap();
    let audio = tmp.path().join("voice.mp4");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "sine=frequency=440:duration=1",
        "-c:a",
        "aac",
        s(&audio),
    ]);
    let o = auto(&audio, &fixture("scan.jpg"), &tmp.path().join("o.sumie"));
    let e = stderr(&o);
    assert!(!o.status.success());
    assert!(e.contains("voice.mp4") && e.contains("audio-only"), "{e}");
}

#[test]
fn a_4k_video_is_read_at_half_size_and_gives_the_hd_result() {
    let tmp = tempfile::tempdir().unwrap();
    // Every tenth frame keeps the test short; the same frames at 640×480 are the reference.
    let pick = "select='not(mod(n\\,10))',setpts=N/30/TB";
    let uhd = orchid_as(
        tmp.path(),
        "uhd.mp4",
        &[
            "-vf",
            &format!("{pick},scale=2880:2160"),
            "-c:v",
            "libx264",
            "-preset",
            "ultrafast",
            "-crf",
            "23",
        ],
    );
    let sd = orchid_as(
        tmp.path(),
        "sd.mp4",
        &[
            "-vf",
            pick,
            "-c:v",
            "libx264",
            "-preset",
            "ultrafast",
            "-crf",
            "18",
        ],
    );
    let info = sumie::pipeline::video::probe(&uhd).unwrap();
    assert_eq!(
        (
            info.source_width,
            info.source_height,
            info.shrink,
            info.width,
            info.height
        ),
        (2880, 2160, 2, 1440, 1080)
    );
    let mut reader = FrameReader::open(&uhd).unwrap();
    let big = reader.frame(60).unwrap();
    assert_eq!(
        big.dimensions(),
        (1440, 1080),
        "the review sees what the pipeline saw"
    );
    let mut small = FrameReader::open(&sd).unwrap();
    let reference = image::imageops::resize(
        &*small.frame(60).unwrap(),
        1440,
        1080,
        image::imageops::FilterType::Triangle,
    );
    let diff: f64 = big
        .pixels()
        .zip(reference.pixels())
        .map(|(a, b)| f64::from(a[1].abs_diff(b[1])))
        .sum::<f64>()
        / (1440.0 * 1080.0);
    assert!(
        diff < 6.0,
        "frame 60 differs by {diff:.1} grey levels on average"
    );
    let hd = |v: &Path, name: &str| {
        let out = tmp.path().join(name);
        sumie::runtime::auto::process(
            v,
            &fixture("scan.jpg"),
            &out,
            &sumie::pipeline::Params::default(),
            &mut |_, _, _| {},
        )
        .unwrap()
    };
    let (a, b) = (hd(&uhd, "uhd.sumie"), hd(&sd, "sd.sumie"));
    assert!(
        (a.agreement - b.agreement).abs() < 0.03 && a.residual_px < 0.5,
        "4K: {a}\nSD: {b}"
    );
    let s: SessionFile = session::read(&tmp.path().join("uhd.sumie")).unwrap();
    assert_eq!((s.inputs.video_width, s.inputs.video_height), (1440, 1080));
}
