//! `sumie watch`: the imperative loop of capture-machine mode. It turns file-system events
//! (notify, debounced; or polling) into observations for [`crate::watch::inbox`], hands ready
//! captures to [`crate::watch::Scheduler`] (which asks the ledger whether they are new), runs
//! [`auto::process`] on worker threads, and keeps the ledger file, the error files and the log.
//! The loop never waits on a file: reading a capture's files (to identify them) happens on a
//! thread of its own, and only regular files are ever opened.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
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

use crate::layout;
use crate::pipeline::Params;
use crate::runtime::auto::{self, Summary};
use crate::runtime::catalog::{self, SessionState};
use crate::runtime::lock::{self, Attempt, Lock, unix_now};
use crate::runtime::session;
use crate::watch::inbox::{
    Capture, Change, Holdup, Inbox, Observed, Role, Seen, Stat, Unusable, classify,
};
use crate::watch::ledger::{
    self, FileIdentity, Identity, LEDGER_FILE, Ledger, Outcome, PendingCapture, PendingState, Run,
    Started, Verdict, WatcherInfo, utc,
};
use crate::watch::scheduler::{Job, Offered, Scheduler, StopLevel};

/// How much of each file the identity hashes.
const HEAD_BYTES: u64 = 1 << 20;
/// Reading a capture's files taking longer than this is worth a line in the log.
const SLOW_READ: Duration = Duration::from_secs(20);
/// How long a stopping watcher waits for its jobs to notice before it leaves without them.
const STOP_GRACE: Duration = Duration::from_secs(30);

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

/// Asks a running [`watch`] to stop (see [`StopLevel`]). Clones share the request.
#[derive(Clone, Debug, Default)]
pub struct Stop(Arc<AtomicU8>);

impl Stop {
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    fn raise(&self, to: impl Fn(StopLevel) -> StopLevel) -> StopLevel {
        let old = self
            .0
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |v| {
                Some(to(StopLevel::from_u8(v)).as_u8())
            })
            .unwrap_or_else(|v| v);
        to(StopLevel::from_u8(old))
    }

    /// Take no new job; finish the running ones, then return.
    pub fn finish(&self) {
        self.raise(|l| l.max(StopLevel::Finishing));
    }

    /// Abandon the running jobs at their next progress step (nothing is left half-written:
    /// the session folder is renamed into place only once complete), then return.
    pub fn abandon(&self) {
        self.raise(|l| l.max(StopLevel::Abandoning));
    }

    /// A signal arrived: the level it leads to ([`StopLevel::after_signal`]).
    #[allow(clippy::must_use_candidate)] // a signal handler calls it for its effect
    pub fn signal(&self) -> StopLevel {
        self.raise(StopLevel::after_signal)
    }

    #[must_use]
    pub fn level(&self) -> StopLevel {
        StopLevel::from_u8(self.0.load(Ordering::SeqCst))
    }
}

/// What one [`watch`] call did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Report {
    pub done: usize,
    pub failed: usize,
    pub abandoned: usize,
}

