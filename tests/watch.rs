//! `sumie watch` with real files in temp folders: the watcher runs in-process through its
//! library API (a stop handle lets each test end it), and once as the real binary for SIGTERM.
//! Captures are the committed orchid fixture copied under new names. Every test asserts what
//! the ledger, the session folders and the error files say, and that each capture ran once.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::{JoinHandle, sleep};
use std::time::{Duration, Instant};

use sumie::runtime::catalog::{SessionState, catalog};
use sumie::runtime::watch::{Options, Report, Stop, watch};
use sumie::watch::ledger::{LEDGER_FILE, Ledger, Outcome};

/// The settle time under test; no test sleeps longer than this at a time.
const SETTLE: Duration = Duration::from_millis(300);
/// How long a test waits for the watcher (the machine may be busy) before it fails.
const PATIENCE: Duration = Duration::from_secs(180);
const STEP: Duration = Duration::from_millis(50);

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/orchid")
        .join(name)
}

fn video() -> PathBuf {
    fixture("capture.mp4")
}

fn scan() -> PathBuf {
    fixture("scan.jpg")
}

/// A temp folder holding an inbox and a ROOT for the sessions.
struct Place {
    tmp: tempfile::TempDir,
}

impl Place {
    fn new() -> Self {
        let tmp = tempfile::tempdir().unwrap();
        fs::create_dir_all(tmp.path().join("inbox")).unwrap();
        Self { tmp }
    }

    fn inbox(&self) -> PathBuf {
        self.tmp.path().join("inbox")
    }

    fn root(&self) -> PathBuf {
        self.tmp.path().join("root")
    }

    /// A folder beside the inbox (same file system), to rename files in from.
    fn staging(&self) -> PathBuf {
        let p = self.tmp.path().join("staging");
        fs::create_dir_all(&p).unwrap();
        p
    }

    /// Copies the orchid capture into the inbox as `NAME.mp4` + `NAME.jpg`.
    fn drop_capture(&self, name: &str) {
        fs::copy(video(), self.inbox().join(format!("{name}.mp4"))).unwrap();
        fs::copy(scan(), self.inbox().join(format!("{name}.jpg"))).unwrap();
    }

    fn ledger(&self) -> Ledger {
        let path = self.root().join(LEDGER_FILE);
        match fs::read_to_string(&path) {
            Ok(t) => Ledger::parse(&t, &path).unwrap(),
            Err(_) => Ledger::default(),
        }
    }

    fn start(&self, jobs: usize, poll: Option<Duration>) -> Running {
        let opts = Options {
            inbox: self.inbox(),
            root: self.root(),
            settle: SETTLE,
            jobs,
            poll,
            params: sumie::pipeline::Params::default(),
        };
        let stop = Stop::new();
        let lines = Arc::new(Mutex::new(Vec::<String>::new()));
        let (s, l) = (stop.clone(), lines.clone());
        let thread = std::thread::spawn(move || {
            watch(&opts, &s, &mut |line| {
                l.lock().unwrap().push(line.to_owned());
            })
        });
        let running = Running {
            stop,
            thread: Some(thread),
            lines,
            ledger: self.root().join(LEDGER_FILE),
        };
        // The watcher has scanned the inbox once it says so in the ledger.
        running.wait_log("watching");
        running
    }
}

/// A watcher running in this process.
struct Running {
    stop: Stop,
    thread: Option<JoinHandle<anyhow::Result<Report>>>,
    lines: Arc<Mutex<Vec<String>>>,
    ledger: PathBuf,
}

impl Running {
    fn log(&self) -> String {
        self.lines.lock().unwrap().join("\n")
    }

    /// Log lines holding `needle`.
    fn count(&self, needle: &str) -> usize {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .filter(|l| l.contains(needle))
            .count()
    }

    fn ledger(&self) -> Ledger {
        match fs::read_to_string(&self.ledger) {
            Ok(t) => Ledger::parse(&t, &self.ledger).unwrap(),
            Err(_) => Ledger::default(),
        }
    }

    /// Waits until `ok` holds for the ledger; fails with the log after [`PATIENCE`].
    fn wait(&self, what: &str, ok: impl Fn(&Ledger) -> bool) -> Ledger {
        let t = Instant::now();
        loop {
            let l = self.ledger();
            if ok(&l) {
                return l;
            }
            let finished = self.thread.as_ref().is_some_and(JoinHandle::is_finished);
            assert!(
                !finished && t.elapsed() < PATIENCE,
                "gave up waiting for {what}{}; log:\n{}",
                if finished {
                    " (the watcher returned)"
                } else {
                    ""
                },
                self.log()
            );
            sleep(STEP);
        }
    }

