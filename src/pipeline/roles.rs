//! What each element depicts: the pipeline's proposal of a [`Role`] — plant, the signature's
//! text, or the seal — from the elements at scan resolution, before the curator sees them.
//!
//! Sumi-e paintings end with a signature (a few small calligraphic strokes, often in a column
//! near a corner) and a seal pressed in red paste beside it. So:
//! - **colour**: an element whose ink is red is a seal (sumi ink is a neutral or cool black);
//! - **time**: the signature is painted after the plant: only the run of elements at the end of
//!   the painting order can be text;
//! - **size**: its strokes are small beside the plant's largest element;
//! - **place**: they lie away from the ink painted before them, near the sheet's left or right
//!   side, and together with the seal they stand in a column.
//!
//! Pure: no OpenCV, no files; [`propose`] is called once the elements are cut from the scan.

use super::project::ScanElement;
use crate::scene::{Point, Role};

/// Tunables of the role proposal.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoleParams {
    /// An element is a seal when its ink's mean redness, R − max(G, B), reaches this (grey
    /// levels, 0–255): sumi ink is neutral to cool (a few levels either way under a scanner's
    /// cast), red seal paste around RGB (190, 40, 40) is 150; 40 keeps a pale or orange paste.
    pub seal_min_redness: f64,
    /// …and it covers at least this many scan pixels (a red fibre or speck is not a seal).
    pub seal_min_px: usize,
    /// Text is small: its ink covers at most this share of the largest element's (0–1). A
    /// signature's stroke (5–15 mm by 2–3 mm, ≤ 45 mm²) is a thirtieth of an orchid leaf or a
    /// bamboo segment (over 1000 mm²); a petal is a fifth.
    pub text_max_area_share: f64,
    /// Text lies away from the ink painted before it: at least this share of the sheet's
    /// width (0–1) from it; 0.03 is 9 mm on a 300 mm sheet, where a leaf's neighbour touches.
    pub text_min_gap_share: f64,
    /// Text lies near the sheet's left or right side: its box within this share of the
    /// sheet's width (0–1) of that edge; a plant grows up the middle.
    pub text_side_share: f64,
    /// The signature and seal together stand in a column: their box at least this many times
    /// as tall as it is wide; otherwise the small strokes are left to the plant.
    pub column_min_aspect: f64,
    /// Ink is looked at on a coarse grid of cells this share of the sheet's width (0–1) a
    /// side for the gap (0.005 is 1.5 mm on a 300 mm sheet).
    pub cell_share: f64,
}

impl Default for RoleParams {
    fn default() -> Self {
        Self {
            seal_min_redness: 40.0,
            seal_min_px: 200,
            text_max_area_share: 0.1,
            text_min_gap_share: 0.03,
            text_side_share: 0.3,
            column_min_aspect: 1.0,
            cell_share: 0.005,
        }
    }
}

/// What the rules read of one element.
struct Facts {
    /// Ink pixels (alpha set).
    area: usize,
    redness: f64,
    /// Scan-pixel box of the ink's core, inclusive: x0, y0, x1, y1, from the 2nd to the 98th
    /// percentile of its pixels' places, so a stray bit of older ink an element darkened far
    /// away does not stretch it.
    bbox: (f64, f64, f64, f64),
    /// Coarse cells its ink touches.
    cells: Vec<(i64, i64)>,
}

