//! The watcher's ledger (`ROOT/watch-ledger.json`): every run of every capture with the
//! identity of its files and its outcome, the queue, the jobs in progress and the last events.
//! It is what makes "never twice" and "a restart resumes" hold, so its rules live here as plain
//! data and functions; the only I/O is reading and writing the ledger file itself ([`load`],
//! [`Ledger::store`]), atomically, so a crash or a full disk never leaves a broken ledger.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use crate::layout::LEDGER_FILE;
use crate::publish::{self, WriteError};

/// How many recent events the ledger keeps.
pub const MAX_EVENTS: usize = 200;

/// Why a ledger file cannot be used. It is never overwritten then.
#[derive(Debug, thiserror::Error)]
pub enum LedgerError {
    #[error("{path} is not a readable sumie watch ledger ({why}); move it away to start a new one")]
    Corrupt { path: PathBuf, why: String },
    #[error(
        "{path} was written by a newer sumie (ledger version {version}, this one reads {known}); upgrade sumie"
    )]
    Newer {
        path: PathBuf,
        version: u32,
        known: u32,
    },
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Reads ROOT's ledger; `None` when ROOT has none yet.
pub fn load(root: &Path) -> Result<Option<Ledger>, LedgerError> {
    let path = root.join(LEDGER_FILE);
    match std::fs::read_to_string(&path) {
        Ok(text) => Ledger::parse(&text, &path).map(Some),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(LedgerError::Io { path, source }),
    }
}

/// What identifies one file of a capture: a changed file is a new run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileIdentity {
    /// Relative to the inbox.
    pub file: String,
    pub size: u64,
    /// Modification time, nanoseconds since the Unix epoch.
    pub mtime_ns: u64,
    /// BLAKE3 of the first MiB, hex.
    pub head_blake3: String,
}

/// A capture's identity: its name and both files.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Identity {
    pub video: FileIdentity,
    pub scan: FileIdentity,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The session folder was written.
    Done,
    /// The capture is bad (or sumie failed on it); `NAME.error.txt` says why.
    Failed,
    /// The watcher stopped before the run finished; it runs again at the next start.
    Abandoned,
}

impl Outcome {
    /// Whether the capture, as identified, is dealt with for good.
    #[must_use]
    pub fn is_final(self) -> bool {
        matches!(self, Self::Done | Self::Failed)
    }

    #[must_use]
    pub fn noun(self) -> &'static str {
        match self {
            Self::Done => "done",
            Self::Failed => "failed",
            Self::Abandoned => "abandoned",
        }
    }
}

/// One run of one capture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Run {
    pub capture: String,
    /// 1 for a capture's first run, then counting up.
    pub run: u32,
    pub identity: Identity,
    pub outcome: Outcome,
    /// The session folder, relative to ROOT, when one was written.
    pub session: Option<String>,
    pub elements: Option<usize>,
    pub error: Option<String>,
    /// Unix seconds.
    pub started: u64,
    pub finished: u64,
    pub secs: f64,
}

/// A run in progress, as it was handed to a worker: what a restart after a crash (kill -9, a
/// power cut) needs to tell a run that finished from one that did not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Started {
    pub capture: String,
    pub run: u32,
    pub identity: Identity,
    /// The files the job read, as absolute paths.
    pub video: String,
    pub scan: String,
    /// The session folder it writes, relative to ROOT.
    pub session: String,
    /// When it started, nanoseconds since the Unix epoch: a session folder written before
    /// then is not this run's.
    pub started_ns: u64,
}

/// The running watcher, while there is one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WatcherInfo {
    pub pid: u32,
    pub inbox: String,
    /// Unix seconds.
    pub started: u64,
    pub settle_secs: f64,
    pub jobs: usize,
    /// The polling interval, when polling instead of file-system events.
    pub poll_secs: Option<f64>,
}

/// One log line, kept for `sumie watch --status`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoggedEvent {
    /// Unix seconds.
    pub at: u64,
    pub line: String,
}

/// How a capture not ready yet stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PendingState {
    /// One half complete, the other not in the inbox.
    Waiting,
    /// Files still being written or not settled yet, or being read to identify them.
    Settling,
    /// The files cannot make one capture.
    Ambiguous,
}

impl PendingState {
    #[must_use]
    pub fn noun(self) -> &'static str {
        match self {
            Self::Waiting => "waiting",
            Self::Settling => "settling",
            Self::Ambiguous => "ambiguous",
        }
    }
}

