//! The session folder on disk: written whole into a temporary sibling and renamed into place,
//! so a folder that looks complete always is; files inside are written temp-fsync-rename.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::pipeline::{Method, Proposal};
use crate::scene::{
    Decision, ElementEntry, ElementsFile, ProposedElement, RegistrationFile, ScanRef, SessionFile,
    SessionInputs, SessionProposal,
};

pub use crate::scene::{
    ARRIVAL_PNG, ELEMENTS_DIR, ELEMENTS_JSON, PROPOSAL_DIR, REGISTRATION_JSON, SESSION_JSON,
};

/// Writes `bytes` to `path` atomically: a temporary file beside it, fsynced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let mut f = fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    f.write_all(bytes)
        .with_context(|| format!("writing {}", tmp.display()))?;
    f.sync_all()
        .with_context(|| format!("syncing {}", tmp.display()))?;
    drop(f);
    fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

fn json<T: serde::Serialize>(v: &T) -> Vec<u8> {
    let mut s = serde_json::to_string_pretty(v).expect("session types serialise");
    s.push('\n');
    s.into_bytes()
}

/// Whether `dir` is a sumie session folder.
#[must_use]
pub fn is_session(dir: &Path) -> bool {
    dir.join(SESSION_JSON).is_file()
}

/// Refuses an `--out` that holds something other than a session.
pub fn check_out(out: &Path) -> Result<()> {
    if out.exists() {
        if !out.is_dir() {
            bail!(
                "--out {} is a file, not a folder; choose another --out",
                out.display()
            );
        }
        let empty = fs::read_dir(out)
            .with_context(|| format!("reading {}", out.display()))?
            .next()
            .is_none();
        if !empty && !is_session(out) {
            bail!(
                "--out {} is not empty and is not a sumie session (no {SESSION_JSON}); choose an empty or new folder",
                out.display()
            );
        }
    }
    Ok(())
}

/// What a session is made from, for `session.json`.
pub struct Sources<'a> {
    pub video: &'a Path,
    pub scan: &'a Path,
    pub method: Method,
    pub merge: bool,
}

