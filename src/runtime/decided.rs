//! Writing the curator's result: elements.json, elements/*.png and registration.json as the
//! decisions make them (rejected elements left out, merged ones composited, elements cut by
//! time or region composited from the scan, crops moved by a corrected registration), from
//! the pipeline's crops kept in proposal/. Every element keeps the id the review shows it
//! under. The whole elements/ folder is built aside and swapped in with elements.json and
//! registration.json ([`crate::publish::Staged`]), so a reader never sees half of it, and a
//! failed write leaves them as they were.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use image::RgbaImage;

use super::session::{ELEMENTS_DIR, ELEMENTS_JSON, REGISTRATION_JSON};
use crate::budget::Kind;
use crate::layout::{self, Temp};
use crate::pipeline::Params;
use crate::pipeline::scan_ink::PALE;
use crate::publish::{self, Staged};
use crate::review::Ink;
use crate::review::derive::{Derived, Element, ElementState};
use crate::scene::{
    BoxPx, ElementEntry, ElementsFile, Mat3, Point, RegistrationFile, ScanRef, SessionFile, apply,
    invert, mul,
};

/// The scan at full resolution and which of its pixels are ink, loaded once per export.
struct ScanInk {
    rgba: RgbaImage,
    ink: Vec<bool>,
}

impl ScanInk {
    /// The pipeline's own judgement of the scan's ink, with the parameters of the run
    /// session.json records (grain on rice paper is paper, not ink). A pixel it calls pale is
    /// ink here: only cells where the video saw ink arrive are ever cut, which is the
    /// evidence the pipeline asks of pale wash too.
    fn load(session: &SessionFile) -> Result<Self> {
        let path = &session.inputs.scan;
        let rgba = crate::budget::open_image(Path::new(path), Kind::Scan)
            .with_context(|| format!("reading the scan {path} to cut elements from it"))?
            .to_rgba8();
        let params: Params = session
            .proposal
            .params
            .as_ref()
            .and_then(|p| serde_json::from_value(p.clone()).ok())
            .unwrap_or_default();
        let found = crate::pipeline::scan::pixel_ink(Path::new(path), &params)
            .with_context(|| format!("finding the ink of the scan {path} to cut elements"))?;
        if (found.width, found.height) != (rgba.width() as usize, rgba.height() as usize) {
            bail!("the scan {path} changed while it was read; export again");
        }
        let ink = found.level.iter().map(|l| *l >= PALE).collect();
        Ok(Self { rgba, ink })
    }
}

/// Writes `dir/elements.json`, `dir/elements/` and `dir/registration.json` for `derived`;
/// returns how many elements. Elements cut by time or region need `ink`.
pub fn write(
    dir: &Path,
    session: &SessionFile,
    derived: &Derived,
    ink: Option<&Ink>,
) -> Result<usize> {
    let (sw, sh) = (session.inputs.scan_width, session.inputs.scan_height);
    let mut scan: Option<RgbaImage> = None;
    let mut scan_ink: Option<ScanInk> = None;
    let staged = Staged::new(&dir.join(ELEMENTS_DIR))?;
    let tmp = staged.path();
    let kept: Vec<&Element> = derived
        .elements
        .iter()
        .filter(|e| e.state != ElementState::Rejected)
        .collect();
    let mut entries = Vec::with_capacity(kept.len());
    for (k, e) in kept.iter().enumerate() {
        let (mut bbox, mut img) = if let (Some(cells), Some(ink)) = (&e.cells, ink) {
            if scan_ink.is_none() {
                scan_ink = Some(ScanInk::load(session)?);
            }
            let s = scan_ink.as_ref().expect("loaded above");
            let Some(cut) = cut_from_scan(s, ink, cells) else {
                continue;
            };
            cut
        } else {
            composite(dir, session, e)?
        };
        if let Some(c) = correction(session, derived, e.keyframe) {
            if scan.is_none() {
                scan = crate::budget::open_image(Path::new(&session.inputs.scan), Kind::Scan)
                    .ok()
                    .map(|i| i.to_rgba8());
            }
            (bbox, img) = reproject(bbox, &img, &c, scan.as_ref(), (sw, sh));
        }
        // The review's id, so `scene compose` lists and `score` name what the review showed.
        let id = e.id();
        let name = format!("element_{id:03}.png");
        publish::write_png(&tmp.join(&name), &img)?;
        entries.push(ElementEntry {
            id,
            image: format!("{ELEMENTS_DIR}/{name}"),
            order: k as u32,
            keyframe: e.keyframe,
            strokes: e.strokes,
            bbox_px: bbox,
            bbox: bbox.normalised(sw, sh),
            frames: Some([e.first_frame, e.last_frame]),
            role: e.role,
        });
    }
    let written = entries.len();
    let elements = ElementsFile {
        format: ElementsFile::FORMAT.to_owned(),
        version: ElementsFile::VERSION,
        scan: ScanRef {
            file: session.inputs.scan.clone(),
            width: sw,
            height: sh,
        },
        anchor: Point {
            x: derived.anchor.x / f64::from(sw),
            y: derived.anchor.y / f64::from(sh),
        },
        fps: (session.inputs.fps > 0.0).then_some(session.inputs.fps),
        elements: entries,
    };
    // The corrected registration goes with them, so what the export used is what the file says.
    let registration = RegistrationFile {
        segments: derived.registration.clone(),
        lens: session.proposal.lens,
    };
    // Both files are written whole inside the staged folder first, so that once it is in
    // place only renames are left, which a full disk does not refuse.
    let files = [
        (ELEMENTS_JSON, json(&elements)),
        (REGISTRATION_JSON, json(&registration)),
    ];
    let mut hidden = Vec::with_capacity(files.len());
    for (k, (name, bytes)) in files.iter().enumerate() {
        let at = layout::temp_sibling(&tmp.join(name), Temp::File, k as u64);
        publish::write_file(&at, bytes)?;
        hidden.push((*name, at.file_name().expect("a file name").to_owned()));
    }
    staged.publish_then(|| {
        let moves: Vec<(PathBuf, PathBuf)> = hidden
            .iter()
            .map(|(name, file)| (dir.join(ELEMENTS_DIR).join(file), dir.join(name)))
            .collect();
        swap_in(&moves)
    })?;
    Ok(written)
}

