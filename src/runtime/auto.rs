//! The `--auto` job as one reusable function: run the pipeline on a capture, accept its
//! proposals, write the session folder (and export). `sumie --auto` and `sumie watch` both call
//! [`process`], so a capture machine produces exactly what a batch user gets.

use std::fmt;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::pipeline::{Params, Progress, Proposal};
use crate::runtime::session;

/// What one run made, for the log line and the watcher's ledger.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// The session folder written.
    pub out: PathBuf,
    pub elements: usize,
    /// Elements merged from two or more strokes.
    pub merged: usize,
    pub frames: u64,
    pub candidates: usize,
    /// Keyframe candidates kept.
    pub keyframes: usize,
    pub segments: usize,
    pub residual_px: f64,
    /// Share of the scan's ink the video confirms, 0–1.
    pub agreement: f64,
    /// Wall time of the whole job.
    pub secs: f64,
    /// The export's one-line result, when it exported.
    pub exported: Option<String>,
    /// Where the session that was in `out` before was kept.
    pub kept: Option<PathBuf>,
    /// The parameters that differ from the defaults (`--params`), as `path = value (default d)`.
    pub params_changed: Vec<String>,
    /// What the pipeline was unsure of.
    /// Quarter turns clockwise that made the scan upright (it lay turned on the scanner).
    pub scan_turns: u8,
    pub warnings: Vec<String>,
}

impl Summary {
    /// The figures of `proposal`, written to `out` in `secs`.
    #[must_use]
    pub fn of(proposal: &Proposal, out: &Path, secs: f64) -> Self {
        Self {
            out: out.to_owned(),
            elements: proposal.elements.len(),
            merged: proposal.elements.iter().filter(|e| e.strokes > 1).count(),
            frames: proposal.video.frames,
            candidates: proposal.candidates.len(),
            keyframes: proposal
                .candidates
                .iter()
                .filter(|c| c.dropped_by.is_none())
                .count(),
            segments: proposal.segments.len(),
            residual_px: proposal.residual_px,
            agreement: proposal.agreement,
            secs,
            exported: None,
            kept: None,
            params_changed: proposal
                .params
                .clone()
                .and_then(|v| serde_json::from_value::<Params>(v).ok())
                .map(|p| p.changes())
                .unwrap_or_default(),
            warnings: proposal.warnings.clone(),
            scan_turns: proposal.scan_turns,
        }
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} elements ({} merged from two or more strokes) from {} frames, {} keyframes of {} candidates; \
             registration over {} segment{} with a residual of {:.2} video px, {:.0}% of the scan's ink confirmed by the video; \
             {:.1} s; wrote {}",
            self.elements,
            self.merged,
            self.frames,
            self.keyframes,
            self.candidates,
            self.segments,
            if self.segments == 1 { "" } else { "s" },
            self.residual_px,
            self.agreement * 100.0,
            self.secs,
            self.out.display()
        )?;
        if let Some(k) = &self.kept {
            write!(f, " (the session there before is kept as {})", k.display())?;
        }
        if self.scan_turns != 0 {
            write!(
                f,
                "; the scan lay turned on the scanner: it was turned {}° clockwise to match the \
                 video (the upright copy is the session's {})",
                u32::from(self.scan_turns) * 90,
                crate::layout::UPRIGHT_SCAN
            )?;
        }
        if !self.params_changed.is_empty() {
            write!(
                f,
                "; parameters changed from the defaults: {}",
                self.params_changed.join(", ")
            )?;
        }
        for w in &self.warnings {
            write!(f, "\nwarning: {w}")?;
        }
        Ok(())
    }
}

/// Refuses a scan or a video too large for the memory budget, from their headers alone,
/// before minutes of work ([`crate::budget`]).
pub fn check_inputs(video: &Path, scan: &Path) -> Result<()> {
    // Only a scan too large stops here, early: a missing one, or one that is no PNG, JPEG or
    // TIFF, is left to the pipeline's own check, which says what it is.
    if let Err(e @ crate::budget::BudgetError::TooLarge { .. }) =
        crate::budget::check_image(scan, crate::budget::Kind::Scan)
    {
        return Err(e.into());
    }
    crate::pipeline::video::probe(video)?;
    Ok(())
}

/// Runs the pipeline on `video` and `scan`, accepts every proposal and writes the session
/// folder `out` atomically (an earlier session there is kept as `out.previous`). Nothing is
/// written when it fails, and an `out` that holds something other than a session is refused
/// before the video is read.
pub fn process(
    video: &Path,
    scan: &Path,
    out: &Path,
    params: &Params,
    progress: Progress,
) -> Result<Summary> {
    session::check_out(out)?;
    check_inputs(video, scan)?;
    let started = std::time::Instant::now();
    let proposal = crate::pipeline::run(video, scan, params, progress)?;
    let sources = session::Sources {
        video,
        scan,
        method: params.method,
        merge: params.merges(),
    };
    let kept = session::write(
        out,
        &sources,
        &proposal,
        vec![crate::scene::Decision::AcceptAll],
    )
    .with_context(|| format!("writing the session {}", out.display()))?;
    // An export failure fails the job (the watcher reports it like any other); the session
    // folder written above stays for the TUI.
    let exported = crate::export::export(out, &crate::export::ExportOptions::default(), progress)
        .with_context(|| format!("exporting {}", out.display()))?;
    let mut summary = Summary::of(&proposal, out, started.elapsed().as_secs_f64());
    summary.exported = Some(exported.to_string());
    summary.kept = kept;
    Ok(summary)
}
