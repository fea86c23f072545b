//! What the decisions make of the proposal: the elements as the curator has them now (merged,
//! split, cut in time or by region, accepted, rejected), each candidate's state, the anchor and
//! the registration. A pure function of `session.json` (and the ink cells of
//! [`super::ink::Ink`]), recomputed after every decision, so undo is just "one fewer".

use super::ink::{self, Ink};
use crate::scene::{
    BoxPx, Decision, DropStage, Mat3, Point, RegistrationSegment, Role, SessionFile, homography,
};

/// Where an element stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ElementState {
    Proposed,
    Accepted,
    Rejected,
}

impl ElementState {
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Proposed => "proposed",
            Self::Accepted => "accepted",
            Self::Rejected => "rejected",
        }
    }
}

/// A keyframe candidate's state on the timeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CandidateState {
    /// Kept by the pipeline as an element's keyframe, not decided yet.
    Proposed,
    Accepted,
    Rejected,
    /// The keyframe of an element that was merged into a later one.
    Merged,
    /// Dropped by a stage; the reason is in the candidate.
    Dropped(DropStage),
    /// A dropped candidate the curator made a keyframe.
    Promoted,
    /// A kept keyframe whose element took a promoted candidate instead.
    Replaced,
}

impl CandidateState {
    #[must_use]
    pub fn label(self) -> String {
        match self {
            Self::Proposed => "proposed".into(),
            Self::Accepted => "accepted".into(),
            Self::Rejected => "rejected".into(),
            Self::Merged => "merged".into(),
            Self::Dropped(s) => format!("dropped: {}", s.label()),
            Self::Promoted => "promoted".into(),
            Self::Replaced => "replaced by a promoted frame".into(),
        }
    }
}

/// One element as the curator has it: one or more proposed elements.
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    /// Proposed element ids, in painting order. The first names the element.
    pub members: Vec<u32>,
    /// Painting order of the first member.
    pub order: u32,
    pub keyframe: u64,
    pub first_frame: u64,
    /// The last frame in which its strokes were painted.
    pub last_frame: u64,
    pub strokes: u32,
    /// The members' boxes together, in scan pixels.
    pub bbox_px: BoxPx,
    pub area: u64,
    pub state: ElementState,
    pub role: Role,
    /// The arrival cells it holds, once a decision cut its ink by time or region (sorted);
    /// `None` while it is exactly its members' crops.
    pub cells: Option<Vec<u32>>,
}

impl Element {
    /// One proposed element on its own.
    #[must_use]
    pub fn proposed(e: &crate::scene::ProposedElement, state: ElementState) -> Self {
        Self {
            members: vec![e.id],
            order: e.order,
            keyframe: e.keyframe,
            first_frame: e.first_frame,
            last_frame: e.frames.map_or(e.keyframe, |f| f[1]),
            strokes: e.strokes,
            bbox_px: e.bbox_px,
            area: e.area,
            state,
            role: e.role,
            cells: None,
        }
    }

    /// The cells it holds: its own once edited, otherwise its members' crops'.
    #[must_use]
    pub fn cells_in(&self, ink: &Ink) -> Vec<u32> {
        if let Some(c) = &self.cells {
            return c.clone();
        }
        let mut all: Vec<u32> = Vec::new();
        for id in &self.members {
            if let Some(c) = ink.cells.get(id) {
                all = ink::union(&all, c);
            }
        }
        all
    }

    /// Whether a decision cut this element's ink (it is exported from cells, not crops).
    #[must_use]
    pub fn edited(&self) -> bool {
        self.cells.is_some()
    }

    #[must_use]
    pub fn id(&self) -> u32 {
        self.members[0]
    }
}

/// The proposal with every decision applied.
#[derive(Clone, Debug, PartialEq)]
pub struct Derived {
    /// In painting order.
    pub elements: Vec<Element>,
    /// Parallel to the proposal's candidates.
    pub candidates: Vec<CandidateState>,
    /// Scan pixels.
    pub anchor: Point,
    pub registration: Vec<RegistrationSegment>,
}

impl Derived {
    /// The index of the element holding proposed element `id`.
    #[must_use]
    pub fn holding(&self, id: u32) -> Option<usize> {
        self.elements.iter().position(|e| e.members.contains(&id))
    }
}