    fn wait_log(&self, needle: &str) {
        let t = Instant::now();
        while self.count(needle) == 0 {
            assert!(
                t.elapsed() < PATIENCE,
                "no log line with {needle:?}; log:\n{}",
                self.log()
            );
            sleep(STEP);
        }
    }

    fn end(mut self, abandon: bool) -> (Report, String) {
        if abandon {
            self.stop.abandon();
        } else {
            self.stop.finish();
        }
        let report = self
            .thread
            .take()
            .unwrap()
            .join()
            .expect("the watcher does not panic")
            .expect("the watcher stops without an error");
        (report, self.log())
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(t) = self.thread.take() {
            self.stop.abandon();
            let _ = t.join();
        }
    }
}

fn done(l: &Ledger, name: &str) -> usize {
    l.runs_of(name)
        .filter(|r| r.outcome == Outcome::Done)
        .count()
}

fn runs(l: &Ledger, name: &str) -> usize {
    l.runs_of(name).count()
}

/// Asserts ROOT holds no half-written session folder.
fn no_partials(root: &Path) {
    let partial: Vec<String> = fs::read_dir(root)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial-"))
        .collect();
    assert!(partial.is_empty(), "half-written folders left: {partial:?}");
}

/// Asserts `NAME.sumie` in ROOT is a whole session.
fn whole_session(root: &Path, name: &str) {
    let dir = root.join(format!("{name}.sumie"));
    for f in ["session.json", "registration.json", "elements.json"] {
        assert!(dir.join(f).is_file(), "{} has no {f}", dir.display());
    }
}

#[test]
fn a_video_copied_slowly_in_chunks_is_processed_once_after_it_completes() {
    let place = Place::new();
    let w = place.start(1, None);
    fs::copy(scan(), place.inbox().join("slow.jpg")).unwrap();
    let data = fs::read(video()).unwrap();
    let mut f = fs::File::create(place.inbox().join("slow.mp4")).unwrap();
    for (i, chunk) in data.chunks(64 * 1024).enumerate() {
        f.write_all(chunk).unwrap();
        f.flush().unwrap();
        sleep(Duration::from_millis(50));
        if i == 4 {
            // The writer stalls for longer than the settle time with the file still open:
            // unchanged is not enough, it must be closed too.
            sleep(Duration::from_millis(250));
            sleep(Duration::from_millis(250));
            let l = w.ledger();
            assert!(
                runs(&l, "slow") == 0 && l.queue.is_empty() && l.running.is_empty(),
                "taken while still open: {l:?}"
            );
            assert_eq!(w.count("queued slow"), 0, "{}", w.log());
        }
    }
    drop(f);
    let l = w.wait("slow to be done", |l| done(l, "slow") >= 1);
    let run = l.latest("slow").unwrap();
    assert_eq!(
        run.identity.video.size,
        data.len() as u64,
        "processed the whole file"
    );
    // Nothing more happens to it.
    sleep(SETTLE);
    sleep(SETTLE);
    let (report, log) = w.end(false);
    assert_eq!(runs(&place.ledger(), "slow"), 1, "{log}");
    assert_eq!(report.done, 1);
    assert_eq!(log.matches("started slow").count(), 1, "{log}");
    whole_session(&place.root(), "slow");
}

#[test]
fn two_captures_arriving_together_are_each_processed_once() {
    let place = Place::new();
    let w = place.start(2, None);
    // One as a same-stem pair, one as a folder holding a video and a scan.
    place.drop_capture("pair");
    let folder = place.inbox().join("folder");
    fs::create_dir_all(&folder).unwrap();
    fs::copy(video(), folder.join("capture.mp4")).unwrap();
    fs::copy(scan(), folder.join("scan.jpg")).unwrap();
    w.wait("both to be done", |l| {
        done(l, "pair") >= 1 && done(l, "folder") >= 1
    });
    let (report, log) = w.end(false);
    let l = place.ledger();
    assert_eq!((runs(&l, "pair"), runs(&l, "folder")), (1, 1), "{log}");
    assert_eq!(l.runs.len(), 2, "no other capture: {:?}", l.runs);
    assert_eq!(report.done, 2);
    assert_eq!(
        l.latest("folder").unwrap().identity.video.file,
        "folder/capture.mp4"
    );
    whole_session(&place.root(), "pair");
    whole_session(&place.root(), "folder");
    let states: Vec<_> = catalog(&place.root())
        .unwrap()
        .into_iter()
        .map(|s| (s.name, s.state))
        .collect();
    assert_eq!(
        states,
        [
            // Accepted as proposed and exported by the watcher: no curator's decision yet.
            ("folder".to_owned(), SessionState::Auto),
            ("pair".to_owned(), SessionState::Auto)
        ]
    );
}

