//! The review's curation tools, headless, through the real default keymap: splitting an element
//! at the cursor's frame, giving ink by region (a box, a lasso by keys, a lasso by mouse),
//! roles, specks, the registration magnifier and its agreement figure, pictures in 256 and 16
//! colours, every screen at 80×24, the quit prompt, and what the runtime answers (saved, save
//! failed, exported) handled by `update`. The hand-made session is tests/review.rs's, with
//! timing: each element's cells arrive left to right over its painting.

use std::path::Path;
use std::sync::Arc;

use ratatui::style::Color;
use sumie::review::{
    Action, BigView, Colours, Effect, Ink, Keymap, Mode, Mouse, MouseKind, Review, update,
};
use sumie::scene::{Decision, Point, RegistrationSegment, Role, SessionFile, Speck};
use sumie::timing::ArrivalMap;

use crate::review::{display, keys, pictures, review, screen, session};

/// Scan pixels per arrival cell in these tests.
const CELL: u32 = 10;
/// Ink in no element: a 50-px square at (100, 100), arrived at frame 250.
const FREE: (u32, u32, u32) = (100, 100, 50);

/// The arrival map of the hand-made session: each proposed element's cells arrive left to
/// right from its first frame to its keyframe; the free square arrives at frame 250.
fn arrival(s: &SessionFile) -> ArrivalMap {
    let mut a = ArrivalMap::empty(s.inputs.scan_width, s.inputs.scan_height, CELL);
    for e in s.proposal.elements.iter().filter(|e| e.part_of.is_none()) {
        let b = e.bbox_px;
        let (cx0, cx1) = (b.x / CELL, (b.x + b.width) / CELL);
        for cy in b.y / CELL..(b.y + b.height) / CELL {
            for cx in cx0..cx1 {
                let f = e.first_frame
                    + u64::from(cx - cx0) * (e.keyframe - e.first_frame) / u64::from(cx1 - cx0);
                a.set((cy * a.width + cx) as usize, f);
            }
        }
    }
    let (x, y, side) = FREE;
    for cy in y / CELL..(y + side) / CELL {
        for cx in x / CELL..(x + side) / CELL {
            a.set((cy * a.width + cx) as usize, 250);
        }
    }
    a
}

/// Crops as `session_folder` writes them: the element's whole box.
fn crops(s: &SessionFile) -> Vec<(u32, sumie::scene::BoxPx, image::RgbaImage)> {
    s.proposal
        .elements
        .iter()
        .map(|e| {
            let img = image::RgbaImage::from_pixel(
                e.bbox_px.width,
                e.bbox_px.height,
                image::Rgba([20, 20, 20, 200]),
            );
            (e.id, e.bbox_px, img)
        })
        .collect()
}

fn ink(s: &SessionFile) -> Ink {
    let c = crops(s);
    Ink::new(
        arrival(s),
        (s.inputs.scan_width, s.inputs.scan_height),
        c.iter().map(|(id, b, img)| (*id, *b, img)),
    )
}

/// The hand-made review with its timing.
fn inked() -> Review {
    let mut r = review();
    let k = ink(&r.session);
    r.set_ink(Some(Arc::new(k)));
    r
}

fn inked_with(s: SessionFile) -> Review {
    let k = ink(&s);
    let mut r = Review::new(s, "orchid.sumie", Keymap::default_map(), display());
    update(&mut r, Action::Resized(120, 36));
    r.set_ink(Some(Arc::new(k)));
    r
}

fn ids(r: &Review) -> Vec<u32> {
    r.derived
        .elements
        .iter()
        .map(sumie::review::derive::Element::id)
        .collect()
}

fn element(r: &Review, id: u32) -> &sumie::review::derive::Element {
    &r.derived.elements[r.derived.holding(id).expect("the element is there")]
}

#[test]
fn splitting_at_the_cursors_frame_gives_the_later_ink_to_a_new_element() {
    let mut r = inked();
    keys(&mut r, "nn");
    assert_eq!(r.selected, 1, "element 1, painted in frames 60–90");
    let fx = keys(&mut r, "g75<ret>S");
    assert_eq!(fx.last(), Some(&Effect::Save));
    assert_eq!(
        r.session.decisions,
        [Decision::SplitAtFrame {
            element: 1,
            frame: 75,
            into: 6
        }],
        "the new element takes the first id after the proposal's"
    );
    assert_eq!(
        ids(&r),
        [0, 1, 6, 2, 3],
        "the later part follows in painting order"
    );
    let (a, b) = (element(&r, 1), element(&r, 6));
    assert_eq!((a.bbox_px.x, a.bbox_px.width), (200, 150), "{a:?}");
    assert_eq!((b.bbox_px.x, b.bbox_px.width), (350, 150), "{b:?}");
    assert!(a.last_frame < 75 && b.first_frame == 75, "{a:?} {b:?}");
    assert_eq!((a.keyframe, b.keyframe), (74, 90));
    assert!(
        r.status.contains("split element 1 at frame 75"),
        "{}",
        r.status
    );
    keys(&mut r, "u");
    assert_eq!(ids(&r), [0, 1, 2, 3], "undo takes the split back");
    keys(&mut r, "U");
    assert_eq!(ids(&r), [0, 1, 6, 2, 3]);
    // An element whose ink all came before the cursor cannot be split there.
    keys(&mut r, "<home>nS");
    assert!(
        r.status.contains("element 0 has no ink from frame 40"),
        "{}",
        r.status
    );
    assert_eq!(r.session.decisions.len(), 1);
}

