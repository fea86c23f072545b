//! Advisory locks that keep two watchers off one ROOT and two curators off one session folder,
//! on one machine or across a shared drive: an `flock` on a small file that also says who
//! holds it (pid, host, since when, last sign of life). The kernel drops the lock when its
//! holder dies, even by kill -9; a holder that is gone but whose lock lingers (a crashed
//! machine on a network share) can be taken over, which the old holder notices.

use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::watch::ledger::utc;

/// How often a holder shows a sign of life in its lock file.
const HEARTBEAT: Duration = Duration::from_secs(30);
/// A holder on another machine silent for this long counts as gone.
const SILENT: Duration = Duration::from_secs(180);

/// Who holds a lock, as its file says.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Holder {
    /// What holds it: "sumie watch", "a sumie review".
    pub what: String,
    pub pid: u32,
    pub host: String,
    /// Unix seconds: when it took the lock, and when it last said it is alive.
    pub since: u64,
    pub seen: u64,
}

impl Holder {
    fn me(what: &str) -> Self {
        let now = unix_now();
        Self {
            what: what.to_owned(),
            pid: std::process::id(),
            host: host(),
            since: now,
            seen: now,
        }
    }

    /// Whether the holder has gone: no such process on this machine, or on another machine
    /// silent for three minutes.
    #[must_use]
    pub fn is_gone(&self) -> bool {
        if self.host == host() {
            !alive(self.pid)
        } else {
            unix_now().saturating_sub(self.seen) > SILENT.as_secs()
        }
    }

    /// "sumie watch (pid 4242 on capture-1, since 2025-01-01T10:00:00Z)".
    #[must_use]
    pub fn describe(&self) -> String {
        format!(
            "{} (pid {} on {}, since {})",
            self.what,
            self.pid,
            self.host,
            utc(self.since)
        )
    }
}

/// Now, in Unix seconds (0 for a clock before 1970).
pub(super) fn unix_now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// This machine's name.
#[must_use]
pub fn host() -> String {
    rustix::system::uname()
        .nodename()
        .to_string_lossy()
        .into_owned()
}

/// Whether process `pid` runs on this machine.
#[must_use]
pub fn alive(pid: u32) -> bool {
    i32::try_from(pid)
        .ok()
        .and_then(rustix::process::Pid::from_raw)
        .is_some_and(|p| {
            !matches!(
                rustix::process::test_kill_process(p),
                Err(rustix::io::Errno::SRCH)
            )
        })
}

/// A held lock; released when dropped (the file stays, so no one races to recreate it).
#[derive(Debug)]
pub struct Lock {
    file: File,
    path: PathBuf,
    holder: Holder,
    refreshed: Instant,
}

/// The outcome of trying to take a lock.
#[derive(Debug)]
pub enum Attempt {
    Held(Lock),
    /// Someone holds it; who, when their file says (it may be mid-write).
    Busy(Option<Holder>),
}

fn open(path: &Path) -> Result<File> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .with_context(|| format!("opening the lock file {}", path.display()))
}

fn read_holder(file: &mut File) -> Option<Holder> {
    let mut text = String::new();
    file.rewind().ok()?;
    file.read_to_string(&mut text).ok()?;
    serde_json::from_str(&text).ok()
}

/// Whether `flock` is not to be had here at all (some network file systems).
fn unsupported(e: &std::io::Error) -> bool {
    e.kind() == std::io::ErrorKind::Unsupported
        || e.raw_os_error() == Some(rustix::io::Errno::NOLCK.raw_os_error())
}

impl Lock {
    /// Tries to take the lock at `path` for `what`, without waiting.
    pub fn try_take(path: &Path, what: &str) -> Result<Attempt> {
        let mut file = open(path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => return Ok(Attempt::Busy(read_holder(&mut file))),
            Err(fs::TryLockError::Error(e)) if unsupported(&e) => {
                // No kernel lock: the file's word is all there is, and a holder that shows no
                // sign of life has gone.
                if let Some(h) = read_holder(&mut file).filter(|h| !h.is_gone()) {
                    return Ok(Attempt::Busy(Some(h)));
                }
            }
            Err(fs::TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking {}", path.display()));
            }
        }
        Ok(Attempt::Held(Self::held(file, path, what)?))
    }

    /// The lock on `file` (locked, or the file's word all there is), its holder written.
    fn held(file: File, path: &Path, what: &str) -> Result<Self> {
        let mut lock = Self {
            file,
            path: path.to_owned(),
            holder: Holder::me(what),
            refreshed: Instant::now(),
        };
        lock.write_holder()?;
        Ok(lock)
    }

    /// Takes the lock from a holder that has gone: a new lock file replaces the old one, so
    /// the old holder, should it come back, sees that it no longer holds it.
    pub fn take_over(path: &Path, what: &str) -> Result<Self> {
        let fresh = crate::layout::temp_sibling(path, crate::layout::Temp::File, 0);
        let file = open(&fresh)?;
        let _ = file.try_lock();
        let lock = Self::held(file, path, what)?;
        fs::rename(&fresh, path).with_context(|| format!("replacing {}", path.display()))?;
        Ok(lock)
    }

    fn write_holder(&mut self) -> Result<()> {
        let mut text = serde_json::to_string(&self.holder).expect("a holder serialises");
        text.push('\n');
        (|| {
            self.file.set_len(0)?;
            self.file.rewind()?;
            self.file.write_all(text.as_bytes())?;
            self.file.sync_data()
        })()
        .with_context(|| format!("writing the lock file {}", self.path.display()))
    }

