//! Registration (section 3.1): the sheet's four edges found with a Hough transform, refined to
//! sub-pixel lines by fitting the half-way crossing of the brightness step along each edge, and
//! intersected into corners. The same machinery finds the sheet on the scanner bed, and tracks
//! the edges frame by frame to notice when the camera or the paper is bumped.

use opencv::core::{CV_8UC1, Mat, Point as CvPoint, Scalar, Size, Vector};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use super::PipelineError;
use crate::scene::{Mat3, Point, apply};

/// A line `a·x + b·y = c` with `(a, b)` a unit normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    pub a: f64,
    pub b: f64,
    pub c: f64,
}

impl Line {
    fn through(p: Point, q: Point) -> Self {
        let (dx, dy) = (q.x - p.x, q.y - p.y);
        let l = dx.hypot(dy).max(1e-12);
        let (a, b) = (-dy / l, dx / l);
        Self {
            a,
            b,
            c: a * p.x + b * p.y,
        }
    }

    /// Signed distance of `p` from the line.
    #[must_use]
    pub fn distance(&self, p: Point) -> f64 {
        self.a * p.x + self.b * p.y - self.c
    }

    /// Where two lines cross, if they are not parallel.
    #[must_use]
    pub fn meet(&self, o: &Self) -> Option<Point> {
        let det = self.a * o.b - self.b * o.a;
        if det.abs() < 1e-9 {
            return None;
        }
        Some(Point {
            x: (self.c * o.b - self.b * o.c) / det,
            y: (self.a * o.c - self.c * o.a) / det,
        })
    }

    /// Total-least-squares fit through points.
    #[must_use]
    pub fn fit(pts: &[Point]) -> Option<Self> {
        if pts.len() < 2 {
            return None;
        }
        let n = pts.len() as f64;
        let (mx, my) = (
            pts.iter().map(|p| p.x).sum::<f64>() / n,
            pts.iter().map(|p| p.y).sum::<f64>() / n,
        );
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in pts {
            let (dx, dy) = (p.x - mx, p.y - my);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        // The normal is the eigenvector of the smaller eigenvalue of the scatter matrix.
        let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let (dir_x, dir_y) = (theta.cos(), theta.sin());
        let (a, b) = (-dir_y, dir_x);
        Some(Self {
            a,
            b,
            c: a * mx + b * my,
        })
    }
}

/// The sheet's corners in some image: top-left, top-right, bottom-right, bottom-left.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quad(pub [Point; 4]);

impl Quad {
    #[must_use]
    pub fn centre(&self) -> Point {
        let c = &self.0;
        Point {
            x: c.iter().map(|p| p.x).sum::<f64>() / 4.0,
            y: c.iter().map(|p| p.y).sum::<f64>() / 4.0,
        }
    }

    /// The edge from corner `k` to corner `k + 1`.
    #[must_use]
    pub fn edge(&self, k: usize) -> (Point, Point) {
        (self.0[k], self.0[(k + 1) % 4])
    }

    /// This quad mapped through a homography.
    #[must_use]
    pub fn map(&self, h: &Mat3) -> Self {
        Self(self.0.map(|p| apply(h, p)))
    }

    /// The largest distance between corresponding corners.
    #[must_use]
    pub fn max_distance(&self, o: &Self) -> f64 {
        self.0
            .iter()
            .zip(&o.0)
            .map(|(p, q)| p.dist(*q))
            .fold(0.0, f64::max)
    }

    /// The unit normal of edge `k` that points into the quad.
    #[must_use]
    pub fn inward_normal(&self, k: usize) -> (f64, f64) {
        let (a, b) = self.edge(k);
        let line = Line::through(a, b);
        if line.distance(self.centre()) < 0.0 {
            (-line.a, -line.b)
        } else {
            (line.a, line.b)
        }
    }

    /// The length of the top edge.
    #[must_use]
    pub fn top_width(&self) -> f64 {
        self.0[0].dist(self.0[1])
    }

    /// The homography taking this quad's corners to `to`'s.
    pub fn homography_to(&self, to: &Self) -> Result<Mat3, PipelineError> {
        crate::scene::homography(&self.0, &to.0).ok_or_else(|| {
            PipelineError::cv(
                "fitting the homography",
                opencv::Error::new(
                    opencv::core::StsError,
                    "the sheet's corners are degenerate (three in a line)",
                ),
            )
        })
    }

