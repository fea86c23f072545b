//! The sessions in a ROOT folder (what `sumie watch` fills) with the state of each, for the
//! TUI's session list and `sumie watch --status`. It only reads: session folders, the error
//! files the watcher writes beside them, and the watcher's ledger.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use anyhow::{Context, Result};
use serde::Deserialize;

use crate::layout;
use crate::scene::{Decision, SessionFile};
use crate::watch::ledger::{self, Ledger, Outcome};

/// Where a session stands, for a curator choosing what to open.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SessionState {
    /// Proposals written, nothing decided or exported yet.
    New,
    /// Accepted as proposed and exported by `--auto` or the watcher; no curator decision yet.
    Auto,
    /// A curator has made decisions in it since it was last exported.
    Reviewed,
    /// The review exported it after its last decision.
    Exported,
    /// The capture's latest run failed (or its `session.json` cannot be read).
    Failed,
}

impl SessionState {
    /// Every state, in the order a session goes through them.
    pub const ALL: [Self; 5] = [
        Self::New,
        Self::Auto,
        Self::Reviewed,
        Self::Exported,
        Self::Failed,
    ];

    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::New => "new",
            Self::Auto => "auto",
            Self::Reviewed => "reviewed",
            Self::Exported => "exported",
            Self::Failed => "failed",
        }
    }
}

/// One row of the session list.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionSummary {
    /// The capture's name: `NAME` of `ROOT/NAME.sumie/`.
    pub name: String,
    pub state: SessionState,
    /// The session folder, when there is one. A failed capture may still have one from an
    /// earlier run of other files, and it can be opened.
    pub dir: Option<PathBuf>,
    pub elements: Option<usize>,
    /// Curator decisions (the automatic accept-all of `--auto` and `sumie watch` is not one).
    pub decisions: usize,
    /// Why the latest run failed.
    pub error: Option<String>,
    /// When the session (or the error) was last written.
    pub modified: Option<SystemTime>,
}

/// The sessions and failed captures in `root`, sorted by name. A session folder that cannot
/// be read is listed as failed with the reason; only an unreadable `root` is an error.
pub fn catalog(root: &Path) -> Result<Vec<SessionSummary>> {
    // A ledger that cannot be read leaves the folders to speak for themselves.
    let ledger = ledger::load(root).ok().flatten();
    catalog_with(root, ledger.as_ref())
}

/// [`catalog`] with ROOT's ledger already read (or none).
pub fn catalog_with(root: &Path, ledger: Option<&Ledger>) -> Result<Vec<SessionSummary>> {
    let mut rows = BTreeMap::<String, SessionSummary>::new();
    let entries = fs::read_dir(root).with_context(|| format!("reading {}", root.display()))?;
    let mut errors: Vec<(String, PathBuf)> = Vec::new();
    for e in entries.flatten() {
        let file_name = e.file_name().to_string_lossy().into_owned();
        let path = e.path();
        if let Some(name) = layout::capture_of_session(&file_name)
            && path.join(layout::SESSION_JSON).is_file()
        {
            rows.insert(name.to_owned(), read_session(name, &path));
        } else if let Some(name) = layout::capture_of_error(&file_name)
            && path.is_file()
        {
            errors.push((name.to_owned(), path));
        }
    }
    // The ledger says why a capture failed; the error file beside it is for people.
    let failed: BTreeMap<&str, Option<&str>> = ledger.map_or_else(BTreeMap::new, |l| {
        let names: BTreeSet<&str> = l.runs.iter().map(|r| r.capture.as_str()).collect();
        names
            .into_iter()
            .filter_map(|name| {
                let last_final = l.runs_of(name).filter(|r| r.outcome.is_final()).last()?;
                (last_final.outcome == Outcome::Failed)
                    .then_some((name, last_final.error.as_deref()))
            })
            .collect()
    });
    for (name, path) in errors {
        let row = rows.entry(name.clone()).or_insert_with(|| blank(&name));
        row.state = SessionState::Failed;
        row.error = Some(match failed.get(name.as_str()) {
            Some(Some(why)) => (*why).to_owned(),
            _ => format!("see {}", path.display()),
        });
        row.modified = modified(&path);
    }
    // A failure the ledger knows of whose error file was removed still counts.
    for (name, why) in failed {
        let row = rows.entry(name.to_owned()).or_insert_with(|| blank(name));
        if row.state != SessionState::Failed {
            row.state = SessionState::Failed;
            row.error = why.map(str::to_owned);
        }
    }
    Ok(rows.into_values().collect())
}

fn blank(name: &str) -> SessionSummary {
    SessionSummary {
        name: name.to_owned(),
        state: SessionState::Failed,
        dir: None,
        elements: None,
        decisions: 0,
        error: None,
        modified: None,
    }
}