/// Renames each `(from, to)` over `to`, all or none: when one fails, the files moved so far go
/// back where they were and what they replaced comes back.
fn swap_in(moves: &[(PathBuf, PathBuf)]) -> Result<()> {
    let mut done: Vec<(&Path, &Path, Option<PathBuf>)> = Vec::new();
    for (k, (from, to)) in moves.iter().enumerate() {
        let old = to
            .exists()
            .then(|| layout::temp_sibling(to, Temp::Old, k as u64));
        let step = (|| {
            if let Some(o) = &old {
                std::fs::rename(to, o)?;
            }
            std::fs::rename(from, to).inspect_err(|_| {
                if let Some(o) = &old {
                    let _ = std::fs::rename(o, to);
                }
            })
        })();
        if let Err(e) = step {
            for (from, to, old) in done.into_iter().rev() {
                let _ = std::fs::rename(to, from);
                if let Some(o) = old {
                    let _ = std::fs::rename(o, to);
                }
            }
            return Err(e).with_context(|| format!("cannot write {}", to.display()));
        }
        done.push((from, to, old));
    }
    for (_, _, old) in done {
        if let Some(o) = old {
            let _ = std::fs::remove_file(o);
        }
    }
    Ok(())
}

/// A file's JSON, pretty, with a final newline.
fn json<T: serde::Serialize>(v: &T) -> Vec<u8> {
    let mut bytes = serde_json::to_vec_pretty(v).expect("session types serialise");
    bytes.push(b'\n');
    bytes
}

/// An element cut by time or region, from the scan: the scan's ink pixels whose arrival cell
/// the element holds, in their box; `None` when no ink pixel is left.
fn cut_from_scan(scan: &ScanInk, ink: &Ink, cells: &[u32]) -> Option<(BoxPx, RgbaImage)> {
    let b = ink.bounds(cells)?;
    let (w, h) = (scan.rgba.width(), scan.rgba.height());
    let mut on = Vec::with_capacity((b.width * b.height) as usize);
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for y in b.y..(b.y + b.height).min(h) {
        for x in b.x..(b.x + b.width).min(w) {
            let mine = scan.ink[(y * w + x) as usize]
                && ink
                    .cell_at(Point {
                        x: f64::from(x),
                        y: f64::from(y),
                    })
                    .is_some_and(|c| cells.binary_search(&c).is_ok());
            if mine {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                on.push((x, y));
            }
        }
    }
    if on.is_empty() {
        return None;
    }
    let bbox = BoxPx {
        x: x0,
        y: y0,
        width: x1 - x0 + 1,
        height: y1 - y0 + 1,
    };
    let mut img = RgbaImage::new(bbox.width, bbox.height);
    for (x, y) in on {
        let p = scan.rgba.get_pixel(x, y);
        img.put_pixel(x - x0, y - y0, image::Rgba([p[0], p[1], p[2], 255]));
    }
    Some((bbox, img))
}

