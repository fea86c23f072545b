//! The inbox as data: which files make a capture, and when a capture is complete enough to
//! process. Observations and the time come in and decisions go out, with no file system and no
//! clock, so every rule (pairing, ignoring, settling) is unit tested; `runtime::watch` feeds it.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

/// File extensions (lower case) taken as a capture's video.
pub const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mov", "m4v", "avi", "mkv", "webm"];
/// File extensions (lower case) taken as a capture's scan.
pub const SCAN_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "tif", "tiff"];

/// A file's size and modification time, as last seen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stat {
    pub size: u64,
    pub mtime: SystemTime,
}

/// How a file came to be observed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Seen {
    /// Created or written to: its writer may still be at it.
    Changed,
    /// Closed after writing, or renamed into the inbox: its writer is done with it.
    Finished,
    /// Looked at with nothing to say about a writer: by a scan (at start, after lost events),
    /// by polling, on a tick, or after a metadata change (`scp -p` sets the time after the
    /// close). A new file counts as closed, so only stability decides; a known one keeps what
    /// its last event said.
    Found,
}

/// The half of a capture a file is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    Video,
    Scan,
}

impl Role {
    #[must_use]
    pub fn noun(self) -> &'static str {
        match self {
            Self::Video => "video",
            Self::Scan => "scan",
        }
    }
}

/// Why something at a capture's path cannot be read as one of its files. Only regular files
/// (and symlinks to them) are: reading a pipe or a device could block for good.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unusable {
    /// A named pipe (FIFO).
    Pipe,
    Socket,
    /// A character or block device.
    Device,
    /// A symlink to nothing.
    Dangling,
    /// A symlink that leads back to itself.
    Loop,
    /// A folder where a file was expected, or anything else that is not a regular file.
    NotAFile,
}

impl Unusable {
    /// What it is, for the log line.
    #[must_use]
    pub fn describe(self) -> &'static str {
        match self {
            Self::Pipe => "a named pipe",
            Self::Socket => "a socket",
            Self::Device => "a device",
            Self::Dangling => "a symlink to nothing",
            Self::Loop => "a symlink that loops",
            Self::NotAFile => "not a regular file",
        }
    }
}

/// Where a file belongs: the capture it is part of, and which half.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Slot {
    pub capture: String,
    pub role: Role,
}

/// The capture a path (relative to the inbox) belongs to, or `None` when sumie ignores it:
/// partial (`.part`), temporary (`.tmp`) and dot-files, session folders, files deeper than one
/// folder, and anything that is neither a video nor a scan.
///
/// `NAME.mp4` and `NAME.png` make the capture `NAME`; so do `NAME/any.mp4` and `NAME/any.png`.
#[must_use]
pub fn classify(rel: &Path) -> Option<Slot> {
    let parts: Vec<&str> = rel
        .components()
        .map(|c| match c {
            Component::Normal(s) => s.to_str(),
            _ => None,
        })
        .collect::<Option<_>>()?;
    if parts.is_empty() || parts.len() > 2 || parts.iter().any(|p| ignored_name(p)) {
        return None;
    }
    let file = Path::new(parts[parts.len() - 1]);
    let ext = file.extension()?.to_str()?.to_ascii_lowercase();
    let role = if VIDEO_EXTENSIONS.contains(&ext.as_str()) {
        Role::Video
    } else if SCAN_EXTENSIONS.contains(&ext.as_str()) {
        Role::Scan
    } else {
        return None;
    };
    let capture = if parts.len() == 2 {
        parts[0].to_owned()
    } else {
        file.file_stem()?.to_str()?.to_owned()
    };
    (!capture.is_empty()).then_some(Slot { capture, role })
}

/// Whether a path component marks something a writer or sumie itself has not finished with.
fn ignored_name(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    name.starts_with('.')
        || [".part", ".tmp"].iter().any(|s| lower.ends_with(s))
        || crate::layout::is_session_name(name)
}

/// A capture whose files are all complete: what the watcher hands to a job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Capture {
    pub name: String,
    /// Relative to the inbox.
    pub video: PathBuf,
    pub scan: PathBuf,
    pub video_stat: Stat,
    pub scan_stat: Stat,
}