#[test]
fn a_split_at_a_frame_where_the_hand_hid_ink_says_how_much_may_be_earlier() {
    // Element 1 (frames 60–90): the ink dated 80–85 was under the hand from frame 71 on (its
    // paper last seen bare at 70), so at frame 75 it may already have been there.
    let r = review();
    let a = arrival(&r.session);
    let mut bare = ArrivalMap::empty(a.width * CELL, a.height * CELL, CELL);
    let mut hidden = 0;
    for (i, &v) in a.cells.iter().enumerate() {
        if (81..=86).contains(&v) {
            bare.set(i, 70);
            hidden += 1;
        }
    }
    assert!(hidden > 0);
    let k = ink(&r.session).with_bare(bare);
    let mut r = r;
    r.set_ink(Some(Arc::new(k.clone())));
    // With the ink overlay on, the frame pane says what the magenta is.
    r.display.images = true;
    pictures(&mut r);
    keys(&mut r, "nng75<ret>");
    let title = "magenta: ink hidden until later";
    assert!(!screen(&r, 120, 36).contains(title));
    keys(&mut r, "1");
    assert!(
        screen(&r, 120, 36).contains(title),
        "{}",
        screen(&r, 120, 36)
    );
    keys(&mut r, "g87<ret>");
    assert!(
        !screen(&r, 120, 36).contains(title),
        "nothing is hidden at frame 87"
    );
    keys(&mut r, "g75<ret>S");
    assert!(
        r.status.contains("split element 1 at frame 75")
            && r.status.contains(
                "of 6's was hidden at frame 75 (bare until frame 70, ink seen by 85) and may be 1's"
            ),
        "{}",
        r.status
    );
    // After the hidden span nothing is in doubt; without the map the review says nothing.
    let mut r = review();
    r.set_ink(Some(Arc::new(k)));
    keys(&mut r, "nng87<ret>S");
    assert!(!r.status.contains("hidden"), "{}", r.status);
    let mut r = inked();
    keys(&mut r, "nng75<ret>S");
    assert!(!r.status.contains("hidden"), "{}", r.status);
}

#[test]
fn a_split_by_time_of_a_merge_or_off_its_painting_says_so() {
    // From the cold trial: a split by time of a merge keeps the merge, and a cursor past the
    // element's painting cuts off a sliver; both are made, and the message says so.
    let mut r = inked();
    keys(&mut r, "nm");
    keys(&mut r, "g60<ret>S");
    assert!(
        r.status.contains("split element 0 at frame 60")
            && r.status.contains("(a merge: u then s splits it back)"),
        "{}",
        r.status
    );
    let mut r = inked();
    keys(&mut r, "nng89<ret>S");
    assert!(
        r.status
            .contains("% of its ink, the cursor may be off its painting: u undoes it"),
        "{}",
        r.status
    );
    assert_eq!(
        r.session.decisions.len(),
        1,
        "the split is made all the same"
    );
    // A split well inside the painting says neither.
    let mut r = inked();
    keys(&mut r, "nng75<ret>S");
    assert!(
        !r.status.contains("% of its ink") && !r.status.contains("a merge"),
        "{}",
        r.status
    );
}

#[test]
fn without_timing_the_cuts_say_what_they_need() {
    let mut r = review();
    keys(&mut r, "nnS");
    assert!(
        r.status.contains("has no timing/arrival.png"),
        "{}",
        r.status
    );
    keys(&mut r, "b");
    assert_eq!(r.mode, Mode::Normal);
    assert!(r.session.decisions.is_empty());
}

/// `n` presses of `key`.
fn times(key: &str, n: usize) -> String {
    key.repeat(n)
}

#[test]
fn a_box_over_ink_in_no_element_becomes_a_new_element() {
    let mut r = inked();
    keys(&mut r, "nb");
    let Mode::Region(e) = &r.mode else {
        panic!("{:?}", r.mode)
    };
    assert_eq!(
        (e.cursor.x, e.cursor.y),
        (490.0, 1000.0),
        "on the selected element"
    );
    // A step is 1/80 of the scan's long side, 17.5 px: over to the free square at (125, 125).
    keys(&mut r, &(times("<left>", 21) + &times("<up>", 50)));
    assert!(r.status.contains("in no element"), "{}", r.status);
    assert!(!r.status.contains("from"), "{}", r.status);
    keys(&mut r, "n");
    assert_eq!(r.mode, Mode::Normal);
    let Some(Decision::GiveInk {
        to: 6,
        region,
        copy: false,
        ..
    }) = r.session.decisions.last()
    else {
        panic!("{:?}", r.session.decisions)
    };
    assert_eq!(region.len(), 4, "a box is four points");
    let e = element(&r, 6);
    assert_eq!(
        (e.bbox_px.x, e.bbox_px.y, e.bbox_px.width, e.bbox_px.height),
        (100, 100, 50, 50)
    );
    assert_eq!((e.first_frame, e.last_frame), (250, 250));
    assert_eq!(
        e.keyframe, 299,
        "no candidate after its ink: the last frame"
    );
    assert_eq!(ids(&r), [0, 1, 2, 3, 6]);
    assert_eq!(r.selected, 4, "the new element is selected");
    keys(&mut r, "u");
    assert_eq!(ids(&r), [0, 1, 2, 3]);
}

#[test]
fn giving_ink_to_the_selected_element_takes_it_from_the_one_that_had_it() {
    let mut r = inked();
    keys(&mut r, "nb");
    let k = r.ink.clone().unwrap();
    let area = |r: &Review, id| k.area(&element(r, id).cells_in(&k));
    let before = (area(&r, 0), area(&r, 1));
    // Onto the right part of element 1 (x 362–537, y 440–615).
    keys(&mut r, &(times("<left>", 2) + &times("<up>", 27)));
    assert!(r.status.contains("from 1"), "{}", r.status);
    keys(&mut r, "<ret>");
    assert!(matches!(
        r.session.decisions.last(),
        Some(Decision::GiveInk { to: 0, .. })
    ));
    let (e0, e1) = (element(&r, 0), element(&r, 1));
    assert!(
        e0.area > before.0 && e1.area < before.1,
        "{} {}",
        e0.area,
        e1.area
    );
    let mid = k.cell_at(Point { x: 450.0, y: 525.0 }).unwrap();
    let holds = |e: &sumie::review::derive::Element| e.cells.as_ref().unwrap().contains(&mid);
    assert!(holds(e0) && !holds(e1), "the box's ink moved from 1 to 0");
    assert!(e0.edited() && e1.edited());
    keys(&mut r, "<down>s");
    assert!(r.status.contains("undo that"), "{}", r.status);
    keys(&mut r, "u");
    assert_eq!((area(&r, 0), area(&r, 1)), before);
    assert!(!element(&r, 0).edited(), "undone, it is its crop again");
}

