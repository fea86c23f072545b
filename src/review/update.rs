//! `update`: one action in, the state changed and effects out. Deterministic, so a test is a
//! key string and the state it should leave.

use super::action::{Action, Effect};
use std::fmt::Write as _;

use super::derive::{self, CandidateState};
use super::keymap::{Code, Key, KeymapError, keys};
use super::{BigView, Mode, RegistrationEdit, Review};
use crate::scene::{Decision, Point};

/// Feeds one key through the keymap of the current mode.
pub fn press_key(r: &mut Review, key: Key) -> Vec<Effect> {
    let key = key.normalised();
    let action = r.keymap.lookup(r.table(), key);
    if r.help {
        if action == Some(Action::Quit) {
            return update(r, Action::Quit);
        }
        r.help = false;
        return Vec::new();
    }
    if let Mode::Jump(_) = r.mode {
        let typed = match key.code {
            Code::Enter => Action::Confirm,
            Code::Esc => Action::Cancel,
            Code::Backspace => Action::Backspace,
            Code::Char(c) if !key.ctrl && !key.alt => Action::Char(c),
            _ if action == Some(Action::Quit) => Action::Quit,
            _ => return Vec::new(),
        };
        return update(r, typed);
    }
    if let Some(a) = action {
        update(r, a)
    } else {
        r.status = format!("{key} does nothing here; {}", help_hint(r));
        Vec::new()
    }
}

/// Feeds a key string (`"aa<right><S-left>"`) through the keymap; the effects of all of them.
pub fn press(r: &mut Review, s: &str) -> Result<Vec<Effect>, KeymapError> {
    let mut out = Vec::new();
    for k in keys(s)? {
        out.extend(press_key(r, k));
    }
    Ok(out)
}

fn help_hint(r: &Review) -> String {
    r.keymap
        .key_for(r.table(), Action::ToggleHelp)
        .map_or_else(|| "see sumie keys".into(), |k| format!("{k} for help"))
}

/// Carries out one action.
pub fn update(r: &mut Review, a: Action) -> Vec<Effect> {
    if !matches!(a, Action::Export | Action::Resized(..)) {
        r.export_armed = false;
    }
    if let Some(why) = &r.read_only {
        if a == Action::Quit {
            r.quit = true;
            return vec![Effect::Quit];
        }
        if a.edits() {
            r.status = format!("read-only: {why}");
            return Vec::new();
        }
    }
    match a {
        Action::Resized(w, h) => {
            r.size = (w, h);
            return Vec::new();
        }
        Action::Quit => {
            r.quit = true;
            remember_place(r);
            return vec![Effect::Save, Effect::Quit];
        }
        Action::ToggleHelp => {
            r.help = !r.help;
            return Vec::new();
        }
        Action::Failed | Action::Exported => {
            return Vec::new();
        }
        Action::ChangedOnDisk => {
            r.conflict = true;
            r.status = format!(
                "session.json changed on disk (another program?): decisions are not saved until you reload ({})",
                key_name(r, Action::Reload)
            );
            return Vec::new();
        }
        Action::KeymapReloaded => {
            r.status = "keymap file changed: reloaded".into();
            return Vec::new();
        }
        Action::Reload => return vec![Effect::Reload],
        _ => {}
    }
    match r.mode.clone() {
        Mode::Jump(text) => jump(r, text, a),
        Mode::Registration(edit) => registration(r, edit, a),
        Mode::Anchor(at) => anchor(r, at, a),
        Mode::Normal => normal(r, a),
    }
}

fn key_name(r: &Review, a: Action) -> String {
    r.keymap
        .key_for(r.table(), a)
        .map_or_else(|| a.name().unwrap_or_default(), |k| k.to_string())
}

