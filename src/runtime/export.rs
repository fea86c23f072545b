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
    let started = std::time::Instant::now();
    let mut reporter = Reporter::new("export");
    let tty = std::io::stderr().is_terminal();
    let report = crate::export::export(dir, opts, &mut |step, done, total| {
        if tty {
            reporter.update(step, done, total);
        }
    })
    .with_context(|| format!("exporting {}", dir.display()))?;
    reporter.finish();
    eprintln!(
        "sumie export: {report}; {:.1} s",
        started.elapsed().as_secs_f64()
    );
    Ok(report)
}

pub fn compose_command(layout: &Path, out: &Path) -> Result<ExitCode> {
    let started = std::time::Instant::now();
    let mut reporter = Reporter::new("compose");
    let tty = std::io::stderr().is_terminal();
    let report = crate::export::compose(layout, out, &mut |step, done, total| {
        if tty {
            reporter.update(step, done, total);
        }
    })
    .with_context(|| format!("composing {}", layout.display()))?;
    reporter.finish();
    eprintln!(
        "sumie scene compose: {report}; {:.1} s",
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