#[test]
fn a_capture_whose_scan_arrives_later_waits_for_it_and_a_changed_scan_is_a_new_run() {
    let place = Place::new();
    let w = place.start(1, None);
    fs::copy(video(), place.inbox().join("late.mp4")).unwrap();
    w.wait_log("waiting late");
    sleep(SETTLE);
    assert_eq!(runs(&w.ledger(), "late"), 0);
    fs::copy(scan(), place.inbox().join("late.jpg")).unwrap();
    let first = w.wait("late to be done", |l| done(l, "late") >= 1);
    let first_scan = first.latest("late").unwrap().identity.scan.clone();
    // The scan is copied again (a rescan, say): same name, new time, so a new run.
    fs::copy(scan(), place.inbox().join("late.jpg")).unwrap();
    let l = w.wait("the second run", |l| done(l, "late") >= 2);
    let (_, log) = w.end(false);
    assert_eq!(runs(&l, "late"), 2, "{log}");
    let second = l.latest("late").unwrap();
    assert_eq!(second.run, 2);
    assert_ne!(second.identity.scan.mtime_ns, first_scan.mtime_ns);
    assert_eq!(second.identity.scan.head_blake3, first_scan.head_blake3);
    assert_eq!(log.matches("changed late").count(), 1, "{log}");
    assert_eq!(
        log.matches("the session it replaced is kept as late.sumie.previous")
            .count(),
        1,
        "the second run's done line says where the first session went: {log}"
    );
    whole_session(&place.root(), "late");
    assert!(
        place
            .root()
            .join("late.sumie.previous/session.json")
            .is_file(),
        "the first run's session is kept"
    );
}

#[test]
fn a_restart_mid_queue_resumes_and_never_redoes_a_finished_capture() {
    let place = Place::new();
    let names = ["q1", "q2", "q3"];
    // Already in the inbox when the watcher starts.
    for n in names {
        place.drop_capture(n);
    }
    let w = place.start(1, None);
    w.wait("a first capture to be done", |l| {
        names.iter().any(|n| done(l, n) >= 1)
    });
    // Stop now: the running job is abandoned, the rest of the queue waits.
    let (first_report, first_log) = w.end(true);
    let before = place.ledger();
    let finished: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| done(&before, n) == 1)
        .collect();
    assert!(
        !finished.is_empty() && finished.len() < names.len(),
        "stopped mid-queue: {first_log}"
    );
    assert!(before.running.is_empty() && before.watcher.is_none());
    no_partials(&place.root());
    for n in names.iter().filter(|n| !finished.contains(n)) {
        assert!(
            !place.root().join(format!("{n}.sumie")).exists(),
            "{n} has a session but no finished run: {first_log}"
        );
    }
    assert_eq!(first_report.done, finished.len());

    let w = place.start(1, None);
    let after = w.wait("every capture to be done", |l| {
        names.iter().all(|n| done(l, n) >= 1)
    });
    let (_, log) = w.end(false);
    for n in names {
        assert_eq!(done(&after, n), 1, "{n} done once: {log}");
        whole_session(&place.root(), n);
    }
    for n in &finished {
        assert_eq!(runs(&after, n), 1, "{n} was not run again: {log}");
        assert!(log.contains(&format!("skipped {n}")), "{log}");
    }
    no_partials(&place.root());
}