/// Writes the whole session folder for an accepted proposal to `out`. An existing session
/// there is kept as `<out>.previous`, or as `<out>.reviewed-N` when a curator decided in it;
/// the path it was kept at, if any.
pub fn write(
    out: &Path,
    src: &Sources,
    p: &Proposal,
    decisions: Vec<Decision>,
) -> Result<Option<PathBuf>> {
    check_out(out)?;
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    let name = out
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("session");
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    if tmp.exists() {
        fs::remove_dir_all(&tmp)
            .with_context(|| format!("removing the stale {}", tmp.display()))?;
    }
    for sub in [ELEMENTS_DIR, PROPOSAL_DIR] {
        fs::create_dir_all(tmp.join(sub)).with_context(|| format!("creating {}", tmp.display()))?;
    }
    let result = fill(&tmp, src, p, decisions);
    if let Err(e) = result {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let kept = if out.exists() {
        let kept = keep_aside(out)?;
        fs::rename(out, &kept)
            .with_context(|| format!("keeping the old session as {}", kept.display()))?;
        Some(kept)
    } else {
        None
    };
    fs::rename(&tmp, out)
        .with_context(|| format!("moving the new session into {}", out.display()))?;
    Ok(kept)
}

/// Where the session in `out` goes when a new one replaces it: `out.previous` (replacing an
/// older one there), but a session a curator has decided in is never replaced: it goes to the
/// first free `out.reviewed-N`.
fn keep_aside(out: &Path) -> Result<PathBuf> {
    let reviewed = read(out).is_ok_and(|s| {
        s.decisions
            .iter()
            .any(|d| !matches!(d, Decision::AcceptAll))
    });
    if reviewed {
        return (1..=u32::MAX)
            .map(|n| PathBuf::from(format!("{}.reviewed-{n}", out.display())))
            .find(|p| !p.exists())
            .context("no free name for the reviewed session");
    }
    let previous = PathBuf::from(format!("{}.previous", out.display()));
    if previous.exists() {
        fs::remove_dir_all(&previous)
            .with_context(|| format!("removing {}", previous.display()))?;
    }
    Ok(previous)
}

/// Pixels with any alpha in an RGBA buffer.
fn area(rgba: &[u8]) -> u64 {
    rgba.chunks_exact(4).filter(|p| p[3] > 0).count() as u64
}

fn absolute(p: &Path) -> String {
    fs::canonicalize(p)
        .unwrap_or_else(|_| p.to_owned())
        .display()
        .to_string()
}

fn fill(dir: &Path, src: &Sources, p: &Proposal, decisions: Vec<Decision>) -> Result<()> {
    let mut proposed = Vec::with_capacity(p.elements.len());
    let mut entries = Vec::with_capacity(p.elements.len());
    for (k, e) in p.elements.iter().enumerate() {
        let image = format!("{ELEMENTS_DIR}/element_{k:03}.png");
        let kept = format!("{PROPOSAL_DIR}/element_{k:03}.png");
        let img = image::RgbaImage::from_raw(e.bbox.width, e.bbox.height, e.rgba.clone())
            .context("an element crop has the wrong size")?;
        for name in [&image, &kept] {
            let path = dir.join(name);
            img.save(&path)
                .with_context(|| format!("writing {}", path.display()))?;
        }
        proposed.push(ProposedElement {
            id: k as u32,
            order: k as u32,
            keyframe: e.keyframe,
            first_frame: e.first_frame,
            strokes: e.strokes,
            bbox_px: e.bbox,
            image: kept,
            area: area(&e.rgba),
            part_of: None,
            frames: Some([e.first_frame, e.last_frame]),
            role: e.role,
        });
        entries.push(ElementEntry {
            id: k as u32,
            image,
            order: k as u32,
            keyframe: e.keyframe,
            strokes: e.strokes,
            bbox_px: e.bbox,
            bbox: e.bbox.normalised(p.scan_width, p.scan_height),
            frames: Some([e.first_frame, e.last_frame]),
            role: e.role,
        });
    }
    // Strokes of merged elements, numbered after the elements.
    let mut next_id = p.elements.len() as u32;
    for (k, e) in p.elements.iter().enumerate() {
        for (j, part) in e.parts.iter().enumerate() {
            let image = format!("{PROPOSAL_DIR}/element_{k:03}_stroke_{j}.png");
            let img =
                image::RgbaImage::from_raw(part.bbox.width, part.bbox.height, part.rgba.clone())
                    .context("a stroke crop has the wrong size")?;
            let path = dir.join(&image);
            img.save(&path)
                .with_context(|| format!("writing {}", path.display()))?;
            proposed.push(ProposedElement {
                id: next_id,
                order: k as u32,
                keyframe: part.keyframe,
                first_frame: part.first_frame,
                strokes: 1,
                bbox_px: part.bbox,
                image,
                area: area(&part.rgba),
                part_of: Some(k as u32),
                frames: Some([part.first_frame, part.last_frame]),
                role: e.role,
            });
            next_id += 1;
        }
    }
    let anchor_norm = crate::scene::Point {
        x: p.anchor.x / f64::from(p.scan_width),
        y: p.anchor.y / f64::from(p.scan_height),
    };
    let elements = ElementsFile {
        format: ElementsFile::FORMAT.to_owned(),
        version: ElementsFile::VERSION,
        scan: ScanRef {
            file: absolute(src.scan),
            width: p.scan_width,
            height: p.scan_height,
        },
        anchor: anchor_norm,
        fps: (p.video.fps > 0.0).then_some(p.video.fps),
        elements: entries,
    };
    let registration = RegistrationFile {
        segments: p.segments.clone(),
        lens: p.lens,
    };
    let session = SessionFile {
        format: SessionFile::FORMAT.to_owned(),
        version: SessionFile::VERSION,
        inputs: SessionInputs {
            video: absolute(src.video),
            video_width: p.video.width,
            video_height: p.video.height,
            fps: p.video.fps,
            frames: p.video.frames,
            scan: absolute(src.scan),
            scan_width: p.scan_width,
            scan_height: p.scan_height,
        },
        proposal: SessionProposal {
            method: match src.method {
                Method::Arrival => "arrival",
                Method::Paper => "paper",
            }
            .to_owned(),
            merge: src.merge,
            registration: p.segments.clone(),
            scan_sheet: p.scan_sheet,
            candidates: p.candidates.clone(),
            elements: proposed,
            anchor: p.anchor,
            agreement: p.agreement,
            residual_px: p.residual_px,
            lens: p.lens,
            specks: p.specks.clone(),
            warnings: p.warnings.clone(),
            params: p.params.clone(),
        },
        decisions,
        undone: Vec::new(),
        place: crate::scene::ReviewPlace::default(),
        exported: None,
    };
    p.arrival
        .write(&dir.join(ARRIVAL_PNG))
        .context("writing the arrival map")?;
    write_atomic(&dir.join(REGISTRATION_JSON), &json(&registration))?;
    write_atomic(&dir.join(ELEMENTS_JSON), &json(&elements))?;
    write_atomic(&dir.join(SESSION_JSON), &json(&session))?;
    Ok(())
}

/// Why a session folder could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error(
        "{0} is not a sumie session folder (it has no {SESSION_JSON}); make one with `sumie VIDEO SCAN --out DIR`"
    )]
    NotASession(PathBuf),
    #[error(
        "{path} is not a sumie session file: {message}. It is left as it is; an earlier copy may be in the folder's .previous or .reviewed-N sibling, or run the pipeline again"
    )]
    Corrupt { path: PathBuf, message: String },
    #[error(
        "{path} is format version {version}, newer than this sumie reads ({}); use a newer sumie. The file is left as it is",
        SessionFile::VERSION
    )]
    Newer { path: PathBuf, version: u32 },
    #[error("reading {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Reads `dir/session.json`, refusing a corrupt, foreign or newer one (never touching it).