#[test]
fn a_lasso_made_with_keys_gives_what_it_encloses() {
    let mut r = inked();
    keys(&mut r, "nb<tab>");
    // From (490, 1000) up to the free square's corners, a point at each.
    let to_start = times("<left>", 22) + &times("<up>", 52);
    keys(&mut r, &(to_start + "<space>"));
    keys(&mut r, &(times("<right>", 5) + "<space>"));
    keys(&mut r, &(times("<down>", 5) + "<space>"));
    let Mode::Region(e) = &r.mode else { panic!() };
    assert!(e.lasso && e.points.len() == 3, "{e:?}");
    assert!(r.status.contains("lasso of 3 points"), "{}", r.status);
    keys(&mut r, &(times("<left>", 5) + "<space><backspace><space>"));
    keys(&mut r, "n");
    let e = element(&r, 6);
    assert_eq!((e.first_frame, e.bbox_px.x), (250, 100), "{e:?}");
}

/// The screen cell whose middle maps nearest to scan point `p` (the large picture).
fn cell_at(r: &Review, p: Point) -> (u16, u16) {
    let mut best = (0, 0, f64::MAX);
    for row in 0..r.size.1 {
        for col in 0..r.size.0 {
            if let sumie::review::view::Hit::Picture(q) = sumie::review::view::hit(r, col, row) {
                let d = (q.x - p.x).hypot(q.y - p.y);
                if d < best.2 {
                    best = (col, row, d);
                }
            }
        }
    }
    assert!(best.2 < 40.0, "no cell near {p:?}");
    (best.0, best.1)
}

fn mouse(r: &mut Review, kind: MouseKind, (col, row): (u16, u16)) -> Vec<Effect> {
    update(r, Action::Pointer(Mouse { kind, col, row }))
}

#[test]
fn dragging_the_mouse_across_the_scan_lassos_its_ink() {
    let mut r = inked();
    r.display.images = true;
    pictures(&mut r);
    keys(&mut r, "vv");
    assert_eq!(r.view, BigView::Scan);
    let corners = [(70.0, 70.0), (180.0, 70.0), (180.0, 180.0), (70.0, 180.0)];
    let cells: Vec<(u16, u16)> = corners
        .iter()
        .map(|&(x, y)| cell_at(&r, Point { x, y }))
        .collect();
    mouse(&mut r, MouseKind::Down, cells[0]);
    for &c in &cells[1..] {
        mouse(&mut r, MouseKind::Drag, c);
    }
    assert!(
        matches!(&r.mode, Mode::Region(e) if e.dragging && e.points.len() == 4),
        "{:?}",
        r.mode
    );
    mouse(&mut r, MouseKind::Up, cells[3]);
    assert!(r.status.contains("in no element"), "{}", r.status);
    let s = screen(&r, 120, 36);
    assert!(s.contains("REGION") && s.contains("n to a new one"), "{s}");
    keys(&mut r, "n");
    assert_eq!(element(&r, 6).first_frame, 250);
    // A click on a list row selects it; one on the timeline goes to that frame.
    let row = (0..36)
        .find(|&y| {
            screen(&r, 120, 36)
                .lines()
                .nth(usize::from(y))
                .is_some_and(|l| l.contains("   3 "))
        })
        .unwrap();
    let col = 100;
    mouse(&mut r, MouseKind::Down, (col, row));
    assert_eq!(r.element().map(sumie::review::derive::Element::id), Some(3));
}

/// A session folder with timing/arrival.png and a scan on disk, for what the runtime does: the
/// elements' boxes and the free square are solid ink on smooth paper.
fn timing_folder(dir: &Path) -> SessionFile {
    folder_with_scan(dir, |_, _, ink| {
        if ink {
            image::Rgba([30, 30, 30, 255])
        } else {
            image::Rgba([250, 250, 248, 255])
        }
    })
}

/// As [`timing_folder`], with the scan painted by `paint(x, y, in an element's box or the free
/// square)`.
fn folder_with_scan(dir: &Path, paint: impl Fn(u32, u32, bool) -> image::Rgba<u8>) -> SessionFile {
    crate::review::session_folder(dir);
    let mut s = sumie::runtime::session::read(dir).unwrap();
    let scan = image::RgbaImage::from_fn(s.inputs.scan_width, s.inputs.scan_height, |x, y| {
        let inside = s.proposal.elements.iter().any(|e| {
            let b = e.bbox_px;
            (b.x..b.x + b.width).contains(&x) && (b.y..b.y + b.height).contains(&y)
        });
        let (fx, fy, side) = FREE;
        let free = (fx..fx + side).contains(&x) && (fy..fy + side).contains(&y);
        paint(x, y, inside || free)
    });
    let path = dir.join("scan.png");
    scan.save(&path).unwrap();
    s.inputs.scan = path.display().to_string();
    arrival(&s).write(&dir.join("timing/arrival.png")).unwrap();
    sumie::runtime::session::save(dir, &s).unwrap();
    s
}

fn elements_json(dir: &Path) -> sumie::scene::ElementsFile {
    serde_json::from_slice(&std::fs::read(dir.join("elements.json")).unwrap()).unwrap()
}

