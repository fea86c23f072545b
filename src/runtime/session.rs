//! The session folder on disk: written whole into a temporary sibling and renamed into place
//! ([`crate::publish`]), so a folder that looks complete always is; files inside are written
//! temp-fsync-rename, and a failed write leaves the previous file as it was.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::layout;
use crate::pipeline::{Method, Proposal};
use crate::publish::{self, Staged, WriteError};
use crate::scene::{
    Decision, ElementEntry, ElementsFile, ProposedElement, RegistrationFile, ScanRef, SessionFile,
    SessionInputs, SessionProposal,
};

pub use crate::scene::{
    ARRIVAL_PNG, BARE_PNG, ELEMENTS_DIR, ELEMENTS_JSON, PROPOSAL_DIR, REGISTRATION_JSON,
    SESSION_JSON,
};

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
    let staged = Staged::new(out)?;
    for sub in [ELEMENTS_DIR, PROPOSAL_DIR] {
        let d = staged.path().join(sub);
        fs::create_dir_all(&d).map_err(|io| WriteError {
            path: out.join(sub),
            io,
        })?;
    }
    fill(staged.path(), out, src, p, decisions)?;
    if out.exists() {
        let kept = keep_aside(out)?;
        staged.publish_keeping(&kept)?;
        Ok(Some(kept))
    } else {
        staged.publish()?;
        Ok(None)
    }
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
            .map(|n| layout::reviewed_of(out, n))
            .find(|p| !p.exists())
            .context("no free name for the reviewed session");
    }
    let previous = layout::previous_of(out);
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

/// The scan as the session uses it: the user's file, or when it lay turned on the scanner an
/// upright copy written into the session (`dir`, published as `out`).
fn upright_scan(dir: &Path, out: &Path, src: &Sources, p: &Proposal) -> Result<String> {
    if p.scan_turns == 0 {
        return Ok(absolute(src.scan));
    }
    let img = crate::budget::open_image(src.scan, crate::budget::Kind::Scan)
        .with_context(|| format!("reading the scan {} to turn it upright", src.scan.display()))?;
    let upright = match p.scan_turns {
        1 => img.rotate90(),
        2 => img.rotate180(),
        _ => img.rotate270(),
    };
    let path = dir.join(layout::UPRIGHT_SCAN);
    // A 16-bit scan stays 16-bit.
    if upright.color().bytes_per_pixel() > upright.color().channel_count() {
        publish::write_png(&path, &upright.to_rgb16())?;
    } else {
        publish::write_png(&path, &upright.to_rgb8())?;
    }
    let parent = layout::parent_of(out);
    let name = out.file_name().context("the session folder has no name")?;
    Ok(fs::canonicalize(parent)
        .unwrap_or_else(|_| parent.to_owned())
        .join(name)
        .join(layout::UPRIGHT_SCAN)
        .display()
        .to_string())
}

fn fill(
    dir: &Path,
    out: &Path,
    src: &Sources,
    p: &Proposal,
    decisions: Vec<Decision>,
) -> Result<()> {
    let scan_file = upright_scan(dir, out, src, p)?;
    let mut proposed = Vec::with_capacity(p.elements.len());
    let mut entries = Vec::with_capacity(p.elements.len());
    for (k, e) in p.elements.iter().enumerate() {
        let image = format!("{ELEMENTS_DIR}/element_{k:03}.png");
        let kept = format!("{PROPOSAL_DIR}/element_{k:03}.png");
        let img = image::RgbaImage::from_raw(e.bbox.width, e.bbox.height, e.rgba.clone())
            .context("an element crop has the wrong size")?;
        for name in [&image, &kept] {
            publish::write_png(&dir.join(name), &img)?;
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
            publish::write_png(&dir.join(&image), &img)?;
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
            file: scan_file.clone(),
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
            scan: scan_file,
            scan_width: p.scan_width,
            scan_height: p.scan_height,
            scan_turned_from: (p.scan_turns != 0).then(|| absolute(src.scan)),
            scan_quarter_turns: p.scan_turns,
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
    let arrival = dir.join(ARRIVAL_PNG);
    let timing = layout::parent_of(&arrival);
    fs::create_dir_all(timing).map_err(|io| WriteError {
        path: timing.to_owned(),
        io,
    })?;
    // Both timing maps are 16-bit grey PNGs of frame index + 1 (crate::timing).
    let write_map = |path: &Path, m: &crate::timing::ArrivalMap| -> Result<()> {
        let img: image::ImageBuffer<image::Luma<u16>, Vec<u16>> =
            image::ImageBuffer::from_raw(m.width, m.height, m.cells.clone())
                .with_context(|| format!("{} has the wrong size", path.display()))?;
        publish::write_png(path, &img)?;
        Ok(())
    };
    write_map(&arrival, &p.arrival)?;
    // The intervals, where the method gave any (the paper's method gives none).
    if p.bare.cells.iter().any(|&c| c != 0) {
        write_map(&dir.join(BARE_PNG), &p.bare)?;
    } else {
        // A session written again must not keep another run's intervals.
        match fs::remove_file(dir.join(BARE_PNG)) {
            Err(io) if io.kind() != std::io::ErrorKind::NotFound => {
                return Err(WriteError {
                    path: dir.join(BARE_PNG),
                    io,
                }
                .into());
            }
            _ => {}
        }
    }
    publish::write_file(&dir.join(REGISTRATION_JSON), &json(&registration))?;
    publish::write_file(&dir.join(ELEMENTS_JSON), &json(&elements))?;
    publish::write_file(&dir.join(SESSION_JSON), &json(&session))?;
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
    #[error(transparent)]
    Outside(#[from] crate::confine::Outside),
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
    from_bytes(dir, &bytes)
}

/// `bytes` as `dir/session.json`: refused when corrupt, foreign, newer, or naming an image
/// outside `dir`; every error names the file.
pub fn from_bytes(dir: &Path, bytes: &[u8]) -> std::result::Result<SessionFile, OpenError> {
    let path = dir.join(SESSION_JSON);
    let session = parse(bytes).map_err(|e| match e {
        ParseError::Newer(version) => OpenError::Newer {
            path: path.clone(),
            version,
        },
        ParseError::Bad(message) => OpenError::Corrupt {
            path: path.clone(),
            message,
        },
    })?;
    // The review and its export read these crops: they must be the folder's own.
    for (i, e) in session.proposal.elements.iter().enumerate() {
        crate::confine::within(
            dir,
            &e.image,
            &path,
            &format!("proposal.elements[{i}].image"),
        )?;
    }
    Ok(session)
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

/// Saves a session's decisions (and everything else in it) over `dir/session.json`; the bytes
/// written. On failure (a full disk, say) the file on disk is the one saved before, whole, and
/// the error names it: the caller keeps the session in memory and tries again.
pub fn save(dir: &Path, s: &SessionFile) -> Result<Vec<u8>, WriteError> {
    let bytes = json(s);
    publish::write_file(&dir.join(SESSION_JSON), &bytes)?;
    Ok(bytes)
}
