//! What the curator can ask for ([`Action`]) and what the review asks the runtime to do in
//! turn ([`Effect`]). Bindable actions carry the snake_case names the keymap files use.

use serde::{Deserialize, Serialize};

/// One thing the review can be told. Every variant a user can bind has a snake_case name (the
/// keymap's right-hand side) and a line in [`Action::label`], which the help overlay shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// One frame on.
    NextFrame,
    /// One frame back.
    PrevFrame,
    /// One second on.
    ForwardSecond,
    /// One second back.
    BackSecond,
    /// Ten seconds on.
    ForwardTenSeconds,
    /// Ten seconds back.
    BackTenSeconds,
    /// The first frame.
    FirstFrame,
    /// The last frame.
    LastFrame,
    /// The next keyframe candidate, whatever its state.
    NextCandidate,
    /// The previous keyframe candidate.
    PrevCandidate,
    /// The next element's keyframe (selects the element).
    NextKeyframe,
    /// The previous element's keyframe.
    PrevKeyframe,
    /// Type a frame number and go there.
    JumpToFrame,
    /// Select the next element in the list (and go to its keyframe).
    SelectNextElement,
    /// Select the previous element in the list.
    SelectPrevElement,
    /// Accept the selected element and its keyframe.
    Accept,
    /// Reject the selected element and its keyframe.
    Reject,
    /// Back to the pipeline's proposal for the selected element.
    Restore,
    /// Merge the selected element with the one painted before it.
    MergePrev,
    /// Merge the selected element with the one painted after it.
    MergeNext,
    /// Split the selected merged element into its strokes.
    Split,
    /// Make the dropped candidate under the cursor a keyframe, overriding its stage.
    Promote,
    /// Move the plant's anchor point (arrows, then confirm).
    SetAnchor,
    /// Correct the registration: pick a paper corner and nudge it.
    EditRegistration,
    /// Registration: select the next paper corner.
    NextCorner,
    /// Registration: select the previous paper corner.
    PrevCorner,
    /// Nudge left (1 px; the anchor 10 scan px).
    NudgeLeft,
    /// Nudge right.
    NudgeRight,
    /// Nudge up.
    NudgeUp,
    /// Nudge down.
    NudgeDown,
    /// Nudge left by a tenth (0.1 px; the anchor 1 scan px).
    NudgeLeftFine,
    /// Nudge right by a tenth.
    NudgeRightFine,
    /// Nudge up by a tenth.
    NudgeUpFine,
    /// Nudge down by a tenth.
    NudgeDownFine,
    /// Registration: back to the pipeline's homography for this segment.
    ResetRegistration,
    /// Keep what the mode changed and leave it.
    Confirm,
    /// Leave the mode (or close an overlay) without keeping its change.
    Cancel,
    /// Show or hide the ink mask on the frame.
    ToggleInk,
    /// Show or hide the element outlines on the frame.
    ToggleOutline,
    /// Show or hide the registered paper outline on the frame.
    ToggleQuad,
    /// Show or hide the anchor.
    ToggleAnchor,
    /// Cycle the large picture: frame, rectified paper, scan, element.
    CycleView,
    /// Show the large picture at full fidelity (kitty, iTerm2 or sixel; blocks elsewhere).
    Zoom,
    /// Undo the last decision.
    Undo,
    /// Redo the last undone decision.
    Redo,
    /// Write elements.json, elements/ and the scene.
    Export,
    /// Read session.json again from disk (after another program changed it).
    Reload,
    /// Show or hide this help.
    ToggleHelp,
    /// Leave (every decision is already saved).
    Quit,

    /// The terminal changed size.
    #[serde(skip)]
    Resized(u16, u16),
    /// A typed character (frame number prompt).
    #[serde(skip)]
    Char(char),
    /// Backspace in a prompt.
    #[serde(skip)]
    Backspace,
    /// session.json changed on disk, not by us.
    #[serde(skip)]
    ChangedOnDisk,
    /// The keymap file changed and was loaded again.
    #[serde(skip)]
    KeymapReloaded,
    /// Export is done.
    #[serde(skip)]
    Exported,
    /// Something the runtime did failed; the message is in `Review::status`.
    #[serde(skip)]
    Failed,
}

/// What the review asks the runtime to do. The runtime carries it out and answers with an
/// [`Action`] where there is something to answer.
#[derive(Clone, Debug, PartialEq)]
pub enum Effect {
    /// Write session.json (decisions, undone decisions and place) atomically.
    Save,
    /// Decode this frame for the large picture.
    LoadFrame(u64),
    /// Write elements.json, elements/*.png and scene/ from the decisions.
    Export,
    /// Read session.json again and start over from it.
    Reload,
    /// Show a picture at full fidelity outside the TUI.
    Zoom,
    /// Leave.
    Quit,
}

