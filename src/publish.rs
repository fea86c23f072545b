//! Writes that are never seen half done, so a full disk or a crash loses nothing: a file is
//! written to a hidden sibling, synced and renamed over the old one ([`write_file`]); a folder
//! is built whole under a hidden name and swapped in ([`publish_dir`], [`Staged`]), the old
//! one put back when the swap fails. Every byte goes through here, which is what lets tests
//! make this thread's writes fail after N bytes ([`fault`]) and prove it.

use std::cell::{Cell, RefCell};
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::layout::{self, Temp};

/// A file or folder that could not be written. Whatever was there before is unchanged.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {io}; {}", path.display(), advice(io))]
pub struct WriteError {
    /// The file or folder the caller asked for (never the temporary sibling).
    pub path: PathBuf,
    pub io: io::Error,
}

impl WriteError {
    /// The error for `path`; a file inside a folder being staged is named where it will be
    /// (`scene/plant.glb`, not `.scene.partial-…/plant.glb`), which is what a user can act on.
    fn new(path_of: &Path, io: io::Error) -> Self {
        let path = STAGING.with(|s| {
            s.borrow()
                .iter()
                .rev()
                .find_map(|(tmp, out)| path_of.strip_prefix(tmp).ok().map(|rest| out.join(rest)))
        });
        Self {
            path: path.unwrap_or_else(|| path_of.to_owned()),
            io,
        }
    }

    /// Whether the disk (or the user's quota) is full.
    #[must_use]
    pub fn is_full(&self) -> bool {
        matches!(
            self.io.kind(),
            io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded
        )
    }
}

fn advice(e: &io::Error) -> &'static str {
    match e.kind() {
        io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded => {
            "the disk is full: free some space and try again (what was there before is unchanged)"
        }
        io::ErrorKind::PermissionDenied | io::ErrorKind::ReadOnlyFilesystem => {
            "make the folder writable, or choose another (what was there before is unchanged)"
        }
        _ => "what was there before is unchanged",
    }
}

/// Numbers this process's temporary siblings, so two writers at once never share one.
static CALLS: AtomicU64 = AtomicU64::new(0);

fn next_call() -> u64 {
    CALLS.fetch_add(1, Ordering::Relaxed)
}

thread_local! {
    /// Bytes this thread may still write, and bytes written, while a [`fault`] guard lives.
    static BUDGET: Cell<Option<(u64, u64)>> = const { Cell::new(None) };
    /// Where each file began in the bytes written, while a guard lives.
    static STARTS: RefCell<Vec<u64>> = const { RefCell::new(Vec::new()) };
    /// The folders this thread is staging: (temporary name, where it goes).
    static STAGING: RefCell<Vec<(PathBuf, PathBuf)>> = const { RefCell::new(Vec::new()) };
}

/// Notes that a file starts here, for a guard that counts.
fn file_starts() {
    BUDGET.with(|b| {
        if let Some((_, used)) = b.get() {
            STARTS.with(|s| s.borrow_mut().push(used));
        }
    });
}

/// How many of `want` bytes the fault budget lets through (all of them without a guard).
fn charge(want: usize) -> usize {
    BUDGET.with(|b| match b.get() {
        None => want,
        Some((left, used)) => {
            let n = want.min(usize::try_from(left).unwrap_or(usize::MAX));
            b.set(Some((left - n as u64, used + n as u64)));
            n
        }
    })
}

/// Fault injection for tests: this thread's writes through [`super`] fail with "no space left
/// on device" once a budget of bytes is spent, as on a disk that fills up mid-write.
#[doc(hidden)]
pub mod fault {
    use super::{BUDGET, STARTS};

    /// Active until dropped; restores whatever budget was active before.
    #[must_use = "the fault lasts as long as the guard"]
    pub struct Guard {
        before: Option<(u64, u64)>,
    }

    impl Guard {
        /// Bytes written through this module since the guard was made.
        #[must_use]
        pub fn written(&self) -> u64 {
            BUDGET.with(|b| b.get().map_or(0, |(_, used)| used))
        }

        /// Where each file written since the guard was made began, in those bytes: the
        /// places a fault is most telling (before a file's first byte, inside it).
        #[must_use]
        pub fn file_starts(&self) -> Vec<u64> {
            STARTS.with(|s| s.borrow().clone())
        }
    }

