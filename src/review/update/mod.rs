//! `update`: one action in, the state changed and effects out. Deterministic, so a test is a
//! key string and the state it should leave. The runtime's answers (saved, save failed,
//! exported…) come back as actions too, so every word on the status line is decided here.

mod region;
mod registration;

use std::fmt::Write as _;

use super::action::{Action, Effect, MouseKind};
use super::derive::{self, CandidateState, ElementState};
use super::keymap::{Code, Key, KeymapError, Table, keys};
use super::view::{Hit, hit};
use super::{BigView, Help, Mode, Review};
use crate::scene::{Decision, Point, Role};

/// Feeds one key through the keymap of the current mode.
pub fn press_key(r: &mut Review, key: Key) -> Vec<Effect> {
    let key = key.normalised();
    let action = r.keymap.lookup(r.table(), key);
    if r.help.is_some() {
        return help_key(r, key, action);
    }
    match r.mode {
        Mode::Jump(_) => {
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
        Mode::QuitPrompt => return quit_prompt(r, action),
        _ => {}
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

/// Keys while help is open: they scroll it, type a filter, or close it.
fn help_key(r: &mut Review, key: Key, action: Option<Action>) -> Vec<Effect> {
    let page = usize::from(r.size.1.saturating_sub(10)).max(1);
    let Some(h) = r.help.as_mut() else {
        return Vec::new();
    };
    match key.code {
        _ if action == Some(Action::ToggleHelp) => r.help = None,
        _ if key.ctrl && action == Some(Action::Quit) => return update(r, Action::Quit),
        Code::Esc if !h.filter.is_empty() => {
            h.filter.clear();
            h.scroll = 0;
        }
        Code::Esc | Code::Enter => r.help = None,
        Code::Down => h.scroll += 1,
        Code::Up => h.scroll = h.scroll.saturating_sub(1),
        Code::PageDown | Code::Char(' ') => h.scroll += page,
        Code::PageUp => h.scroll = h.scroll.saturating_sub(page),
        Code::Home => h.scroll = 0,
        Code::End => h.scroll = usize::MAX / 2,
        Code::Backspace => {
            h.filter.pop();
            h.scroll = 0;
        }
        Code::Char(c) if !key.ctrl && !key.alt => {
            h.filter.push(c);
            h.scroll = 0;
        }
        _ => {}
    }
    Vec::new()
}

/// Keys at the quit prompt: export (then quit), quit anyway, or stay.
fn quit_prompt(r: &mut Review, action: Option<Action>) -> Vec<Effect> {
    match action {
        Some(Action::Export) if !r.conflict => {
            r.mode = Mode::Normal;
            r.quit_after_export = true;
            r.export_armed = true;
            update(r, Action::Export)
        }
        Some(Action::Quit) => quit_now(r),
        Some(Action::Reload) => {
            r.mode = Mode::Normal;
            vec![Effect::Reload]
        }
        Some(Action::Cancel) => {
            r.mode = Mode::Normal;
            r.status = "stayed; nothing was quit".into();
            Vec::new()
        }
        _ => {
            r.status = quit_question(r);
            Vec::new()
        }
    }
}

fn quit_question(r: &Review) -> String {
    let k = |a| r.key_name(Table::Normal, a);
    if r.conflict {
        return format!(
            "session.json changed on disk, so what you decided since is not saved: {} quits anyway, {} stays ({} reloads)",
            k(Action::Quit),
            k(Action::Cancel),
            k(Action::Reload)
        );
    }
    if !r.unsaved {
        // The mode's key row names the keys; the message says what is at stake.
        let since = r
            .session
            .decisions
            .len()
            .abs_diff(r.session.exported.unwrap_or(0));
        return format!(
            "{since} decision{} since the last export: elements.json and scene/ do not have {} yet",
            if since == 1 { "" } else { "s" },
            if since == 1 { "it" } else { "them" }
        );
    }
    let what = "session.json is NOT SAVED (the disk refused it), so quitting loses decisions";
    format!(
        "{what}: {} exports and quits, {} quits anyway, {} stays",
        k(Action::Export),
        k(Action::Quit),
        k(Action::Cancel)
    )
}

fn quit_now(r: &mut Review) -> Vec<Effect> {
    r.quit = true;
    r.mode = Mode::Normal;
    remember_place(r);
    vec![Effect::Save, Effect::Quit]
}

/// Carries out one action.
pub fn update(r: &mut Review, a: Action) -> Vec<Effect> {
    // Only something the curator does disarms an export asked for once.
    if a != Action::Export && (Action::BINDABLE.contains(&a) || matches!(a, Action::Pointer(_))) {
        r.export_armed = false;
    }
    if let Some(fx) = outcome(r, &a) {
        return fx;
    }
    if let Some(why) = &r.read_only {
        // Nothing to save: quitting (or a signal) just leaves.
        if matches!(a, Action::Quit | Action::Stop) {
            r.quit = true;
            return vec![Effect::Quit];
        }
        // A review that became read-only inside a mode may still leave it, not keep it; and
        // a click on the picture would start a region.
        let keeps = a == Action::Confirm
            && matches!(
                r.mode,
                Mode::Region(_) | Mode::Registration(_) | Mode::Anchor(_)
            );
        let draws = matches!(&a, Action::Pointer(m) if m.kind == MouseKind::Down
            && matches!(hit(r, m.col, m.row), Hit::Picture(_)));
        if a.edits() || keeps || draws {
            r.status = format!("read-only: {why}");
            return Vec::new();
        }
    }
    match a {
        Action::Resized(w, h) => {
            r.size = (w, h);
            Vec::new()
        }
        Action::Quit if r.unexported() || r.unsaved => {
            r.mode = Mode::QuitPrompt;
            r.status = quit_question(r);
            Vec::new()
        }
        Action::Quit | Action::Stop => quit_now(r),
        Action::ToggleHelp => {
            r.help = Some(Help::default());
            Vec::new()
        }
        Action::Reload => vec![Effect::Reload],
        Action::PicturesChanged => {
            if matches!(r.mode, Mode::Registration(_)) {
                r.status = registration::refresh(r);
            }
            Vec::new()
        }
        Action::Pointer(m) => region::pointer(r, m),
        a => match r.mode.clone() {
            Mode::Jump(text) => jump(r, text, &a),
            Mode::Registration(edit) => registration::registration(r, edit, &a),
            Mode::Anchor(at) => anchor(r, at, &a),
            Mode::Region(edit) => region::region(r, edit, &a),
            Mode::Normal | Mode::QuitPrompt => normal(r, a),
        },
    }
}

/// The runtime's answers: what became of a save, an export, a reload, a picture.
fn outcome(r: &mut Review, a: &Action) -> Option<Vec<Effect>> {
    let reload = |r: &Review| r.key_name(Table::Normal, Action::Reload);
    r.status = match a {
        Action::Saved => {
            if r.unsaved {
                r.unsaved = false;
                "saved session.json: nothing is lost".into()
            } else {
                return Some(Vec::new());
            }
        }
        Action::RetrySave => {
            return Some(if r.unsaved && !r.conflict {
                vec![Effect::Save]
            } else {
                Vec::new()
            });
        }
        Action::SaveFailed { file, why } => {
            r.unsaved = true;
            format!(
                "NOT SAVED: cannot write {file}: {why}. Every decision is kept here and saving is tried again; free some space"
            )
        }
        Action::SaveRefused => {
            r.conflict = true;
            format!(
                "NOT SAVED: session.json changed on disk (another program, or sumie watch ran the capture again); {} reloads it and the last decision is lost",
                reload(r)
            )
        }
        Action::ChangedOnDisk => {
            r.conflict = true;
            format!(
                "session.json changed on disk (another program?): decisions are not saved until you reload ({})",
                reload(r)
            )
        }
        Action::ReadOnly(why) => {
            r.read_only = Some(why.clone());
            format!("READ-ONLY: {why}")
        }
        Action::KeymapReloaded => "keymap file changed: reloaded".into(),
        Action::KeymapFailed(e) => format!("keymap not reloaded: {e}"),
        Action::FramesMissing(e) => format!("no frames: {e}; the rest of the review works"),
        Action::FrameFailed { frame, why } => format!("cannot show frame {frame}: {why}"),
        Action::ScanFailed => format!("cannot read the scan {}", r.session.inputs.scan),
        Action::TimingFailed(e) => {
            format!("{e}; splitting at a frame and giving ink by region need it")
        }
        Action::ExportProgress { step, done, total } => format!("exporting: {step} {done}/{total}"),
        Action::Exported { report, millis } => {
            r.session.exported = Some(r.session.decisions.len());
            r.exported_decisions = Some(r.session.decisions.clone());
            r.status = format!(
                "exported {report} in {:.1} s (sumie export DIR --wind … for other winds)",
                *millis as f64 / 1000.0
            );
            if std::mem::take(&mut r.quit_after_export) {
                return Some(quit_now(r));
            }
            return Some(vec![Effect::Save]);
        }
        Action::ExportFailed(e) => {
            r.quit_after_export = false;
            format!("export failed: {e}")
        }
        Action::Reloaded => {
            let n = r.curator_decisions();
            format!(
                "reloaded session.json: {n} decision{}",
                if n == 1 { "" } else { "s" }
            )
        }
        Action::ReloadFailed(e) => format!("cannot reload: {e}"),
        Action::Zoomed(how) => format!("zoomed: {} ({how})", r.view.label()),
        Action::ZoomFailed(e) => format!("zoom failed: {e}"),
        _ => return None,
    };
    Some(Vec::new())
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
            r.status = format!("go to frame (0–{})", r.last_frame());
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
        Action::Accept | Action::Reject | Action::Restore => decide_state(r, &a),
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
            let (id, with) = (e.id(), o.id());
            if (e.edited() || o.edited()) && r.ink.is_none() {
                return Vec::new();
            }
            let fx = decide(r, Decision::Merge { element: id, with });
            if let Some(i) = r.derived.holding(id) {
                r.selected = i;
            }
            fx
        }
        Action::Split => split(r),
        Action::SplitAtFrame => split_at_frame(r),
        Action::SelectRegion => region::start(r),
        Action::CycleRole => {
            let Some(e) = r.element() else {
                r.status = "no element to mark".into();
                return Vec::new();
            };
            let role = match e.role {
                Role::Plant => Role::Text,
                Role::Text => Role::Seal,
                Role::Seal => Role::Plant,
            };
            let element = e.id();
            let fx = decide(r, Decision::SetRole { element, role });
            if !fx.is_empty() && role != Role::Plant {
                r.status += " (kept, but not part of the plant)";
            }
            fx
        }
        Action::Promote => promote(r, now),
        Action::NextSpeck | Action::PrevSpeck => speck_step(r, a == Action::NextSpeck),
        Action::PromoteSpeck => promote_speck(r),
        Action::SetAnchor => {
            r.mode = Mode::Anchor(r.derived.anchor);
            r.status = "anchor: arrows move it 10 scan px (shift: 1)".into();
            Vec::new()
        }
        Action::EditRegistration => registration::start(r),
        Action::ToggleInk => toggle(r, |o| &mut o.ink, "ink mask"),
        Action::ToggleOutline => toggle(r, |o| &mut o.outline, "element outlines"),
        Action::ToggleQuad => toggle(r, |o| &mut o.quad, "paper outline"),
        Action::ToggleAnchor => toggle(r, |o| &mut o.anchor, "anchor"),
        Action::ToggleWarnings => {
            if r.session.proposal.warnings.is_empty() {
                r.status = "the pipeline left no warnings".into();
            } else {
                r.warnings = !r.warnings;
                r.status = format!("warnings {}", if r.warnings { "shown" } else { "hidden" });
            }
            Vec::new()
        }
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
        Action::Undo => history(r, true),
        Action::Redo => history(r, false),
        Action::Export => export(r),
        Action::Cancel => {
            if r.warnings {
                r.warnings = false;
            }
            r.speck = None;
            Vec::new()
        }
        _ => Vec::new(),
    }
}

/// Undo (the last decision to the redo list) or redo (back).
fn history(r: &mut Review, undo: bool) -> Vec<Effect> {
    let s = &mut r.session;
    let (from, to, verb) = if undo {
        (&mut s.decisions, &mut s.undone, ("undo", "undid"))
    } else {
        (&mut s.undone, &mut s.decisions, ("redo", "redid"))
    };
    let Some(d) = from.pop() else {
        r.status = format!("nothing to {}", verb.0);
        return Vec::new();
    };
    r.status = format!("{}: {}", verb.1, describe(&d));
    to.push(d);
    rederive(r);
    vec![Effect::Save]
}

fn export(r: &mut Review) -> Vec<Effect> {
    if r.conflict {
        r.status = "session.json changed on disk: reload before exporting".into();
        return Vec::new();
    }
    let undecided = undecided(r);
    if undecided > 0 && !r.export_armed {
        r.export_armed = true;
        let key = r.key_name(Table::Normal, Action::Export);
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

fn undecided(r: &Review) -> usize {
    r.derived
        .elements
        .iter()
        .filter(|e| e.state == ElementState::Proposed)
        .count()
}

/// Accept, reject or restore the selected element; the first two go on to the next.
fn decide_state(r: &mut Review, a: &Action) -> Vec<Effect> {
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
    let before = undecided(r);
    let mut fx = decide(r, d);
    if fx.is_empty() {
        return fx;
    }
    if *a != Action::Restore && r.selected + 1 < r.derived.elements.len() {
        let done = std::mem::take(&mut r.status);
        fx.extend(select(r, r.selected + 1));
        r.status = format!("{done}; now {}", r.status);
    }
    if before > 0 && undecided(r) == 0 {
        let _ = write!(
            r.status,
            "; all {} elements decided: {} exports",
            r.derived.elements.len(),
            r.key_name(Table::Normal, Action::Export)
        );
    }
    fx
}

fn split(r: &mut Review) -> Vec<Effect> {
    let Some(e) = r.element() else {
        return Vec::new();
    };
    let at = r.key_name(Table::Normal, Action::SplitAtFrame);
    if e.edited() {
        r.status = format!(
            "element {} was cut by frame or region; undo that to split it into its strokes",
            e.id()
        );
        return Vec::new();
    }
    if e.members.len() > 1 || derive::strokes_of(&r.session, e.id()).len() > 1 {
        let d = Decision::Split { element: e.id() };
        return decide(r, d);
    }
    r.status = format!(
        "element {} is not merged; {at} splits it at the cursor's frame instead",
        e.id()
    );
    Vec::new()
}

fn split_at_frame(r: &mut Review) -> Vec<Effect> {
    let Some(ink) = r.ink.clone() else {
        r.status = no_timing(r);
        return Vec::new();
    };
    let Some(e) = r.element() else {
        r.status = "no element to split".into();
        return Vec::new();
    };
    let (id, frame) = (e.id(), r.frame);
    // A merge split by time keeps the merge; the curator may have meant to undo the merge.
    let merged =
        !e.edited() && (e.members.len() > 1 || derive::strokes_of(&r.session, id).len() > 1);
    let cells = e.cells_in(&ink);
    let (before, after) = derive::split_cells(&cells, &ink, frame, e.first_frame);
    if before.is_empty() || after.is_empty() {
        let span = ink.span(&cells).map_or_else(String::new, |(a, b)| {
            format!(" (its ink arrived in frames {a}–{b})")
        });
        r.status = format!(
            "element {id} has no ink {} frame {frame}{span}: move to the frame where its second part begins",
            if before.is_empty() { "before" } else { "from" }
        );
        return Vec::new();
    }
    let into = derive::next_id(&r.session);
    let fx = decide(
        r,
        Decision::SplitAtFrame {
            element: id,
            frame,
            into,
        },
    );
    if !fx.is_empty() {
        let (a, b) = (ink.area(&before), ink.area(&after));
        let _ = write!(
            r.status,
            ": {id} keeps ≈{a} px painted before it, {into} has ≈{b} px"
        );
        let undo = r.key_name(Table::Normal, Action::Undo);
        // Ink the hand hid at the cursor's frame went to the later part, but may be earlier.
        let hidden = ink.hidden_at(&after, frame);
        if let Some((b0, a1)) = hidden
            .iter()
            .filter_map(|&c| ink.interval(c))
            .reduce(|(b, a), (b2, a2)| (b.min(b2), a.max(a2)))
        {
            let _ = write!(
                r.status,
                "; ≈{} px of {into}'s was hidden at frame {frame} (bare until frame {b0}, ink seen by {a1}) and may be {id}'s",
                ink.area(&hidden)
            );
        }
        // A sliver on one side: the cursor was likely not where the second part began.
        if a.min(b) * 20 < a + b {
            let share = (a.min(b) * 100).div_ceil((a + b).max(1));
            let _ = write!(
                r.status,
                "; only {share} % of its ink, the cursor may be off its painting: {undo} undoes it"
            );
        } else if merged {
            let _ = write!(
                r.status,
                " (a merge: {undo} then {} splits it back)",
                r.key_name(Table::Normal, Action::Split)
            );
        }
    }
    fx
}

/// Why a cut by time or region cannot be made here.
fn no_timing(r: &Review) -> String {
    if r.ink_pending {
        return "still reading the crops and timing/arrival.png: try again in a moment".into();
    }
    format!(
        "{} has no timing/arrival.png (made by an older sumie): run the pipeline again to cut ink by time or region",
        r.name
    )
}

fn promote(r: &mut Review, now: u64) -> Vec<Effect> {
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
                r.key_name(Table::Normal, Action::PrevCandidate),
                r.key_name(Table::Normal, Action::NextCandidate)
            );
            Vec::new()
        }
    }
}

