//! Synthetic captures with exact ground truth: `sumie synth`. A preset's [`preset::Plan`] is
//! laid out in time ([`timeline`]), its strokes are rasterised once per resolution
//! ([`stroke`]), and the video ([`video`]) and scan ([`scan`]) are rendered from the same
//! rasters, so `truth.json` knows every pixel's element and every element's frames.

pub mod arm;
pub mod camera;
pub mod clock;
pub mod contact;
mod cv;
pub mod grid;
pub mod paper;
pub mod preset;
pub mod scan;
pub mod stroke;
pub mod timeline;
pub mod truth;
pub mod video;
pub mod wet;

use std::path::{Path, PathBuf};

use crate::scene::{Point, apply, invert, mul};
use preset::{PAPER_MM, Plan};
use stroke::StrokeRaster;
use timeline::Timeline;
use truth::{
    FrameRange, Margins, Truth, TruthElement, TruthPaper, TruthScan, TruthSegment, TruthSpeck,
    TruthVideo,
};

/// The video file a capture holds.
pub const VIDEO_FILE: &str = "capture.mp4";
/// How the scan is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ScanFormat {
    /// Lossless PNG, `scan.png`.
    #[default]
    Png,
    /// JPEG at quality 92, `scan.jpg`: a tenth of the size, for committed fixtures.
    Jpg,
}

impl ScanFormat {
    /// As a scan file a preset may also choose.
    #[must_use]
    pub fn file(self) -> preset::ScanFile {
        match self {
            Self::Png => preset::ScanFile::Png,
            Self::Jpg => preset::ScanFile::Jpeg(92),
        }
    }
}
/// The truth file a capture holds.
pub const TRUTH_FILE: &str = "truth.json";

/// Why a capture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("unknown preset `{0}` (run `sumie synth --list` to see them)")]
    UnknownPreset(String),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("OpenCV failed while rendering {what}: {source}")]
    Render {
        what: &'static str,
        source: opencv::Error,
    },
    #[error("OpenCV could not write {0}")]
    Write(PathBuf),
    #[error(
        "a variable frame rate (--vfr) needs ffmpeg to stamp each frame's time: {0} (install it: scripts/setup, or apt-get install ffmpeg)"
    )]
    Ffmpeg(String),
}

/// Long-running steps report `(step, done, total)` through this.
pub type Progress<'a> = &'a mut dyn FnMut(&'static str, u64, u64);

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SynthError + '_ {
    move |source| SynthError::Io {
        path: path.to_owned(),
        source,
    }
}

fn render(what: &'static str) -> impl FnOnce(opencv::Error) -> SynthError {
    move |source| SynthError::Render { what, source }
}

/// Where a variable-rate capture's video is written at the nominal rate before its frames are
/// stamped with their own times (removed after).
const CONSTANT_RATE_FILE: &str = "capture.constant-rate.mp4";

/// Copies the video at `from` to `to` with each frame's timestamp set by the `setts` filter
/// `setts` (no re-encoding: the frames are the constant-rate video's, bit for bit), then
/// removes `from`. Two copies: ffmpeg 5 hands a stream copy's filter the packets in the input's
/// time base only while the output keeps it, so the frames are stamped into a copy at the
/// input's time base, whose copy at 1/1000 s rounds each back to its whole millisecond.
fn stamp(from: &Path, setts: &str, to: &Path) -> Result<(), SynthError> {
    let stamped = from.with_extension("stamped.mp4");
    let copy = |input: &Path, filter: &[&str], output: &Path| {
        let out = std::process::Command::new("ffmpeg")
            .args(["-nostdin", "-y", "-v", "error", "-i"])
            .arg(input)
            .args(["-map", "0:v", "-c", "copy"])
            .args(filter)
            .args(["-f", "mp4"])
            .arg(output)
            .output()
            .map_err(|e| SynthError::Ffmpeg(format!("cannot run ffmpeg ({e})")))?;
        if out.status.success() {
            Ok(())
        } else {
            Err(SynthError::Ffmpeg(format!(
                "ffmpeg failed on {}: {}",
                input.display(),
                String::from_utf8_lossy(&out.stderr).trim()
            )))
        }
    };
    copy(from, &["-bsf:v", setts], &stamped)?;
    copy(&stamped, &["-video_track_timescale", "1000"], to)?;
    std::fs::remove_file(from).map_err(io(from))?;
    std::fs::remove_file(&stamped).map_err(io(&stamped))
}