impl Action {
    /// Every action a keymap can name, in help order.
    pub const BINDABLE: &'static [Action] = &[
        Self::NextFrame,
        Self::PrevFrame,
        Self::ForwardSecond,
        Self::BackSecond,
        Self::ForwardTenSeconds,
        Self::BackTenSeconds,
        Self::FirstFrame,
        Self::LastFrame,
        Self::NextCandidate,
        Self::PrevCandidate,
        Self::NextKeyframe,
        Self::PrevKeyframe,
        Self::JumpToFrame,
        Self::SelectNextElement,
        Self::SelectPrevElement,
        Self::Accept,
        Self::Reject,
        Self::Restore,
        Self::MergePrev,
        Self::MergeNext,
        Self::Split,
        Self::Promote,
        Self::SetAnchor,
        Self::EditRegistration,
        Self::NextCorner,
        Self::PrevCorner,
        Self::NudgeLeft,
        Self::NudgeRight,
        Self::NudgeUp,
        Self::NudgeDown,
        Self::NudgeLeftFine,
        Self::NudgeRightFine,
        Self::NudgeUpFine,
        Self::NudgeDownFine,
        Self::ResetRegistration,
        Self::Confirm,
        Self::Cancel,
        Self::ToggleInk,
        Self::ToggleOutline,
        Self::ToggleQuad,
        Self::ToggleAnchor,
        Self::CycleView,
        Self::Zoom,
        Self::Undo,
        Self::Redo,
        Self::Export,
        Self::Reload,
        Self::ToggleHelp,
        Self::Quit,
    ];

    /// The keymap name (`next_frame`), or `None` for internal actions.
    #[must_use]
    pub fn name(self) -> Option<String> {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::String(s)) => Some(s),
            _ => None,
        }
    }

    /// Whether the action changes the session (a decision, an edit, an export): what a
    /// read-only review refuses.
    #[must_use]
    pub fn edits(self) -> bool {
        matches!(
            self,
            Self::Accept
                | Self::Reject
                | Self::Restore
                | Self::MergePrev
                | Self::MergeNext
                | Self::Split
                | Self::Promote
                | Self::SetAnchor
                | Self::EditRegistration
                | Self::Undo
                | Self::Redo
                | Self::Export
        )
    }

    /// The action a keymap name stands for.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        serde_json::from_value(serde_json::Value::String(name.to_owned())).ok()
    }

    /// What the action does, for the help overlay.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::NextFrame => "next frame",
            Self::PrevFrame => "previous frame",
            Self::ForwardSecond => "1 s on",
            Self::BackSecond => "1 s back",
            Self::ForwardTenSeconds => "10 s on",
            Self::BackTenSeconds => "10 s back",
            Self::FirstFrame => "first frame",
            Self::LastFrame => "last frame",
            Self::NextCandidate => "next keyframe candidate",
            Self::PrevCandidate => "previous keyframe candidate",
            Self::NextKeyframe => "next element's keyframe",
            Self::PrevKeyframe => "previous element's keyframe",
            Self::JumpToFrame => "jump to a frame number",
            Self::SelectNextElement => "select next element",
            Self::SelectPrevElement => "select previous element",
            Self::Accept => "accept element + keyframe",
            Self::Reject => "reject element + keyframe",
            Self::Restore => "restore the proposal",
            Self::MergePrev => "merge with the previous element",
            Self::MergeNext => "merge with the next element",
            Self::Split => "split a merged element",
            Self::Promote => "promote a dropped candidate",
            Self::SetAnchor => "move the anchor",
            Self::EditRegistration => "correct the registration",
            Self::NextCorner => "next paper corner",
            Self::PrevCorner => "previous paper corner",
            Self::NudgeLeft => "nudge left",
            Self::NudgeRight => "nudge right",
            Self::NudgeUp => "nudge up",
            Self::NudgeDown => "nudge down",
            Self::NudgeLeftFine => "nudge left, fine",
            Self::NudgeRightFine => "nudge right, fine",
            Self::NudgeUpFine => "nudge up, fine",
            Self::NudgeDownFine => "nudge down, fine",
            Self::ResetRegistration => "reset this segment's registration",
            Self::Confirm => "keep and leave the mode",
            Self::Cancel => "leave without keeping / close",
            Self::ToggleInk => "overlay: ink mask",
            Self::ToggleOutline => "overlay: element outlines",
            Self::ToggleQuad => "overlay: paper outline",
            Self::ToggleAnchor => "overlay: anchor",
            Self::CycleView => "big picture: frame/paper/scan/element",
            Self::Zoom => "full-fidelity picture",
            Self::Undo => "undo",
            Self::Redo => "redo",
            Self::Export => "export",
            Self::Reload => "reload session.json from disk",
            Self::ToggleHelp => "help",
            Self::Quit => "quit (decisions are saved)",
            Self::Resized(..) => "terminal resized",
            Self::Char(_) => "typed character",
            Self::Backspace => "backspace",
            Self::ChangedOnDisk => "session.json changed on disk",
            Self::KeymapReloaded => "keymap reloaded",
            Self::Exported => "exported",
            Self::Failed => "failed",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bindable_action_has_a_name_that_parses_back() {
        for &a in Action::BINDABLE {
            let n = a.name().expect("bindable actions have names");
            assert_eq!(Action::from_name(&n), Some(a), "{n}");
        }
        assert_eq!(Action::Exported.name(), None);
        assert_eq!(Action::from_name("resized"), None);
    }
}