/// What changed about a capture, worth a log line or an action.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Change {
    /// Every file is complete: process it.
    Ready(Capture),
    /// One half is complete and the other is not in the inbox yet.
    Waiting { name: String, missing: Role },
    /// The files cannot make one capture (two videos, two scans).
    Ambiguous { name: String, why: String },
    /// A capture announced ready is not any more: a file changed or left the inbox.
    Withdrawn { name: String },
}

/// What an observation did to the inbox.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Observed {
    /// Not part of any capture.
    Ignored,
    /// A file the inbox did not know.
    New,
    /// A known file whose size or time changed, or that was closed.
    Updated,
    /// Nothing new.
    Unchanged,
    /// The file is gone.
    Removed,
}

#[derive(Clone, Copy, Debug)]
struct FileState {
    stat: Stat,
    /// A close-after-write or rename-in was seen (or no event could be) since the last change.
    closed: bool,
    /// When the current size and time were first seen.
    since: Instant,
}

/// How a capture's files stand right now.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Status {
    Ready(Capture),
    Waiting(Role),
    Ambiguous(String),
    /// Files present but some still being written or settling.
    Settling,
}

/// Every file of interest in the inbox and what has been said about each capture.
#[derive(Debug)]
pub struct Inbox {
    settle: Duration,
    files: BTreeMap<PathBuf, FileState>,
    /// The last status reported for each capture.
    said: BTreeMap<String, Status>,
    /// Paths of a capture that are not regular files, and why, as last said.
    refused: BTreeMap<PathBuf, Unusable>,
}

impl Inbox {
    /// An empty inbox whose files count as complete once closed and unchanged for `settle`.
    #[must_use]
    pub fn new(settle: Duration) -> Self {
        Self {
            settle,
            files: BTreeMap::new(),
            said: BTreeMap::new(),
            refused: BTreeMap::new(),
        }
    }

    /// Records that `rel` holds something that is not a regular file (a pipe, a dangling
    /// symlink…): it is no file of a capture. Whether this is news worth a log line: the
    /// first time for this path and reason, never for paths no capture would use.
    pub fn refuse(&mut self, rel: &Path, why: Unusable) -> bool {
        if classify(rel).is_none() {
            return false;
        }
        self.files.remove(rel);
        self.refused.insert(rel.to_owned(), why) != Some(why)
    }

    /// Records what is at `rel` (relative to the inbox) at `now`: its size and time, or `None`
    /// when it is gone.
    pub fn observe(
        &mut self,
        rel: &Path,
        stat: Option<Stat>,
        seen: Seen,
        now: Instant,
    ) -> Observed {
        let Some(stat) = stat else {
            self.refused.retain(|p, _| !p.starts_with(rel));
            return if self.forget(rel) {
                Observed::Removed
            } else {
                Observed::Unchanged
            };
        };
        if classify(rel).is_none() {
            return Observed::Ignored;
        }
        self.refused.remove(rel);
        let Some(f) = self.files.get_mut(rel) else {
            self.files.insert(
                rel.to_owned(),
                FileState {
                    stat,
                    closed: seen != Seen::Changed,
                    since: now,
                },
            );
            return Observed::New;
        };
        let closed = match seen {
            // A write reopens the file even when a look on a tick already saw its new size.
            Seen::Changed => false,
            Seen::Finished => true,
            Seen::Found => f.closed,
        };
        if f.stat == stat && f.closed == closed {
            return Observed::Unchanged;
        }
        if f.stat != stat {
            f.stat = stat;
            f.since = now;
        }
        f.closed = closed;
        Observed::Updated
    }

    /// Forgets `rel` and everything under it (a removed folder); whether anything was known.
    pub fn forget(&mut self, rel: &Path) -> bool {
        let gone: Vec<PathBuf> = self
            .files
            .keys()
            .filter(|p| p.starts_with(rel))
            .cloned()
            .collect();
        for p in &gone {
            self.files.remove(p);
        }
        !gone.is_empty()
    }

    /// The files not complete yet, to look at again: their writers may change them without an
    /// event (network shares) or they may just have settled.
    #[must_use]
    pub fn unsettled(&self, now: Instant) -> Vec<PathBuf> {
        self.files
            .iter()
            .filter(|(_, f)| !self.complete(f, now))
            .map(|(p, _)| p.clone())
            .collect()
    }

