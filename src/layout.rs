//! Every name sumie gives a file or folder on disk, in one place: inside a session folder (the
//! contract's files, from [`crate::scene`]), beside it (kept and temporary siblings) and in a
//! watcher's ROOT (sessions, error files, the ledger, locks). Names only, no I/O: the writers
//! and the readers of a name both call here, so they cannot drift apart.

use std::path::{Path, PathBuf};

pub use crate::scene::{
    ARRIVAL_PNG, ELEMENTS_DIR, ELEMENTS_JSON, PROPOSAL_DIR, REGISTRATION_JSON, SESSION_JSON,
};

/// A session folder's suffix: `ROOT/NAME.sumie/`.
pub const SESSION_SUFFIX: &str = ".sumie";
/// A replaced session's folder, beside the new one: `NAME.sumie.previous/`.
pub const PREVIOUS_SUFFIX: &str = ".previous";
/// A replaced session a curator had decided in, never overwritten: `NAME.sumie.reviewed-N/`.
pub const REVIEWED_INFIX: &str = ".reviewed-";
/// Why a capture failed, beside where its session would be: `ROOT/NAME.error.txt`.
pub const ERROR_SUFFIX: &str = ".error.txt";
/// The watcher's ledger in ROOT.
pub const LEDGER_FILE: &str = "watch-ledger.json";
/// The advisory lock a watcher holds on ROOT while it runs.
pub const WATCH_LOCK: &str = ".sumie-watch.lock";
/// The advisory lock a review holds on its session folder while it is open.
pub const REVIEW_LOCK: &str = ".sumie-review.lock";
/// In a session folder: the scan turned upright, when it lay turned on the scanner.
pub const UPRIGHT_SCAN: &str = "scan-upright.png";

/// What a temporary sibling is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Temp {
    /// A folder being filled, renamed into place once whole.
    Partial,
    /// The folder being replaced, kept until the new one is in place.
    Old,
    /// A file being written, renamed over the real one once synced.
    File,
}

impl Temp {
    fn infix(self) -> &'static str {
        match self {
            Self::Partial => ".partial-",
            Self::Old => ".old-",
            Self::File => ".tmp-",
        }
    }
}

/// `dir/.NAME.partial-PID-N` (or `.old-`, `.tmp-`): a hidden sibling of `dir/NAME` that no
/// reader takes for the real thing, unique to this process (`PID`) and call (`N`).
#[must_use]
pub fn temp_sibling(target: &Path, kind: Temp, call: u64) -> PathBuf {
    let dir = parent_of(target);
    let name = target
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    dir.join(format!(
        ".{name}{}{}-{call}",
        kind.infix(),
        std::process::id()
    ))
}

/// The process that made a temporary sibling called `file_name`, if it is one.
#[must_use]
pub fn temp_owner(file_name: &str) -> Option<u32> {
    if !file_name.starts_with('.') {
        return None;
    }
    [Temp::Partial, Temp::Old, Temp::File]
        .iter()
        .find_map(|k| file_name.rsplit_once(k.infix()))
        .and_then(|(_, tag)| tag.split('-').next()?.parse().ok())
}

/// The folder `path` is in (`.` for a bare name).
#[must_use]
pub fn parent_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// `ROOT/NAME.sumie`.
#[must_use]
pub fn session_dir(root: &Path, capture: &str) -> PathBuf {
    root.join(format!("{capture}{SESSION_SUFFIX}"))
}

/// `ROOT/NAME.error.txt`.
#[must_use]
pub fn error_file(root: &Path, capture: &str) -> PathBuf {
    root.join(format!("{capture}{ERROR_SUFFIX}"))
}

/// The capture a session folder's name is for: `NAME` of `NAME.sumie`.
#[must_use]
pub fn capture_of_session(file_name: &str) -> Option<&str> {
    file_name
        .strip_suffix(SESSION_SUFFIX)
        .filter(|n| !n.is_empty() && !n.starts_with('.'))
}