/// The first frame whose time `f / fps` is at or after `t` seconds.
#[must_use]
pub fn frame_at_or_after(t: f64, fps: f64) -> u64 {
    let mut f = (t * fps).ceil().max(0.0) as u64;
    while f > 0 && (f - 1) as f64 / fps >= t {
        f -= 1;
    }
    while (f as f64 / fps) < t {
        f += 1;
    }
    f
}

/// Writes the capture for `preset` and `seed` into `out` and returns its truth.
pub fn synthesize(
    preset: &str,
    seed: u64,
    out: &Path,
    progress: Progress,
) -> Result<Truth, SynthError> {
    synthesize_as(preset, seed, None, None, out, progress)
}

/// What a capture can be told beyond its preset and seed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[allow(clippy::struct_excessive_bools)] // independent switches, as `sumie synth` takes them
pub struct Knobs {
    /// Stretch the capture to at least this many seconds by rests between elements.
    pub duration: Option<f64>,
    /// The camera's frame size, px (the preset's when `None`).
    pub size: Option<(usize, usize)>,
    /// The camera's frame rate, frames per second (the preset's when `None`).
    pub fps: Option<f64>,
    /// Sign and seal the painting after its last element ([`preset::sign`]); the `signed`
    /// preset always is.
    pub signed: bool,
    /// Spatter the painting with drops from the brush ([`preset::splatter`]); the `splatter`
    /// preset always is.
    pub drops: bool,
    /// Paint in wet ink that dries lighter and bleeds ([`wet::soak`]); the `wet` preset
    /// always does.
    pub wet: bool,
    /// Paint leaves largely over earlier ones ([`preset::overlap`]); the `overlap` preset
    /// always does.
    pub overlap: bool,
    /// Rest the painter's forearm and sleeve on the paper over each stroke's lower right
    /// ([`arm::rest`]); the `arm` preset always does.
    pub arm: bool,
    /// Paint 2–4 elements per dip of the brush, going straight on between them
    /// ([`preset::load`]).
    pub loaded: bool,
    /// Take the frames at a variable rate, each container timestamp its own
    /// ([`clock::FrameTimes::variable`]); needs ffmpeg.
    pub vfr: bool,
}

/// [`synthesize`] with the scan stored as `format` (`None`: as the preset chooses), and the capture stretched to at least
/// `duration` seconds by rests between elements.
pub fn synthesize_as(
    preset: &str,
    seed: u64,
    format: Option<ScanFormat>,
    duration: Option<f64>,
    out: &Path,
    progress: Progress,
) -> Result<Truth, SynthError> {
    let knobs = Knobs {
        duration,
        ..Knobs::default()
    };
    synthesize_with(preset, seed, format, &knobs, out, progress)
}

