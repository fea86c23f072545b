//! The imperative shell: the only layer that touches the terminal, files and the pipeline, and
//! turns command-line requests into calls on the pure parts.

/// `println!` for command output: a reader that went away (`sumie keys | head`) ends the
/// program quietly, as a closed pipe should, instead of a panic.
macro_rules! outln {
    ($($t:tt)*) => {
        $crate::runtime::out(format_args!($($t)*))
    };
}

pub mod auto;
pub mod catalog;
pub mod decided;
mod export;
mod frames;
mod inputs;
pub mod lock;
mod progress;
pub mod review_bench;
pub mod session;
mod sheet;
mod stages;
pub mod tui;
pub mod watch;

use std::io::Write as _;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};

use crate::cli::{Cli, Command, SceneCommand, ScoreArgs, SynthArgs, WatchArgs};
use crate::synth::preset::PRESETS;

pub use progress::Reporter;

/// Writes one line of command output to stdout (see `outln!`).
pub fn out(args: std::fmt::Arguments) {
    let mut o = std::io::stdout().lock();
    if let Err(e) = o.write_fmt(args).and_then(|()| o.write_all(b"\n")) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("sumie: cannot write to stdout: {e}");
        std::process::exit(1);
    }
}

/// Carries out a parsed command line.
pub fn run(cli: Cli) -> Result<ExitCode> {
    crate::pipeline::video::quiet_logs();
    match cli.command {
        Some(Command::Synth(a)) => synth(a),
        Some(Command::Score(a)) => Ok(score(&a)),
        Some(Command::Probe { video }) => probe(&video),
        Some(Command::Stages(a)) => stages::command(&a, &pipeline_params(&a.pipeline)?),
        Some(Command::Params) => {
            outln!("{}", stages::default_params_toml());
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Watch(a)) => watch_command(&a),
        Some(Command::Export(a)) => {
            inputs::check_elements(&a.session, "export")?;
            export::export_command(&a)
        }
        Some(Command::Scene(SceneCommand::Compose { layout, out })) => {
            export::compose_command(&layout, &out)
        }
        Some(Command::Sheet { session, out, cols }) => {
            inputs::check_elements(&session, "sheet")?;
            sheet::write(&session, &out, cols)?;
            eprintln!("sumie sheet: wrote {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Keys { keymap }) => {
            tui::print_keys(keymap.as_deref())?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::ReviewBench {
            session,
            png,
            keys,
            size,
            color,
        }) => {
            if let Some(png) = png {
                review_bench::picture(&session, &keys, &png, &size, color)?;
                return Ok(ExitCode::SUCCESS);
            }
            review_bench::run(&session)?;
            Ok(ExitCode::SUCCESS)
        }
        None => main_job(&cli),
    }
}

fn synth(a: SynthArgs) -> Result<ExitCode> {
    if a.list {
        for p in PRESETS {
            outln!("{:<12} {}", p.name, p.about);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (Some(preset), Some(out)) = (a.preset, a.out.or(a.out_dir)) else {
        bail!("sumie synth needs --preset NAME and OUTDIR (see sumie synth --help)");
    };
    let started = std::time::Instant::now();
    let mut reporter = Reporter::new("synth");
    let knobs = crate::synth::Knobs {
        duration: a.duration,
        size: a.size,
        fps: a.fps,
        signed: a.signed,
        drops: a.drops,
        wet: a.wet,
        overlap: a.overlap,
        arm: a.arm,
        loaded: a.loaded,
        vfr: a.vfr,
    };
    let truth = crate::synth::synthesize_with(
        &preset,
        a.seed,
        a.scan_format,
        &knobs,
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
    // The spread of the gaps between frames tells a variable frame rate.
    let (mut last, mut gaps) = (None::<f64>, (f64::INFINITY, 0.0_f64));
    while let Some(f) = frames.next_timed() {
        reporter.update("decode", f.index + 1, info.frames.max(1));
        if let Some(l) = last {
            gaps = (gaps.0.min(f.ms - l), gaps.1.max(f.ms - l));
        }
        last = Some(f.ms);
    }
    let n = frames.finish()?;
    reporter.finish();
    let secs = started.elapsed().as_secs_f64();
    let size = if info.shrink > 1 {
        format!(
            "{}×{} (read at {}×{})",
            info.source_width, info.source_height, info.width, info.height
        )
    } else {
        format!("{}×{}", info.width, info.height)
    };
    let rate = if gaps.1 > gaps.0 * 1.5 {
        format!(
            "a variable frame rate ({:.2} fps on average; frames {:.0} to {:.0} ms apart)",
            info.fps, gaps.0, gaps.1
        )
    } else {
        format!("{:.2} fps", info.fps)
    };
    outln!(
        "{}: {n} frames ({} in the header), {size} at {rate}, {:.1} s of video; decoded in {secs:.2} s ({:.0} frames/s)",
        video.display(),
        info.frames,
        last.map_or(0.0, |ms| ms / 1000.0),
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
    outln!(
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

fn watch_command(a: &WatchArgs) -> Result<ExitCode> {
    if let Some(root) = &a.status {
        let status = watch::status(root)?;
        outln!("{}", status.trim_end());
        return Ok(ExitCode::SUCCESS);
    }
    let Some(inbox) = &a.inbox else {
        bail!("sumie watch needs an INBOX folder (see sumie watch --help)");
    };
    let opts = watch::Options {
        inbox: inbox.clone(),
        root: a.out.clone().unwrap_or_else(|| inbox.clone()),
        settle: std::time::Duration::from_secs_f64(a.settle),
        jobs: usize::from(a.jobs),
        poll: a.poll.map(std::time::Duration::from_secs_f64),
        params: pipeline_params(&a.pipeline)?,
    };
    let stop = watch::Stop::new();
    let mut signals = signal_hook::iterator::Signals::new([
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGTERM,
    ])
    .context("listening for SIGINT and SIGTERM")?;
    let on_signal = stop.clone();
    std::thread::spawn(move || {
        for _ in signals.forever() {
            if on_signal.signal() == crate::watch::StopLevel::Exiting {
                eprintln!("sumie watch: stopping at once (second signal)");
                std::process::exit(130);
            }
        }
    });
    // Lines go to stderr from a thread of their own: a closed stderr (a detached terminal) or
    // one that stops reading (a paused pager) must not stop the watcher, whose ledger keeps
    // the log anyway. Lines that find the queue full are dropped.
    let (tx, rx) = std::sync::mpsc::sync_channel::<String>(1_000);
    let printer = std::thread::spawn(move || {
        for line in rx {
            let _ = writeln!(std::io::stderr().lock(), "{line}");
        }
    });
    let result = watch::watch(&opts, &stop, &mut |line| {
        let _ = tx.try_send(line.to_owned());
    });
    drop(tx);
    let _ = printer.join();
    result?;
    Ok(ExitCode::SUCCESS)
}

fn main_job(cli: &Cli) -> Result<ExitCode> {
    let options = tui::Options {
        keymap: cli.keymap.clone(),
        no_images: cli.no_images,
        colours: cli.color,
    };
    if let (Some(dir), None) = (&cli.video, &cli.scan)
        && dir.is_dir()
    {
        if cli.auto {
            bail!(
                "--auto runs the pipeline on a VIDEO and a SCAN; {} is a session folder (open it without --auto)",
                dir.display()
            );
        }
        if session::is_session(dir) {
            tui::run(dir, &options)?;
        } else {
            tui::run_list(dir, &options)?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (Some(video), Some(scan)) = (&cli.video, &cli.scan) else {
        if let Some(path) = &cli.video {
            return Err(inputs::lone_path(path));
        }
        bail!(
            "give a VIDEO and a SCAN, or a session folder to reopen (or a subcommand); see sumie --help"
        );
    };
    inputs::check_pair(video, scan)?;
    if !cli.auto {
        // Fail on a bad keymap or config before minutes of pipeline, not after.
        tui::load_keymap(options.keymap.as_deref())?;
        tui::choose_colours(options.colours)?;
    }
    let out = cli.out.clone().unwrap_or_else(|| default_out(video));
    // Refuse a bad --out before spending minutes on the video.
    session::check_out(&out)?;
    let params = pipeline_params(&cli.pipeline)?;
    auto::check_inputs(video, scan)?;
    let mut reporter = Reporter::new("pipeline");
    let mut progress = |step, done, total| reporter.update(step, done, total);
    if cli.auto {
        let summary = auto::process(video, scan, &out, &params, &mut progress)?;
        reporter.finish();
        eprintln!("sumie: {summary}");
        if let Some(exported) = &summary.exported {
            eprintln!("sumie export: {exported}");
        }
        return Ok(ExitCode::SUCCESS);
    }
    let started = std::time::Instant::now();
    let proposal = crate::pipeline::run(video, scan, &params, &mut progress)?;
    reporter.finish();
    let sources = session::Sources {
        video,
        scan,
        method: params.method,
        merge: params.merges(),
    };
    let kept = session::write(&out, &sources, &proposal, Vec::new())
        .with_context(|| format!("writing the session {}", out.display()))?;
    let mut summary = auto::Summary::of(&proposal, &out, started.elapsed().as_secs_f64());
    summary.kept = kept;
    eprintln!("sumie: {summary}");
    tui::run(&out, &options)?;
    Ok(ExitCode::SUCCESS)
}

/// The pipeline's parameters: the defaults, a `--params` file over them, then the flags.
fn pipeline_params(args: &crate::cli::PipelineArgs) -> Result<crate::pipeline::Params> {
    let mut p = crate::pipeline::Params::default();
    if let Some(path) = &args.params {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the parameters file {}", path.display()))?;
        p = p.overridden_by(path, &text)?;
    }
    if let Some(m) = args.method {
        p.method = m;
    }
    if args.no_merge {
        p.set_merge(false);
    }
    Ok(p)
}

/// `<video-stem>.sumie` next to the video.
fn default_out(video: &std::path::Path) -> std::path::PathBuf {
    let stem = video
        .file_stem()
        .map_or_else(|| "capture".into(), |s| s.to_string_lossy().into_owned());
    video.with_file_name(format!("{stem}{}", crate::layout::SESSION_SUFFIX))
}