#[test]
fn a_corrupt_video_is_reported_and_the_watcher_keeps_going() {
    let place = Place::new();
    // Things to ignore: a partial copy, dot-files, a temporary file.
    fs::copy(video(), place.inbox().join("skip.mp4.part")).unwrap();
    fs::copy(scan(), place.inbox().join("skip.jpg")).unwrap();
    fs::copy(video(), place.inbox().join(".hidden.mp4")).unwrap();
    fs::copy(scan(), place.inbox().join(".hidden.jpg")).unwrap();
    fs::copy(video(), place.inbox().join("temp.mp4.tmp")).unwrap();
    fs::copy(scan(), place.inbox().join("temp.jpg")).unwrap();
    let w = place.start(1, None);
    let noise: Vec<u8> = (0..300_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    fs::write(place.inbox().join("bad.mp4"), noise).unwrap();
    fs::copy(scan(), place.inbox().join("bad.jpg")).unwrap();
    let l = w.wait("bad to fail", |l| {
        l.latest("bad")
            .is_some_and(|r| r.outcome == Outcome::Failed)
    });
    let why = l.latest("bad").unwrap().error.clone().unwrap();
    assert!(why.contains("bad.mp4"), "{why}");
    let text = fs::read_to_string(place.root().join("bad.error.txt")).unwrap();
    assert!(text.contains(&why) && text.contains("bad.mp4"), "{text}");
    assert!(!place.root().join("bad.sumie").exists());
    // Still watching: the next capture is processed.
    place.drop_capture("good");
    w.wait("good to be done", |l| done(l, "good") >= 1);
    let (report, log) = w.end(false);
    assert_eq!((report.done, report.failed), (1, 1), "{log}");
    let l = place.ledger();
    assert_eq!(runs(&l, "bad"), 1, "a bad capture is not retried: {log}");
    let names: Vec<&str> = l.runs.iter().map(|r| r.capture.as_str()).collect();
    assert_eq!(names, ["bad", "good"], "nothing ignored was run: {log}");
    let rows = catalog(&place.root()).unwrap();
    let bad = rows.iter().find(|r| r.name == "bad").unwrap();
    assert_eq!(bad.state, SessionState::Failed);
    assert!(bad.error.as_deref().unwrap().contains("bad.mp4"));
}

#[test]
fn captures_renamed_into_the_inbox_are_processed_once() {
    let place = Place::new();
    let w = place.start(1, None);
    // Moved in from elsewhere on the same file system, as rsync and many copy tools finish.
    let staging = place.staging();
    fs::copy(video(), staging.join("moved.mp4")).unwrap();
    fs::copy(scan(), staging.join("moved.jpg")).unwrap();
    fs::rename(staging.join("moved.mp4"), place.inbox().join("moved.mp4")).unwrap();
    fs::rename(staging.join("moved.jpg"), place.inbox().join("moved.jpg")).unwrap();
    // Written as .part inside the inbox, then renamed.
    fs::copy(video(), place.inbox().join("inplace.mp4.part")).unwrap();
    fs::copy(scan(), place.inbox().join("inplace.jpg.part")).unwrap();
    fs::rename(
        place.inbox().join("inplace.mp4.part"),
        place.inbox().join("inplace.mp4"),
    )
    .unwrap();
    fs::rename(
        place.inbox().join("inplace.jpg.part"),
        place.inbox().join("inplace.jpg"),
    )
    .unwrap();
    w.wait("both to be done", |l| {
        done(l, "moved") >= 1 && done(l, "inplace") >= 1
    });
    sleep(SETTLE);
    let (_, log) = w.end(false);
    let l = place.ledger();
    assert_eq!(l.runs.len(), 2, "{log}");
    assert_eq!(
        l.latest("inplace").unwrap().identity.video.file,
        "inplace.mp4"
    );
    whole_session(&place.root(), "moved");
    whole_session(&place.root(), "inplace");
}

#[test]
fn a_capture_whose_times_are_set_after_the_copy_is_processed_once() {
    let place = Place::new();
    let w = place.start(1, None);
    fs::copy(video(), place.inbox().join("kept.mp4")).unwrap();
    w.wait_log("seen kept.mp4");
    // As `scp -p` does: the time is set on the path after the file was closed, which is a
    // metadata change and no close; the watcher must not wait for another close.
    let touched = Command::new("touch")
        .args(["-d", "@1577880000"])
        .arg(place.inbox().join("kept.mp4"))
        .status()
        .unwrap();
    assert!(touched.success());
    fs::copy(scan(), place.inbox().join("kept.jpg")).unwrap();
    let l = w.wait("kept to be done", |l| done(l, "kept") >= 1);
    let (_, log) = w.end(false);
    let run = l.latest("kept").unwrap();
    assert_eq!(
        run.identity.video.mtime_ns,
        1_577_880_000 * 1_000_000_000,
        "{log}"
    );
    assert_eq!(runs(&place.ledger(), "kept"), 1, "{log}");
}

#[test]
fn polling_finds_a_capture_copied_slowly_and_processes_it_once() {
    let place = Place::new();
    let w = place.start(1, Some(Duration::from_millis(100)));
    assert!(w.log().contains("polling every 0.1 s"), "{}", w.log());
    fs::copy(scan(), place.inbox().join("polled.jpg")).unwrap();
    let data = fs::read(video()).unwrap();
    let mut f = fs::File::create(place.inbox().join("polled.mp4")).unwrap();
    for chunk in data.chunks(128 * 1024) {
        f.write_all(chunk).unwrap();
        f.flush().unwrap();
        // Shorter than the settle time: polling alone must not take it early.
        sleep(Duration::from_millis(100));
    }
    drop(f);
    let l = w.wait("polled to be done", |l| done(l, "polled") >= 1);
    assert_eq!(
        l.latest("polled").unwrap().identity.video.size,
        data.len() as u64
    );
    sleep(SETTLE);
    let (_, log) = w.end(false);
    assert_eq!(runs(&place.ledger(), "polled"), 1, "{log}");
    whole_session(&place.root(), "polled");
}

/// `sumie watch INBOX --out ROOT --settle 0.3` as a child process, its stderr piped.
fn spawn_watch(place: &Place) -> std::process::Child {
    spawn_watch_settling(place, "0.3")
}

/// `sumie watch INBOX --out ROOT --settle SECS` as a child process, its stderr piped.
fn spawn_watch_settling(place: &Place, secs: &str) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_sumie"))
        .arg("watch")
        .arg(place.inbox())
        .arg("--out")
        .arg(place.root())
        .arg(format!("--settle={secs}"))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until `sumie watch --status ROOT` prints a text for which `ok` holds; the text.
fn wait_status(root: &Path, what: &str, ok: impl Fn(&str) -> bool) -> String {
    let t = Instant::now();
    loop {
        let text = if root.join(LEDGER_FILE).is_file() {
            status_of(root)
        } else {
            String::new()
        };
        if ok(&text) {
            return text;
        }
        assert!(
            t.elapsed() < PATIENCE,
            "gave up waiting for {what}; last status:\n{text}"
        );
        sleep(STEP);
    }
}

/// The line of `text` that starts with `prefix`, if any.
fn line_starting<'t>(text: &'t str, prefix: &str) -> Option<&'t str> {
    text.lines().find(|l| l.starts_with(prefix))
}

