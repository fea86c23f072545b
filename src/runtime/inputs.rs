//! What a user most often gets wrong on the command line, caught before any work and named
//! with the fix: a VIDEO and SCAN given the other way round, a path that does not exist (with
//! the nearest name beside it), an empty file, and a folder that is not a session or has no
//! exported elements yet.

use std::io::Read as _;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};

/// What the first bytes of a file say it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Image,
    Video,
    Other,
}

fn sniff(path: &Path) -> Kind {
    let mut head = [0u8; 16];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    let h = &head[..n];
    let image = h.starts_with(b"\x89PNG")
        || h.starts_with(&[0xFF, 0xD8, 0xFF])
        || h.starts_with(b"II*\0")
        || h.starts_with(b"MM\0*")
        || h.starts_with(b"BM");
    // MP4/MOV ("....ftyp"), Matroska/WebM (EBML), AVI (RIFF....AVI ).
    let video = (h.len() >= 8 && &h[4..8] == b"ftyp")
        || h.starts_with(&[0x1A, 0x45, 0xDF, 0xA3])
        || (h.starts_with(b"RIFF") && h.len() >= 12 && &h[8..12] == b"AVI ");
    if image {
        Kind::Image
    } else if video {
        Kind::Video
    } else {
        Kind::Other
    }
}

/// The name in `path`'s folder closest to its own, if one is close (a typo).
fn nearest(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?.to_string_lossy().into_owned();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    };
    let (best, d) = std::fs::read_dir(&dir)
        .ok()?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .map(|n| {
            let d = strsim::damerau_levenshtein(&n, &name);
            (n, d)
        })
        .min_by_key(|(_, d)| *d)?;
    (d <= (name.chars().count() / 3).max(2)).then(|| path.with_file_name(best))
}

/// `what path does not exist`, with the nearest name beside it if there is one.
fn missing(what: &str, path: &Path) -> anyhow::Error {
    let hint = nearest(path).map_or_else(
        || "check the path".to_owned(),
        |p| format!("did you mean {}?", p.display()),
    );
    anyhow::anyhow!("{what} {} does not exist: {hint}", path.display())
}

/// Refuses a missing or empty file, naming which of the two it was given as.
fn present(what: &str, path: &Path) -> Result<()> {
    if !path.exists() {
        return Err(missing(what, path));
    }
    if path.is_file() && std::fs::metadata(path).is_ok_and(|m| m.len() == 0) {
        bail!(
            "{what} {} is empty (0 bytes): the copy was cut short or never finished; copy it again",
            path.display()
        );
    }
    Ok(())
}

/// Checks a VIDEO and SCAN before the pipeline reads them.
pub fn check_pair(video: &Path, scan: &Path) -> Result<()> {
    present("the VIDEO", video)?;
    present("the SCAN", scan)?;
    match (sniff(video), sniff(scan)) {
        (Kind::Image, Kind::Video | Kind::Other) => bail!(
            "VIDEO and SCAN look swapped: {} is an image and {} is not. The video comes first: sumie {} {}",
            video.display(),
            scan.display(),
            scan.display(),
            video.display()
        ),
        (_, Kind::Video) => bail!(
            "the SCAN {} is a video, not an image: give the painting's scan (PNG, JPEG or TIFF) after the video",
            scan.display()
        ),
        _ => Ok(()),
    }
}

/// Explains a single path that is neither a session folder nor a folder of sessions.
pub fn lone_path(path: &Path) -> anyhow::Error {
    if !path.exists() {
        return missing("the path", path);
    }
    if path.is_file() {
        return anyhow::anyhow!(
            "{} is a file: give a VIDEO and its SCAN (sumie VIDEO SCAN), or a session folder to reopen",
            path.display()
        );
    }
    anyhow::anyhow!(
        "give a VIDEO and a SCAN, or a session folder to reopen (or a subcommand); see sumie --help"
    )
}

/// Refuses a folder with no elements.json for commands that need one, saying why it has none.
/// For `export`, a folder that is no session at all is left to the exporter's own message.
pub fn check_elements(dir: &Path, command: &str) -> Result<()> {
    if !dir.exists() {
        return Err(missing("the session folder", dir));
    }
    if dir.join(super::session::ELEMENTS_JSON).is_file()
        || (command == "export" && !super::session::is_session(dir))
    {
        return Ok(());
    }
    if super::session::is_session(dir) {
        let how = if command == "export" {
            format!(
                "open it in the review (`sumie {}`) and export with E",
                dir.display()
            )
        } else {
            format!(
                "run `sumie export {}` (or export with E in the review)",
                dir.display()
            )
        };
        bail!(
            "{} is a session with no elements.json yet, which `sumie {command}` needs: {how}",
            dir.display()
        );
    }
    bail!(
        "{} is not a sumie session folder (it has neither session.json nor elements.json); make one with `sumie --auto VIDEO SCAN --out DIR`",
        dir.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn swapped_missing_and_empty_inputs_are_named_with_the_fix() {
        let d = tempfile::tempdir().unwrap();
        let (video, scan) = (d.path().join("capture.mp4"), d.path().join("scan.png"));
        std::fs::write(&video, b"\0\0\0\x18ftypmp42rest").unwrap();
        std::fs::write(&scan, b"\x89PNG\r\n\x1a\nrest").unwrap();
        assert!(check_pair(&video, &scan).is_ok());
        let e = check_pair(&scan, &video).unwrap_err().to_string();
        assert!(e.starts_with("VIDEO and SCAN look swapped"), "{e}");
        assert!(
            e.ends_with(&format!("sumie {} {}", video.display(), scan.display())),
            "{e}"
        );
        let e = check_pair(&d.path().join("captur.mp4"), &scan)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("does not exist: did you mean") && e.contains("capture.mp4"),
            "{e}"
        );
        let empty = d.path().join("empty.mp4");
        std::fs::write(&empty, b"").unwrap();
        let e = check_pair(&empty, &scan).unwrap_err().to_string();
        assert!(e.contains("empty.mp4 is empty (0 bytes)"), "{e}");
        let e = check_pair(&video, &video).unwrap_err().to_string();
        assert!(e.contains("is a video, not an image"), "{e}");
    }

    #[test]
    fn a_session_path_with_a_typo_points_at_the_real_one() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir(d.path().join("orchid.sumie")).unwrap();
        let e = lone_path(&d.path().join("orchid.sumi")).to_string();
        assert!(
            e.contains("did you mean") && e.contains("orchid.sumie"),
            "{e}"
        );
        let e = lone_path(&d.path().join("zzzzzzzzzz")).to_string();
        assert!(e.contains("does not exist: check the path"), "{e}");
    }

    #[test]
    fn a_folder_without_elements_json_says_what_to_do() {
        let d = tempfile::tempdir().unwrap();
        let e = check_elements(d.path(), "sheet").unwrap_err().to_string();
        assert!(e.contains("is not a sumie session folder"), "{e}");
        std::fs::write(d.path().join("session.json"), "{}").unwrap();
        let e = check_elements(d.path(), "sheet").unwrap_err().to_string();
        assert!(
            e.contains("no elements.json yet") && e.contains("sumie export"),
            "{e}"
        );
        let e = check_elements(d.path(), "export").unwrap_err().to_string();
        assert!(e.contains("export with E"), "{e}");
    }
}
