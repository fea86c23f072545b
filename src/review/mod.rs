//! The review, pure: the curator's state ([`Review`]), what can be asked of it
//! ([`action::Action`]), what it asks back ([`action::Effect`]), the keymap and the views. No
//! I/O, clock, terminal or OpenCV here: the runtime feeds in keys and decoded pictures and
//! carries out effects, so tests drive the real keymap into `update` without a terminal.

pub mod action;
pub mod derive;
pub mod ink;
pub mod keymap;
pub mod listing;
pub mod measure;
mod update;
pub mod view;

use std::collections::HashMap;
use std::fmt::Write as _;
use std::sync::Arc;

use image::RgbaImage;

use crate::scene::{Mat3, Point, SessionFile};

pub use action::{Action, Effect, Mouse, MouseKind};
pub use derive::{CandidateState, Derived, ElementState};
pub use ink::Ink;
pub use keymap::{Key, Keymap, Table};
pub use update::{press, press_key, update};

/// The smallest terminal the review draws in.
pub const MIN_SIZE: (u16, u16) = (80, 24);

/// How many colours the terminal shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Colours {
    True,
    Ansi256,
    Ansi16,
}

impl Colours {
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::True => "truecolor",
            Self::Ansi256 => "256",
            Self::Ansi16 => "16",
        }
    }
}

/// What the large picture shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BigView {
    Frame,
    Paper,
    Scan,
    Element,
}

impl BigView {
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Frame => "frame",
            Self::Paper => "rectified paper",
            Self::Scan => "scan",
            Self::Element => "element",
        }
    }
}

/// Which overlays the frame shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(clippy::struct_excessive_bools)] // four independent switches
pub struct Overlays {
    pub ink: bool,
    pub outline: bool,
    pub quad: bool,
    pub anchor: bool,
}

/// Correcting one segment's registration.
#[derive(Clone, Debug, PartialEq)]
pub struct RegistrationEdit {
    pub segment: usize,
    /// 0..4: TL, TR, BR, BL.
    pub corner: usize,
    /// The paper's corners in the video, as nudged so far.
    pub corners: [Point; 4],
    /// The segment's homography when the mode began.
    pub before: Mat3,
    /// The magnifier's raster pixels per video pixel.
    pub magnify: u8,
    /// Keeping was asked for once although agreement drops; asking again keeps it.
    pub armed: bool,
    /// The agreement before and now, in words (measured as the corners move, not per redraw).
    pub figure: String,
}

/// Drawing a region whose ink goes to an element.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionEdit {
    /// A freehand lasso (its points) rather than a box (around the cursor).
    pub lasso: bool,
    /// Scan pixels: the box's centre, or where the next lasso point goes.
    pub cursor: Point,
    /// The box's width and height, scan pixels.
    pub size: (f64, f64),
    /// The lasso's points, scan pixels.
    pub points: Vec<Point>,
    /// The mouse button is down, drawing the lasso.
    pub dragging: bool,
    /// The large picture before the mode (it shows the scan while drawing by keys).
    pub view_before: BigView,
}

impl RegionEdit {
    /// The region as a polygon in scan pixels (a box is its four corners).
    #[must_use]
    pub fn polygon(&self) -> Vec<Point> {
        if self.lasso {
            return self.points.clone();
        }
        let (hw, hh) = (self.size.0 / 2.0, self.size.1 / 2.0);
        let c = self.cursor;
        [(-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh)]
            .map(|(dx, dy)| Point {
                x: c.x + dx,
                y: c.y + dy,
            })
            .to_vec()
    }
}

/// The help overlay: how far it is scrolled and what it is filtered by.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Help {
    pub scroll: usize,
    pub filter: String,
}

/// What keys mean now.
#[derive(Clone, Debug, PartialEq)]
pub enum Mode {
    Normal,
    /// Typing a frame number.
    Jump(String),
    Registration(RegistrationEdit),
    /// Moving the anchor; the cursor is in scan pixels.
    Anchor(Point),
    /// Drawing a box or lasso; its ink goes to an element.
    Region(RegionEdit),
    /// Quitting with decisions not exported: export, quit anyway, or stay.
    QuitPrompt,
}

