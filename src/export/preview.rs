//! `sumie export --preview`: the exported scene rendered headless by Blender (Eevee) without
//! its UI — the replay, then the wind — as `scene/preview.mp4`, and six of its frames side by
//! side as `scene/preview.png`, to see at a glance what the export will do. Blender renders the
//! frames and the video (`scene.py --preview`); the strip is assembled here.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use image::{Rgb, RgbImage, imageops};

use super::{Progress, SCRIPT};

/// The preview video and strip, in the scene folder.
pub const PREVIEW_MP4: &str = "preview.mp4";
pub const PREVIEW_PNG: &str = "preview.png";

/// The strip's height, pixels: six frames side by side stay a few hundred kilobytes.
const STRIP_HEIGHT: u32 = 240;
/// Between two frames of the strip.
const GAP: u32 = 6;

/// The Blender to run: `SUMIE_BLENDER`, or `blender` on the PATH.
#[must_use]
pub fn blender() -> String {
    std::env::var("SUMIE_BLENDER").unwrap_or_else(|_| "blender".into())
}

/// How to preview the scene just exported to `scene_dir` (an export replaces `scene/` whole,
/// so no earlier preview is left), for a status line.
#[must_use]
pub fn hint(scene_dir: &Path) -> String {
    format!(
        "preview: sumie export {} --preview renders {}",
        scene_dir.parent().unwrap_or(scene_dir).display(),
        scene_dir.join(PREVIEW_MP4).display()
    )
}

/// What a preview wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct PreviewReport {
    pub video: PathBuf,
    pub strip: PathBuf,
    /// Frames rendered, and their frame rate.
    pub frames: u32,
    pub fps: u32,
    /// The scene frames the strip shows, with what each is.
    pub strip_frames: Vec<(u32, String)>,
    /// How long Blender took, seconds.
    pub seconds: f64,
}

/// Why a preview could not be made. Each names what to do.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error(
        "{} is missing: export the session first (sumie export DIR)",
        path.display()
    )]
    NoScene { path: PathBuf },
    #[error(
        "cannot run Blender (`{program}`): {source}; install Blender 3.4 or newer (scripts/setup does), set SUMIE_BLENDER to its path, or export without --preview"
    )]
    NoBlender {
        program: String,
        source: std::io::Error,
    },
    #[error("Blender failed to render the preview of {}:\n{tail}", script.display())]
    Failed { script: PathBuf, tail: String },
    #[error("the preview render left no {}: {why}", path.display())]
    Missing { path: PathBuf, why: String },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Renders the preview of the exported scene in `scene_dir` (which holds `scene.py`).