    impl Drop for Guard {
        fn drop(&mut self) {
            BUDGET.with(|b| b.set(self.before));
        }
    }

    /// Writes on this thread fail after `n` more bytes.
    pub fn fail_after(n: u64) -> Guard {
        let before = BUDGET.with(|b| b.replace(Some((n, 0))));
        STARTS.with(|s| s.borrow_mut().clear());
        Guard { before }
    }

    /// Counts this thread's bytes without failing (to learn how many a whole write takes).
    pub fn count() -> Guard {
        fail_after(u64::MAX)
    }
}

/// A file being written through the fault budget.
struct Budgeted(fs::File);

impl Write for Budgeted {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if buf.is_empty() {
            return Ok(0);
        }
        let n = charge(buf.len());
        if n == 0 {
            return Err(io::Error::new(
                io::ErrorKind::StorageFull,
                "no space left on device (injected by a test)",
            ));
        }
        self.0.write(&buf[..n])
    }

    fn flush(&mut self) -> io::Result<()> {
        self.0.flush()
    }
}

/// Syncs a folder, so a rename in it survives a power cut; some file systems refuse, which
/// costs nothing but that guarantee.
fn sync_dir(dir: &Path) {
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Writes `bytes` to `path` atomically: a hidden sibling is written, synced and renamed over
/// `path`. On failure the sibling is removed, `path` holds what it held before, and the error
/// names `path`.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_files(&[(path, bytes)])
}

/// Writes several files that belong together ([`write_file`] for each): every one is written
/// and synced under its hidden name before any is renamed into place, so a full disk leaves
/// all of them as they were, never some old and some new.
pub fn write_files(files: &[(&Path, &[u8])]) -> Result<(), WriteError> {
    let mut staged: Vec<(PathBuf, &Path)> = Vec::with_capacity(files.len());
    let remove = |staged: &[(PathBuf, &Path)]| {
        for (tmp, _) in staged {
            let _ = fs::remove_file(tmp);
        }
    };
    for &(path, bytes) in files {
        let tmp = layout::temp_sibling(path, Temp::File, next_call());
        file_starts();
        let written = (|| {
            let mut f = Budgeted(fs::File::create(&tmp)?);
            f.write_all(bytes)?;
            f.0.sync_all()
        })();
        staged.push((tmp, path));
        if let Err(e) = written {
            remove(&staged);
            return Err(WriteError::new(path, e));
        }
    }
    for (k, (tmp, path)) in staged.iter().enumerate() {
        if let Err(e) = fs::rename(tmp, path) {
            remove(&staged[k..]);
            return Err(WriteError::new(path, e));
        }
    }
    for (_, path) in &staged {
        sync_dir(layout::parent_of(path));
    }
    Ok(())
}

/// Writes an image to `path` as PNG, atomically (see [`write_file`]).
pub fn write_png<P>(
    path: &Path,
    img: &image::ImageBuffer<P, Vec<P::Subpixel>>,
) -> Result<(), WriteError>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    let mut png = Vec::new();
    img.write_to(&mut io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| WriteError::new(path, io::Error::other(e)))?;
    write_file(path, &png)
}

/// A folder being built under a hidden sibling name, published whole or not at all: dropped
/// unpublished (an error while filling it), it is removed.
#[derive(Debug)]
pub struct Staged {
    tmp: PathBuf,
    out: PathBuf,
    published: bool,
}

impl Staged {
    /// An empty temporary folder beside `out` (whose parent is created if missing).
    pub fn new(out: &Path) -> Result<Self, WriteError> {
        let parent = layout::parent_of(out);
        fs::create_dir_all(parent).map_err(|e| WriteError::new(parent, e))?;
        let tmp = layout::temp_sibling(out, Temp::Partial, next_call());
        if tmp.exists() {
            fs::remove_dir_all(&tmp).map_err(|e| WriteError::new(out, e))?;
        }
        fs::create_dir(&tmp).map_err(|e| WriteError::new(out, e))?;
        STAGING.with(|s| s.borrow_mut().push((tmp.clone(), out.to_owned())));
        Ok(Self {
            tmp,
            out: out.to_owned(),
            published: false,
        })
    }

    /// Where to write the folder's contents.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Renames the folder into place, removing what was there.
    pub fn publish(self) -> Result<(), WriteError> {
        self.publish_then(|| Ok(()))
    }

