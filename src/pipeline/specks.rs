//! Ink that is not an element: drops fallen from the loaded brush (splatter). A drop lands
//! while an element is being painted, so the arrival clustering gives it to that element
//! however far away it fell. Here every element's ink is cut into connected pieces, and a piece
//! that is small, round and landed at once is a drop: on bare paper it is a *speck*, kept out
//! of elements.json and listed in session.json (with its frame and place) so the review can
//! show it and a curator can promote it; touching ink, it belongs to the element it touches.
//!
//! Pure: no OpenCV, no files; [`sort_out`] runs once the elements are cut from the scan and
//! their roles proposed (a red seal, round and small too, is left whole).

use std::collections::{BTreeMap, HashMap};

use super::clock::Clock;
use super::project::ScanElement;
use crate::scene::{BoxPx, Point, Role, Speck};
use crate::timing::ArrivalMap;

/// Tunables of the speck rule.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeckParams {
    /// A drop is small: its ink's longer side at most this share of the sheet's width (0–1).
    /// Drops are 2–10 mm, up to 12 mm with their splash; 0.045 is 13.5 mm on a 300 mm sheet,
    /// under the smallest petal or leaf over the presets.
    pub max_extent_share: f64,
    /// …and not dust: its longer side at least this share of the sheet's width (0–1; 0.005 is
    /// 1.5 mm on a 300 mm sheet). Smaller bits (a dry brush's flecks) stay with their element.
    pub min_extent_share: f64,
    /// …and round: its ink covers at least this share (0–1) of the disc its longer side spans.
    /// A blot with a ragged edge covers 0.6–0.8; a signature's stroke (5–15 mm by 2–3 mm) at
    /// most 0.35, a short leaf stroke less.
    pub min_roundness: f64,
    /// …and lands at once: the middle 80 % of its cells' arrival times span at most this many
    /// seconds. Measured on the `splatter` preset: a drop's cells span 0–0.7 s (most within a
    /// frame or two; some dated early by the hand's shadow passing, some rim cells late as they
    /// darken). Ink painted over seconds is not a drop, whatever its shape.
    pub max_seconds: f64,
    /// A drop this close to other ink (share of the sheet's width, 0–1; 0.008 is 2.4 mm on a
    /// 300 mm sheet) touches it and is that ink's element's; farther, it is a speck.
    pub touch_share: f64,
    /// Ink is cut into pieces on a coarse grid of cells this share of the sheet's width (0–1)
    /// a side (0.004 is 1.2 mm on a 300 mm sheet): ink within a cell of other ink is one piece.
    pub cell_share: f64,
}

impl Default for SpeckParams {
    fn default() -> Self {
        Self {
            max_extent_share: 0.045,
            min_extent_share: 0.005,
            min_roundness: 0.5,
            max_seconds: 1.0,
            touch_share: 0.008,
            cell_share: 0.004,
        }
    }
}

/// A scan pixel and its RGBA.
type Pixel = (u32, u32, [u8; 4]);

/// A connected piece of one element's ink.
struct Piece {
    element: usize,
    pixels: Vec<Pixel>,
    cells: Vec<(i64, i64)>,
}

