//! Registration mode: nudging one segment's paper corners, with the agreement figure (how much
//! of the scan's ink the frame shows dark) before and after, and a question before keeping a
//! correction that lowers it.

use super::{decide, nudge};
use crate::review::action::{Action, Effect};
use crate::review::derive;
use crate::review::keymap::Table;
use crate::review::measure::{agreement, agreement_text};
use crate::review::{Mode, RegistrationEdit, Review};
use crate::scene::Decision;

const CORNERS: [&str; 4] = ["top-left", "top-right", "bottom-right", "bottom-left"];

/// Raster pixels per video pixel in the magnifier: the first, the least and the most.
const MAGNIFY: (u8, u8, u8) = (4, 2, 12);

/// Agreement may drop this much (a share) before keeping a correction asks first: less is
/// the noise of one frame.
const DROP: f64 = 0.002;

pub(super) fn start(r: &mut Review) -> Vec<Effect> {
    let (Some(segment), Some(h)) = (r.segment(), r.frame_to_scan()) else {
        r.status = "no registration to correct".into();
        return Vec::new();
    };
    let Some(corners) = derive::frame_corners(&r.session, &h) else {
        return Vec::new();
    };
    r.mode = Mode::Registration(RegistrationEdit {
        segment,
        corner: 0,
        corners,
        before: h,
        magnify: MAGNIFY.0,
        armed: false,
        figure: String::new(),
    });
    r.status = status(r);
    Vec::new()
}

/// The status again, with the agreement measured on the pictures there are now.
pub(super) fn refresh(r: &mut Review) -> String {
    status(r)
}

/// Measures the agreement anew and says where the corner is.
fn status(r: &mut Review) -> String {
    let figure = match &r.mode {
        Mode::Registration(e) => agreement_text(r, e),
        _ => return String::new(),
    };
    let Mode::Registration(e) = &mut r.mode else {
        return String::new();
    };
    e.figure = figure;
    let e = &*e;
    let c = e.corners[e.corner];
    let orig = derive::frame_corners(&r.session, &e.before).map_or(c, |o| o[e.corner]);
    format!(
        "segment {}, {} corner at ({:.1}, {:.1}) video px, moved ({:+.1}, {:+.1}); {}",
        e.segment + 1,
        CORNERS[e.corner],
        c.x,
        c.y,
        c.x - orig.x,
        c.y - orig.y,
        e.figure
    )
}

pub(super) fn registration(r: &mut Review, mut e: RegistrationEdit, a: &Action) -> Vec<Effect> {
    if let Some((dx, dy, fine)) = nudge(a) {
        let s = if fine { 0.1 } else { 1.0 };
        let c = &mut e.corners[e.corner];
        c.x += dx * s;
        c.y += dy * s;
        if derive::from_corners(&r.session, &e.corners).is_none() {
            r.status = "that would fold the paper; not moved".into();
            return Vec::new();
        }
        e.armed = false;
        r.mode = Mode::Registration(e);
        r.status = status(r);
        return Vec::new();
    }
    match a {
        Action::NextCorner | Action::PrevCorner => {
            e.corner = (e.corner + if *a == Action::NextCorner { 1 } else { 3 }) % 4;
            r.mode = Mode::Registration(e);
            r.status = status(r);
            Vec::new()
        }
        Action::MagnifyMore | Action::MagnifyLess => {
            e.magnify = if *a == Action::MagnifyMore {
                (e.magnify + 2).min(MAGNIFY.2)
            } else {
                e.magnify.saturating_sub(2).max(MAGNIFY.1)
            };
            r.status = format!("magnifier: {} screen pixels per video pixel", e.magnify);
            r.mode = Mode::Registration(e);
            Vec::new()
        }
        Action::ResetRegistration => {
            let original = r
                .session
                .proposal
                .registration
                .get(e.segment)
                .map(|s| s.frame_to_scan);
            if let Some(c) = original.and_then(|h| derive::frame_corners(&r.session, &h)) {
                e.corners = c;
            }
            e.armed = false;
            r.mode = Mode::Registration(e);
            r.status = status(r);
            r.status.insert_str(0, "reset to the pipeline's; ");
            Vec::new()
        }
        Action::Confirm => confirm(r, e),
        Action::Cancel => {
            r.mode = Mode::Normal;
            r.status = "registration left as it was".into();
            Vec::new()
        }
        _ => Vec::new(),
    }
}

fn confirm(r: &mut Review, mut e: RegistrationEdit) -> Vec<Effect> {
    let Some(h) = derive::from_corners(&r.session, &e.corners) else {
        return Vec::new();
    };
    let before = derive::frame_corners(&r.session, &e.before).unwrap_or(e.corners);
    let moved = before
        .iter()
        .zip(&e.corners)
        .any(|(a, b)| (a.x - b.x).abs() > 1e-9 || (a.y - b.y).abs() > 1e-9);
    if !moved {
        r.mode = Mode::Normal;
        r.status = "registration unchanged".into();
        return Vec::new();
    }
    if !e.armed
        && let (Some(was), Some(now)) = (agreement(r, &e.before), agreement(r, &h))
        && now < was - DROP
    {
        e.armed = true;
        r.status = format!(
            "this correction LOWERS agreement from {:.1} % to {:.1} % (the scan's ink the frame shows dark): {} again keeps it, {} leaves it as it was",
            was * 100.0,
            now * 100.0,
            r.key_name(Table::Registration, Action::Confirm),
            r.key_name(Table::Registration, Action::Cancel)
        );
        r.mode = Mode::Registration(e);
        return Vec::new();
    }
    r.mode = Mode::Normal;
    let seg = &r.derived.registration[e.segment];
    let (first, last) = (seg.first_frame, seg.last_frame);
    let affected = r
        .derived
        .elements
        .iter()
        .filter(|el| (first..=last).contains(&el.keyframe))
        .count();
    let fx = decide(
        r,
        Decision::SetRegistration {
            segment: e.segment,
            frame_to_scan: h,
        },
    );
    if !fx.is_empty() {
        r.status = format!(
            "registration of segment {} corrected; {affected} element{} re-projected on export",
            e.segment + 1,
            if affected == 1 { "" } else { "s" }
        );
    }
    fx
}