    /// Every known file, relative to the inbox.
    pub fn files(&self) -> impl Iterator<Item = &Path> {
        self.files.keys().map(PathBuf::as_path)
    }

    fn complete(&self, f: &FileState, now: Instant) -> bool {
        f.closed && now.saturating_duration_since(f.since) >= self.settle
    }

    /// The inbox's files grouped by capture name, in name order.
    fn groups(&self) -> BTreeMap<String, Vec<(Role, &Path, &FileState)>> {
        let mut groups: BTreeMap<String, Vec<(Role, &Path, &FileState)>> = BTreeMap::new();
        for (p, f) in &self.files {
            if let Some(slot) = classify(p) {
                groups
                    .entry(slot.capture)
                    .or_default()
                    .push((slot.role, p, f));
            }
        }
        groups
    }

    /// What changed about each capture since the last call, in name order.
    pub fn poll(&mut self, now: Instant) -> Vec<Change> {
        let groups = self.groups();
        let mut now_status: BTreeMap<String, Status> = BTreeMap::new();
        for (name, members) in &groups {
            now_status.insert(name.clone(), self.status(name, members, now));
        }
        let mut changes = Vec::new();
        for (name, was) in &self.said {
            if matches!(was, Status::Ready(_))
                && !matches!(now_status.get(name), Some(Status::Ready(_)))
            {
                changes.push(Change::Withdrawn { name: name.clone() });
            }
        }
        for (name, status) in &now_status {
            if self.said.get(name) == Some(status) {
                continue;
            }
            match status {
                Status::Ready(c) => changes.push(Change::Ready(c.clone())),
                Status::Waiting(missing) => changes.push(Change::Waiting {
                    name: name.clone(),
                    missing: *missing,
                }),
                Status::Ambiguous(why) => changes.push(Change::Ambiguous {
                    name: name.clone(),
                    why: why.clone(),
                }),
                Status::Settling => {}
            }
        }
        changes.sort_by(|a, b| change_name(a).cmp(change_name(b)));
        self.said = now_status;
        changes
    }

    fn status(&self, name: &str, members: &[(Role, &Path, &FileState)], now: Instant) -> Status {
        let of = |role| {
            members
                .iter()
                .filter(|(r, _, _)| *r == role)
                .collect::<Vec<_>>()
        };
        let (videos, scans) = (of(Role::Video), of(Role::Scan));
        for (list, role) in [(&videos, Role::Video), (&scans, Role::Scan)] {
            if list.len() > 1 {
                let names: Vec<String> = list
                    .iter()
                    .map(|(_, p, _)| p.display().to_string())
                    .collect();
                return Status::Ambiguous(format!(
                    "{} {}s for one capture ({}); keep one",
                    list.len(),
                    role.noun(),
                    names.join(", ")
                ));
            }
        }
        let done = |list: &[&(Role, &Path, &FileState)]| {
            list.first().is_some_and(|(_, _, f)| self.complete(f, now))
        };
        match (videos.first(), scans.first()) {
            (Some((_, vp, vf)), Some((_, sp, sf))) => {
                if done(&videos) && done(&scans) {
                    Status::Ready(Capture {
                        name: name.to_owned(),
                        video: vp.to_path_buf(),
                        scan: sp.to_path_buf(),
                        video_stat: vf.stat,
                        scan_stat: sf.stat,
                    })
                } else {
                    Status::Settling
                }
            }
            (Some(_), None) if done(&videos) => Status::Waiting(Role::Scan),
            (None, Some(_)) if done(&scans) => Status::Waiting(Role::Video),
            _ => Status::Settling,
        }
    }
}

/// What a capture still waits for before it can be processed: `sumie watch --status` lists
/// these, since a capture in none of the queue, the runs or the log would look lost.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Holdup {
    /// One half is complete and the other is not in the inbox: `have` is the file there.
    Half { have: PathBuf, role: Role },
    /// Files present but not all complete yet.
    Settling {
        /// Files their writer still has open (a write seen, no close yet).
        open: Vec<PathBuf>,
        /// Closed files that have not stayed unchanged for the settle time yet.
        settling: Vec<PathBuf>,
        /// When the capture is ready if nothing changes; `None` while a file is still open
        /// or a half is missing.
        ready_in: Option<Duration>,
        /// The half not in the inbox yet, if any.
        missing: Option<Role>,
    },
    /// The files cannot make one capture.
    Ambiguous(String),
}

