//! The review, headless: key strings through the real default keymap into `update`, asserting
//! the state, the effects and the rendered screen (insta snapshots in tests/snapshots/).

use std::path::Path;
use std::sync::Arc;

use ratatui::Terminal;
use ratatui::backend::TestBackend;
use sumie::review::{
    Action, BigView, CandidateState, Colours, Display, Effect, ElementState, Keymap, Mode, Review,
    Table, press, update,
};
use sumie::scene::{
    BoxPx, Decision, DropStage, KeyframeCandidate, Point, ProposedElement, RegistrationSegment,
    ReviewPlace, SessionFile, SessionInputs, SessionProposal, apply, homography,
};

const SHEET: [(f64, f64); 4] = [(50.0, 50.0), (950.0, 50.0), (950.0, 1350.0), (50.0, 1350.0)];
const PAPER_IN_VIDEO: [(f64, f64); 4] =
    [(100.0, 40.0), (540.0, 40.0), (560.0, 440.0), (80.0, 440.0)];

fn pts(p: [(f64, f64); 4]) -> [Point; 4] {
    p.map(|(x, y)| Point { x, y })
}

pub fn element(
    id: u32,
    keyframe: u64,
    first_frame: u64,
    strokes: u32,
    bbox: (u32, u32, u32, u32),
) -> ProposedElement {
    ProposedElement {
        id,
        order: id,
        keyframe,
        first_frame,
        strokes,
        bbox_px: BoxPx {
            x: bbox.0,
            y: bbox.1,
            width: bbox.2,
            height: bbox.3,
        },
        image: format!("proposal/element_{id:03}.png"),
        area: u64::from(bbox.2 * bbox.3 / 3),
        part_of: None,
        frames: None,
        role: sumie::scene::Role::Plant,
    }
}

fn candidate(frame: u64, dropped_by: Option<DropStage>, reason: &str) -> KeyframeCandidate {
    KeyframeCandidate {
        frame,
        pixels: 1000 + frame,
        dropped_by,
        reason: reason.into(),
    }
}

/// A hand-made session: 300 frames at 30 fps, four elements (the third proposed as two strokes
/// merged), three dropped candidates, one registration segment.
pub fn session() -> SessionFile {
    let h = homography(&pts(PAPER_IN_VIDEO), &pts(SHEET)).unwrap();
    SessionFile {
        format: SessionFile::FORMAT.into(),
        version: SessionFile::VERSION,
        inputs: SessionInputs {
            video: "/nonexistent/capture.mp4".into(),
            video_width: 640,
            video_height: 480,
            fps: 30.0,
            frames: 300,
            scan: "/nonexistent/scan.png".into(),
            scan_width: 1000,
            scan_height: 1400,
            scan_turned_from: None,
            scan_quarter_turns: 0,
        },
        proposal: SessionProposal {
            method: "arrival".into(),
            merge: true,
            registration: vec![RegistrationSegment {
                first_frame: 0,
                last_frame: 299,
                frame_to_scan: h,
            }],
            scan_sheet: pts(SHEET),
            candidates: vec![
                candidate(
                    20,
                    Some(DropStage::Intermediate),
                    "element 0 still being painted",
                ),
                candidate(40, None, "least occluded frame of element 0"),
                candidate(
                    70,
                    Some(DropStage::Occluded),
                    "12% hidden vs 0% at frame 90",
                ),
                candidate(90, None, "least occluded frame of element 1"),
                candidate(150, None, "least occluded frame of element 2"),
                candidate(200, Some(DropStage::Duplicate), "same ink as frame 150"),
                candidate(230, None, "least occluded frame of element 3"),
            ],
            elements: vec![
                element(0, 40, 10, 1, (450, 700, 80, 600)),
                element(1, 90, 60, 1, (200, 400, 300, 250)),
                element(2, 150, 110, 2, (550, 350, 250, 300)),
                element(3, 230, 180, 1, (400, 200, 150, 150)),
                // The strokes of element 2, as the pipeline keeps them.
                ProposedElement {
                    part_of: Some(2),
                    order: 2,
                    ..element(4, 128, 110, 1, (550, 350, 150, 300))
                },
                ProposedElement {
                    part_of: Some(2),
                    order: 2,
                    ..element(5, 150, 131, 1, (650, 350, 150, 200))
                },
            ],
            anchor: Point {
                x: 490.0,
                y: 1300.0,
            },
            agreement: 0.98,
            residual_px: 0.2,
            lens: None,
            specks: Vec::new(),
            warnings: Vec::new(),
            params: None,
        },
        decisions: Vec::new(),
        undone: Vec::new(),
        place: ReviewPlace::default(),
        exported: None,
    }
}