    /// Renames the folder into place and then runs `then` (a file that belongs with it). When
    /// the rename or `then` fails, the folder that was there is put back.
    pub fn publish_then<E: From<WriteError>>(
        mut self,
        then: impl FnOnce() -> Result<(), E>,
    ) -> Result<(), E> {
        let old = layout::temp_sibling(&self.out, Temp::Old, next_call());
        let had_old = self.out.exists();
        if had_old {
            fs::rename(&self.out, &old).map_err(|e| WriteError::new(&self.out, e))?;
        }
        let put_back = |out: &Path| {
            if had_old {
                let _ = fs::remove_dir_all(out);
                let _ = fs::rename(&old, out);
            }
        };
        if let Err(e) = fs::rename(&self.tmp, &self.out) {
            put_back(&self.out);
            return Err(WriteError::new(&self.out, e).into());
        }
        self.published = true;
        if let Err(e) = then() {
            // Our folder goes back to being a temporary one, and the old one returns.
            let _ = fs::rename(&self.out, &self.tmp);
            self.published = false;
            put_back(&self.out);
            return Err(e);
        }
        if had_old {
            // The new folder is in place; an old one left behind is hidden and harmless.
            let _ = fs::remove_dir_all(&old);
        }
        sync_dir(layout::parent_of(&self.out));
        Ok(())
    }

    /// Renames the folder into place, first moving what was there to `kept` (which must not
    /// exist); when the rename fails, the old folder is moved back.
    pub fn publish_keeping(mut self, kept: &Path) -> Result<(), WriteError> {
        let had_old = self.out.exists();
        if had_old {
            fs::rename(&self.out, kept).map_err(|e| WriteError::new(kept, e))?;
        }
        if let Err(e) = fs::rename(&self.tmp, &self.out) {
            if had_old {
                let _ = fs::rename(kept, &self.out);
            }
            return Err(WriteError::new(&self.out, e));
        }
        self.published = true;
        sync_dir(layout::parent_of(&self.out));
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        STAGING.with(|s| s.borrow_mut().retain(|(tmp, _)| *tmp != self.tmp));
        if !self.published {
            let _ = fs::remove_dir_all(&self.tmp);
        }
    }
}

