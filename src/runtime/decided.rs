//! Writing the curator's result: elements.json and elements/*.png as the decisions make them
//! (rejected elements left out, merged ones composited, crops moved by a corrected
//! registration), from the pipeline's crops kept in proposal/. The whole elements/ folder is
//! built aside and swapped in with elements.json ([`crate::publish::Staged`]), so a reader
//! never sees half of it, and a failed write leaves both as they were.

use std::path::Path;

use anyhow::{Context, Result};
use image::RgbaImage;

use super::session::{ELEMENTS_DIR, ELEMENTS_JSON};
use crate::budget::Kind;
use crate::publish::{self, Staged};
use crate::review::derive::{Derived, Element, ElementState};
use crate::scene::{
    BoxPx, ElementEntry, ElementsFile, Mat3, Point, ScanRef, SessionFile, apply, invert, mul,
};

/// Writes `dir/elements.json` and `dir/elements/` for `derived`; returns how many elements.
pub fn write(dir: &Path, session: &SessionFile, derived: &Derived) -> Result<usize> {
    let (sw, sh) = (session.inputs.scan_width, session.inputs.scan_height);
    let mut scan: Option<RgbaImage> = None;
    let staged = Staged::new(&dir.join(ELEMENTS_DIR))?;
    let tmp = staged.path();
    let kept: Vec<&Element> = derived
        .elements
        .iter()
        .filter(|e| e.state != ElementState::Rejected)
        .collect();
    let mut entries = Vec::with_capacity(kept.len());
    for (k, e) in kept.iter().enumerate() {
        let (mut bbox, mut img) = composite(dir, session, e)?;
        if let Some(c) = correction(session, derived, e.keyframe) {
            if scan.is_none() {
                scan = crate::budget::open_image(Path::new(&session.inputs.scan), Kind::Scan)
                    .ok()
                    .map(|i| i.to_rgba8());
            }
            (bbox, img) = reproject(bbox, &img, &c, scan.as_ref(), (sw, sh));
        }
        let name = format!("element_{k:03}.png");
        publish::write_png(&tmp.join(&name), &img)?;
        entries.push(ElementEntry {
            id: k as u32,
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
    let mut bytes = serde_json::to_vec_pretty(&elements).expect("elements serialise");
    bytes.push(b'\n');
    staged.publish_then(|| publish::write_file(&dir.join(ELEMENTS_JSON), &bytes))?;
    Ok(kept.len())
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