/// Applies `decisions` to `session`'s proposal. Decisions that cut ink need `ink`; without it
/// (a session older than timing/arrival.png) they change nothing.
#[must_use]
pub fn derive(session: &SessionFile, decisions: &[Decision], ink: Option<&Ink>) -> Derived {
    let p = &session.proposal;
    let mut elements: Vec<Element> = p
        .elements
        .iter()
        .filter(|e| e.part_of.is_none())
        .map(|e| Element::proposed(e, ElementState::Proposed))
        .collect();
    elements.sort_by_key(|e| e.order);
    let mut promoted = Vec::new();
    let mut d = Derived {
        elements,
        candidates: Vec::new(),
        anchor: p.anchor,
        registration: p.registration.clone(),
    };
    for decision in decisions {
        apply(&mut d, session, decision, &mut promoted);
        if let Some(ink) = ink {
            cut(&mut d, session, ink, decision);
        }
    }
    d.candidates = p
        .candidates
        .iter()
        .map(|c| {
            if promoted.contains(&c.frame) {
                return CandidateState::Promoted;
            }
            if let Some(stage) = c.dropped_by {
                return CandidateState::Dropped(stage);
            }
            if let Some(e) = d.elements.iter().find(|e| e.keyframe == c.frame) {
                return match e.state {
                    ElementState::Proposed => CandidateState::Proposed,
                    ElementState::Accepted => CandidateState::Accepted,
                    ElementState::Rejected => CandidateState::Rejected,
                };
            }
            let merged = p.elements.iter().any(|e| {
                e.keyframe == c.frame
                    && d.holding(e.id)
                        .is_some_and(|i| d.elements[i].members.len() > 1)
            });
            if merged {
                CandidateState::Merged
            } else {
                CandidateState::Replaced
            }
        })
        .collect();
    d
}

fn apply(d: &mut Derived, session: &SessionFile, decision: &Decision, promoted: &mut Vec<u64>) {
    let set = |d: &mut Derived, id: u32, s: ElementState| {
        if let Some(i) = d.holding(id) {
            d.elements[i].state = s;
        }
    };
    match decision {
        Decision::AcceptAll => {
            for e in &mut d.elements {
                if e.state == ElementState::Proposed {
                    e.state = ElementState::Accepted;
                }
            }
        }
        Decision::Accept { element } => set(d, *element, ElementState::Accepted),
        Decision::Reject { element } => set(d, *element, ElementState::Rejected),
        Decision::Restore { element } => set(d, *element, ElementState::Proposed),
        Decision::Merge { element, with } => {
            let (Some(a), Some(b)) = (d.holding(*element), d.holding(*with)) else {
                return;
            };
            if a == b {
                return;
            }
            let (keep, gone) = (a.min(b), a.max(b));
            if d.elements[keep].edited() || d.elements[gone].edited() {
                // Cut elements merge by their cells (see `cut`), which needs the ink.
                return;
            }
            let g = d.elements.remove(gone);
            let e = &mut d.elements[keep];
            e.members.extend(g.members);
            e.keyframe = e.keyframe.max(g.keyframe);
            e.first_frame = e.first_frame.min(g.first_frame);
            e.last_frame = e.last_frame.max(g.last_frame);
            e.strokes += g.strokes;
            e.area += g.area;
            e.bbox_px = union(e.bbox_px, g.bbox_px);
            // Two decided alike stay so; otherwise the new element is the curator's to decide.
            if e.state != g.state {
                e.state = ElementState::Proposed;
            }
        }
        Decision::Split { element } => {
            let Some(i) = d.holding(*element) else { return };
            if d.elements[i].edited() {
                return;
            }
            let state = d.elements[i].state;
            let members = &d.elements[i].members;
            // A curator's merge splits into its members; a pipeline merge into its strokes.
            let ids: Vec<u32> = if members.len() > 1 {
                members.clone()
            } else {
                strokes_of(session, members[0])
            };
            if ids.len() < 2 {
                return;
            }
            let parts: Vec<Element> = ids
                .iter()
                .filter_map(|id| session.proposal.elements.iter().find(|e| e.id == *id))
                .map(|e| Element::proposed(e, state))
                .collect();
            d.elements.splice(i..=i, parts);
        }
        Decision::Promote { frame } => {
            if let Some(e) = d
                .elements
                .iter_mut()
                .filter(|e| e.first_frame <= *frame)
                .max_by_key(|e| e.first_frame)
            {
                e.keyframe = *frame;
                promoted.push(*frame);
            }
        }
        Decision::SetAnchor { anchor } => d.anchor = *anchor,
        Decision::SetRegistration {
            segment,
            frame_to_scan,
        } => {
            if let Some(s) = d.registration.get_mut(*segment) {
                s.frame_to_scan = *frame_to_scan;
            }
        }
        Decision::SetRole { element, role } => {
            if let Some(i) = d.holding(*element) {
                d.elements[i].role = *role;
            }
        }
        // Cutting ink by time or region is `cut`'s.
        Decision::SplitAtFrame { .. }
        | Decision::GiveInk { .. }
        | Decision::PromoteSpeck { .. } => {}
    }
}

