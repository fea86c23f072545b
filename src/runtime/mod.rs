//! The imperative shell: the only layer that touches the terminal, files and the pipeline, and
//! turns command-line requests into calls on the pure parts.

mod export;
mod progress;
pub mod session;
mod sheet;

use std::process::ExitCode;

use anyhow::{Context, Result, bail};

use crate::cli::{Cli, Command, SceneCommand, ScoreArgs, SynthArgs};
use crate::synth::preset::PRESETS;

pub use progress::Reporter;

/// Carries out a parsed command line.
pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Some(Command::Synth(a)) => synth(a),
        Some(Command::Score(a)) => Ok(score(&a)),
        Some(Command::Probe { video }) => probe(&video),
        Some(Command::Export(a)) => export::export_command(&a),
        Some(Command::Scene(SceneCommand::Compose { layout, out })) => {
            export::compose_command(&layout, &out)
        }
        Some(Command::Sheet { session, out, cols }) => {
            sheet::write(&session, &out, cols)?;
            eprintln!("sumie sheet: wrote {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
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
        a.duration,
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

fn probe(video: &std::path::Path) -> Result<ExitCode> {
    let info = crate::pipeline::video::probe(video)?;
    let started = std::time::Instant::now();
    let mut frames = crate::pipeline::video::Frames::start(video)?;
    let mut reporter = Reporter::new("probe");
    while let Some((i, _)) = frames.next_frame() {
        reporter.update("decode", i + 1, info.frames.max(1));
    }
    let n = frames.finish()?;
    reporter.finish();
    let secs = started.elapsed().as_secs_f64();
    println!(
        "{}: {n} frames ({} in the header), {}×{} at {:.2} fps, {:.1} s of video; decoded in {secs:.2} s ({:.0} frames/s)",
        video.display(),
        info.frames,
        info.width,
        info.height,
        info.fps,
        n as f64 / info.fps.max(1e-9),
        n as f64 / secs.max(1e-9)
    );
    Ok(ExitCode::SUCCESS)
}

fn score(a: &ScoreArgs) -> ExitCode {
    let s = crate::score::score(&a.session, &a.truth);
    if let Some(o) = &a.overlay
        && let Err(e) = crate::score::overlay(&a.session, &a.truth, o)
    {
        eprintln!("sumie score: no overlay: {e}");
    }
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
    let out = cli.out.clone().unwrap_or_else(|| default_out(video));
    // Refuse a bad --out before spending minutes on the video.
    session::check_out(&out)?;
    let started = std::time::Instant::now();
    let params = crate::pipeline::Params {
        method: cli.method,
        ..crate::pipeline::Params::with_merge(!cli.no_merge)
    };
    let mut reporter = Reporter::new("pipeline");
    let proposal = crate::pipeline::run(video, scan, &params, &mut |step, done, total| {
        reporter.update(step, done, total);
    })?;
    reporter.finish();
    let decisions = if cli.auto {
        vec![crate::scene::Decision::AcceptAll]
    } else {
        Vec::new()
    };
    let sources = session::Sources {
        video,
        scan,
        method: cli.method,
        merge: !cli.no_merge,
    };
    session::write(&out, &sources, &proposal, decisions)
        .with_context(|| format!("writing the session {}", out.display()))?;
    let merged = proposal.elements.iter().filter(|e| e.strokes > 1).count();
    let kept = proposal
        .candidates
        .iter()
        .filter(|c| c.dropped_by.is_none())
        .count();
    eprintln!(
        "sumie: {} elements ({merged} merged from two or more strokes) from {} frames, {kept} keyframes of {} candidates; \
         registration over {} segment{} with a residual of {:.2} video px, {:.0}% of the scan's ink confirmed by the video; \
         {:.1} s; wrote {}",
        proposal.elements.len(),
        proposal.video.frames,
        proposal.candidates.len(),
        proposal.segments.len(),
        if proposal.segments.len() == 1 {
            ""
        } else {
            "s"
        },
        proposal.residual_px,
        proposal.agreement * 100.0,
        started.elapsed().as_secs_f64(),
        out.display()
    );
    if cli.auto {
        export::export_session(&out, &crate::export::ExportOptions::default())?;
    } else {
        eprintln!(
            "sumie: the review TUI is not built yet (issue 4); the session holds the proposals, undecided. Use --auto to accept them."
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `<video-stem>.sumie` next to the video.
fn default_out(video: &std::path::Path) -> std::path::PathBuf {
    let stem = video
        .file_stem()
        .map_or_else(|| "capture".into(), |s| s.to_string_lossy().into_owned());
    video.with_file_name(format!("{stem}.sumie"))
}