impl Holdup {
    /// What it waits for, in words, e.g. "has video capture.mp4, needs its scan capture.png,
    /// .jpg or .tif". The time left is not in it: it changes while the words do not.
    #[must_use]
    pub fn describe(&self, name: &str) -> String {
        match self {
            Self::Half { have, role } => {
                let other = match role {
                    Role::Video => Role::Scan,
                    Role::Scan => Role::Video,
                };
                format!(
                    "has {} {}, needs its {}",
                    role.noun(),
                    have.display(),
                    wanted(have, name, other)
                )
            }
            Self::Settling {
                open,
                settling,
                missing,
                ..
            } => {
                let list = |v: &[PathBuf]| {
                    v.iter()
                        .map(|p| p.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                let mut parts = Vec::new();
                if !open.is_empty() {
                    parts.push(format!("{} still being written", list(open)));
                }
                if !settling.is_empty() {
                    parts.push(format!("{} not settled yet", list(settling)));
                }
                if let Some(m) = missing {
                    parts.push(format!("then needs its {}", m.noun()));
                }
                parts.join("; ")
            }
            Self::Ambiguous(why) => why.clone(),
        }
    }
}

/// The file a capture's missing half should be, given the half it has: `NAME.png, .jpg or
/// .tif` beside a file in the inbox, or any such file in the capture's folder.
fn wanted(have: &Path, name: &str, role: Role) -> String {
    let exts = match role {
        Role::Video => ".mp4, .mov or .mkv",
        Role::Scan => ".png, .jpg or .tif",
    };
    match have.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(dir) => format!("{} ({exts}) in {}/", role.noun(), dir.display()),
        None => format!("{} {name}{exts}", role.noun()),
    }
}

/// A capture not ready yet, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pending {
    pub name: String,
    pub holdup: Holdup,
}

impl Inbox {
    /// Every capture with files in the inbox that is not ready, in name order.
    #[must_use]
    pub fn pending(&self, now: Instant) -> Vec<Pending> {
        let groups = self.groups();
        groups
            .into_iter()
            .filter_map(|(name, members)| {
                let holdup = match self.status(&name, &members, now) {
                    Status::Ready(_) => return None,
                    Status::Ambiguous(why) => Holdup::Ambiguous(why),
                    Status::Waiting(missing) => {
                        let (role, have, _) = members.iter().find(|(r, _, _)| *r != missing)?;
                        Holdup::Half {
                            have: have.to_path_buf(),
                            role: *role,
                        }
                    }
                    Status::Settling => {
                        let unsettled = |open: bool| {
                            members
                                .iter()
                                .filter(|(_, _, f)| !self.complete(f, now) && f.closed != open)
                                .map(|(_, p, _)| p.to_path_buf())
                                .collect::<Vec<_>>()
                        };
                        let open = unsettled(true);
                        let left = members
                            .iter()
                            .map(|(_, _, f)| (f.since + self.settle).saturating_duration_since(now))
                            .max()
                            .unwrap_or_default();
                        let has = |role| members.iter().any(|(r, _, _)| *r == role);
                        let missing = [Role::Video, Role::Scan].into_iter().find(|r| !has(*r));
                        Holdup::Settling {
                            ready_in: (open.is_empty() && missing.is_none()).then_some(left),
                            open,
                            settling: unsettled(false),
                            missing,
                        }
                    }
                };
                Some(Pending { name, holdup })
            })
            .collect()
    }
}