fn normal(r: &mut Review, a: Action) -> Vec<Effect> {
    let fps = r.fps();
    let second = fps.round().max(1.0) as i64;
    let now = r.frame;
    match a {
        Action::NextFrame => step(r, 1),
        Action::PrevFrame => step(r, -1),
        Action::ForwardSecond => step(r, second),
        Action::BackSecond => step(r, -second),
        Action::ForwardTenSeconds => step(r, 10 * second),
        Action::BackTenSeconds => step(r, -10 * second),
        Action::FirstFrame => goto(r, 0),
        Action::LastFrame => goto(r, r.last_frame()),
        Action::NextCandidate | Action::PrevCandidate => {
            let frames = r.session.proposal.candidates.iter().map(|c| c.frame);
            let target = if a == Action::NextCandidate {
                frames.filter(|&f| f > now).min()
            } else {
                frames.filter(|&f| f < now).max()
            };
            if let Some(f) = target {
                goto(r, f)
            } else {
                r.status = "no more candidates that way".into();
                Vec::new()
            }
        }
        Action::NextKeyframe | Action::PrevKeyframe => {
            let els = r.derived.elements.iter().enumerate();
            let target = if a == Action::NextKeyframe {
                els.filter(|(_, e)| e.keyframe > now)
                    .min_by_key(|(_, e)| e.keyframe)
            } else {
                els.filter(|(_, e)| e.keyframe < now)
                    .max_by_key(|(_, e)| e.keyframe)
            };
            if let Some((i, _)) = target {
                select(r, i)
            } else {
                r.status = "no more keyframes that way".into();
                Vec::new()
            }
        }
        Action::JumpToFrame => {
            r.mode = Mode::Jump(String::new());
            r.status = format!("go to frame (0–{}), ret to go, esc to stay", r.last_frame());
            Vec::new()
        }
        Action::SelectNextElement if r.selected + 1 < r.derived.elements.len() => {
            select(r, r.selected + 1)
        }
        Action::SelectPrevElement if r.selected > 0 => select(r, r.selected - 1),
        Action::SelectNextElement | Action::SelectPrevElement => {
            r.status = "no more elements that way".into();
            Vec::new()
        }
        Action::Accept | Action::Reject | Action::Restore => {
            let Some(e) = r.element() else {
                r.status = "no element to decide on".into();
                return Vec::new();
            };
            let element = e.id();
            let d = match a {
                Action::Accept => Decision::Accept { element },
                Action::Reject => Decision::Reject { element },
                _ => Decision::Restore { element },
            };
            let mut fx = decide(r, d);
            if !fx.is_empty() && a != Action::Restore && r.selected + 1 < r.derived.elements.len() {
                let done = std::mem::take(&mut r.status);
                fx.extend(select(r, r.selected + 1));
                r.status = format!("{done}; now {}", r.status);
            }
            fx
        }
        Action::MergePrev | Action::MergeNext => {
            let other = if a == Action::MergeNext {
                r.selected.checked_add(1)
            } else {
                r.selected.checked_sub(1)
            };
            let (Some(e), Some(o)) = (r.element(), other.and_then(|i| r.derived.elements.get(i)))
            else {
                r.status = "no element on that side to merge with".into();
                return Vec::new();
            };
            let d = Decision::Merge {
                element: e.id(),
                with: o.id(),
            };
            let id = e.id();
            let fx = decide(r, d);
            if let Some(i) = r.derived.holding(id) {
                r.selected = i;
            }
            fx
        }
        Action::Split => {
            let Some(e) = r.element() else {
                return Vec::new();
            };
            if e.members.len() > 1 || derive::strokes_of(&r.session, e.id()).len() > 1 {
                let d = Decision::Split { element: e.id() };
                decide(r, d)
            } else {
                r.status = if e.strokes > 1 {
                    format!(
                        "element {} merges {} strokes but the session keeps none apart (made by an older sumie, or the paper method); run again to split it",
                        e.id(),
                        e.strokes
                    )
                } else {
                    "this element is not merged".into()
                };
                Vec::new()
            }
        }
        Action::Promote => {
            let here = r.candidate_here();
            match here.map(|i| r.derived.candidates[i]) {
                Some(CandidateState::Dropped(_)) => decide(r, Decision::Promote { frame: now }),
                Some(s) => {
                    r.status = format!("frame {now} is not a dropped candidate ({})", s.label());
                    Vec::new()
                }
                None => {
                    r.status = format!(
                        "no candidate at frame {now}; {} / {} move between candidates",
                        key_name(r, Action::PrevCandidate),
                        key_name(r, Action::NextCandidate)
                    );
                    Vec::new()
                }
            }
        }
        Action::SetAnchor => {
            r.mode = Mode::Anchor(r.derived.anchor);
            r.status = "anchor: arrows move it (shift: fine), ret keeps, esc cancels".into();
            Vec::new()
        }
        Action::EditRegistration => {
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
            });
            r.status = registration_status(r);
            Vec::new()
        }
        Action::ToggleInk => toggle(r, |o| &mut o.ink, "ink mask"),
        Action::ToggleOutline => toggle(r, |o| &mut o.outline, "element outlines"),
        Action::ToggleQuad => toggle(r, |o| &mut o.quad, "paper outline"),
        Action::ToggleAnchor => toggle(r, |o| &mut o.anchor, "anchor"),
        Action::CycleView => {
            r.view = match r.view {
                BigView::Frame => BigView::Paper,
                BigView::Paper => BigView::Scan,
                BigView::Scan => BigView::Element,
                BigView::Element => BigView::Frame,
            };
            r.status = format!("big picture: {}", r.view.label());
            Vec::new()
        }
        Action::Zoom if !r.display.images => {
            r.status = "pictures are off (--no-images)".into();
            Vec::new()
        }
        Action::Zoom => vec![Effect::Zoom],
        Action::Undo => {
            let Some(d) = r.session.decisions.pop() else {
                r.status = "nothing to undo".into();
                return Vec::new();
            };
            r.status = format!("undid: {}", describe(&d));
            r.session.undone.push(d);
            rederive(r);
            vec![Effect::Save]
        }
        Action::Redo => {
            let Some(d) = r.session.undone.pop() else {
                r.status = "nothing to redo".into();
                return Vec::new();
            };
            r.status = format!("redid: {}", describe(&d));
            r.session.decisions.push(d);
            rederive(r);
            vec![Effect::Save]
        }
        Action::Export => {
            if r.conflict {
                r.status = "session.json changed on disk: reload before exporting".into();
                return Vec::new();
            }
            let undecided = r
                .derived
                .elements
                .iter()
                .filter(|e| e.state == derive::ElementState::Proposed)
                .count();
            if undecided > 0 && !r.export_armed {
                r.export_armed = true;
                let key = key_name(r, Action::Export);
                r.status = format!(
                    "{undecided} element{} not decided yet: {key} again exports {} as proposed (rejected ones are left out)",
                    if undecided == 1 { " is" } else { "s are" },
                    if undecided == 1 { "it" } else { "them" }
                );
                return Vec::new();
            }
            r.export_armed = false;
            r.status = "exporting…".into();
            remember_place(r);
            vec![Effect::Save, Effect::Export]
        }
        _ => Vec::new(),
    }
}

