//! Giving ink by region: a box moved and sized with keys, or a lasso of points (added with a
//! key at the cursor, or drawn by dragging the mouse across the picture), previewed live; the
//! ink inside goes to the selected element or to a new one. Also what other mouse clicks do.

use std::fmt::Write as _;

use super::{decide, goto, no_timing, nudge, select};
use crate::review::action::{Action, Effect, Mouse, MouseKind};
use crate::review::derive;
use crate::review::ink;
use crate::review::view::{Hit, hit};
use crate::review::{BigView, Mode, RegionEdit, Review};
use crate::scene::{Decision, Point};

/// The box's first side and a key step, as shares of the scan's longer side.
const FIRST_SIDE: f64 = 1.0 / 8.0;
const STEP: f64 = 1.0 / 80.0;

pub(super) fn start(r: &mut Review) -> Vec<Effect> {
    let Some(ink) = &r.ink else {
        r.status = no_timing(r);
        return Vec::new();
    };
    let side = scan_side(r);
    let cell = f64::from(ink.arrival.scale);
    let cursor = r.element().map_or_else(
        || Point {
            x: f64::from(r.session.inputs.scan_width) / 2.0,
            y: f64::from(r.session.inputs.scan_height) / 2.0,
        },
        |e| Point {
            x: f64::from(e.bbox_px.x) + f64::from(e.bbox_px.width) / 2.0,
            y: f64::from(e.bbox_px.y) + f64::from(e.bbox_px.height) / 2.0,
        },
    );
    let s = (side * FIRST_SIDE).max(4.0 * cell);
    let edit = RegionEdit {
        lasso: false,
        cursor,
        size: (s, s),
        points: Vec::new(),
        dragging: false,
        view_before: r.view,
    };
    if matches!(r.view, BigView::Element) {
        r.view = BigView::Scan;
    }
    enter(r, edit)
}

fn scan_side(r: &Review) -> f64 {
    f64::from(
        r.session
            .inputs
            .scan_width
            .max(r.session.inputs.scan_height),
    )
    .max(1.0)
}

fn enter(r: &mut Review, edit: RegionEdit) -> Vec<Effect> {
    r.status = preview(r, &edit);
    r.mode = Mode::Region(edit);
    Vec::new()
}

/// The region's ink in words: how much, whose, and where it would go.
#[must_use]
pub fn preview(r: &Review, e: &RegionEdit) -> String {
    let shape = if e.lasso {
        format!(
            "lasso of {} point{}",
            e.points.len(),
            if e.points.len() == 1 { "" } else { "s" }
        )
    } else {
        format!(
            "box {:.0}×{:.0} px at ({:.0}, {:.0})",
            e.size.0, e.size.1, e.cursor.x, e.cursor.y
        )
    };
    let Some(ink) = &r.ink else {
        return shape;
    };
    let inside = ink.inside(&e.polygon());
    if inside.is_empty() {
        return format!("{shape}: no ink inside yet");
    }
    let target = r.element().map(derive::Element::id);
    let mut own = 0;
    let mut from: Vec<(u32, u64)> = Vec::new();
    let mut held = Vec::new();
    // Each cell counted once: the target's first, then the first other element holding it,
    // so the parts add up to the whole.
    let order = r
        .derived
        .elements
        .iter()
        .filter(|e| Some(e.id()) == target)
        .chain(r.derived.elements.iter().filter(|e| Some(e.id()) != target));
    for el in order {
        let cells = el.cells_in(ink);
        let mine: Vec<u32> = inside
            .iter()
            .copied()
            .filter(|c| cells.binary_search(c).is_ok() && held.binary_search(c).is_err())
            .collect();
        held = ink::union(&held, &mine);
        if mine.is_empty() {
            continue;
        }
        if Some(el.id()) == target {
            own = ink.area(&mine);
        } else {
            from.push((el.id(), ink.area(&mine)));
        }
    }
    let free = ink.area(&ink::minus(&inside, &held));
    let mut s = format!("{shape}: ≈{} ink px", ink.area(&inside));
    let mut parts = Vec::new();
    if let Some(t) = target
        && own > 0
    {
        parts.push(format!("{own} already {t}'s"));
    }
    for (id, a) in from.iter().take(3) {
        parts.push(format!("{a} from {id}"));
    }
    if from.len() > 3 {
        parts.push(format!("{} more elements", from.len() - 3));
    }
    if free > 0 {
        parts.push(format!("{free} in no element"));
    }
    let _ = write!(s, " ({})", parts.join(", "));
    s
}

