//! The paper grid: the scan's pixel grid scaled down by an integer factor to about the video's
//! resolution. Every per-frame stage works on frames rectified into it, so masks from the video
//! and ink from the scan line up pixel for pixel.

use crate::scene::Mat3;

/// A grid of `width`×`height` cells, each `scale`×`scale` scan pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    pub width: usize,
    pub height: usize,
    pub scale: usize,
}

impl Grid {
    /// The grid over a `scan_w`×`scan_h` scan with `scale` scan px per cell.
    #[must_use]
    pub fn new(scan_w: usize, scan_h: usize, scale: usize) -> Self {
        let scale = scale.max(1);
        Self {
            width: scan_w.div_ceil(scale),
            height: scan_h.div_ceil(scale),
            scale,
        }
    }

    /// Maps grid pixels to scan pixels (pixel centres to pixel centres).
    #[must_use]
    pub fn to_scan(&self) -> Mat3 {
        let s = self.scale as f64;
        let o = (s - 1.0) / 2.0;
        [[s, 0.0, o], [0.0, s, o], [0.0, 0.0, 1.0]]
    }

    /// Maps scan pixels to grid pixels.
    #[must_use]
    pub fn from_scan(&self) -> Mat3 {
        let s = self.scale as f64;
        let o = (s - 1.0) / 2.0;
        [
            [1.0 / s, 0.0, -o / s],
            [0.0, 1.0 / s, -o / s],
            [0.0, 0.0, 1.0],
        ]
    }

    #[must_use]
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A mask on the grid, row-major: a cell is set when it is not 0. Set cells are 255, but for
/// an element's cells it shares with older ink beside it, weighted lower so the scan
/// projection, which inflates the mask bilinearly, puts the edge partway into the cell
/// ([`crate::pipeline::arrival::ArrivalParams::shared_edge`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GridMask {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

/// A mask from rows of 0/1, for tests that read like the figure: `mask![0, 1; 1, 1]`.
#[macro_export]
macro_rules! mask {
    ($($($v:expr),+);+ $(;)?) => {{
        let rows: Vec<Vec<u8>> = vec![$(vec![$($v),+]),+];
        $crate::pipeline::grid::GridMask::from_rows(&rows)
    }};
}

impl GridMask {
    #[must_use]
    pub fn empty(grid: Grid) -> Self {
        Self::new(grid.width, grid.height)
    }

