//! `sumie watch`: the imperative loop of capture-machine mode. It turns file-system events
//! (notify, debounced; or polling) into observations for [`crate::watch::inbox`], asks
//! [`crate::watch::ledger`] whether a ready capture is new, runs [`auto::process`] on a queue of
//! worker threads, and keeps the ledger file, the error files and the log. The decisions live
//! in the pure modules; this file only moves data between them and the world.

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write as _;
use std::fs;
use std::io::Read;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use notify::event::{AccessKind, AccessMode, ModifyKind, RenameMode};
use notify::{EventKind, EventKindMask, RecursiveMode};
use notify_debouncer_full::{DebounceEventResult, DebouncedEvent, new_debouncer_opt};

use crate::pipeline::Params;
use crate::runtime::auto::{self, Summary};
use crate::runtime::catalog::{self, SessionState};
use crate::runtime::session;
use crate::watch::inbox::{Capture, Change, Inbox, Observed, Seen, Stat, classify};
use crate::watch::ledger::{
    FileIdentity, Identity, LEDGER_FILE, Ledger, Outcome, Run, Verdict, WatcherInfo, utc,
};

/// The lock file that keeps two watchers from sharing a ROOT.
const LOCK_FILE: &str = ".sumie-watch.pid";
/// How much of each file the identity hashes.
const HEAD_BYTES: u64 = 1 << 20;

/// What `sumie watch` is told.
#[derive(Clone, Debug)]
pub struct Options {
    /// The folder captures are copied into.
    pub inbox: PathBuf,
    /// Where sessions, error files and the ledger go (may be the inbox itself).
    pub root: PathBuf,
    /// How long a closed file must keep its size and time before it counts as complete.
    pub settle: Duration,
    /// Captures processed at once.
    pub jobs: usize,
    /// Poll at this interval instead of file-system events (network shares).
    pub poll: Option<Duration>,
    pub params: Params,
}

/// Asks a running [`watch`] to stop: first to finish the jobs it is running, then (asked
/// again, or with [`Stop::abandon`]) to abandon them. Clones share the request.
#[derive(Clone, Debug, Default)]
pub struct Stop(Arc<AtomicU8>);

impl Stop {
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Take no new job; finish the running ones, then return.
    pub fn finish(&self) {
        self.0.fetch_max(1, Ordering::SeqCst);
    }

    /// Abandon the running jobs at their next progress step (nothing is left half-written:
    /// the session folder is renamed into place only once complete), then return.
    pub fn abandon(&self) {
        self.0.fetch_max(2, Ordering::SeqCst);
    }

    /// One more request (a signal): 1 finishes, 2 abandons, 3 and more mean "now".
    #[allow(clippy::must_use_candidate)] // a signal handler calls it for its effect
    pub fn escalate(&self) -> u8 {
        self.0.fetch_add(1, Ordering::SeqCst).saturating_add(1)
    }

    fn level(&self) -> u8 {
        self.0.load(Ordering::SeqCst)
    }
}

/// What one [`watch`] call did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Report {
    pub done: usize,
    pub failed: usize,
    pub abandoned: usize,
}

/// A job handed to a worker.
struct Job {
    name: String,
    run: u32,
    video: PathBuf,
    scan: PathBuf,
    out: PathBuf,
    identity: Identity,
    started: u64,
}

/// How a job ended.
#[derive(Debug)]
enum JobResult {
    Done(Summary),
    Failed(String),
    Abandoned,
}

/// The unwinding payload that abandons a job from inside its progress callback.
struct Abandoned;

enum Msg {
    Fs(Vec<DebouncedEvent>),
    FsErrors(Vec<notify::Error>),
    Finished(Box<Job>, JobResult, f64),
}

/// A capture waiting for a worker.
struct Queued {
    capture: Capture,
    identity: Identity,
}