#[test]
fn watch_status_lists_a_capture_waiting_for_its_scan_and_one_still_being_written() {
    // The repro of issue 13's item 8: a lone capture.mp4 showed only in the event log.
    let place = Place::new();
    let child = spawn_watch(&place);
    wait_status(&place.root(), "the watcher to start", |t| {
        t.contains("watcher: running")
    });
    fs::copy(video(), place.inbox().join("capture.mp4")).unwrap();
    // Written and held open, as a copy in progress: no close, so never complete.
    let mut open = fs::File::create(place.inbox().join("b.mp4")).unwrap();
    open.write_all(&[0u8; 4096]).unwrap();
    open.flush().unwrap();
    let text = wait_status(&place.root(), "both captures in the status", |t| {
        line_starting(t, "waiting: capture").is_some() && line_starting(t, "settling: b").is_some()
    });
    assert_eq!(
        line_starting(&text, "waiting: capture"),
        Some("waiting: capture (has video capture.mp4, needs its scan capture.png, .jpg or .tif)"),
        "{text}"
    );
    assert_eq!(
        line_starting(&text, "settling: b"),
        Some("settling: b (b.mp4 still being written; then needs its scan)"),
        "{text}"
    );
    assert!(text.contains("queued: 0 (none)"), "{text}");
    drop(open);
    signal(&child, "-TERM");
    let (status, stderr) = exited(child, Duration::from_secs(20));
    assert!(status.success(), "{status}: {stderr}");
    // A stopped watcher watches nothing: its status lists no pending captures.
    let text = status_of(&place.root());
    assert!(
        line_starting(&text, "waiting:").is_none() && line_starting(&text, "settling:").is_none(),
        "{text}"
    );
}