#[test]
fn cut_elements_are_exported_from_the_scan_under_the_reviews_ids() {
    let dir = tempfile::tempdir().unwrap();
    timing_folder(dir.path());
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, mut assets) = sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    sumie::runtime::tui::poll_background(&mut r, &mut assets, true);
    assert!(r.ink.is_some(), "timing/arrival.png is read: {}", r.status);
    let fx = keys(&mut r, "nng75<ret>S");
    crate::review::carry_out(&mut r, &mut assets, fx);
    let n = sumie::runtime::decided::write(dir.path(), &r.session, &r.derived, r.ink.as_deref())
        .unwrap();
    assert_eq!(n, 5);
    let el = elements_json(dir.path());
    let got: Vec<(u32, u32)> = el.elements.iter().map(|e| (e.id, e.order)).collect();
    assert_eq!(
        got,
        [(0, 0), (1, 1), (6, 2), (2, 3), (3, 4)],
        "the review's ids, in order"
    );
    let later = &el.elements[2];
    assert_eq!(later.image, "elements/element_006.png");
    assert_eq!((later.bbox_px.x, later.bbox_px.width), (350, 150));
    assert_eq!(later.frames, Some([75, 89]));
    let img = image::open(dir.path().join(&later.image))
        .unwrap()
        .to_rgba8();
    assert_eq!((img.width(), img.height()), (150, 250));
    assert!(
        img.pixels().all(|p| p[3] == 255 && p[0] == 30),
        "the scan's ink, opaque"
    );
    let earlier = &el.elements[1];
    assert_eq!((earlier.bbox_px.x, earlier.bbox_px.width), (200, 150));
    // Reopened, the cut is still there: decisions and ink come back the same.
    let (mut again, mut assets) =
        sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    sumie::runtime::tui::poll_background(&mut again, &mut assets, true);
    assert_eq!(again.derived, r.derived);
}

/// Rice paper's grain: a level about `mean` with a spread of about 7 grey levels, drawn by a
/// fixed hash of the pixel (so the scan is the same every run).
fn grain(x: u32, y: u32, mean: f64) -> u8 {
    let mut h = (u64::from(x) * 0x9E37_79B9_7F4A_7C15) ^ (u64::from(y) * 0xC2B2_AE3D_27D4_EB4F);
    let mut sum = 0.0;
    for _ in 0..4 {
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 32;
        sum += (h & 0xFFFF) as f64 / 65536.0;
    }
    // Four uniforms: mean 2, spread 1/√3; scaled to a spread of 7.
    (mean + (sum - 2.0) * 7.0 * 3f64.sqrt())
        .round()
        .clamp(0.0, 255.0) as u8
}

#[test]
fn cut_elements_on_grainy_paper_take_the_strokes_and_leave_the_grain() {
    // Inside each element's box, strokes 15 px wide with grainy paper between them: a cut
    // must take the strokes whole and none of the paper between them.
    let stroke = |x: u32| (x / 15).is_multiple_of(2);
    let dir = tempfile::tempdir().unwrap();
    folder_with_scan(dir.path(), |x, y, ink| {
        let g = if ink && stroke(x) {
            40
        } else {
            grain(x, y, 222.0)
        };
        image::Rgba([g, g, g.saturating_sub(3), 255])
    });
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, mut assets) = sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    sumie::runtime::tui::poll_background(&mut r, &mut assets, true);
    let fx = keys(&mut r, "nng75<ret>S");
    crate::review::carry_out(&mut r, &mut assets, fx);
    sumie::runtime::decided::write(dir.path(), &r.session, &r.derived, r.ink.as_deref()).unwrap();
    let el = elements_json(dir.path());
    for id in [1, 6] {
        let e = el.elements.iter().find(|e| e.id == id).unwrap();
        let img = image::open(dir.path().join(&e.image)).unwrap().to_rgba8();
        let (mut grain_cut, mut strokes, mut strokes_cut, mut first) = (0, 0u32, 0u32, None);
        for (x, y, p) in img.enumerate_pixels() {
            let sx = e.bbox_px.x + x;
            let on = p[3] > 0;
            // The scan's blur makes a stroke's edge pixel doubtful, and the video says it is
            // ink: two pixels from a stroke are its edge, not bare paper.
            let edge = (sx.saturating_sub(2)..=sx + 2).any(stroke);
            if stroke(sx) {
                strokes += 1;
                strokes_cut += u32::from(on);
            } else if !edge && on {
                grain_cut += 1;
                first.get_or_insert((sx, e.bbox_px.y + y, *p));
            }
        }
        let share = f64::from(strokes_cut) / f64::from(strokes.max(1));
        assert!(
            grain_cut == 0,
            "element {id}: {grain_cut} grain pixels cut, first {first:?}"
        );
        assert!(share > 0.99, "element {id}: {share:.3} of its strokes");
    }
}

#[test]
fn ids_after_a_pipeline_split_are_the_ones_the_review_showed() {
    let dir = tempfile::tempdir().unwrap();
    timing_folder(dir.path());
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, mut assets) = sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    sumie::runtime::tui::poll_background(&mut r, &mut assets, true);
    keys(&mut r, "nnns");
    assert_eq!(ids(&r), [0, 1, 4, 5, 3]);
    sumie::runtime::decided::write(dir.path(), &r.session, &r.derived, r.ink.as_deref()).unwrap();
    let el = elements_json(dir.path());
    let got: Vec<u32> = el.elements.iter().map(|e| e.id).collect();
    assert_eq!(got, ids(&r), "elements.json keeps the review's ids");
    let orders: Vec<u32> = el.elements.iter().map(|e| e.order).collect();
    assert_eq!(
        orders,
        [0, 1, 2, 3, 4],
        "order is the painting order from 0"
    );
}

#[test]
fn export_writes_the_corrected_registration_json() {
    let dir = tempfile::tempdir().unwrap();
    timing_folder(dir.path());
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, _) = sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    keys(&mut r, "e<right><right><ret>");
    let Some(Decision::SetRegistration { frame_to_scan, .. }) = r.session.decisions.last() else {
        panic!("{:?} {}", r.session.decisions, r.status)
    };
    let h = *frame_to_scan;
    sumie::runtime::decided::write(dir.path(), &r.session, &r.derived, r.ink.as_deref()).unwrap();
    let reg: sumie::scene::RegistrationFile =
        serde_json::from_slice(&std::fs::read(dir.path().join("registration.json")).unwrap())
            .unwrap();
    for (a, b) in reg.segments[0]
        .frame_to_scan
        .iter()
        .flatten()
        .zip(h.iter().flatten())
    {
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
    }
}