/// Runs `f` as one job: an error or a panic becomes [`JobResult::Failed`] (the watcher never
/// dies of one capture), and the [`Abandoned`] payload becomes [`JobResult::Abandoned`].
fn run_job(f: impl FnOnce() -> Result<Summary>) -> JobResult {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(s)) => JobResult::Done(s),
        Ok(Err(e)) => JobResult::Failed(format!("{e:#}")),
        Err(p) if p.is::<Abandoned>() => JobResult::Abandoned,
        Err(p) => {
            let why = p
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "no message".into());
            JobResult::Failed(format!(
                "sumie crashed on this capture ({why}); this is a bug in sumie, please report it with the capture"
            ))
        }
    }
}

fn worker(jobs: &Mutex<Receiver<Job>>, tx: &Sender<Msg>, params: &Params, abort: &AtomicBool) {
    loop {
        let job = jobs.lock().unwrap_or_else(PoisonError::into_inner).recv();
        let Ok(job) = job else { return };
        let t = Instant::now();
        let result = run_job(|| {
            auto::process(&job.video, &job.scan, &job.out, params, &mut |_, _, _| {
                if abort.load(Ordering::SeqCst) {
                    resume_unwind(Box::new(Abandoned));
                }
            })
        });
        if tx
            .send(Msg::Finished(
                Box::new(job),
                result,
                t.elapsed().as_secs_f64(),
            ))
            .is_err()
        {
            return;
        }
    }
}

fn unix_now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn stat_of(meta: &fs::Metadata) -> Stat {
    Stat {
        size: meta.len(),
        mtime: meta.modified().unwrap_or(UNIX_EPOCH),
    }
}

/// A file's identity for the ledger: size, time and the hash of its first MiB. A file that
/// can be stat'ed but not read (permissions) gets an empty hash: its job then fails with the
/// reason, recorded like any bad capture.
fn identify(inbox: &Path, rel: &Path) -> Result<(FileIdentity, Stat)> {
    let path = inbox.join(rel);
    let meta = fs::metadata(&path).with_context(|| format!("reading {}", path.display()))?;
    let stat = stat_of(&meta);
    let mut head = Vec::new();
    let hash = match fs::File::open(&path).and_then(|f| f.take(HEAD_BYTES).read_to_end(&mut head)) {
        Ok(_) => blake3::hash(&head).to_hex().to_string(),
        Err(_) => String::new(),
    };
    let mtime_ns = stat
        .mtime
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    Ok((
        FileIdentity {
            file: rel.to_string_lossy().into_owned(),
            size: stat.size,
            mtime_ns,
            head_blake3: hash,
        },
        stat,
    ))
}

/// Whether process `pid` is alive (Linux; elsewhere every pid counts as gone).
fn alive(pid: u32) -> bool {
    cfg!(target_os = "linux") && Path::new(&format!("/proc/{pid}")).exists()
}

/// Holds ROOT for one watcher; removes the lock file when dropped.
struct Lock(PathBuf);

impl Lock {
    fn take(root: &Path) -> Result<Self> {
        let path = root.join(LOCK_FILE);
        if let Ok(text) = fs::read_to_string(&path)
            && let Ok(pid) = text.trim().parse::<u32>()
            && alive(pid)
        {
            bail!(
                "another sumie watch (pid {pid}) is writing to {}; stop it, or choose another --out",
                root.display()
            );
        }
        session::write_atomic(&path, format!("{}\n", std::process::id()).as_bytes())?;
        Ok(Self(path))
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.0);
    }
}

