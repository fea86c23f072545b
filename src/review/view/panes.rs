//! The picture panes: the video frame with its overlays, the paper rectified through the
//! registration, the scan, one element's RGBA over checks, and in registration mode a
//! magnifier on the corner being nudged. Frame, paper and scan share one mapping to scan
//! pixels, used to draw regions and specks and to turn a mouse position into a scan point.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::widgets::{Block, Borders, Paragraph, Widget, Wrap};

use super::picture::{Fit, Raster, Rgb, checker, luma, over, sample, sample_area};
use crate::review::derive::{ElementState, union};
use crate::review::ink::Ink;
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
const ORANGE: Rgb = [255, 140, 20];
const RED: Rgb = [240, 50, 50];

/// How a pane's image coordinates relate to scan pixels.
#[derive(Clone, Copy, Debug)]
enum Map {
    /// Video pixels, through the homography to the scan.
    Frame(Mat3),
    /// Scan pixels less the sheet's top-left corner.
    Paper(f64, f64),
    /// The scan thumbnail: scan pixels times its scale.
    Scan(f64),
}

impl Map {
    fn to_scan(self, p: Point) -> Point {
        match self {
            Self::Frame(h) => apply(&h, p),
            Self::Paper(x0, y0) => Point {
                x: p.x + x0,
                y: p.y + y0,
            },
            Self::Scan(s) => Point {
                x: p.x / s,
                y: p.y / s,
            },
        }
    }

    fn scan_to_image(self, p: Point) -> Option<Point> {
        Some(match self {
            Self::Frame(h) => apply(&invert(&h)?, p),
            Self::Paper(x0, y0) => Point {
                x: p.x - x0,
                y: p.y - y0,
            },
            Self::Scan(s) => Point {
                x: p.x * s,
                y: p.y * s,
            },
        })
    }
}

/// The image a pane fits and how it maps to the scan: (width, height, map).
fn image_space(r: &Review, pane: Pane) -> Option<(f64, f64, Map)> {
    match pane {
        Pane::Frame => {
            let (_, img) = r.pictures.frame.as_ref()?;
            let h = r.frame_to_scan()?;
            Some((
                f64::from(img.width()),
                f64::from(img.height()),
                Map::Frame(h),
            ))
        }
        Pane::Paper => {
            let (x0, y0, x1, y1) = sheet_box(r);
            r.pictures.frame.as_ref()?;
            Some((x1 - x0, y1 - y0, Map::Paper(x0, y0)))
        }
        Pane::Scan => {
            let img = r.pictures.scan.as_ref()?;
            Some((
                f64::from(img.width()),
                f64::from(img.height()),
                Map::Scan(r.pictures.scan_scale.max(1e-9)),
            ))
        }
        Pane::Element => None,
    }
}

fn sheet_box(r: &Review) -> (f64, f64, f64, f64) {
    let sheet = r.session.proposal.scan_sheet;
    sheet.iter().fold(
        (f64::MAX, f64::MAX, f64::MIN, f64::MIN),
        |(a, b, c, d), p| (a.min(p.x), b.min(p.y), c.max(p.x), d.max(p.y)),
    )
}

fn big_pane(r: &Review) -> Pane {
    match r.view {
        BigView::Frame => Pane::Frame,
        BigView::Paper => Pane::Paper,
        BigView::Scan => Pane::Scan,
        BigView::Element => Pane::Element,
    }
}

/// The scan point under cell `(col, row)` of the large pane drawn in `area`.
pub fn scan_point(r: &Review, area: Rect, col: u16, row: u16) -> Option<Point> {
    let inner = Block::new().borders(Borders::ALL).inner(area);
    if !inner.contains(ratatui::layout::Position::new(col, row)) {
        return None;
    }
    let (w, h, map) = image_space(r, big_pane(r))?;
    let fit = Fit::within(
        w,
        h,
        usize::from(inner.width),
        usize::from(inner.height) * 2,
    );
    let p = fit.to_image(usize::from(col - inner.x), usize::from(row - inner.y) * 2);
    // The cell's middle, not its top pixel.
    let p = Point {
        x: p.x,
        y: p.y + 0.5 / fit.scale,
    };
    if p.x < -0.5 || p.y < -0.5 || p.x > w || p.y > h {
        return None;
    }
    Some(map.to_scan(p))
}

/// The large pane: whichever picture the curator chose.
pub fn big(r: &Review, area: Rect, buf: &mut Buffer) {
    draw(r, big_pane(r), area, buf);
}