    /// Area by the shoelace formula.
    #[must_use]
    pub fn area(&self) -> f64 {
        let c = &self.0;
        (0..4)
            .map(|k| c[k].x * c[(k + 1) % 4].y - c[(k + 1) % 4].x * c[k].y)
            .sum::<f64>()
            .abs()
            / 2.0
    }
}

/// Tunables of the paper finder and the feature fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegisterParams {
    /// The sheet must cover at least this share of the image (0–1): a webcam framing a sheet
    /// shows it over a third of the frame or more; a tenth rules out a bright mug or a window.
    pub min_area: f64,
    /// Contrast (grey levels) an edge profile must show to be trusted: paper on a wooden
    /// table steps by 60 and more, sensor noise and table grain by under 10.
    pub min_contrast: f64,
    /// Edge samples farther than this from the fitted line are outliers (px): a hand or a
    /// shadow over the edge; paper edges are straight to a few tenths of a pixel.
    pub outlier_px: f64,
    /// A refined quad whose corners moved more than this from the rough one (px) is refused:
    /// the Hough lines are within a few px of the edges, so more means a wrong edge.
    pub max_refine_px: f64,
    /// How far either side of an edge's last place to look for it (px), so a bump of up to
    /// about 2 % of a 640 px frame is still seen as a shift and not as a lost edge.
    pub edge_search_px: f64,
    /// Hough votes a side must get, as a share of the image's short side (0–1): a sheet's
    /// edge spans most of it, a ruled line in the table's grain a small part.
    pub hough_votes_share: f64,
    /// The scan's sheet is where its tint differs from the bed's by at least this
    /// ([`scan_contrast`] units: 12 per grey level of tint).
    pub scan_bed_level: f64,
    /// A sheet found on the scanner bed must cover this share of the scan (0–1); otherwise
    /// the scan is taken to be cropped to the sheet.
    pub scan_min_sheet_share: f64,
    /// ORB features detected per image for the feature fit.
    pub features: i32,
    /// ORB's pyramid levels (OpenCV's default is 8): the grid is only a few hundred cells a
    /// side, so the coarse levels hold no features.
    pub orb_levels: i32,
    /// ORB's patch and edge border, grid px (OpenCV's default is 31): a stroke's texture is a
    /// few cells across, and a 31 px border would drop a sheet's outer tenth.
    pub orb_patch_px: i32,
    /// ORB's FAST threshold, grey levels (OpenCV's default is 20): the grid averages the
    /// video's pixels, so ink corners are softer than a camera frame's.
    pub orb_fast_threshold: i32,
    /// Feature pairs farther apart than this after the corner registration are mismatches
    /// (grid px): the corners alone are within a cell.
    pub feature_tolerance: f64,
    /// Fewer inlier pairs than this and the corners stand alone: a handful of matches on a
    /// sparse painting are more noise than constraint.
    pub min_feature_pairs: usize,
    /// RANSAC's reprojection threshold for the feature fit (video px).
    pub ransac_px: f64,
    /// The corners' weight in the joint fit, per feature pair: the sheet's edges are fitted
    /// along hundreds of sub-pixel samples, a feature only at the grid's resolution.
    pub corner_weight: f64,
    /// An edge's two sides are the mean brightness this near and this far from it (px, along
    /// the normal): past the edge's blur (2–3 px), short of the table's grain.
    pub edge_profile_px: [f64; 2],
    /// One edge sample every this many px along an edge…
    pub edge_sample_px: f64,
    /// …at least and at most this many per edge.
    pub edge_samples: [usize; 2],
    /// Samples keep clear of each end of an edge by this share of its length (0–1): the
    /// corners are where the sheet curls and the hand rests.
    pub edge_inset: f64,
    /// Outliers are dropped in passes at these distances (px) before the last at
    /// `outlier_px`, so one bad first fit cannot decide which samples survive.
    pub outlier_steps_px: [f64; 2],
    /// An edge is seen when at least this share of its samples found the step (0–1)…
    pub min_edge_share: f64,
    /// …and at least this many survive the outlier passes (two make a line, six a fit).
    pub min_edge_samples: usize,
    /// Edge movement is the median of this many samples per edge…
    pub shift_samples: usize,
    /// …of which this many must see the step, or the edge counts as hidden…
    pub min_shift_samples: usize,
    /// …spread over the edge clear of its ends by this share (0–1).
    pub shift_inset: f64,
    /// The sheet is found on a frame blurred over this many px (odd): noise and paper grain
    /// out, edges kept.
    pub blur_px: i32,
    /// …and its bright region opened by a disc this wide (px, odd), cutting off a bright
    /// object touching the sheet.
    pub open_px: i32,
    /// The fewest Hough votes a side may have, whatever the image's size.
    pub min_hough_votes: i32,
    /// Scan tint units per grey level of tint difference from the bed ([`scan_contrast`]).
    pub scan_tint_gain: f64,
    /// The bed's tint is read from this many px around the scan's border.
    pub scan_border_px: usize,
    /// …and the tint map smoothed by a Gaussian of this sigma (px).
    pub scan_tint_blur: f64,
    /// The grid never scales the scan down by more than this: a scan far finer than the
    /// video keeps cells small enough for thin strokes.
    pub max_grid_scale: usize,
}

