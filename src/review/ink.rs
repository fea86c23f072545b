//! The scan's ink as the review reasons about it: the cells of `timing/arrival.png` (when each
//! bit of ink arrived) and which of them each proposed element's crop covers. The runtime reads
//! the files and hands this in as data; splitting an element at a frame, giving ink by region
//! and promoting a speck are set operations on these cells, so `derive` stays pure and cheap.

use std::collections::HashMap;

use image::RgbaImage;

use crate::scene::{BoxPx, Point};
use crate::timing::ArrivalMap;

/// The arrival cells and each proposed element's share of them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ink {
    pub arrival: ArrivalMap,
    /// The scan's size in pixels (cells at the right and bottom edges may be cut).
    pub scan: (u32, u32),
    /// Per proposed element id, the cells its crop covers, sorted.
    pub cells: HashMap<u32, Vec<u32>>,
    /// Per cell, the most crop pixels any proposed element has in it (for area estimates).
    pub coverage: Vec<u16>,
    /// `timing/bare.png`, when the session has it: per cell, the last frame its paper was seen
    /// bare before its ink arrived (the same cells as `arrival`).
    pub bare: Option<ArrivalMap>,
}

impl Ink {
    /// The cells of `arrival` that each crop (`(id, box, RGBA)`, alpha above zero on the
    /// element) covers.
    #[must_use]
    pub fn new<'a>(
        arrival: ArrivalMap,
        scan: (u32, u32),
        crops: impl IntoIterator<Item = (u32, BoxPx, &'a RgbaImage)>,
    ) -> Self {
        let mut coverage = vec![0u16; arrival.cells.len()];
        let mut cells = HashMap::new();
        let s = arrival.scale;
        for (id, b, img) in crops {
            // Counted in a dense grid over the crop's cells: crops are large, cells few.
            let (cx0, cy0) = (b.x / s, b.y / s);
            let cx1 = ((b.x + img.width()).div_ceil(s)).min(arrival.width);
            let cy1 = ((b.y + img.height()).div_ceil(s)).min(arrival.height);
            let cw = cx1.saturating_sub(cx0) as usize;
            let mut count = vec![0u16; cw * cy1.saturating_sub(cy0) as usize];
            for (x, y, px) in img.enumerate_pixels() {
                if px[3] == 0 {
                    continue;
                }
                let (cx, cy) = ((b.x + x) / s, (b.y + y) / s);
                if cx < cx1 && cy < cy1 {
                    let i = (cy - cy0) as usize * cw + (cx - cx0) as usize;
                    count[i] = count[i].saturating_add(1);
                }
            }
            let mut list = Vec::new();
            for (i, &n) in count.iter().enumerate() {
                if n == 0 {
                    continue;
                }
                let c = (cy0 + (i / cw) as u32) * arrival.width + cx0 + (i % cw) as u32;
                let slot = &mut coverage[c as usize];
                *slot = (*slot).max(n);
                list.push(c);
            }
            cells.insert(id, list);
        }
        Self {
            arrival,
            scan,
            cells,
            coverage,
            bare: None,
        }
    }

    /// With the cells' bare-paper frames (`timing/bare.png`); a map of another size is left
    /// out, as if the session had none.
    #[must_use]
    pub fn with_bare(mut self, bare: ArrivalMap) -> Self {
        let same = (bare.width, bare.height, bare.scale)
            == (self.arrival.width, self.arrival.height, self.arrival.scale);
        self.bare = same.then_some(bare);
        self
    }

    /// The interval in which cell `c`'s ink arrived, when something hid it: the last frame its
    /// paper was seen bare, and the frame its ink was first dated (later).
    #[must_use]
    pub fn interval(&self, c: u32) -> Option<(u64, u64)> {
        let b = match self.bare.as_ref()?.cells.get(c as usize).copied()? {
            0 => return None,
            v => u64::from(v) - 1,
        };
        let a = self.arrived(c)?;
        (b < a).then_some((b, a))
    }

    /// Of `cells`, those hidden at `frame`: seen bare before it, their ink first dated at it or
    /// later. Their ink may have arrived on either side of `frame`.
    #[must_use]
    pub fn hidden_at(&self, cells: &[u32], frame: u64) -> Vec<u32> {
        cells
            .iter()
            .copied()
            .filter(|&c| {
                self.interval(c)
                    .is_some_and(|(b, a)| b < frame && frame <= a)
            })
            .collect()
    }

    /// The cell holding scan point `p`.
    #[must_use]
    pub fn cell_at(&self, p: Point) -> Option<u32> {
        if p.x < 0.0 || p.y < 0.0 {
            return None;
        }
        let s = f64::from(self.arrival.scale);
        let (cx, cy) = ((p.x / s) as u32, (p.y / s) as u32);
        (cx < self.arrival.width && cy < self.arrival.height)
            .then_some(cy * self.arrival.width + cx)
    }