/// Reads ROOT's ledger, or starts one when there is none.
pub fn load_ledger(root: &Path) -> Result<Ledger> {
    let path = root.join(LEDGER_FILE);
    match fs::read_to_string(&path) {
        Ok(text) => Ok(Ledger::parse(&text, &path)?),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Ledger::default()),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// The notify debouncer, kept alive for as long as the loop runs.
enum FsWatch {
    Events(
        notify_debouncer_full::Debouncer<
            notify::RecommendedWatcher,
            notify_debouncer_full::RecommendedCache,
        >,
    ),
    Poll(notify_debouncer_full::Debouncer<notify::PollWatcher, notify_debouncer_full::NoCache>),
}

fn start_fs_watch(
    inbox: &Path,
    settle: Duration,
    poll: Option<Duration>,
    tx: Sender<Msg>,
) -> Result<FsWatch> {
    let handler = move |r: DebounceEventResult| {
        let _ = tx.send(match r {
            Ok(events) => Msg::Fs(events),
            Err(errors) => Msg::FsErrors(errors),
        });
    };
    // Our own settle clock decides completeness; the debouncer only keeps bursts of writes
    // from flooding the loop, so its delay stays a fraction of the settle time.
    let timeout = (settle / 3).clamp(Duration::from_millis(20), Duration::from_secs(1));
    let mut watch = if let Some(interval) = poll {
        let config = notify_debouncer_full::Config::default()
            .with_timeout(timeout)
            .with_notify_config(notify::Config::default().with_poll_interval(interval));
        FsWatch::Poll(new_debouncer_opt(
            config,
            handler,
            notify_debouncer_full::NoCache,
        )?)
    } else {
        let config = notify_debouncer_full::Config::default()
            .with_timeout(timeout)
            .with_notify_config(
                notify::Config::default()
                    .with_event_kinds(EventKindMask::CORE | EventKindMask::ACCESS_CLOSE),
            );
        FsWatch::Events(new_debouncer_opt(
            config,
            handler,
            notify_debouncer_full::RecommendedCache::new(),
        )?)
    };
    match &mut watch {
        FsWatch::Events(d) => d.watch(inbox, RecursiveMode::Recursive)?,
        FsWatch::Poll(d) => d.watch(inbox, RecursiveMode::Recursive)?,
    }
    Ok(watch)
}

/// The loop's state: everything between the file system and the workers.
struct Watcher<'a> {
    opts: &'a Options,
    inbox_dir: PathBuf,
    root: PathBuf,
    inbox: Inbox,
    ledger: Ledger,
    dirty: bool,
    queue: VecDeque<Queued>,
    running: BTreeMap<String, Identity>,
    report: Report,
    log: &'a mut dyn FnMut(&str),
}