impl Default for RegisterParams {
    fn default() -> Self {
        Self {
            min_area: 0.08,
            min_contrast: 25.0,
            outlier_px: 0.8,
            max_refine_px: 25.0,
            edge_search_px: 12.0,
            hough_votes_share: 0.12,
            scan_bed_level: 40.0,
            scan_min_sheet_share: 0.3,
            features: 1500,
            orb_levels: 4,
            orb_patch_px: 15,
            orb_fast_threshold: 10,
            feature_tolerance: 2.0,
            min_feature_pairs: 12,
            ransac_px: 6.0,
            corner_weight: 0.75,
            edge_profile_px: [3.0, 7.0],
            edge_sample_px: 3.0,
            edge_samples: [8, 400],
            edge_inset: 0.06,
            outlier_steps_px: [3.0, 1.5],
            min_edge_share: 0.25,
            min_edge_samples: 6,
            shift_samples: 24,
            min_shift_samples: 8,
            shift_inset: 0.08,
            blur_px: 5,
            open_px: 7,
            min_hough_votes: 20,
            scan_tint_gain: 12.0,
            scan_border_px: 3,
            scan_tint_blur: 1.5,
            max_grid_scale: 16,
        }
    }
}

/// Bilinear sample of a single-channel 8-bit image; `None` outside it.
fn sample(img: &[u8], w: usize, h: usize, x: f64, y: f64) -> Option<f64> {
    if x < 0.0 || y < 0.0 || x > (w - 1) as f64 || y > (h - 1) as f64 {
        return None;
    }
    // Both are ≥ 0 here, where truncation is the floor (and costs no libm call).
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let g = |xx: usize, yy: usize| f64::from(img[yy * w + xx]);
    Some(
        (1.0 - fy) * ((1.0 - fx) * g(x0, y0) + fx * g(x1, y0))
            + fy * ((1.0 - fx) * g(x0, y1) + fx * g(x1, y1)),
    )
}

/// An image as a plain grey buffer, for sampling; with a lens, sampled at undistorted
/// coordinates (each point is bent through the lens to the pixel that saw it), so the sheet's
/// edges are straight lines again.
pub struct Grey<'a> {
    pub data: &'a [u8],
    pub width: usize,
    pub height: usize,
    pub lens: Option<crate::scene::Lens>,
}

impl<'a> Grey<'a> {
    pub fn of(m: &'a Mat) -> opencv::Result<Self> {
        Ok(Self {
            data: m.data_bytes()?,
            width: m.cols() as usize,
            height: m.rows() as usize,
            lens: None,
        })
    }

    /// The same image seen through `lens`.
    #[must_use]
    pub fn through(self, lens: Option<crate::scene::Lens>) -> Self {
        Self { lens, ..self }
    }

    /// The frame's size, as the lens model takes it.
    #[must_use]
    pub fn size(&self) -> (u32, u32) {
        (self.width as u32, self.height as u32)
    }

    fn at(&self, x: f64, y: f64) -> Option<f64> {
        match self.lens {
            None => sample(self.data, self.width, self.height, x, y),
            Some(l) => {
                let p = l.distort(Point { x, y }, self.size());
                sample(self.data, self.width, self.height, p.x, p.y)
            }
        }
    }
}

/// Where the brightness crosses half-way from outside (dark) to inside (bright) along the
/// normal at `p`, as a signed offset in px; `None` where no clean step is seen.
fn edge_offset(
    img: &Grey,
    p: Point,
    normal_in: (f64, f64),
    params: &RegisterParams,
) -> Option<f64> {
    let at = |s: f64| img.at(p.x + normal_in.0 * s, p.y + normal_in.1 * s);
    let [near, far] = params.edge_profile_px;
    let (mut outside, mut inside, mut n) = (0.0, 0.0, 0.0_f64);
    let mut d = near;
    while d < far {
        outside += at(-d)?;
        inside += at(d)?;
        n += 1.0;
        d += 1.0;
    }
    let (outside, inside) = (outside / n.max(1.0), inside / n.max(1.0));
    if inside - outside < params.min_contrast {
        return None;
    }
    let mid = f64::midpoint(inside, outside);
    // Bracket the crossing in half-pixel steps, then locate it in twentieths of a pixel: as
    // precise as a fine scan, at a fraction of the samples.
    let mut prev = at(-near)?;
    let mut s = -near;
    while s < near {
        let next = at(s + 0.5)?;
        if prev < mid && next >= mid {
            let mut lo = (s, prev);
            for k in 1..=10 {
                let u = s + 0.05 * f64::from(k);
                let v = at(u)?;
                if v >= mid {
                    return Some(lo.0 + (mid - lo.1) / (v - lo.1).max(1e-9) * (u - lo.0));
                }
                lo = (u, v);
            }
            return Some(s + 0.5);
        }
        prev = next;
        s += 0.5;
    }
    None
}

