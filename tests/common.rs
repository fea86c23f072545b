//! Shared test fixtures: synthetic captures made once per run and reused by every test.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use opencv::prelude::*;
use sumie::synth::truth::Truth;

/// The folder of a synthetic capture for `preset`/`seed`, made on first use in this test run.
/// Different captures are made in parallel; the same one only once.
///
/// Each is made by `sumie synth` in a process of its own, as the README's commands make it.
/// Made in this process's threads, while another thread encoded another capture, OpenCV's
/// H.264 writer gave drift-2 a different video from the same frames (frame 0's input and
/// recorded images byte for byte equal, every encoded frame different, the table's grain by
/// up to 37 levels), and its registration error went from 0.135 to 1.6 px. That happened in 2
/// of 4 tries of three threads, and failed one whole test run. Three `sumie synth` processes
/// at once, one after another capture, gave the same file.
pub fn capture(preset: &str, seed: u64) -> PathBuf {
    type Slot = Arc<OnceLock<PathBuf>>;
    static SLOTS: OnceLock<Mutex<HashMap<(String, u64), Slot>>> = OnceLock::new();
    static ROOT: OnceLock<tempfile::TempDir> = OnceLock::new();
    let root = ROOT.get_or_init(|| tempfile::tempdir().expect("a temp dir"));
    let slot = {
        let mut slots = SLOTS
            .get_or_init(Default::default)
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        slots.entry((preset.to_owned(), seed)).or_default().clone()
    };
    slot.get_or_init(|| {
        let dir = root.path().join(format!("{preset}-{seed}"));
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_sumie"))
            .args(["synth", "--preset", preset, "--seed", &seed.to_string()])
            .arg(&dir)
            .output()
            .expect("sumie synth runs");
        assert!(
            out.status.success(),
            "sumie synth --preset {preset} --seed {seed}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir
    })
    .clone()
}

pub fn read_truth(dir: &Path) -> Truth {
    let text = std::fs::read_to_string(dir.join("truth.json")).expect("truth.json exists");
    serde_json::from_str(&text).expect("truth.json parses")
}

/// One frame of a video, decoded by OpenCV and converted to grey.
pub fn decode_frame_gray(video: &Path, frame: u64) -> image::GrayImage {
    let mut cap =
        opencv::videoio::VideoCapture::from_file(video, opencv::videoio::CAP_ANY).unwrap();
    let mut m = opencv::core::Mat::default();
    for _ in 0..=frame {
        assert!(
            cap.read(&mut m).unwrap(),
            "{} has no frame {frame}",
            video.display()
        );
    }
    let mut g = opencv::core::Mat::default();
    opencv::imgproc::cvt_color_def(&m, &mut g, opencv::imgproc::COLOR_BGR2GRAY).unwrap();
    image::GrayImage::from_raw(
        g.cols() as u32,
        g.rows() as u32,
        g.data_bytes().unwrap().to_vec(),
    )
    .unwrap()
}

/// Presets the pipeline is known to fall short on, and why: their runs are printed with the
/// others but not held to the floors, and `known_short_presets_are_still_short` fails once one
/// clears them, so it is moved back under the floors instead of staying excused.
pub const KNOWN_SHORT: &[(&str, &str)] = &[];

/// Whether `preset` is one of [`KNOWN_SHORT`].
#[must_use]
pub fn known_short(preset: &str) -> bool {
    KNOWN_SHORT.iter().any(|(p, _)| *p == preset)
}

/// Presets that clear the stage floors but fall short end to end (synth → H.264 → pipeline →
/// score), and why; tests/quality.rs excuses them as [`KNOWN_SHORT`] is excused, and fails
/// once they clear the floors.
pub const KNOWN_SHORT_END_TO_END: &[(&str, &str)] = &[];

/// Whether `preset` is excused end to end ([`KNOWN_SHORT`] or [`KNOWN_SHORT_END_TO_END`]).
#[must_use]
pub fn known_short_end_to_end(preset: &str) -> bool {
    known_short(preset) || KNOWN_SHORT_END_TO_END.iter().any(|(p, _)| *p == preset)
}