/// The element's members' crops laid over one another in their joint box.
fn composite(dir: &Path, session: &SessionFile, e: &Element) -> Result<(BoxPx, RgbaImage)> {
    let mut parts = Vec::new();
    for id in &e.members {
        let p = session
            .proposal
            .elements
            .iter()
            .find(|p| p.id == *id)
            .with_context(|| format!("session.json names element {id} but does not propose it"))?;
        let path = dir.join(&p.image);
        let img = crate::budget::open_image(&path, Kind::Crop)
            .with_context(|| format!("reading the proposed crop {}", path.display()))?
            .to_rgba8();
        parts.push((p.bbox_px, img));
    }
    if parts.len() == 1 {
        return Ok(parts.pop().expect("one part"));
    }
    let whole = e.bbox_px;
    let mut out = RgbaImage::new(whole.width, whole.height);
    for (b, img) in &parts {
        for (x, y, px) in img.enumerate_pixels() {
            let (ox, oy) = (b.x + x - whole.x, b.y + y - whole.y);
            if px[3] > out.get_pixel(ox, oy)[3] {
                out.put_pixel(ox, oy, *px);
            }
        }
    }
    Ok((whole, out))
}

/// Scan-to-scan correction for elements whose keyframe lies in a segment the curator
/// re-registered: old scan position → new scan position.
fn correction(session: &SessionFile, derived: &Derived, keyframe: u64) -> Option<Mat3> {
    let seg = derived
        .registration
        .iter()
        .position(|s| (s.first_frame..=s.last_frame).contains(&keyframe))?;
    let old = session.proposal.registration.get(seg)?.frame_to_scan;
    let new = derived.registration[seg].frame_to_scan;
    if old == new {
        return None;
    }
    Some(mul(&new, &invert(&old)?))
}

/// Moves a crop by `c`: its alpha follows the correction, its colour comes from the scan where
/// the ink really is (or from the old crop when the scan cannot be read).
fn reproject(
    bbox: BoxPx,
    img: &RgbaImage,
    c: &Mat3,
    scan: Option<&RgbaImage>,
    (sw, sh): (u32, u32),
) -> (BoxPx, RgbaImage) {
    let Some(back) = invert(c) else {
        return (bbox, img.clone());
    };
    let (x0, y0) = (f64::from(bbox.x), f64::from(bbox.y));
    let (x1, y1) = (x0 + f64::from(bbox.width), y0 + f64::from(bbox.height));
    let moved: Vec<Point> = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        .iter()
        .map(|&(x, y)| apply(c, Point { x, y }))
        .collect();
    let lo = |f: fn(&Point) -> f64| {
        moved
            .iter()
            .map(f)
            .fold(f64::MAX, f64::min)
            .floor()
            .max(0.0)
    };
    let hi = |f: fn(&Point) -> f64, m: u32| {
        moved
            .iter()
            .map(f)
            .fold(f64::MIN, f64::max)
            .ceil()
            .min(f64::from(m))
    };
    let (nx, ny) = (lo(|p| p.x), lo(|p| p.y));
    let (nx1, ny1) = (hi(|p| p.x, sw), hi(|p| p.y, sh));
    let nb = BoxPx {
        x: nx as u32,
        y: ny as u32,
        width: (nx1 - nx).max(1.0) as u32,
        height: (ny1 - ny).max(1.0) as u32,
    };
    let mut out = RgbaImage::new(nb.width, nb.height);
    for (x, y, px) in out.enumerate_pixels_mut() {
        let p = Point {
            x: f64::from(nb.x + x),
            y: f64::from(nb.y + y),
        };
        let q = apply(&back, p);
        let (qx, qy) = ((q.x - x0).round(), (q.y - y0).round());
        if qx < 0.0 || qy < 0.0 || qx >= f64::from(bbox.width) || qy >= f64::from(bbox.height) {
            continue;
        }
        let src = img.get_pixel(qx as u32, qy as u32);
        if src[3] == 0 {
            continue;
        }
        *px = match scan {
            Some(s) if p.x < f64::from(s.width()) && p.y < f64::from(s.height()) => {
                let c = s.get_pixel(p.x as u32, p.y as u32);
                image::Rgba([c[0], c[1], c[2], src[3]])
            }
            _ => *src,
        };
    }
    (nb, out)
}