/// [`synthesize`] with the scan stored as `format` and the preset changed by `knobs`.
pub fn synthesize_with(
    preset: &str,
    seed: u64,
    format: Option<ScanFormat>,
    knobs: &Knobs,
    out: &Path,
    progress: Progress,
) -> Result<Truth, SynthError> {
    let (plan, timeline) = plan_with(preset, seed, format, knobs)?;
    std::fs::create_dir_all(out.join("truth")).map_err(io(out))?;

    let (vw, vh) = (
        (PAPER_MM.0 * video::VIDEO_PX_PER_MM).round() as usize,
        (PAPER_MM.1 * video::VIDEO_PX_PER_MM).round() as usize,
    );
    let (sw, sh) = scan::canvas_size(&plan);
    let (video_rasters, scan_rasters): (Vec<StrokeRaster>, Vec<StrokeRaster>) =
        std::thread::scope(|s| {
            let times = &timeline.stroke_times;
            let v = s.spawn(|| wet::rasterise(&plan, times, video::VIDEO_PX_PER_MM, vw, vh));
            let sc = wet::rasterise(&plan, times, plan.scan.px_per_mm, sw, sh);
            (v.join().expect("rasterising does not panic"), sc)
        });

    let scan_thread = std::thread::scope(|s| {
        let handle = s.spawn(|| {
            scan::render(
                &plan,
                &scan_rasters,
                &timeline.stroke_element,
                plan.elements.len(),
            )
        });
        // A variable rate is written at the nominal one first, then stamped.
        let video_path = out.join(if timeline.clock.is_variable() {
            CONSTANT_RATE_FILE
        } else {
            VIDEO_FILE
        });
        let mut report = |d, t| progress("video", d, t);
        let used = video::render(&plan, &timeline, &video_rasters, &video_path, &mut report);
        (used, handle.join().expect("scan rendering does not panic"))
    });
    let used = scan_thread.0.map_err(render("the video"))?;
    if let Some(setts) = timeline.clock.setts_expression() {
        stamp(&out.join(CONSTANT_RATE_FILE), &setts, &out.join(VIDEO_FILE))?;
    }
    let sr = scan_thread.1.map_err(render("the scan"))?;

    let scan_path = out.join(plan.scan.file.name());
    if !scan::write(&scan_path, &sr.image, &plan.scan).map_err(render("the scan"))? {
        return Err(SynthError::Write(scan_path));
    }
    for (e, m) in sr.masks.iter().enumerate() {
        let p = out.join(mask_name(e));
        let img = image::GrayImage::from_raw(plan.scan.width, plan.scan.height, m.pixels.clone())
            .expect("mask buffer matches the scan size");
        img.save(&p).map_err(|e| SynthError::Io {
            path: p.clone(),
            source: std::io::Error::other(e),
        })?;
        progress("masks", e as u64 + 1, sr.masks.len() as u64);
    }

    let truth =
        build_truth(&plan, &timeline, &video_rasters, &used, &sr).map_err(render("the truth"))?;
    let path = out.join(TRUTH_FILE);
    let json = serde_json::to_string_pretty(&truth).expect("truth serialises");
    std::fs::write(&path, json + "\n").map_err(io(&path))?;
    Ok(truth)
}

/// The plan of `preset` at `seed` as `knobs` change it, and its timeline.
pub fn plan_with(
    preset: &str,
    seed: u64,
    format: Option<ScanFormat>,
    knobs: &Knobs,
) -> Result<(Plan, Timeline), SynthError> {
    let mut plan =
        preset::plan(preset, seed).ok_or_else(|| SynthError::UnknownPreset(preset.to_owned()))?;
    if let Some(f) = format {
        plan.scan.file = f.file();
    }
    if let Some(size) = knobs.size {
        plan.resize_camera(size);
    }
    if let Some(fps) = knobs.fps {
        plan.fps = fps;
    }
    if knobs.overlap && plan.overlaps.is_empty() {
        preset::overlap(&mut plan);
    }
    if knobs.signed
        && !plan
            .elements
            .iter()
            .any(|e| e.role != crate::scene::Role::Plant)
    {
        preset::sign(&mut plan);
    }
    if knobs.drops && plan.drops.is_empty() {
        preset::splatter(&mut plan);
    }
    if knobs.wet && plan.wet.is_none() {
        wet::soak(&mut plan);
    }
    if knobs.arm && plan.arm.is_none() {
        arm::rest(&mut plan);
    }
    if knobs.loaded && plan.timing.dip_every == 1 {
        preset::load(&mut plan);
    }
    plan.camera.vfr |= knobs.vfr;
    let mut timeline = Timeline::new(&plan);
    if let Some(d) = knobs.duration.filter(|d| *d > timeline.duration) {
        let travel = plan.timing.travel * 2.0;
        plan.timing.rest_after_element =
            ((d - timeline.duration) / plan.elements.len().max(1) as f64 - travel).max(0.0);
        timeline = Timeline::new(&plan);
    }
    Ok((plan, timeline))
}