/// The capture an error file's name is for: `NAME` of `NAME.error.txt`.
#[must_use]
pub fn capture_of_error(file_name: &str) -> Option<&str> {
    file_name
        .strip_suffix(ERROR_SUFFIX)
        .filter(|n| !n.is_empty() && !n.starts_with('.'))
}

/// `OUT.previous`: where a replaced session goes.
#[must_use]
pub fn previous_of(out: &Path) -> PathBuf {
    suffixed(out, PREVIOUS_SUFFIX)
}

/// `OUT.reviewed-N`: where a replaced session a curator decided in goes.
#[must_use]
pub fn reviewed_of(out: &Path, n: u32) -> PathBuf {
    suffixed(out, &format!("{REVIEWED_INFIX}{n}"))
}

fn suffixed(out: &Path, suffix: &str) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// Whether a name (any case) is a session folder or one kept beside it (`NAME.sumie`,
/// `NAME.sumie.previous`, `NAME.sumie.reviewed-N`): sumie's own output, never a capture.
#[must_use]
pub fn is_session_name(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    let Some(at) = lower.rfind(SESSION_SUFFIX) else {
        return false;
    };
    let tail = &lower[at + SESSION_SUFFIX.len()..];
    tail.is_empty()
        || tail == PREVIOUS_SUFFIX
        || tail
            .strip_prefix(REVIEWED_INFIX)
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_siblings_are_hidden_unique_and_name_their_process() {
        let a = temp_sibling(Path::new("/r/orchid.sumie"), Temp::Partial, 0);
        let b = temp_sibling(Path::new("/r/orchid.sumie"), Temp::Partial, 1);
        assert_ne!(a, b);
        assert_eq!(a.parent(), Some(Path::new("/r")));
        let name = a.file_name().unwrap().to_str().unwrap();
        assert!(name.starts_with(".orchid.sumie.partial-"), "{name}");
        assert_eq!(temp_owner(name), Some(std::process::id()));
        let f = temp_sibling(Path::new("watch-ledger.json"), Temp::File, 7);
        assert_eq!(f.parent(), Some(Path::new(".")));
        assert_eq!(
            temp_owner(f.file_name().unwrap().to_str().unwrap()),
            Some(std::process::id())
        );
        // Written by older sumie versions, without the call number.
        assert_eq!(temp_owner(".orchid.sumie.partial-123"), Some(123));
        assert_eq!(temp_owner("orchid.sumie.partial-123"), None);
        assert_eq!(temp_owner(".orchid.sumie"), None);
    }

    #[test]
    fn sessions_and_error_files_name_their_capture() {
        let root = Path::new("/r");
        assert_eq!(session_dir(root, "a"), Path::new("/r/a.sumie"));
        assert_eq!(error_file(root, "a"), Path::new("/r/a.error.txt"));
        assert_eq!(capture_of_session("a.sumie"), Some("a"));
        assert_eq!(capture_of_session(".a.sumie"), None);
        assert_eq!(capture_of_session("a.sumie.previous"), None);
        assert_eq!(capture_of_error("a.error.txt"), Some("a"));
        assert_eq!(capture_of_error(".error.txt"), None);
    }

    #[test]
    fn kept_sessions_are_named_beside_the_session() {
        let out = Path::new("/r/a.sumie");
        assert_eq!(previous_of(out), Path::new("/r/a.sumie.previous"));
        assert_eq!(reviewed_of(out, 2), Path::new("/r/a.sumie.reviewed-2"));
        for n in [
            "a.sumie",
            "A.SUMIE",
            "a.sumie.previous",
            "a.sumie.reviewed-12",
        ] {
            assert!(is_session_name(n), "{n}");
        }
        for n in [
            "a.mp4",
            "a.sumie.reviewed-",
            "a.sumie.reviewed-x",
            "a.sumie.old",
        ] {
            assert!(!is_session_name(n), "{n}");
        }
    }
}
