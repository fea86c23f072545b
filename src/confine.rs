//! A session folder is self-contained: every path its files name for sumie to read (element
//! and proposal images) must stay inside it once resolved, symlinks included. Folders travel
//! between people, and one whose `image` says `../../../home/you/secret.png` must not pull that
//! file into a scene someone then shares. The capture's inputs (`session.json`'s
//! `inputs.video`/`inputs.scan`, `elements.json`'s `scan.file`) are absolute by design and are
//! not covered: see README.md, "Guarantees".

use std::path::{Component, Path, PathBuf};

/// A path in a session file that leads outside the session folder.
#[derive(Debug, thiserror::Error)]
#[error(
    "{}: {field} is {value:?}, which {why}; a session folder's paths must stay inside it (relative, not out through `..` or a symlink). If the folder came from someone else, ask them for one sumie wrote",
    file.display()
)]
pub struct Outside {
    /// The file that names the path (`…/elements.json`).
    pub file: PathBuf,
    /// Which field (`elements[2].image`).
    pub field: String,
    pub value: String,
    pub why: &'static str,
}

/// `dir/rel`, once `rel` (named by `field` of `file`) is known to stay inside `dir`: relative,
/// never out through `..`, and, where it exists, resolving (symlinks followed) to a place in
/// `dir`. A path that does not exist yet only has to stay inside by its name.
pub fn within(dir: &Path, rel: &str, file: &Path, field: &str) -> Result<PathBuf, Outside> {
    let outside = |why| Outside {
        file: file.to_owned(),
        field: field.to_owned(),
        value: rel.to_owned(),
        why,
    };
    if rel.is_empty() {
        return Err(outside("is empty"));
    }
    let mut depth = 0usize;
    for c in Path::new(rel).components() {
        match c {
            Component::Prefix(_) | Component::RootDir => return Err(outside("is absolute")),
            Component::CurDir => {}
            Component::ParentDir => {
                depth = depth
                    .checked_sub(1)
                    .ok_or_else(|| outside("leads out of the folder through `..`"))?;
            }
            Component::Normal(_) => depth += 1,
        }
    }
    let path = dir.join(rel);
    if std::fs::symlink_metadata(&path).is_err() {
        return Ok(path);
    }
    let (Ok(real), Ok(home)) = (std::fs::canonicalize(&path), std::fs::canonicalize(dir)) else {
        return Err(outside("is a symlink that leads nowhere"));
    };
    if real.starts_with(&home) {
        Ok(path)
    } else {
        Err(outside("leads outside the folder through a symlink"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn why(dir: &Path, rel: &str) -> Option<String> {
        within(dir, rel, &dir.join("elements.json"), "elements[0].image")
            .err()
            .map(|e| e.to_string())
    }

    #[test]
    fn paths_inside_the_folder_are_kept() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        std::fs::create_dir_all(d.join("elements")).unwrap();
        std::fs::write(d.join("elements/e.png"), b"x").unwrap();
        std::os::unix::fs::symlink(d.join("elements/e.png"), d.join("elements/link.png")).unwrap();
        for rel in [
            "elements/e.png",
            "./elements/e.png",
            "elements/../elements/e.png",
            "elements/link.png",
            "elements/not-yet.png",
        ] {
            assert_eq!(why(d, rel), None, "{rel}");
            assert_eq!(within(d, rel, d, "f").unwrap(), d.join(rel));
        }
    }

    #[test]
    fn paths_out_of_the_folder_are_errors_naming_the_file_and_field() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("s.sumie");
        std::fs::create_dir_all(d.join("elements")).unwrap();
        std::fs::write(tmp.path().join("secret.png"), b"x").unwrap();
        std::os::unix::fs::symlink(tmp.path().join("secret.png"), d.join("elements/e.png"))
            .unwrap();
        std::os::unix::fs::symlink(tmp.path(), d.join("up")).unwrap();
        std::os::unix::fs::symlink(d.join("gone"), d.join("dangling.png")).unwrap();
        for (rel, reason) in [
            ("../../../etc/hostname", "through `..`"),
            ("elements/../../secret.png", "through `..`"),
            ("/etc/hostname", "absolute"),
            ("", "empty"),
            ("elements/e.png", "through a symlink"),
            ("up/secret.png", "through a symlink"),
            ("dangling.png", "leads nowhere"),
        ] {
            let e = why(&d, rel).unwrap_or_else(|| panic!("{rel:?} was let through"));
            assert!(
                e.contains("s.sumie/elements.json: elements[0].image") && e.contains(reason),
                "{rel:?}: {e}"
            );
        }
    }
}