#[test]
fn watch_status_says_when_a_settling_capture_will_be_ready() {
    let place = Place::new();
    // A long settle time, so the capture is still settling whenever the status is read.
    let child = spawn_watch_settling(&place, "60");
    wait_status(&place.root(), "the watcher to start", |t| {
        t.contains("watcher: running")
    });
    place.drop_capture("slow");
    // Once both files are written (a status read while slow.jpg is still being copied says
    // so instead, and gives no time yet).
    let text = wait_status(&place.root(), "slow to be settling", |t| {
        line_starting(t, "settling: slow").is_some_and(|l| l.contains("ready in ~"))
    });
    let line = line_starting(&text, "settling: slow").unwrap();
    assert!(
        line.starts_with("settling: slow (slow.jpg, slow.mp4 not settled yet, ready in ~"),
        "{line}"
    );
    let secs: u64 = line
        .rsplit("ready in ~")
        .next()
        .and_then(|r| r.strip_suffix(" s)"))
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no time in {line:?}"));
    // Copied just now with a 60 s settle time: at most 60 s left (and some, given a busy machine).
    assert!((1..=60).contains(&secs), "{line}");
    signal(&child, "-TERM");
    let (status, stderr) = exited(child, Duration::from_secs(20));
    assert!(status.success(), "{status}: {stderr}");
    assert_eq!(runs(&place.ledger(), "slow"), 0, "{stderr}");
}

#[test]
fn a_changed_capture_says_truly_what_becomes_of_its_old_session() {
    let place = Place::new();
    let noise: Vec<u8> = (0..300_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    fs::write(place.inbox().join("bad.mp4"), &noise).unwrap();
    fs::copy(scan(), place.inbox().join("bad.jpg")).unwrap();
    let child = spawn_watch(&place);
    let outcomes = |l: &Ledger| l.runs_of("bad").map(|r| r.outcome).collect::<Vec<_>>();
    let wait_runs = |n: usize| {
        let t = Instant::now();
        while outcomes(&place.ledger()).len() < n {
            assert!(t.elapsed() < PATIENCE, "run {n} of bad never ended");
            sleep(STEP);
        }
    };
    wait_runs(1);
    // Run 1 failed and wrote nothing; the good video replaces the bad one.
    fs::copy(video(), place.inbox().join("bad.mp4")).unwrap();
    wait_runs(2);
    // Run 2 wrote a session; a bad video again makes run 3, which fails.
    fs::write(place.inbox().join("bad.mp4"), &noise).unwrap();
    wait_runs(3);
    signal(&child, "-TERM");
    let (status, stderr) = exited(child, Duration::from_secs(20));
    assert!(status.success(), "{status}: {stderr}");
    assert_eq!(
        outcomes(&place.ledger()),
        [Outcome::Failed, Outcome::Done, Outcome::Failed],
        "{stderr}"
    );
    let lines = |prefix: &str| -> Vec<&str> {
        stderr
            .lines()
            .filter_map(|l| l.find(prefix).map(|i| &l[i..]))
            .collect()
    };
    let changed = lines("changed bad:");
    assert_eq!(changed.len(), 2, "{stderr}");
    // After the failed run 1 there was no session: none is promised to be kept.
    assert!(
        changed[0].contains("differ from run 1 (failed)")
            && changed[0].ends_with("there is no session bad.sumie to keep")
            && !changed[0].contains(".previous"),
        "{}",
        changed[0]
    );
    let done = lines("done bad:");
    assert!(
        done.len() == 1 && !done[0].contains("kept as"),
        "nothing was replaced: {done:?}"
    );
    // Before run 3, run 2's session was there; the failure left it where it was.
    assert!(
        changed[1].contains("differ from run 2 (done)")
            && changed[1]
                .contains("bad.sumie stays as it is until the new session is written whole"),
        "{}",
        changed[1]
    );
    let failed = lines("failed bad:");
    assert_eq!(failed.len(), 2, "{stderr}");
    assert!(
        !failed[0].contains("left as it was")
            && failed[1].ends_with("the earlier session bad.sumie is left as it was"),
        "{failed:?}"
    );
    whole_session(&place.root(), "bad");
    assert!(
        !place.root().join("bad.sumie.previous").exists(),
        "no session was ever replaced"
    );
}

fn signal(child: &std::process::Child, sig: &str) {
    let sent = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
}

/// What `sumie watch --status ROOT` prints (it must succeed).
fn status_of(root: &Path) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_sumie"))
        .args(["watch", "--status"])
        .arg(root)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Waits for `child` to exit (at most `within`); its status and stderr.
fn exited(mut child: std::process::Child, within: Duration) -> (std::process::ExitStatus, String) {
    let t = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > within {
            let _ = child.kill();
            let mut stderr = String::new();
            let _ = std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr);
            panic!("still running {within:?} after the signal; stderr:\n{stderr}");
        }
        sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    (status, stderr)
}