pub fn display() -> Display {
    Display {
        images: false,
        colours: Colours::True,
    }
}

pub fn review() -> Review {
    let mut r = Review::new(session(), "orchid.sumie", Keymap::default_map(), display());
    update(&mut r, Action::Resized(120, 36));
    r
}

pub fn keys(r: &mut Review, s: &str) -> Vec<Effect> {
    press(r, s).expect("the key string parses")
}

pub fn screen(r: &Review, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| f.render_widget(r, f.area())).unwrap();
    sumie::review::view::text(t.backend().buffer())
}

#[test]
fn arrows_step_frames_seconds_and_ten_seconds() {
    let mut r = review();
    assert_eq!(keys(&mut r, "<right>"), vec![Effect::LoadFrame(1)]);
    keys(&mut r, "<S-right>");
    assert_eq!(r.frame, 31);
    keys(&mut r, "<C-right>");
    assert_eq!(
        r.frame, 299,
        "ten seconds past the end stops at the last frame"
    );
    keys(&mut r, "<S-left><left>");
    assert_eq!(r.frame, 268);
    keys(&mut r, "<pageup>");
    assert_eq!(r.frame, 0);
    keys(&mut r, "<end>");
    assert_eq!(r.frame, 299);
    assert_eq!(keys(&mut r, "<right>"), vec![], "no frame after the last");
    keys(&mut r, "<home>");
    assert_eq!(r.frame, 0);
}

#[test]
fn brackets_visit_every_candidate_and_say_why_it_was_dropped() {
    let mut r = review();
    keys(&mut r, "]");
    assert_eq!(r.frame, 20);
    assert!(
        r.status.contains("dropped: element still being painted"),
        "{}",
        r.status
    );
    assert!(
        r.status.contains("element 0 still being painted"),
        "{}",
        r.status
    );
    keys(&mut r, "]]]");
    assert_eq!(r.frame, 90);
    keys(&mut r, "[");
    assert_eq!(r.frame, 70);
}

#[test]
fn n_and_shift_n_go_to_keyframes_and_select_their_elements() {
    let mut r = review();
    keys(&mut r, "nn");
    assert_eq!((r.frame, r.selected), (90, 1));
    keys(&mut r, "N");
    assert_eq!((r.frame, r.selected), (40, 0));
    keys(&mut r, "<down><down>");
    assert_eq!((r.frame, r.selected), (150, 2));
    keys(&mut r, "<up>");
    assert_eq!((r.frame, r.selected), (90, 1));
}

#[test]
fn g_jumps_to_a_typed_frame_number() {
    let mut r = review();
    keys(&mut r, "g12");
    assert_eq!(r.mode, Mode::Jump("12".into()));
    keys(&mut r, "<backspace>3<ret>");
    assert_eq!((r.frame, &r.mode), (13, &Mode::Normal));
    keys(&mut r, "g4000<ret>");
    assert_eq!(r.frame, 13);
    assert!(
        r.status.contains("past the last frame, 299"),
        "{}",
        r.status
    );
    keys(&mut r, "g77<esc>");
    assert_eq!((r.frame, &r.mode), (13, &Mode::Normal));
}

#[test]
fn accepting_saves_and_advances_to_the_next_keyframe() {
    let mut r = review();
    keys(&mut r, "n");
    let fx = keys(&mut r, "a");
    assert_eq!(fx, vec![Effect::Save, Effect::LoadFrame(90)]);
    assert_eq!(r.session.decisions, vec![Decision::Accept { element: 0 }]);
    assert_eq!(r.derived.elements[0].state, ElementState::Accepted);
    assert_eq!(r.derived.candidates[1], CandidateState::Accepted);
    assert_eq!((r.frame, r.selected), (90, 1));
}