fn toggle(
    r: &mut Review,
    f: impl FnOnce(&mut super::Overlays) -> &mut bool,
    what: &str,
) -> Vec<Effect> {
    let v = f(&mut r.overlays);
    *v = !*v;
    r.status = format!("{what} {}", if *v { "on" } else { "off" });
    Vec::new()
}

fn jump(r: &mut Review, mut text: String, a: Action) -> Vec<Effect> {
    match a {
        Action::Char(c) if c.is_ascii_digit() && text.len() < 9 => text.push(c),
        Action::Backspace => {
            text.pop();
        }
        Action::Confirm => {
            r.mode = Mode::Normal;
            return match text.parse::<u64>() {
                Ok(f) if f <= r.last_frame() => goto(r, f),
                Ok(f) => {
                    r.status = format!("frame {f} is past the last frame, {}", r.last_frame());
                    Vec::new()
                }
                Err(_) => {
                    r.status = "no frame number typed".into();
                    Vec::new()
                }
            };
        }
        Action::Cancel => {
            r.mode = Mode::Normal;
            r.status = "stayed".into();
            return Vec::new();
        }
        _ => {}
    }
    r.status = format!("go to frame: {text}▏");
    r.mode = Mode::Jump(text);
    Vec::new()
}

/// A nudge in (x, y) units, and whether it is the fine one.
fn nudge(a: Action) -> Option<(f64, f64, bool)> {
    Some(match a {
        Action::NudgeLeft => (-1.0, 0.0, false),
        Action::NudgeRight => (1.0, 0.0, false),
        Action::NudgeUp => (0.0, -1.0, false),
        Action::NudgeDown => (0.0, 1.0, false),
        Action::NudgeLeftFine => (-1.0, 0.0, true),
        Action::NudgeRightFine => (1.0, 0.0, true),
        Action::NudgeUpFine => (0.0, -1.0, true),
        Action::NudgeDownFine => (0.0, 1.0, true),
        _ => return None,
    })
}

