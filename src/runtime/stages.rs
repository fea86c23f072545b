//! `sumie stages` and `sumie params`: the stage harness from the command line, for anyone
//! changing an ink method, and the parameters a `--params` file may set.

use std::process::ExitCode;

use anyhow::Result;

use crate::cli::StagesArgs;
use crate::pipeline::Params;
use crate::stages::{self, StageFigures};
use crate::synth::preset::PRESETS;

/// Runs the harness on the presets and seeds `a` names, two captures at a time.
pub fn command(a: &StagesArgs, params: &Params) -> Result<ExitCode> {
    let presets: Vec<&str> = match &a.preset {
        Some(p) => vec![p.as_str()],
        None => PRESETS.iter().map(|p| p.name).collect(),
    };
    let seeds = if a.seed.is_empty() {
        vec![1, 2, 3]
    } else {
        a.seed.clone()
    };
    let jobs: Vec<(&str, u64)> = presets
        .iter()
        .flat_map(|p| seeds.iter().map(move |s| (*p, *s)))
        .collect();
    let started = std::time::Instant::now();
    if let Some(dir) = &a.pictures {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    }
    let knobs = crate::synth::Knobs {
        arm: a.arm,
        loaded: a.loaded,
        ..crate::synth::Knobs::default()
    };
    let results = run_all(&jobs, params, &knobs, a.pictures.as_deref());
    if !a.json {
        outln!("{}", header());
    }
    let mut failed = false;
    for ((p, s), r) in jobs.iter().zip(results) {
        let r = r.map(|mut f| {
            f.preset.push_str(&knob_suffix(&knobs, &f.preset));
            f
        });
        match r {
            Ok(f) if a.json => outln!("{}", serde_json::to_string(&f).expect("figures serialise")),
            Ok(f) => outln!("{}", row(&f)),
            Err(e) => {
                failed = true;
                eprintln!("sumie stages: {p}-{s}: {e}");
            }
        }
    }
    eprintln!(
        "sumie stages: {} captures in {:.1} s",
        jobs.len(),
        started.elapsed().as_secs_f64()
    );
    Ok(if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// Every job's figures, in order, two at a time (the machine's cores).
pub fn run_all(
    jobs: &[(&str, u64)],
    params: &Params,
    knobs: &crate::synth::Knobs,
    pictures: Option<&std::path::Path>,
) -> Vec<Result<StageFigures, stages::StageError>> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out = std::sync::Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism().map_or(2, std::num::NonZero::get);
    std::thread::scope(|sc| {
        for _ in 0..workers.min(jobs.len()) {
            sc.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(&(p, s)) = jobs.get(k) else { break };
                    let r = stages::capture_with(p, s, knobs).and_then(|c| {
                        let (f, out) = stages::run(&c, params)?;
                        if let Some(dir) = pictures {
                            let knob = knob_suffix(knobs, p);
                            let path =
                                dir.join(format!("{p}{knob}-{s}-{}.png", params.method.name()));
                            if let Err(e) = stages::picture(&c, &out, &path) {
                                eprintln!("sumie stages: {e}");
                            }
                        }
                        Ok(f)
                    });
                    out.lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .push((k, r));
                }
            });
        }
    });
    let mut v = out
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    v.sort_by_key(|(k, _)| *k);
    v.into_iter().map(|(_, r)| r).collect()
}

fn header() -> String {
    format!(
        "{:<16} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6}",
        "capture",
        "timed",
        "arr-ok",
        "in-int",
        "int-w",
        "s-rec",
        "s-prec",
        "recall",
        "prec",
        "mIoU",
        "whole",
        "overl",
        "kf-win",
        "order"
    )
}

fn row(f: &StageFigures) -> String {
    format!(
        "{:<16} {:>6.3} {:>6.3} {:>6.3} {:>6.0} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3}",
        format!("{}-{}", f.preset, f.seed),
        f.arrival_timed,
        f.arrival_right,
        f.interval_holds,
        f.interval_median_frames,
        f.stroke_recall,
        f.stroke_precision,
        f.recall,
        f.precision,
        f.mean_iou,
        f.worst_stroke_whole,
        f.overlap,
        f.keyframe_in_window,
        f.order
    )
}

/// The default parameters as a commented TOML file.
#[must_use]
pub fn default_params_toml() -> String {
    format!(
        "# sumie's pipeline parameters and their defaults. Keep the lines you change; every\n\
         # field's unit and reason is given in docs/params.md.\n{}",
        toml::to_string_pretty(&Params::default()).expect("params serialise")
    )
}

/// What a row's preset name gains from the knobs (`+arm`, `+loaded`), when its preset does not
/// already do so.
fn knob_suffix(knobs: &crate::synth::Knobs, preset: &str) -> String {
    [(knobs.arm, "arm"), (knobs.loaded, "loaded")]
        .iter()
        .filter(|(on, name)| *on && !preset.ends_with(name))
        .map(|(_, name)| ["+", name].concat())
        .collect()
}
