//! The review, pure: the curator's state ([`Review`]), what can be asked of it
//! ([`action::Action`]), what it asks back ([`action::Effect`]), the keymap and the views. No
//! I/O, clock, terminal or OpenCV here: the runtime feeds in keys and decoded pictures and
//! carries out effects, so tests drive the real keymap into `update` without a terminal.

pub mod action;
pub mod derive;
pub mod keymap;
pub mod listing;
mod update;
pub mod view;

use std::collections::HashMap;
use std::sync::Arc;

use image::RgbaImage;

use crate::scene::{Mat3, Point, SessionFile};

pub use action::{Action, Effect};
pub use derive::{CandidateState, Derived, ElementState};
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
    /// The help overlay is open (over any mode).
    pub help: bool,
    /// Export was asked for once with undecided elements; asking again goes ahead.
    pub export_armed: bool,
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
        let derived = derive::derive(&session, &session.decisions);
        let frame = session
            .place
            .frame
            .min(session.inputs.frames.saturating_sub(1));
        let selected = session
            .place
            .element
            .min(derived.elements.len().saturating_sub(1));
        let help = keymap
            .key_for(Table::Normal, Action::ToggleHelp)
            .map_or_else(String::new, |k| format!("; {k} for help"));
        let status = format!(
            "{} elements, {} decision{}{help}",
            derived.elements.len(),
            session.decisions.len(),
            if session.decisions.len() == 1 {
                ""
            } else {
                "s"
            }
        );
        Self {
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
            status,
            conflict: false,
            help: false,
            export_armed: false,
            read_only: None,
            keymap,
            size: (120, 40),
            quit: false,
        }
    }

    /// The video's frame rate, never zero.
    #[must_use]
    pub fn fps(&self) -> f64 {
        if self.session.inputs.fps > 0.0 {
            self.session.inputs.fps
        } else {
            30.0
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