/// A capture in the inbox that is not ready yet, for `sumie watch --status`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PendingCapture {
    pub capture: String,
    pub state: PendingState,
    /// What it waits for, in words.
    pub why: String,
    /// When it is ready if nothing changes, Unix milliseconds; `None` when that cannot be told.
    #[serde(default)]
    pub ready_at_ms: Option<u64>,
}

impl PendingCapture {
    /// Its line in `sumie watch --status` at `now_ms`, e.g. "waiting: capture (has video
    /// capture.mp4, needs its scan capture.png, .jpg or .tif)".
    #[must_use]
    pub fn line(&self, now_ms: u64) -> String {
        let when = self.ready_at_ms.map_or_else(String::new, |at| {
            let left = at.saturating_sub(now_ms);
            if left == 0 {
                ", ready now".to_owned()
            } else {
                // To the nearest second (at least 1): a settle time of 60 s reads "~60 s" when
                // it has just begun, not 61 from the milliseconds the watcher took to look.
                format!(", ready in ~{} s", ((left + 500) / 1_000).max(1))
            }
        });
        format!(
            "{}: {} ({}{when})",
            self.state.noun(),
            self.capture,
            self.why
        )
    }
}

/// The whole ledger file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ledger {
    pub format: String,
    pub version: u32,
    #[serde(default)]
    pub watcher: Option<WatcherInfo>,
    #[serde(default)]
    pub runs: Vec<Run>,
    /// Captures waiting for a worker, in order.
    #[serde(default)]
    pub queue: Vec<String>,
    /// Captures being processed now.
    #[serde(default)]
    pub running: Vec<String>,
    /// The runs being processed now, in full.
    #[serde(default)]
    pub jobs: Vec<Started>,
    /// Captures in the inbox not ready yet (waiting for a half, settling, ambiguous), as the
    /// running watcher last saw them.
    #[serde(default)]
    pub pending: Vec<PendingCapture>,
    #[serde(default)]
    pub events: Vec<LoggedEvent>,
}

/// What to do with a capture that is ready, given the ledger.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Never seen: process it.
    New,
    /// Its last run was abandoned or interrupted: process it again.
    Resumed,
    /// A file differs from the last finished run's: process it as a new run.
    Changed { previous: u32 },
    /// These very files were processed in `run`: leave them.
    Already { run: u32, outcome: Outcome },
}

impl Verdict {
    #[must_use]
    pub fn process(self) -> bool {
        !matches!(self, Self::Already { .. })
    }
}

/// Captures counted by the outcome of their latest run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    pub done: usize,
    pub failed: usize,
    pub abandoned: usize,
    /// Runs of every capture.
    pub runs: usize,
}

impl Default for Ledger {
    fn default() -> Self {
        Self {
            format: Self::FORMAT.to_owned(),
            version: Self::VERSION,
            watcher: None,
            runs: Vec::new(),
            queue: Vec::new(),
            running: Vec::new(),
            jobs: Vec::new(),
            pending: Vec::new(),
            events: Vec::new(),
        }
    }
}

impl Ledger {
    pub const FORMAT: &'static str = "sumie-watch-ledger";
    pub const VERSION: u32 = 1;