/// The decisions that move ink between elements, cell by cell.
fn cut(d: &mut Derived, session: &SessionFile, ink: &Ink, decision: &Decision) {
    match decision {
        Decision::Merge { element, with } => {
            let (Some(a), Some(b)) = (d.holding(*element), d.holding(*with)) else {
                return;
            };
            if a == b || !(d.elements[a].edited() || d.elements[b].edited()) {
                return;
            }
            let (keep, gone) = (a.min(b), a.max(b));
            let cells = ink::union(
                &d.elements[keep].cells_in(ink),
                &d.elements[gone].cells_in(ink),
            );
            let g = d.elements.remove(gone);
            let e = &mut d.elements[keep];
            e.members.extend(g.members);
            e.strokes += g.strokes;
            if e.state != g.state {
                e.state = ElementState::Proposed;
            }
            e.keyframe = e.keyframe.max(g.keyframe);
            set_cells(e, ink, cells);
        }
        Decision::SplitAtFrame {
            element,
            frame,
            into,
        } => {
            let Some(i) = d.holding(*element) else { return };
            let since = d.elements[i].first_frame;
            let (before, after) = split_cells(&d.elements[i].cells_in(ink), ink, *frame, since);
            if before.is_empty() || after.is_empty() || d.holding(*into).is_some() {
                return;
            }
            let e = &mut d.elements[i];
            let keyframe = e.keyframe;
            let mut later = Element {
                members: vec![*into],
                strokes: 1,
                ..e.clone()
            };
            e.strokes = e.strokes.saturating_sub(1).max(1);
            set_cells(e, ink, before);
            date_own(e, ink, since);
            // Complete and not yet joined by the later ink: the frame before the cut.
            e.keyframe = frame.saturating_sub(1).max(e.last_frame);
            set_cells(&mut later, ink, after);
            date_own(&mut later, ink, since);
            later.keyframe = keyframe.max(later.last_frame);
            d.elements.insert(i + 1, later);
        }
        Decision::GiveInk {
            to,
            region,
            copy,
            frame,
        } => give(d, session, ink, *to, &ink.inside(region), *copy, *frame),
        Decision::PromoteSpeck { speck, into } => {
            let Some(s) = session.proposal.specks.get(*speck) else {
                return;
            };
            if d.holding(*into).is_some() {
                return;
            }
            let cells = ink.inside(&speck_region(s, ink));
            give(d, session, ink, *into, &cells, false, s.frame);
        }
        _ => {}
    }
}