#[test]
fn the_magnifier_shows_the_corner_and_keeping_a_worse_registration_asks_first() {
    let mut r = review();
    r.display.images = true;
    pictures(&mut r);
    update(&mut r, Action::Resized(80, 24));
    keys(&mut r, "e");
    let s = screen(&r, 80, 24);
    assert!(s.contains("magnifier ×4"), "{s}");
    assert!(s.contains("agreement"), "{s}");
    assert!(
        r.status.contains("agreement 100.0 % → 100.0 %"),
        "{}",
        r.status
    );
    for hint in ["ret keeps", "esc cancels", "tab next corner"] {
        assert!(s.contains(hint), "{hint}:\n{s}");
    }
    keys(&mut r, "+");
    assert!(screen(&r, 80, 24).contains("magnifier ×6"));
    // Wide enough, the magnifier says which outline is which.
    update(&mut r, Action::Resized(200, 60));
    let wide = screen(&r, 200, 60);
    assert!(wide.contains("yellow as found, cyan as nudged"), "{wide}");
    update(&mut r, Action::Resized(80, 24));
    // Every corner 30 px right: the scan's stroke leaves the frame's.
    for _ in 0..4 {
        keys(&mut r, &(times("<right>", 30) + "<tab>"));
    }
    let Mode::Registration(e) = &r.mode else {
        panic!()
    };
    let worse = sumie::review::measure::agreement(
        &r,
        &sumie::review::derive::from_corners(&r.session, &e.corners).unwrap(),
    )
    .unwrap();
    assert!(worse < 0.5, "{worse}");
    keys(&mut r, "<ret>");
    assert!(matches!(r.mode, Mode::Registration(_)), "it asks first");
    assert!(
        r.status.contains("LOWERS agreement from 100.0 %"),
        "{}",
        r.status
    );
    assert!(r.session.decisions.is_empty());
    keys(&mut r, "<ret>");
    assert_eq!(r.mode, Mode::Normal, "asked again, it keeps it");
    assert!(matches!(
        r.session.decisions.last(),
        Some(Decision::SetRegistration { .. })
    ));
}

/// The colours of the large frame pane's half-block cells.
fn frame_colours(r: &Review, w: u16, h: u16) -> Vec<Color> {
    let mut t = ratatui::Terminal::new(ratatui::backend::TestBackend::new(w, h)).unwrap();
    t.draw(|f| f.render_widget(r, f.area())).unwrap();
    let buf = t.backend().buffer();
    let a = sumie::review::view::areas(r, ratatui::layout::Rect::new(0, 0, w, h));
    let mut out = Vec::new();
    for y in a.big.y + 1..a.big.bottom() - 1 {
        for x in a.big.x + 1..a.big.right() - 1 {
            let c = &buf[(x, y)];
            if c.symbol() == "▀" {
                out.push(c.fg);
                out.push(c.bg);
            }
        }
    }
    out
}

#[test]
fn in_256_and_16_colours_paper_stays_grey_and_strokes_stay_dark() {
    let mut r = review();
    r.display.images = true;
    pictures(&mut r);
    r.overlays.quad = false;
    r.overlays.anchor = false;
    r.overlays.outline = false;
    let shown = |c: Color| sumie::review::view::picture::shown(c).unwrap();
    for (colours, size) in [
        (Colours::Ansi256, (80, 24)),
        (Colours::Ansi16, (80, 24)),
        (Colours::Ansi256, (200, 60)),
        (Colours::Ansi16, (200, 60)),
    ] {
        r.display.colours = colours;
        let cells = frame_colours(&r, size.0, size.1);
        let rgb: Vec<[u8; 3]> = cells.iter().map(|c| shown(*c)).collect();
        let grey = |c: &[u8; 3]| c[0] == c[1] && c[1] == c[2];
        let bright: Vec<&[u8; 3]> = rgb
            .iter()
            .filter(|c| sumie::review::measure::luma(**c) > 200.0)
            .collect();
        assert!(bright.len() > 50, "{colours:?}: paper is there");
        assert!(
            bright.iter().all(|c| grey(c)),
            "{colours:?} at {size:?}: paper is grey, never pink or yellow"
        );
        let dark = rgb
            .iter()
            .filter(|c| sumie::review::measure::luma(**c) < 60.0)
            .count();
        assert!(
            dark > 4,
            "{colours:?} at {size:?}: the stroke shows ({dark} dark pixels)"
        );
        let table = rgb.iter().filter(|c| c[0] > c[2] + 30).count();
        assert!(table > 50, "{colours:?}: the brown table keeps its colour");
    }
}

#[test]
fn every_screen_fits_80x24_with_its_words_whole() {
    let mut r = inked();
    for images in [true, false] {
        r.display.images = images;
        if images {
            pictures(&mut r);
        }
        update(&mut r, Action::Resized(80, 24));
        for (keys_, mode, must) in [
            ("", "REVIEW", vec!["to review", "proposed", "plant"]),
            ("e", "REGISTRATION", vec!["ret keeps", "esc cancels"]),
            ("A", "ANCHOR", vec!["ret keeps", "esc cancels"]),
            ("b", "REGION", vec!["gives to element 0", "esc cancels"]),
            ("g1", "GO TO", vec!["ret goes there", "esc stays"]),
        ] {
            keys(&mut r, keys_);
            let s = screen(&r, 80, 24);
            assert!(s.contains(mode), "{mode}:\n{s}");
            for m in must {
                assert!(s.contains(m), "{mode} (images {images}): no {m:?}\n{s}");
            }
            assert!(s.lines().count() <= 24 && s.lines().all(|l| l.chars().count() <= 80));
            keys(&mut r, "<esc>");
        }
    }
    // With no pictures, the list and the timeline have their space: a span per element.
    r.display.images = false;
    let s = screen(&r, 80, 24);
    assert!(s.matches('◆').count() >= 4, "{s}");
    assert!(s.contains("frames") || s.contains("selected"), "{s}");
}