    /// The frame at which cell `c`'s ink arrived, if the video timed ink there.
    #[must_use]
    pub fn arrived(&self, c: u32) -> Option<u64> {
        match self.arrival.cells.get(c as usize).copied().unwrap_or(0) {
            0 => None,
            v => Some(u64::from(v) - 1),
        }
    }

    /// Cell `c`'s pixels in the scan: `(x0, y0, x1, y1)`, exclusive ends, cut to the scan.
    #[must_use]
    pub fn cell_box(&self, c: u32) -> (u32, u32, u32, u32) {
        let s = self.arrival.scale;
        let (cx, cy) = (c % self.arrival.width, c / self.arrival.width);
        (
            cx * s,
            cy * s,
            ((cx + 1) * s).min(self.scan.0),
            ((cy + 1) * s).min(self.scan.1),
        )
    }

    /// Cell `c`'s centre in scan pixels.
    #[must_use]
    pub fn cell_centre(&self, c: u32) -> Point {
        let (x0, y0, x1, y1) = self.cell_box(c);
        Point {
            x: f64::from(x0 + x1) / 2.0,
            y: f64::from(y0 + y1) / 2.0,
        }
    }

    /// The scan box holding `cells`, or `None` when there are none.
    #[must_use]
    pub fn bounds(&self, cells: &[u32]) -> Option<BoxPx> {
        let mut b: Option<(u32, u32, u32, u32)> = None;
        for &c in cells {
            let (x0, y0, x1, y1) = self.cell_box(c);
            b = Some(b.map_or((x0, y0, x1, y1), |(a, b, c, d)| {
                (a.min(x0), b.min(y0), c.max(x1), d.max(y1))
            }));
        }
        b.map(|(x0, y0, x1, y1)| BoxPx {
            x: x0,
            y: y0,
            width: x1 - x0,
            height: y1 - y0,
        })
    }

    /// About how many ink pixels `cells` hold: the crops' count where a crop covers a cell, half
    /// a cell where only the video saw ink.
    #[must_use]
    pub fn area(&self, cells: &[u32]) -> u64 {
        let half = u64::from(self.arrival.scale.pow(2)).div_ceil(2);
        cells
            .iter()
            .map(
                |&c| match self.coverage.get(c as usize).copied().unwrap_or(0) {
                    0 => half,
                    n => u64::from(n),
                },
            )
            .sum()
    }

    /// The first and last arrival frames of `cells`.
    #[must_use]
    pub fn span(&self, cells: &[u32]) -> Option<(u64, u64)> {
        let mut it = cells.iter().filter_map(|&c| self.arrived(c));
        let first = it.next()?;
        Some(it.fold((first, first), |(a, b), f| (a.min(f), b.max(f))))
    }

    /// When cell `c`'s ink arrived, or failing that the earliest of its neighbours in `set`
    /// (a crop's edge reaches a little past the cells the video timed).
    #[must_use]
    pub fn arrived_near(&self, c: u32, set: &[u32]) -> Option<u64> {
        if let Some(f) = self.arrived(c) {
            return Some(f);
        }
        self.around(c)
            .filter(|n| set.binary_search(n).is_ok())
            .filter_map(|n| self.arrived(n))
            .min()
    }

    /// The cells beside cell `c`, diagonals included, cut to the map.
    pub fn around(&self, c: u32) -> impl Iterator<Item = u32> + use<> {
        let (w, h) = (
            i64::from(self.arrival.width),
            i64::from(self.arrival.height),
        );
        let (cx, cy) = (i64::from(c) % w, i64::from(c) / w);
        (-1..=1)
            .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
            .filter(|&d| d != (0, 0))
            .map(move |(dx, dy)| (cx + dx, cy + dy))
            .filter(move |&(x, y)| x >= 0 && y >= 0 && x < w && y < h)
            .map(move |(x, y)| (y * w + x) as u32)
    }

    /// The ink cells whose centres lie inside `polygon` (scan pixels): cells the video timed
    /// and cells some crop covers.
    #[must_use]
    pub fn inside(&self, polygon: &[Point]) -> Vec<u32> {
        if polygon.len() < 3 {
            return Vec::new();
        }
        let (x0, y0, x1, y1) = polygon.iter().fold(
            (f64::MAX, f64::MAX, f64::MIN, f64::MIN),
            |(a, b, c, d), p| (a.min(p.x), b.min(p.y), c.max(p.x), d.max(p.y)),
        );
        let s = f64::from(self.arrival.scale);
        let cx0 = (x0 / s).floor().max(0.0) as u32;
        let cy0 = (y0 / s).floor().max(0.0) as u32;
        let cx1 = ((x1 / s).ceil() as u32).min(self.arrival.width);
        let cy1 = ((y1 / s).ceil() as u32).min(self.arrival.height);
        let mut out = Vec::new();
        for cy in cy0..cy1 {
            for cx in cx0..cx1 {
                let c = cy * self.arrival.width + cx;
                let inked = self.arrival.cells[c as usize] != 0 || self.coverage[c as usize] != 0;
                if inked && contains(polygon, self.cell_centre(c)) {
                    out.push(c);
                }
            }
        }
        out
    }
}