    /// Reads a ledger's text; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, LedgerError> {
        let corrupt = |why: String| LedgerError::Corrupt {
            path: path.to_owned(),
            why,
        };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| corrupt(e.to_string()))?;
        if value.get("format").and_then(|f| f.as_str()) != Some(Self::FORMAT) {
            return Err(corrupt(format!("no \"format\": \"{}\"", Self::FORMAT)));
        }
        let version = value.get("version").and_then(serde_json::Value::as_u64);
        match version {
            Some(v) if v > u64::from(Self::VERSION) => {
                return Err(LedgerError::Newer {
                    path: path.to_owned(),
                    version: u32::try_from(v).unwrap_or(u32::MAX),
                    known: Self::VERSION,
                });
            }
            Some(_) => {}
            None => return Err(corrupt("no \"version\"".into())),
        }
        serde_json::from_value(value).map_err(|e| corrupt(e.to_string()))
    }

    /// The ledger as the file holds it.
    #[must_use]
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a ledger serialises");
        s.push('\n');
        s
    }

    /// Writes the ledger into ROOT atomically: on failure the file there is the last one
    /// stored, whole.
    pub fn store(&self, root: &Path) -> Result<(), WriteError> {
        publish::write_file(&root.join(LEDGER_FILE), self.to_json().as_bytes())
    }

    /// The runs of `capture`, oldest first.
    pub fn runs_of<'a>(&'a self, capture: &str) -> impl Iterator<Item = &'a Run> + use<'a> {
        let capture = capture.to_owned();
        self.runs.iter().filter(move |r| r.capture == capture)
    }

    /// The latest run of `capture`, whatever its outcome.
    #[must_use]
    pub fn latest(&self, capture: &str) -> Option<&Run> {
        self.runs_of(capture).last()
    }

    /// Whether `capture` with these files is to be processed.
    #[must_use]
    pub fn verdict(&self, capture: &str, identity: &Identity) -> Verdict {
        let last_final = self
            .runs_of(capture)
            .filter(|r| r.outcome.is_final())
            .last();
        match last_final {
            Some(r) if r.identity == *identity => Verdict::Already {
                run: r.run,
                outcome: r.outcome,
            },
            Some(r) => Verdict::Changed { previous: r.run },
            None if self.latest(capture).is_some() => Verdict::Resumed,
            None => Verdict::New,
        }
    }

    /// The number the next run of `capture` gets.
    #[must_use]
    pub fn next_run(&self, capture: &str) -> u32 {
        self.runs_of(capture).map(|r| r.run).max().unwrap_or(0) + 1
    }

    /// Keeps `line`, dropping the oldest events past [`MAX_EVENTS`].
    pub fn log(&mut self, at: u64, line: String) {
        self.events.push(LoggedEvent { at, line });
        if self.events.len() > MAX_EVENTS {
            let extra = self.events.len() - MAX_EVENTS;
            self.events.drain(..extra);
        }
    }

    /// Captures by the outcome of their latest run.
    #[must_use]
    pub fn tally(&self) -> Tally {
        let mut latest: std::collections::BTreeMap<&str, Outcome> =
            std::collections::BTreeMap::new();
        for r in &self.runs {
            latest.insert(&r.capture, r.outcome);
        }
        let mut t = Tally {
            runs: self.runs.len(),
            ..Tally::default()
        };
        for o in latest.values() {
            match o {
                Outcome::Done => t.done += 1,
                Outcome::Failed => t.failed += 1,
                Outcome::Abandoned => t.abandoned += 1,
            }
        }
        t
    }
}