/// A job as a worker gets it.
struct Work {
    job: Job,
    video: PathBuf,
    scan: PathBuf,
    out: PathBuf,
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

/// Both files of a capture, identified.
type Identified = Result<((FileIdentity, Stat), (FileIdentity, Stat)), String>;

enum Msg {
    Fs(Vec<DebouncedEvent>),
    FsErrors(Vec<notify::Error>),
    Finished(Box<Work>, JobResult, f64),
    Identified(Capture, Identified),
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

fn worker(jobs: &Mutex<Receiver<Work>>, tx: &Sender<Msg>, params: &Params, abort: &AtomicBool) {
    loop {
        let work = jobs.lock().unwrap_or_else(PoisonError::into_inner).recv();
        let Ok(work) = work else { return };
        let t = Instant::now();
        let result = run_job(|| {
            if abort.load(Ordering::SeqCst) {
                resume_unwind(Box::new(Abandoned));
            }
            auto::process(
                &work.video,
                &work.scan,
                &work.out,
                params,
                &mut |_, _, _| {
                    if abort.load(Ordering::SeqCst) {
                        resume_unwind(Box::new(Abandoned));
                    }
                },
            )
        });
        if tx
            .send(Msg::Finished(
                Box::new(work),
                result,
                t.elapsed().as_secs_f64(),
            ))
            .is_err()
        {
            return;
        }
    }
}

/// Now, in milliseconds since the Unix epoch.
fn unix_ms() -> u64 {
    nanos(SystemTime::now()) / 1_000_000
}

fn nanos(t: SystemTime) -> u64 {
    t.duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

fn stat_of(meta: &fs::Metadata) -> Stat {
    Stat {
        size: meta.len(),
        mtime: meta.modified().unwrap_or(UNIX_EPOCH),
    }
}

/// What a path in the inbox holds.
enum Entry {
    File(Stat),
    Dir,
    Unusable(Unusable),
    Gone,
}

/// Looks at `path` without opening it: symlinks are followed, and anything but a regular file
/// or a folder is [`Entry::Unusable`].
fn entry(path: &Path) -> Entry {
    let Ok(link) = fs::symlink_metadata(path) else {
        return Entry::Gone;
    };
    let meta = if link.file_type().is_symlink() {
        match fs::metadata(path) {
            Ok(m) => m,
            Err(e) if e.raw_os_error() == Some(rustix::io::Errno::LOOP.raw_os_error()) => {
                return Entry::Unusable(Unusable::Loop);
            }
            Err(_) => return Entry::Unusable(Unusable::Dangling),
        }
    } else {
        link
    };
    let t = meta.file_type();
    if t.is_file() {
        Entry::File(stat_of(&meta))
    } else if t.is_dir() {
        Entry::Dir
    } else if t.is_fifo() {
        Entry::Unusable(Unusable::Pipe)
    } else if t.is_socket() {
        Entry::Unusable(Unusable::Socket)
    } else if t.is_char_device() || t.is_block_device() {
        Entry::Unusable(Unusable::Device)
    } else {
        Entry::Unusable(Unusable::NotAFile)
    }
}

/// A file's identity for the ledger: size, time and the hash of its first MiB. It is opened
/// without blocking and read only if it is a regular file, so a pipe swapped in at the last
/// moment cannot hang the read. A file that can be stat'ed but not read (permissions) gets an
/// empty hash: its job then fails with the reason, recorded like any bad capture.
fn identify(inbox: &Path, rel: &Path) -> Result<(FileIdentity, Stat), String> {
    let path = inbox.join(rel);
    let opened = fs::OpenOptions::new()
        .read(true)
        .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
        .open(&path);
    let (stat, hash) = match opened {
        Ok(f) => {
            let meta = f
                .metadata()
                .map_err(|e| format!("reading {}: {e}", path.display()))?;
            if !meta.is_file() {
                return Err(format!("{} is not a regular file", path.display()));
            }
            let mut head = Vec::new();
            let hash = match f.take(HEAD_BYTES).read_to_end(&mut head) {
                Ok(_) => blake3::hash(&head).to_hex().to_string(),
                Err(_) => String::new(),
            };
            (stat_of(&meta), hash)
        }
        Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => {
            let meta =
                fs::metadata(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
            (stat_of(&meta), String::new())
        }
        Err(e) => return Err(format!("reading {}: {e}", path.display())),
    };
    Ok((
        FileIdentity {
            file: rel.to_string_lossy().into_owned(),
            size: stat.size,
            mtime_ns: nanos(stat.mtime),
            head_blake3: hash,
        },
        stat,
    ))
}

/// Reads both files of `c` on a thread of its own and reports back on `tx`: a read that
/// stalls (a hung network share) stalls only that thread.
fn identify_in_background(inbox: PathBuf, c: Capture, tx: Sender<Msg>) {
    let spawned = std::thread::Builder::new()
        .name(format!("sumie-identify-{}", c.name))
        .spawn({
            let tx = tx.clone();
            let c = c.clone();
            move || {
                let r =
                    identify(&inbox, &c.video).and_then(|v| Ok((v, identify(&inbox, &c.scan)?)));
                let _ = tx.send(Msg::Identified(c, r));
            }
        });
    if let Err(e) = spawned {
        let _ = tx.send(Msg::Identified(
            c,
            Err(format!("cannot start a thread: {e}")),
        ));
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
    scheduler: Scheduler,
    /// Captures whose files are being read, as they were when asked, and since when.
    identifying: BTreeMap<String, (Capture, Instant, bool)>,
    report: Report,
    tx: Sender<Msg>,
    lock: Lock,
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
            self.ledger.queue = self.scheduler.queued();
            self.ledger.running = self.scheduler.running();
            self.ledger.store(&self.root)?;
            self.dirty = false;
        }
        Ok(())
    }

    /// Looks at `rel` on disk and tells the inbox what is there.
    fn look(&mut self, rel: &Path, seen: Seen, now: Instant) {
        match entry(&self.inbox_dir.join(rel)) {
            Entry::Dir => {
                // A folder created or moved in: what is already in it will get no event.
                if classify(&rel.join("x.mp4")).is_some() {
                    self.scan_dir(rel, Seen::Found, now);
                } else if self.inbox.observe(rel, None, seen, now) == Observed::Removed {
                    self.say(format!("gone {}", rel.display()));
                }
            }
            Entry::File(stat) => {
                let observed = self.inbox.observe(rel, Some(stat), seen, now);
                if observed == Observed::New {
                    let what = match seen {
                        Seen::Finished => "arrived whole",
                        Seen::Changed => "arriving",
                        Seen::Found => "found",
                    };
                    self.say(format!(
                        "seen {} ({what}, {} bytes)",
                        rel.display(),
                        stat.size
                    ));
                }
            }
            Entry::Unusable(why) => {
                if self.inbox.refuse(rel, why) {
                    self.say(format!(
                        "ignored {}: {}, not a regular file (only files and symlinks to files are read)",
                        rel.display(),
                        why.describe()
                    ));
                }
            }
            Entry::Gone => {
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
            if matches!(entry(&self.inbox_dir.join(&p)), Entry::Dir) {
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
                Change::Ready(c) => {
                    self.identifying
                        .insert(c.name.clone(), (c.clone(), now, false));
                    identify_in_background(self.inbox_dir.clone(), c, self.tx.clone());
                }
                Change::Waiting { name, missing } => {
                    let have = match missing {
                        Role::Scan => "video",
                        Role::Video => "scan",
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
                    self.identifying.remove(&name);
                    if self.scheduler.withdraw(&name) {
                        self.say(format!(
                            "withdrawn {name}: a file changed or left the inbox before its turn"
                        ));
                    }
                }
            }
        }
    }

    /// Records in the ledger the captures not ready yet and what each waits for, so
    /// `sumie watch --status` can list them; the ledger is written only when that changes
    /// (times to the second).
    fn note_pending(&mut self, now: Instant) {
        let now_ms = unix_ms();
        let mut pending: Vec<PendingCapture> = self
            .inbox
            .pending(now)
            .into_iter()
            .map(|p| {
                let (state, ready_in) = match &p.holdup {
                    Holdup::Half { .. } => (PendingState::Waiting, None),
                    Holdup::Settling { ready_in, .. } => (PendingState::Settling, *ready_in),
                    Holdup::Ambiguous(_) => (PendingState::Ambiguous, None),
                };
                PendingCapture {
                    why: p.holdup.describe(&p.name),
                    capture: p.name,
                    state,
                    ready_at_ms: ready_in.map(|d| {
                        let at = now_ms + u64::try_from(d.as_millis()).unwrap_or(u64::MAX);
                        // To the nearest whole second: a file settling rewrites the ledger once
                        // a second at most (rounding up would promise a 60 s settle in ~61 s).
                        (at + 500) / 1_000 * 1_000
                    }),
                }
            })
            .collect();
        pending.extend(self.identifying.keys().map(|name| PendingCapture {
            capture: name.clone(),
            state: PendingState::Settling,
            why: "settled; reading its files to identify them".into(),
            ready_at_ms: None,
        }));
        pending.sort_by(|a, b| a.capture.cmp(&b.capture));
        if pending != self.ledger.pending {
            self.ledger.pending = pending;
            self.dirty = true;
        }
    }

    /// Says so once when reading a capture's files takes long (a stalled disk or share).
    fn slow_reads(&mut self, now: Instant) {
        let slow: Vec<String> = self
            .identifying
            .iter_mut()
            .filter(|(_, (_, since, said))| !*said && now.duration_since(*since) > SLOW_READ)
            .map(|(name, (_, _, said))| {
                *said = true;
                name.clone()
            })
            .collect();
        for name in slow {
            self.say(format!(
                "still reading {name}'s files after {} s (a stalled disk or network share?); the other captures go on",
                SLOW_READ.as_secs()
            ));
        }
    }

    fn on_identified(&mut self, c: Capture, r: Identified, now: Instant) {
        // Only the answer to the latest question counts: the capture may have changed since.
        if self.identifying.get(&c.name).map(|(asked, ..)| asked) != Some(&c) {
            return;
        }
        self.identifying.remove(&c.name);
        let (video, scan) = match r {
            Ok(vs) => vs,
            Err(e) => {
                // Gone (or replaced) between the settle and now: its event follows.
                self.say(format!("vanished {}: {e}", c.name));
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
        let name = c.name.clone();
        let files = format!("{} + {}", c.video.display(), c.scan.display());
        let offered = self.scheduler.offer(c, identity, &self.ledger);
        match offered {
            Offered::Running | Offered::Updated => {}
            Offered::Skipped { run, outcome } => self.say(format!(
                "skipped {name}: these files were already processed (run {run}, {})",
                outcome.noun()
            )),
            Offered::Queued { verdict, waiting } => {
                match verdict {
                    Verdict::Changed { previous } => {
                        let line = changed_line(
                            &name,
                            &files,
                            previous,
                            self.ledger
                                .runs_of(&name)
                                .find(|r| r.run == previous)
                                .map(|r| r.outcome),
                            layout::session_dir(&self.root, &name)
                                .join(layout::SESSION_JSON)
                                .is_file(),
                        );
                        self.say(line);
                    }
                    Verdict::Resumed => self.say(format!(
                        "resumed {name} ({files}): its last run did not finish"
                    )),
                    Verdict::New | Verdict::Already { .. } => {}
                }
                self.say(format!("queued {name} ({files}); {waiting} waiting"));
            }
        }
    }

    fn dispatch(&mut self, jobs: &Sender<Work>) -> Result<()> {
        while let Some(job) = self.scheduler.next(&self.ledger) {
            let name = job.capture.name.clone();
            let work = Work {
                video: self.inbox_dir.join(&job.capture.video),
                scan: self.inbox_dir.join(&job.capture.scan),
                out: layout::session_dir(&self.root, &name),
                started: unix_now(),
                job,
            };
            self.ledger.jobs.push(Started {
                capture: name.clone(),
                run: work.job.run,
                identity: work.job.identity.clone(),
                video: work.video.display().to_string(),
                scan: work.scan.display().to_string(),
                session: format!("{name}{}", layout::SESSION_SUFFIX),
                started_ns: nanos(SystemTime::now()),
            });
            self.say(format!("started {name} (run {})", work.job.run));
            // The ledger knows the job before any of it can reach the disk.
            self.save()?;
            jobs.send(work).context("the workers stopped")?;
        }
        Ok(())
    }

    fn on_finished(&mut self, work: Work, result: JobResult, secs: f64) {
        let name = work.job.capture.name.clone();
        self.scheduler.finished(&name);
        self.ledger.jobs.retain(|j| j.capture != name);
        let error_file = layout::error_file(&self.root, &name);
        let mut run = Run {
            capture: name.clone(),
            run: work.job.run,
            identity: work.job.identity.clone(),
            outcome: Outcome::Done,
            session: None,
            elements: None,
            error: None,
            started: work.started,
            finished: unix_now(),
            secs,
        };
        match result {
            JobResult::Done(s) => {
                run.session = Some(format!("{name}{}", layout::SESSION_SUFFIX));
                run.elements = Some(s.elements);
                let _ = fs::remove_file(&error_file);
                self.report.done += 1;
                let kept = s.kept.as_ref().map_or_else(String::new, |k| {
                    format!(
                        "; the session it replaced is kept as {}",
                        k.file_name().unwrap_or_default().to_string_lossy()
                    )
                });
                self.say(format!(
                    "done {name}: {} elements in {secs:.1} s, wrote {}{kept}",
                    s.elements,
                    s.out.display()
                ));
            }
            JobResult::Failed(why) => {
                run.outcome = Outcome::Failed;
                let text = format!(
                    "sumie watch could not process the capture {name} (run {n}, {at}).\n\
                     video: {v} ({vs} bytes)\nscan: {s} ({ss} bytes)\n\n\
                     What went wrong: {why}\n\n\
                     Replace the capture's files in the inbox to try again: a changed capture is processed as a new run.\n",
                    n = work.job.run,
                    at = utc(run.finished),
                    v = work.video.display(),
                    vs = work.job.identity.video.size,
                    s = work.scan.display(),
                    ss = work.job.identity.scan.size,
                );
                let wrote = crate::publish::write_file(&error_file, text.as_bytes());
                self.report.failed += 1;
                let where_ = match wrote {
                    Ok(()) => format!("see {}", error_file.display()),
                    Err(e) => format!("and {e}"),
                };
                let session = layout::session_dir(&self.root, &name);
                let left = if session.join(layout::SESSION_JSON).is_file() {
                    format!(
                        "; the earlier session {} is left as it was",
                        session.file_name().unwrap_or_default().to_string_lossy()
                    )
                } else {
                    String::new()
                };
                self.say(format!("failed {name}: {why}; {where_}{left}"));
                run.error = Some(why);
            }
            JobResult::Abandoned => {
                run.outcome = Outcome::Abandoned;
                self.report.abandoned += 1;
                self.say(format!(
                    "abandoned {name}: stopped before it finished, nothing written; it runs again at the next start"
                ));
            }
        }
        self.ledger.runs.push(run);
    }

    /// The runs a watcher that died (kill -9, a power cut) left unfinished: a run whose
    /// session folder was written whole is recorded as done (its export completed first if
    /// it was cut short); any other is recorded as abandoned and runs again.
    fn recover(&mut self) {
        let mut stale: Vec<String> = std::mem::take(&mut self.ledger.running);
        for job in std::mem::take(&mut self.ledger.jobs) {
            stale.retain(|n| *n != job.capture);
            let at = unix_now();
            let recovered = recovered_session(&self.root, &job);
            let mut run = Run {
                capture: job.capture.clone(),
                run: job.run,
                identity: job.identity.clone(),
                outcome: Outcome::Abandoned,
                session: None,
                elements: None,
                error: None,
                started: job.started_ns / 1_000_000_000,
                finished: at,
                secs: 0.0,
            };
            match recovered {
                Ok(elements) => {
                    run.outcome = Outcome::Done;
                    run.session = Some(job.session.clone());
                    run.elements = Some(elements);
                    let _ = fs::remove_file(layout::error_file(&self.root, &job.capture));
                    self.say(format!(
                        "recovered {}: the last watcher stopped after writing its session {}; not run again",
                        job.capture, job.session
                    ));
                }
                Err(why) => {
                    run.error = Some(format!("interrupted: {why}"));
                    self.say(format!(
                        "interrupted {}: the last watcher stopped while processing it ({why}); it runs again",
                        job.capture
                    ));
                }
            }
            self.ledger.runs.push(run);
        }
        // Ledgers from before jobs were recorded name only the captures.
        for name in stale {
            self.say(format!(
                "interrupted {name}: the last watcher stopped while processing it; it runs again"
            ));
        }
    }

    /// Removes what killed processes left in ROOT: half-written session folders and
    /// temporary files (never one whose process still runs).
    fn remove_stale_temporaries(&mut self) {
        for path in remove_stale_temporaries(&self.root) {
            self.say(format!(
                "removed {}: left half-written by a process that stopped",
                path.display()
            ));
        }
    }
}

/// Removes the temporary siblings in `dir` whose process has stopped (a kill -9 mid-write);
/// the paths removed.
fn remove_stale_temporaries(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if layout::temp_owner(&name).is_none_or(lock::alive) {
            continue;
        }
        let path = e.path();
        let gone = if path.is_dir() {
            fs::remove_dir_all(&path)
        } else {
            fs::remove_file(&path)
        };
        if gone.is_ok() {
            removed.push(path);
        }
    }
    removed
}

/// Whether the interrupted `job` wrote its session whole (and exported it; the export is run
/// again when it was cut short): the number of elements, or why not.
fn recovered_session(root: &Path, job: &Started) -> Result<usize, String> {
    let dir = root.join(&job.session);
    let json = dir.join(layout::SESSION_JSON);
    let written = fs::metadata(&json)
        .and_then(|m| m.modified())
        .map_err(|_| "it wrote no session".to_owned())?;
    if nanos(written) < job.started_ns {
        return Err("its session folder is from an earlier run".into());
    }
    let s = session::read(&dir).map_err(|e| e.to_string())?;
    // An export cut short leaves its temporary scene inside the session.
    remove_stale_temporaries(&dir);
    let same = |recorded: &str, read: &str| {
        fs::canonicalize(read).is_ok_and(|p| p.display().to_string() == recorded)
    };
    let scan = s.inputs.scan_turned_from.as_ref().unwrap_or(&s.inputs.scan);
    if !same(&s.inputs.video, &job.video) || !same(scan, &job.scan) {
        return Err("its session folder is of other files".into());
    }
    let scene = dir.join(crate::export::SCENE_DIR);
    if !scene.join(crate::export::SCRIPT).is_file()
        || !scene.join(crate::export::PLANT_GLB).is_file()
    {
        crate::export::export(
            &dir,
            &crate::export::ExportOptions::default(),
            &mut |_, _, _| {},
        )
        .map_err(|e| {
            format!("its session was written but not exported, and exporting it failed: {e}")
        })?;
    }
    Ok(s.proposal
        .elements
        .iter()
        .filter(|e| e.part_of.is_none())
        .count())
}

/// The log line for a capture whose files changed since its run `previous` (which ended as
/// `outcome`): it is processed again. What becomes of a session already in ROOT is said only
/// as far as it is known now: nothing moves until the new run has written its session whole
/// (the "done" line then says where the old one went), and a failed run leaves it as it was.
fn changed_line(
    name: &str,
    files: &str,
    previous: u32,
    outcome: Option<Outcome>,
    has_session: bool,
) -> String {
    let how = outcome.map_or_else(String::new, |o| format!(" ({})", o.noun()));
    let session = format!("{name}{}", layout::SESSION_SUFFIX);
    let fate = if has_session {
        format!(
            "{session} stays as it is until the new session is written whole, then is kept as {session}{} (or {session}{}N if a curator decided in it)",
            layout::PREVIOUS_SUFFIX,
            layout::REVIEWED_INFIX
        )
    } else {
        format!("there is no session {session} to keep")
    };
    format!("changed {name}: {files} differ from run {previous}{how}; processing again; {fate}")
}

/// Takes ROOT's watcher lock, or says who holds it.
fn lock_root(root: &Path) -> Result<Lock> {
    let path = root.join(layout::WATCH_LOCK);
    match Lock::try_take(&path, "sumie watch")? {
        Attempt::Held(l) => Ok(l),
        Attempt::Busy(h) => bail!(
            "{} is in use by another {}: two watchers on one ROOT would process captures twice. Stop that one, or give this one another --out",
            root.display(),
            h.map_or_else(|| "sumie watch".to_owned(), |h| h.describe())
        ),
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
    let lock = lock_root(&root)?;
    let ledger = ledger::load(&root)?.unwrap_or_default();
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
        scheduler: Scheduler::new(opts.jobs),
        identifying: BTreeMap::new(),
        report: Report::default(),
        tx: tx.clone(),
        lock,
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
    w.remove_stale_temporaries();
    w.recover();
    w.ledger.queue.clear();
    w.say(format!(
        "watching {} into {} (settle {:.1} s, {} job{}, {mode})",
        inbox_dir.display(),
        root.display(),
        opts.settle.as_secs_f64(),
        opts.jobs.max(1),
        if opts.jobs.max(1) == 1 { "" } else { "s" },
    ));
    w.save()?;
    w.scan_dir(Path::new(""), Seen::Found, Instant::now());

    let abort = Arc::new(AtomicBool::new(false));
    let (job_tx, job_rx) = channel::<Work>();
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
    let mut said = StopLevel::Watching;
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
                Ok(Msg::Finished(work, result, secs)) => w.on_finished(*work, result, secs),
                Ok(Msg::Identified(c, r)) => w.on_identified(c, r, Instant::now()),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => bail!("the watcher's threads stopped"),
            }
            let level = stop.level();
            if level >= StopLevel::Finishing && said < StopLevel::Finishing {
                let running = w.scheduler.running();
                w.say(if running.is_empty() || level >= StopLevel::Abandoning {
                    "stopping".to_owned()
                } else {
                    format!("stopping: finishing {}", running.join(", "))
                });
            }
            if level >= StopLevel::Abandoning && said < StopLevel::Abandoning {
                abort.store(true, Ordering::SeqCst);
                let running = w.scheduler.running();
                if !running.is_empty() {
                    w.say(format!(
                        "stopping now: abandoning {} at its next step (it runs again at the next start)",
                        running.join(", ")
                    ));
                }
            }
            said = said.max(level);
            if level >= StopLevel::Finishing {
                if !w.scheduler.is_running() {
                    break;
                }
            } else {
                if !w.inbox_dir.is_dir() {
                    bail!(
                        "the inbox {} is gone; recreate it and start sumie watch again",
                        w.inbox_dir.display()
                    );
                }
                if !w.lock.refresh() {
                    bail!(
                        "{} is no longer this watcher's: its lock file {} was replaced",
                        w.root.display(),
                        w.root.join(layout::WATCH_LOCK).display()
                    );
                }
                let now = Instant::now();
                w.recheck(now);
                w.on_changes(now);
                w.slow_reads(now);
                w.note_pending(now);
                w.dispatch(&job_tx)?;
            }
            w.save()?;
        }
        Ok(())
    })();
    drop(fs_watch);
    drop(job_tx);
    abort.store(true, Ordering::SeqCst);
    // Results of jobs still running (stopping on an error): each notices the abort at its
    // next step; one stuck in a read is left behind rather than waited for.
    let deadline = Instant::now() + STOP_GRACE;
    while w.scheduler.is_running() {
        match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(Msg::Finished(work, r, secs)) => w.on_finished(*work, r, secs),
            Ok(_) => {}
            Err(_) => break,
        }
    }
    for h in workers {
        if h.is_finished() {
            let _ = h.join();
        }
    }
    let r = w.report;
    let left = w.scheduler.running();
    let queued = w.scheduler.queued().len();
    w.say(format!(
        "stopped: {} done, {} failed, {} abandoned in this session; {queued} still queued{}",
        r.done,
        r.failed,
        r.abandoned,
        if left.is_empty() {
            String::new()
        } else {
            format!(
                "; {} did not stop in time and runs again at the next start",
                left.join(", ")
            )
        }
    ));
    w.ledger.watcher = None;
    // Nothing watches the inbox any more; the next watcher looks at it afresh.
    w.ledger.pending.clear();
    w.dirty = true;
    w.save()?;
    result?;
    Ok(r)
}

/// The text `sumie watch --status ROOT` prints: counts by outcome, the queue, the sessions by
/// state and the last events.
pub fn status(root: &Path) -> Result<String> {
    let ledger = ledger::load(root)?;
    let mut s = String::new();
    let _ = writeln!(s, "sumie watch: {}", root.display());
    match ledger.as_ref().and_then(|l| l.watcher.as_ref()) {
        Some(w) if lock::alive(w.pid) => {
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
        if l.watcher.as_ref().is_some_and(|w| lock::alive(w.pid)) {
            let now_ms = unix_ms();
            for p in &l.pending {
                let _ = writeln!(s, "{}", p.line(now_ms));
            }
        }
    }
    let sessions = catalog::catalog_with(root, ledger.as_ref())?;
    let counts: Vec<String> = SessionState::ALL
        .iter()
        .map(|&st| {
            let n = sessions.iter().filter(|x| x.state == st).count();
            format!("{n} {}", st.label())
        })
        .collect();
    let _ = writeln!(s, "sessions: {}", counts.join(", "));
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
    fn the_changed_line_promises_no_kept_session_when_there_is_none() {
        let after_failure =
            changed_line("bad", "bad.mp4 + bad.jpg", 1, Some(Outcome::Failed), false);
        assert_eq!(
            after_failure,
            "changed bad: bad.mp4 + bad.jpg differ from run 1 (failed); processing again; there is no session bad.sumie to keep"
        );
        assert!(!after_failure.contains(".previous"));
        let after_done = changed_line("a", "a.mp4 + a.jpg", 2, Some(Outcome::Done), true);
        assert!(
            after_done.contains("run 2 (done)")
                && after_done.contains(
                    "a.sumie stays as it is until the new session is written whole, then is kept as a.sumie.previous"
                ),
            "{after_done}"
        );
    }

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
    fn the_first_signal_abandons_and_finishing_never_lowers_it() {
        let stop = Stop::new();
        assert_eq!(stop.level(), StopLevel::Watching);
        stop.finish();
        assert_eq!(stop.level(), StopLevel::Finishing);
        assert_eq!(stop.signal(), StopLevel::Abandoning);
        stop.finish();
        assert_eq!(
            stop.level(),
            StopLevel::Abandoning,
            "finishing never lowers an abandon"
        );
        assert_eq!(stop.clone().signal(), StopLevel::Exiting);
    }

    #[test]
    fn only_regular_files_and_symlinks_to_them_are_files() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path();
        fs::write(p.join("a.mp4"), b"x").unwrap();
        std::os::unix::fs::symlink(p.join("a.mp4"), p.join("link.mp4")).unwrap();
        std::os::unix::fs::symlink(p.join("none.mp4"), p.join("dangling.mp4")).unwrap();
        std::os::unix::fs::symlink(p.join("loop.mp4"), p.join("loop.mp4")).unwrap();
        let fifo = std::process::Command::new("mkfifo")
            .arg(p.join("pipe.mp4"))
            .status()
            .unwrap();
        assert!(fifo.success());
        let kind = |n: &str| match entry(&p.join(n)) {
            Entry::File(s) => format!("file {}", s.size),
            Entry::Dir => "dir".into(),
            Entry::Unusable(u) => u.describe().into(),
            Entry::Gone => "gone".into(),
        };
        assert_eq!(kind("a.mp4"), "file 1");
        assert_eq!(kind("link.mp4"), "file 1");
        assert_eq!(kind("dangling.mp4"), "a symlink to nothing");
        assert_eq!(kind("loop.mp4"), "a symlink that loops");
        assert_eq!(kind("pipe.mp4"), "a named pipe");
        assert_eq!(kind("/dev/null"), "a device");
        assert_eq!(kind("nothing.mp4"), "gone");
        // Identifying a pipe returns at once instead of waiting for a writer.
        let e = identify(p, Path::new("pipe.mp4")).unwrap_err();
        assert!(e.contains("not a regular file"), "{e}");
        assert!(identify(p, Path::new("link.mp4")).is_ok());
    }
}