/// Pictures the runtime decoded and hands in. All optional: the review draws what it has.
#[derive(Clone, Debug, Default)]
pub struct Pictures {
    /// The current frame (or the last one decoded) and its index.
    pub frame: Option<(u64, Arc<RgbaImage>)>,
    /// The scan, scaled down; `scan_scale` is its pixels per scan pixel.
    pub scan: Option<Arc<RgbaImage>>,
    pub scan_scale: f64,
    /// Each proposed element's RGBA crop, by id (full scan resolution).
    pub elements: HashMap<u32, Arc<RgbaImage>>,
}

/// How the review draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Display {
    pub images: bool,
    pub colours: Colours,
}

/// The whole state of a review.
#[derive(Clone, Debug)]
#[allow(clippy::struct_excessive_bools)] // independent flags of one screen, not a state machine
pub struct Review {
    /// session.json as loaded, with `decisions` and `undone` kept current.
    pub session: SessionFile,
    pub derived: Derived,
    /// The session folder's name, for the title.
    pub name: String,
    pub frame: u64,
    /// Index into `derived.elements`.
    pub selected: usize,
    pub mode: Mode,
    pub overlays: Overlays,
    pub view: BigView,
    pub pictures: Pictures,
    pub display: Display,
    /// The last thing that happened, for the status line.
    pub status: String,
    /// session.json was changed by someone else; saving waits for a reload.
    pub conflict: bool,
    /// The last save failed (a full disk, say): the decisions are only here, and saving is
    /// tried again.
    pub unsaved: bool,
    /// The help overlay, when open (over any mode).
    pub help: Option<Help>,
    /// The pipeline's warnings are shown in full.
    pub warnings: bool,
    /// The selected ink speck (index into the proposal's specks).
    pub speck: Option<usize>,
    /// Export was asked for once with undecided elements; asking again goes ahead.
    pub export_armed: bool,
    /// Quit once the export under way is done (the quit prompt's export).
    pub quit_after_export: bool,
    /// The decisions as this review last exported them (`session.exported` counts them across
    /// reopenings).
    pub exported_decisions: Option<Vec<crate::scene::Decision>>,
    /// The scan's ink cells and their arrival, when the session has timing/arrival.png.
    pub ink: Option<Arc<Ink>>,
    /// The runtime is still reading the crops and the timing (`ink` may yet come).
    pub ink_pending: bool,
    /// Another review holds the session (why, and who): this one shows it and saves nothing.
    pub read_only: Option<String>,
    pub keymap: Keymap,
    pub size: (u16, u16),
    pub quit: bool,
}

impl Review {
    /// A review of `session`, where it was left.
    #[must_use]
    pub fn new(session: SessionFile, name: &str, keymap: Keymap, display: Display) -> Self {
        let derived = derive::derive(&session, &session.decisions, None);
        let frame = session
            .place
            .frame
            .min(session.inputs.frames.saturating_sub(1));
        let selected = session
            .place
            .element
            .min(derived.elements.len().saturating_sub(1));
        let mut r = Self {
            session,
            derived,
            name: name.to_owned(),
            frame,
            selected,
            mode: Mode::Normal,
            overlays: Overlays {
                ink: false,
                outline: true,
                quad: true,
                anchor: true,
            },
            view: BigView::Frame,
            pictures: Pictures::default(),
            display,
            status: String::new(),
            conflict: false,
            unsaved: false,
            help: None,
            warnings: false,
            speck: None,
            export_armed: false,
            quit_after_export: false,
            exported_decisions: None,
            ink: None,
            ink_pending: false,
            read_only: None,
            keymap,
            size: (120, 40),
            quit: false,
        };
        r.status = r.opening_status();
        r
    }

    /// The ink cells (from timing/arrival.png and the crops), once the runtime has them.
    pub fn set_ink(&mut self, ink: Option<Arc<Ink>>) {
        // Cuts by time or region count only now: the opening words count them too.
        let opening = self.status == self.opening_status();
        self.ink = ink;
        self.ink_pending = false;
        self.derived = derive::derive(&self.session, &self.session.decisions, self.ink.as_deref());
        self.selected = self
            .selected
            .min(self.derived.elements.len().saturating_sub(1));
        if opening {
            self.status = self.opening_status();
        }
    }