/// The box a speck's ink is taken from: its own, grown by a cell.
#[must_use]
pub fn speck_region(s: &crate::scene::Speck, ink: &Ink) -> Vec<Point> {
    let m = f64::from(ink.arrival.scale);
    let b = s.bbox_px;
    let (x0, y0) = (f64::from(b.x) - m, f64::from(b.y) - m);
    let (x1, y1) = (f64::from(b.x + b.width) + m, f64::from(b.y + b.height) + m);
    [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        .map(|(x, y)| Point { x, y })
        .to_vec()
}

/// `cells` split by arrival: before `frame`, and from `frame` on. Ink that arrived before
/// `since`, the element's first frame, is older ink it shares where it crossed or lies over
/// another element: it dates nothing, and goes with the part whose own ink is nearest
/// (8-connected within `cells`; with the earlier part where none reaches it).
#[must_use]
pub fn split_cells(cells: &[u32], ink: &Ink, frame: u64, since: u64) -> (Vec<u32>, Vec<u32>) {
    let at = |c: u32| ink.arrived_near(c, cells);
    // Per cell of `cells`: `Some(true)` with the earlier part, `None` while undecided.
    let mut early: Vec<Option<bool>> = cells
        .iter()
        .map(|&c| match at(c) {
            Some(f) if f < since => None,
            f => Some(f.is_none_or(|f| f < frame)),
        })
        .collect();
    let mut wave: Vec<usize> = (0..cells.len()).filter(|&k| early[k].is_some()).collect();
    while !wave.is_empty() {
        let mut next = Vec::new();
        for k in wave {
            for c in ink.around(cells[k]) {
                if let Ok(n) = cells.binary_search(&c)
                    && early[n].is_none()
                {
                    early[n] = early[k];
                    next.push(n);
                }
            }
        }
        wave = next;
    }
    let (before, after): (Vec<_>, Vec<_>) = cells
        .iter()
        .zip(&early)
        .partition(|(_, e)| e.unwrap_or(true));
    let cells = |v: Vec<(&u32, &Option<bool>)>| v.into_iter().map(|(&c, _)| c).collect();
    (cells(before), cells(after))
}

/// Dates `e` by its own ink: the ink that arrived from `since` on, not the older ink it
/// shares with an element painted before it.
fn date_own(e: &mut Element, ink: &Ink, since: u64) {
    let own: Vec<u32> = e
        .cells
        .iter()
        .flatten()
        .copied()
        .filter(|&c| ink.arrived(c).is_none_or(|f| f >= since))
        .collect();
    if let Some((first, last)) = ink.span(&own) {
        e.first_frame = first;
        e.last_frame = last;
    }
}

/// Moves `cells` from every element holding some of them to element `to` (made when new);
/// with `copy`, gives them without taking them away. A new element is dated by the ink no
/// other element held, or at `frame` when the video timed all of it as others'.
#[allow(clippy::too_many_arguments)] // one decision's fields and the state it changes
fn give(
    d: &mut Derived,
    session: &SessionFile,
    ink: &Ink,
    to: u32,
    cells: &[u32],
    copy: bool,
    frame: u64,
) {
    if cells.is_empty() {
        return;
    }
    let target = d.holding(to);
    let others: Vec<u32> = d
        .elements
        .iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != target)
        .fold(Vec::new(), |acc, (_, e)| ink::union(&acc, &e.cells_in(ink)));
    let own_time = ink.span(&ink::minus(cells, &others));
    for (i, e) in d.elements.iter_mut().enumerate() {
        if Some(i) == target || copy {
            continue;
        }
        let held = e.cells_in(ink);
        if held.iter().any(|c| cells.binary_search(c).is_ok()) {
            set_cells(e, ink, ink::minus(&held, cells));
        }
    }
    if let Some(i) = target {
        let e = &mut d.elements[i];
        let all = ink::union(&e.cells_in(ink), cells);
        set_cells(e, ink, all);
    } else {
        let mut e = Element {
            members: vec![to],
            order: 0,
            keyframe: 0,
            first_frame: 0,
            last_frame: 0,
            strokes: 1,
            bbox_px: BoxPx {
                x: 0,
                y: 0,
                width: 0,
                height: 0,
            },
            area: 0,
            state: ElementState::Proposed,
            role: Role::Plant,
            cells: None,
        };
        set_cells(&mut e, ink, cells.to_vec());
        (e.first_frame, e.last_frame) = own_time.unwrap_or((frame, frame));
        // Its keyframe: the first candidate once its ink is all there, or the last frame.
        e.keyframe = session
            .proposal
            .candidates
            .iter()
            .map(|c| c.frame)
            .filter(|&f| f >= e.last_frame)
            .min()
            .unwrap_or_else(|| session.inputs.frames.saturating_sub(1).max(e.last_frame));
        let at = d
            .elements
            .iter()
            .position(|o| o.first_frame > e.first_frame)
            .unwrap_or(d.elements.len());
        e.order = d
            .elements
            .get(at)
            .map_or_else(|| d.elements.last().map_or(0, |l| l.order + 1), |o| o.order);
        d.elements.insert(at, e);
    }
    // An element left with no ink is gone.
    d.elements
        .retain(|e| e.cells.as_ref().is_none_or(|c| !c.is_empty()));
}