#[test]
fn quitting_with_work_not_exported_asks_to_export_quit_or_stay() {
    let mut r = review();
    assert_eq!(
        keys(&mut r, "q"),
        [Effect::Save, Effect::Quit],
        "nothing decided: no question"
    );
    let mut r = review();
    keys(&mut r, "na");
    assert!(keys(&mut r, "q").is_empty());
    assert_eq!(r.mode, Mode::QuitPrompt);
    assert!(
        r.status.contains("1 decision since the last export"),
        "{}",
        r.status
    );
    let s = screen(&r, 80, 24);
    assert!(
        r.status
            .contains("elements.json and scene/ do not have it yet"),
        "what is at stake: {}",
        r.status
    );
    for hint in ["E exports and quits", "q quits anyway", "esc stays"] {
        assert!(s.contains(hint), "{hint}:\n{s}");
    }
    keys(&mut r, "<esc>");
    assert_eq!((r.mode.clone(), r.quit), (Mode::Normal, false));
    keys(&mut r, "q");
    assert_eq!(
        keys(&mut r, "E"),
        [Effect::Save, Effect::Export],
        "export, then quit"
    );
    let fx = update(
        &mut r,
        Action::Exported {
            report: "3 elements".into(),
            millis: 1200,
        },
    );
    assert_eq!(fx, [Effect::Save, Effect::Quit]);
    assert!(r.quit);
    assert_eq!(r.session.exported, Some(1));
    // Once exported, quitting asks nothing.
    let mut r = review();
    keys(&mut r, "na");
    update(
        &mut r,
        Action::Exported {
            report: "x".into(),
            millis: 1,
        },
    );
    assert_eq!(keys(&mut r, "q"), [Effect::Save, Effect::Quit]);
}

#[test]
fn deciding_the_last_element_says_everything_is_decided() {
    let mut r = review();
    keys(&mut r, "naaa");
    assert!(!r.status.contains("all 4 elements decided"), "{}", r.status);
    keys(&mut r, "x");
    assert!(
        r.status.contains("all 4 elements decided: E exports"),
        "{}",
        r.status
    );
}

#[test]
fn an_auto_session_says_it_was_accepted_and_exported_and_quits_without_asking() {
    let mut s = session();
    s.decisions = vec![Decision::AcceptAll];
    s.exported = Some(1);
    let mut r = Review::new(s, "orchid.sumie", Keymap::default_map(), display());
    assert!(
        r.status.starts_with(
            "4 elements accepted as proposed by --auto and exported; no decisions of yours yet"
        ),
        "{}",
        r.status
    );
    assert_eq!(r.curator_decisions(), 0, "as the session list counts them");
    assert_eq!(keys(&mut r, "q"), [Effect::Save, Effect::Quit]);
    assert_eq!(
        sumie::runtime::catalog::exported(&[Decision::AcceptAll], None, true),
        Some(1),
        "the rule the list and the review share: --auto exported it"
    );
    assert_eq!(
        sumie::runtime::catalog::exported(&[Decision::AcceptAll], None, false),
        None
    );
}

#[test]
fn what_the_runtime_answers_is_worded_by_update_with_the_keymaps_keys() {
    let mut r = review();
    keys(&mut r, "na");
    let fx = update(
        &mut r,
        Action::SaveFailed {
            file: "/s/orchid.sumie/session.json".into(),
            why: "No space left on device (os error 28)".into(),
        },
    );
    assert!(fx.is_empty());
    assert!(r.unsaved);
    assert!(
        r.status
            .contains("NOT SAVED: cannot write /s/orchid.sumie/session.json: No space left")
            && r.status.contains("kept here"),
        "{}",
        r.status
    );
    assert!(screen(&r, 80, 24).contains("NOT SAVED"));
    assert_eq!(
        r.session.decisions.len(),
        1,
        "the decision is kept in memory"
    );
    assert_eq!(
        update(&mut r, Action::RetrySave),
        [Effect::Save],
        "and tried again"
    );
    assert!(keys(&mut r, "q").is_empty(), "quitting unsaved asks");
    assert!(r.status.contains("NOT SAVED"), "{}", r.status);
    keys(&mut r, "<esc>");
    update(&mut r, Action::Saved);
    assert!(
        !r.unsaved && r.status.contains("nothing is lost"),
        "{}",
        r.status
    );
    assert!(update(&mut r, Action::RetrySave).is_empty());
    // A remapped reload key is the one the message names.
    let mut map = Keymap::default_map();
    map.merge("[normal]\nL = \"none\"\nF5 = \"reload\"\n", "mine.toml")
        .unwrap();
    let mut r = Review::new(session(), "o", map, display());
    update(&mut r, Action::SaveRefused);
    assert!(
        r.conflict && r.status.contains("F5 reloads it"),
        "{}",
        r.status
    );
    let mut r = review();
    update(
        &mut r,
        Action::ExportFailed("cannot write /x/elements.json: disk full".into()),
    );
    assert!(
        r.status
            .contains("export failed: cannot write /x/elements.json"),
        "{}",
        r.status
    );
    assert_eq!(
        update(
            &mut r,
            Action::Exported {
                report: "4 elements".into(),
                millis: 2500
            }
        ),
        [Effect::Save]
    );
    assert!(
        r.status.starts_with("exported 4 elements in 2.5 s"),
        "{}",
        r.status
    );
}

#[test]
fn a_save_the_disk_refuses_keeps_the_decision_and_a_retry_saves_it() {
    let dir = tempfile::tempdir().unwrap();
    crate::review::session_folder(dir.path());
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, mut assets) = sumie::runtime::tui::load(dir.path(), &opts, Colours::True).unwrap();
    // The disk is full: the save's first byte fails.
    let full = sumie::publish::fault::fail_after(0);
    keys(&mut r, "nx");
    let fx = sumie::runtime::tui::save_and_answer(&mut r, &mut assets);
    assert!(fx.is_empty());
    assert!(r.unsaved, "{}", r.status);
    let file = dir.path().join("session.json").display().to_string();
    assert!(
        r.status.contains(&format!("cannot write {file}")),
        "{}",
        r.status
    );
    let on_disk = sumie::runtime::session::read(dir.path()).unwrap();
    assert!(
        on_disk.decisions.is_empty(),
        "the file on disk is the old one, whole"
    );
    drop(full);
    let retry = update(&mut r, Action::RetrySave);
    crate::review::carry_out(&mut r, &mut assets, retry);
    assert!(!r.unsaved, "{}", r.status);
    let on_disk = sumie::runtime::session::read(dir.path()).unwrap();
    assert_eq!(on_disk.decisions, [Decision::Reject { element: 0 }]);
}