    /// An empty `width`×`height` mask.
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0; width * height],
        }
    }

    /// Cells set where `on(x, y)` holds.
    #[must_use]
    pub fn from_fn(width: usize, height: usize, on: impl Fn(usize, usize) -> bool) -> Self {
        Self {
            width,
            height,
            data: (0..width * height)
                .map(|i| u8::from(on(i % width, i / width)) * 255)
                .collect(),
        }
    }

    /// A mask from rows of zeros and non-zeros (see [`mask!`]).
    ///
    /// # Panics
    /// If the rows are not all the same length.
    #[must_use]
    pub fn from_rows(rows: &[Vec<u8>]) -> Self {
        let w = rows.first().map_or(0, Vec::len);
        assert!(rows.iter().all(|r| r.len() == w), "ragged mask rows");
        Self::from_fn(w, rows.len(), |x, y| rows[y][x] != 0)
    }

    /// Number of set cells.
    #[must_use]
    pub fn count(&self) -> usize {
        self.data.iter().filter(|v| **v != 0).count()
    }

    #[must_use]
    pub fn is_set(&self, i: usize) -> bool {
        self.data[i] != 0
    }

    /// Whether cell `(x, y)` lies on the mask and is set.
    #[must_use]
    pub fn at(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.data[y as usize * self.width + x as usize] != 0
    }

    pub fn set(&mut self, i: usize) {
        self.data[i] = 255;
    }

    /// Indices of the set cells.
    pub fn cells(&self) -> impl Iterator<Item = usize> + '_ {
        self.data
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0)
            .map(|(i, _)| i)
    }

    /// The cells within `r` of cell `i` (a square, clipped to the mask), `i` included.
    pub fn neighbours(&self, i: usize, r: usize) -> impl Iterator<Item = usize> + use<> {
        let (w, h) = (self.width, self.height);
        let (x, y) = (i % w, i / w);
        (y.saturating_sub(r)..=(y + r).min(h.saturating_sub(1))).flat_map(move |yy| {
            (x.saturating_sub(r)..=(x + r).min(w.saturating_sub(1))).map(move |xx| yy * w + xx)
        })
    }

    /// Whether a set cell lies within `r` of cell `i` (a square).
    #[must_use]
    pub fn near(&self, i: usize, r: usize) -> bool {
        self.neighbours(i, r).any(|j| self.data[j] != 0)
    }

    /// Sets every cell set in `o`.
    pub fn union_with(&mut self, o: &Self) {
        for (a, b) in self.data.iter_mut().zip(&o.data) {
            *a |= *b;
        }
    }

    /// Clears every cell set in `o`.
    pub fn subtract(&mut self, o: &Self) {
        for (a, b) in self.data.iter_mut().zip(&o.data) {
            if *b != 0 {
                *a = 0;
            }
        }
    }

    /// `self` without `o`.
    #[must_use]
    pub fn minus(&self, o: &Self) -> Self {
        let mut m = self.clone();
        m.subtract(o);
        m
    }

    /// Cells set in both.
    #[must_use]
    pub fn intersection(&self, o: &Self) -> Self {
        Self {
            width: self.width,
            height: self.height,
            data: self
                .data
                .iter()
                .zip(&o.data)
                .map(|(a, b)| if *a != 0 && *b != 0 { 255 } else { 0 })
                .collect(),
        }
    }

    /// Cells set in either.
    #[must_use]
    pub fn union(&self, o: &Self) -> Self {
        let mut m = self.clone();
        m.union_with(o);
        m
    }

    /// Cells within `r` of a set cell (a square structuring element).
    #[must_use]
    pub fn dilate(&self, r: usize) -> Self {
        if r == 0 {
            return self.clone();
        }
        // Separable: a square dilation is a row pass and then a column pass.
        let (w, h) = (self.width, self.height);
        let mut rows = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let (lo, hi) = (x.saturating_sub(r), (x + r).min(w - 1));
                if self.data[y * w + lo..=y * w + hi].iter().any(|v| *v != 0) {
                    rows[y * w + x] = 255;
                }
            }
        }
        Self::from_fn(w, h, |x, y| {
            let (lo, hi) = (y.saturating_sub(r), (y + r).min(h - 1));
            (lo..=hi).any(|yy| rows[yy * w + x] != 0)
        })
    }

    /// Cells whose whole `r`-square lies set; cells off the mask count as unset.
    #[must_use]
    pub fn erode(&self, r: usize) -> Self {
        let (w, h) = (self.width, self.height);
        let off = Self::from_fn(w, h, |x, y| self.data[y * w + x] == 0);
        Self::from_fn(w, h, |x, y| {
            self.data[y * w + x] != 0
                && x >= r
                && y >= r
                && x + r < w
                && y + r < h
                && !off.near(y * w + x, r)
        })
    }

    /// Whether some set cell of `self` is at or 8-next to a set cell of `o`.
    #[must_use]
    pub fn touches(&self, o: &Self) -> bool {
        self.cells().any(|i| o.near(i, 1))
    }

    /// The 8-connected pieces of the set cells, each as its cell indices, largest first.
    #[must_use]
    pub fn components(&self) -> Vec<Vec<usize>> {
        self.pieces_by(|i| self.neighbours(i, 1))
    }

    /// The 4-connected pieces of the set cells (cells beside each other, not diagonally),
    /// each as its cell indices, largest first.
    #[must_use]
    pub fn side_components(&self) -> Vec<Vec<usize>> {
        self.pieces_by(|i| side_neighbours(i, self.width, self.height))
    }

    /// The pieces of the set cells joined through `near(i)`, largest first.
    pub(crate) fn pieces_by<I: Iterator<Item = usize>>(
        &self,
        near: impl Fn(usize) -> I,
    ) -> Vec<Vec<usize>> {
        let mut seen = vec![false; self.data.len()];
        let mut out = Vec::new();
        for start in self.cells() {
            if seen[start] {
                continue;
            }
            seen[start] = true;
            let mut piece = vec![start];
            let mut k = 0;
            while k < piece.len() {
                let i = piece[k];
                k += 1;
                for j in near(i) {
                    if self.data[j] != 0 && !seen[j] {
                        seen[j] = true;
                        piece.push(j);
                    }
                }
            }
            out.push(piece);
        }
        out.sort_by_key(|p| std::cmp::Reverse(p.len()));
        out
    }

    /// The mask as rows of `#` and `.`, for test failures.
    #[must_use]
    pub fn picture(&self) -> String {
        self.data
            .chunks(self.width.max(1))
            .map(|row| {
                row.iter()
                    .map(|v| if *v != 0 { '#' } else { '.' })
                    .collect::<String>()
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// Asserts two masks are equal, printing both as pictures when they are not.
#[macro_export]
macro_rules! assert_masks_eq {
    ($got:expr, $want:expr) => {{
        let (got, want) = (&$got, &$want);
        assert!(
            got == want,
            "masks differ\ngot:\n{}\nwant:\n{}",
            got.picture(),
            want.picture()
        );
    }};
}

/// One element as a stage proposes it, on the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct GridElement {
    pub mask: GridMask,
    /// The frame where it is complete and unoccluded.
    pub keyframe: u64,
    /// How many strokes it merges.
    pub strokes: u32,
    /// When its first ink appeared (orders elements).
    pub first_frame: u64,
    /// When its last stroke was complete.
    pub last_frame: u64,
    /// For an element merged from strokes: each stroke alone, so a curator can split it.
    pub parts: Vec<GridPart>,
}

/// One stroke as a method found it, before grouping into elements (the stage harness checks
/// strokes on their own).
#[derive(Clone, Debug, PartialEq)]
pub struct GridStroke {
    pub mask: GridMask,
    pub first_frame: u64,
    pub last_frame: u64,
}

/// One stroke of a merged element.
#[derive(Clone, Debug, PartialEq)]
pub struct GridPart {
    pub mask: GridMask,
    pub first_frame: u64,
    /// The frame where the stroke is complete.
    pub keyframe: u64,
}

impl GridElement {
    /// Gives every cell of the element to one part: its own stroke's, or for cells the
    /// element gained later (crossings, darkened older ink), the last stroke's.
    pub fn settle_parts(&mut self) {
        let n = self.parts.len();
        if n < 2 {
            self.parts.clear();
            return;
        }
        for i in 0..self.mask.data.len() {
            let on = self.mask.data[i] != 0;
            let owner = (0..n).find(|&k| self.parts[k].mask.data[i] != 0);
            for (k, p) in self.parts.iter_mut().enumerate() {
                let mine = on && owner.map_or(k == n - 1, |o| o == k);
                p.mask.data[i] = u8::from(mine) * 255;
            }
        }
        self.parts.retain(|p| p.mask.data.iter().any(|v| *v != 0));
        if self.parts.len() < 2 {
            self.parts.clear();
        }
    }
}

/// Per grid cell, when its ink arrived: for the elements' cells, the cell's own first-seen
/// frame (`seen`) held inside the painting window of the earliest element that holds it, so a
/// cell seen late (under a hand) still dates from its element; for ink in no element (specks,
/// what the pipeline missed), the frame it was first seen.
#[must_use]
pub fn arrival_frames(
    elements: &[GridElement],
    len: usize,
    seen: impl Fn(usize) -> Option<u64>,
) -> Vec<Option<u64>> {
    let mut out: Vec<Option<u64>> = vec![None; len];
    for e in elements {
        let (lo, hi) = (e.first_frame, e.last_frame.max(e.first_frame));
        for (i, v) in e.mask.data.iter().enumerate() {
            if *v == 0 {
                continue;
            }
            let t = seen(i).unwrap_or(lo).clamp(lo, hi);
            out[i] = Some(out[i].map_or(t, |o| o.min(t)));
        }
    }
    for (i, o) in out.iter_mut().enumerate() {
        if o.is_none() {
            *o = seen(i);
        }
    }
    out
}

/// The cells beside cell `i` (not diagonally) of a `w`×`h` grid.
pub(crate) fn side_neighbours(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (i % w, i / w);
    [
        (x > 0).then(|| i - 1),
        (x + 1 < w).then(|| i + 1),
        (y > 0).then(|| i - w),
        (y + 1 < h).then(|| i + w),
    ]
    .into_iter()
    .flatten()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Point, apply};

    #[test]
    fn dilating_a_cell_by_one_makes_its_square() {
        let m = mask![0, 0, 0, 0; 0, 1, 0, 0; 0, 0, 0, 0];
        assert_masks_eq!(m.dilate(1), mask![1, 1, 1, 0; 1, 1, 1, 0; 1, 1, 1, 0]);
        assert_masks_eq!(m.dilate(0), m);
    }

    #[test]
    fn eroding_keeps_only_cells_whose_square_is_inside() {
        let m = mask![1, 1, 1, 1; 1, 1, 1, 1; 1, 1, 1, 1; 0, 1, 1, 1];
        assert_masks_eq!(
            m.erode(1),
            mask![0, 0, 0, 0; 0, 1, 1, 0; 0, 0, 1, 0; 0, 0, 0, 0]
        );
    }

    #[test]
    fn touching_is_eight_connected_and_a_gap_is_not_touching() {
        let a = mask![1, 0, 0; 0, 0, 0; 0, 0, 0];
        let diagonal = mask![0, 0, 0; 0, 1, 0; 0, 0, 0];
        let apart = mask![0, 0, 1; 0, 0, 0; 0, 0, 0];
        assert!(a.touches(&diagonal) && diagonal.touches(&a));
        assert!(!a.touches(&apart));
    }

    #[test]
    fn union_minus_and_intersection_are_set_operations() {
        let a = mask![1, 1, 0];
        let b = mask![0, 1, 1];
        assert_masks_eq!(a.union(&b), mask![1, 1, 1]);
        assert_masks_eq!(a.minus(&b), mask![1, 0, 0]);
        assert_masks_eq!(a.intersection(&b), mask![0, 1, 0]);
    }

    #[test]
    fn components_are_eight_connected_pieces_largest_first() {
        let m = mask![1, 0, 0, 1; 0, 1, 0, 1; 0, 0, 0, 1];
        let pieces = m.components();
        assert_eq!(pieces, vec![vec![3, 7, 11], vec![0, 5]]);
    }

    #[test]
    fn neighbours_are_clipped_at_the_edges() {
        let m = GridMask::new(3, 2);
        assert_eq!(m.neighbours(0, 1).collect::<Vec<_>>(), vec![0, 1, 3, 4]);
        assert_eq!(m.neighbours(5, 2).count(), 6);
    }

    #[test]
    fn grid_cell_centres_map_to_the_centre_of_their_scan_block() {
        let g = Grid::new(1500, 2000, 4);
        assert_eq!((g.width, g.height), (375, 500));
        let p = apply(&g.to_scan(), Point { x: 0.0, y: 0.0 });
        assert!((p.x - 1.5).abs() < 1e-12 && (p.y - 1.5).abs() < 1e-12);
        let q = apply(&g.from_scan(), p);
        assert!(q.x.abs() < 1e-12 && q.y.abs() < 1e-12);
    }
}
