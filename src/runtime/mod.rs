//! The imperative shell: the only layer that touches the terminal, files and the pipeline, and
//! turns command-line requests into calls on the pure parts.

mod progress;

use std::process::ExitCode;

use anyhow::{Context, Result, bail};

use crate::cli::{Cli, Command, ScoreArgs, SynthArgs};
use crate::synth::preset::PRESETS;

pub use progress::Reporter;

/// Carries out a parsed command line.
pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Some(Command::Synth(a)) => synth(a),
        Some(Command::Score(a)) => Ok(score(&a)),
        None => main_job(&cli),
    }
}

fn synth(a: SynthArgs) -> Result<ExitCode> {
    if a.list {
        for p in PRESETS {
            println!("{:<12} {}", p.name, p.about);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (Some(preset), Some(out)) = (a.preset, a.out) else {
        bail!("sumie synth needs --preset NAME and OUTDIR (see sumie synth --help)");
    };
    let started = std::time::Instant::now();
    let mut reporter = Reporter::new("synth");
    let truth = crate::synth::synthesize_as(
        &preset,
        a.seed,
        a.scan_format,
        &out,
        &mut |step, done, total| {
            reporter.update(step, done, total);
        },
    )
    .with_context(|| format!("making the `{preset}` capture in {}", out.display()))?;
    reporter.finish();
    if let Some(sheet) = &a.contact_sheet {
        crate::synth::write_contact_sheet(&out, &truth, sheet)
            .with_context(|| format!("writing the contact sheet {}", sheet.display()))?;
    }
    eprintln!(
        "sumie synth: wrote {} ({} frames, {} elements, {} segment{}) in {:.1} s",
        out.display(),
        truth.video.frames,
        truth.elements.len(),
        truth.segments.len(),
        if truth.segments.len() == 1 { "" } else { "s" },
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

fn score(a: &ScoreArgs) -> ExitCode {
    let s = crate::score::score(&a.session, &a.truth);
    println!(
        "{}",
        serde_json::to_string_pretty(&s).expect("a score serialises")
    );
    if s.problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        for p in &s.problems {
            eprintln!("sumie score: {p}");
        }
        ExitCode::from(2)
    }
}

fn main_job(cli: &Cli) -> Result<ExitCode> {
    let (Some(video), Some(scan)) = (&cli.video, &cli.scan) else {
        bail!("give a VIDEO and a SCAN (or a subcommand); see sumie --help");
    };
    for p in [video, scan] {
        if !p.is_file() {
            bail!("{} does not exist or is not a file", p.display());
        }
    }
    bail!("the pipeline is not built yet (issue 3); `sumie synth` and `sumie score` work")
}
