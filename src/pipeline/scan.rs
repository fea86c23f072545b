//! The scan: loaded and checked, the sheet found on the scanner bed (margins, skew), and its ink
//! mask at full resolution. The scan is where every bit of ink ends up; the video only has to
//! say when each bit arrived.

use std::path::Path;

use opencv::core::{Mat, Size};
use opencv::prelude::*;

use super::PipelineError;
use super::grid::{Grid, GridMask};
use super::register::{self, Quad, RegisterParams};
use super::scan_ink::{self, ScanInkParams};
use crate::scene::Point;

/// Smallest and largest scans accepted, in pixels per side.
pub const MIN_SIDE: i32 = 300;
pub const MAX_SIDE: i32 = 30_000;

/// Tunables of the scan as a whole (its ink: [`ScanInkParams`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanParams {
    /// A grid cell is ink when this share of its scan pixels are (0–1): a quarter keeps a
    /// thin tip one cell wide.
    pub cell_share: f64,
    /// The sheet's outermost pixels are left out of the ink by this share of its size (0–1):
    /// its edge casts a shadow on the bed and curls.
    pub edge_inset: f64,
}

impl Default for ScanParams {
    fn default() -> Self {
        Self {
            cell_share: 0.25,
            edge_inset: 0.003,
        }
    }
}

/// The scan's ink on the paper grid.
pub struct InkCells {
    /// Cells the scan is sure are ink.
    pub sure: GridMask,
    /// Cells that may be ink (pale wash) or paper (grain): the video decides.
    pub doubtful: GridMask,
    /// Per cell, how much darker than the local paper the scan shows it (0–1).
    pub darkening: Vec<f32>,
}

impl InkCells {
    /// Sure and doubtful cells together.
    #[must_use]
    pub fn any(&self) -> GridMask {
        self.sure.union(&self.doubtful)
    }
}

/// A loaded scan and what was found in it.
pub struct Scan {
    pub bgr: Mat,
    pub width: usize,
    pub height: usize,
    /// The sheet's corners; the scan's own corners when no bed shows around it.
    pub sheet: Quad,
    pub sheet_found: bool,
    /// Grey level of bare paper (the median of its local level).
    pub paper_level: f64,
    /// The spread of bare paper about its level (grey levels).
    pub paper_spread: f64,
    /// Per pixel, row-major: [`scan_ink::PAPER`], [`scan_ink::PALE`] or [`scan_ink::SURE`].
    pub ink: Vec<u8>,
    /// Per pixel, darkening below the local paper, 0–255.
    pub darkening: Vec<u8>,
}

/// Reads and checks the scan at `path`, finds the sheet and its ink.
pub fn load(
    path: &Path,
    params: &ScanParams,
    ink: &ScanInkParams,
    reg: &RegisterParams,
) -> Result<Scan, PipelineError> {
    if !path.is_file() {
        return Err(PipelineError::Missing(path.to_owned()));
    }
    // Sized from its header before OpenCV decodes it: a small file may claim 900 megapixels.
    crate::budget::check_image(path, crate::budget::Kind::Scan)?;
    let bgr = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_COLOR)
        .map_err(|e| PipelineError::cv("reading the scan", e))?;
    if bgr.empty() {
        return Err(PipelineError::BadScan {
            path: path.to_owned(),
            why: "it is not an image OpenCV can read (PNG, JPEG and TIFF are)".into(),
        });
    }
    let (w, h) = (bgr.cols(), bgr.rows());
    if w.min(h) < MIN_SIDE || w.max(h) > MAX_SIDE {
        return Err(PipelineError::BadScan {
            path: path.to_owned(),
            why: format!(
                "it is {w}×{h} px; a scan must be {MIN_SIDE} to {MAX_SIDE} px a side — scan at 100–600 dpi"
            ),
        });
    }
    let cv = |what| move |e| PipelineError::cv(what, e);
    let contrast = register::scan_contrast(&bgr, reg).map_err(cv("measuring the scan's bed"))?;
    let corners = Quad([
        Point { x: -0.5, y: -0.5 },
        Point {
            x: f64::from(w) - 0.5,
            y: -0.5,
        },
        Point {
            x: f64::from(w) - 0.5,
            y: f64::from(h) - 0.5,
        },
        Point {
            x: -0.5,
            y: f64::from(h) - 0.5,
        },
    ]);
    let found = register::find_paper(&contrast, reg, Some(reg.scan_bed_level))
        .map_err(cv("finding the sheet in the scan"))?;
    let (sheet, sheet_found) = match found {
        Some((q, _)) if q.area() > reg.scan_min_sheet_share * f64::from(w) * f64::from(h) => {
            (q, true)
        }
        _ => (corners, false),
    };
    let mut grey = Mat::default();
    opencv::imgproc::cvt_color_def(&bgr, &mut grey, opencv::imgproc::COLOR_BGR2GRAY)
        .map_err(cv("converting the scan to grey"))?;
    let (wu, hu) = (w as usize, h as usize);
    let inside = inside_mask(&sheet, wu, hu, params.edge_inset);
    let found = scan_ink::find(&grey, &inside, sheet.top_width(), ink)
        .map_err(cv("finding the scan's ink"))?;
    Ok(Scan {
        bgr,
        width: wu,
        height: hu,
        sheet,
        sheet_found,
        paper_level: found.paper_level,
        paper_spread: found.spread,
        ink: found.level,
        darkening: found.darkening,
    })
}