const CORNERS: [&str; 4] = ["top-left", "top-right", "bottom-right", "bottom-left"];

fn registration_status(r: &Review) -> String {
    let Mode::Registration(e) = &r.mode else {
        return String::new();
    };
    let c = e.corners[e.corner];
    let orig = derive::frame_corners(&r.session, &e.before).map_or(c, |o| o[e.corner]);
    format!(
        "registration, segment {}: {} corner at ({:.1}, {:.1}) video px, moved ({:+.1}, {:+.1}); {} next corner, arrows nudge 1 px (shift 0.1), ret keeps, esc cancels",
        e.segment + 1,
        CORNERS[e.corner],
        c.x,
        c.y,
        c.x - orig.x,
        c.y - orig.y,
        key_name(r, Action::NextCorner)
    )
}

fn registration(r: &mut Review, mut e: RegistrationEdit, a: Action) -> Vec<Effect> {
    if let Some((dx, dy, fine)) = nudge(a) {
        let s = if fine { 0.1 } else { 1.0 };
        let c = &mut e.corners[e.corner];
        c.x += dx * s;
        c.y += dy * s;
        if derive::from_corners(&r.session, &e.corners).is_none() {
            r.status = "that would fold the paper; not moved".into();
            return Vec::new();
        }
        r.mode = Mode::Registration(e);
        r.status = registration_status(r);
        return Vec::new();
    }
    match a {
        Action::NextCorner | Action::PrevCorner => {
            e.corner = (e.corner + if a == Action::NextCorner { 1 } else { 3 }) % 4;
            r.mode = Mode::Registration(e);
            r.status = registration_status(r);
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
            r.mode = Mode::Registration(e);
            r.status = registration_status(r);
            r.status.insert_str(0, "reset to the pipeline's; ");
            Vec::new()
        }
        Action::Confirm => {
            r.mode = Mode::Normal;
            let Some(h) = derive::from_corners(&r.session, &e.corners) else {
                return Vec::new();
            };
            let before = derive::frame_corners(&r.session, &e.before).unwrap_or(e.corners);
            let moved = before
                .iter()
                .zip(&e.corners)
                .any(|(a, b)| (a.x - b.x).abs() > 1e-9 || (a.y - b.y).abs() > 1e-9);
            if !moved {
                r.status = "registration unchanged".into();
                return Vec::new();
            }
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
        Action::Cancel => {
            r.mode = Mode::Normal;
            r.status = "registration left as it was".into();
            Vec::new()
        }
        _ => Vec::new(),
    }
}

fn anchor(r: &mut Review, mut at: Point, a: Action) -> Vec<Effect> {
    if let Some((dx, dy, fine)) = nudge(a) {
        let s = if fine { 1.0 } else { 10.0 };
        let (w, h) = (
            f64::from(r.session.inputs.scan_width),
            f64::from(r.session.inputs.scan_height),
        );
        at.x = (at.x + dx * s).clamp(0.0, (w - 1.0).max(0.0));
        at.y = (at.y + dy * s).clamp(0.0, (h - 1.0).max(0.0));
        r.mode = Mode::Anchor(at);
        r.status = format!(
            "anchor at ({:.0}, {:.0}) scan px; ret keeps, esc cancels",
            at.x, at.y
        );
        return Vec::new();
    }
    match a {
        Action::Confirm => {
            r.mode = Mode::Normal;
            decide(r, Decision::SetAnchor { anchor: at })
        }
        Action::Cancel => {
            r.mode = Mode::Normal;
            r.status = "anchor left where it was".into();
            Vec::new()
        }
        _ => Vec::new(),
    }
}

/// Records a decision, if saving is possible: it is applied, the redo list cleared, and saved.
fn decide(r: &mut Review, d: Decision) -> Vec<Effect> {
    if r.conflict {
        r.status = format!(
            "not done: session.json changed on disk; reload it first ({})",
            key_name(r, Action::Reload)
        );
        return Vec::new();
    }
    r.status = describe(&d);
    r.session.decisions.push(d);
    r.session.undone.clear();
    rederive(r);
    remember_place(r);
    vec![Effect::Save]
}

fn rederive(r: &mut Review) {
    r.derived = derive::derive(&r.session, &r.session.decisions);
    r.selected = r.selected.min(r.derived.elements.len().saturating_sub(1));
}

fn remember_place(r: &mut Review) {
    r.session.place.frame = r.frame;
    r.session.place.element = r.selected;
}

/// A decision in words, for the status line.
#[must_use]
pub fn describe(d: &Decision) -> String {
    match d {
        Decision::AcceptAll => "accepted every proposal".into(),
        Decision::Accept { element } => format!("accepted element {element}"),
        Decision::Reject { element } => format!("rejected element {element}"),
        Decision::Restore { element } => format!("element {element} back to the proposal"),
        Decision::Merge { element, with } => format!("merged elements {element} and {with}"),
        Decision::Split { element } => format!("split element {element}"),
        Decision::Promote { frame } => format!("promoted frame {frame} to a keyframe"),
        Decision::SetAnchor { anchor } => {
            format!("anchor set to ({:.0}, {:.0}) scan px", anchor.x, anchor.y)
        }
        Decision::SetRegistration { segment, .. } => {
            format!("registration of segment {} corrected", segment + 1)
        }
        Decision::SetRole { element, role } => {
            format!("element {element} marked {}", role.label())
        }
    }
}

fn step(r: &mut Review, by: i64) -> Vec<Effect> {
    let f = (r.frame as i64 + by).clamp(0, r.last_frame() as i64) as u64;
    goto(r, f)
}

/// Moves to frame `f`; on an element's keyframe, selects it.
fn goto(r: &mut Review, f: u64) -> Vec<Effect> {
    let f = f.min(r.last_frame());
    if let Some(i) = r.derived.elements.iter().position(|e| e.keyframe == f) {
        r.selected = i;
    }
    r.status = frame_status(r, f);
    if f == r.frame {
        return Vec::new();
    }
    r.frame = f;
    vec![Effect::LoadFrame(f)]
}

fn select(r: &mut Review, i: usize) -> Vec<Effect> {
    r.selected = i;
    let f = r.derived.elements[i].keyframe;
    let fx = goto(r, f);
    r.selected = i;
    fx
}

fn frame_status(r: &Review, f: u64) -> String {
    let secs = f as f64 / r.fps();
    let mut s = format!("frame {f} ({secs:.2} s)");
    if let Some(i) = r
        .session
        .proposal
        .candidates
        .iter()
        .position(|c| c.frame == f)
    {
        let c = &r.session.proposal.candidates[i];
        let state = r.derived.candidates.get(i).copied();
        s += ": candidate, ";
        s += &state.map_or_else(String::new, CandidateState::label);
        if !c.reason.is_empty() {
            let _ = write!(s, " ({})", c.reason);
        }
    }
    if let Some(e) = r.derived.elements.iter().find(|e| e.keyframe == f) {
        let _ = write!(s, "; keyframe of element {} ({})", e.id(), e.state.label());
    }
    s
}
