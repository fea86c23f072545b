//! What the decisions make of the proposal: the elements as the curator has them now (merged,
//! split, accepted, rejected), each candidate's state, the anchor and the registration. A pure
//! function of `session.json`, recomputed after every decision, so undo is just "one fewer".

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
        }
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

/// Applies `decisions` to `session`'s proposal.
#[must_use]
pub fn derive(session: &SessionFile, decisions: &[Decision]) -> Derived {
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
    }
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