#[test]
fn rejecting_marks_the_keyframe_rejected_and_restore_undoes_the_state() {
    let mut r = review();
    keys(&mut r, "nnx");
    assert_eq!(r.derived.elements[1].state, ElementState::Rejected);
    assert_eq!(r.derived.candidates[3], CandidateState::Rejected);
    keys(&mut r, "<up>R");
    assert_eq!(r.derived.elements[1].state, ElementState::Proposed);
    assert_eq!(r.derived.candidates[3], CandidateState::Proposed);
    assert_eq!(r.session.decisions.len(), 2, "restore is a decision too");
}

#[test]
fn merging_with_the_next_element_makes_one_two_stroke_leaf_and_split_undoes_it() {
    let mut r = review();
    keys(&mut r, "nm");
    assert_eq!(r.derived.elements.len(), 3);
    let e = &r.derived.elements[0];
    assert_eq!(e.members, vec![0, 1]);
    assert_eq!((e.keyframe, e.strokes), (90, 2));
    assert_eq!(
        e.bbox_px,
        BoxPx {
            x: 200,
            y: 400,
            width: 330,
            height: 900
        }
    );
    assert_eq!(r.derived.candidates[1], CandidateState::Merged);
    keys(&mut r, "s");
    assert_eq!(r.derived.elements.len(), 4);
    assert_eq!(
        r.session.decisions.last(),
        Some(&Decision::Split { element: 0 })
    );
}

#[test]
fn merging_with_the_previous_element_keeps_the_earlier_one_first() {
    let mut r = review();
    keys(&mut r, "nnnM");
    assert_eq!(r.derived.elements[1].members, vec![1, 2]);
    assert_eq!(r.selected, 1);
    keys(&mut r, "<home>nM");
    assert!(r.status.contains("no element on that side"), "{}", r.status);
}

#[test]
fn splitting_a_pipeline_merge_gives_back_its_strokes() {
    let mut r = review();
    keys(&mut r, "nnn");
    assert_eq!((r.selected, r.derived.elements[2].strokes), (2, 2));
    keys(&mut r, "s");
    assert_eq!(r.session.decisions, vec![Decision::Split { element: 2 }]);
    let ids: Vec<Vec<u32>> = r
        .derived
        .elements
        .iter()
        .map(|e| e.members.clone())
        .collect();
    assert_eq!(ids, [vec![0], vec![1], vec![4], vec![5], vec![3]]);
    assert_eq!(
        (
            r.derived.elements[2].keyframe,
            r.derived.elements[3].keyframe
        ),
        (128, 150)
    );
    keys(&mut r, "u");
    assert_eq!(r.derived.elements.len(), 4);
    keys(&mut r, "<home>ns");
    assert_eq!(
        r.status,
        "element 0 is not merged; S splits it at the cursor's frame instead"
    );
}

#[test]
fn promoting_a_dropped_candidate_makes_it_the_keyframe_of_the_element_painted_then() {
    let mut r = review();
    keys(&mut r, "]]]");
    assert_eq!(r.frame, 70);
    keys(&mut r, "P");
    assert_eq!(r.session.decisions, vec![Decision::Promote { frame: 70 }]);
    assert_eq!(r.derived.elements[1].keyframe, 70);
    assert_eq!(r.derived.candidates[2], CandidateState::Promoted);
    assert_eq!(r.derived.candidates[3], CandidateState::Replaced);
    keys(&mut r, "]P");
    assert!(r.status.contains("not a dropped candidate"), "{}", r.status);
    keys(&mut r, "<right>P");
    assert!(
        r.status.contains("no candidate at frame 91"),
        "{}",
        r.status
    );
}

#[test]
fn the_anchor_moves_by_ten_and_one_scan_pixels_and_esc_keeps_it() {
    let mut r = review();
    keys(&mut r, "A<right><right><S-up><esc>");
    assert_eq!(
        r.derived.anchor,
        Point {
            x: 490.0,
            y: 1300.0
        }
    );
    keys(&mut r, "A<right><right><S-up><ret>");
    assert_eq!(
        r.derived.anchor,
        Point {
            x: 510.0,
            y: 1299.0
        }
    );
    assert_eq!(r.mode, Mode::Normal);
}

