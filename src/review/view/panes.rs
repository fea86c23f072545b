//! The picture panes: the video frame with its overlays, the paper rectified through the
//! registration, the scan, and one element's RGBA over checks.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::widgets::{Block, Borders, Paragraph, Widget, Wrap};

use super::picture::{Fit, Raster, Rgb, checker, luma, over, sample};
use crate::review::derive::{ElementState, union};
use crate::review::{BigView, Mode, Review};
use crate::scene::{BoxPx, Mat3, Point, apply, invert};

/// A picture a pane can show.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pane {
    Frame,
    Paper,
    Scan,
    Element,
}

const BACKGROUND: Rgb = [24, 24, 28];
const YELLOW: Rgb = [250, 220, 40];
const CYAN: Rgb = [40, 220, 240];
const MAGENTA: Rgb = [240, 60, 220];
const RED: Rgb = [240, 50, 50];

/// The large pane: whichever picture the curator chose.
pub fn big(r: &Review, area: Rect, buf: &mut Buffer) {
    let pane = match r.view {
        BigView::Frame => Pane::Frame,
        BigView::Paper => Pane::Paper,
        BigView::Scan => Pane::Scan,
        BigView::Element => Pane::Element,
    };
    draw(r, pane, area, buf);
}

/// A small pane.
pub fn small(r: &Review, pane: Pane, area: Rect, buf: &mut Buffer) {
    // The small pane that repeats the large picture shows the frame instead.
    let pane = if Some(pane) == big_pane(r) {
        Pane::Frame
    } else {
        pane
    };
    draw(r, pane, area, buf);
}

fn big_pane(r: &Review) -> Option<Pane> {
    match r.view {
        BigView::Frame => None,
        BigView::Paper => Some(Pane::Paper),
        BigView::Scan => Some(Pane::Scan),
        BigView::Element => Some(Pane::Element),
    }
}

fn draw(r: &Review, pane: Pane, area: Rect, buf: &mut Buffer) {
    let title = match pane {
        Pane::Frame => format!(" frame {} ", r.frame),
        Pane::Paper => " paper ".into(),
        Pane::Scan => " scan ".into(),
        Pane::Element => r
            .element()
            .map_or_else(|| " element ".into(), |e| format!(" element {} ", e.id())),
    };
    let block = Block::new().borders(Borders::ALL).title(title);
    let inner = block.inner(area);
    block.render(area, buf);
    if inner.width < 2 || inner.height < 1 {
        return;
    }
    if !r.display.images {
        let text = if pane == Pane::Frame {
            format!("frame {}: pictures are off (--no-images)", r.frame)
        } else {
            describe(r, pane)
        };
        Paragraph::new(text)
            .wrap(Wrap { trim: true })
            .render(inner, buf);
        return;
    }
    let mut raster = Raster::new(inner, BACKGROUND);
    let drawn = match pane {
        Pane::Frame => frame(r, &mut raster),
        Pane::Paper => paper(r, &mut raster),
        Pane::Scan => scan(r, &mut raster),
        Pane::Element => element(r, &mut raster),
    };
    if drawn {
        raster.blit(buf, inner, r.display.colours);
    } else {
        Paragraph::new(describe(r, pane))
            .wrap(Wrap { trim: true })
            .render(inner, buf);
    }
}

/// What a pane holds, in words (no pictures, or none yet).
fn describe(r: &Review, pane: Pane) -> String {
    match pane {
        Pane::Frame => match &r.pictures.frame {
            Some((f, _)) if *f == r.frame => format!("frame {}", r.frame),
            _ => format!("frame {} (not decoded)", r.frame),
        },
        Pane::Paper => "rectified paper".into(),
        Pane::Scan => format!(
            "scan {}×{}",
            r.session.inputs.scan_width, r.session.inputs.scan_height
        ),
        Pane::Element => r.element().map_or_else(
            || "no element".into(),
            |e| format!("{} px, {}×{}", e.area, e.bbox_px.width, e.bbox_px.height),
        ),
    }
}

fn box_corners(b: BoxPx) -> [Point; 4] {
    let (x0, y0) = (f64::from(b.x), f64::from(b.y));
    let (x1, y1) = (x0 + f64::from(b.width), y0 + f64::from(b.height));
    [(x0, y0), (x1, y0), (x1, y1), (x0, y1)].map(|(x, y)| Point { x, y })
}

fn state_rgb(s: ElementState) -> Rgb {
    match s {
        ElementState::Proposed => [230, 230, 230],
        ElementState::Accepted => [60, 220, 90],
        ElementState::Rejected => RED,
    }
}

