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

/// A binary mask on the grid: 0 or 255 per cell, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GridMask {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl GridMask {
    #[must_use]
    pub fn empty(grid: Grid) -> Self {
        Self {
            width: grid.width,
            height: grid.height,
            data: vec![0; grid.len()],
        }
    }

    /// Number of set cells.
    #[must_use]
    pub fn count(&self) -> usize {
        self.data.iter().filter(|v| **v != 0).count()
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Point, apply};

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