impl Piece {
    /// Inclusive box: x0, y0, x1, y1.
    fn bounds(&self) -> (u32, u32, u32, u32) {
        self.pixels.iter().fold(
            (u32::MAX, u32::MAX, 0, 0),
            |(x0, y0, x1, y1), &(x, y, _)| (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
        )
    }

    /// Whether it looks like a drop on a sheet `sheet_w` px wide, in a video timed by `clock`.
    fn is_drop(
        &self,
        sheet_w: f64,
        clock: &Clock,
        arrival: &ArrivalMap,
        params: &SpeckParams,
    ) -> bool {
        let (x0, y0, x1, y1) = self.bounds();
        let extent = f64::from((x1 - x0 + 1).max(y1 - y0 + 1));
        let roundness = self.pixels.len() as f64 / (std::f64::consts::FRAC_PI_4 * extent * extent);
        let mut frames: Vec<u64> = self
            .pixels
            .iter()
            .filter_map(|&(x, y, _)| arrival.at_scan(x, y))
            .collect();
        frames.sort_unstable();
        // Untimed ink (the paper's method keeps no arrival map): its shape decides.
        let spread = if frames.is_empty() {
            0.0
        } else {
            let at = |q: f64| frames[((frames.len() - 1) as f64 * q).round() as usize];
            clock.span(at(0.1), at(0.9))
        };
        extent <= params.max_extent_share * sheet_w
            && extent >= params.min_extent_share * sheet_w
            && roundness >= params.min_roundness
            && spread <= params.max_seconds * clock.fps
    }

    fn speck(&self, arrival: &ArrivalMap, fallback_frame: u64) -> Speck {
        let n = self.pixels.len().max(1) as f64;
        let (sx, sy) = self.pixels.iter().fold((0.0, 0.0), |(sx, sy), &(x, y, _)| {
            (sx + f64::from(x) + 0.5, sy + f64::from(y) + 0.5)
        });
        let (x0, y0, x1, y1) = self.bounds();
        Speck {
            frame: self
                .pixels
                .iter()
                .filter_map(|&(x, y, _)| arrival.at_scan(x, y))
                .min()
                .unwrap_or(fallback_frame),
            centre: Point {
                x: sx / n,
                y: sy / n,
            },
            bbox_px: BoxPx {
                x: x0,
                y: y0,
                width: x1 - x0 + 1,
                height: y1 - y0 + 1,
            },
        }
    }
}

/// `e`'s ink cut into pieces: pixels within a cell (`cell` px) of each other are one piece.
fn pieces(element: usize, e: &ScanElement, cell: f64) -> Vec<Piece> {
    let (w, h) = (e.bbox.width as usize, e.bbox.height as usize);
    let mut by_cell: BTreeMap<(i64, i64), Vec<Pixel>> = BTreeMap::new();
    for y in 0..h {
        for x in 0..w {
            let k = (y * w + x) * 4;
            if e.rgba[k + 3] == 0 {
                continue;
            }
            let (sx, sy) = (e.bbox.x + x as u32, e.bbox.y + y as u32);
            let c = ((f64::from(sx) / cell) as i64, (f64::from(sy) / cell) as i64);
            let px = [e.rgba[k], e.rgba[k + 1], e.rgba[k + 2], e.rgba[k + 3]];
            by_cell.entry(c).or_default().push((sx, sy, px));
        }
    }
    let mut seen: std::collections::HashSet<(i64, i64)> = std::collections::HashSet::new();
    let mut out = Vec::new();
    for &start in by_cell.keys() {
        if !seen.insert(start) {
            continue;
        }
        let mut stack = vec![start];
        let mut cells = Vec::new();
        while let Some(c) = stack.pop() {
            cells.push(c);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let n = (c.0 + dx, c.1 + dy);
                    if by_cell.contains_key(&n) && seen.insert(n) {
                        stack.push(n);
                    }
                }
            }
        }
        let pixels = cells
            .iter()
            .flat_map(|c| by_cell[c].iter().copied())
            .collect();
        out.push(Piece {
            element,
            pixels,
            cells,
        });
    }
    out
}

/// The least distance, in cells, between two sets of cells.
fn gap(a: &[(i64, i64)], b: &[(i64, i64)]) -> f64 {
    a.iter()
        .flat_map(|p| {
            b.iter()
                .map(move |q| ((p.0 - q.0) as f64).hypot((p.1 - q.1) as f64))
        })
        .fold(f64::INFINITY, f64::min)
}