/// Gives `e` exactly `cells`, and the box, area and painting frames they make.
fn set_cells(e: &mut Element, ink: &Ink, cells: Vec<u32>) {
    if let Some(b) = ink.bounds(&cells) {
        e.bbox_px = b;
    }
    e.area = ink.area(&cells);
    if let Some((first, last)) = ink.span(&cells) {
        e.first_frame = first;
        e.last_frame = last;
    }
    e.cells = Some(cells);
}

/// The next id free for an element a decision makes: past every proposed id and every id a
/// decision (done or undone) already made.
#[must_use]
pub fn next_id(session: &SessionFile) -> u32 {
    let made = session
        .decisions
        .iter()
        .chain(&session.undone)
        .filter_map(|d| match d {
            Decision::SplitAtFrame { into, .. } | Decision::PromoteSpeck { into, .. } => {
                Some(*into)
            }
            Decision::GiveInk { to, .. } => Some(*to),
            _ => None,
        });
    session
        .proposal
        .elements
        .iter()
        .map(|e| e.id)
        .chain(made)
        .max()
        .map_or(0, |m| m + 1)
}

/// The strokes the pipeline kept of a merged element, in painting order.
#[must_use]
pub fn strokes_of(session: &SessionFile, id: u32) -> Vec<u32> {
    let mut parts: Vec<_> = session
        .proposal
        .elements
        .iter()
        .filter(|e| e.part_of == Some(id))
        .collect();
    parts.sort_by_key(|e| e.first_frame);
    parts.iter().map(|e| e.id).collect()
}

/// The smallest box holding both.
#[must_use]
pub fn union(a: BoxPx, b: BoxPx) -> BoxPx {
    let x = a.x.min(b.x);
    let y = a.y.min(b.y);
    BoxPx {
        x,
        y,
        width: (a.x + a.width).max(b.x + b.width) - x,
        height: (a.y + a.height).max(b.y + b.height) - y,
    }
}

/// The paper's corners in the video (TL, TR, BR, BL) under `frame_to_scan`.
#[must_use]
pub fn frame_corners(session: &SessionFile, frame_to_scan: &Mat3) -> Option<[Point; 4]> {
    let back = crate::scene::invert(frame_to_scan)?;
    Some(
        session
            .proposal
            .scan_sheet
            .map(|p| crate::scene::apply(&back, p)),
    )
}

/// The homography that takes video corners to the scan's sheet corners.
#[must_use]
pub fn from_corners(session: &SessionFile, corners: &[Point; 4]) -> Option<Mat3> {
    homography(corners, &session.proposal.scan_sheet)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timing::ArrivalMap;

    #[test]
    fn a_split_gives_older_shared_ink_to_the_part_beside_it_not_to_the_earlier_part() {
        // One row of 10 cells: an element's first stroke (cells 0–2, frames 10–12), older ink
        // it crossed or lies over (cells 3–6, frame 2), and its second stroke (cells 7–9,
        // frames 50–52).
        let mut a = ArrivalMap::empty(100, 10, 10);
        for (c, f) in [(0, 10), (1, 11), (2, 12), (7, 50), (8, 51), (9, 52)] {
            a.set(c, f);
        }
        for c in 3..=6 {
            a.set(c, 2);
        }
        let ink = Ink::new(a, (100, 10), std::iter::empty());
        let cells: Vec<u32> = (0..10).collect();
        assert_eq!(
            split_cells(&cells, &ink, 50, 10),
            (vec![0, 1, 2, 3, 4], vec![5, 6, 7, 8, 9]),
            "the older ink goes with the stroke nearest it"
        );
        assert_eq!(
            split_cells(&cells, &ink, 50, 0),
            ((0..7).collect(), vec![7, 8, 9]),
            "dated by its own arrival, all of it went to the earlier part"
        );
    }
}