#[test]
fn the_binary_stops_at_the_jobs_next_step_on_the_first_sigterm_and_resumes_it_later() {
    let place = Place::new();
    place.drop_capture("term");
    let child = spawn_watch(&place);
    let t = Instant::now();
    while !place.ledger().running.contains(&"term".to_owned()) {
        assert!(t.elapsed() < PATIENCE, "the job never started");
        sleep(Duration::from_millis(10));
    }
    signal(&child, "-TERM");
    // The running job is abandoned at its next progress step (a frame), not finished: the
    // bound is loose only because the machine may be busy.
    let (status, stderr) = exited(child, Duration::from_secs(20));
    assert!(status.success(), "{status}: {stderr}");
    assert!(stderr.contains("stopping now: abandoning term"), "{stderr}");
    assert!(
        stderr.contains("stopped: 0 done, 0 failed, 1 abandoned"),
        "{stderr}"
    );
    let l = place.ledger();
    assert_eq!(
        l.latest("term").map(|r| r.outcome),
        Some(Outcome::Abandoned)
    );
    assert!(
        l.running.is_empty() && l.jobs.is_empty() && l.watcher.is_none(),
        "{l:?}"
    );
    no_partials(&place.root());
    assert!(
        !place.root().join("term.sumie").exists(),
        "nothing half-written"
    );

    let text = status_of(&place.root());
    for needle in [
        "watcher: not running",
        "captures: 0 done, 0 failed, 1 abandoned (1 run)",
        "abandoned term",
    ] {
        assert!(text.contains(needle), "{needle:?} not in:\n{text}");
    }

    // The next watcher resumes it.
    let w = place.start(1, None);
    let l = w.wait("term to be done", |l| done(l, "term") >= 1);
    let (_, log) = w.end(false);
    assert!(log.contains("resumed term"), "{log}");
    assert_eq!(runs(&l, "term"), 2, "{log}");
    whole_session(&place.root(), "term");
    // The watcher accepted and exported it: a session of the "auto" state.
    let text = status_of(&place.root());
    assert!(
        text.contains("sessions: 0 new, 1 auto, 0 reviewed, 0 exported, 0 failed"),
        "{text}"
    );
}

#[test]
fn a_named_pipe_in_the_inbox_is_ignored_once_and_never_blocks_the_watcher() {
    // The repro of issue 15: a FIFO where a video should be, beside a good capture.
    let place = Place::new();
    let fifo = Command::new("mkfifo")
        .arg(place.inbox().join("a.mp4"))
        .status()
        .unwrap();
    assert!(fifo.success());
    fs::copy(scan(), place.inbox().join("a.jpg")).unwrap();
    place.drop_capture("b");
    // A dangling and a looping symlink are refused too; a symlink to a real file is fine.
    std::os::unix::fs::symlink(
        place.tmp.path().join("nowhere.mp4"),
        place.inbox().join("c.mp4"),
    )
    .unwrap();
    fs::copy(scan(), place.inbox().join("c.jpg")).unwrap();
    std::os::unix::fs::symlink(place.inbox().join("d.mp4"), place.inbox().join("d.mp4")).unwrap();
    let outside = place.staging().join("elsewhere.mp4");
    fs::copy(video(), &outside).unwrap();
    std::os::unix::fs::symlink(&outside, place.inbox().join("e.mp4")).unwrap();
    fs::copy(scan(), place.inbox().join("e.jpg")).unwrap();
    let child = spawn_watch(&place);
    let t = Instant::now();
    while !(done(&place.ledger(), "b") >= 1 && done(&place.ledger(), "e") >= 1) {
        assert!(t.elapsed() < PATIENCE, "b and e were never processed");
        sleep(STEP);
    }
    // Rescans and ticks look at the pipe again; it is still said only once.
    sleep(SETTLE * 3);
    signal(&child, "-TERM");
    let (status, stderr) = exited(child, Duration::from_secs(20));
    assert!(status.success(), "{status}: {stderr}");
    for (path, what) in [
        ("a.mp4", "a named pipe"),
        ("c.mp4", "a symlink to nothing"),
        ("d.mp4", "a symlink that loops"),
    ] {
        let line = format!("ignored {path}: {what}");
        assert_eq!(
            stderr.matches(&line).count(),
            1,
            "{line:?} once in:\n{stderr}"
        );
    }
    let l = place.ledger();
    assert_eq!(l.runs.len(), 2, "only b and e ran: {:?}", l.runs);
    assert!(
        stderr.contains("waiting a: its scan is complete"),
        "{stderr}"
    );
    whole_session(&place.root(), "e");
}