/// Takes the drops out of `elements` on a sheet with corners `sheet` in the scan, their ink's
/// arrival in `arrival` (frames of a video timed by `clock`): a drop apart from all other ink becomes
/// a speck; one touching ink goes to the element whose ink it touches. An element whose
/// largest piece is a drop is that drop, and goes whole; an element left with no ink is
/// dropped.
#[must_use]
pub fn sort_out(
    mut elements: Vec<ScanElement>,
    sheet: &[Point; 4],
    arrival: &ArrivalMap,
    clock: &Clock,
    params: &SpeckParams,
) -> (Vec<ScanElement>, Vec<Speck>) {
    let xs = sheet.map(|p| p.x);
    let sheet_w = (xs.iter().copied().fold(f64::MIN, f64::max)
        - xs.iter().copied().fold(f64::MAX, f64::min))
    .max(1.0);
    let cell = (sheet_w * params.cell_share).max(1.0);
    let touch = params.touch_share * sheet_w / cell;
    let mut all: Vec<Piece> = Vec::new();
    for (i, e) in elements.iter().enumerate() {
        if e.role != Role::Seal {
            all.extend(pieces(i, e, cell));
        }
    }
    // The largest piece of each element is its body whatever its shape; the rest are drops
    // when they look like one.
    let mut largest: HashMap<usize, usize> = HashMap::new();
    for (k, p) in all.iter().enumerate() {
        let best = largest.entry(p.element).or_insert(k);
        if p.pixels.len() > all[*best].pixels.len() {
            *best = k;
        }
    }
    // An element whose largest piece is a drop is a drop (with whatever flecks came with it).
    let drop: Vec<bool> = all
        .iter()
        .map(|p| p.is_drop(sheet_w, clock, arrival, params))
        .collect();
    let whole: Vec<bool> = (0..elements.len())
        .map(|i| largest.get(&i).is_some_and(|&k| drop[k]))
        .collect();
    let drop: Vec<bool> = all
        .iter()
        .enumerate()
        .map(|(k, p)| {
            if whole[p.element] {
                largest.get(&p.element) == Some(&k)
            } else {
                drop[k] && largest.get(&p.element) != Some(&k)
            }
        })
        .collect();
    // A drop touches the ink of an element: its body, or a piece bigger than any drop. A
    // smaller piece beside a drop is a bit of the drop (its rim or a cell dated with some
    // other element), a fleck that goes where the drop goes.
    let fleck: Vec<bool> = all
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let (x0, y0, x1, y1) = p.bounds();
            let extent = f64::from((x1 - x0 + 1).max(y1 - y0 + 1));
            largest.get(&p.element) != Some(&k) && extent <= params.max_extent_share * sheet_w
        })
        .collect();
    // Seals are not cut into pieces, but a drop touching one is still touching ink.
    let seals: Vec<Piece> = elements
        .iter()
        .enumerate()
        .filter(|(_, e)| e.role == Role::Seal)
        .flat_map(|(i, e)| pieces(i, e, cell))
        .collect();
    // Where each drop goes: the element of the nearest other ink it touches, or nowhere.
    let mut moves: Vec<(usize, Option<usize>)> = Vec::new();
    for (k, p) in all.iter().enumerate().filter(|(k, _)| drop[*k]) {
        let nearest = all
            .iter()
            .enumerate()
            .filter(|(j, q)| *j != k && !drop[*j] && !fleck[*j] && !whole[q.element])
            .map(|(_, q)| (q.element, gap(&p.cells, &q.cells)))
            .chain(seals.iter().map(|q| (q.element, gap(&p.cells, &q.cells))))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match nearest {
            Some((e, d)) if d <= touch => {
                if e != p.element {
                    moves.push((k, Some(e)));
                }
            }
            _ => moves.push((k, None)),
        }
    }
    if moves.is_empty() {
        return (elements, Vec::new());
    }
    // A drop's flecks go with it: those of an element that is all drop, and those beside a
    // speck.
    let specked: Vec<usize> = moves
        .iter()
        .filter(|m| m.1.is_none())
        .map(|m| m.0)
        .collect();
    let flecks: Vec<usize> = (0..all.len())
        .filter(|&k| {
            !drop[k]
                && (whole[all[k].element]
                    || (fleck[k]
                        && specked
                            .iter()
                            .any(|&d| gap(&all[d].cells, &all[k].cells) <= touch)))
        })
        .collect();
    let mut specks = Vec::new();
    let mut gone: HashMap<usize, Vec<(u32, u32)>> = HashMap::new();
    let mut gained: HashMap<usize, Vec<Pixel>> = HashMap::new();
    for &(k, to) in &moves {
        let p = &all[k];
        gone.entry(p.element)
            .or_default()
            .extend(p.pixels.iter().map(|&(x, y, _)| (x, y)));
        if let Some(e) = to {
            gained
                .entry(e)
                .or_default()
                .extend(p.pixels.iter().copied());
        }
    }
    // Drops that touch each other are one drop (dated in parts with two elements): one speck.
    let mut group: Vec<usize> = (0..specked.len()).collect();
    for a in 0..specked.len() {
        for b in a + 1..specked.len() {
            if gap(&all[specked[a]].cells, &all[specked[b]].cells) <= touch {
                let (ga, gb) = (group[a], group[b]);
                for g in &mut group {
                    if *g == gb {
                        *g = ga;
                    }
                }
            }
        }
    }
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, g) in group.iter().enumerate() {
        groups.entry(*g).or_default().push(specked[i]);
    }
    for members in groups.values() {
        let first = &all[members[0]];
        let joined = Piece {
            element: first.element,
            pixels: members
                .iter()
                .flat_map(|&k| all[k].pixels.iter().copied())
                .collect(),
            cells: Vec::new(),
        };
        specks.push(joined.speck(arrival, elements[first.element].first_frame));
    }
    for &k in &flecks {
        let p = &all[k];
        gone.entry(p.element)
            .or_default()
            .extend(p.pixels.iter().map(|&(x, y, _)| (x, y)));
    }
    for (i, e) in elements.iter_mut().enumerate() {
        let (out, add) = (gone.get(&i), gained.get(&i));
        if out.is_none() && add.is_none() {
            continue;
        }
        let out: std::collections::HashSet<(u32, u32)> =
            out.map(|v| v.iter().copied().collect()).unwrap_or_default();
        repaint(e, &out, add.map_or(&[][..], Vec::as_slice));
        for part in &mut e.parts {
            repaint(part, &out, &[]);
        }
        e.parts.retain(|p| !p.rgba.is_empty());
    }
    elements.retain(|e| !e.rgba.is_empty());
    specks.sort_by_key(|s| s.frame);
    (elements, specks)
}