pub(super) fn region(r: &mut Review, mut e: RegionEdit, a: &Action) -> Vec<Effect> {
    let step = scan_side(r) * STEP;
    let cell = r.ink.as_ref().map_or(1.0, |i| f64::from(i.arrival.scale));
    if let Some((dx, dy, fine)) = nudge(a) {
        let s = if fine { cell } else { step.max(cell) };
        e.cursor = super::clamp_to_scan(
            r,
            Point {
                x: e.cursor.x + dx * s,
                y: e.cursor.y + dy * s,
            },
        );
        return enter(r, e);
    }
    let resize = |e: &mut RegionEdit, fx: f64, fy: f64| {
        let min = 2.0 * cell;
        e.size = ((e.size.0 * fx).max(min), (e.size.1 * fy).max(min));
    };
    match a {
        Action::GrowBox => resize(&mut e, 1.25, 1.25),
        Action::ShrinkBox => resize(&mut e, 0.8, 0.8),
        Action::WidenBox => resize(&mut e, 1.25, 1.0),
        Action::NarrowBox => resize(&mut e, 0.8, 1.0),
        Action::HeightenBox => resize(&mut e, 1.0, 1.25),
        Action::ShortenBox => resize(&mut e, 1.0, 0.8),
        Action::ToggleLasso => {
            e.lasso = !e.lasso;
            e.points.clear();
        }
        Action::AddPoint => {
            e.lasso = true;
            e.points.push(e.cursor);
        }
        Action::RemovePoint => {
            e.points.pop();
        }
        Action::Confirm => return give(r, e, false, false),
        Action::GiveToNew => return give(r, e, true, false),
        Action::CopyToNew => return give(r, e, true, true),
        Action::Cancel => {
            r.view = e.view_before;
            r.mode = Mode::Normal;
            r.status = "no ink moved".into();
            return Vec::new();
        }
        _ => return Vec::new(),
    }
    enter(r, e)
}

fn give(r: &mut Review, e: RegionEdit, new: bool, copy: bool) -> Vec<Effect> {
    let region: Vec<Point> = e
        .polygon()
        .iter()
        .map(|p| Point {
            x: (p.x * 10.0).round() / 10.0,
            y: (p.y * 10.0).round() / 10.0,
        })
        .collect();
    let empty = r.ink.as_ref().is_none_or(|i| i.inside(&region).is_empty());
    if region.len() < 3 || empty {
        r.status = format!(
            "{}: nothing to give",
            if region.len() < 3 {
                "a lasso needs three points at least"
            } else {
                "no ink inside"
            }
        );
        r.mode = Mode::Region(e);
        return Vec::new();
    }
    let to = match (new, r.element()) {
        (false, Some(el)) => el.id(),
        (false, None) | (true, _) => derive::next_id(&r.session),
    };
    r.view = e.view_before;
    r.mode = Mode::Normal;
    let frame = r.frame;
    let fx = decide(
        r,
        Decision::GiveInk {
            to,
            region,
            copy,
            frame,
        },
    );
    if let Some(i) = r.derived.holding(to) {
        r.selected = i;
    }
    fx
}

/// The left mouse button: drag across a picture to lasso ink, click a list row to select an
/// element, click the timeline to go to a frame.
pub(super) fn pointer(r: &mut Review, m: Mouse) -> Vec<Effect> {
    if r.help.is_some() {
        return Vec::new();
    }
    let at = hit(r, m.col, m.row);
    let drawing = match &r.mode {
        Mode::Region(e) => Some(e.clone()),
        _ => None,
    };
    match (m.kind, at, drawing) {
        (MouseKind::Down, Hit::Picture(p), d)
            if matches!(r.mode, Mode::Normal | Mode::Region(_)) =>
        {
            if r.ink.is_none() {
                r.status = no_timing(r);
                return Vec::new();
            }
            let view_before = d.as_ref().map_or(r.view, |d| d.view_before);
            let size = d.as_ref().map_or(
                (scan_side(r) * FIRST_SIDE, scan_side(r) * FIRST_SIDE),
                |d| d.size,
            );
            enter(
                r,
                RegionEdit {
                    lasso: true,
                    cursor: p,
                    size,
                    points: vec![p],
                    dragging: true,
                    view_before,
                },
            )
        }
        (MouseKind::Drag, Hit::Picture(p), Some(mut e)) if e.dragging => {
            let cell = r.ink.as_ref().map_or(1.0, |i| f64::from(i.arrival.scale));
            let far = e
                .points
                .last()
                .is_none_or(|q| (q.x - p.x).hypot(q.y - p.y) >= cell);
            if far {
                e.points.push(p);
            }
            e.cursor = p;
            enter(r, e)
        }
        (MouseKind::Up, _, Some(mut e)) if e.dragging => {
            e.dragging = false;
            if e.points.len() < 3 {
                // A click, not a drag: the box goes there.
                e.lasso = false;
                e.cursor = e.points.first().copied().unwrap_or(e.cursor);
                e.points.clear();
            }
            enter(r, e)
        }
        (MouseKind::Down, Hit::List(i), None) if i < r.derived.elements.len() => select(r, i),
        (MouseKind::Down, Hit::Timeline(f), None) => goto(r, f),
        _ => Vec::new(),
    }
}