#[test]
fn registration_nudges_a_corner_by_one_and_a_tenth_pixel_and_saves_on_leaving() {
    let mut r = review();
    let before = r.derived.registration[0].frame_to_scan;
    keys(&mut r, "e<tab><right><S-down>");
    let Mode::Registration(edit) = &r.mode else {
        panic!("not in registration mode: {:?}", r.mode)
    };
    assert_eq!(edit.corner, 1);
    assert!((edit.corners[1].x - 541.0).abs() < 1e-6 && (edit.corners[1].y - 40.1).abs() < 1e-6);
    assert!(r.status.contains("top-right corner"), "{}", r.status);
    assert!(
        r.session.decisions.is_empty(),
        "nothing is decided before leaving"
    );
    assert_eq!(keys(&mut r, "<ret>"), vec![Effect::Save]);
    let Some(Decision::SetRegistration {
        segment: 0,
        frame_to_scan,
    }) = r.session.decisions.last()
    else {
        panic!("{:?}", r.session.decisions)
    };
    let moved = apply(frame_to_scan, Point { x: 541.0, y: 40.1 });
    assert!(
        (moved.x - 950.0).abs() < 1e-6 && (moved.y - 50.0).abs() < 1e-6,
        "{moved:?}"
    );
    let same = apply(&before, Point { x: 100.0, y: 40.0 });
    let now = apply(frame_to_scan, Point { x: 100.0, y: 40.0 });
    assert!((same.x - now.x).abs() < 1e-6, "the other corners stay");
    assert!(r.status.contains("4 elements re-projected"), "{}", r.status);
}

#[test]
fn registration_reset_and_cancel_leave_no_decision() {
    let mut r = review();
    keys(&mut r, "e<right><right><esc>");
    assert!(r.session.decisions.is_empty());
    keys(&mut r, "e<right>0<ret>");
    assert!(r.session.decisions.is_empty());
    assert_eq!(r.status, "registration unchanged");
}

#[test]
fn undo_and_redo_walk_the_decisions_and_a_new_decision_drops_the_redo() {
    let mut r = review();
    keys(&mut r, "naxu");
    assert_eq!(r.session.decisions, vec![Decision::Accept { element: 0 }]);
    assert_eq!(r.session.undone, vec![Decision::Reject { element: 1 }]);
    assert_eq!(r.derived.elements[1].state, ElementState::Proposed);
    keys(&mut r, "U");
    assert_eq!(r.derived.elements[1].state, ElementState::Rejected);
    keys(&mut r, "uu<C-y>");
    assert_eq!(r.session.decisions.len(), 1);
    keys(&mut r, "<C-z>");
    assert!(r.session.decisions.is_empty());
    keys(&mut r, "u");
    assert_eq!(r.status, "nothing to undo");
    keys(&mut r, "a");
    assert!(
        r.session.undone.is_empty(),
        "a new decision ends the redo list"
    );
}

#[test]
fn toggles_views_and_outward_effects() {
    let mut r = review();
    let o = r.overlays;
    keys(&mut r, "1234");
    assert_eq!(
        (
            r.overlays.ink,
            r.overlays.outline,
            r.overlays.quad,
            r.overlays.anchor
        ),
        (!o.ink, !o.outline, !o.quad, !o.anchor)
    );
    keys(&mut r, "v");
    assert_eq!(r.view, BigView::Paper);
    keys(&mut r, "vvv");
    assert_eq!(r.view, BigView::Frame);
    assert_eq!(
        keys(&mut r, "z"),
        vec![],
        "--no-images shows no pictures, zoomed or not"
    );
    assert_eq!(r.status, "pictures are off (--no-images)");
    r.display.images = true;
    assert_eq!(keys(&mut r, "z"), vec![Effect::Zoom]);
    assert_eq!(keys(&mut r, "E"), vec![], "four elements are undecided");
    assert_eq!(
        r.status,
        "4 elements are not decided yet: E again exports them as proposed (rejected ones are left out)"
    );
    assert_eq!(keys(&mut r, "E"), vec![Effect::Save, Effect::Export]);
    keys(&mut r, "E<right>");
    assert_eq!(keys(&mut r, "E"), vec![], "anything in between asks again");
    assert_eq!(keys(&mut r, "L"), vec![Effect::Reload]);
    assert_eq!(keys(&mut r, "q"), vec![Effect::Save, Effect::Quit]);
    assert!(r.quit);
}