impl Watcher<'_> {
    /// One event: a log line (with the time) and an entry in the ledger.
    fn say(&mut self, line: String) {
        let now = unix_now();
        (self.log)(&format!("sumie watch: {} {line}", utc(now)));
        self.ledger.log(now, line);
        self.dirty = true;
    }

    fn save(&mut self) -> Result<()> {
        if self.dirty {
            self.ledger.queue = self.queue.iter().map(|q| q.capture.name.clone()).collect();
            self.ledger.running = self.running.keys().cloned().collect();
            session::write_atomic(
                &self.root.join(LEDGER_FILE),
                self.ledger.to_json().as_bytes(),
            )?;
            self.dirty = false;
        }
        Ok(())
    }

    /// Looks at `rel` on disk and tells the inbox what is there.
    fn look(&mut self, rel: &Path, seen: Seen, now: Instant) {
        let path = self.inbox_dir.join(rel);
        match fs::metadata(&path) {
            Ok(m) if m.is_dir() => {
                // A folder created or moved in: what is already in it will get no event.
                if classify(&rel.join("x.mp4")).is_some() {
                    self.scan_dir(rel, Seen::Found, now);
                }
            }
            Ok(m) => {
                let observed = self.inbox.observe(rel, Some(stat_of(&m)), seen, now);
                if observed == Observed::New {
                    let what = match seen {
                        Seen::Finished => "arrived whole",
                        Seen::Changed => "arriving",
                        Seen::Found => "found",
                    };
                    self.say(format!(
                        "seen {} ({what}, {} bytes)",
                        rel.display(),
                        m.len()
                    ));
                }
            }
            Err(_) => {
                if self.inbox.observe(rel, None, seen, now) == Observed::Removed {
                    self.say(format!("gone {}", rel.display()));
                }
            }
        }
    }

    /// Observes every file in the folder `rel` ("" for the inbox) and, at the top, in its
    /// sub-folders: captures are never deeper.
    fn scan_dir(&mut self, rel: &Path, seen: Seen, now: Instant) {
        let Ok(entries) = fs::read_dir(self.inbox_dir.join(rel)) else {
            return;
        };
        let mut names: Vec<PathBuf> = entries.flatten().map(|e| rel.join(e.file_name())).collect();
        names.sort();
        for p in names {
            let is_dir = fs::metadata(self.inbox_dir.join(&p)).is_ok_and(|m| m.is_dir());
            if is_dir {
                if rel.as_os_str().is_empty() && classify(&p.join("x.mp4")).is_some() {
                    self.scan_dir(&p, seen, now);
                }
            } else if classify(&p).is_some() {
                self.look(&p, seen, now);
            }
        }
    }

    fn rel<'p>(&self, path: &'p Path) -> Option<&'p Path> {
        path.strip_prefix(&self.inbox_dir)
            .ok()
            .filter(|r| !r.as_os_str().is_empty())
    }

    fn on_events(&mut self, events: Vec<DebouncedEvent>, now: Instant) {
        let polling = self.opts.poll.is_some();
        for ev in events {
            if ev.need_rescan() {
                self.say("rescanning the inbox: the file-system events overflowed".into());
                self.scan_dir(Path::new(""), Seen::Found, now);
                continue;
            }
            let mut looks: Vec<(PathBuf, Seen)> = Vec::new();
            let paths: Vec<PathBuf> = ev
                .paths
                .iter()
                .filter_map(|p| self.rel(p).map(Path::to_path_buf))
                .collect();
            match ev.kind {
                EventKind::Access(AccessKind::Close(AccessMode::Write)) => {
                    looks.extend(paths.into_iter().map(|p| (p, Seen::Finished)));
                }
                EventKind::Access(_) => {}
                EventKind::Modify(ModifyKind::Metadata(_)) => {
                    looks.extend(paths.into_iter().map(|p| (p, Seen::Found)));
                }
                EventKind::Modify(ModifyKind::Name(RenameMode::Both)) => {
                    // [from, to]: the source is gone, the destination arrived whole.
                    let n = paths.len();
                    for (i, p) in paths.into_iter().enumerate() {
                        looks.push((
                            p,
                            if i + 1 == n {
                                Seen::Finished
                            } else {
                                Seen::Changed
                            },
                        ));
                    }
                }
                EventKind::Modify(ModifyKind::Name(_)) => {
                    looks.extend(paths.into_iter().map(|p| (p, Seen::Finished)));
                }
                _ => looks.extend(paths.into_iter().map(|p| (p, Seen::Changed))),
            }
            for (p, seen) in looks {
                // Polling sees no closes: stability alone decides there.
                self.look(&p, if polling { Seen::Found } else { seen }, now);
            }
        }
    }

    /// Looks again at files still settling: they may have changed without an event (a write
    /// event, debounced, comes later and reopens the file).
    fn recheck(&mut self, now: Instant) {
        for rel in self.inbox.unsettled(now) {
            self.look(&rel, Seen::Found, now);
        }
    }

    fn on_changes(&mut self, now: Instant) {
        for change in self.inbox.poll(now) {
            match change {
                Change::Ready(c) => self.on_ready(c, now),
                Change::Waiting { name, missing } => {
                    let have = match missing {
                        crate::watch::inbox::Role::Scan => "video",
                        crate::watch::inbox::Role::Video => "scan",
                    };
                    self.say(format!(
                        "waiting {name}: its {have} is complete, its {} is not in the inbox yet",
                        missing.noun()
                    ));
                }
                Change::Ambiguous { name, why } => {
                    self.say(format!("ambiguous {name}: {why}"));
                }
                Change::Withdrawn { name } => {
                    if let Some(i) = self.queue.iter().position(|q| q.capture.name == name) {
                        self.queue.remove(i);
                        self.say(format!(
                            "withdrawn {name}: a file changed or left the inbox before its turn"
                        ));
                    }
                }
            }
        }
    }

    fn on_ready(&mut self, c: Capture, now: Instant) {
        let (video, scan) = match (
            identify(&self.inbox_dir, &c.video),
            identify(&self.inbox_dir, &c.scan),
        ) {
            (Ok(v), Ok(s)) => (v, s),
            (Err(e), _) | (_, Err(e)) => {
                // Gone between the settle and now: its removal event follows.
                self.say(format!("vanished {}: {e:#}", c.name));
                return;
            }
        };
        if video.1 != c.video_stat || scan.1 != c.scan_stat {
            // Changed since it settled: let it settle again.
            self.inbox
                .observe(&c.video, Some(video.1), Seen::Found, now);
            self.inbox.observe(&c.scan, Some(scan.1), Seen::Found, now);
            return;
        }
        let identity = Identity {
            video: video.0,
            scan: scan.0,
        };
        if self.running.get(&c.name) == Some(&identity) {
            return;
        }
        if let Some(q) = self.queue.iter_mut().find(|q| q.capture.name == c.name) {
            q.capture = c;
            q.identity = identity;
            return;
        }
        let files = format!("{} + {}", c.video.display(), c.scan.display());
        match self.ledger.verdict(&c.name, &identity) {
            Verdict::Already { run, outcome } => {
                self.say(format!(
                    "skipped {}: these files were already processed (run {run}, {})",
                    c.name,
                    outcome.noun()
                ));
                return;
            }
            Verdict::Changed { previous } => self.say(format!(
                "changed {}: {files} differ from run {previous}; processing again, the old session is kept as {}.sumie.previous (or .reviewed-N if a curator decided in it)",
                c.name, c.name
            )),
            Verdict::Resumed => self.say(format!(
                "resumed {} ({files}): its last run did not finish",
                c.name
            )),
            Verdict::New => {}
        }
        let name = c.name.clone();
        self.queue.push_back(Queued {
            capture: c,
            identity,
        });
        self.say(format!(
            "queued {name} ({files}); {} waiting",
            self.queue.len()
        ));
    }

    fn dispatch(&mut self, jobs: &Sender<Job>) -> Result<()> {
        while self.running.len() < self.opts.jobs.max(1) {
            // A capture already running waits for its run to end (a changed file).
            let Some(i) = self
                .queue
                .iter()
                .position(|q| !self.running.contains_key(&q.capture.name))
            else {
                break;
            };
            let q = self.queue.remove(i).expect("the index is in the queue");
            let name = q.capture.name.clone();
            let run = self.ledger.next_run(&name);
            let job = Job {
                run,
                video: self.inbox_dir.join(&q.capture.video),
                scan: self.inbox_dir.join(&q.capture.scan),
                out: self.root.join(format!("{name}.sumie")),
                identity: q.identity.clone(),
                started: unix_now(),
                name: name.clone(),
            };
            self.running.insert(name.clone(), q.identity);
            self.say(format!("started {name} (run {run})"));
            jobs.send(job).context("the workers stopped")?;
        }
        Ok(())
    }

    fn on_finished(&mut self, job: Job, result: JobResult, secs: f64) {
        self.running.remove(&job.name);
        let error_file = self.root.join(format!("{}.error.txt", job.name));
        let session_rel = format!("{}.sumie", job.name);
        let mut run = Run {
            capture: job.name.clone(),
            run: job.run,
            identity: job.identity.clone(),
            outcome: Outcome::Done,
            session: None,
            elements: None,
            error: None,
            started: job.started,
            finished: unix_now(),
            secs,
        };
        match result {
            JobResult::Done(s) => {
                run.session = Some(session_rel);
                run.elements = Some(s.elements);
                let _ = fs::remove_file(&error_file);
                self.report.done += 1;
                self.say(format!(
                    "done {}: {} elements in {secs:.1} s, wrote {}",
                    job.name,
                    s.elements,
                    s.out.display()
                ));
            }
            JobResult::Failed(why) => {
                run.outcome = Outcome::Failed;
                let text = format!(
                    "sumie watch could not process the capture {name} (run {n}, {at}).\n\
                     video: {v} ({vs} bytes)\nscan: {s} ({ss} bytes)\n\
                     error: {why}\n\n\
                     Replace the capture's files in the inbox to try again: a changed capture is processed as a new run.\n",
                    name = job.name,
                    n = job.run,
                    at = utc(run.finished),
                    v = job.video.display(),
                    vs = job.identity.video.size,
                    s = job.scan.display(),
                    ss = job.identity.scan.size,
                );
                let wrote = session::write_atomic(&error_file, text.as_bytes());
                self.report.failed += 1;
                let where_ = match wrote {
                    Ok(()) => format!("see {}", error_file.display()),
                    Err(e) => format!("and {e:#}"),
                };
                self.say(format!("failed {}: {why}; {where_}", job.name));
                run.error = Some(why);
            }
            JobResult::Abandoned => {
                run.outcome = Outcome::Abandoned;
                self.report.abandoned += 1;
                self.say(format!(
                    "abandoned {}: stopped before it finished, nothing written; it runs again at the next start",
                    job.name
                ));
            }
        }
        self.ledger.runs.push(run);
    }

    /// Removes half-written session folders that a killed process left in ROOT.
    fn remove_stale_partials(&mut self) {
        let Ok(entries) = fs::read_dir(&self.root) else {
            return;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some((_, pid)) = name.rsplit_once(".partial-") else {
                continue;
            };
            if name.starts_with('.')
                && pid.parse::<u32>().is_ok_and(|p| !alive(p))
                && fs::remove_dir_all(e.path()).is_ok()
            {
                self.say(format!(
                    "removed {}: a half-written session that a stopped process left",
                    e.path().display()
                ));
            }
        }
    }
}