/// Builds the folder `out` with `fill` (given the temporary folder to write into) and swaps it
/// in whole: on any failure nothing is left behind and the folder that was at `out` is still
/// there, as it was.
pub fn publish_dir<E: From<WriteError>>(
    out: &Path,
    fill: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let staged = Staged::new(out)?;
    fill(staged.path())?;
    staged.publish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(p: &Path) -> Vec<u8> {
        fs::read(p).unwrap()
    }

    /// Names in `dir`, sorted.
    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_write_that_fails_at_any_byte_leaves_the_old_file_and_no_temporary() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("session.json");
        write_file(&path, b"old contents\n").unwrap();
        let new: Vec<u8> = (0..5_000u32).map(|i| (i % 251) as u8).collect();
        for n in 0..new.len() as u64 {
            let _fault = fault::fail_after(n);
            let e = write_file(&path, &new).unwrap_err();
            assert!(e.is_full(), "{e}");
            let msg = e.to_string();
            assert!(
                msg.contains(&path.display().to_string()) && msg.contains("disk is full"),
                "{msg}"
            );
            assert_eq!(read(&path), b"old contents\n", "after {n} bytes");
            assert_eq!(names(tmp.path()), ["session.json"], "after {n} bytes");
        }
        let counted = fault::count();
        write_file(&path, &new).unwrap();
        assert_eq!(counted.written(), new.len() as u64);
        assert_eq!(read(&path), new);
    }

    #[test]
    fn files_written_together_all_stay_old_when_any_of_them_fails() {
        let tmp = tempfile::tempdir().unwrap();
        let (a, b) = (
            tmp.path().join("elements.json"),
            tmp.path().join("reg.json"),
        );
        write_files(&[(&a, b"old a"), (&b, b"old b")]).unwrap();
        let (new_a, new_b) = ([b'a'; 400], [b'b'; 600]);
        for n in 0..1_000 {
            let _fault = fault::fail_after(n);
            let e = write_files(&[(&a, &new_a), (&b, &new_b)]).unwrap_err();
            let named = if n < 400 { &a } else { &b };
            assert!(
                e.to_string().contains(&named.display().to_string()),
                "{n}: {e}"
            );
            assert_eq!(
                (read(&a), read(&b)),
                (b"old a".to_vec(), b"old b".to_vec()),
                "{n}"
            );
            assert_eq!(
                names(tmp.path()),
                ["elements.json", "reg.json"],
                "after {n} bytes"
            );
        }
        write_files(&[(&a, &new_a), (&b, &new_b)]).unwrap();
        assert_eq!((read(&a), read(&b)), (new_a.to_vec(), new_b.to_vec()));
    }

    #[test]
    fn a_folder_that_fails_while_filling_leaves_the_old_one_whole() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("scene");
        let fill = |dir: &Path| -> Result<(), WriteError> {
            write_file(&dir.join("a.txt"), &[b'a'; 300])?;
            fs::create_dir(dir.join("sub")).map_err(|e| WriteError::new(dir, e))?;
            write_file(&dir.join("sub/b.txt"), &[b'b'; 700])
        };
        publish_dir(&out, |d: &Path| write_file(&d.join("old.txt"), b"old")).unwrap();
        for n in 0..1_000 {
            let _fault = fault::fail_after(n);
            assert!(publish_dir(&out, fill).is_err(), "{n}");
            assert_eq!(names(&out), ["old.txt"], "after {n} bytes");
            assert_eq!(names(tmp.path()), ["scene"], "after {n} bytes");
        }
        publish_dir(&out, fill).unwrap();
        assert_eq!(names(&out), ["a.txt", "sub"]);
        assert_eq!(names(tmp.path()), ["scene"], "the old folder is removed");
    }

    #[test]
    fn a_failing_companion_write_puts_the_old_folder_back() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("elements");
        publish_dir(&out, |d: &Path| write_file(&d.join("e0.png"), b"old")).unwrap();
        let staged = Staged::new(&out).unwrap();
        write_file(&staged.path().join("e0.png"), b"new").unwrap();
        let r = staged.publish_then(|| {
            Err(WriteError::new(
                &tmp.path().join("elements.json"),
                io::Error::other("boom"),
            ))
        });
        assert!(r.unwrap_err().to_string().contains("elements.json"));
        assert_eq!(read(&out.join("e0.png")), b"old");
        assert_eq!(names(tmp.path()), ["elements"]);
    }

    #[test]
    fn a_kept_folder_moves_aside_and_comes_back_when_the_swap_fails() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("a.sumie");
        let kept = tmp.path().join("a.sumie.previous");
        publish_dir(&out, |d: &Path| write_file(&d.join("session.json"), b"1")).unwrap();
        let staged = Staged::new(&out).unwrap();
        write_file(&staged.path().join("session.json"), b"2").unwrap();
        staged.publish_keeping(&kept).unwrap();
        assert_eq!(read(&out.join("session.json")), b"2");
        assert_eq!(read(&kept.join("session.json")), b"1");
        // `kept` is taken: the old session stays where it is, and nothing is lost.
        fs::create_dir(tmp.path().join("taken")).unwrap();
        fs::write(tmp.path().join("taken/x"), b"x").unwrap();
        let staged = Staged::new(&out).unwrap();
        let e = staged
            .publish_keeping(&tmp.path().join("taken"))
            .unwrap_err();
        assert!(e.to_string().contains("taken"), "{e}");
        assert_eq!(read(&out.join("session.json")), b"2");
        assert_eq!(names(tmp.path()), ["a.sumie", "a.sumie.previous", "taken"]);
    }

    #[test]
    fn a_file_in_a_staged_folder_is_named_where_it_will_be() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("scene");
        let _fault = fault::fail_after(3);
        let e = publish_dir(&out, |d: &Path| {
            write_file(&d.join("plant.glb"), b"glTF....")
        })
        .unwrap_err();
        assert_eq!(e.path, out.join("plant.glb"));
    }

    #[test]
    fn two_folders_staged_at_once_get_different_names() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("scene");
        let a = Staged::new(&out).unwrap();
        let b = Staged::new(&out).unwrap();
        assert_ne!(a.path(), b.path());
        drop((a, b));
        assert!(
            names(tmp.path()).is_empty(),
            "unpublished folders are removed"
        );
    }
}