#[test]
fn a_change_on_disk_stops_decisions_until_reload() {
    let mut r = review();
    update(&mut r, Action::ChangedOnDisk);
    assert_eq!(keys(&mut r, "na"), vec![Effect::LoadFrame(40)]);
    assert!(r.session.decisions.is_empty());
    assert!(r.status.contains("reload it first (L)"), "{}", r.status);
    assert_eq!(keys(&mut r, "E"), vec![]);
}

#[test]
fn an_unbound_key_says_so_and_points_at_help() {
    let mut r = review();
    assert!(keys(&mut r, "%").is_empty());
    assert_eq!(r.status, "% does nothing here; ? for help");
}

#[test]
fn the_vim_keymap_steps_with_h_and_l_and_selects_with_j_and_k() {
    let mut map = Keymap::default_map();
    map.merge(sumie::review::keymap::VIM, "keymaps/vim.toml")
        .unwrap();
    let mut r = Review::new(session(), "orchid.sumie", map, display());
    keys(&mut r, "lll h");
    assert_eq!(r.frame, 2);
    keys(&mut r, "jjk");
    assert_eq!((r.selected, r.frame), (1, 90));
    keys(&mut r, ":5<ret>");
    assert_eq!(r.frame, 5);
}

#[test]
fn the_first_screen_shows_title_list_timeline_and_status() {
    let r = review();
    insta::assert_snapshot!("first_screen", screen(&r, 120, 36));
}

#[test]
fn the_screen_after_deciding_marks_states_in_list_and_timeline() {
    let mut r = review();
    keys(&mut r, "na x [[P");
    insta::assert_snapshot!("after_deciding", screen(&r, 120, 36));
}

#[test]
fn help_scrolls_through_every_binding_at_80x24_and_filters_as_you_type() {
    let mut r = review();
    update(&mut r, Action::Resized(80, 24));
    keys(&mut r, "?");
    let first = screen(&r, 80, 24);
    assert!(
        first.contains("[normal]") && first.contains("next frame"),
        "{first}"
    );
    insta::assert_snapshot!("help", first);
    // Page by page to the end, every binding of every table shows once.
    let mut seen = String::new();
    for _ in 0..40 {
        seen += &screen(&r, 80, 24);
        keys(&mut r, "<pagedown>");
    }
    for table in Table::ALL {
        for (a, _) in r.keymap.bindings(table) {
            assert!(seen.contains(a.label()), "{} never shown", a.label());
        }
        assert!(seen.contains(&format!("[{}]", table.name())));
    }
    keys(&mut r, "<home>merge");
    let s = screen(&r, 80, 24);
    assert!(
        s.contains("merge with the next element")
            && s.contains("merge with the previous element")
            && !s.contains("next frame"),
        "{s}"
    );
    assert!(s.contains("filter: merge"), "{s}");
    assert!(
        r.help.is_some() && r.session.decisions.is_empty(),
        "letters filter help and decide nothing"
    );
    keys(&mut r, "<esc>");
    assert!(
        screen(&r, 80, 24).contains("next frame"),
        "esc clears the filter"
    );
    keys(&mut r, "<esc>");
    assert!(r.help.is_none(), "and then closes help");
}

#[test]
fn a_small_terminal_gets_a_message_not_a_broken_layout() {
    let r = review();
    let s = screen(&r, 60, 20);
    assert!(
        s.starts_with("The terminal is 60×20; sumie needs at least 80×24."),
        "{s}"
    );
}

/// A synthetic frame: grey table, white paper quad, one black stroke; and a scan to match.
pub fn pictures(r: &mut Review) {
    let h = r.derived.registration[0].frame_to_scan;
    let frame = image::RgbaImage::from_fn(640, 480, |x, y| {
        let s = apply(
            &h,
            Point {
                x: f64::from(x),
                y: f64::from(y),
            },
        );
        let on_paper = (50.0..950.0).contains(&s.x) && (50.0..1350.0).contains(&s.y);
        if on_paper && (480.0..520.0).contains(&s.x) && s.y > 700.0 {
            image::Rgba([10, 10, 10, 255])
        } else if on_paper {
            image::Rgba([240, 240, 235, 255])
        } else {
            image::Rgba([120, 80, 50, 255])
        }
    });
    r.pictures.frame = Some((0, Arc::new(frame)));
    let scan = image::RgbaImage::from_fn(250, 350, |x, y| {
        if (120..130).contains(&x) && y > 175 && y < 337 {
            image::Rgba([0, 0, 0, 255])
        } else {
            image::Rgba([250, 250, 250, 255])
        }
    });
    r.pictures.scan = Some(Arc::new(scan));
    r.pictures.scan_scale = 0.25;
}