/// Refines one edge: samples the brightness step along it, fits a line to the crossings, drops
/// outliers (a hand or shadow over the edge) and fits again. Returns the line and how many
/// samples it rests on.
fn refine_edge(
    img: &Grey,
    quad: &Quad,
    k: usize,
    params: &RegisterParams,
) -> Option<(Line, usize)> {
    let (mut pts, samples) = edge_crossings(img, quad, k, params);
    let min = params.min_edge_samples.max(2);
    if (pts.len() as f64) < samples as f64 * params.min_edge_share || pts.len() < min {
        return None;
    }
    let mut fit = Line::fit(&pts)?;
    let [first, second] = params.outlier_steps_px;
    for tol in [first, second, params.outlier_px] {
        let keep: Vec<Point> = pts
            .iter()
            .copied()
            .filter(|p| fit.distance(*p).abs() <= tol)
            .collect();
        if keep.len() < min {
            return None;
        }
        fit = Line::fit(&keep)?;
        pts = keep;
    }
    Some((fit, pts.len()))
}

/// Where the brightness step crosses half-way along edge `k` of `quad`, sampled every
/// `edge_sample_px` clear of its ends; also how many samples were tried.
#[must_use]
pub fn edge_crossings(
    img: &Grey,
    quad: &Quad,
    k: usize,
    params: &RegisterParams,
) -> (Vec<Point>, usize) {
    let (a, b) = quad.edge(k);
    let n = quad.inward_normal(k);
    let len = a.dist(b);
    let [fewest, most] = params.edge_samples.map(|v| v.max(2) as f64);
    let samples = (len / params.edge_sample_px.max(0.1)).clamp(fewest, most) as usize;
    let mut pts = Vec::with_capacity(samples);
    let inset = params.edge_inset;
    for i in 0..samples {
        let u = inset + (1.0 - 2.0 * inset) * i as f64 / (samples - 1) as f64;
        let p = Point {
            x: a.x + (b.x - a.x) * u,
            y: a.y + (b.y - a.y) * u,
        };
        if let Some(o) = edge_offset(img, p, n, params) {
            pts.push(Point {
                x: p.x + n.0 * o,
                y: p.y + n.1 * o,
            });
        }
    }
    (pts, samples)
}

/// Refines a rough quad to sub-pixel corners; `None` when an edge cannot be seen.
#[must_use]
pub fn refine(img: &Grey, rough: &Quad, params: &RegisterParams) -> Option<(Quad, usize)> {
    let mut lines = Vec::with_capacity(4);
    let mut support = usize::MAX;
    for k in 0..4 {
        let (l, n) = refine_edge(img, rough, k, params)?;
        support = support.min(n);
        lines.push(l);
    }
    let corner = |k: usize| lines[(k + 3) % 4].meet(&lines[k]);
    let q = Quad([corner(0)?, corner(1)?, corner(2)?, corner(3)?]);
    (q.max_distance(rough) < params.max_refine_px).then_some((q, support))
}

/// Median offsets (px) of each edge of `quad` in `img`: how far the sheet's edges have moved.
/// `None` for an edge too occluded to tell.
#[must_use]
pub fn edge_shift(img: &Grey, quad: &Quad, params: &RegisterParams) -> [Option<f64>; 4] {
    std::array::from_fn(|k| {
        let (a, b) = quad.edge(k);
        let n = quad.inward_normal(k);
        let count = params.shift_samples.max(2);
        let inset = params.shift_inset;
        let mut offs: Vec<f64> = (0..count)
            .filter_map(|i| {
                let u = inset + (1.0 - 2.0 * inset) * i as f64 / (count - 1) as f64;
                let p = Point {
                    x: a.x + (b.x - a.x) * u,
                    y: a.y + (b.y - a.y) * u,
                };
                edge_offset_wide(img, p, n, params)
            })
            .collect();
        if offs.len() < params.min_shift_samples {
            return None;
        }
        offs.sort_by(f64::total_cmp);
        Some(offs[offs.len() / 2])
    })
}

/// Like [`edge_offset`], searching `edge_search_px` either side so a bumped edge is still found.
fn edge_offset_wide(img: &Grey, p: Point, n: (f64, f64), params: &RegisterParams) -> Option<f64> {
    // Nearly always the edge is where it was: look there first.
    if let Some(o) = edge_offset(img, p, n, params) {
        return Some(o);
    }
    // edge_offset sees `near` px either side of its point: step by that much outwards.
    let near = params.edge_profile_px[0].max(0.5);
    let steps = (params.edge_search_px / near).ceil() as i32;
    (1..=steps)
        .flat_map(|k| [-near * f64::from(k), near * f64::from(k)])
        .find_map(|s: f64| {
            let q = Point {
                x: p.x + n.0 * s,
                y: p.y + n.1 * s,
            };
            edge_offset(img, q, n, params).map(|o| s + o)
        })
}