fn facts(e: &ScanElement, cell: f64) -> Facts {
    let (w, h) = (e.bbox.width as usize, e.bbox.height as usize);
    let (mut area, mut red) = (0usize, 0f64);
    let mut cells = std::collections::BTreeSet::new();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for y in 0..h {
        for x in 0..w {
            let p = &e.rgba[(y * w + x) * 4..(y * w + x) * 4 + 4];
            if p[3] == 0 {
                continue;
            }
            area += 1;
            red += f64::from(p[0]) - f64::from(p[1].max(p[2]));
            let (sx, sy) = (
                f64::from(e.bbox.x) + x as f64,
                f64::from(e.bbox.y) + y as f64,
            );
            cells.insert(((sx / cell) as i64, (sy / cell) as i64));
            xs.push(sx);
            ys.push(sy);
        }
    }
    let core = |v: &mut Vec<f64>| -> (f64, f64) {
        if v.is_empty() {
            return (0.0, 0.0);
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        (at(0.02), at(0.98))
    };
    let ((x0, x1), (y0, y1)) = (core(&mut xs), core(&mut ys));
    Facts {
        area,
        redness: if area == 0 { 0.0 } else { red / area as f64 },
        bbox: (x0, y0, x1, y1),
        cells: cells.into_iter().collect(),
    }
}

/// The role of each of `elements` (painted in the order of their first frames), on a sheet
/// with corners `sheet` in the scan.
#[must_use]
pub fn propose(elements: &[ScanElement], sheet: &[Point; 4], params: &RoleParams) -> Vec<Role> {
    let xs = sheet.map(|p| p.x);
    let (sx0, sx1) = (
        xs.iter().copied().fold(f64::MAX, f64::min),
        xs.iter().copied().fold(f64::MIN, f64::max),
    );
    let sheet_w = (sx1 - sx0).max(1.0);
    let cell = (sheet_w * params.cell_share).max(1.0);
    let f: Vec<Facts> = elements.iter().map(|e| facts(e, cell)).collect();
    let mut roles: Vec<Role> = f
        .iter()
        .map(|f| {
            if f.redness >= params.seal_min_redness && f.area >= params.seal_min_px {
                Role::Seal
            } else {
                Role::Plant
            }
        })
        .collect();
    let mut order: Vec<usize> = (0..elements.len()).collect();
    order.sort_by_key(|&i| (elements[i].first_frame, i));
    let largest = f
        .iter()
        .zip(&roles)
        .filter(|(_, r)| **r == Role::Plant)
        .map(|(f, _)| f.area)
        .max()
        .unwrap_or(0) as f64;
    let gap_cells = params.text_min_gap_share * sheet_w / cell;
    let side = params.text_side_share * sheet_w;
    // From the last element back, the run of small strokes near a side (seals pass through
    // it): the signature, if anything is. Its earliest strokes may yet be the plant's.
    let mut run = Vec::new();
    for &i in order.iter().rev() {
        if roles[i] == Role::Seal {
            continue;
        }
        let e = &f[i];
        let small = (e.area as f64) <= params.text_max_area_share * largest;
        let (x0, _, x1, _) = e.bbox;
        let near_side = x1 - sx0 <= side || sx1 - x0 <= side;
        if !(small && near_side) {
            break;
        }
        run.push(i);
    }
    run.reverse();
    let start = order
        .iter()
        .position(|i| run.first() == Some(i))
        .unwrap_or(order.len());
    let gap = |i: usize, plant: &[usize]| {
        let cells: Vec<&(i64, i64)> = plant.iter().flat_map(|&j| &f[j].cells).collect();
        f[i].cells
            .iter()
            .flat_map(|a| {
                cells
                    .iter()
                    .map(move |b| ((a.0 - b.0) as f64).hypot((a.1 - b.1) as f64))
            })
            .fold(f64::MAX, f64::min)
    };
    // The longest tail of the run whose every stroke lies away from all the ink before it
    // that is not text: the plant, and the run's strokes left to it.
    let mut text: Vec<usize> = Vec::new();
    for split in 0..run.len() {
        let plant: Vec<usize> = order[..start]
            .iter()
            .copied()
            .filter(|&j| roles[j] != Role::Seal)
            .chain(run[..split].iter().copied())
            .collect();
        if !plant.is_empty() && run[split..].iter().all(|&i| gap(i, &plant) >= gap_cells) {
            text = run[split..].to_vec();
            break;
        }
    }
    if text.is_empty() {
        return roles;
    }
    // The column: the text with the seals painted after the plant, tall rather than wide.
    let first_text = text
        .iter()
        .map(|&i| elements[i].first_frame)
        .min()
        .unwrap_or(0);
    let group: Vec<usize> = (0..elements.len())
        .filter(|&i| {
            text.contains(&i) || (roles[i] == Role::Seal && elements[i].first_frame >= first_text)
        })
        .collect();
    let (mut gx0, mut gy0, mut gx1, mut gy1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for &i in &group {
        let (x0, y0, x1, y1) = f[i].bbox;
        gx0 = gx0.min(x0);
        gy0 = gy0.min(y0);
        gx1 = gx1.max(x1);
        gy1 = gy1.max(y1);
    }
    if gy1 - gy0 + 1.0 >= params.column_min_aspect * (gx1 - gx0 + 1.0) {
        for i in text {
            roles[i] = Role::Text;
        }
    }
    roles
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::BoxPx;

    /// A solid rectangle of colour `rgb` at `x, y`, `w`×`h`, painted from frame `at`.
    fn el(x: u32, y: u32, w: u32, h: u32, rgb: [u8; 3], at: u64) -> ScanElement {
        let rgba = (0..w * h)
            .flat_map(|_| [rgb[0], rgb[1], rgb[2], 255])
            .collect();
        ScanElement {
            bbox: BoxPx {
                x,
                y,
                width: w,
                height: h,
            },
            rgba,
            keyframe: at + 5,
            strokes: 1,
            first_frame: at,
            last_frame: at + 4,
            role: Role::Plant,
            parts: Vec::new(),
        }
    }

    const INK: [u8; 3] = [40, 42, 46];
    const PASTE: [u8; 3] = [190, 40, 40];

    /// A 1400×1840 px sheet at the scan's origin (300 × 400 mm at 4.6 px/mm).
    fn sheet() -> [Point; 4] {
        [(0.0, 0.0), (1400.0, 0.0), (1400.0, 1840.0), (0.0, 1840.0)].map(|(x, y)| Point { x, y })
    }

    /// Three long leaves up the middle of the sheet.
    fn plant() -> Vec<ScanElement> {
        vec![
            el(600, 400, 60, 1200, INK, 0),
            el(500, 600, 400, 50, INK, 50),
            el(700, 300, 50, 900, INK, 100),
        ]
    }

    /// Three small strokes in a column near the top-right corner, then a seal below.
    fn signed() -> Vec<ScanElement> {
        let mut v = plant();
        v.push(el(1250, 150, 40, 12, INK, 200));
        v.push(el(1260, 190, 12, 45, INK, 250));
        v.push(el(1250, 260, 40, 12, INK, 300));
        v.push(el(1245, 300, 60, 60, PASTE, 350));
        v
    }

    fn roles(v: &[ScanElement]) -> Vec<Role> {
        propose(v, &sheet(), &RoleParams::default())
    }

    #[test]
    fn a_signed_and_sealed_painting_has_its_text_and_seal() {
        use Role::{Plant, Seal, Text};
        assert_eq!(
            roles(&signed()),
            vec![Plant, Plant, Plant, Text, Text, Text, Seal]
        );
    }

    #[test]
    fn the_order_of_the_list_does_not_matter_only_the_painting_order() {
        let mut v = signed();
        v.reverse();
        let r = roles(&v);
        assert_eq!(r[0], Role::Seal);
        assert!(r[1..4].iter().all(|r| *r == Role::Text), "{r:?}");
        assert!(r[4..].iter().all(|r| *r == Role::Plant), "{r:?}");
    }

    #[test]
    fn red_is_a_seal_wherever_and_whenever_it_is() {
        let mut v = plant();
        v.insert(1, el(650, 800, 50, 50, PASTE, 20));
        assert_eq!(roles(&v)[1], Role::Seal);
        // A red speck is not.
        let mut v = plant();
        v.push(el(1300, 1700, 5, 5, PASTE, 400));
        assert_ne!(roles(&v)[3], Role::Seal);
    }

    #[test]
    fn a_small_stroke_painted_before_the_plant_was_finished_is_the_plants() {
        let mut v = plant();
        // The small stroke in the corner, then another leaf after it.
        v.insert(2, el(1250, 150, 40, 12, INK, 70));
        assert!(roles(&v).iter().all(|r| *r == Role::Plant));
    }

    #[test]
    fn a_small_stroke_touching_the_plant_is_the_plants() {
        let mut v = plant();
        // A short petal at a leaf's end, painted last.
        v.push(el(665, 390, 30, 12, INK, 200));
        assert_eq!(roles(&v)[3], Role::Plant);
    }

    #[test]
    fn a_small_stroke_in_the_middle_of_the_sheet_is_the_plants() {
        let mut v = plant();
        v.push(el(950, 1000, 40, 12, INK, 200));
        assert_eq!(roles(&v)[3], Role::Plant);
    }

    #[test]
    fn a_large_stroke_near_a_corner_is_the_plants() {
        let mut v = plant();
        v.push(el(1200, 100, 60, 400, INK, 200));
        assert_eq!(roles(&v)[3], Role::Plant);
    }

    #[test]
    fn small_strokes_laid_out_in_a_row_are_not_a_signature() {
        let mut v = plant();
        for k in 0..3 {
            v.push(el(1150 + 50 * k, 150, 40, 12, INK, 200 + 50 * u64::from(k)));
        }
        assert!(roles(&v).iter().all(|r| *r == Role::Plant));
    }

    #[test]
    fn the_first_strokes_of_the_run_are_the_plants_when_they_touch_it() {
        let mut v = plant();
        // A leaf near the right side and a small stroke at its tip painted just before the
        // signature: the stroke stays the plant's, the signature's strokes are still text.
        v.push(el(1150, 500, 50, 800, INK, 120));
        v.push(el(1150, 486, 40, 12, INK, 150));
        v.extend(signed().into_iter().skip(3));
        let r = roles(&v);
        assert_eq!(r[4], Role::Plant, "{r:?}");
        assert!(r[5..8].iter().all(|r| *r == Role::Text), "{r:?}");
        assert_eq!(r[8], Role::Seal, "{r:?}");
    }

    #[test]
    fn an_empty_list_has_no_roles() {
        assert!(roles(&[]).is_empty());
    }
}