/// A small pane; the one that repeats the large picture shows the frame instead.
pub fn small(r: &Review, pane: Pane, area: Rect, buf: &mut Buffer) {
    let pane = if pane == big_pane(r) {
        Pane::Frame
    } else {
        pane
    };
    draw(r, pane, area, buf);
}

fn draw(r: &Review, pane: Pane, area: Rect, buf: &mut Buffer) {
    let title = match pane {
        Pane::Frame if !hidden_now(r).is_empty() => {
            format!(" frame {} · magenta: ink hidden until later ", r.frame)
        }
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
    let mut raster = Raster::new(inner, BACKGROUND);
    let drawn = match pane {
        Pane::Frame => frame(r, &mut raster),
        Pane::Paper => paper(r, &mut raster),
        Pane::Scan => scan(r, &mut raster),
        Pane::Element => element(r, &mut raster),
    };
    if drawn {
        if pane != Pane::Element {
            overlays(r, pane, &mut raster);
        }
        raster.blit(buf, inner, r.display.colours);
    } else {
        Paragraph::new(describe(r, pane))
            .wrap(Wrap { trim: true })
            .render(inner, buf);
    }
}

/// What a pane holds, in words (no pictures yet).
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

/// What frame, paper and scan all show: the region being drawn (its ink tinted, its outline),
/// the ink specks, and the selected element's box on the scan and paper.
fn overlays(r: &Review, pane: Pane, raster: &mut Raster) {
    let Some((w, h, map)) = image_space(r, pane) else {
        return;
    };
    let fit = Fit::new(w, h, raster);
    let to_raster = |p: Point| map.scan_to_image(p).map(|q| fit.to_raster(q));
    if pane != Pane::Frame
        && let Some(e) = r.element()
    {
        let pts: Option<Vec<Point>> = box_corners(e.bbox_px).into_iter().map(to_raster).collect();
        if let Some(pts) = pts {
            raster.polygon(&pts, YELLOW);
        }
    }
    for (i, s) in r.session.proposal.specks.iter().enumerate() {
        if pane == Pane::Frame && s.frame > r.frame && r.speck != Some(i) {
            continue;
        }
        if let Some(p) = to_raster(s.centre) {
            let c = if r.speck == Some(i) { YELLOW } else { ORANGE };
            raster.cross(p, if r.speck == Some(i) { 4.0 } else { 2.0 }, c);
        }
    }
    let Mode::Region(edit) = &r.mode else { return };
    let polygon = edit.polygon();
    if let Some(ink) = &r.ink {
        let to_scan = |x, y| map.to_scan(fit.to_image(x, y));
        tint(raster, to_scan, ink, &ink.inside(&polygon), (CYAN, 0.55));
    }
    // Red is what is being drawn; yellow stays the selected element's box.
    let pts: Vec<Point> = polygon.iter().filter_map(|p| to_raster(*p)).collect();
    if pts.len() >= 2 {
        if edit.lasso && edit.dragging {
            for w in pts.windows(2) {
                raster.line(w[0], w[1], RED);
            }
        } else {
            raster.polygon(&pts, RED);
        }
    }
    if edit.lasso
        && let Some(p) = to_raster(edit.cursor)
    {
        raster.cross(p, 3.0, RED);
    }
}

fn frame(r: &Review, raster: &mut Raster) -> bool {
    let Some((_, img)) = &r.pictures.frame else {
        return false;
    };
    let fit = Fit::new(f64::from(img.width()), f64::from(img.height()), raster);
    let radius = 0.5 / fit.scale;
    raster.paint(&fit, |p| {
        sample_area(img, p, radius).map(|c| [c[0], c[1], c[2]])
    });
    let h = r.frame_to_scan();
    let back: Option<Mat3> = h.as_ref().and_then(invert);
    let to_raster = |p: Point, back: &Mat3| fit.to_raster(apply(back, p));
    let quad = back.map(|b| r.session.proposal.scan_sheet.map(|p| to_raster(p, &b)));
    if r.overlays.ink
        && let Some(q) = quad
    {
        ink(raster, &q);
    }
    if let (Some(h), Some(k)) = (&h, &r.ink) {
        let to_scan = |x, y| apply(h, fit.to_image(x, y));
        tint(raster, to_scan, k, &hidden_now(r), (MAGENTA, 0.6));
    }
    let editing = matches!(r.mode, Mode::Registration(_));
    if editing && let (Some(h), Some(scan)) = (h, &r.pictures.scan) {
        scan_ink_over(raster, &fit, &h, scan, r.pictures.scan_scale);
    }
    if let Some(b) = back {
        if r.overlays.outline {
            for (i, e) in r.derived.elements.iter().enumerate() {
                // Only what is painted by now (and the selected element, wherever it is).
                if e.first_frame > r.frame && i != r.selected {
                    continue;
                }
                let pts = box_corners(e.bbox_px).map(|p| to_raster(p, &b));
                // The others at half strength: at 80×24 a full line hides a thin stroke.
                if i == r.selected {
                    raster.polygon(&pts, YELLOW);
                } else {
                    raster.polygon_over(&pts, state_rgb(e.state), 0.45);
                }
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

/// The scan's ink laid over a frame raster in cyan through `frame_to_scan` (`fit` places the
/// frame in the raster).
fn scan_ink_over(
    raster: &mut Raster,
    fit: &Fit,
    frame_to_scan: &Mat3,
    scan: &image::RgbaImage,
    scale: f64,
) {
    for y in 0..raster.height {
        for x in 0..raster.width {
            let p = apply(frame_to_scan, fit.to_image(x, y));
            if let Some(c) = sample(
                scan,
                Point {
                    x: p.x * scale,
                    y: p.y * scale,
                },
            ) && luma([c[0], c[1], c[2]]) < 110.0
            {
                raster.blend(x as i64, y as i64, CYAN, 0.6);
            }
        }
    }
}

/// Tints the frame's dark pixels inside the paper outline red: the ink the camera sees now.
fn ink(raster: &mut Raster, quad: &[Point; 4]) {
    let inside = |x: f64, y: f64| crate::review::ink::contains(quad, Point { x, y });
    let mut lum = Vec::new();
    for y in 0..raster.height {
        for x in 0..raster.width {
            if inside(x as f64 + 0.5, y as f64 + 0.5) {
                lum.push((x, y, luma(raster.px[y * raster.width + x])));
            }
        }
    }
    let Some(paper) = crate::review::measure::paper_level(lum.iter().map(|l| l.2).collect()) else {
        return;
    };
    for (x, y, l) in lum {
        if l < paper * crate::review::measure::DARK {
            raster.blend(x as i64, y as i64, RED, 0.7);
        }
    }
}

/// With the ink overlay on, the selected element's ink the hand (or arm, or a shadow) hides at
/// the cursor's frame: its paper was last seen bare before it, its ink is seen only later.
fn hidden_now(r: &Review) -> Vec<u32> {
    match (&r.ink, r.element()) {
        (Some(k), Some(e)) if r.overlays.ink => k.hidden_at(&e.cells_in(k), r.frame),
        _ => Vec::new(),
    }
}

/// Tints the raster's pixels over ink `cells` (sorted) with `(colour, alpha)`; `to_scan`
/// takes a raster pixel to the scan.
fn tint(
    raster: &mut Raster,
    to_scan: impl Fn(usize, usize) -> Point,
    ink: &Ink,
    cells: &[u32],
    (colour, alpha): (Rgb, f64),
) {
    if cells.is_empty() {
        return;
    }
    for y in 0..raster.height {
        for x in 0..raster.width {
            if ink
                .cell_at(to_scan(x, y))
                .is_some_and(|c| cells.binary_search(&c).is_ok())
            {
                raster.blend(x as i64, y as i64, colour, alpha);
            }
        }
    }
}

fn paper(r: &Review, raster: &mut Raster) -> bool {
    let (Some((_, img)), Some(h)) = (&r.pictures.frame, r.frame_to_scan()) else {
        return false;
    };
    let Some(back) = invert(&h) else { return false };
    let (x0, y0, x1, y1) = sheet_box(r);
    let fit = Fit::new(x1 - x0, y1 - y0, raster);
    // Video pixels per scan pixel across the sheet, for the sampling footprint.
    let span = apply(&back, Point { x: x1, y: y0 }).x - apply(&back, Point { x: x0, y: y0 }).x;
    let radius = 0.5 / fit.scale * (span.abs() / (x1 - x0).max(1.0));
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
        sample_area(img, q, radius).map(|c| [c[0], c[1], c[2]])
    });
    true
}

fn scan(r: &Review, raster: &mut Raster) -> bool {
    let Some(img) = &r.pictures.scan else {
        return false;
    };
    let s = r.pictures.scan_scale;
    let fit = Fit::new(f64::from(img.width()), f64::from(img.height()), raster);
    let radius = 0.5 / fit.scale;
    raster.paint(&fit, |p| {
        sample_area(img, p, radius).map(|c| [c[0], c[1], c[2]])
    });
    let anchor = match r.mode {
        Mode::Anchor(p) => p,
        _ => r.derived.anchor,
    };
    raster.cross(
        fit.to_raster(Point {
            x: anchor.x * s,
            y: anchor.y * s,
        }),
        3.0,
        MAGENTA,
    );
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
    if e.edited() {
        return edited_element(r, e, raster);
    }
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

/// An element cut by time or region: the scan where its cells are, over checks (the export
/// cuts it from the scan the same way, pixel by pixel).
fn edited_element(r: &Review, e: &crate::review::derive::Element, raster: &mut Raster) -> bool {
    let (Some(ink), Some(img), Some(cells)) = (&r.ink, &r.pictures.scan, &e.cells) else {
        return false;
    };
    let b = e.bbox_px;
    let s = r.pictures.scan_scale;
    let fit = Fit::new(f64::from(b.width), f64::from(b.height), raster);
    let check = (f64::from(b.width.max(b.height)) / 24.0).max(1.0);
    raster.paint(&fit, |p| {
        if p.x < -0.5 || p.y < -0.5 || p.x > f64::from(b.width) || p.y > f64::from(b.height) {
            return None;
        }
        let q = Point {
            x: p.x + f64::from(b.x),
            y: p.y + f64::from(b.y),
        };
        let c = checker(p, check);
        let mine = ink
            .cell_at(q)
            .is_some_and(|cell| cells.binary_search(&cell).is_ok());
        if !mine {
            return Some(c);
        }
        let px = sample(
            img,
            Point {
                x: q.x * s,
                y: q.y * s,
            },
        )?;
        // Ink shows as itself; the paper between strokes stays see-through.
        let a = ((255.0 - luma([px[0], px[1], px[2]])) * 2.0).clamp(0.0, 255.0) as u8;
        Some(over([px[0], px[1], px[2], a], c))
    });
    true
}

/// Registration's magnifier: the frame around the corner being nudged, a few screen pixels
/// per video pixel, with the outline as the pipeline had it (yellow), the outline as nudged
/// and the scan's ink laid over through it (cyan), and the agreement figure.
pub fn magnifier(r: &Review, area: Rect, buf: &mut Buffer) {
    let Mode::Registration(e) = &r.mode else {
        return;
    };
    let block = Block::new().borders(Borders::ALL).title(format!(
        " magnifier ×{} ({}/{}) ",
        e.magnify,
        r.key_name(
            crate::review::Table::Registration,
            crate::review::Action::MagnifyMore
        ),
        r.key_name(
            crate::review::Table::Registration,
            crate::review::Action::MagnifyLess
        )
    ));
    let inner = block.inner(area);
    block.render(area, buf);
    if inner.height < 3 {
        return;
    }
    let pic = Rect::new(inner.x, inner.y, inner.width, inner.height - 1);
    let figure = Rect::new(inner.x, inner.bottom() - 1, inner.width, 1);
    // What the two outlines are, when the line has room for it.
    let legend = " · yellow as found, cyan as nudged";
    let line = if e.figure.chars().count() + legend.chars().count() <= usize::from(inner.width) {
        format!("{}{legend}", e.figure)
    } else {
        e.figure.clone()
    };
    Paragraph::new(line).render(figure, buf);
    let Some((_, img)) = &r.pictures.frame else {
        Paragraph::new("the frame is not decoded yet").render(pic, buf);
        return;
    };
    if !r.display.images {
        return;
    }
    let mut raster = Raster::new(pic, BACKGROUND);
    let m = f64::from(e.magnify);
    let c = e.corners[e.corner];
    let (cx, cy) = (raster.width as f64 / 2.0, raster.height as f64 / 2.0);
    // Raster = centre + (video − corner) · m.
    let fit = Fit {
        scale: m,
        ox: cx - c.x * m,
        oy: cy - c.y * m,
    };
    raster.paint(&fit, |p| sample(img, p).map(|px| [px[0], px[1], px[2]]));
    let now = crate::review::derive::from_corners(&r.session, &e.corners);
    if let (Some(h), Some(scan)) = (now, &r.pictures.scan) {
        scan_ink_over(&mut raster, &fit, &h, scan, r.pictures.scan_scale);
    }
    if let Some(before) = crate::review::derive::frame_corners(&r.session, &e.before) {
        raster.polygon(&before.map(|p| fit.to_raster(p)), YELLOW);
    }
    raster.polygon(&e.corners.map(|p| fit.to_raster(p)), CYAN);
    raster.cross(fit.to_raster(c), 2.0, RED);
    raster.blit(buf, pic, r.display.colours);
}
