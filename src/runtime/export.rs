//! `sumie export`, `sumie scene compose` and the export step of `--auto`: progress on stderr,
//! the library's errors given their context, and a one-line result. An export takes a second or
//! so, so progress shows only on a terminal; logs get the result line alone.

use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};

use super::Reporter;
use crate::cli::ExportArgs;
use crate::export::{ExportOptions, ExportReport};

pub fn export_command(a: &ExportArgs) -> Result<ExitCode> {
    export_session(
        &a.session,
        &ExportOptions {
            wind: a.wind,
            height_m: a.height,
        },
    )?;
    Ok(ExitCode::SUCCESS)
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