pub fn render(scene_dir: &Path, progress: Progress) -> Result<PreviewReport, PreviewError> {
    let script = scene_dir.join(SCRIPT);
    if !script.is_file() {
        return Err(PreviewError::NoScene { path: script });
    }
    let tmp = scene_dir.join(format!(".preview-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let result = run(&script, &tmp, progress)
        .and_then(|(seconds, frames)| finish(scene_dir, &tmp, seconds, frames));
    let _ = std::fs::remove_dir_all(&tmp);
    result
}

/// Runs Blender on `script` with `--preview tmp`; returns how long it took and the frames it
/// reported.
fn run(script: &Path, tmp: &Path, progress: Progress) -> Result<(f64, u32), PreviewError> {
    let program = blender();
    let started = Instant::now();
    let mut child = Command::new(&program)
        .args([
            "--background",
            "--factory-startup",
            "--python-exit-code",
            "1",
            "--python",
        ])
        .arg(script)
        .arg("--")
        .arg("--preview")
        .arg(tmp)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|source| PreviewError::NoBlender {
            program: program.clone(),
            source,
        })?;
    let mut stderr = child.stderr.take().expect("piped");
    let errors = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let mut tail: Vec<String> = Vec::new();
    let mut frames = 0;
    for line in BufReader::new(child.stdout.take().expect("piped"))
        .lines()
        .map_while(Result::ok)
    {
        if let Some(rest) = line.strip_prefix("sumie preview: frame ")
            && let Some((done, total)) = rest.split_once('/')
            && let (Ok(d), Ok(t)) = (done.trim().parse::<u64>(), total.trim().parse::<u64>())
        {
            progress("preview", d, t);
            frames = t as u32;
        }
        tail.push(line);
        if tail.len() > 30 {
            tail.remove(0);
        }
    }
    let status = child.wait().map_err(|source| PreviewError::NoBlender {
        program: program.clone(),
        source,
    })?;
    let err = errors.join().unwrap_or_default();
    if !status.success() {
        tail.extend(
            err.lines()
                .rev()
                .take(15)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .map(String::from),
        );
        return Err(PreviewError::Failed {
            script: script.to_owned(),
            tail: tail.join("\n"),
        });
    }
    Ok((started.elapsed().as_secs_f64(), frames))
}

/// Moves the video into `scene_dir` and assembles the strip from the frames Blender chose.
fn finish(
    scene_dir: &Path,
    tmp: &Path,
    seconds: f64,
    frames: u32,
) -> Result<PreviewReport, PreviewError> {
    let info_path = tmp.join("preview.json");
    let missing = |path: &Path, why: String| PreviewError::Missing {
        path: path.to_owned(),
        why,
    };
    let info: serde_json::Value = std::fs::read_to_string(&info_path)
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
        .map_err(|why| missing(&info_path, why))?;
    let names: Vec<&str> = info["strip"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_str()).collect())
        .unwrap_or_default();
    let mut pictures = Vec::with_capacity(names.len());
    for n in &names {
        let path = tmp.join(n);
        let img = image::open(&path).map_err(|e| missing(&path, e.to_string()))?;
        pictures.push(img.to_rgb8());
    }
    if pictures.is_empty() {
        return Err(missing(&info_path, "it names no strip frames".into()));
    }
    let strip = strip(&pictures);
    let strip_path = scene_dir.join(PREVIEW_PNG);
    let partial = tmp.join(PREVIEW_PNG);
    let write = |path: &Path| {
        let path = path.to_owned();
        move |source| PreviewError::Write { path, source }
    };
    strip.save(&partial).map_err(|e| PreviewError::Write {
        path: partial.clone(),
        source: std::io::Error::other(e),
    })?;
    std::fs::rename(&partial, &strip_path).map_err(write(&strip_path))?;
    let video = scene_dir.join(PREVIEW_MP4);
    let made = tmp.join(PREVIEW_MP4);
    if !made.is_file() {
        return Err(missing(
            &made,
            "Blender wrote no video (is it built with FFmpeg?)".into(),
        ));
    }
    std::fs::rename(&made, &video).map_err(write(&video))?;
    let labels: Vec<String> = info["labels"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|v| v.as_str().unwrap_or("").to_owned())
                .collect()
        })
        .unwrap_or_default();
    let picked: Vec<u32> = info["strip_frames"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(serde_json::Value::as_u64)
                .map(|v| v as u32)
                .collect()
        })
        .unwrap_or_default();
    Ok(PreviewReport {
        video,
        strip: strip_path,
        frames: info["frames"].as_u64().map_or(frames, |f| f as u32),
        fps: info["fps"].as_u64().unwrap_or(24) as u32,
        strip_frames: picked.into_iter().zip(labels).collect(),
        seconds,
    })
}

/// The frames side by side at [`STRIP_HEIGHT`], [`GAP`] pixels of white between them.
#[must_use]
pub fn strip(frames: &[RgbImage]) -> RgbImage {
    let scaled: Vec<RgbImage> = frames
        .iter()
        .map(|f| {
            let w = (f64::from(f.width()) * f64::from(STRIP_HEIGHT) / f64::from(f.height().max(1)))
                .round()
                .max(1.0) as u32;
            imageops::resize(f, w, STRIP_HEIGHT, imageops::FilterType::Triangle)
        })
        .collect();
    let width = scaled.iter().map(RgbImage::width).sum::<u32>()
        + GAP * (scaled.len() as u32).saturating_sub(1);
    let mut out = RgbImage::from_pixel(width, STRIP_HEIGHT, Rgb([255, 255, 255]));
    let mut x = 0;
    for f in &scaled {
        imageops::replace(&mut out, f, i64::from(x), 0);
        x += f.width() + GAP;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_strip_lays_frames_side_by_side_at_one_height() {
        let a = RgbImage::from_pixel(300, 400, Rgb([10, 10, 10]));
        let b = RgbImage::from_pixel(300, 400, Rgb([200, 200, 200]));
        let s = strip(&[a, b]);
        assert_eq!(s.height(), STRIP_HEIGHT);
        assert_eq!(s.width(), 2 * 180 + GAP);
        assert_eq!(s.get_pixel(10, 10).0, [10, 10, 10]);
        assert_eq!(s.get_pixel(180 + 2, 10).0, [255, 255, 255]);
        assert_eq!(s.get_pixel(180 + GAP + 10, 10).0, [200, 200, 200]);
    }

    #[test]
    fn a_scene_folder_without_a_script_says_to_export_first() {
        let dir = tempfile::tempdir().unwrap();
        let e = render(dir.path(), &mut |_, _, _| {})
            .unwrap_err()
            .to_string();
        assert!(e.contains("scene.py") && e.contains("sumie export"), "{e}");
    }
}
