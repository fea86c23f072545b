//! Scan projection (section 3.5): each element's grid mask inflated to the scan, cut to the
//! scan's own ink so the edge is the brush's and not the grid's, and the element cut out as
//! RGBA keeping the wash and the overlap darkening. Also finds the plant's anchor.

use opencv::core::{Mat, Rect, Size};
use opencv::prelude::*;

use super::grid::{Grid, GridElement};
use super::scan::Scan;
use crate::scene::{BoxPx, Point};

/// Tunables of the projection.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProjectParams {
    /// The anchor is the middle of the ink in this bottom share of the plant's height (0–1):
    /// a plant's base is a few millimetres tall, its roots' ink spreads sideways below that.
    pub anchor_band_share: f64,
    /// …but at least this many scan px, so a flat base still gives a band.
    pub anchor_band_min_px: usize,
}

impl Default for ProjectParams {
    fn default() -> Self {
        Self {
            anchor_band_share: 0.02,
            anchor_band_min_px: 2,
        }
    }
}

/// An element at scan resolution.
#[derive(Clone, Debug)]
pub struct ScanElement {
    pub bbox: BoxPx,
    /// RGBA, `bbox.width × bbox.height`, alpha 255 on the element and 0 off it.
    pub rgba: Vec<u8>,
    pub keyframe: u64,
    pub strokes: u32,
    pub first_frame: u64,
    pub last_frame: u64,
    /// What it depicts (the pipeline proposes; the curator may change it).
    pub role: crate::scene::Role,
    /// A merged element's strokes, each cut out alone (empty otherwise).
    pub parts: Vec<ScanElement>,
}

/// How the grid mask becomes a scan mask.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inflate {
    /// Interpolate the grid mask and keep only the scan's ink (the default method).
    ToScanInk,
    /// Interpolate the grid mask alone, as the paper does.
    Interpolate,
}

/// Inflates `elements` to the scan and cuts them out.
pub fn project(
    elements: &[GridElement],
    grid: Grid,
    scan: &Scan,
    how: Inflate,
) -> opencv::Result<Vec<ScanElement>> {
    let mut out = Vec::with_capacity(elements.len());
    for e in elements {
        let Some((bbox, rgba)) = cut(&e.mask, grid, scan, how)? else {
            continue;
        };
        let mut parts = Vec::new();
        for p in &e.parts {
            if let Some((bbox, rgba)) = cut(&p.mask, grid, scan, how)? {
                parts.push(ScanElement {
                    bbox,
                    rgba,
                    keyframe: p.keyframe,
                    strokes: 1,
                    first_frame: p.first_frame,
                    last_frame: p.keyframe,
                    role: crate::scene::Role::Plant,
                    parts: Vec::new(),
                });
            }
        }
        if parts.len() < 2 {
            parts.clear();
        }
        out.push(ScanElement {
            bbox,
            rgba,
            keyframe: e.keyframe,
            strokes: e.strokes,
            first_frame: e.first_frame,
            last_frame: e.last_frame,
            role: crate::scene::Role::Plant,
            parts,
        });
    }
    Ok(out)
}

