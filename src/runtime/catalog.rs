//! The sessions in a ROOT folder (what `sumie watch` fills) with the state of each, for the
//! TUI's session list and `sumie watch --status`. It only reads: session folders, the error
//! files the watcher writes beside them, and the watcher's ledger.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use anyhow::{Context, Result};

use crate::runtime::session::SESSION_JSON;
use crate::scene::SessionFile;
use crate::watch::ledger::Outcome;

/// The decision `--auto` and `sumie watch` record (`Decision::AcceptAll`): not a curator's.
const AUTOMATIC_DECISION: &str = "accept_all";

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
    let mut rows = std::collections::BTreeMap::<String, SessionSummary>::new();
    let entries = fs::read_dir(root).with_context(|| format!("reading {}", root.display()))?;
    let mut errors: Vec<(String, PathBuf)> = Vec::new();
    for e in entries.flatten() {
        let file_name = e.file_name().to_string_lossy().into_owned();
        if file_name.starts_with('.') {
            continue;
        }
        let path = e.path();
        if let Some(name) = file_name.strip_suffix(".sumie")
            && path.join(SESSION_JSON).is_file()
        {
            rows.insert(name.to_owned(), read_session(name, &path));
        } else if let Some(name) = file_name.strip_suffix(".error.txt")
            && path.is_file()
        {
            errors.push((name.to_owned(), path));
        }
    }
    for (name, path) in errors {
        let text = fs::read_to_string(&path).unwrap_or_default();
        let row = rows.entry(name.clone()).or_insert_with(|| blank(&name));
        row.state = SessionState::Failed;
        row.error = Some(error_line(&text));
        row.modified = modified(&path);
    }
    // A failure the ledger knows of whose error file was removed still counts.
    if let Ok(ledger) = crate::runtime::watch::load_ledger(root) {
        let names: std::collections::BTreeSet<&str> =
            ledger.runs.iter().map(|r| r.capture.as_str()).collect();
        for name in names {
            let last_final = ledger.runs_of(name).filter(|r| r.outcome.is_final()).last();
            if let Some(r) = last_final
                && r.outcome == Outcome::Failed
            {
                let row = rows.entry(name.to_owned()).or_insert_with(|| blank(name));
                if row.state != SessionState::Failed {
                    row.state = SessionState::Failed;
                    row.error.clone_from(&r.error);
                }
            }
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

fn read_session(name: &str, dir: &Path) -> SessionSummary {
    let json = dir.join(SESSION_JSON);
    let mut row = SessionSummary {
        dir: Some(dir.to_owned()),
        modified: modified(&json),
        ..blank(name)
    };
    // Read loosely (as JSON, not as `SessionFile`): the list must not fail on a session a
    // newer review TUI wrote with decisions this build does not know.
    let parsed = fs::read_to_string(&json)
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).map_err(|e| e.to_string()))
        .and_then(|v| {
            if v["format"] == SessionFile::FORMAT {
                Ok(v)
            } else {
                Err(format!("no \"format\": \"{}\"", SessionFile::FORMAT))
            }
        });
    match parsed {
        Ok(v) => {
            // Strokes kept for splitting (`part_of`) are not elements of their own.
            row.elements = v["proposal"]["elements"]
                .as_array()
                .map(|e| e.iter().filter(|e| e["part_of"].is_null()).count());
            row.decisions = v["decisions"].as_array().map_or(0, |d| {
                d.iter()
                    .filter(|d| d["decision"] != AUTOMATIC_DECISION)
                    .count()
            });
            let all = v["decisions"].as_array().map_or(0, Vec::len);
            let recorded = v["exported"].as_u64().map(|n| n as usize);
            let scene = dir.join("scene").is_dir();
            let exported = exported_count(all, row.decisions, recorded, scene) == Some(all);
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

/// The reason in an error file: its `error:` line, or its first line.
fn error_line(text: &str) -> String {
    text.lines()
        .find_map(|l| l.strip_prefix("error: "))
        .or_else(|| text.lines().find(|l| !l.trim().is_empty()))
        .unwrap_or("(empty error file)")
        .trim()
        .to_owned()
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
        fs::write(dir.join(SESSION_JSON), text).unwrap();
        if scene {
            fs::create_dir_all(dir.join("scene")).unwrap();
        }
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
        fs::write(
            tmp.path().join("d.error.txt"),
            "sumie watch could not process the capture d.\nerror: the video d.mp4 has no frames\n",
        )
        .unwrap();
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
        fs::write(tmp.path().join("a.error.txt"), "error: bad scan\n").unwrap();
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
        fs::write(tmp.path().join("a.sumie").join(SESSION_JSON), "{oops").unwrap();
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
    fn the_automatic_decision_is_how_accept_all_is_written() {
        let v = serde_json::to_value(crate::scene::Decision::AcceptAll).unwrap();
        assert_eq!(v["decision"], AUTOMATIC_DECISION);
    }

    #[test]
    fn a_missing_root_is_an_error_naming_it() {
        let e = catalog(Path::new("/nonexistent/root")).unwrap_err();
        assert!(format!("{e:#}").contains("/nonexistent/root"));
    }
}
