//! An element's shape as a bendable mesh: a fine grid laid over its crop, kept only where there
//! is ink, with the element's own midline measured on it — its two ends (the skeleton's
//! extremities) and every vertex's distance along the element from a chosen end. Stiffness
//! that falls along this distance lets a long or hooked leaf bend progressively to its tip,
//! which distance from the plant's anchor in a straight line cannot.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use image::RgbaImage;

/// Alpha at or above this is ink.
const INK_ALPHA: u8 = 8;

/// Fewest cells along an element's longer side, so even a small petal can bend smoothly.
pub const MIN_ALONG: u32 = 8;
/// Most cells along either side.
pub const MAX_CELLS: u32 = 128;

/// A mesh over an element's ink, in the element's box: positions in metres of the plant frame
/// (x right, y up), texture coordinates with v up.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// Vertex positions, metres.
    pub verts: Vec<[f64; 2]>,
    /// Texture coordinates per vertex: u right across the crop, v up from its bottom.
    pub uvs: Vec<[f64; 2]>,
    /// Quads, counter-clockwise as seen from the front.
    pub faces: Vec<[u32; 4]>,
    /// Whether a vertex is a corner of a face holding ink (the rest pad the ink's edge).
    pub inked: Vec<bool>,
    /// Grid cells across and up the box.
    pub cells: [u32; 2],
}

/// A grid laid over one element's crop, before its mesh is cut out.
struct Grid {
    /// Per face (row-major from the bottom): holds ink.
    ink: Vec<bool>,
}

impl Grid {
    /// Faces of an `nx`×`ny` grid over `img` that hold ink; face row 0 is the image's bottom.
    fn over(img: &RgbaImage, nx: u32, ny: u32) -> Self {
        let (w, h) = img.dimensions();
        // A summed-area table of ink pixels: each face's count in four lookups.
        let stride = (w + 1) as usize;
        let mut sat = vec![0u32; stride * (h + 1) as usize];
        for y in 0..h {
            let mut row = 0u32;
            for x in 0..w {
                row += u32::from(img.get_pixel(x, y).0[3] >= INK_ALPHA);
                sat[(y + 1) as usize * stride + (x + 1) as usize] =
                    sat[y as usize * stride + (x + 1) as usize] + row;
            }
        }
        let count = |x0: u32, y0: u32, x1: u32, y1: u32| {
            let at = |x: u32, y: u32| sat[y as usize * stride + x as usize];
            at(x1, y1) + at(x0, y0) - at(x0, y1) - at(x1, y0)
        };
        let mut ink = vec![false; (nx * ny) as usize];
        for j in 0..ny {
            // Face row j (from the bottom) covers image rows [h·(ny−j−1)/ny, h·(ny−j)/ny).
            let y0 = (u64::from(h) * u64::from(ny - j - 1) / u64::from(ny)) as u32;
            let y1 = (u64::from(h) * u64::from(ny - j)).div_ceil(u64::from(ny)) as u32;
            for i in 0..nx {
                let x0 = (u64::from(w) * u64::from(i) / u64::from(nx)) as u32;
                let x1 = (u64::from(w) * u64::from(i + 1)).div_ceil(u64::from(nx)) as u32;
                ink[(j * nx + i) as usize] = count(x0, y0, x1.min(w), y1.min(h)) > 0;
            }
        }
        Self { ink }
    }
}

impl Shape {
    /// The mesh over `img` (an element's crop), whose box in the plant frame is `min`–`max`
    /// with u running right to left when `flip_u`; cells about `cell` metres, at least
    /// [`MIN_ALONG`] along the longer side. Faces holding ink are kept, with a ring of one face
    /// around them so a diagonal stroke stays joined edge to edge and its soft edge is covered.
    #[must_use]
    pub fn over(img: &RgbaImage, min: [f64; 2], max: [f64; 2], cell: f64, flip_u: bool) -> Self {
        let (w, h) = (max[0] - min[0], max[1] - min[1]);
        let long = w.max(h).max(1e-9);
        let cell = cell
            .min(long / f64::from(MIN_ALONG))
            .max(long / f64::from(MAX_CELLS));
        let n = |len: f64| ((len / cell).round() as u32).clamp(1, MAX_CELLS);
        let (nx, ny) = (n(w), n(h));
        let grid = Grid::over(img, nx, ny);
        let face = |i: i64, j: i64| -> bool {
            i >= 0
                && j >= 0
                && i < i64::from(nx)
                && j < i64::from(ny)
                && grid.ink[(j as u32 * nx + i as u32) as usize]
        };
        let mut keep = vec![false; (nx * ny) as usize];
        for j in 0..i64::from(ny) {
            for i in 0..i64::from(nx) {
                keep[(j * i64::from(nx) + i) as usize] =
                    (-1..=1).any(|dj| (-1..=1).any(|di| face(i + di, j + dj)));
            }
        }
        let cols = nx + 1;
        let mut index = vec![u32::MAX; (cols * (ny + 1)) as usize];
        let mut shape = Self {
            verts: Vec::new(),
            uvs: Vec::new(),
            faces: Vec::new(),
            inked: Vec::new(),
            cells: [nx, ny],
        };
        for j in 0..ny {
            for i in 0..nx {
                if !keep[(j * nx + i) as usize] {
                    continue;
                }
                let inked = grid.ink[(j * nx + i) as usize];
                let mut quad = [0u32; 4];
                for (c, (di, dj)) in [(0, 0), (1, 0), (1, 1), (0, 1)].into_iter().enumerate() {
                    let (vi, vj) = (i + di, j + dj);
                    let slot = &mut index[(vj * cols + vi) as usize];
                    if *slot == u32::MAX {
                        *slot = shape.verts.len() as u32;
                        let (u, v) = (f64::from(vi) / f64::from(nx), f64::from(vj) / f64::from(ny));
                        let x = if flip_u {
                            max[0] - u * w
                        } else {
                            min[0] + u * w
                        };
                        shape.verts.push([x, min[1] + v * h]);
                        shape.uvs.push([u, v]);
                        shape.inked.push(false);
                    }
                    quad[c] = *slot;
                    if inked {
                        shape.inked[*slot as usize] = true;
                    }
                }
                if flip_u {
                    // Mirrored, the same corners run clockwise: turn them back to face the front.
                    quad.swap(1, 3);
                }
                shape.faces.push(quad);
            }
        }
        shape
    }