fn frame_cells(r: &Review, w: u16, h: u16) -> Vec<(ratatui::style::Color, ratatui::style::Color)> {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| f.render_widget(r, f.area())).unwrap();
    let buf = t.backend().buffer();
    // The frame pane starts below the title, inside its border.
    (2..h - 6)
        .flat_map(|y| (1..w / 2).map(move |x| (x, y)))
        .filter(|&(x, y)| buf[(x, y)].symbol() == "▀")
        .map(|(x, y)| (buf[(x, y)].fg, buf[(x, y)].bg))
        .collect()
}

#[test]
fn the_frame_is_drawn_in_half_blocks_with_its_colours_and_overlays() {
    use ratatui::style::Color;
    let mut r = review();
    r.display.images = true;
    pictures(&mut r);
    let cells = frame_cells(&r, 120, 36);
    assert!(cells.len() > 1000, "{} half-block cells", cells.len());
    let has = |c: Color| cells.iter().any(|(f, b)| *f == c || *b == c);
    assert!(has(Color::Rgb(240, 240, 235)), "paper");
    assert!(has(Color::Rgb(120, 80, 50)), "table");
    assert!(has(Color::Rgb(10, 10, 10)), "the stroke");
    assert!(has(Color::Rgb(250, 220, 40)), "the paper outline (yellow)");
    keys(&mut r, "1");
    let inked = frame_cells(&r, 120, 36);
    let red = |v: &[(Color, Color)]| {
        v.iter()
            .filter(|(f, _)| matches!(f, Color::Rgb(r, g, _) if *r > 150 && *g < 80))
            .count()
    };
    assert!(
        red(&inked) > red(&cells) + 10,
        "the ink overlay tints the stroke red"
    );
    keys(&mut r, "e");
    let editing = frame_cells(&r, 120, 36);
    let cyan = editing
        .iter()
        .filter(|(f, _)| matches!(f, Color::Rgb(r, g, b) if *r < 150 && *g > 150 && *b > 150))
        .count();
    assert!(
        cyan > 10,
        "registration shows the scan's ink reprojected in cyan ({cyan})"
    );
    r.display.colours = Colours::Ansi256;
    assert!(
        frame_cells(&r, 120, 36)
            .iter()
            .all(|(f, b)| !matches!(f, Color::Rgb(..)) && !matches!(b, Color::Rgb(..)))
    );
}

/// Writes the hand-made session into `dir` as a session folder with element crops.
pub fn session_folder(dir: &Path) {
    std::fs::create_dir_all(dir.join("proposal")).unwrap();
    let s = session();
    for e in &s.proposal.elements {
        let img = image::RgbaImage::from_pixel(
            e.bbox_px.width,
            e.bbox_px.height,
            image::Rgba([20, 20, 20, 200]),
        );
        img.save(dir.join(&e.image)).unwrap();
    }
    sumie::runtime::session::save(dir, &s).unwrap();
}

/// What the runtime does with a review's effects, minus the terminal (and the export).
pub fn carry_out(r: &mut Review, assets: &mut sumie::runtime::tui::Assets, fx: Vec<Effect>) {
    let mut queue: std::collections::VecDeque<Effect> = fx.into();
    while let Some(f) = queue.pop_front() {
        match f {
            Effect::Save => queue.extend(sumie::runtime::tui::save_and_answer(r, assets)),
            Effect::LoadFrame(n) => sumie::runtime::tui::load_frame(r, assets, n),
            _ => {}
        }
    }
}

#[test]
fn quitting_and_reopening_gives_the_same_state() {
    let dir = tempfile::tempdir().unwrap();
    session_folder(dir.path());
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, mut assets) = sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    assert!(r.status.contains("no frames"), "{}", r.status);
    let fx = press(&mut r, "na nm A<right><ret> ]]]] x u n<right><right>q").unwrap();
    assert_eq!(r.mode, Mode::QuitPrompt, "decisions not exported: q asks");
    carry_out(&mut r, &mut assets, fx);
    let fx = press(&mut r, "q").unwrap();
    assert!(r.quit, "q at the prompt quits anyway");
    carry_out(&mut r, &mut assets, fx);
    let (again, _) = sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    assert_eq!(again.session.decisions, r.session.decisions);
    assert_eq!(again.session.undone, r.session.undone);
    assert_eq!(again.derived, r.derived);
    assert_eq!((again.frame, again.selected), (r.frame, r.selected));
    assert_eq!(again.session.undone.len(), 1, "redo survives too");
}

