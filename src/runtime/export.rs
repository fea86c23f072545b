//! `sumie export`, `sumie scene compose` and the export step of `--auto`: progress on stderr,
//! the library's errors given their context, and a one-line result. An export takes a second or
//! so, so progress shows only on a terminal; logs get the result line alone. `--preview` then
//! runs Blender headless, which takes longer and always reports where it is.

use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};

use super::Reporter;
use crate::cli::ExportArgs;
use crate::export::{ExportOptions, ExportReport};

pub fn export_command(a: &ExportArgs) -> Result<ExitCode> {
    let report = export_session(
        &a.session,
        &ExportOptions {
            wind: a.wind,
            height_m: a.height,
            replay: a.replay,
            droop: a.droop,
            floor: !a.no_floor,
            inscriptions: a.inscriptions,
        },
    )?;
    if a.preview {
        preview(&report.dir)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Renders the preview of the scene exported to `scene_dir` and says where it is.
pub fn preview(scene_dir: &Path) -> Result<crate::export::preview::PreviewReport> {
    let mut reporter = Reporter::new("export --preview");
    let report = crate::export::preview::render(scene_dir, &mut |step, done, total| {
        reporter.update(step, done, total);
    })
    .with_context(|| format!("previewing {}", scene_dir.display()))?;
    reporter.finish();
    eprintln!(
        "sumie export --preview: {} frames ({:.1} s at {} fps) rendered by Blender in {:.1} s: {}, {}",
        report.frames,
        f64::from(report.frames) / f64::from(report.fps.max(1)),
        report.fps,
        report.seconds,
        report.video.display(),
        report.strip.display(),
    );
    Ok(report)
}

/// Exports the session `dir` and says what was written.
pub fn export_session(dir: &Path, opts: &ExportOptions) -> Result<ExportReport> {
    reported("export", |progress| {
        crate::export::export(dir, opts, progress)
            .with_context(|| format!("exporting {}", dir.display()))
    })
}

pub fn compose_command(layout: &Path, out: &Path) -> Result<ExitCode> {
    reported("scene compose", |progress| {
        crate::export::compose(layout, out, progress)
            .with_context(|| format!("composing {}", layout.display()))
    })?;
    Ok(ExitCode::SUCCESS)
}

/// Runs `job` with a progress bar (on a terminal only) and prints its one-line result.
fn reported(
    name: &'static str,
    job: impl FnOnce(crate::export::Progress) -> Result<ExportReport>,
) -> Result<ExportReport> {
    let started = std::time::Instant::now();
    let mut reporter = Reporter::new(name);
    let tty = std::io::stderr().is_terminal();
    let report = job(&mut |step, done, total| {
        if tty {
            reporter.update(step, done, total);
        }
    })?;
    reporter.finish();
    eprintln!(
        "sumie {name}: {report}; {:.1} s",
        started.elapsed().as_secs_f64()
    );
    Ok(report)
}