    /// What the status line says on opening: elements, the curator's decisions (the same
    /// count the session list shows), warnings, and where help is.
    #[must_use]
    pub fn opening_status(&self) -> String {
        let n = self.derived.elements.len();
        let mine = self.curator_decisions();
        let auto = self
            .session
            .decisions
            .iter()
            .any(|d| matches!(d, crate::scene::Decision::AcceptAll));
        let mut s = if auto && mine == 0 {
            format!(
                "{n} elements accepted as proposed by --auto{}; no decisions of yours yet",
                if self.session.exported.is_some() {
                    " and exported"
                } else {
                    ""
                }
            )
        } else {
            format!(
                "{n} elements, {mine} decision{}",
                if mine == 1 { "" } else { "s" }
            )
        };
        let w = self.session.proposal.warnings.len();
        if w > 0 {
            let key = self.key_name(Table::Normal, Action::ToggleWarnings);
            let _ = write!(s, "; {w} warning{} ({key})", if w == 1 { "" } else { "s" });
        }
        if let Some(k) = self.keymap.key_for(Table::Normal, Action::ToggleHelp) {
            let _ = write!(s, "; {k} for help");
        }
        s
    }

    /// Decisions a curator made (the automatic accept-all of `--auto` and `sumie watch` is
    /// not one), as the session list counts them.
    #[must_use]
    pub fn curator_decisions(&self) -> usize {
        self.session
            .decisions
            .iter()
            .filter(|d| !matches!(d, crate::scene::Decision::AcceptAll))
            .count()
    }

    /// Whether there are decisions the last export does not have.
    #[must_use]
    pub fn unexported(&self) -> bool {
        match &self.exported_decisions {
            Some(d) => *d != self.session.decisions,
            None => self.session.exported.unwrap_or(0) != self.session.decisions.len(),
        }
    }

    /// The key bound to `action` in `table` as the user would type it, or the action's name.
    #[must_use]
    pub fn key_name(&self, table: Table, action: Action) -> String {
        self.keymap
            .key_for(table, action.clone())
            .map_or_else(|| action.name().unwrap_or_default(), |k| k.to_string())
    }

    /// The video's frame rate, never zero.
    #[must_use]
    pub fn fps(&self) -> f64 {
        if self.session.inputs.fps > 0.0 {
            self.session.inputs.fps
        } else {
            crate::pipeline::params::FALLBACK_FPS
        }
    }

    /// The last frame index.
    #[must_use]
    pub fn last_frame(&self) -> u64 {
        self.session.inputs.frames.saturating_sub(1)
    }

    /// The registration segment holding the current frame (or the nearest one).
    #[must_use]
    pub fn segment(&self) -> Option<usize> {
        let segs = &self.derived.registration;
        segs.iter()
            .position(|s| (s.first_frame..=s.last_frame).contains(&self.frame))
            .or_else(|| (!segs.is_empty()).then(|| segs.len() - 1))
    }

    /// The homography from the current frame to the scan (live while registration is edited).
    #[must_use]
    pub fn frame_to_scan(&self) -> Option<Mat3> {
        if let Mode::Registration(r) = &self.mode {
            return derive::from_corners(&self.session, &r.corners);
        }
        Some(
            self.derived
                .registration
                .get(self.segment()?)?
                .frame_to_scan,
        )
    }

    /// The keymap table for the current mode.
    #[must_use]
    pub fn table(&self) -> Table {
        match self.mode {
            Mode::Registration(_) => Table::Registration,
            Mode::Anchor(_) => Table::Anchor,
            Mode::Region(_) => Table::Region,
            _ => Table::Normal,
        }
    }

    /// The selected element, if there is any.
    #[must_use]
    pub fn element(&self) -> Option<&derive::Element> {
        self.derived.elements.get(self.selected)
    }

    /// The candidate at the current frame, if one is there.
    #[must_use]
    pub fn candidate_here(&self) -> Option<usize> {
        self.session
            .proposal
            .candidates
            .iter()
            .position(|c| c.frame == self.frame)
    }
}