/// Frames worth looking at: the empty sheet, a few elements mid-stroke and complete, the end.
#[must_use]
pub fn contact_frames(truth: &Truth) -> Vec<u64> {
    let n = truth.elements.len();
    let mut frames = vec![0];
    let picks = n.min(5);
    for i in 0..picks {
        let e = &truth.elements[i * n.saturating_sub(1) / picks.saturating_sub(1).max(1)];
        frames.push(u64::midpoint(e.painted.first, e.painted.last));
        frames.push(u64::midpoint(
            e.keyframe_window.first,
            e.keyframe_window.last,
        ));
    }
    frames.push(truth.video.frames.saturating_sub(1));
    frames.sort_unstable();
    frames.dedup();
    frames
}

/// Writes a contact sheet of a capture folder written by [`synthesize`].
pub fn write_contact_sheet(dir: &Path, truth: &Truth, out: &Path) -> Result<(), SynthError> {
    contact::write(
        &dir.join(&truth.video.file),
        &dir.join(&truth.scan.file),
        &contact_frames(truth),
        4,
        out,
    )
    .map_err(render("the contact sheet"))
}

fn mask_name(e: usize) -> String {
    format!("truth/element_{e:03}.png")
}

/// Per element, the frames in which its ink was laid down and its keyframe window (complete,
/// and the next element not yet begun), from when the brush reached each of its pixels.
pub(crate) fn element_windows(
    plan: &Plan,
    timeline: &Timeline,
    rasters: &[StrokeRaster],
    frames: u64,
) -> Vec<(FrameRange, FrameRange)> {
    let clock = &timeline.clock;
    let mut ink_times = vec![(f64::MAX, f64::MIN); plan.elements.len()];
    for ((r, &(t0, t1)), &e) in rasters
        .iter()
        .zip(&timeline.stroke_times)
        .zip(&timeline.stroke_element)
        .filter(|(_, e)| **e < plan.elements.len())
    {
        for (_, _, _, a) in r.inked(0.01) {
            // Wet ink's bleed arrives after the stroke's end (a fraction past 1): spreading
            // is not painting.
            let t = t0 + f64::from(a.min(1.0)) * (t1 - t0);
            ink_times[e].0 = ink_times[e].0.min(t);
            ink_times[e].1 = ink_times[e].1.max(t);
        }
    }
    let first: Vec<u64> = ink_times.iter().map(|t| clock.at_or_after(t.0)).collect();
    (0..plan.elements.len())
        .map(|e| {
            let done = clock.at_or_after(ink_times[e].1);
            (
                FrameRange {
                    first: first[e],
                    last: done,
                },
                FrameRange {
                    first: done,
                    last: first.get(e + 1).map_or(frames.saturating_sub(1), |n| n - 1),
                },
            )
        })
        .collect()
}