fn change_name(c: &Change) -> &str {
    match c {
        Change::Ready(c) => &c.name,
        Change::Waiting { name, .. }
        | Change::Ambiguous { name, .. }
        | Change::Withdrawn { name } => name,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SETTLE: Duration = Duration::from_millis(300);

    #[allow(clippy::unnecessary_wraps)] // `observe` takes what a stat call gives: an Option.
    fn stat(size: u64) -> Option<Stat> {
        Some(Stat {
            size,
            mtime: SystemTime::UNIX_EPOCH + Duration::from_secs(1_000 + size),
        })
    }

    fn ms(t0: Instant, ms: u64) -> Instant {
        t0 + Duration::from_millis(ms)
    }

    fn slot(path: &str) -> Option<(String, Role)> {
        classify(Path::new(path)).map(|s| (s.capture, s.role))
    }

    fn ready_names(changes: &[Change]) -> Vec<&str> {
        changes
            .iter()
            .filter_map(|c| match c {
                Change::Ready(c) => Some(c.name.as_str()),
                _ => None,
            })
            .collect()
    }

    /// An inbox holding `files`, each closed at `t0` with the given size.
    fn closed_inbox(t0: Instant, files: &[(&str, u64)]) -> Inbox {
        let mut inbox = Inbox::new(SETTLE);
        for (p, size) in files {
            inbox.observe(Path::new(p), stat(*size), Seen::Finished, t0);
        }
        inbox
    }

    #[test]
    fn a_video_and_a_scan_with_the_same_stem_make_a_capture() {
        assert_eq!(slot("orchid.mp4"), Some(("orchid".into(), Role::Video)));
        assert_eq!(slot("orchid.png"), Some(("orchid".into(), Role::Scan)));
        assert_eq!(slot("orchid.tif"), Some(("orchid".into(), Role::Scan)));
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("orchid.mp4", 10), ("orchid.jpg", 5)]);
        let changes = inbox.poll(ms(t0, 300));
        assert_eq!(
            changes,
            [Change::Ready(Capture {
                name: "orchid".into(),
                video: "orchid.mp4".into(),
                scan: "orchid.jpg".into(),
                video_stat: stat(10).unwrap(),
                scan_stat: stat(5).unwrap(),
            })]
        );
    }

    #[test]
    fn a_folder_with_one_video_and_one_scan_is_a_capture_named_after_the_folder() {
        assert_eq!(
            slot("bamboo/capture.mp4"),
            Some(("bamboo".into(), Role::Video))
        );
        assert_eq!(slot("bamboo/scan.jpg"), Some(("bamboo".into(), Role::Scan)));
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("bamboo/capture.mp4", 10), ("bamboo/scan.jpg", 5)]);
        assert_eq!(ready_names(&inbox.poll(ms(t0, 400))), ["bamboo"]);
    }

    #[test]
    fn extensions_match_whatever_their_case() {
        assert_eq!(slot("A.MP4"), Some(("A".into(), Role::Video)));
        assert_eq!(slot("A.JPEG"), Some(("A".into(), Role::Scan)));
    }

    #[test]
    fn partial_temporary_hidden_and_unknown_files_are_ignored() {
        for p in [
            "orchid.mp4.part",
            "orchid.part",
            "orchid.mp4.tmp",
            ".orchid.mp4",
            ".orchid.mp4.Xa3f9",
            ".incoming/orchid.mp4",
            "orchid.txt",
            "orchid",
            "a/b/orchid.mp4",
            "orchid.part/capture.mp4",
        ] {
            assert_eq!(slot(p), None, "{p}");
        }
        let mut inbox = Inbox::new(SETTLE);
        let seen = inbox.observe(
            Path::new("x.mp4.part"),
            stat(1),
            Seen::Finished,
            Instant::now(),
        );
        assert_eq!(seen, Observed::Ignored);
        assert_eq!(inbox.files().count(), 0);
    }

    #[test]
    fn session_folders_and_their_leftovers_in_the_inbox_are_ignored() {
        for p in [
            "orchid.sumie/elements/element_000.png",
            "orchid.sumie/x.png",
            "orchid.sumie.previous/x.png",
            "orchid.sumie.reviewed-2/x.png",
            ".orchid.sumie.partial-123/x.png",
        ] {
            assert_eq!(slot(p), None, "{p}");
        }
    }

    #[test]
    fn a_file_still_growing_is_not_complete() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.jpg", 5)]);
        inbox.observe(Path::new("a.mp4"), stat(100), Seen::Changed, t0);
        for (i, t) in (100..2_000).step_by(100).enumerate() {
            inbox.observe(
                Path::new("a.mp4"),
                stat(200 + i as u64),
                Seen::Changed,
                ms(t0, t),
            );
            assert!(
                ready_names(&inbox.poll(ms(t0, t + 50))).is_empty(),
                "at {t} ms"
            );
        }
    }

    #[test]
    fn an_open_file_that_stops_changing_is_not_complete_until_it_is_closed() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.jpg", 5)]);
        inbox.observe(Path::new("a.mp4"), stat(100), Seen::Changed, t0);
        assert!(ready_names(&inbox.poll(ms(t0, 5_000))).is_empty());
        assert_eq!(
            inbox.observe(Path::new("a.mp4"), stat(100), Seen::Finished, ms(t0, 5_000)),
            Observed::Updated
        );
        // Closed and long unchanged: complete at once.
        assert_eq!(ready_names(&inbox.poll(ms(t0, 5_000))), ["a"]);
    }

    #[test]
    fn a_closed_file_is_complete_only_after_the_settle_time() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.jpg", 5), ("a.mp4", 100)]);
        assert!(ready_names(&inbox.poll(ms(t0, 299))).is_empty());
        assert_eq!(inbox.unsettled(ms(t0, 299)).len(), 2);
        assert_eq!(ready_names(&inbox.poll(ms(t0, 300))), ["a"]);
        assert!(inbox.unsettled(ms(t0, 300)).is_empty());
    }

    #[test]
    fn a_closed_file_that_changes_again_starts_settling_again() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.jpg", 5), ("a.mp4", 100)]);
        // Reopened and appended to after the close: no longer closed, and the clock restarts.
        inbox.observe(Path::new("a.mp4"), stat(150), Seen::Changed, ms(t0, 200));
        assert!(ready_names(&inbox.poll(ms(t0, 1_000))).is_empty());
        // Its last write and the close: the clock restarts once more.
        inbox.observe(Path::new("a.mp4"), stat(160), Seen::Finished, ms(t0, 1_000));
        assert!(ready_names(&inbox.poll(ms(t0, 1_200))).is_empty());
        assert_eq!(ready_names(&inbox.poll(ms(t0, 1_300))), ["a"]);
    }

    #[test]
    fn a_time_set_after_the_close_restarts_the_clock_but_keeps_the_close() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.jpg", 5), ("a.mp4", 100)]);
        // `scp -p` closes the file, then sets its time: a metadata change, not a write.
        let touched = Some(Stat {
            size: 100,
            mtime: SystemTime::UNIX_EPOCH + Duration::from_secs(7),
        });
        inbox.observe(Path::new("a.mp4"), touched, Seen::Found, ms(t0, 200));
        assert!(ready_names(&inbox.poll(ms(t0, 400))).is_empty());
        assert_eq!(ready_names(&inbox.poll(ms(t0, 500))), ["a"]);
    }

    #[test]
    fn a_write_reopens_a_file_even_when_its_new_size_was_already_seen() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.jpg", 5), ("a.mp4", 100)]);
        // A look on a tick sees the file grow before the debounced write event arrives.
        inbox.observe(Path::new("a.mp4"), stat(150), Seen::Found, ms(t0, 100));
        assert_eq!(
            inbox.observe(Path::new("a.mp4"), stat(150), Seen::Changed, ms(t0, 150)),
            Observed::Updated
        );
        assert!(
            ready_names(&inbox.poll(ms(t0, 5_000))).is_empty(),
            "still open"
        );
    }

    #[test]
    fn a_file_found_without_events_needs_only_to_settle() {
        let t0 = Instant::now();
        let mut inbox = Inbox::new(SETTLE);
        inbox.observe(Path::new("a.mp4"), stat(100), Seen::Found, t0);
        inbox.observe(Path::new("a.png"), stat(5), Seen::Found, t0);
        // Polling finds it grown: the clock restarts, still without a close.
        inbox.observe(Path::new("a.mp4"), stat(120), Seen::Found, ms(t0, 200));
        assert!(ready_names(&inbox.poll(ms(t0, 400))).is_empty());
        assert_eq!(ready_names(&inbox.poll(ms(t0, 500))), ["a"]);
    }

    #[test]
    fn a_capture_without_its_scan_waits_and_says_so_once() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("late.mp4", 100)]);
        assert!(
            inbox.poll(ms(t0, 100)).is_empty(),
            "nothing to say while settling"
        );
        let waiting = Change::Waiting {
            name: "late".into(),
            missing: Role::Scan,
        };
        assert_eq!(inbox.poll(ms(t0, 400)), [waiting]);
        assert!(inbox.poll(ms(t0, 60_000)).is_empty());
        inbox.observe(
            Path::new("late.png"),
            stat(5),
            Seen::Finished,
            ms(t0, 120_000),
        );
        assert!(inbox.poll(ms(t0, 120_100)).is_empty());
        assert_eq!(ready_names(&inbox.poll(ms(t0, 120_300))), ["late"]);
    }

    #[test]
    fn two_videos_for_one_name_are_ambiguous() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.mp4", 1), ("a/capture.mp4", 2), ("a.png", 3)]);
        let changes = inbox.poll(ms(t0, 400));
        assert!(
            matches!(&changes[..], [Change::Ambiguous { name, why }] if name == "a" && why.contains("2 videos")),
            "{changes:?}"
        );
        // Removing the extra video makes the capture whole.
        inbox.observe(Path::new("a"), None, Seen::Changed, ms(t0, 500));
        assert_eq!(ready_names(&inbox.poll(ms(t0, 500))), ["a"]);
    }

    #[test]
    fn a_ready_capture_is_announced_once() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.mp4", 1), ("a.png", 2)]);
        assert_eq!(ready_names(&inbox.poll(ms(t0, 300))), ["a"]);
        // The same files seen again (a rescan) say nothing new.
        inbox.observe(Path::new("a.mp4"), stat(1), Seen::Found, ms(t0, 400));
        assert!(inbox.poll(ms(t0, 400)).is_empty());
        assert!(inbox.poll(ms(t0, 10_000)).is_empty());
    }

    #[test]
    fn a_changed_file_withdraws_the_capture_then_makes_it_ready_again_once_settled() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.mp4", 1), ("a.png", 2)]);
        assert_eq!(ready_names(&inbox.poll(ms(t0, 300))), ["a"]);
        inbox.observe(Path::new("a.png"), stat(3), Seen::Changed, ms(t0, 1_000));
        assert_eq!(
            inbox.poll(ms(t0, 1_000)),
            [Change::Withdrawn { name: "a".into() }]
        );
        inbox.observe(Path::new("a.png"), stat(3), Seen::Finished, ms(t0, 1_100));
        let changes = inbox.poll(ms(t0, 1_400));
        assert!(
            matches!(&changes[..], [Change::Ready(c)] if c.scan_stat == stat(3).unwrap()),
            "{changes:?}"
        );
    }

    #[test]
    fn removing_a_folder_forgets_its_files() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("b/capture.mp4", 1), ("b/scan.png", 2), ("c.mp4", 3)]);
        assert_eq!(
            inbox.observe(Path::new("b"), None, Seen::Changed, t0),
            Observed::Removed
        );
        assert_eq!(inbox.files().collect::<Vec<_>>(), [Path::new("c.mp4")]);
        assert_eq!(
            inbox.observe(Path::new("b"), None, Seen::Changed, t0),
            Observed::Unchanged
        );
    }

    #[test]
    fn something_not_a_file_is_refused_and_said_once() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.jpg", 5), ("b.mp4", 1), ("b.jpg", 2)]);
        assert!(inbox.refuse(Path::new("a.mp4"), Unusable::Pipe));
        assert!(!inbox.refuse(Path::new("a.mp4"), Unusable::Pipe), "once");
        assert!(
            inbox.refuse(Path::new("a.mp4"), Unusable::Dangling),
            "a new reason is news"
        );
        assert!(
            !inbox.refuse(Path::new("a.txt"), Unusable::Pipe),
            "no capture's"
        );
        // The pipe makes no capture: a waits for its video, b goes ahead.
        let changes = inbox.poll(ms(t0, 400));
        assert_eq!(ready_names(&changes), ["b"]);
        assert!(changes.contains(&Change::Waiting {
            name: "a".into(),
            missing: Role::Video
        }));
        // Replaced by a real file: refused no more, and a second pipe would be news again.
        inbox.observe(Path::new("a.mp4"), stat(9), Seen::Finished, ms(t0, 500));
        assert_eq!(ready_names(&inbox.poll(ms(t0, 800))), ["a"]);
        assert!(inbox.refuse(Path::new("a.mp4"), Unusable::Pipe));
        assert_eq!(
            inbox.poll(ms(t0, 900)),
            [
                Change::Withdrawn { name: "a".into() },
                Change::Waiting {
                    name: "a".into(),
                    missing: Role::Video
                }
            ]
        );
    }

    #[test]
    fn a_file_that_becomes_a_pipe_is_forgotten() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.mp4", 5)]);
        inbox.refuse(Path::new("a.mp4"), Unusable::Pipe);
        assert_eq!(inbox.files().count(), 0);
        inbox.observe(Path::new("a.mp4"), None, Seen::Changed, t0);
        assert!(
            inbox.refuse(Path::new("a.mp4"), Unusable::Pipe),
            "gone, then back"
        );
    }

    #[test]
    fn a_lone_half_is_pending_with_the_name_its_other_half_needs() {
        let t0 = Instant::now();
        let inbox = closed_inbox(t0, &[("capture.mp4", 10), ("b/scan.tif", 4)]);
        let pending = inbox.pending(ms(t0, 400));
        let lines: Vec<String> = pending
            .iter()
            .map(|p| format!("{}: {}", p.name, p.holdup.describe(&p.name)))
            .collect();
        assert_eq!(
            lines,
            [
                "b: has scan b/scan.tif, needs its video (.mp4, .mov or .mkv) in b/",
                "capture: has video capture.mp4, needs its scan capture.png, .jpg or .tif",
            ]
        );
    }

    #[test]
    fn a_settling_capture_says_which_file_holds_it_up_and_when_it_is_ready() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(t0, &[("a.mp4", 10), ("a.png", 5)]);
        let p = inbox.pending(ms(t0, 100));
        assert_eq!(
            p,
            [Pending {
                name: "a".into(),
                holdup: Holdup::Settling {
                    open: vec![],
                    settling: vec!["a.mp4".into(), "a.png".into()],
                    ready_in: Some(Duration::from_millis(200)),
                    missing: None,
                },
            }]
        );
        assert_eq!(p[0].holdup.describe("a"), "a.mp4, a.png not settled yet");
        // A write reopens the video: no time can be promised until it is closed.
        inbox.observe(Path::new("a.mp4"), stat(20), Seen::Changed, ms(t0, 350));
        let p = inbox.pending(ms(t0, 360));
        assert_eq!(
            p[0].holdup,
            Holdup::Settling {
                open: vec!["a.mp4".into()],
                settling: vec![],
                ready_in: None,
                missing: None,
            }
        );
        assert_eq!(p[0].holdup.describe("a"), "a.mp4 still being written");
        // Closed: unchanged since 350 ms, so ready at 650 ms and then no longer pending.
        inbox.observe(Path::new("a.mp4"), stat(20), Seen::Finished, ms(t0, 400));
        let p = inbox.pending(ms(t0, 400));
        assert!(
            matches!(&p[0].holdup, Holdup::Settling { ready_in: Some(d), .. } if *d == Duration::from_millis(250)),
            "{p:?}"
        );
        assert_eq!(inbox.pending(ms(t0, 649)).len(), 1);
        assert!(inbox.pending(ms(t0, 650)).is_empty());
    }

    #[test]
    fn a_lone_half_still_settling_says_what_it_needs_next() {
        let t0 = Instant::now();
        let mut inbox = Inbox::new(SETTLE);
        inbox.observe(Path::new("late.mp4"), stat(10), Seen::Changed, t0);
        let p = inbox.pending(ms(t0, 10));
        assert_eq!(
            p[0].holdup.describe("late"),
            "late.mp4 still being written; then needs its scan"
        );
        assert!(
            matches!(p[0].holdup, Holdup::Settling { ready_in: None, .. }),
            "{p:?}"
        );
    }

    #[test]
    fn an_ambiguous_capture_is_pending_with_its_reason() {
        let t0 = Instant::now();
        let inbox = closed_inbox(t0, &[("a.mp4", 1), ("a/capture.mp4", 2), ("a.png", 3)]);
        let p = inbox.pending(ms(t0, 400));
        assert!(
            matches!(&p[..], [Pending { name, holdup: Holdup::Ambiguous(why) }] if name == "a" && why.contains("2 videos")),
            "{p:?}"
        );
    }

    #[test]
    fn two_captures_arriving_together_are_both_ready() {
        let t0 = Instant::now();
        let mut inbox = closed_inbox(
            t0,
            &[("a.mp4", 1), ("a.png", 2), ("b/x.mp4", 3), ("b/y.tiff", 4)],
        );
        assert_eq!(ready_names(&inbox.poll(ms(t0, 300))), ["a", "b"]);
    }
}