#[test]
fn a_corrupt_or_newer_session_is_refused_by_name_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    session_folder(dir.path());
    let path = dir.path().join("session.json");
    let good = std::fs::read_to_string(&path).unwrap();
    let newer = good.replacen("\"version\": 1", "\"version\": 7", 1);
    for (text, says) in [
        ("{\"format\": \"sumie-sess", "is not a sumie session file"),
        (
            newer.as_str(),
            "format version 7, newer than this sumie reads (1)",
        ),
    ] {
        std::fs::write(&path, text).unwrap();
        let err = sumie::runtime::session::read(dir.path())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(says) && err.contains(&path.display().to_string()),
            "{err}"
        );
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            text,
            "left as it was"
        );
    }
}

#[test]
fn exporting_writes_the_decided_elements_merged_and_without_the_rejected() {
    let dir = tempfile::tempdir().unwrap();
    session_folder(dir.path());
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, _) = sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    press(&mut r, "nm<down>x").unwrap();
    let n = sumie::runtime::decided::write(dir.path(), &r.session, &r.derived, r.ink.as_deref())
        .unwrap();
    assert_eq!(n, 2);
    let el: sumie::scene::ElementsFile =
        serde_json::from_slice(&std::fs::read(dir.path().join("elements.json")).unwrap()).unwrap();
    assert_eq!(el.elements.len(), 2);
    assert_eq!(el.elements[0].strokes, 2);
    assert_eq!(el.elements[0].bbox_px.height, 900);
    let img = image::open(dir.path().join(&el.elements[0].image)).unwrap();
    assert_eq!((img.width(), img.height()), (330, 900));
    assert_eq!(el.elements[1].keyframe, 230, "element 2 was rejected");
    assert!(
        dir.path().join("proposal/element_002.png").is_file(),
        "proposals are kept"
    );
}

#[test]
fn every_nudge_moves_its_way_and_backtab_picks_the_previous_corner() {
    let mut r = review();
    keys(&mut r, "e<backtab>");
    let corner = |r: &Review| match &r.mode {
        Mode::Registration(e) => (e.corner, e.corners[e.corner]),
        m => panic!("not in registration mode: {m:?}"),
    };
    let (c, start) = corner(&r);
    assert_eq!(c, 3, "back from the top-left is the bottom-left");
    for (k, dx, dy) in [
        ("<left>", -1.0, 0.0),
        ("<right>", 1.0, 0.0),
        ("<up>", 0.0, -1.0),
        ("<down>", 0.0, 1.0),
        ("<S-left>", -0.1, 0.0),
        ("<S-right>", 0.1, 0.0),
        ("<S-up>", 0.0, -0.1),
        ("<S-down>", 0.0, 0.1),
    ] {
        let (_, before) = corner(&r);
        keys(&mut r, k);
        let (_, after) = corner(&r);
        assert!(
            (after.x - before.x - dx).abs() < 1e-9 && (after.y - before.y - dy).abs() < 1e-9,
            "{k}: {before:?} → {after:?}"
        );
    }
    let (_, end) = corner(&r);
    assert!((end.x - start.x).abs() < 1e-9 && (end.y - start.y).abs() < 1e-9);
    keys(&mut r, "<esc>A<left><up><down><down><S-left><S-right><ret>");
    assert_eq!(
        r.derived.anchor,
        Point {
            x: 480.0,
            y: 1310.0
        }
    );
}

#[test]
fn merging_elements_decided_differently_leaves_the_merge_to_decide() {
    let mut r = review();
    keys(&mut r, "nnx<up><up>m");
    assert_eq!(r.derived.elements[0].members, vec![0, 1]);
    assert_eq!(r.derived.elements[0].state, ElementState::Proposed);
    let mut r = review();
    keys(&mut r, "nnnxx<up>m");
    let merged = &r.derived.elements[r.selected];
    assert_eq!(
        (merged.members.clone(), merged.state),
        (vec![2, 3], ElementState::Rejected)
    );
}