#[test]
fn the_role_cycles_through_plant_text_and_seal_and_is_undoable() {
    let mut r = review();
    keys(&mut r, "nr");
    assert_eq!(
        r.session.decisions,
        [Decision::SetRole {
            element: 0,
            role: Role::Text
        }]
    );
    assert!(r.status.contains("not part of the plant"), "{}", r.status);
    assert!(screen(&r, 120, 36).contains("text"));
    keys(&mut r, "r");
    assert_eq!(r.derived.elements[0].role, Role::Seal);
    keys(&mut r, "r");
    assert_eq!(r.derived.elements[0].role, Role::Plant);
    keys(&mut r, "uu");
    assert_eq!(r.derived.elements[0].role, Role::Text);
}

#[test]
fn a_speck_is_shown_visited_and_promoted_into_an_element() {
    let mut s = session();
    let (x, y, side) = FREE;
    s.proposal.specks = vec![Speck {
        frame: 250,
        centre: Point {
            x: f64::from(x + side / 2),
            y: f64::from(y + side / 2),
        },
        bbox_px: sumie::scene::BoxPx {
            x,
            y,
            width: side,
            height: side,
        },
    }];
    let mut r = inked_with(s);
    let s = screen(&r, 120, 36);
    assert!(s.contains('•'), "the speck on the timeline:\n{s}");
    keys(&mut r, ".");
    assert_eq!((r.frame, r.speck), (250, Some(0)));
    assert!(
        r.status.contains("speck 1/1 landed at frame 250"),
        "{}",
        r.status
    );
    keys(&mut r, "p");
    assert_eq!(
        r.session.decisions,
        [Decision::PromoteSpeck { speck: 0, into: 6 }]
    );
    let e = element(&r, 6);
    assert_eq!(
        (e.first_frame, e.bbox_px.x, e.bbox_px.width),
        (250, 100, 50)
    );
    keys(&mut r, "u");
    assert_eq!(ids(&r), [0, 1, 2, 3]);
}

#[test]
fn the_pipelines_warnings_show_as_a_banner_and_in_full() {
    let mut s = session();
    s.proposal.warnings = vec![
        "the scan matches the video only marginally (71 % of its ink confirmed)".into(),
        "the sheet drifted: 12 registration pieces".into(),
    ];
    let mut r = Review::new(s, "o", Keymap::default_map(), display());
    assert!(r.status.contains("2 warnings (w)"), "{}", r.status);
    let s = screen(&r, 80, 24);
    assert!(
        s.contains("⚠ the scan matches") && s.contains("(w: all 2)"),
        "{s}"
    );
    keys(&mut r, "w");
    let s = screen(&r, 80, 24);
    assert!(s.contains("12 registration pieces"), "{s}");
    keys(&mut r, "<esc>");
    assert!(!r.warnings);
}

#[test]
fn many_short_registration_pieces_alternate_on_the_timeline() {
    let mut s = session();
    let h = s.proposal.registration[0].frame_to_scan;
    s.proposal.registration = (0..12)
        .map(|k| RegistrationSegment {
            first_frame: k * 25,
            last_frame: k * 25 + 24,
            frame_to_scan: h,
        })
        .collect();
    let r = Review::new(s, "o", Keymap::default_map(), display());
    let s = screen(&r, 120, 36);
    let row = s.lines().find(|l| l.contains('━')).expect("heavy pieces");
    // Candidate marks sit on the rule; between them, light and heavy pieces alternate.
    let rule: Vec<char> = row.chars().filter(|c| "━─".contains(*c)).collect();
    let switches = rule.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(
        switches >= 10,
        "12 pieces, each edge visible: {switches}\n{row}"
    );
    assert!(s.contains("segment 1/12") || s.contains("seg 1/12"), "{s}");
}

#[test]
fn copying_ink_to_a_new_element_leaves_it_with_its_owner_too() {
    let mut r = inked();
    keys(&mut r, "nb");
    keys(&mut r, &(times("<left>", 2) + &times("<up>", 27)));
    keys(&mut r, "c");
    let Some(Decision::GiveInk {
        to: 6, copy: true, ..
    }) = r.session.decisions.last()
    else {
        panic!("{:?}", r.session.decisions)
    };
    let k = r.ink.clone().unwrap();
    let mid = k.cell_at(Point { x: 450.0, y: 525.0 }).unwrap();
    assert!(
        element(&r, 6).cells_in(&k).contains(&mid),
        "the new element has it"
    );
    assert_eq!(
        (element(&r, 6).first_frame, r.frame),
        (40, 40),
        "all its ink was element 1's: dated at the cursor"
    );
    assert!(
        element(&r, 1).cells_in(&k).contains(&mid),
        "and element 1 keeps it"
    );
    assert!(!element(&r, 1).edited(), "element 1 is untouched");
    assert!(r.status.starts_with("copied the ink"), "{}", r.status);
}