fn build_truth(
    plan: &Plan,
    timeline: &Timeline,
    video_rasters: &[StrokeRaster],
    used_poses: &[usize],
    sr: &scan::ScanRender,
) -> opencv::Result<Truth> {
    let frames = used_poses.len() as u64;
    let windows = element_windows(plan, timeline, video_rasters, frames);
    let elements = plan
        .elements
        .iter()
        .enumerate()
        .map(|(e, el)| TruthElement {
            id: e as u32,
            kind: el.kind.to_owned(),
            order: e as u32,
            strokes: el.strokes.len() as u32,
            pale: el.pale,
            painted: windows[e].0,
            keyframe_window: windows[e].1,
            mask: mask_name(e),
            bbox_px: sr.masks[e].bbox,
            role: el.role,
        })
        .collect();

    let scan_to_paper = invert(&sr.paper_to_scan).expect("the scan mapping is a similarity");
    let mut segments: Vec<TruthSegment> = Vec::new();
    // A new segment wherever the pose or the sheet's drift changes.
    let mut current: Option<(usize, crate::scene::Mat3)> = None;
    for (f, &p) in used_poses.iter().enumerate() {
        let drift = camera::drift_at(plan, timeline, timeline.clock.time(f as u64));
        match segments.last_mut() {
            Some(s) if current == Some((p, drift)) => s.last_frame = f as u64,
            _ => {
                current = Some((p, drift));
                let corners = plan.poses[p].corners;
                let m2f = mul(&drift, &video::mm_to_frame(corners)?);
                segments.push(TruthSegment {
                    first_frame: f as u64,
                    last_frame: f as u64,
                    scan_to_frame: mul(&m2f, &scan_to_paper),
                    corners_frame: corners.map(|(x, y)| apply(&drift, Point { x, y })),
                });
            }
        }
    }
    let (sw, sh) = (f64::from(plan.scan.width), f64::from(plan.scan.height));
    let xs = sr.corners.map(|p| p.x);
    let ys = sr.corners.map(|p| p.y);
    let min = |v: [f64; 4]| v.iter().copied().fold(f64::MAX, f64::min);
    let max = |v: [f64; 4]| v.iter().copied().fold(f64::MIN, f64::max);
    Ok(Truth {
        format: Truth::FORMAT.to_owned(),
        version: Truth::VERSION,
        preset: plan.preset.to_owned(),
        seed: plan.seed,
        video: TruthVideo {
            file: VIDEO_FILE.to_owned(),
            width: plan.camera.width as u32,
            height: plan.camera.height as u32,
            fps: plan.fps,
            frames,
            lens: plan.camera.lens,
            timestamps_ms: timeline.clock.timestamps_ms().map(<[u64]>::to_vec),
        },
        scan: TruthScan {
            file: plan.scan.file.name().to_owned(),
            quarter_turns: plan.scan.turns % 4,
            width: plan.scan.width,
            height: plan.scan.height,
        },
        paper: TruthPaper {
            width_mm: PAPER_MM.0,
            height_mm: PAPER_MM.1,
            paper_to_scan: sr.paper_to_scan,
            corners_scan: sr.corners,
            margins: Margins {
                left: min(xs) + 0.5,
                top: min(ys) + 0.5,
                right: sw - 0.5 - max(xs),
                bottom: sh - 0.5 - max(ys),
            },
            skew_deg: plan.scan.skew_deg,
        },
        segments,
        anchor: apply(
            &sr.paper_to_scan,
            Point {
                x: plan.anchor.x,
                y: plan.anchor.y,
            },
        ),
        elements,
        specks: plan
            .drops
            .iter()
            .zip(&timeline.stroke_times[timeline.stroke_times.len() - plan.drops.len()..])
            .filter(|(d, _)| d.touches.is_none())
            .map(|(d, &(t, _))| {
                let c = d.stroke.bezier(0.5);
                TruthSpeck {
                    frame: timeline.clock.at_or_after(t),
                    centre: apply(&sr.paper_to_scan, Point { x: c.x, y: c.y }),
                    diameter_mm: d.stroke.width_mm,
                }
            })
            .collect(),
        wet: plan.wet,
        arm: plan.arm,
        dip_every: (plan.timing.dip_every > 1).then_some(plan.timing.dip_every),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_at_or_after_is_exact_at_frame_boundaries() {
        assert_eq!(frame_at_or_after(0.0, 30.0), 0);
        assert_eq!(frame_at_or_after(1.0, 30.0), 30);
        assert_eq!(frame_at_or_after(1.0001, 30.0), 31);
        assert_eq!(frame_at_or_after(29.0 / 30.0, 30.0), 29);
    }
}