pub fn read(dir: &Path) -> std::result::Result<SessionFile, OpenError> {
    let path = dir.join(SESSION_JSON);
    if !path.is_file() {
        return Err(OpenError::NotASession(dir.to_owned()));
    }
    let bytes = fs::read(&path).map_err(|source| OpenError::Io {
        path: path.clone(),
        source,
    })?;
    parse(&bytes).map_err(|e| match e {
        ParseError::Newer(version) => OpenError::Newer { path, version },
        ParseError::Bad(message) => OpenError::Corrupt { path, message },
    })
}

enum ParseError {
    Newer(u32),
    Bad(String),
}

fn parse(bytes: &[u8]) -> std::result::Result<SessionFile, ParseError> {
    #[derive(serde::Deserialize)]
    struct Head {
        format: String,
        version: u32,
    }
    let head: Head = serde_json::from_slice(bytes).map_err(|e| ParseError::Bad(e.to_string()))?;
    if head.format != SessionFile::FORMAT {
        return Err(ParseError::Bad(format!(
            "its format is {:?}, not {:?}",
            head.format,
            SessionFile::FORMAT
        )));
    }
    if head.version > SessionFile::VERSION {
        return Err(ParseError::Newer(head.version));
    }
    serde_json::from_slice(bytes).map_err(|e| ParseError::Bad(e.to_string()))
}

/// Saves a session's decisions (and everything else in it) over `dir/session.json`.
pub fn save(dir: &Path, s: &SessionFile) -> Result<Vec<u8>> {
    let bytes = json(s);
    write_atomic(&dir.join(SESSION_JSON), &bytes)?;
    Ok(bytes)
}