/// `secs` since the Unix epoch as `YYYY-MM-DDTHH:MM:SSZ`.
#[must_use]
pub fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil-from-days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3_600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pending_line_says_what_it_waits_for_and_how_long_is_left() {
        let mut p = PendingCapture {
            capture: "b".into(),
            state: PendingState::Settling,
            why: "b.mp4 not settled yet".into(),
            ready_at_ms: Some(10_000),
        };
        assert_eq!(
            p.line(7_500),
            "settling: b (b.mp4 not settled yet, ready in ~3 s)"
        );
        assert_eq!(
            p.line(9_999),
            "settling: b (b.mp4 not settled yet, ready in ~1 s)"
        );
        assert_eq!(
            p.line(12_000),
            "settling: b (b.mp4 not settled yet, ready now)"
        );
        p.state = PendingState::Waiting;
        p.ready_at_ms = None;
        assert_eq!(p.line(0), "waiting: b (b.mp4 not settled yet)");
    }

    fn file(name: &str, size: u64) -> FileIdentity {
        FileIdentity {
            file: name.into(),
            size,
            mtime_ns: 1_700_000_000_000_000_000 + size,
            head_blake3: format!("{size:064x}"),
        }
    }

    fn identity(video_size: u64) -> Identity {
        Identity {
            video: file("a.mp4", video_size),
            scan: file("a.jpg", 7),
        }
    }

    fn run(capture: &str, n: u32, id: Identity, outcome: Outcome) -> Run {
        Run {
            capture: capture.into(),
            run: n,
            identity: id,
            outcome,
            session: (outcome == Outcome::Done).then(|| format!("{capture}.sumie")),
            elements: None,
            error: None,
            started: 1,
            finished: 2,
            secs: 1.0,
        }
    }

    #[test]
    fn an_unknown_capture_is_new() {
        assert_eq!(Ledger::default().verdict("a", &identity(1)), Verdict::New);
    }

    #[test]
    fn the_same_files_are_never_processed_twice() {
        let mut l = Ledger::default();
        l.runs.push(run("a", 1, identity(1), Outcome::Done));
        let v = l.verdict("a", &identity(1));
        assert_eq!(
            v,
            Verdict::Already {
                run: 1,
                outcome: Outcome::Done
            }
        );
        assert!(!v.process());
        // A failed capture is not retried either until a file changes.
        l.runs.push(run("b", 1, identity(1), Outcome::Failed));
        assert!(!l.verdict("b", &identity(1)).process());
    }

    #[test]
    fn a_changed_file_is_a_new_run() {
        let mut l = Ledger::default();
        l.runs.push(run("a", 1, identity(1), Outcome::Done));
        assert_eq!(
            l.verdict("a", &identity(2)),
            Verdict::Changed { previous: 1 }
        );
        assert_eq!(l.next_run("a"), 2);
        let mut touched = identity(1);
        touched.scan.mtime_ns += 1;
        assert!(l.verdict("a", &touched).process());
    }

    #[test]
    fn an_abandoned_run_is_resumed_and_a_later_one_counts() {
        let mut l = Ledger::default();
        l.runs.push(run("a", 1, identity(1), Outcome::Abandoned));
        assert_eq!(l.verdict("a", &identity(1)), Verdict::Resumed);
        l.runs.push(run("a", 2, identity(1), Outcome::Done));
        assert!(!l.verdict("a", &identity(1)).process());
        assert_eq!(l.next_run("a"), 3);
    }

    #[test]
    fn the_tally_counts_each_capture_by_its_latest_run() {
        let mut l = Ledger::default();
        l.runs.push(run("a", 1, identity(1), Outcome::Abandoned));
        l.runs.push(run("a", 2, identity(1), Outcome::Done));
        l.runs.push(run("b", 1, identity(1), Outcome::Failed));
        l.runs.push(run("c", 1, identity(1), Outcome::Abandoned));
        assert_eq!(
            l.tally(),
            Tally {
                done: 1,
                failed: 1,
                abandoned: 1,
                runs: 4
            }
        );
    }

    #[test]
    fn a_ledger_survives_its_file() {
        let mut l = Ledger::default();
        l.runs.push(run("a", 1, identity(1), Outcome::Done));
        l.queue.push("b".into());
        l.log(5, "done a".into());
        let back = Ledger::parse(&l.to_json(), Path::new("x.json")).unwrap();
        assert_eq!(back, l);
    }

    #[test]
    fn a_corrupt_or_newer_ledger_is_an_error_naming_the_file() {
        let p = Path::new("/root/watch-ledger.json");
        let e = Ledger::parse("{not json", p).unwrap_err().to_string();
        assert!(
            e.contains("/root/watch-ledger.json") && e.contains("move it away"),
            "{e}"
        );
        let e = Ledger::parse(r#"{"format": "other", "version": 1}"#, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a readable"), "{e}");
        let e = Ledger::parse(r#"{"format": "sumie-watch-ledger", "version": 9}"#, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("newer sumie") && e.contains("version 9"), "{e}");
    }

    #[test]
    fn the_event_log_keeps_only_the_latest_events() {
        let mut l = Ledger::default();
        for i in 0..(MAX_EVENTS as u64 + 5) {
            l.log(i, format!("event {i}"));
        }
        assert_eq!(l.events.len(), MAX_EVENTS);
        assert_eq!(l.events[0].line, "event 5");
    }

    #[test]
    fn a_stored_ledger_loads_back_and_a_missing_one_is_none() {
        let tmp = tempfile::tempdir().unwrap();
        assert!(load(tmp.path()).unwrap().is_none());
        let mut l = Ledger::default();
        l.runs.push(run("a", 1, identity(1), Outcome::Done));
        l.store(tmp.path()).unwrap();
        assert_eq!(load(tmp.path()).unwrap(), Some(l));
    }

    #[test]
    fn a_ledger_that_cannot_be_stored_stays_as_it_was() {
        let tmp = tempfile::tempdir().unwrap();
        let mut l = Ledger::default();
        l.store(tmp.path()).unwrap();
        let before = std::fs::read(tmp.path().join(LEDGER_FILE)).unwrap();
        l.runs.push(run("a", 1, identity(1), Outcome::Done));
        let whole = l.to_json().len() as u64;
        for n in 0..whole {
            let _fault = crate::publish::fault::fail_after(n);
            let e = l.store(tmp.path()).unwrap_err();
            assert!(e.to_string().contains(LEDGER_FILE), "{e}");
            assert_eq!(std::fs::read(tmp.path().join(LEDGER_FILE)).unwrap(), before);
        }
        assert_eq!(load(tmp.path()).unwrap(), Some(Ledger::default()));
    }

    #[test]
    fn utc_times_read_as_calendar_dates() {
        assert_eq!(utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc(1_700_000_000), "2023-11-14T22:13:20Z");
    }
}