    /// Each vertex's neighbours along the mesh's edges and across its faces' diagonals.
    fn neighbours(&self) -> Vec<Vec<u32>> {
        let mut nb: Vec<Vec<u32>> = vec![Vec::new(); self.verts.len()];
        for f in &self.faces {
            for a in 0..4 {
                for b in 0..4 {
                    if a != b && !nb[f[a] as usize].contains(&f[b]) {
                        nb[f[a] as usize].push(f[b]);
                    }
                }
            }
        }
        nb
    }

    /// The distance from vertex `from` to every vertex along the mesh, metres. Pieces of the
    /// mesh that do not touch (two strokes of one merged element) are reached across the gap in
    /// a straight line from the nearest vertex already reached.
    #[must_use]
    pub fn along(&self, from: usize) -> Vec<f64> {
        let nb = self.neighbours();
        let n = self.verts.len();
        let mut dist = vec![f64::INFINITY; n];
        let mut heap = BinaryHeap::new();
        if n == 0 {
            return dist;
        }
        dist[from] = 0.0;
        heap.push(Near(0.0, from));
        loop {
            while let Some(Near(d, v)) = heap.pop() {
                if d > dist[v] {
                    continue;
                }
                for &u in &nb[v] {
                    let u = u as usize;
                    let nd = d + len(self.verts[v], self.verts[u]);
                    if nd < dist[u] {
                        dist[u] = nd;
                        heap.push(Near(nd, u));
                    }
                }
            }
            // The nearest unreached vertex to anything reached, if a piece is left.
            let mut best: Option<(f64, usize)> = None;
            for u in (0..n).filter(|&u| dist[u].is_infinite()) {
                for v in (0..n).filter(|&v| dist[v].is_finite()) {
                    let d = dist[v] + len(self.verts[v], self.verts[u]);
                    if best.is_none_or(|(b, _)| d < b) {
                        best = Some((d, u));
                    }
                }
            }
            let Some((d, u)) = best else { break };
            dist[u] = d;
            heap.push(Near(d, u));
        }
        dist
    }

    /// The two ends of the element's midline: the pair of inked vertices farthest apart along
    /// the mesh (found from the inked vertex farthest from an arbitrary one, then the inked
    /// vertex farthest from that).
    #[must_use]
    pub fn ends(&self) -> [usize; 2] {
        let first = self.inked.iter().position(|&i| i).unwrap_or(0);
        let far = |from: usize| {
            let d = self.along(from);
            (0..self.verts.len())
                .filter(|&v| self.inked[v])
                .max_by(|&a, &b| d[a].total_cmp(&d[b]))
                .unwrap_or(from)
        };
        let a = far(first);
        [a, far(a)]
    }