fn speck_step(r: &mut Review, forward: bool) -> Vec<Effect> {
    let n = r.session.proposal.specks.len();
    if n == 0 {
        r.status = "the pipeline found no ink specks".into();
        return Vec::new();
    }
    let i = match (r.speck, forward) {
        (None, true) => 0,
        (None, false) => n - 1,
        (Some(i), true) => (i + 1) % n,
        (Some(i), false) => (i + n - 1) % n,
    };
    r.speck = Some(i);
    let s = &r.session.proposal.specks[i];
    let frame = s.frame;
    let text = format!(
        "speck {}/{n} landed at frame {frame}, ({:.0}, {:.0}) scan px, {}×{} px; {} makes it an element",
        i + 1,
        s.centre.x,
        s.centre.y,
        s.bbox_px.width,
        s.bbox_px.height,
        r.key_name(Table::Normal, Action::PromoteSpeck)
    );
    let fx = goto(r, frame);
    r.status = text;
    fx
}

fn promote_speck(r: &mut Review) -> Vec<Effect> {
    let Some(i) = r.speck else {
        r.status = format!(
            "no speck selected: {} / {} choose one",
            r.key_name(Table::Normal, Action::PrevSpeck),
            r.key_name(Table::Normal, Action::NextSpeck)
        );
        return Vec::new();
    };
    let Some(ink) = r.ink.clone() else {
        r.status = no_timing(r);
        return Vec::new();
    };
    let Some(s) = r.session.proposal.specks.get(i) else {
        return Vec::new();
    };
    if ink.inside(&derive::speck_region(s, &ink)).is_empty() {
        r.status = format!("speck {} has no ink the video timed", i + 1);
        return Vec::new();
    }
    let into = derive::next_id(&r.session);
    let fx = decide(r, Decision::PromoteSpeck { speck: i, into });
    if let Some(k) = r.derived.holding(into) {
        r.selected = k;
    }
    fx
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

fn jump(r: &mut Review, mut text: String, a: &Action) -> Vec<Effect> {
    match a {
        Action::Char(c) if c.is_ascii_digit() && text.len() < 9 => text.push(*c),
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
        Action::Quit => return update(r, Action::Quit),
        _ => {}
    }
    r.status = format!("go to frame: {text}▏");
    r.mode = Mode::Jump(text);
    Vec::new()
}

/// A nudge in (x, y) units, and whether it is the fine one.
fn nudge(a: &Action) -> Option<(f64, f64, bool)> {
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

fn anchor(r: &mut Review, mut at: Point, a: &Action) -> Vec<Effect> {
    if let Some((dx, dy, fine)) = nudge(a) {
        let s = if fine { 1.0 } else { 10.0 };
        at = clamp_to_scan(
            r,
            Point {
                x: at.x + dx * s,
                y: at.y + dy * s,
            },
        );
        r.mode = Mode::Anchor(at);
        r.status = format!("anchor at ({:.0}, {:.0}) scan px", at.x, at.y);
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

/// `p` moved inside the scan.
fn clamp_to_scan(r: &Review, p: Point) -> Point {
    let (w, h) = (
        f64::from(r.session.inputs.scan_width),
        f64::from(r.session.inputs.scan_height),
    );
    Point {
        x: p.x.clamp(0.0, (w - 1.0).max(0.0)),
        y: p.y.clamp(0.0, (h - 1.0).max(0.0)),
    }
}

/// Records a decision, if saving is possible: it is applied, the redo list cleared, and saved.
fn decide(r: &mut Review, d: Decision) -> Vec<Effect> {
    if r.conflict {
        r.status = format!(
            "not done: session.json changed on disk; reload it first ({})",
            r.key_name(Table::Normal, Action::Reload)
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
    r.derived = derive::derive(&r.session, &r.session.decisions, r.ink.as_deref());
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
        Decision::SplitAtFrame {
            element,
            frame,
            into,
        } => format!("split element {element} at frame {frame} into {element} and {into}"),
        Decision::GiveInk {
            to, region, copy, ..
        } => format!(
            "{} the ink of a {}-point region to element {to}",
            if *copy { "copied" } else { "gave" },
            region.len()
        ),
        Decision::PromoteSpeck { speck, into } => {
            format!("made speck {} element {into}", speck + 1)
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
        let _ = write!(
            s,
            "; keyframe of element {} ({}, painted in frames {}–{})",
            e.id(),
            e.state.label(),
            e.first_frame,
            e.last_frame
        );
    }
    s
}