fn frame(r: &Review, raster: &mut Raster) -> bool {
    let Some((_, img)) = &r.pictures.frame else {
        return false;
    };
    let fit = Fit::new(f64::from(img.width()), f64::from(img.height()), raster);
    raster.paint(&fit, |p| sample(img, p).map(|c| [c[0], c[1], c[2]]));
    let h = r.frame_to_scan();
    let back: Option<Mat3> = h.as_ref().and_then(invert);
    let to_raster = |p: Point, back: &Mat3| fit.to_raster(apply(back, p));
    let quad = back.map(|b| r.session.proposal.scan_sheet.map(|p| to_raster(p, &b)));
    if r.overlays.ink
        && let Some(q) = quad
    {
        ink(raster, &q);
    }
    let editing = matches!(r.mode, Mode::Registration(_));
    if editing && let (Some(h), Some(scan)) = (h, &r.pictures.scan) {
        // The scan's ink, reprojected through the homography being edited.
        let s = r.pictures.scan_scale;
        for y in 0..raster.height {
            for x in 0..raster.width {
                let p = apply(&h, fit.to_image(x, y));
                if let Some(c) = sample(
                    scan,
                    Point {
                        x: p.x * s,
                        y: p.y * s,
                    },
                ) && luma([c[0], c[1], c[2]]) < 110.0
                {
                    raster.blend(x as i64, y as i64, CYAN, 0.6);
                }
            }
        }
    }
    if let Some(b) = back {
        if r.overlays.outline {
            for (i, e) in r.derived.elements.iter().enumerate() {
                // Only what is painted by now (and the selected element, wherever it is).
                if e.first_frame > r.frame && i != r.selected {
                    continue;
                }
                let c = if i == r.selected {
                    YELLOW
                } else {
                    state_rgb(e.state)
                };
                let pts = box_corners(e.bbox_px).map(|p| to_raster(p, &b));
                raster.polygon(&pts, c);
            }
        }
        if r.overlays.anchor {
            raster.cross(to_raster(r.derived.anchor, &b), 3.0, MAGENTA);
        }
    }
    if (r.overlays.quad || editing)
        && let Some(q) = quad
    {
        raster.polygon(&q, if editing { CYAN } else { YELLOW });
        if let Mode::Registration(e) = &r.mode {
            let p = fit.to_raster(e.corners[e.corner]);
            raster.cross(p, 4.0, RED);
        }
    }
    true
}

/// Tints the frame's dark pixels inside the paper outline red: the ink the camera sees now.
fn ink(raster: &mut Raster, quad: &[Point; 4]) {
    let inside = |x: f64, y: f64| {
        let mut sign = 0i8;
        for i in 0..4 {
            let (a, b) = (quad[i], quad[(i + 1) % 4]);
            let cross = (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x);
            let s = if cross >= 0.0 { 1 } else { -1 };
            if sign == 0 {
                sign = s;
            } else if s != sign {
                return false;
            }
        }
        true
    };
    let mut lum = Vec::new();
    for y in 0..raster.height {
        for x in 0..raster.width {
            if inside(x as f64 + 0.5, y as f64 + 0.5) {
                lum.push((x, y, luma(raster.px[y * raster.width + x])));
            }
        }
    }
    if lum.is_empty() {
        return;
    }
    let mut sorted: Vec<f64> = lum.iter().map(|l| l.2).collect();
    sorted.sort_by(f64::total_cmp);
    let paper = sorted[sorted.len() * 3 / 4];
    for (x, y, l) in lum {
        if l < paper * 0.72 {
            raster.blend(x as i64, y as i64, RED, 0.7);
        }
    }
}

fn paper(r: &Review, raster: &mut Raster) -> bool {
    let (Some((_, img)), Some(h)) = (&r.pictures.frame, r.frame_to_scan()) else {
        return false;
    };
    let Some(back) = invert(&h) else { return false };
    let sheet = r.session.proposal.scan_sheet;
    let (x0, y0) = sheet
        .iter()
        .fold((f64::MAX, f64::MAX), |a, p| (a.0.min(p.x), a.1.min(p.y)));
    let (x1, y1) = sheet
        .iter()
        .fold((f64::MIN, f64::MIN), |a, p| (a.0.max(p.x), a.1.max(p.y)));
    let fit = Fit::new(x1 - x0, y1 - y0, raster);
    raster.paint(&fit, |p| {
        if p.x < 0.0 || p.y < 0.0 || p.x > x1 - x0 || p.y > y1 - y0 {
            return None;
        }
        let q = apply(
            &back,
            Point {
                x: p.x + x0,
                y: p.y + y0,
            },
        );
        sample(img, q).map(|c| [c[0], c[1], c[2]])
    });
    true
}

fn scan(r: &Review, raster: &mut Raster) -> bool {
    let Some(img) = &r.pictures.scan else {
        return false;
    };
    let s = r.pictures.scan_scale;
    let fit = Fit::new(f64::from(img.width()), f64::from(img.height()), raster);
    raster.paint(&fit, |p| sample(img, p).map(|c| [c[0], c[1], c[2]]));
    let to_raster = |p: Point| {
        fit.to_raster(Point {
            x: p.x * s,
            y: p.y * s,
        })
    };
    if let Some(e) = r.element() {
        raster.polygon(&box_corners(e.bbox_px).map(to_raster), YELLOW);
    }
    let anchor = match r.mode {
        Mode::Anchor(p) => p,
        _ => r.derived.anchor,
    };
    raster.cross(to_raster(anchor), 3.0, MAGENTA);
    true
}

fn element(r: &Review, raster: &mut Raster) -> bool {
    let Some(e) = r.element() else { return false };
    let members: Vec<_> = e
        .members
        .iter()
        .filter_map(|id| {
            let p = r.session.proposal.elements.iter().find(|p| p.id == *id)?;
            Some((p.bbox_px, r.pictures.elements.get(id)?))
        })
        .collect();
    if members.is_empty() {
        return false;
    }
    let whole = members
        .iter()
        .map(|m| m.0)
        .reduce(union)
        .unwrap_or(e.bbox_px);
    let fit = Fit::new(f64::from(whole.width), f64::from(whole.height), raster);
    let check = (f64::from(whole.width.max(whole.height)) / 24.0).max(1.0);
    raster.paint(&fit, |p| {
        if p.x < -0.5 || p.y < -0.5 || p.x > f64::from(whole.width) || p.y > f64::from(whole.height)
        {
            return None;
        }
        let mut c = checker(p, check);
        for (b, img) in &members {
            let q = Point {
                x: p.x + f64::from(whole.x) - f64::from(b.x),
                y: p.y + f64::from(whole.y) - f64::from(b.y),
            };
            if let Some(px) = sample(img, q) {
                c = over(px, c);
            }
        }
        Some(c)
    });
    true
}