    /// The inked vertex nearest `p`, and its distance.
    #[must_use]
    pub fn nearest_inked(&self, p: [f64; 2]) -> Option<(usize, f64)> {
        (0..self.verts.len())
            .filter(|&v| self.inked[v])
            .map(|v| (v, len(self.verts[v], p)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The vertex `v` and two others of a face it belongs to: the triangle a child element
    /// hangs from.
    #[must_use]
    pub fn triangle(&self, v: usize) -> [u32; 3] {
        let v = v as u32;
        let f = self
            .faces
            .iter()
            .find(|f| f.contains(&v))
            .copied()
            .unwrap_or([v; 4]);
        let k = f.iter().position(|&c| c == v).unwrap_or(0);
        [f[k], f[(k + 1) % 4], f[(k + 3) % 4]]
    }
}

fn len(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// A heap entry ordered by distance, nearest first.
#[derive(PartialEq)]
struct Near(f64, usize);

impl Eq for Near {}

impl PartialOrd for Near {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Near {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgba;

    /// An image from rows of `#` (ink) and `.` (paper), each character `scale` pixels wide.
    fn picture(rows: &[&str], scale: u32) -> RgbaImage {
        let h = rows.len() as u32 * scale;
        let w = rows[0].len() as u32 * scale;
        RgbaImage::from_fn(w, h, |x, y| {
            let c = rows[(y / scale) as usize].as_bytes()[(x / scale) as usize];
            if c == b'#' {
                Rgba([20, 20, 20, 255])
            } else {
                Rgba([0, 0, 0, 0])
            }
        })
    }

    /// A hooked leaf: up the left side from the bottom, over the top, and down the right side
    /// to a tip near the bottom again.
    const HOOK: [&str; 8] = [
        "########", "#......#", "#......#", "#......#", "#......#", "#......#", "#.......",
        "#.......",
    ];

    #[test]
    fn only_the_inked_faces_and_a_ring_around_them_are_kept() {
        let img = picture(&["#...", "....", "....", "...."], 4);
        let s = Shape::over(&img, [0.0, 0.0], [4.0, 4.0], 1.0, false);
        // Cells of 4/8 m: the ink is the top-left 2×2 cells; with the ring, 3×3.
        assert_eq!(s.cells, [8, 8]);
        assert_eq!(s.faces.len(), 9);
        assert_eq!(s.inked.iter().filter(|i| **i).count(), 9);
        let top_left = s
            .verts
            .iter()
            .position(|v| len(*v, [0.0, 4.0]) < 1e-12)
            .unwrap();
        assert!(s.inked[top_left]);
        assert!(len(s.uvs[top_left], [0.0, 1.0]) < 1e-12);
    }

    #[test]
    fn a_hooked_leaf_is_measured_along_its_own_length() {
        let img = picture(&HOOK, 4);
        let s = Shape::over(&img, [0.0, 0.0], [8.0, 8.0], 1.0, false);
        let [a, b] = s.ends();
        let (bottom_left, tip) = {
            let near = |p: [f64; 2]| s.nearest_inked(p).unwrap().0;
            (near([0.0, 0.0]), near([8.0, 2.0]))
        };
        assert!(
            [a, b].contains(&bottom_left) || s.verts[a][1] < 0.6 || s.verts[b][1] < 0.6,
            "an end at the bottom of the left side: {:?} {:?}",
            s.verts[a],
            s.verts[b]
        );
        let d = s.along(bottom_left);
        // Up 8, across 8, down about 6 (cutting the corners inside the hook): the tip is far
        // along, though it is only 8 m from the start in a straight line.
        assert!(d[tip] > 15.0, "{}", d[tip]);
        let straight = len(s.verts[bottom_left], s.verts[tip]);
        assert!(
            straight < 8.5 && d[tip] > 1.8 * straight,
            "{} {straight}",
            d[tip]
        );
        // Along the right side below the top bar (whose outer corner the midline cuts inside),
        // going down, the distance keeps growing.
        let right: Vec<f64> = (1..=5)
            .map(|k| d[s.nearest_inked([8.0, 7.0 - f64::from(k)]).unwrap().0])
            .collect();
        assert!(right.windows(2).all(|w| w[1] > w[0]), "{right:?}");
    }

    #[test]
    fn two_separate_strokes_are_reached_across_their_gap() {
        let img = picture(&["#..#", "#..#", "#..#", "#..#"], 4);
        let s = Shape::over(&img, [0.0, 0.0], [4.0, 4.0], 0.5, false);
        let start = s.nearest_inked([0.0, 0.0]).unwrap().0;
        let d = s.along(start);
        assert!(d.iter().all(|v| v.is_finite()));
        let other = s.nearest_inked([4.0, 0.0]).unwrap().0;
        assert!(d[other] >= 1.9, "{}", d[other]);
    }

    #[test]
    fn a_mirrored_shape_keeps_its_faces_towards_the_front() {
        let img = picture(&["##", "##"], 2);
        let signed_area = |s: &Shape| -> f64 {
            let f = s.faces[0].map(|v| s.verts[v as usize]);
            (0..4)
                .map(|k| f[k][0] * f[(k + 1) % 4][1] - f[(k + 1) % 4][0] * f[k][1])
                .sum::<f64>()
        };
        let plain = Shape::over(&img, [0.0, 0.0], [1.0, 1.0], 0.5, false);
        let mirrored = Shape::over(&img, [-1.0, 0.0], [0.0, 1.0], 0.5, true);
        assert!(signed_area(&plain) > 0.0 && signed_area(&mirrored) > 0.0);
        // u still runs across the image: the mirrored mesh's left edge shows its right side.
        let left = mirrored
            .verts
            .iter()
            .position(|v| (v[0] + 1.0).abs() < 1e-12)
            .unwrap();
        assert!((mirrored.uvs[left][0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_child_hangs_from_a_triangle_of_one_face() {
        let img = picture(&["##", "##"], 2);
        let s = Shape::over(&img, [0.0, 0.0], [1.0, 1.0], 0.5, false);
        let t = s.triangle(0);
        assert_eq!(t[0], 0);
        assert!(t.iter().all(|&v| s.faces.iter().any(|f| f.contains(&v))));
        assert!(t[1] != t[2] && t[1] != t[0]);
    }
}