/// Watches `opts.inbox` until `stop` asks it to stop, processing each capture once; `log`
/// gets one line per event. Returns what it did; errors only when it cannot start (no inbox,
/// an unusable ledger, another watcher on ROOT) or cannot write its ledger.
pub fn watch(opts: &Options, stop: &Stop, log: &mut dyn FnMut(&str)) -> Result<Report> {
    if !opts.inbox.is_dir() {
        bail!(
            "the inbox {} is not a folder; create it or name another",
            opts.inbox.display()
        );
    }
    let inbox_dir = fs::canonicalize(&opts.inbox)
        .with_context(|| format!("reading {}", opts.inbox.display()))?;
    fs::create_dir_all(&opts.root).with_context(|| format!("creating {}", opts.root.display()))?;
    let root =
        fs::canonicalize(&opts.root).with_context(|| format!("reading {}", opts.root.display()))?;
    let _lock = Lock::take(&root)?;
    let ledger = load_ledger(&root)?;
    let (tx, rx) = channel::<Msg>();
    let fs_watch = start_fs_watch(&inbox_dir, opts.settle, opts.poll, tx.clone())
        .with_context(|| format!("watching {}", inbox_dir.display()))?;

    let mut w = Watcher {
        opts,
        inbox_dir: inbox_dir.clone(),
        root: root.clone(),
        inbox: Inbox::new(opts.settle),
        ledger,
        dirty: true,
        queue: VecDeque::new(),
        running: BTreeMap::new(),
        report: Report::default(),
        log,
    };
    w.ledger.watcher = Some(WatcherInfo {
        pid: std::process::id(),
        inbox: inbox_dir.display().to_string(),
        started: unix_now(),
        settle_secs: opts.settle.as_secs_f64(),
        jobs: opts.jobs.max(1),
        poll_secs: opts.poll.map(|p| p.as_secs_f64()),
    });
    let mode = opts.poll.map_or_else(
        || "file-system events".to_owned(),
        |p| format!("polling every {:.1} s", p.as_secs_f64()),
    );
    w.say(format!(
        "watching {} into {} (settle {:.1} s, {} job{}, {mode})",
        inbox_dir.display(),
        root.display(),
        opts.settle.as_secs_f64(),
        opts.jobs.max(1),
        if opts.jobs.max(1) == 1 { "" } else { "s" },
    ));
    for name in std::mem::take(&mut w.ledger.running) {
        w.say(format!(
            "interrupted {name}: the last watcher stopped while processing it; it runs again"
        ));
    }
    w.ledger.queue.clear();
    w.remove_stale_partials();
    w.save()?;
    w.scan_dir(Path::new(""), Seen::Found, Instant::now());

    let abort = Arc::new(AtomicBool::new(false));
    let (job_tx, job_rx) = channel::<Job>();
    let job_rx = Arc::new(Mutex::new(job_rx));
    let workers: Vec<_> = (0..opts.jobs.max(1))
        .map(|i| {
            let (job_rx, tx, abort, params) =
                (job_rx.clone(), tx.clone(), abort.clone(), opts.params);
            std::thread::Builder::new()
                .name(format!("sumie-watch-{i}"))
                .spawn(move || worker(&job_rx, &tx, &params, &abort))
                .context("starting a worker")
        })
        .collect::<Result<_>>()?;
    drop(tx);

    let tick = (opts.settle / 4).clamp(Duration::from_millis(10), Duration::from_millis(250));
    let mut stopping = false;
    let mut abandoning = false;
    let result = (|| -> Result<()> {
        loop {
            match rx.recv_timeout(tick) {
                Ok(Msg::Fs(events)) => w.on_events(events, Instant::now()),
                Ok(Msg::FsErrors(errors)) => {
                    for e in errors {
                        w.say(format!("file-system watch error: {e}"));
                    }
                    w.scan_dir(Path::new(""), Seen::Found, Instant::now());
                }
                Ok(Msg::Finished(job, result, secs)) => w.on_finished(*job, result, secs),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => bail!("the watcher's threads stopped"),
            }
            let level = stop.level();
            if level >= 1 && !stopping {
                stopping = true;
                let running: Vec<String> = w.running.keys().cloned().collect();
                w.say(if running.is_empty() {
                    "stopping".to_owned()
                } else {
                    format!(
                        "stopping: finishing {} (stop again to abandon)",
                        running.join(", ")
                    )
                });
            }
            if level >= 2 && !abandoning {
                abandoning = true;
                abort.store(true, Ordering::SeqCst);
                if !w.running.is_empty() {
                    let running: Vec<String> = w.running.keys().cloned().collect();
                    w.say(format!("stopping now: abandoning {}", running.join(", ")));
                }
            }
            if stopping {
                if w.running.is_empty() {
                    break;
                }
            } else {
                if !w.inbox_dir.is_dir() {
                    bail!(
                        "the inbox {} is gone; recreate it and start sumie watch again",
                        w.inbox_dir.display()
                    );
                }
                let now = Instant::now();
                w.recheck(now);
                w.on_changes(now);
                w.dispatch(&job_tx)?;
            }
            w.save()?;
        }
        Ok(())
    })();
    drop(fs_watch);
    drop(job_tx);
    abort.store(true, Ordering::SeqCst);
    for h in workers {
        let _ = h.join();
    }
    // Results that arrived while stopping on an error.
    while let Ok(m) = rx.try_recv() {
        if let Msg::Finished(job, r, secs) = m {
            w.on_finished(*job, r, secs);
        }
    }
    let r = w.report;
    w.say(format!(
        "stopped: {} done, {} failed, {} abandoned in this session; {} still queued",
        r.done,
        r.failed,
        r.abandoned,
        w.queue.len()
    ));
    w.ledger.watcher = None;
    w.running.clear();
    w.dirty = true;
    w.save()?;
    result?;
    Ok(r)
}