/// One grid mask inflated to the scan and cut out: its box and RGBA.
fn cut(
    mask: &super::grid::GridMask,
    grid: Grid,
    scan: &Scan,
    how: Inflate,
) -> opencv::Result<Option<(BoxPx, Vec<u8>)>> {
    let bgr = scan.bgr.data_bytes()?;
    {
        let e = mask;
        // The element's grid box, grown by a cell, in scan pixels.
        let Some((x0, y0, x1, y1)) = bounds(grid.width, grid.height, |x, y| {
            e.data[y * grid.width + x] != 0
        }) else {
            return Ok(None);
        };
        let (gx0, gy0) = (x0.saturating_sub(1), y0.saturating_sub(1));
        let (gx1, gy1) = ((x1 + 1).min(grid.width - 1), (y1 + 1).min(grid.height - 1));
        let (gw, gh) = (gx1 - gx0 + 1, gy1 - gy0 + 1);
        let sub: Vec<u8> = (gy0..=gy1)
            .flat_map(|y| (gx0..=gx1).map(move |x| (x, y)))
            .map(|(x, y)| e.data[y * grid.width + x])
            .collect();
        let small = Mat::new_rows_cols_with_data(gh as i32, gw as i32, &sub)?;
        let s = grid.scale;
        let (sx0, sy0) = (gx0 * s, gy0 * s);
        let (sw, sh) = (
            (gw * s).min(scan.width - sx0),
            (gh * s).min(scan.height - sy0),
        );
        let mut big = Mat::default();
        // Cell centres sit at s·i + (s-1)/2, which is what resize's pixel-centre mapping does.
        opencv::imgproc::resize(
            &small,
            &mut big,
            Size::new((gw * s) as i32, (gh * s) as i32),
            0.0,
            0.0,
            opencv::imgproc::INTER_LINEAR,
        )?;
        let big = Mat::roi(&big, Rect::new(0, 0, sw as i32, sh as i32))?.try_clone()?;
        let b = big.data_bytes()?;
        let on = |x: usize, y: usize| -> bool {
            let inside = b[y * sw + x] >= 128;
            match how {
                Inflate::ToScanInk => {
                    inside && scan.ink[(sy0 + y) * scan.width + sx0 + x] >= super::scan_ink::PALE
                }
                Inflate::Interpolate => inside,
            }
        };
        let Some((bx0, by0, bx1, by1)) = bounds(sw, sh, on) else {
            return Ok(None);
        };
        let (bw, bh) = (bx1 - bx0 + 1, by1 - by0 + 1);
        let mut rgba = vec![0u8; bw * bh * 4];
        for y in 0..bh {
            for x in 0..bw {
                let (sx, sy) = (sx0 + bx0 + x, sy0 + by0 + y);
                let o = (y * bw + x) * 4;
                let p = (sy * scan.width + sx) * 3;
                rgba[o] = bgr[p + 2];
                rgba[o + 1] = bgr[p + 1];
                rgba[o + 2] = bgr[p];
                rgba[o + 3] = if on(bx0 + x, by0 + y) { 255 } else { 0 };
            }
        }
        let bbox = BoxPx {
            x: (sx0 + bx0) as u32,
            y: (sy0 + by0) as u32,
            width: bw as u32,
            height: bh as u32,
        };
        Ok(Some((bbox, rgba)))
    }
}

/// The inclusive box `(x0, y0, x1, y1)` of the cells of a `w`×`h` grid where `on` holds.
fn bounds(
    w: usize,
    h: usize,
    on: impl Fn(usize, usize) -> bool,
) -> Option<(usize, usize, usize, usize)> {
    let mut b: Option<(usize, usize, usize, usize)> = None;
    for y in 0..h {
        for x in 0..w {
            if on(x, y) {
                b = Some(b.map_or((x, y, x, y), |(x0, y0, x1, y1)| {
                    (x0.min(x), y0.min(y), x1.max(x), y1.max(y))
                }));
            }
        }
    }
    b
}

/// The plant's root: sumi-e plants grow from the bottom of the sheet, so the anchor is the
/// middle of the lowest ink, in scan pixels.
#[must_use]
pub fn anchor<'a>(
    elements: impl IntoIterator<Item = &'a ScanElement>,
    params: &ProjectParams,
) -> Point {
    let mut pts: Vec<(usize, usize)> = Vec::new();
    for e in elements {
        let (w, h) = (e.bbox.width as usize, e.bbox.height as usize);
        for y in 0..h {
            for x in 0..w {
                if e.rgba[(y * w + x) * 4 + 3] != 0 {
                    pts.push((e.bbox.x as usize + x, e.bbox.y as usize + y));
                }
            }
        }
    }
    let Some(bottom) = pts.iter().map(|p| p.1).max() else {
        return Point { x: 0.0, y: 0.0 };
    };
    let top = pts.iter().map(|p| p.1).min().unwrap_or(bottom);
    let band = (((bottom - top) as f64 * params.anchor_band_share) as usize)
        .max(params.anchor_band_min_px);
    let low: Vec<&(usize, usize)> = pts.iter().filter(|p| p.1 + band >= bottom).collect();
    let n = low.len().max(1) as f64;
    Point {
        x: low.iter().map(|p| p.0 as f64).sum::<f64>() / n,
        y: low.iter().map(|p| p.1 as f64).sum::<f64>() / n,
    }
}