#[test]
fn a_read_only_review_refuses_every_action_that_would_change_the_session() {
    // Every bindable action, then a nudge and a confirm (which would keep a mode's change):
    // none may leave a decision or ask for a save or an export.
    for a in Action::BINDABLE {
        let mut r = inked();
        r.display.images = true;
        pictures(&mut r);
        r.read_only = Some("another review holds it".into());
        let mut fx = Vec::new();
        for step in [
            a.clone(),
            Action::NudgeLeft,
            Action::Confirm,
            Action::GiveToNew,
        ] {
            fx.extend(update(&mut r, step));
        }
        assert!(
            r.session.decisions.is_empty(),
            "{a:?}: {:?}",
            r.session.decisions
        );
        assert!(
            !fx.iter()
                .any(|e| matches!(e, Effect::Save | Effect::Export)),
            "{a:?}: {fx:?}"
        );
    }
    // A review that becomes read-only while a region is drawn may leave it but not keep it.
    let mut r = inked();
    keys(&mut r, "b");
    assert!(matches!(r.mode, Mode::Region(_)));
    r.read_only = Some("this session's lock is gone".into());
    keys(&mut r, "<ret>n");
    assert!(r.session.decisions.is_empty());
    assert!(
        r.status
            .starts_with("read-only: this session's lock is gone"),
        "{}",
        r.status
    );
    keys(&mut r, "<esc>");
    assert_eq!(r.mode, Mode::Normal);
    // Quitting, or a signal, leaves without trying to save.
    assert_eq!(update(&mut r, Action::Stop), [Effect::Quit]);
    // A click on the picture would start a lasso.
    let mut r = inked();
    r.display.images = true;
    pictures(&mut r);
    keys(&mut r, "vv");
    r.read_only = Some("another review holds it".into());
    let at = cell_at(&r, Point { x: 120.0, y: 120.0 });
    mouse(&mut r, MouseKind::Down, at);
    assert_eq!(r.mode, Mode::Normal, "{}", r.status);
}

/// The bump capture (seed 1) through `--auto` with a pipeline that takes a shorter trip to the
/// ink dish than the default (0.9 s): two pairs of consecutive leaves come out as one stroke
/// each, with no strokes to split them by — what the pipeline missed, for the review to make.
fn bump_with_joined_leaves(out: &Path) -> sumie::synth::truth::Truth {
    let capture = crate::common::capture("bump", 1);
    let mut params = sumie::pipeline::Params::default();
    params.arrival.stroke_gap_s = 0.9;
    // The session as it was measured, every frame looked at: two elements of two leaves each.
    // At 15 frames a second the 0.9 s gap is 14 frames looked at (0.93 s), and leaves 1–3
    // come out as one element.
    params.video.analysis_fps = 0.0;
    sumie::runtime::auto::process(
        &capture.join("capture.mp4"),
        &capture.join("scan.png"),
        out,
        &params,
        &mut |_, _, _| {},
    )
    .expect("the bump capture makes a session");
    crate::common::read_truth(&capture)
}

/// Session elements that hold the painting of two or more truth leaves (the middle of each
/// leaf's painting within the element's frames): `(session id, each later leaf's first frame)`.
fn joined(dir: &Path, truth: &sumie::synth::truth::Truth) -> Vec<(u32, u64)> {
    let el = elements_json(dir);
    let mut cuts = Vec::new();
    for e in &el.elements {
        let Some([first, last]) = e.frames else {
            continue;
        };
        let inside: Vec<u64> = truth
            .elements
            .iter()
            .filter(|t| (first..=last).contains(&t.painted.first.midpoint(t.painted.last)))
            .map(|t| t.painted.first)
            .collect();
        cuts.extend(inside.iter().skip(1).map(|f| (e.id, *f)));
    }
    cuts
}

#[test]
fn two_leaves_painted_as_one_are_split_at_the_frame_the_second_began_and_the_score_rises() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bump.sumie");
    let truth = bump_with_joined_leaves(&dir);
    let capture = crate::common::capture("bump", 1);
    let before = sumie::score::score(&dir, &capture);
    let cuts = joined(&dir, &truth);
    eprintln!(
        "bump seed 1, leaves joined: recall {:.3}, precision {:.3}, mean IoU {:.3}; joined {cuts:?}",
        before.recall, before.precision, before.mean_iou
    );
    assert!(
        !cuts.is_empty(),
        "the pipeline joined no leaves: the test shows nothing"
    );
    assert!(before.recall < 0.9, "{}", before.recall);
    // The curator selects each joined element, goes to the frame the second leaf began, and
    // presses S; then exports. An element holding three leaves is split at the last leaf's
    // frame first: the part before it keeps the element's id for the next split.
    let mut cuts = cuts;
    cuts.sort_by_key(|&(id, frame)| (id, std::cmp::Reverse(frame)));
    let opts = sumie::runtime::tui::Options::default();
    let (mut r, mut assets) = sumie::runtime::tui::load(&dir, &opts, Colours::True).unwrap();
    sumie::runtime::tui::poll_background(&mut r, &mut assets, true);
    assert!(r.ink.is_some(), "{}", r.status);
    for (id, frame) in &cuts {
        keys(&mut r, &times("<up>", 20));
        for _ in 0..20 {
            if r.element().map(sumie::review::derive::Element::id) == Some(*id) {
                break;
            }
            keys(&mut r, "<down>");
        }
        let fx = keys(&mut r, &format!("g{frame}<ret>S"));
        crate::review::carry_out(&mut r, &mut assets, fx);
        assert!(r.status.contains("split"), "{}", r.status);
    }
    // Export as E does (elements, registration, the scene), then score what it wrote.
    let fx = sumie::runtime::tui::export_and_answer(&mut r, &assets, &mut |_| {});
    crate::review::carry_out(&mut r, &mut assets, fx);
    assert!(r.status.starts_with("exported"), "{}", r.status);
    let after = sumie::score::score(&dir, &capture);
    eprintln!(
        "after {} split(s) at a frame: recall {:.3}, precision {:.3}, mean IoU {:.3}",
        cuts.len(),
        after.recall,
        after.precision,
        after.mean_iou
    );
    assert!(after.problems.is_empty(), "{:?}", after.problems);
    assert!(after.recall >= 0.99, "recall {}", after.recall);
    assert!(after.precision >= 0.99, "precision {}", after.precision);
    // Measured 0.799 (from 0.386). Not the pipeline's 0.89 on this capture: leaf 5 is painted
    // almost wholly over leaf 0, and timing/arrival.png keeps only the first arrival, so the
    // older ink under it stays with the part painted first and the stem loses its crossings.
    assert!(after.mean_iou >= 0.78, "mean IoU {}", after.mean_iou);
    assert!(after.recall > before.recall && after.precision > before.precision);
}