impl Scan {
    /// The scan turned clockwise by `turns` quarter turns: its pixels, its ink and its sheet.
    pub fn turned(self, turns: u8) -> opencv::Result<Self> {
        let turns = turns % 4;
        if turns == 0 {
            return Ok(self);
        }
        let mut bgr = Mat::default();
        let code = match turns {
            1 => opencv::core::ROTATE_90_CLOCKWISE,
            2 => opencv::core::ROTATE_180,
            _ => opencv::core::ROTATE_90_COUNTERCLOCKWISE,
        };
        opencv::core::rotate(&self.bgr, &mut bgr, code)?;
        let (w, h) = (self.width, self.height);
        let (ink, width, height) = super::check::turn_cw(&self.ink, w, h, turns);
        let (darkening, ..) = super::check::turn_cw(&self.darkening, w, h, turns);
        // A point turned clockwise once: (x, y) → (h − 1 − y, x); the corner that was
        // bottom-left becomes the top-left.
        let once = |q: Quad, h: f64| {
            let p = q.0.map(|p| Point {
                x: h - 1.0 - p.y,
                y: p.x,
            });
            Quad([p[3], p[0], p[1], p[2]])
        };
        let mut sheet = self.sheet;
        let mut side = h as f64;
        for k in 0..turns {
            sheet = once(sheet, side);
            side = if k % 2 == 0 { w as f64 } else { h as f64 };
        }
        Ok(Self {
            bgr,
            width,
            height,
            sheet,
            ink,
            darkening,
            ..self
        })
    }
}

/// The scan's ink per pixel, judged as the pipeline judges it, for what cuts elements from the
/// scan outside the pipeline (the review's export): the levels of [`Scan::ink`], no `Mat`.
pub struct PixelInk {
    pub width: usize,
    pub height: usize,
    /// Per pixel, row-major: [`scan_ink::PAPER`], [`scan_ink::PALE`] or [`scan_ink::SURE`].
    /// Pale pixels are ink where the video saw ink arrive.
    pub level: Vec<u8>,
}

/// Reads the scan at `path` and judges its ink with `params` (the run's, from session.json).
pub fn pixel_ink(path: &Path, params: &super::Params) -> Result<PixelInk, PipelineError> {
    let scan = load(path, &params.scan, &params.scan_ink, &params.register)?;
    Ok(PixelInk {
        width: scan.width,
        height: scan.height,
        level: scan.ink,
    })
}

/// `m` averaged down to the grid's size.
fn area_resize(m: &impl opencv::core::ToInputArray, grid: Grid) -> opencv::Result<Mat> {
    let mut small = Mat::default();
    opencv::imgproc::resize(
        m,
        &mut small,
        Size::new(grid.width as i32, grid.height as i32),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )?;
    Ok(small)
}

/// Pixels inside `q`, shrunk towards its centre by `inset` (a fraction).
#[must_use]
pub fn inside_mask(q: &Quad, w: usize, h: usize, inset: f64) -> Vec<bool> {
    let c = q.centre();
    let pts = q.0.map(|p| Point {
        x: c.x + (p.x - c.x) * (1.0 - inset),
        y: c.y + (p.y - c.y) * (1.0 - inset),
    });
    let edges: Vec<(Point, Point)> = (0..4).map(|k| (pts[k], pts[(k + 1) % 4])).collect();
    let sign = |a: Point, b: Point, p: Point| (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
    let orient = sign(edges[0].0, edges[0].1, c).signum();
    let mut out = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let p = Point {
                x: x as f64,
                y: y as f64,
            };
            out[y * w + x] = edges.iter().all(|(a, b)| sign(*a, *b, p) * orient >= 0.0);
        }
    }
    out
}

impl Scan {
    /// The scan's ink on `grid`: a cell is sure ink when `share` of its pixels are sure, and
    /// doubtful when that share is ink of either kind.
    pub fn ink_on(&self, grid: Grid, share: f64) -> opencv::Result<InkCells> {
        let cut = (share.clamp(0.0, 1.0) * 255.0).round().max(1.0) as u8;
        let (w, h) = (self.width as i32, self.height as i32);
        let on = |at_least: u8| -> opencv::Result<Vec<bool>> {
            let m: Vec<u8> = self
                .ink
                .iter()
                .map(|v| if *v >= at_least { 255 } else { 0 })
                .collect();
            let full = Mat::new_rows_cols_with_data(h, w, &m)?;
            Ok(area_resize(&full, grid)?
                .data_bytes()?
                .iter()
                .map(|v| *v >= cut)
                .collect())
        };
        let (sure, any) = (on(scan_ink::SURE)?, on(scan_ink::PALE)?);
        let dark = Mat::new_rows_cols_with_data(h, w, &self.darkening)?;
        let darkening = area_resize(&dark, grid)?
            .data_bytes()?
            .iter()
            .map(|v| f32::from(*v) / 255.0)
            .collect();
        Ok(InkCells {
            sure: GridMask::from_fn(grid.width, grid.height, |x, y| sure[y * grid.width + x]),
            doubtful: GridMask::from_fn(grid.width, grid.height, |x, y| {
                let i = y * grid.width + x;
                any[i] && !sure[i]
            }),
            darkening,
        })
    }

    /// The scan in grey, resized to `grid`.
    pub fn grey_on(&self, grid: Grid) -> opencv::Result<Mat> {
        let mut grey = Mat::default();
        opencv::imgproc::cvt_color_def(&self.bgr, &mut grey, opencv::imgproc::COLOR_BGR2GRAY)?;
        area_resize(&grey, grid)
    }

    /// Cells of `grid` that lie on the sheet.
    #[must_use]
    pub fn sheet_on(&self, grid: Grid) -> GridMask {
        let q = self.sheet.map(&grid.from_scan());
        GridMask {
            width: grid.width,
            height: grid.height,
            data: inside_mask(&q, grid.width, grid.height, 0.0)
                .into_iter()
                .map(|b| if b { 255 } else { 0 })
                .collect(),
        }
    }
}
