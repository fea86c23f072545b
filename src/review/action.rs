//! What the curator can ask for ([`Action`]) and what the review asks the runtime to do in
//! turn ([`Effect`]). Each action's name, help label and bindability are declared once, in the
//! `actions!` table below (helix's `static_commands!` habit), so none ships undocumented.

use serde::{Deserialize, Serialize};

/// A mouse button event on the screen, in cells (only the left button reaches the review).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mouse {
    pub kind: MouseKind,
    pub col: u16,
    pub row: u16,
}

/// What the left button did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MouseKind {
    Down,
    Drag,
    Up,
}

/// Declares [`Action`]: the bindable variants (unit, with their snake_case keymap name and a
/// help label) and the internal ones (the runtime's answers, never in a keymap), and from the
/// same lines `Action::BINDABLE` and `Action::label`.
macro_rules! actions {
    (
        bindable { $( $(#[doc = $doc:literal])* $name:ident => $label:literal, )* }
        internal { $( $(#[doc = $idoc:literal])* $iname:ident
            $( ( $($ity:ty),* ) )? $( { $($ifield:ident : $ifty:ty),* } )? => $ilabel:literal, )* }
    ) => {
        /// One thing the review can be told. Bindable variants have a snake_case name (the
        /// keymap's right-hand side); internal ones are what the runtime answers with.
        #[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum Action {
            $( $(#[doc = $doc])* $name, )*
            $( $(#[doc = $idoc])* #[serde(skip)] $iname $( ( $($ity),* ) )? $( { $($ifield : $ifty),* } )?, )*
        }

        impl Action {
            /// Every action a keymap can name, in help order.
            pub const BINDABLE: &'static [Action] = &[ $( Self::$name, )* ];

            /// What the action does, for the help overlay and `sumie keys`.
            #[must_use]
            pub fn label(&self) -> &'static str {
                match self {
                    $( Self::$name => $label, )*
                    $( Self::$iname { .. } => $ilabel, )*
                }
            }
        }
    };
}

actions! {
    bindable {
        /// One frame on.
        NextFrame => "next frame",
        /// One frame back.
        PrevFrame => "previous frame",
        /// One second on.
        ForwardSecond => "1 s on",
        /// One second back.
        BackSecond => "1 s back",
        /// Ten seconds on.
        ForwardTenSeconds => "10 s on",
        /// Ten seconds back.
        BackTenSeconds => "10 s back",
        /// The first frame.
        FirstFrame => "first frame",
        /// The last frame.
        LastFrame => "last frame",
        /// The next keyframe candidate, whatever its state.
        NextCandidate => "next keyframe candidate",
        /// The previous keyframe candidate.
        PrevCandidate => "previous keyframe candidate",
        /// The next element's keyframe (selects the element).
        NextKeyframe => "next element's keyframe",
        /// The previous element's keyframe.
        PrevKeyframe => "previous element's keyframe",
        /// Type a frame number and go there.
        JumpToFrame => "jump to a frame number",
        /// Select the next element in the list (and go to its keyframe).
        SelectNextElement => "select next element",
        /// Select the previous element in the list.
        SelectPrevElement => "select previous element",
        /// Accept the selected element and its keyframe.
        Accept => "accept element + keyframe",
        /// Reject the selected element and its keyframe.
        Reject => "reject element + keyframe",
        /// Back to the pipeline's proposal for the selected element.
        Restore => "restore the proposal",
        /// Merge the selected element with the one painted before it.
        MergePrev => "merge with the previous element",
        /// Merge the selected element with the one painted after it.
        MergeNext => "merge with the next element",
        /// Split the selected merged element into its strokes.
        Split => "split a merged element",
        /// Split the selected element at the cursor: ink that arrived before this frame stays,
        /// ink from this frame on becomes a new element.
        SplitAtFrame => "split the element at this frame",
        /// Draw a box or lasso on the picture; its ink goes to an element.
        SelectRegion => "give ink by region (box/lasso)",
        /// The selected element's role: plant, then text, then seal.
        CycleRole => "role: plant/text/seal",
        /// Make the dropped candidate under the cursor a keyframe, overriding its stage.
        Promote => "promote a dropped candidate",
        /// The next ink speck (a drop on bare paper).
        NextSpeck => "next ink speck",
        /// The previous ink speck.
        PrevSpeck => "previous ink speck",
        /// Make the selected ink speck an element of its own.
        PromoteSpeck => "make the speck an element",
        /// Move the plant's anchor point (arrows, then confirm).
        SetAnchor => "move the anchor",
        /// Correct the registration: pick a paper corner and nudge it.
        EditRegistration => "correct the registration",
        /// Registration: select the next paper corner.
        NextCorner => "next paper corner",
        /// Registration: select the previous paper corner.
        PrevCorner => "previous paper corner",
        /// Nudge left (1 px; the anchor 10 scan px; a region's cursor a step).
        NudgeLeft => "nudge/move left",
        /// Nudge right.
        NudgeRight => "nudge/move right",
        /// Nudge up.
        NudgeUp => "nudge/move up",
        /// Nudge down.
        NudgeDown => "nudge/move down",
        /// Nudge left by a tenth (0.1 px; the anchor 1 scan px).
        NudgeLeftFine => "nudge/move left, fine",
        /// Nudge right by a tenth.
        NudgeRightFine => "nudge/move right, fine",
        /// Nudge up by a tenth.
        NudgeUpFine => "nudge/move up, fine",
        /// Nudge down by a tenth.
        NudgeDownFine => "nudge/move down, fine",
        /// Registration: back to the pipeline's homography for this segment.
        ResetRegistration => "reset this segment's registration",
        /// Registration: more screen cells per video pixel in the magnifier.
        MagnifyMore => "magnifier: closer",
        /// Registration: fewer screen cells per video pixel.
        MagnifyLess => "magnifier: farther",
        /// Region: a larger box.
        GrowBox => "box: larger",
        /// Region: a smaller box.
        ShrinkBox => "box: smaller",
        /// Region: a wider box.
        WidenBox => "box: wider",
        /// Region: a narrower box.
        NarrowBox => "box: narrower",
        /// Region: a taller box.
        HeightenBox => "box: taller",
        /// Region: a shorter box.
        ShortenBox => "box: shorter",
        /// Region: switch between a box and a freehand lasso.
        ToggleLasso => "box or lasso",
        /// Region: add the cursor as a lasso point.
        AddPoint => "lasso: add a point",
        /// Region: take back the last lasso point.
        RemovePoint => "lasso: remove the last point",
        /// Region: give the ink inside to a new element.
        GiveToNew => "give the ink to a new element",
        /// Region: a new element with the ink inside, which stays where it was too (for a
        /// stroke painted over others: the overlap is both's).
        CopyToNew => "copy the ink to a new element",
        /// Keep what the mode changed and leave it (a region: give its ink to the selected element).
        Confirm => "keep / give to the selected element",
        /// Leave the mode (or close an overlay) without keeping its change.
        Cancel => "leave without keeping / close",
        /// Show or hide the ink mask on the frame.
        ToggleInk => "overlay: ink mask",
        /// Show or hide the element outlines on the frame.
        ToggleOutline => "overlay: element outlines",
        /// Show or hide the registered paper outline on the frame.
        ToggleQuad => "overlay: paper outline",
        /// Show or hide the anchor.
        ToggleAnchor => "overlay: anchor",
        /// Cycle the large picture: frame, rectified paper, scan, element.
        CycleView => "big picture: frame/paper/scan/element",
        /// Show the large picture at full fidelity (kitty, iTerm2 or sixel; blocks elsewhere).
        Zoom => "full-fidelity picture",
        /// Show or hide the pipeline's warnings.
        ToggleWarnings => "the pipeline's warnings",
        /// Undo the last decision.
        Undo => "undo",
        /// Redo the last undone decision.
        Redo => "redo",
        /// Write elements.json, elements/, registration.json and the scene.
        Export => "export",
        /// Read session.json again from disk (after another program changed it).
        Reload => "reload session.json from disk",
        /// Show or hide this help.
        ToggleHelp => "help",
        /// Leave (asks first when decisions are not exported).
        Quit => "quit",
    }
    internal {
        /// The terminal changed size.
        Resized(u16, u16) => "terminal resized",
        /// A typed character (frame number prompt, help filter).
        Char(char) => "typed character",
        /// Backspace in a prompt.
        Backspace => "backspace",
        /// The left mouse button, on the screen.
        Pointer(Mouse) => "mouse",
        /// A signal or a lost terminal ends the review: keep the place, never ask.
        Stop => "stop",
        /// Time to try an unsaved session.json again.
        RetrySave => "retry saving",
        /// session.json was written.
        Saved => "saved",
        /// session.json changed on disk, not by us.
        ChangedOnDisk => "session.json changed on disk",
        /// Another review holds the session (why, and who), from the start or since its lock
        /// was taken over: nothing is saved from here on.
        ReadOnly(String) => "read-only",
        /// Saving was refused: the file on disk is not the one this review last read or wrote.
        SaveRefused => "save refused",
        /// Writing session.json failed (a full disk, say).
        SaveFailed { file: String, why: String } => "save failed",
        /// The keymap file changed and was loaded again.
        KeymapReloaded => "keymap reloaded",
        /// The keymap file changed but is wrong.
        KeymapFailed(String) => "keymap not reloaded",
        /// The video cannot be opened.
        FramesMissing(String) => "no frames",
        /// One frame could not be decoded.
        FrameFailed { frame: u64, why: String } => "frame failed",
        /// The scan could not be read.
        ScanFailed => "scan failed",
        /// A frame or the scan arrived (figures measured on them are due again).
        PicturesChanged => "pictures changed",
        /// timing/arrival.png is there but cannot be used.
        TimingFailed(String) => "timing failed",
        /// A step of the export.
        ExportProgress { step: String, done: u64, total: u64 } => "exporting",
        /// Export is done: what it wrote, and how long it took.
        Exported { report: String, millis: u64 } => "exported",
        /// Export failed (the message names the file).
        ExportFailed(String) => "export failed",
        /// session.json was read again: this is the fresh review.
        Reloaded => "reloaded",
        /// session.json could not be read again.
        ReloadFailed(String) => "reload failed",
        /// The full-fidelity picture was shown, with what (kitty, sixel, blocks…).
        Zoomed(String) => "zoomed",
        /// The full-fidelity picture could not be shown.
        ZoomFailed(String) => "zoom failed",
    }
}

/// What the review asks the runtime to do. The runtime carries it out and answers with an
/// [`Action`] where there is something to answer.
#[derive(Clone, Debug, PartialEq)]
pub enum Effect {
    /// Write session.json (decisions, undone decisions and place) atomically.
    Save,
    /// Decode this frame for the large picture.
    LoadFrame(u64),
    /// Write elements.json, elements/*.png, registration.json and scene/ from the decisions.
    Export,
    /// Read session.json again and start over from it.
    Reload,
    /// Show a picture at full fidelity outside the TUI.
    Zoom,
    /// Leave.
    Quit,
}

impl Action {
    /// The keymap name (`next_frame`), or `None` for internal actions.
    #[must_use]
    pub fn name(&self) -> Option<String> {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::String(s)) => Some(s),
            _ => None,
        }
    }

    /// Whether the action changes the session (a decision, an edit, an export): what a
    /// read-only review refuses.
    #[must_use]
    pub fn edits(&self) -> bool {
        matches!(
            self,
            Self::Accept
                | Self::Reject
                | Self::Restore
                | Self::MergePrev
                | Self::MergeNext
                | Self::Split
                | Self::SplitAtFrame
                | Self::SelectRegion
                | Self::GiveToNew
                | Self::CopyToNew
                | Self::CycleRole
                | Self::Promote
                | Self::PromoteSpeck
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bindable_action_has_a_name_that_parses_back() {
        for a in Action::BINDABLE {
            let n = a.name().expect("bindable actions have names");
            assert_eq!(Action::from_name(&n).as_ref(), Some(a), "{n}");
        }
        assert_eq!(Action::Saved.name(), None);
        assert_eq!(Action::ExportFailed("x".into()).name(), None);
        assert_eq!(Action::from_name("resized"), None);
        assert_eq!(Action::from_name("stop"), None);
    }

    #[test]
    fn labels_are_unique_among_bindable_actions() {
        let mut seen = std::collections::HashSet::new();
        for a in Action::BINDABLE {
            assert!(seen.insert(a.label()), "{} twice", a.label());
        }
    }
}