fn modified(path: &Path) -> Option<SystemTime> {
    fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// What the list needs of a `session.json`, read leniently: fields it does not need may be
/// anything, and decisions a newer sumie wrote (unknown to this one) count as a curator's.
#[derive(Deserialize)]
struct SessionHead {
    format: String,
    #[serde(default)]
    proposal: ProposalHead,
    #[serde(default)]
    decisions: Vec<DecisionHead>,
    #[serde(default)]
    exported: Option<usize>,
}

#[derive(Default, Deserialize)]
struct ProposalHead {
    #[serde(default)]
    elements: Vec<ElementHead>,
}

#[derive(Deserialize)]
struct ElementHead {
    /// Strokes kept for splitting are not elements of their own.
    #[serde(default)]
    part_of: Option<u32>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum DecisionHead {
    Known(Decision),
    Unknown(serde::de::IgnoredAny),
}

impl DecisionHead {
    /// Whether a curator made it: the accept-all of `--auto` and `sumie watch` is no review.
    fn by_curator(&self) -> bool {
        !matches!(self, Self::Known(Decision::AcceptAll))
    }
}

fn read_session(name: &str, dir: &Path) -> SessionSummary {
    let json = dir.join(layout::SESSION_JSON);
    let mut row = SessionSummary {
        dir: Some(dir.to_owned()),
        modified: modified(&json),
        ..blank(name)
    };
    let parsed = fs::read(&json)
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_slice::<SessionHead>(&t).map_err(|e| e.to_string()))
        .and_then(|h| {
            if h.format == SessionFile::FORMAT {
                Ok(h)
            } else {
                Err(format!("no \"format\": \"{}\"", SessionFile::FORMAT))
            }
        });
    match parsed {
        Ok(h) => {
            row.elements = Some(
                h.proposal
                    .elements
                    .iter()
                    .filter(|e| e.part_of.is_none())
                    .count(),
            );
            row.decisions = h.decisions.iter().filter(|d| d.by_curator()).count();
            let all = h.decisions.len();
            let scene = dir.join(crate::export::SCENE_DIR).is_dir();
            let exported = exported_count(all, row.decisions, h.exported, scene) == Some(all);
            row.state = match (row.decisions, all) {
                (0, 0) => SessionState::New,
                (0, _) if exported => SessionState::Auto,
                (0, _) => SessionState::New,
                _ if exported && scene => SessionState::Exported,
                _ => SessionState::Reviewed,
            };
        }
        Err(why) => {
            row.error = Some(format!("{} cannot be read: {why}", json.display()));
        }
    }
    row
}

/// How many of a session's decisions its export holds: what the review recorded at its last
/// export, or, for a session only `--auto` or the watcher decided (they export on their own),
/// all of them once its scene/ is there. The session list and the review both ask this, so
/// they agree on what is exported.
#[must_use]
pub fn exported_count(
    all: usize,
    curator: usize,
    recorded: Option<usize>,
    scene: bool,
) -> Option<usize> {
    recorded.or((curator == 0 && all > 0 && scene).then_some(all))
}

/// [`exported_count`] for a session the review has open.
#[must_use]
pub fn exported(
    decisions: &[crate::scene::Decision],
    recorded: Option<usize>,
    scene: bool,
) -> Option<usize> {
    let curator = decisions
        .iter()
        .filter(|d| !matches!(d, crate::scene::Decision::AcceptAll))
        .count();
    exported_count(decisions.len(), curator, recorded, scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session(root: &Path, name: &str, decisions: &str, scene: bool) {
        let dir = root.join(format!("{name}.sumie"));
        fs::create_dir_all(&dir).unwrap();
        let text = format!(
            r#"{{"format": "sumie-session", "version": 1,
               "inputs": {{"video": "v.mp4", "video_width": 640, "video_height": 480, "fps": 30.0,
                          "frames": 10, "scan": "s.png", "scan_width": 100, "scan_height": 100}},
               "proposal": {{"method": "arrival", "merge": true, "registration": [],
                             "scan_sheet": [{{"x": 0, "y": 0}}, {{"x": 1, "y": 0}}, {{"x": 1, "y": 1}}, {{"x": 0, "y": 1}}],
                             "candidates": [], "elements": [], "anchor": {{"x": 0, "y": 0}},
                             "agreement": 1.0, "residual_px": 0.1}},
               "decisions": {decisions}{exported}}}"#,
            exported = if scene {
                format!(r#", "exported": {}"#, decisions.matches("decision").count())
            } else {
                String::new()
            }
        );
        fs::write(dir.join(layout::SESSION_JSON), text).unwrap();
        if scene {
            fs::create_dir_all(dir.join("scene")).unwrap();
        }
    }

    /// What the watcher leaves for a failed capture: an error file and a ledger entry.
    fn failed(root: &Path, name: &str, why: &str) {
        fs::write(
            layout::error_file(root, name),
            format!("it failed: {why}\n"),
        )
        .unwrap();
        let mut l = ledger::load(root).unwrap().unwrap_or_default();
        let file = |f: &str| crate::watch::ledger::FileIdentity {
            file: f.into(),
            size: 1,
            mtime_ns: 1,
            head_blake3: String::new(),
        };
        l.runs.push(crate::watch::ledger::Run {
            capture: name.into(),
            run: 1,
            identity: crate::watch::ledger::Identity {
                video: file("v.mp4"),
                scan: file("s.jpg"),
            },
            outcome: Outcome::Failed,
            session: None,
            elements: None,
            error: Some(why.into()),
            started: 0,
            finished: 0,
            secs: 0.0,
        });
        l.store(root).unwrap();
    }

    fn states(root: &Path) -> Vec<(String, SessionState)> {
        catalog(root)
            .unwrap()
            .into_iter()
            .map(|s| (s.name, s.state))
            .collect()
    }

    #[test]
    fn the_catalog_lists_sessions_with_their_state() {
        let tmp = tempfile::tempdir().unwrap();
        session(tmp.path(), "a", "[]", false);
        session(tmp.path(), "b", r#"[{"decision": "accept_all"}]"#, false);
        // What --auto leaves: accepted and exported, with no count recorded.
        session(tmp.path(), "b2", r#"[{"decision": "accept_all"}]"#, false);
        fs::create_dir_all(tmp.path().join("b2.sumie/scene")).unwrap();
        session(
            tmp.path(),
            "c",
            r#"[{"decision": "reject", "element": 1}]"#,
            true,
        );
        failed(tmp.path(), "d", "the video d.mp4 has no frames");
        // Not sessions: a half-written one, the kept previous one, a stray folder.
        fs::create_dir_all(tmp.path().join(".e.sumie.partial-1")).unwrap();
        session(tmp.path(), "f", "[]", false);
        fs::rename(
            tmp.path().join("f.sumie"),
            tmp.path().join("f.sumie.previous"),
        )
        .unwrap();
        fs::create_dir_all(tmp.path().join("g.sumie")).unwrap();
        assert_eq!(
            states(tmp.path()),
            [
                ("a".into(), SessionState::New),
                // The automatic accept-all of --auto is not a curator's review; exported, it
                // has a state of its own.
                ("b".into(), SessionState::New),
                ("b2".into(), SessionState::Auto),
                ("c".into(), SessionState::Exported),
                ("d".into(), SessionState::Failed),
            ]
        );
        let d = &catalog(tmp.path()).unwrap()[4];
        assert_eq!(d.error.as_deref(), Some("the video d.mp4 has no frames"));
        assert_eq!(d.dir, None);
    }

    #[test]
    fn a_failed_capture_keeps_its_earlier_session_to_open() {
        let tmp = tempfile::tempdir().unwrap();
        session(tmp.path(), "a", "[]", false);
        failed(tmp.path(), "a", "bad scan");
        let rows = catalog(tmp.path()).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].state, SessionState::Failed);
        assert_eq!(rows[0].dir, Some(tmp.path().join("a.sumie")));
        assert_eq!(rows[0].error.as_deref(), Some("bad scan"));
    }

    #[test]
    fn an_unreadable_session_is_listed_as_failed_with_the_reason() {
        let tmp = tempfile::tempdir().unwrap();
        fs::create_dir_all(tmp.path().join("a.sumie")).unwrap();
        fs::write(
            tmp.path().join("a.sumie").join(layout::SESSION_JSON),
            "{oops",
        )
        .unwrap();
        let rows = catalog(tmp.path()).unwrap();
        assert_eq!(rows[0].state, SessionState::Failed);
        assert!(
            rows[0]
                .error
                .as_deref()
                .unwrap()
                .contains("session.json cannot be read")
        );
    }

    #[test]
    fn an_error_file_the_ledger_does_not_know_points_at_itself() {
        let tmp = tempfile::tempdir().unwrap();
        fs::write(tmp.path().join("a.error.txt"), "whatever it says\n").unwrap();
        let rows = catalog(tmp.path()).unwrap();
        assert_eq!(rows[0].state, SessionState::Failed);
        assert_eq!(
            rows[0].error,
            Some(format!("see {}", tmp.path().join("a.error.txt").display()))
        );
    }

    #[test]
    fn decisions_a_newer_sumie_wrote_count_as_a_curators() {
        let tmp = tempfile::tempdir().unwrap();
        session(
            tmp.path(),
            "a",
            r#"[{"decision": "accept_all"}, {"decision": "paint_it_blue", "how": [1]}]"#,
            false,
        );
        let rows = catalog(tmp.path()).unwrap();
        assert_eq!(
            (rows[0].state, rows[0].decisions),
            (SessionState::Reviewed, 1)
        );
    }

    #[test]
    fn a_missing_root_is_an_error_naming_it() {
        let e = catalog(Path::new("/nonexistent/root")).unwrap_err();
        assert!(format!("{e:#}").contains("/nonexistent/root"));
    }
}