/// Whether `p` lies inside `polygon` (even-odd rule, so a lasso that crosses itself works).
#[must_use]
pub fn contains(polygon: &[Point], p: Point) -> bool {
    let mut inside = false;
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + n - 1) % n]);
        if (a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x {
            inside = !inside;
        }
    }
    inside
}

/// `a` without the cells of `b` (both sorted).
#[must_use]
pub fn minus(a: &[u32], b: &[u32]) -> Vec<u32> {
    a.iter()
        .copied()
        .filter(|c| b.binary_search(c).is_err())
        .collect()
}

/// `a` and `b` together (both sorted; so is the result).
#[must_use]
pub fn union(a: &[u32], b: &[u32]) -> Vec<u32> {
    let mut v: Vec<u32> = a.iter().chain(b).copied().collect();
    v.sort_unstable();
    v.dedup();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4×2-cell map at 10 px per cell; the first row arrived at frames 0..4, the second not.
    fn ink() -> Ink {
        let mut a = ArrivalMap::empty(40, 20, 10);
        for i in 0..4 {
            a.set(i, i as u64);
        }
        let crop = RgbaImage::from_pixel(15, 5, image::Rgba([0, 0, 0, 255]));
        let b = BoxPx {
            x: 5,
            y: 12,
            width: 15,
            height: 5,
        };
        Ink::new(a, (40, 20), [(7, b, &crop)])
    }

    #[test]
    fn a_crop_covers_the_cells_its_pixels_fall_in() {
        let k = ink();
        assert_eq!(k.cells[&7], vec![4, 5]);
        assert_eq!((k.coverage[4], k.coverage[5]), (25, 50));
        assert_eq!(k.area(&[4, 5, 0]), 25 + 50 + 50);
    }

    #[test]
    fn a_cell_hidden_between_bare_paper_and_its_ink_has_an_interval() {
        // Cell 1 was seen bare until frame 0 and its ink first at 1: no gap, no interval. Cell 2
        // was hidden from frame 1 to its ink at 2; cell 3 from frame 0 to its ink at 3.
        let mut bare = ArrivalMap::empty(40, 20, 10);
        bare.set(1, 1);
        bare.set(2, 1);
        bare.set(3, 0);
        let k = ink().with_bare(bare);
        assert_eq!(k.interval(0), None, "no bare frame known");
        assert_eq!(k.interval(1), None, "seen bare at its own arrival");
        assert_eq!(k.interval(2), Some((1, 2)));
        assert_eq!(k.interval(3), Some((0, 3)));
        assert_eq!(k.hidden_at(&[0, 1, 2, 3], 2), vec![2, 3]);
        assert_eq!(k.hidden_at(&[0, 1, 2, 3], 3), vec![3]);
        assert_eq!(k.hidden_at(&[0, 1, 2, 3], 4), Vec::<u32>::new());
        assert_eq!(k.hidden_at(&[0, 1, 2, 3], 0), Vec::<u32>::new());
        // A bare map for another grid is left out.
        let k = ink().with_bare(ArrivalMap::empty(40, 20, 5));
        assert!(k.bare.is_none());
        assert_eq!(k.hidden_at(&[0, 1, 2, 3], 2), Vec::<u32>::new());
    }

    #[test]
    fn cells_answer_in_scan_pixels_and_frames() {
        let k = ink();
        assert_eq!(k.cell_at(Point { x: 25.0, y: 3.0 }), Some(2));
        assert_eq!(k.cell_at(Point { x: 45.0, y: 3.0 }), None);
        assert_eq!(k.arrived(3), Some(3));
        assert_eq!(k.arrived(4), None);
        assert_eq!(k.span(&[1, 3, 5]), Some((1, 3)));
        assert_eq!(
            k.bounds(&[1, 6]),
            Some(BoxPx {
                x: 10,
                y: 0,
                width: 20,
                height: 20
            })
        );
        assert_eq!(k.arrived_near(5, &[0, 1, 5]), Some(0));
    }

    #[test]
    fn a_polygon_holds_the_inked_cells_whose_centres_are_inside() {
        let k = ink();
        let box_ =
            [(0.0, 0.0), (26.0, 0.0), (26.0, 20.0), (0.0, 20.0)].map(|(x, y)| Point { x, y });
        // Cells 0, 1 and 2 arrived; 4 and 5 hold the crop; 6 has no ink at all.
        assert_eq!(k.inside(&box_), vec![0, 1, 2, 4, 5]);
        let tri = [(0.0, 0.0), (40.0, 0.0), (0.0, 20.0)].map(|(x, y)| Point { x, y });
        assert_eq!(k.inside(&tri), vec![0, 1, 2, 4]);
    }

    #[test]
    fn set_operations_keep_cells_sorted() {
        assert_eq!(minus(&[1, 2, 5, 9], &[2, 9]), vec![1, 5]);
        assert_eq!(union(&[1, 5], &[0, 5, 7]), vec![0, 1, 5, 7]);
    }
}