/// `e` without the scan pixels `out` and with `add`, cut to its ink's box; an element left
/// with no ink gets an empty crop.
fn repaint(e: &mut ScanElement, out: &std::collections::HashSet<(u32, u32)>, add: &[Pixel]) {
    let (w, h) = (e.bbox.width as usize, e.bbox.height as usize);
    let mut px: Vec<Pixel> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let k = (y * w + x) * 4;
            let (sx, sy) = (e.bbox.x + x as u32, e.bbox.y + y as u32);
            if e.rgba[k + 3] != 0 && !out.contains(&(sx, sy)) {
                px.push((
                    sx,
                    sy,
                    [e.rgba[k], e.rgba[k + 1], e.rgba[k + 2], e.rgba[k + 3]],
                ));
            }
        }
    }
    px.extend_from_slice(add);
    if px.is_empty() {
        e.rgba.clear();
        e.bbox.width = 0;
        e.bbox.height = 0;
        return;
    }
    let (x0, y0, x1, y1) = px.iter().fold(
        (u32::MAX, u32::MAX, 0, 0),
        |(x0, y0, x1, y1), &(x, y, _)| (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
    );
    let (nw, nh) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
    let mut rgba = vec![0u8; nw * nh * 4];
    for (x, y, p) in px {
        let k = ((y - y0) as usize * nw + (x - x0) as usize) * 4;
        rgba[k..k + 4].copy_from_slice(&p);
    }
    e.bbox = BoxPx {
        x: x0,
        y: y0,
        width: nw as u32,
        height: nh as u32,
    };
    e.rgba = rgba;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An element whose ink is the pixels of a `w`×`h` box at (`x`, `y`) for which `ink` holds.
    fn element(x: u32, y: u32, (w, h): (u32, u32), ink: impl Fn(u32, u32) -> bool) -> ScanElement {
        let mut rgba = vec![0u8; (w * h * 4) as usize];
        for j in 0..h {
            for i in 0..w {
                if ink(i, j) {
                    let k = ((j * w + i) * 4) as usize;
                    rgba[k..k + 4].copy_from_slice(&[20, 20, 20, 255]);
                }
            }
        }
        ScanElement {
            bbox: BoxPx {
                x,
                y,
                width: w,
                height: h,
            },
            rgba,
            keyframe: 50,
            strokes: 1,
            first_frame: 10,
            last_frame: 40,
            role: Role::Plant,
            parts: Vec::new(),
        }
    }

    fn in_disc(cx: f64, cy: f64, r: f64) -> impl Fn(u32, u32) -> bool {
        move |i, j| (f64::from(i) + 0.5 - cx).hypot(f64::from(j) + 0.5 - cy) <= r
    }

    /// A sheet 1000 px wide: drops 5–45 px across, cells of 4 px, a touch of 8 px.
    const SHEET: [Point; 4] = [
        Point { x: 0.0, y: 0.0 },
        Point { x: 1000.0, y: 0.0 },
        Point {
            x: 1000.0,
            y: 1300.0,
        },
        Point { x: 0.0, y: 1300.0 },
    ];

    fn no_timing() -> ArrivalMap {
        ArrivalMap::empty(1000, 1300, 4)
    }

    fn ink(e: &ScanElement) -> usize {
        e.rgba.chunks(4).filter(|p| p[3] != 0).count()
    }

    /// A leaf along the top of a 600×400 box at (100, 100), and a drop of 30 px far below it,
    /// in the same element (it fell while the leaf was painted).
    fn leaf_with_a_drop() -> ScanElement {
        element(100, 100, (600, 400), |i, j| {
            j < 60 || in_disc(300.0, 350.0, 15.0)(i, j)
        })
    }

    #[test]
    fn a_round_drop_far_from_its_element_is_a_speck_and_the_element_is_cut_to_its_leaf() {
        let (els, specks) = sort_out(
            vec![leaf_with_a_drop()],
            &SHEET,
            &no_timing(),
            &Clock::constant(30.0),
            &SpeckParams::default(),
        );
        assert_eq!(els.len(), 1);
        assert_eq!(
            els[0].bbox,
            BoxPx {
                x: 100,
                y: 100,
                width: 600,
                height: 60
            }
        );
        assert_eq!(ink(&els[0]), 600 * 60);
        assert_eq!(specks.len(), 1);
        let s = &specks[0];
        assert!(
            (s.centre.x - 400.0).abs() < 1.0 && (s.centre.y - 450.0).abs() < 1.0,
            "{s:?}"
        );
        assert_eq!(s.frame, 10, "untimed: the element's first frame");
    }

    #[test]
    fn a_drop_touching_another_elements_ink_joins_that_element() {
        // The drop (in the leaf's element) lands 4 px from a stalk painted earlier.
        let stalk = element(380, 420, (20, 300), |_, _| true);
        let leaf = element(100, 100, (600, 400), |i, j| {
            j < 60 || in_disc(264.0, 350.0, 15.0)(i, j)
        });
        let before = ink(&stalk) + ink(&leaf);
        let (els, specks) = sort_out(
            vec![stalk, leaf],
            &SHEET,
            &no_timing(),
            &Clock::constant(30.0),
            &SpeckParams::default(),
        );
        assert!(specks.is_empty(), "{specks:?}");
        assert_eq!(ink(&els[0]) + ink(&els[1]), before);
        assert_eq!(els[1].bbox.height, 60, "the leaf lost the drop");
        assert!(
            els[0].bbox.x < 380,
            "the stalk gained it: {:?}",
            els[0].bbox
        );
    }

    #[test]
    fn long_big_tiny_slow_or_red_pieces_are_not_drops() {
        let p = SpeckParams::default();
        // A 40×8 px stroke (a signature's), a 60 px disc, a 3 px fleck, all apart from the leaf.
        let shapes = element(100, 100, (700, 500), |i, j| {
            j < 60
                || ((500..540).contains(&i) && (300..308).contains(&j))
                || in_disc(200.0, 400.0, 30.0)(i, j)
                || in_disc(650.0, 450.0, 1.5)(i, j)
        });
        let before = ink(&shapes);
        let (els, specks) = sort_out(
            vec![shapes],
            &SHEET,
            &no_timing(),
            &Clock::constant(30.0),
            &p,
        );
        assert!(specks.is_empty(), "{specks:?}");
        assert_eq!(ink(&els[0]), before);
        // A drop-sized disc whose cells arrived over 80 frames (2.7 s) was painted, not dropped.
        let mut slow = no_timing();
        for cy in (430 / 4)..=(470 / 4) {
            for cx in (385 / 4)..=(415 / 4) {
                slow.set(
                    (cy * slow.width + cx) as usize,
                    10 + 8 * u64::from(cy - 107),
                );
            }
        }
        let (_, specks) = sort_out(
            vec![leaf_with_a_drop()],
            &SHEET,
            &slow,
            &Clock::constant(30.0),
            &p,
        );
        assert!(specks.is_empty(), "{specks:?}");
        // A red seal is never cut.
        let mut seal = leaf_with_a_drop();
        seal.role = Role::Seal;
        let (els, specks) = sort_out(vec![seal], &SHEET, &no_timing(), &Clock::constant(30.0), &p);
        assert!(specks.is_empty() && ink(&els[0]) == ink(&leaf_with_a_drop()));
    }

    #[test]
    fn a_drop_dated_in_two_parts_with_two_elements_is_one_speck() {
        // The drop's left half came with the leaf, its right half with a later element.
        let leaf = element(100, 100, (600, 400), |i, j| {
            j < 60 || (in_disc(300.0, 350.0, 15.0)(i, j) && i < 300)
        });
        let later = element(100, 800, (600, 100), |_, _| true);
        let mut rest = element(400, 435, (16, 30), |i, j| in_disc(0.0, 15.0, 15.0)(i, j));
        rest.first_frame = 90;
        let (els, specks) = sort_out(
            vec![leaf, later, rest],
            &SHEET,
            &no_timing(),
            &Clock::constant(30.0),
            &SpeckParams::default(),
        );
        assert_eq!(
            els.len(),
            2,
            "the element that was only the drop's half is gone"
        );
        assert_eq!(specks.len(), 1, "{specks:?}");
        assert_eq!(specks[0].bbox_px.width, 30);
    }

    #[test]
    fn a_timed_drop_is_dated_by_its_first_cell_and_an_element_that_is_all_drop_is_gone() {
        let mut arrival = no_timing();
        for cy in (700 / 4)..=(730 / 4) {
            for cx in (700 / 4)..=(730 / 4) {
                arrival.set((cy * arrival.width + cx) as usize, 77 + u64::from(cx % 2));
            }
        }
        let drop = element(700, 700, (30, 30), in_disc(15.0, 15.0, 15.0));
        let leaf = element(100, 100, (600, 60), |_, _| true);
        let (els, specks) = sort_out(
            vec![leaf, drop],
            &SHEET,
            &arrival,
            &Clock::constant(30.0),
            &SpeckParams::default(),
        );
        assert_eq!(els.len(), 1);
        assert_eq!(specks.len(), 1);
        assert_eq!(specks[0].frame, 77);
    }
}