/// Starts two watchers on one inbox and ROOT at once: exactly one keeps running, the other
/// says the lock stopped it. The one running.
fn start_twins(place: &Place) -> std::process::Child {
    let (mut a, mut b) = (spawn_watch(place), spawn_watch(place));
    let t = Instant::now();
    loop {
        let (ea, eb) = (a.try_wait().unwrap(), b.try_wait().unwrap());
        let (running, refused) = match (ea, eb) {
            (None, None) => {
                assert!(t.elapsed() < PATIENCE, "neither twin stopped");
                sleep(STEP);
                continue;
            }
            (Some(s), None) => (b, (a, s)),
            (None, Some(s)) => (a, (b, s)),
            (Some(_), Some(_)) => panic!("both twins stopped"),
        };
        let (mut child, status) = refused;
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        assert!(!status.success(), "{err}");
        assert!(err.contains("is in use by another sumie watch"), "{err}");
        return running;
    }
}

#[test]
fn a_watcher_killed_with_sigkill_again_and_again_processes_every_capture_exactly_once() {
    let place = Place::new();
    let names: Vec<String> = (0..6).map(|i| format!("k{i}")).collect();
    for n in &names {
        place.drop_capture(n);
    }
    let mut child = start_twins(&place);
    // Moments chosen to land in different steps of the jobs (decoding, writing, exporting).
    for ms in [1_700, 2_900, 1_100, 3_700, 2_300] {
        sleep(Duration::from_millis(ms));
        signal(&child, "-KILL");
        child.wait().unwrap();
        let path = place.root().join(LEDGER_FILE);
        let text = fs::read_to_string(&path).unwrap();
        Ledger::parse(&text, &path).expect("the ledger is whole after a kill -9");
        child = start_twins(&place);
    }
    let t = Instant::now();
    while !names.iter().all(|n| done(&place.ledger(), n) >= 1) {
        assert!(
            t.elapsed() < PATIENCE,
            "not every capture was processed: {:?}",
            place.ledger().runs
        );
        sleep(STEP);
    }
    signal(&child, "-TERM");
    let (status, stderr) = exited(child, Duration::from_secs(20));
    assert!(status.success(), "{stderr}");
    let l = place.ledger();
    for n in &names {
        assert_eq!(
            done(&l, n),
            1,
            "{n} done exactly once: {:?}",
            l.runs_of(n).collect::<Vec<_>>()
        );
        whole_session(&place.root(), n);
        assert!(
            !place.root().join(format!("{n}.sumie.previous")).exists(),
            "{n}'s session was written twice"
        );
    }
    let leftovers: Vec<String> = fs::read_dir(place.root())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && n != ".sumie-watch.lock")
        .collect();
    assert!(
        leftovers.is_empty(),
        "half-written leftovers: {leftovers:?}"
    );
}

#[test]
fn a_second_watcher_on_the_same_root_refuses_to_start_and_says_who_holds_it() {
    let place = Place::new();
    let w = place.start(1, None);
    let second = Command::new(env!("CARGO_BIN_EXE_sumie"))
        .arg("watch")
        .arg(place.inbox())
        .arg("--out")
        .arg(place.root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "{stderr}");
    for needle in [
        "is in use by another sumie watch",
        &format!("pid {}", std::process::id()),
        "since ",
        "another --out",
    ] {
        assert!(stderr.contains(needle), "{needle:?} not in {stderr}");
    }
    // The first one is untouched by it and still works.
    place.drop_capture("one");
    let l = w.wait("one to be done", |l| done(l, "one") >= 1);
    let (_, log) = w.end(false);
    assert_eq!(runs(&l, "one"), 1, "{log}");
    assert_eq!(log.matches("started one").count(), 1, "{log}");
}