/// Finds the sheet in `grey` (a bright quadrilateral on a darker surround): Otsu threshold,
/// the largest bright region, Hough lines on its outline, intersected into a rough quad.
pub fn find_rough(
    grey: &Mat,
    params: &RegisterParams,
    level: Option<f64>,
) -> opencv::Result<Option<Quad>> {
    let (w, h) = (grey.cols(), grey.rows());
    let mut blurred = Mat::default();
    opencv::imgproc::gaussian_blur(
        grey,
        &mut blurred,
        Size::new(params.blur_px | 1, params.blur_px | 1),
        0.0,
        0.0,
        opencv::core::BORDER_REPLICATE,
    )?;
    let mut bin = Mat::default();
    match level {
        Some(l) => opencv::imgproc::threshold(
            &blurred,
            &mut bin,
            l,
            255.0,
            opencv::imgproc::THRESH_BINARY,
        )?,
        None => opencv::imgproc::threshold(
            &blurred,
            &mut bin,
            0.0,
            255.0,
            opencv::imgproc::THRESH_BINARY | opencv::imgproc::THRESH_OTSU,
        )?,
    };
    let kernel = opencv::imgproc::get_structuring_element(
        opencv::imgproc::MORPH_ELLIPSE,
        Size::new(params.open_px | 1, params.open_px | 1),
        CvPoint::new(-1, -1),
    )?;
    let mut opened = Mat::default();
    opencv::imgproc::morphology_ex(
        &bin,
        &mut opened,
        opencv::imgproc::MORPH_OPEN,
        &kernel,
        CvPoint::new(-1, -1),
        1,
        opencv::core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let mut contours: Vector<Vector<CvPoint>> = Vector::new();
    opencv::imgproc::find_contours(
        &opened,
        &mut contours,
        opencv::imgproc::RETR_EXTERNAL,
        opencv::imgproc::CHAIN_APPROX_NONE,
        CvPoint::new(0, 0),
    )?;
    let mut best: Option<(f64, Vector<CvPoint>)> = None;
    for c in contours {
        let a = opencv::imgproc::contour_area(&c, false)?;
        if best.as_ref().is_none_or(|(b, _)| a > *b) {
            best = Some((a, c));
        }
    }
    let Some((area, contour)) = best else {
        return Ok(None);
    };
    if area < params.min_area * f64::from(w * h) {
        return Ok(None);
    }
    // Draw the outline alone and let the Hough transform find its dominant straight edges.
    let mut outline = Mat::new_rows_cols_with_default(h, w, CV_8UC1, Scalar::all(0.0))?;
    let polys: Vector<Vector<CvPoint>> = std::iter::once(contour.clone()).collect();
    opencv::imgproc::draw_contours(
        &mut outline,
        &polys,
        0,
        Scalar::all(255.0),
        1,
        opencv::imgproc::LINE_8,
        &opencv::core::no_array(),
        i32::MAX,
        CvPoint::new(0, 0),
    )?;
    let mut lines: Vector<opencv::core::Vec2f> = Vector::new();
    let votes = (f64::from(w.min(h)) * params.hough_votes_share) as i32;
    opencv::imgproc::hough_lines(
        &outline,
        &mut lines,
        1.0,
        std::f64::consts::PI / 360.0,
        votes.max(params.min_hough_votes),
        0.0,
        0.0,
        0.0,
        std::f64::consts::PI,
    )?;
    let m = opencv::imgproc::moments(&contour, false)?;
    if m.m00 <= 0.0 {
        return Ok(None);
    }
    let centre = Point {
        x: m.m10 / m.m00,
        y: m.m01 / m.m00,
    };
    Ok(quad_from_lines(
        lines.iter().map(|l| (f64::from(l[0]), f64::from(l[1]))),
        centre,
    ))
}

/// Picks the strongest line on each side of `centre` (top, right, bottom, left) from Hough
/// lines `(rho, theta)` sorted by votes, and intersects them.
fn quad_from_lines(lines: impl Iterator<Item = (f64, f64)>, centre: Point) -> Option<Quad> {
    // Sides: 0 top, 1 right, 2 bottom, 3 left (normals pointing up, right, down, left).
    let mut side: [Option<Line>; 4] = [None; 4];
    for (rho, theta) in lines {
        let (a, b) = (theta.cos(), theta.sin());
        let l = Line { a, b, c: rho };
        let d = l.distance(centre);
        // Orient the normal to point from the centre outwards.
        let (na, nb) = if d < 0.0 { (a, b) } else { (-a, -b) };
        let k = if nb.abs() > na.abs() {
            if nb < 0.0 { 0 } else { 2 }
        } else if na > 0.0 {
            1
        } else {
            3
        };
        if side[k].is_none() {
            side[k] = Some(l);
        }
    }
    let s = side.map(|l| l);
    let [t, r, b, l] = [s[0]?, s[1]?, s[2]?, s[3]?];
    Some(Quad([l.meet(&t)?, t.meet(&r)?, r.meet(&b)?, b.meet(&l)?]))
}

/// Finds and refines the sheet in one image; `level` is the brightness that separates sheet
/// from surround (`None`: Otsu's choice).
pub fn find_paper(
    grey: &Mat,
    params: &RegisterParams,
    level: Option<f64>,
) -> opencv::Result<Option<(Quad, usize)>> {
    find_paper_through(grey, params, level, None)
}

/// [`find_paper`] through a lens: the corners come out in undistorted pixels.
pub fn find_paper_through(
    grey: &Mat,
    params: &RegisterParams,
    level: Option<f64>,
    lens: Option<crate::scene::Lens>,
) -> opencv::Result<Option<(Quad, usize)>> {
    let Some(rough) = find_rough(grey, params, level)? else {
        return Ok(None);
    };
    let img = Grey::of(grey)?.through(lens);
    let rough = match lens {
        Some(l) => Quad(rough.0.map(|p| l.undistort(p, img.size()))),
        None => rough,
    };
    // Refine twice: the second pass starts from lines already within a pixel.
    let Some((q, _)) = refine(&img, &rough, params) else {
        return Ok(None);
    };
    Ok(refine(&img, &q, params))
}

/// "Paper-ness" of a scan: how far each pixel's tint is from the scanner bed's, which the
/// scan's outermost rows and columns show. Tint, not brightness, because the sheet's edge casts
/// a grey shadow on the bed that would pull a brightness edge outwards; sheets are warmer than
/// the bed.
pub fn scan_contrast(bgr: &Mat, params: &RegisterParams) -> opencv::Result<Mat> {
    let b = params.scan_border_px.max(1);
    let (w, h) = (bgr.cols() as usize, bgr.rows() as usize);
    let data = bgr.data_bytes()?;
    let tint = |i: usize| -> (f64, f64) {
        let (b, g, r) = (
            f64::from(data[i * 3]),
            f64::from(data[i * 3 + 1]),
            f64::from(data[i * 3 + 2]),
        );
        (b - g, r - g)
    };
    let mut border = (Vec::new(), Vec::new());
    for y in 0..h {
        for x in 0..w {
            if x < b || y < b || x + b >= w || y + b >= h {
                let t = tint(y * w + x);
                border.0.push(t.0);
                border.1.push(t.1);
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let bed = (median(&mut border.0), median(&mut border.1));
    let out: Vec<u8> = (0..w * h)
        .map(|i| {
            let t = tint(i);
            ((t.0 - bed.0).hypot(t.1 - bed.1) * params.scan_tint_gain).min(255.0) as u8
        })
        .collect();
    let mut m = Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8UC1, Scalar::all(0.0))?;
    m.data_bytes_mut()?.copy_from_slice(&out);
    let mut blurred = Mat::default();
    opencv::imgproc::gaussian_blur(
        &m,
        &mut blurred,
        Size::new(0, 0),
        params.scan_tint_blur,
        params.scan_tint_blur,
        opencv::core::BORDER_REPLICATE,
    )?;
    Ok(blurred)
}

/// Painted features that overconstrain the sheet's corners (section 3.1): ORB keypoints of
/// a frame rectified to the grid matched to the scan's on the same grid, kept where the corner
/// registration already puts them within `tolerance` grid px. Returns (frame px, scan px)
/// pairs; `to_grid` is the frame→grid homography the frame was rectified with.
pub fn feature_pairs(
    rect: &Mat,
    scan_grid: &Mat,
    to_grid: &Mat3,
    grid_to_scan: &Mat3,
    params: &RegisterParams,
) -> opencv::Result<Vec<(Point, Point)>> {
    use opencv::features2d::{BFMatcher, ORB, ORB_ScoreType};
    let tolerance = params.feature_tolerance;
    // ORB's own defaults (scale 1.2, first level 0, pairs of points, Harris scores) but for
    // the levels, patch and threshold the grid needs.
    let mut orb = ORB::create(
        params.features,
        1.2,
        params.orb_levels,
        params.orb_patch_px,
        0,
        2,
        ORB_ScoreType::HARRIS_SCORE,
        params.orb_patch_px,
        params.orb_fast_threshold,
    )?;
    let (mut ka, mut kb) = (Vector::new(), Vector::new());
    let (mut da, mut db) = (Mat::default(), Mat::default());
    orb.detect_and_compute(rect, &opencv::core::no_array(), &mut ka, &mut da, false)?;
    orb.detect_and_compute(
        scan_grid,
        &opencv::core::no_array(),
        &mut kb,
        &mut db,
        false,
    )?;
    if ka.is_empty() || kb.is_empty() {
        return Ok(Vec::new());
    }
    let matcher = BFMatcher::new(opencv::core::NORM_HAMMING, true)?;
    let mut matches = Vector::new();
    matcher.train_match(&da, &db, &mut matches, &opencv::core::no_array())?;
    let from_grid = crate::scene::invert(to_grid).unwrap_or(crate::scene::IDENTITY);
    let mut out = Vec::new();
    for m in matches {
        let (a, b) = (
            ka.get(m.query_idx as usize)?.pt(),
            kb.get(m.train_idx as usize)?.pt(),
        );
        let (pa, pb) = (
            Point {
                x: f64::from(a.x),
                y: f64::from(a.y),
            },
            Point {
                x: f64::from(b.x),
                y: f64::from(b.y),
            },
        );
        if pa.dist(pb) <= tolerance {
            out.push((apply(&from_grid, pa), apply(grid_to_scan, pb)));
        }
    }
    Ok(out)
}

/// The sheet's corners and matched painted features together (section 3.1's
/// overconstraining): RANSAC keeps the features that agree, and one least-squares fit takes
/// both. Too few features leave the corners alone.
pub fn overconstrained(
    frame: &Quad,
    scan: &Quad,
    pairs: &[(Point, Point)],
    params: &RegisterParams,
) -> Result<Mat3, PipelineError> {
    let min = params.min_feature_pairs.max(4);
    if pairs.len() < min {
        return frame.homography_to(scan);
    }
    let cv = |what| move |e| PipelineError::cv(what, e);
    let pts = |v: &mut dyn Iterator<Item = Point>| -> Vector<opencv::core::Point2f> {
        v.map(|p| opencv::core::Point2f::new(p.x as f32, p.y as f32))
            .collect()
    };
    let (src, dst) = (
        pts(&mut pairs.iter().map(|p| p.0)),
        pts(&mut pairs.iter().map(|p| p.1)),
    );
    let mut mask = Mat::default();
    opencv::calib3d::find_homography(
        &src,
        &dst,
        &mut mask,
        opencv::calib3d::RANSAC,
        params.ransac_px,
    )
    .map_err(cv("fitting features"))?;
    let keep: Vec<&(Point, Point)> = pairs
        .iter()
        .zip(mask.data_bytes().map_err(cv("reading inliers"))?)
        .filter(|(_, m)| **m != 0)
        .map(|(p, _)| p)
        .collect();
    if keep.len() < min {
        return frame.homography_to(scan);
    }
    let weight = (params.corner_weight * keep.len() as f64).ceil() as usize;
    let mut a: Vec<Point> = keep.iter().map(|p| p.0).collect();
    let mut b: Vec<Point> = keep.iter().map(|p| p.1).collect();
    for _ in 0..weight {
        a.extend(frame.0);
        b.extend(scan.0);
    }
    // Method 0: plain least squares over every point (the outliers are already gone).
    let h = opencv::calib3d::find_homography(
        &pts(&mut a.into_iter()),
        &pts(&mut b.into_iter()),
        &mut Mat::default(),
        0,
        params.ransac_px,
    )
    .map_err(cv("fitting corners and features"))?;
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = *h
                .at_2d::<f64>(i as i32, j as i32)
                .map_err(cv("reading the homography"))?;
        }
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn features_and_corners_fit_one_homography_and_outliers_are_ignored() {
        let h: Mat3 = [[5.8, 0.3, -1100.0], [-0.05, 5.9, -90.0], [0.0, 0.0007, 1.0]];
        let frame = Quad([
            Point { x: 190.0, y: 50.0 },
            Point { x: 430.0, y: 48.0 },
            Point { x: 475.0, y: 444.0 },
            Point { x: 165.0, y: 446.0 },
        ]);
        let scan = frame.map(&h);
        let mut pairs: Vec<(Point, Point)> = (0..40)
            .map(|k| {
                let p = Point {
                    x: 200.0 + f64::from(k % 8) * 30.0,
                    y: 80.0 + f64::from(k / 8) * 70.0,
                };
                (p, apply(&h, p))
            })
            .collect();
        // Five bad matches, far off.
        for k in 0..5 {
            let p = Point {
                x: 250.0 + f64::from(k) * 20.0,
                y: 300.0,
            };
            let q = apply(&h, p);
            pairs.push((
                p,
                Point {
                    x: q.x + 80.0,
                    y: q.y - 60.0,
                },
            ));
        }
        let fit = overconstrained(&frame, &scan, &pairs, &RegisterParams::default()).unwrap();
        for p in [Point { x: 300.0, y: 250.0 }, Point { x: 180.0, y: 420.0 }] {
            let (a, b) = (apply(&fit, p), apply(&h, p));
            assert!(a.dist(b) < 0.05, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn too_few_features_leave_the_corners_alone() {
        let frame = Quad([
            Point { x: 0.0, y: 0.0 },
            Point { x: 100.0, y: 0.0 },
            Point { x: 100.0, y: 100.0 },
            Point { x: 0.0, y: 100.0 },
        ]);
        let scan = frame.map(&[[2.0, 0.0, 5.0], [0.0, 2.0, 7.0], [0.0, 0.0, 1.0]]);
        let junk = vec![(Point { x: 10.0, y: 10.0 }, Point { x: 900.0, y: 900.0 }); 3];
        let fit = overconstrained(&frame, &scan, &junk, &RegisterParams::default()).unwrap();
        let q = apply(&fit, Point { x: 50.0, y: 50.0 });
        assert!(
            (q.x - 105.0).abs() < 1e-6 && (q.y - 107.0).abs() < 1e-6,
            "{q:?}"
        );
    }

    #[test]
    fn the_inward_normal_points_to_the_centre() {
        let q = Quad([
            Point { x: 0.0, y: 0.0 },
            Point { x: 10.0, y: 0.0 },
            Point { x: 10.0, y: 20.0 },
            Point { x: 0.0, y: 20.0 },
        ]);
        let n = [0, 1, 2, 3].map(|k| q.inward_normal(k));
        let close =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
        assert!(close(n[0], (0.0, 1.0)), "{n:?}");
        assert!(close(n[1], (-1.0, 0.0)), "{n:?}");
        assert!(close(n[2], (0.0, -1.0)), "{n:?}");
        assert!(close(n[3], (1.0, 0.0)), "{n:?}");
    }

    #[test]
    fn lines_meet_where_they_cross() {
        let h = Line::through(Point { x: 0.0, y: 2.0 }, Point { x: 10.0, y: 2.0 });
        let v = Line::through(Point { x: 3.0, y: -5.0 }, Point { x: 3.0, y: 5.0 });
        let p = h.meet(&v).unwrap();
        assert!((p.x - 3.0).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12);
        assert!(h.meet(&h).is_none());
    }

    #[test]
    fn a_fit_recovers_a_tilted_line() {
        let pts: Vec<Point> = (0..20)
            .map(|i| Point {
                x: f64::from(i),
                y: 0.5 * f64::from(i) + 3.0,
            })
            .collect();
        let l = Line::fit(&pts).unwrap();
        for p in &pts {
            assert!(l.distance(*p).abs() < 1e-9);
        }
    }

    fn square(w: usize, h: usize, x0: f64, y0: f64, x1: f64, y1: f64) -> Mat {
        // A bright sheet whose edges ramp over 2.5 px (as optics and resampling blur them),
        // half-way exactly at x0..x1, y0..y1 (pixel-centre coordinates).
        let ramp = |d: f64| (0.5 + d / 2.5).clamp(0.0, 1.0);
        let mut m =
            Mat::new_rows_cols_with_default(h as i32, w as i32, CV_8UC1, Scalar::all(0.0)).unwrap();
        let d = m.data_bytes_mut().unwrap();
        for y in 0..h {
            for x in 0..w {
                let (fx, fy) = (x as f64, y as f64);
                let a = ramp(fx - x0).min(ramp(x1 - fx)) * ramp(fy - y0).min(ramp(y1 - fy));
                d[y * w + x] = (60.0 + 160.0 * a).round() as u8;
            }
        }
        m
    }

    #[test]
    fn a_sheet_is_found_to_a_tenth_of_a_pixel() {
        let img = square(320, 240, 60.3, 40.7, 250.6, 200.2);
        let (q, support) = find_paper(&img, &RegisterParams::default(), None)
            .unwrap()
            .expect("a sheet");
        let want = Quad([
            Point { x: 60.3, y: 40.7 },
            Point { x: 250.6, y: 40.7 },
            Point { x: 250.6, y: 200.2 },
            Point { x: 60.3, y: 200.2 },
        ]);
        assert!(q.max_distance(&want) < 0.1, "{q:?}");
        assert!(support > 20);
    }

    #[test]
    fn a_hand_over_a_corner_does_not_move_it() {
        let mut img = square(320, 240, 60.3, 40.7, 250.6, 200.2);
        // A dark hand-sized blob over the bottom-right corner, and its lighter shadow.
        opencv::imgproc::circle(
            &mut img,
            opencv::core::Point::new(246, 196),
            28,
            Scalar::all(150.0),
            -1,
            opencv::imgproc::LINE_AA,
            0,
        )
        .unwrap();
        opencv::imgproc::circle(
            &mut img,
            opencv::core::Point::new(250, 200),
            22,
            Scalar::all(70.0),
            -1,
            opencv::imgproc::LINE_AA,
            0,
        )
        .unwrap();
        let (q, _) = find_paper(&img, &RegisterParams::default(), None)
            .unwrap()
            .expect("a sheet");
        let want = Point { x: 250.6, y: 200.2 };
        let got = q.0[2];
        assert!(got.dist(want) < 0.2, "{got:?}");
    }

    #[test]
    fn a_blank_image_has_no_sheet() {
        let m = Mat::new_rows_cols_with_default(100, 100, CV_8UC1, Scalar::all(128.0)).unwrap();
        assert!(
            find_paper(&m, &RegisterParams::default(), None)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn edge_shift_sees_a_moved_sheet() {
        let img = square(320, 240, 64.0, 40.0, 254.0, 200.0);
        let q = Quad([
            Point { x: 60.0, y: 40.0 },
            Point { x: 250.0, y: 40.0 },
            Point { x: 250.0, y: 200.0 },
            Point { x: 60.0, y: 200.0 },
        ]);
        let s = edge_shift(&Grey::of(&img).unwrap(), &q, &RegisterParams::default());
        // Left edge moved 4 px right (into the sheet: +4), right edge 4 px right (outward: -4).
        assert!((s[3].unwrap() - 4.0).abs() < 0.2, "{s:?}");
        assert!((s[1].unwrap() + 4.0).abs() < 0.2, "{s:?}");
        assert!(s[0].unwrap().abs() < 0.2);
    }
}