/// The text `sumie watch --status ROOT` prints: counts by outcome, the queue, the sessions by
/// state and the last events.
pub fn status(root: &Path) -> Result<String> {
    let ledger_path = root.join(LEDGER_FILE);
    let ledger = if ledger_path.is_file() {
        Some(load_ledger(root)?)
    } else {
        None
    };
    let mut s = String::new();
    let _ = writeln!(s, "sumie watch: {}", root.display());
    match ledger.as_ref().and_then(|l| l.watcher.as_ref()) {
        Some(w) if alive(w.pid) => {
            let mode = w.poll_secs.map_or_else(
                || "file-system events".to_owned(),
                |p| format!("polling every {p:.1} s"),
            );
            let _ = writeln!(
                s,
                "watcher: running (pid {}) since {}, watching {} (settle {:.1} s, {} job{}, {mode})",
                w.pid,
                utc(w.started),
                w.inbox,
                w.settle_secs,
                w.jobs,
                if w.jobs == 1 { "" } else { "s" }
            );
        }
        Some(w) => {
            let _ = writeln!(
                s,
                "watcher: not running (pid {} stopped without closing the ledger)",
                w.pid
            );
        }
        None if ledger.is_some() => {
            let _ = writeln!(s, "watcher: not running");
        }
        None => {
            let _ = writeln!(s, "watcher: none has used this folder (no {LEDGER_FILE})");
        }
    }
    if let Some(l) = &ledger {
        let t = l.tally();
        let _ = writeln!(
            s,
            "captures: {} done, {} failed, {} abandoned ({} run{})",
            t.done,
            t.failed,
            t.abandoned,
            t.runs,
            if t.runs == 1 { "" } else { "s" }
        );
        let list = |v: &[String]| {
            if v.is_empty() {
                "none".to_owned()
            } else {
                v.join(", ")
            }
        };
        let _ = writeln!(s, "running: {}", list(&l.running));
        let _ = writeln!(s, "queued: {} ({})", l.queue.len(), list(&l.queue));
    }
    let sessions = catalog::catalog(root)?;
    let count = |st: SessionState| sessions.iter().filter(|x| x.state == st).count();
    let _ = writeln!(
        s,
        "sessions: {} new, {} reviewed, {} exported, {} failed",
        count(SessionState::New),
        count(SessionState::Reviewed),
        count(SessionState::Exported),
        count(SessionState::Failed)
    );
    for f in sessions.iter().filter(|x| x.state == SessionState::Failed) {
        let _ = writeln!(
            s,
            "  failed {}: {}",
            f.name,
            f.error.as_deref().unwrap_or("(no reason recorded)")
        );
    }
    if let Some(l) = &ledger {
        let _ = writeln!(s, "last events:");
        let first = l.events.len().saturating_sub(10);
        for e in &l.events[first..] {
            let _ = writeln!(s, "  {} {}", utc(e.at), e.line);
        }
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_that_panics_fails_instead_of_killing_the_watcher() {
        let r = run_job(|| panic!("boom"));
        assert!(
            matches!(&r, JobResult::Failed(why) if why.contains("boom") && why.contains("bug")),
            "{r:?}"
        );
    }

    #[test]
    fn a_job_stopped_from_its_progress_callback_is_abandoned() {
        let r = run_job(|| resume_unwind(Box::new(Abandoned)));
        assert!(matches!(r, JobResult::Abandoned), "{r:?}");
    }

    #[test]
    fn a_job_error_keeps_its_whole_context_chain() {
        let r = run_job(|| Err(anyhow::anyhow!("inner").context("outer")));
        assert!(
            matches!(&r, JobResult::Failed(why) if why == "outer: inner"),
            "{r:?}"
        );
    }

    #[test]
    fn stopping_twice_escalates_from_finishing_to_abandoning() {
        let stop = Stop::new();
        assert_eq!(stop.level(), 0);
        assert_eq!(stop.escalate(), 1);
        assert_eq!(stop.clone().escalate(), 2);
        assert_eq!(stop.level(), 2);
        stop.finish();
        assert_eq!(stop.level(), 2, "finishing never lowers an abandon");
    }
}