    /// Whether the lock file at the path is still the one this lock holds (a review that
    /// took over replaces it).
    #[must_use]
    pub fn still_ours(&self) -> bool {
        match (fs::metadata(&self.path), self.file.metadata()) {
            (Ok(on_disk), Ok(ours)) => on_disk.ino() == ours.ino() && on_disk.dev() == ours.dev(),
            _ => false,
        }
    }

    /// Called often (every second is fine): shows a sign of life every [`HEARTBEAT`] and says
    /// whether the lock is still ours.
    pub fn refresh(&mut self) -> bool {
        if !self.still_ours() {
            return false;
        }
        if self.refreshed.elapsed() >= HEARTBEAT {
            self.refreshed = Instant::now();
            self.holder.seen = unix_now();
            // A missed heartbeat costs nothing but a slower takeover.
            let _ = self.write_holder();
        }
        true
    }

    #[must_use]
    pub fn holder(&self) -> &Holder {
        &self.holder
    }
}

/// How a review holds its session folder.
#[derive(Debug)]
pub enum ReviewHold {
    /// This review may write.
    Held(Lock),
    /// Another review has the folder open: this one shows it but saves nothing; why.
    ReadOnly(String),
}

/// Takes `dir`'s review lock. When another review holds it and that review is gone, `ask`
/// (a yes/no question on the terminal) decides whether to take it over.
pub fn open_review(dir: &Path, ask: impl FnOnce(&str) -> bool) -> Result<ReviewHold> {
    let path = dir.join(crate::layout::REVIEW_LOCK);
    let holder = match Lock::try_take(&path, "a sumie review")? {
        Attempt::Held(l) => return Ok(ReviewHold::Held(l)),
        Attempt::Busy(h) => h,
    };
    let who = holder
        .as_ref()
        .map_or_else(|| "another sumie review".to_owned(), Holder::describe);
    if holder.as_ref().is_some_and(Holder::is_gone)
        && ask(&format!(
            "{} is held by {who}, which is no longer running. Take it over?",
            dir.display()
        ))
    {
        return Ok(ReviewHold::Held(Lock::take_over(&path, "a sumie review")?));
    }
    Ok(ReviewHold::ReadOnly(format!(
        "{who} has this session open; nothing is saved here (quit it there, then reopen this)"
    )))
}

/// Asks `question` on the terminal; yes only for an answer starting with y.
#[must_use]
pub fn ask_terminal(question: &str) -> bool {
    eprint!("sumie: {question} [y/N] ");
    let _ = std::io::stderr().flush();
    let mut answer = String::new();
    std::io::stdin().read_line(&mut answer).is_ok() && answer.trim_start().starts_with(['y', 'Y'])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn held(a: Attempt) -> Lock {
        match a {
            Attempt::Held(l) => l,
            Attempt::Busy(h) => panic!("busy: {h:?}"),
        }
    }

    #[test]
    fn a_second_taker_is_told_who_holds_the_lock() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("x.lock");
        let first = held(Lock::try_take(&path, "sumie watch").unwrap());
        let Attempt::Busy(Some(h)) = Lock::try_take(&path, "sumie watch").unwrap() else {
            panic!("not busy");
        };
        assert_eq!(&h, first.holder());
        assert_eq!(h.pid, std::process::id());
        assert!(!h.is_gone());
        let text = h.describe();
        assert!(
            text.contains(&format!("pid {}", std::process::id())) && text.contains(&host()),
            "{text}"
        );
        drop(first);
        held(Lock::try_take(&path, "sumie watch").unwrap());
    }

    #[test]
    fn a_holder_that_died_is_gone() {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        let h = Holder {
            pid,
            ..Holder::me("x")
        };
        assert!(h.is_gone());
        let far = Holder {
            host: "elsewhere".into(),
            seen: unix_now() - 10,
            ..Holder::me("x")
        };
        assert!(!far.is_gone(), "another machine, seen recently");
        let silent = Holder {
            seen: unix_now() - 600,
            ..far
        };
        assert!(silent.is_gone());
    }

    #[test]
    fn a_review_of_a_held_session_is_read_only_and_a_gone_holder_can_be_taken_over() {
        let tmp = tempfile::tempdir().unwrap();
        let ReviewHold::Held(mut first) = open_review(tmp.path(), |_| unreachable!()).unwrap()
        else {
            panic!("the first review holds it");
        };
        let ReviewHold::ReadOnly(why) = open_review(tmp.path(), |_| unreachable!()).unwrap() else {
            panic!("the second review is read-only");
        };
        assert!(
            why.contains("a sumie review (pid") && why.contains("nothing is saved"),
            "{why}"
        );
        // The holder's word says a dead process holds it (a crashed machine's lock lingering).
        let mut child = std::process::Command::new("true").spawn().unwrap();
        first.holder.pid = child.id();
        child.wait().unwrap();
        first.write_holder().unwrap();
        let mut asked = String::new();
        let declined = open_review(tmp.path(), |q| {
            asked = q.to_owned();
            false
        })
        .unwrap();
        assert!(asked.contains("no longer running"), "{asked}");
        assert!(matches!(declined, ReviewHold::ReadOnly(_)));
        let ReviewHold::Held(second) = open_review(tmp.path(), |_| true).unwrap() else {
            panic!("taken over");
        };
        assert!(second.still_ours());
        assert!(!first.refresh(), "the old holder sees it lost the lock");
    }
}
