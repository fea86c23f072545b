//! The paper's literal method (sections 3.2–3.4), `--method paper`: ink is an adaptive threshold
//! kept where it is temporally stable by Hu moments, keyframes survive the four suppression
//! stages, and elements are keyframe differences whose gaps Telea inpainting fills. It is the
//! baseline the default method is measured against, so it follows the paper rather than fixing
//! it, and it streams: it keeps a window of frames and the keyframes' masks, never the video.

use std::collections::VecDeque;

use opencv::core::{self, Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use super::grid::{Grid, GridElement, GridMask, GridStroke};
use crate::scene::{DropStage, KeyframeCandidate};

/// The method's parameters. `Default` holds the paper's values where it gives one; the others are
/// ours, each with its reason.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PaperParams {
    /// Adaptive threshold block = `block_fraction`·min(w, h), made odd. Paper §3.2: "We found
    /// 0.5 × min(frame_width, frame_height) to be a good block size."
    pub block_fraction: f64,
    /// The constant C subtracted from the Gaussian-weighted mean: a cell is ink when it is more
    /// than C grey levels darker than its neighbourhood. The paper does not give it. 12 clears
    /// sensor noise (σ ≈ 2) and paper fibre (±3 levels) several times over, and stays well
    /// short of the palest washes (their lightest tenth lies ~45 levels below the paper in our
    /// captures' video).
    pub offset: f64,
    /// Cells along the sheet's edge that are ignored too, since rectifying blends the table into
    /// them and the threshold outlines the sheet there (the paper's "paper margin artifacts",
    /// §3.2 step 1). Not in the paper's numbers; 3 cells is about 2.6 mm at the usual grid.
    pub margin: i32,
    /// Thresholded frames ANDed into the stable mask: the current one and `window − 1` before
    /// it; values below 2 make everything stable. Paper §3.2 step 2 ANDs the current and the
    /// last frame (2), but at 30 fps a hand that rests to dip, hovers or moves slowly barely
    /// changes in 33 ms, so its AND keeps its shape and eq. 1 takes it for ink; one such mask
    /// then outweighs every later one in stage 2. On ten of our synthetic captures a window of
    /// 2 finds almost nothing (mean recall 0.01); 20 frames (⅔ s at 30 fps) asks a contour to
    /// hold still longer than the painting hand does, and was the best we tried from 2 to 28
    /// (mean recall 0.72, against 0.56 at 12 and 0.49 at 28).
    pub window: usize,
    /// Equation 1's threshold T: a current contour is ink when S < T against a stable contour.
    /// Paper §3.2: "We then threshold the value of S with T = 0.1".
    pub hu_threshold: f64,
    /// Contours (and element pieces) smaller than this many cells are specks and ignored. Not in
    /// the paper; 12 cells is about 9 mm² at the usual grid (1.15 cells per mm), well below the
    /// smallest petal, and it also keeps Hu moments off shapes too small to have a shape.
    pub min_contour_area: f64,
    /// Stage 3's temporal proximity: a later mask continues painting the open candidate's
    /// element only if it comes at most this many frames after it. Not in the paper; 15 frames
    /// is half a second at 30 fps, shorter than the painter's trip to the ink dish between
    /// elements (1.1 s and more), longer than a brush lift's occlusion within a stroke.
    pub progression_gap: u64,
    /// Stage 3's spatial proximity: the later mask must add at least this many cells, and they
    /// must touch the ink that is new since the last keyframe. Not in the paper; below it the
    /// difference is threshold flicker at stroke edges, which would chain every frame of a
    /// still painting into one long "progression".
    pub min_growth: usize,
    /// Stage 4: a settled candidate is a near duplicate of the last keyframe when their
    /// similarity reaches this. The similarity is an IoU that forgives one cell of boundary
    /// shift ([`tolerant_iou`]), because consecutive masks of the same ink differ by edge
    /// flicker everywhere along their outline. Not in the paper; 0.99 still lets a small
    /// petal (~1.5 % of a finished orchid) through as new.
    pub duplicate_iou: f64,
    /// Gap filling: older ink within this many cells of a new element is where it may be cut
    /// and is inpainted. Not in the paper; 8 cells reaches the middle of a cut by the widest
    /// leaf (~12 cells) crossed at 45° at the usual grid (a 17-cell cut) from both sides.
    pub gap_radius: i32,
    /// Gap filling: the radius of Telea's neighbourhood (`cv::inpaint`'s `inpaintRadius`).
    /// OpenCV's samples use 3; the paper names only the method.
    pub inpaint_radius: f64,
    /// An element's `first_frame` is this quantile of the frames at which its cells first
    /// showed in a frame's ink mask, so a stray early cell (a shadow once taken for ink) does
    /// not date the whole element. Not in the paper.
    pub first_ink_quantile: f64,
    /// Propose consecutive touching strokes painted right after each other as one element
    /// (paper §3.4: turning leaves are "two brush strokes ... completed subsequently").
    /// `--no-merge` turns it off.
    pub merge: bool,
    /// "Right after each other": the later element's first ink shows at most this many frames
    /// after the earlier element's keyframe. Not in the paper; 30 frames (1 s at 30 fps)
    /// covers a leaf's two strokes (a 0.3 s lift, then a second stroke of about half a
    /// second), while between elements the trip to the ink dish alone takes over 1.1 s.
    pub merge_gap: u64,
    /// At or below this a raw Hu moment counts as zero, as in OpenCV's `matchShapes` (its
    /// `eps`): the log is undefined at 0 and just above it the moment is noise.
    pub hu_zero: f64,
    /// Below this `|mA|` (decades) a term of equation 1 is skipped: it divides by `|mA|`.
    pub log_zero: f64,
}

impl Default for PaperParams {
    fn default() -> Self {
        Self {
            block_fraction: 0.5,
            offset: 12.0,
            margin: 3,
            window: 20,
            hu_threshold: 0.1,
            min_contour_area: 12.0,
            progression_gap: 15,
            min_growth: 20,
            duplicate_iou: 0.99,
            gap_radius: 8,
            inpaint_radius: 3.0,
            first_ink_quantile: 0.1,
            merge: true,
            merge_gap: 30,
            hu_zero: 1e-5,
            log_zero: 0.1,
        }
    }
}

/// What the method proposes once the stream ends.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperOutcome {
    /// Every frame whose mask was considered, in order, with its fate and reason.
    pub candidates: Vec<KeyframeCandidate>,
    /// The elements in painting order.
    pub elements: Vec<GridElement>,
    /// Per grid cell, when its ink arrived (`None`: no element's ink).
    pub arrival: Vec<Option<u64>>,
    /// Each keyframe difference before two-stroke merging.
    pub strokes: Vec<GridStroke>,
}

/// Equation 1: S = Σᵢ |mAᵢ − mBᵢ| / |mAᵢ| over the 7 Hu moments, with m = sign(h)·log₁₀|h|.
/// A is the first argument (the method passes the current frame's contour); S is not
/// symmetric. S = 0 is a perfect match.
///
/// The base cancels in the ratio; log₁₀ is pinned anyway, as OpenCV's `matchShapes` I1–I3 use
/// it, and the guard below is in its decades. A term is skipped when
/// - either raw moment is not finite, or |h| ≤ 1e-5 (the log is undefined at 0, and just
///   above it the moment is noise: `matchShapes` skips the same terms), or
/// - |mAᵢ| < 0.1, i.e. |hAᵢ| within a factor 1.26 of 1: eq. 1 divides by |mAᵢ|, and this
///   close to 0 a 2.5 % change of h alone reaches T = 0.1. The contour moments of thin leaves
///   often sit there; without this guard mean recall on seven of our captures drops from 0.75
///   to 0.69.
///
/// With every term skipped S is 0, as `matchShapes` returns.
#[must_use]
pub fn hu_similarity(a: &[f64; 7], b: &[f64; 7]) -> f64 {
    hu_similarity_with(a, b, &PaperParams::default())
}

/// [`hu_similarity`] with `p`'s guards (`hu_zero`, `log_zero`).
#[must_use]
pub fn hu_similarity_with(a: &[f64; 7], b: &[f64; 7], p: &PaperParams) -> f64 {
    let m = |h: f64| h.signum() * h.abs().log10();
    a.iter()
        .zip(b)
        .filter(|(ha, hb)| {
            ha.is_finite() && hb.is_finite() && ha.abs() > p.hu_zero && hb.abs() > p.hu_zero
        })
        .map(|(&ha, &hb)| (m(ha), m(hb)))
        .filter(|(ma, _)| ma.abs() >= p.log_zero)
        .map(|(ma, mb)| (ma - mb).abs() / ma.abs())
        .sum()
}

/// The paper's method over one video, a frame at a time.
pub struct PaperMethod {
    grid: Grid,
    params: PaperParams,
    /// 255 on the paper.
    inside: Mat,
    /// 255 off the paper.
    outside: Mat,
    block: i32,
    /// The last `window − 1` thresholded frames.
    recent: VecDeque<Mat>,
    /// Per cell, the first frame at which it was in an ink mask (`u64::MAX`: never).
    first_on: Vec<u64>,
    selector: KeyframeSelector,
}

impl PaperMethod {
    /// `inside` marks grid cells that lie on the paper (255); everything else (the table,
    /// scanner margins) is ignored.
    ///
    /// # Panics
    /// If `inside` is not `grid`'s size: the caller builds both from the same grid.
    #[must_use]
    pub fn new(grid: Grid, inside: &GridMask, params: PaperParams) -> Self {
        assert!(
            inside.width == grid.width && inside.height == grid.height,
            "the paper mask is {}×{} but the grid is {}×{}",
            inside.width,
            inside.height,
            grid.width,
            grid.height
        );
        let on = GridMask::from_fn(grid.width, grid.height, |x, y| {
            inside.data[y * grid.width + x] != 0
        })
        .erode(params.margin.max(0) as usize);
        let off = GridMask {
            width: grid.width,
            height: grid.height,
            data: on.data.iter().map(|&v| 255 - v).collect(),
        };
        Self {
            grid,
            params,
            inside: to_mat(&on).expect("a grid-sized 8-bit Mat can be allocated"),
            outside: to_mat(&off).expect("a grid-sized 8-bit Mat can be allocated"),
            block: block_size(grid, params.block_fraction),
            recent: VecDeque::new(),
            first_on: vec![u64::MAX; grid.len()],
            selector: KeyframeSelector::new(params),
        }
    }

    /// The grid's width and height.
    #[must_use]
    pub fn size(&self) -> (usize, usize) {
        (self.grid.width, self.grid.height)
    }

    /// One frame, grey (CV_8UC1, grid.width × grid.height), already rectified to the grid.
    /// Frames come in order.
    pub fn push_mat(&mut self, index: u64, frame: &Mat) -> opencv::Result<()> {
        let (w, h) = (self.grid.width as i32, self.grid.height as i32);
        if frame.cols() != w || frame.rows() != h || frame.typ() != core::CV_8UC1 {
            return Err(opencv::Error::new(
                core::StsBadArg,
                format!(
                    "frame {index} is {}×{} of type {}, the paper method wants {w}×{h} CV_8UC1",
                    frame.cols(),
                    frame.rows(),
                    frame.typ()
                ),
            ));
        }
        let current = self.threshold(frame)?;
        let window = self.params.window.max(1);
        let (mask, why_empty) = if self.recent.len() + 1 < window {
            (
                GridMask::empty(self.grid),
                format!(
                    "0 px: the window is not full yet ({} of {window} frames)",
                    self.recent.len() + 1
                ),
            )
        } else {
            let mut stable = current.try_clone()?;
            for older in &self.recent {
                let mut and = Mat::default();
                core::bitwise_and(&stable, older, &mut and, &core::no_array())?;
                stable = and;
            }
            let found = detect_ink(&current, &stable, &self.params)?;
            let why = found.why_empty();
            (from_mat(&found.mask)?, why)
        };
        self.recent.push_back(current);
        while self.recent.len() + 1 > window {
            self.recent.pop_front();
        }
        for (first, &v) in self.first_on.iter_mut().zip(&mask.data) {
            if v != 0 && *first == u64::MAX {
                *first = index;
            }
        }
        self.selector.consider(index, mask, why_empty);
        Ok(())
    }

    /// Ends the stream: keyframe candidates (every frame whose mask was considered, with its
    /// fate and reason) and elements in painting order.
    pub fn finish_stream(self) -> opencv::Result<PaperOutcome> {
        let (candidates, keyframes) = self.selector.finish();
        let (strokes, elements) =
            extract_elements(self.grid, &keyframes, &self.first_on, &self.params)?;
        let first_on = &self.first_on;
        let arrival = super::grid::arrival_frames(&elements, self.grid.len(), |i| {
            Some(first_on[i]).filter(|f| *f != u64::MAX)
        });
        Ok(PaperOutcome {
            candidates,
            elements,
            arrival,
            strokes,
        })
    }

    /// Ink = 255 where a cell is more than C darker than its Gaussian-weighted neighbourhood,
    /// on the paper only.
    fn threshold(&self, frame: &Mat) -> opencv::Result<Mat> {
        // Off the sheet the table would pull the local mean near the edges and print a frame
        // of false ink along them (the paper's "margin artifacts"); paint it the sheet's mean.
        let level = core::mean(frame, &self.inside)?[0];
        let mut clean = frame.try_clone()?;
        clean.set_to(&Scalar::all(level), &self.outside)?;
        let mut ink = Mat::default();
        imgproc::adaptive_threshold(
            &clean,
            &mut ink,
            255.0,
            imgproc::ADAPTIVE_THRESH_GAUSSIAN_C,
            imgproc::THRESH_BINARY_INV,
            self.block,
            self.params.offset,
        )?;
        let mut on_paper = Mat::default();
        core::bitwise_and(&ink, &self.inside, &mut on_paper, &core::no_array())?;
        Ok(on_paper)
    }
}

/// `fraction`·min(w, h), rounded down and made odd (OpenCV wants an odd block of at least 3).
fn block_size(grid: Grid, fraction: f64) -> i32 {
    let b = (fraction * grid.width.min(grid.height) as f64) as i32;
    let odd = if b % 2 == 0 { b + 1 } else { b };
    odd.max(3)
}

/// One frame's ink detection (§3.2 steps 3–5) and what it saw, for the candidate's reason.
struct Detection {
    mask: Mat,
    /// Contours of the current frame big enough to have a shape.
    tried: usize,
    /// The lowest S any of them reached.
    best: f64,
}

impl Detection {
    fn why_empty(&self) -> String {
        if self.tried == 0 {
            "0 px: no ink-sized contour".to_owned()
        } else if self.best.is_finite() {
            format!(
                "0 px: none of {} contours is stable (best S {:.3})",
                self.tried, self.best
            )
        } else {
            format!(
                "0 px: none of {} contours overlaps the stable mask",
                self.tried
            )
        }
    }
}

/// The contours of `current` that match, by equation 1, a contour of `stable` lying in them,
/// filled and accumulated.
fn detect_ink(current: &Mat, stable: &Mat, p: &PaperParams) -> opencv::Result<Detection> {
    let ours = external_contours(current)?;
    let mut labels = Mat::new_rows_cols_with_default(
        current.rows(),
        current.cols(),
        core::CV_32S,
        Scalar::all(0.0),
    )?;
    let mut hu = Vec::with_capacity(ours.len());
    for (i, c) in ours.iter().enumerate() {
        let moments = if imgproc::contour_area(&c, false)? < p.min_contour_area {
            None
        } else {
            hu_of(&c)?
        };
        if moments.is_some() {
            draw_filled(&mut labels, &ours, i, (i + 1) as f64)?;
        }
        hu.push(moments);
    }
    let mut best = vec![f64::INFINITY; ours.len()];
    for d in &external_contours(stable)? {
        if imgproc::contour_area(&d, false)? < p.min_contour_area {
            continue;
        }
        let Some(hd) = hu_of(&d)? else { continue };
        // Stable ink lies in the current frame's ink, so any point of it names the current
        // contour that holds it.
        let at = d.get(0)?;
        let label = *labels.at_2d::<i32>(at.y, at.x)?;
        let Some(Some(hc)) = usize::try_from(label - 1).ok().and_then(|i| hu.get(i)) else {
            continue;
        };
        let s = hu_similarity_with(hc, &hd, p);
        let b = &mut best[(label - 1) as usize];
        *b = b.min(s);
    }
    let mut filled = Mat::new_rows_cols_with_default(
        current.rows(),
        current.cols(),
        core::CV_8UC1,
        Scalar::all(0.0),
    )?;
    for (i, s) in best.iter().enumerate() {
        if *s < p.hu_threshold {
            draw_filled(&mut filled, &ours, i, 255.0)?;
        }
    }
    // Filling a contour would also fill the paper a ring of strokes encloses (two crossing
    // leaves from one base); the contour's own ink is the mask.
    let mut mask = Mat::default();
    core::bitwise_and(&filled, current, &mut mask, &core::no_array())?;
    Ok(Detection {
        mask,
        tried: hu.iter().filter(|h| h.is_some()).count(),
        best: best.iter().copied().fold(f64::INFINITY, f64::min),
    })
}

fn external_contours(mask: &Mat) -> opencv::Result<Vector<Vector<Point>>> {
    let mut contours = Vector::<Vector<Point>>::new();
    imgproc::find_contours(
        mask,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
        Point::default(),
    )?;
    Ok(contours)
}

fn draw_filled(
    img: &mut Mat,
    contours: &Vector<Vector<Point>>,
    i: usize,
    value: f64,
) -> opencv::Result<()> {
    imgproc::draw_contours(
        img,
        contours,
        i as i32,
        Scalar::all(value),
        imgproc::FILLED,
        imgproc::LINE_8,
        &core::no_array(),
        i32::MAX,
        Point::default(),
    )
}

/// The contour's 7 Hu moments, from the moments of its polygon (Green's theorem) as
/// `matchShapes` computes them for contours, or `None` when it encloses no area (a line of
/// pixels), where they are undefined.
fn hu_of(contour: &Vector<Point>) -> opencv::Result<Option<[f64; 7]>> {
    let m = imgproc::moments(contour, false)?;
    if m.m00.abs() < 1e-9 {
        return Ok(None);
    }
    let mut h = [0.0; 7];
    imgproc::hu_moments(m, &mut h)?;
    Ok(Some(h))
}

/// A mask waiting for stage 3 to learn whether a later one continues it.
struct Open {
    candidate: usize,
    frame: u64,
    mask: GridMask,
}

/// A frame that survived all four stages.
#[derive(Clone, Debug)]
struct Keyframe {
    frame: u64,
    mask: GridMask,
}

/// The four suppression stages of §3.3 over a stream of ink masks. Stages 1 and 2 decide a
/// frame at once; stage 3 decides a candidate when the next survivor arrives, and stage 4 when
/// stage 3 lets it through. It keeps the open candidate and the keyframes, nothing else.
struct KeyframeSelector {
    params: PaperParams,
    candidates: Vec<KeyframeCandidate>,
    /// Stage 2's reference: the last mask that passed stage 2 (frame, pixels).
    last_survivor: Option<(u64, usize)>,
    open: Option<Open>,
    keyframes: Vec<Keyframe>,
}

impl KeyframeSelector {
    fn new(params: PaperParams) -> Self {
        Self {
            params,
            candidates: Vec::new(),
            last_survivor: None,
            open: None,
            keyframes: Vec::new(),
        }
    }

    /// Considers one frame's mask; `why_empty` says why, should it be empty.
    fn consider(&mut self, frame: u64, mask: GridMask, why_empty: String) {
        let pixels = mask.count();
        let mut drop = |stage, reason| {
            self.candidates.push(KeyframeCandidate {
                frame,
                pixels: pixels as u64,
                dropped_by: Some(stage),
                reason,
            });
        };
        if pixels == 0 {
            drop(DropStage::EmptyMask, why_empty);
            return;
        }
        if let Some(reason) = fewer_pixels(pixels, self.last_survivor) {
            drop(DropStage::FewerPixels, reason);
            return;
        }
        self.last_survivor = Some((frame, pixels));
        let candidate = self.candidates.len();
        self.candidates.push(KeyframeCandidate {
            frame,
            pixels: pixels as u64,
            dropped_by: None,
            reason: String::new(),
        });
        let next = Open {
            candidate,
            frame,
            mask,
        };
        if let Some(open) = self.open.take() {
            let key = self.keyframes.last().map(|k| &k.mask);
            match progression(&open, &next, key, &self.params) {
                Some(reason) => {
                    let c = &mut self.candidates[open.candidate];
                    c.dropped_by = Some(DropStage::Intermediate);
                    c.reason = reason;
                }
                None => self.settle(open),
            }
        }
        self.open = Some(next);
    }

    /// Stage 4 on a candidate stage 3 let through.
    fn settle(&mut self, open: Open) {
        let c = &mut self.candidates[open.candidate];
        match self.keyframes.last() {
            Some(key) => {
                let sim = tolerant_iou(&open.mask, &key.mask);
                if sim >= self.params.duplicate_iou {
                    c.dropped_by = Some(DropStage::Duplicate);
                    c.reason = format!(
                        "near duplicate of keyframe {} (IoU {sim:.3} ≥ {:.3})",
                        key.frame, self.params.duplicate_iou
                    );
                    return;
                }
                let fresh = open.mask.minus(&key.mask).count();
                c.reason = format!(
                    "keyframe: {fresh} px new since keyframe {} (IoU {sim:.3})",
                    key.frame
                );
            }
            None => c.reason = format!("keyframe: the first, {} px", open.mask.count()),
        }
        self.keyframes.push(Keyframe {
            frame: open.frame,
            mask: open.mask,
        });
    }

    fn finish(mut self) -> (Vec<KeyframeCandidate>, Vec<Keyframe>) {
        if let Some(open) = self.open.take() {
            self.settle(open);
        }
        (self.candidates, self.keyframes)
    }
}

/// Stage 2: a mask with fewer pixels than the last one that passed is partly occluded.
fn fewer_pixels(pixels: usize, last: Option<(u64, usize)>) -> Option<String> {
    let (frame, before) = last?;
    (pixels < before).then(|| format!("{pixels} px < {before} px of frame {frame}"))
}

/// Stage 3: whether `next` shows the element `open` shows still being painted, and if so why.
/// It does when it comes soon after (`progression_gap`), adds at least `min_growth` cells, and
/// the added cells touch the ink that is new in `open` since the last keyframe `key`.
fn progression(
    open: &Open,
    next: &Open,
    key: Option<&GridMask>,
    p: &PaperParams,
) -> Option<String> {
    let gap = next.frame.saturating_sub(open.frame);
    if gap > p.progression_gap {
        return None;
    }
    let growth = next.mask.minus(&open.mask);
    let added = growth.count();
    if added < p.min_growth {
        return None;
    }
    let fresh = match key {
        Some(k) => open.mask.minus(k),
        None => open.mask.clone(),
    };
    growth.touches(&fresh).then(|| {
        format!(
            "still being painted: its {} new px grow by {added} px, touching, by frame {}",
            fresh.count(),
            next.frame
        )
    })
}

/// IoU that forgives one cell of boundary shift: a cell of either mask counts as shared when
/// the other mask has a cell within one (8-neighbourhood), so (|A ∩ B⁺| + |B ∩ A⁺|) / (|A| + |B|).
/// Two empty masks are identical (1).
#[must_use]
fn tolerant_iou(a: &GridMask, b: &GridMask) -> f64 {
    let total = a.count() + b.count();
    if total == 0 {
        return 1.0;
    }
    let near = |m: &GridMask, n: &GridMask| {
        (0..m.data.len())
            .filter(|&i| m.data[i] != 0 && n.near(i, 1))
            .count()
    };
    (near(a, b) + near(b, a)) as f64 / total as f64
}

/// §3.4: each keyframe's ink that no earlier keyframe had is a new element; gaps older ink cut
/// into it are inpainted; with `merge`, two touching strokes painted right after each other
/// become one element.
fn extract_elements(
    grid: Grid,
    keyframes: &[Keyframe],
    first_on: &[u64],
    p: &PaperParams,
) -> opencv::Result<(Vec<GridStroke>, Vec<GridElement>)> {
    let mut older = GridMask::empty(grid);
    let mut found = Vec::new();
    for k in keyframes {
        let fresh = without_specks(&k.mask.minus(&older), p.min_contour_area)?;
        if fresh.count() > 0 {
            let first_frame = first_ink(&fresh, first_on, p.first_ink_quantile)
                .map_or(k.frame, |f| f.min(k.frame));
            found.push(GridElement {
                parts: Vec::new(),
                mask: fill_gaps(&fresh, &older, p)?,
                keyframe: k.frame,
                strokes: 1,
                first_frame,
                last_frame: k.frame,
            });
        }
        // The union, not the last keyframe: ink a later keyframe lost to occlusion is still
        // old when it shows again.
        older.union_with(&k.mask);
    }
    let strokes = found
        .iter()
        .map(|e| GridStroke {
            mask: e.mask.clone(),
            first_frame: e.first_frame,
            last_frame: e.last_frame,
        })
        .collect();
    let mut elements = if p.merge {
        merge_strokes(found, p.merge_gap)
    } else {
        found
    };
    elements.sort_by_key(|e| (e.first_frame, e.keyframe));
    Ok((strokes, elements))
}

/// The `q`-quantile of the first-ink frames of `mask`'s cells.
fn first_ink(mask: &GridMask, first_on: &[u64], q: f64) -> Option<u64> {
    let mut frames: Vec<u64> = mask
        .data
        .iter()
        .zip(first_on)
        .filter(|&(&v, &f)| v != 0 && f != u64::MAX)
        .map(|(_, &f)| f)
        .collect();
    if frames.is_empty() {
        return None;
    }
    let i = ((frames.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    Some(*frames.select_nth_unstable(i).1)
}

/// Two consecutive elements become one (strokes = 2) when they touch and the later one's first
/// ink comes within `gap` frames of the earlier one's keyframe. A merged element merges no
/// further: the paper's turning leaves have two strokes, and chains would swallow a plant
/// whose parts all meet at one base.
fn merge_strokes(found: Vec<GridElement>, gap: u64) -> Vec<GridElement> {
    let mut out: Vec<GridElement> = Vec::with_capacity(found.len());
    for e in found {
        if let Some(last) = out.last_mut()
            && last.strokes == 1
            && e.first_frame.saturating_sub(last.keyframe) <= gap
            && e.mask.touches(&last.mask)
        {
            last.mask.union_with(&e.mask);
            last.keyframe = e.keyframe;
            last.last_frame = e.last_frame;
            last.strokes = 2;
            continue;
        }
        out.push(e);
    }
    out
}

/// `mask` without its 8-connected pieces smaller than `min_area` cells.
fn without_specks(mask: &GridMask, min_area: f64) -> opencv::Result<GridMask> {
    let (labels, n) = components(&to_mat(mask)?)?;
    let mut area = vec![0usize; n];
    for &l in &labels {
        area[l] += 1;
    }
    Ok(GridMask {
        width: mask.width,
        height: mask.height,
        data: labels
            .iter()
            .map(|&l| {
                if l != 0 && area[l] as f64 >= min_area {
                    255
                } else {
                    0
                }
            })
            .collect(),
    })
}

/// 8-connected component labels (0 = background) and how many labels there are.
fn components(mask: &Mat) -> opencv::Result<(Vec<usize>, usize)> {
    let mut labels = Mat::default();
    let n = imgproc::connected_components(mask, &mut labels, 8, core::CV_32S)?;
    let labels = labels
        .data_typed::<i32>()?
        .iter()
        .map(|&l| l.max(0) as usize)
        .collect();
    Ok((labels, n.max(1) as usize))
}

/// Fills the gaps older ink cut into a new element (§3.4), inpainting "using the previous
/// elements that have caused the gap": the older ink within `gap_radius` of the element is
/// the inpainting mask, Telea fills it from the element's own mask image, and the result is
/// thresholded at half. A filled patch is kept only where it bridges the element, touching it
/// along two or more separate stretches (the two sides of a cut); one touching a single
/// stretch is older ink lying alongside, which Telea would otherwise half claim.
fn fill_gaps(element: &GridMask, older: &GridMask, p: &PaperParams) -> opencv::Result<GridMask> {
    if older.count() == 0 || element.count() == 0 {
        return Ok(element.clone());
    }
    let e = to_mat(element)?;
    let r = p.gap_radius.max(1);
    let kernel = imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        Size::new(2 * r + 1, 2 * r + 1),
        Point::new(-1, -1),
    )?;
    let mut near = Mat::default();
    imgproc::dilate(
        &e,
        &mut near,
        &kernel,
        Point::new(-1, -1),
        1,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let region = from_mat(&near)?.intersection(older).minus(element);
    if region.count() == 0 {
        return Ok(element.clone());
    }
    let mut painted = Mat::default();
    opencv::photo::inpaint(
        &e,
        &to_mat(&region)?,
        &mut painted,
        p.inpaint_radius,
        opencv::photo::INPAINT_TELEA,
    )?;
    let patch = GridMask {
        width: element.width,
        height: element.height,
        data: region
            .data
            .iter()
            .zip(painted.data_bytes()?)
            .map(|(&r, &v)| if r != 0 && v >= 128 { 255 } else { 0 })
            .collect(),
    };
    let (patches, n) = components(&to_mat(&patch)?)?;
    let mut out = element.clone();
    for label in 1..n {
        if sides_touched(element, &patches, label) >= 2 {
            for (v, &l) in out.data.iter_mut().zip(&patches) {
                if l == label {
                    *v = 255;
                }
            }
        }
    }
    Ok(out)
}

/// How many separate stretches of `element` touch patch `label`: the element's cells next to
/// the patch, grouped 8-connectedly.
fn sides_touched(element: &GridMask, patches: &[usize], label: usize) -> usize {
    let (w, h) = (element.width, element.height);
    let at_patch = GridMask {
        width: w,
        height: h,
        data: patches
            .iter()
            .map(|&l| if l == label { 255 } else { 0 })
            .collect(),
    };
    let mut rim: Vec<bool> = (0..element.data.len())
        .map(|i| element.data[i] != 0 && at_patch.near(i, 1))
        .collect();
    let mut groups = 0;
    for start in 0..rim.len() {
        if !rim[start] {
            continue;
        }
        groups += 1;
        rim[start] = false;
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let j = ny * w + nx;
                    if rim[j] {
                        rim[j] = false;
                        stack.push(j);
                    }
                }
            }
        }
    }
    groups
}

fn to_mat(m: &GridMask) -> opencv::Result<Mat> {
    let mut out = Mat::new_rows_cols_with_default(
        m.height as i32,
        m.width as i32,
        core::CV_8UC1,
        Scalar::all(0.0),
    )?;
    out.data_bytes_mut()?.copy_from_slice(&m.data);
    Ok(out)
}

fn from_mat(m: &Mat) -> opencv::Result<GridMask> {
    // OpenCV's outputs are continuous; a view into a larger image is copied to be sure.
    let owned;
    let m = if m.is_continuous() {
        m
    } else {
        owned = m.try_clone()?;
        &owned
    };
    Ok(GridMask {
        width: m.cols() as usize,
        height: m.rows() as usize,
        data: m
            .data_bytes()?
            .iter()
            .map(|&v| if v == 0 { 0 } else { 255 })
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::mask;

    #[track_caller]
    fn assert_masks_eq(got: &GridMask, want: &GridMask) {
        crate::assert_masks_eq!(got, want);
    }

    /// Parameters sized for masks of a few cells.
    fn tiny() -> PaperParams {
        PaperParams {
            min_contour_area: 1.0,
            min_growth: 1,
            gap_radius: 3,
            ..PaperParams::default()
        }
    }

    fn grid_of(m: &GridMask) -> Grid {
        Grid {
            width: m.width,
            height: m.height,
            scale: 1,
        }
    }

    fn fates(s: &KeyframeSelector) -> Vec<(u64, Option<DropStage>)> {
        s.candidates
            .iter()
            .map(|c| (c.frame, c.dropped_by))
            .collect()
    }

    #[test]
    fn identical_moments_are_perfectly_similar() {
        let h = [0.21, 0.013, 4e-4, 2e-4, -3e-8, 1e-5, 7e-9];
        assert!(hu_similarity(&h, &h).abs() < 1e-15);
    }

    #[test]
    fn a_zero_moment_is_skipped_so_the_similarity_stays_finite() {
        let a = [0.2, 0.01, 0.0, 1e-3, 1e-3, 1e-3, 1e-3];
        let b = [0.2, 0.01, 1e-3, 1e-3, 1e-3, 1e-3, 0.0];
        let s = hu_similarity(&a, &b);
        assert!(s.is_finite() && s.abs() < 1e-15, "{s}");
        let all_zero = [0.0; 7];
        assert!(hu_similarity(&all_zero, &b).abs() < 1e-15);
        assert!(hu_similarity(&b, &all_zero).abs() < 1e-15);
    }

    #[test]
    fn a_known_pair_gives_the_hand_computed_similarity() {
        // m(A) = −1, −2, −3, −4 and m(B) = −2, −2, −4, +4 (h < 0 flips the sign):
        // S = 1/1 + 0/2 + 1/3 + 8/4.
        let a = [1e-1, 1e-2, 1e-3, 1e-4, 0.0, 0.0, 0.0];
        let b = [1e-2, 1e-2, 1e-4, -1e-4, 0.0, 0.0, 0.0];
        let s = hu_similarity(&a, &b);
        assert!((s - (1.0 + 1.0 / 3.0 + 2.0)).abs() < 1e-12, "{s}");
        // Eq. 1 divides by |mA|: the measure is not symmetric.
        let back = hu_similarity(&b, &a);
        assert!((back - (0.5 + 0.25 + 2.0)).abs() < 1e-12, "{back}");
    }

    #[test]
    fn a_moment_near_one_is_skipped_since_its_log_is_near_zero() {
        let a = [1.05, 1e-2, 0.0, 0.0, 0.0, 0.0, 0.0];
        let b = [0.9, 1e-2, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!(hu_similarity(&a, &b).abs() < 1e-15);
    }

    #[test]
    fn the_block_is_half_the_short_side_made_odd() {
        assert_eq!(block_size(Grid::new(1500, 2000, 4), 0.5), 187);
        assert_eq!(block_size(Grid::new(2000, 2000, 4), 0.5), 251);
        assert_eq!(block_size(Grid::new(4, 4, 1), 0.5), 3);
    }

    #[test]
    fn a_stable_blob_is_ink_and_a_moving_one_is_not() {
        // Left: a square the window saw in every frame. Right: a hand-like L of which only a
        // bar stayed put.
        let current = mask![
            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 1, 1, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 1, 1, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 1, 1, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 1, 1, 1, 1, 1, 0;
            0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 0;
            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
        ];
        let stable = mask![
            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 0, 0, 1, 1, 1, 0;
            0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 0;
            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
        ];
        let found = detect_ink(
            &to_mat(&current).unwrap(),
            &to_mat(&stable).unwrap(),
            &tiny(),
        )
        .unwrap();
        let want = mask![
            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0;
        ];
        assert_masks_eq(&from_mat(&found.mask).unwrap(), &want);
        assert_eq!(found.tried, 2);
    }

    #[test]
    fn nothing_stable_gives_an_empty_mask_that_says_why() {
        let current = mask![0, 0, 0, 0; 0, 1, 1, 0; 0, 1, 1, 0; 0, 0, 0, 0];
        let stable = GridMask::empty(grid_of(&current));
        let found = detect_ink(
            &to_mat(&current).unwrap(),
            &to_mat(&stable).unwrap(),
            &tiny(),
        )
        .unwrap();
        assert_eq!(from_mat(&found.mask).unwrap().count(), 0);
        assert!(found.why_empty().contains("overlaps the stable mask"));
    }

    #[test]
    fn stage_one_drops_an_empty_mask() {
        let mut s = KeyframeSelector::new(tiny());
        s.consider(7, mask![0, 0; 0, 0], "0 px: no ink-sized contour".into());
        assert_eq!(fates(&s), [(7, Some(DropStage::EmptyMask))]);
        assert_eq!(s.candidates[0].reason, "0 px: no ink-sized contour");
        let (_, keys) = s.finish();
        assert!(keys.is_empty());
    }

    #[test]
    fn stage_two_drops_a_mask_with_fewer_pixels_than_the_last_kept_one() {
        let mut s = KeyframeSelector::new(tiny());
        s.consider(1, mask![1, 1, 0; 1, 0, 0], String::new());
        // A hand covers one cell.
        s.consider(2, mask![1, 1, 0; 0, 0, 0], String::new());
        assert_eq!(s.candidates[1].dropped_by, Some(DropStage::FewerPixels));
        assert_eq!(s.candidates[1].reason, "2 px < 3 px of frame 1");
    }

    #[test]
    fn stage_three_drops_the_states_of_a_stroke_still_growing() {
        let mut s = KeyframeSelector::new(tiny());
        s.consider(1, mask![1, 0, 0, 0, 0; 0, 0, 0, 0, 0], String::new());
        s.consider(2, mask![1, 1, 1, 0, 0; 0, 0, 0, 0, 0], String::new());
        s.consider(3, mask![1, 1, 1, 1, 1; 0, 0, 0, 0, 0], String::new());
        let (c, keys) = s.finish();
        let stages: Vec<_> = c.iter().map(|c| c.dropped_by).collect();
        assert_eq!(
            stages,
            [
                Some(DropStage::Intermediate),
                Some(DropStage::Intermediate),
                None
            ]
        );
        assert_eq!(keys.iter().map(|k| k.frame).collect::<Vec<_>>(), [3]);
        assert!(
            c[0].reason.contains("still being painted"),
            "{}",
            c[0].reason
        );
    }

    #[test]
    fn stage_three_keeps_both_when_new_ink_appears_elsewhere_or_much_later() {
        let mut s = KeyframeSelector::new(tiny());
        s.consider(1, mask![1, 1, 0, 0, 0, 0, 0, 0], String::new());
        // Far from the first stroke: a new element.
        s.consider(2, mask![1, 1, 0, 0, 0, 0, 1, 1], String::new());
        // Growing from the first, but after a pause longer than `progression_gap`.
        s.consider(60, mask![1, 1, 1, 1, 1, 0, 1, 1], String::new());
        let (c, keys) = s.finish();
        assert!(c.iter().all(|c| c.dropped_by.is_none()), "{c:?}");
        assert_eq!(keys.len(), 3);
    }

    #[test]
    fn stage_four_drops_the_same_painting_uncovered_after_a_hover() {
        let painting = mask![1, 1, 0; 0, 1, 1; 0, 0, 1];
        let mut s = KeyframeSelector::new(tiny());
        s.consider(10, painting.clone(), String::new());
        s.consider(11, GridMask::empty(grid_of(&painting)), "hand".into());
        s.consider(80, painting, String::new());
        let (c, keys) = s.finish();
        assert_eq!(
            c.iter().map(|c| c.dropped_by).collect::<Vec<_>>(),
            [None, Some(DropStage::EmptyMask), Some(DropStage::Duplicate)]
        );
        assert!(c[2].reason.contains("keyframe 10"), "{}", c[2].reason);
        assert_eq!(keys.len(), 1);
    }

    #[test]
    fn a_one_cell_shift_is_a_near_duplicate() {
        let a = mask![1, 1, 0, 0, 0; 1, 1, 0, 0, 0; 0, 0, 0, 0, 0; 0, 0, 0, 0, 0];
        let b = mask![0, 1, 1, 0, 0; 0, 1, 1, 0, 0; 0, 0, 0, 0, 0; 0, 0, 0, 0, 0];
        assert!((tolerant_iou(&a, &b) - 1.0).abs() < 1e-12);
        let far = mask![0, 0, 0, 0, 0; 0, 0, 0, 0, 0; 0, 0, 0, 0, 0; 0, 0, 0, 1, 1];
        assert!(tolerant_iou(&a, &far) < 0.01);
    }

    /// The cells of a `w`×`h` grid within `half` cells of the line through (`cx`, `cy`) at
    /// `deg` degrees: a straight brush stroke.
    fn band(w: usize, h: usize, (cx, cy): (f64, f64), deg: f64, half: f64) -> GridMask {
        let (s, c) = deg.to_radians().sin_cos();
        GridMask {
            width: w,
            height: h,
            data: (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f64 - cx, (i / w) as f64 - cy);
                    if (x * s - y * c).abs() < half { 255 } else { 0 }
                })
                .collect(),
        }
    }

    fn pieces(m: &GridMask) -> usize {
        components(&to_mat(m).unwrap()).unwrap().1 - 1
    }

    #[test]
    fn gap_filling_joins_a_stroke_cut_by_an_older_one() {
        // Leaf-wide strokes (12 cells) as the usual grid sees them, crossed at three angles.
        for deg in [90.0, 60.0, 45.0] {
            let older = band(60, 50, (30.0, 25.0), deg, 6.0);
            let stroke = band(60, 50, (30.0, 25.0), 0.0, 6.0);
            let cut = stroke.minus(&older);
            assert_eq!(
                pieces(&cut),
                2,
                "{deg}°: the older stroke cuts it\n{}",
                cut.picture()
            );
            let filled = fill_gaps(&cut, &older, &PaperParams::default()).unwrap();
            assert_eq!(pieces(&filled), 1, "{deg}°: bridged\n{}", filled.picture());
            let lost = stroke.minus(&filled).count();
            let claimed = filled.minus(&stroke).count();
            assert!(
                lost * 10 < stroke.count() && claimed * 20 < stroke.count(),
                "{deg}°: {lost} cells of the stroke missed, {claimed} of older ink claimed\n{}",
                filled.picture()
            );
        }
    }

    #[test]
    fn older_ink_alongside_a_stroke_is_not_claimed() {
        let older = mask![
            1, 1, 1, 1, 1, 1, 1, 1;
            1, 1, 1, 1, 1, 1, 1, 1;
            0, 0, 0, 0, 0, 0, 0, 0;
            0, 0, 0, 0, 0, 0, 0, 0;
            0, 0, 0, 0, 0, 0, 0, 0;
        ];
        let new = mask![
            0, 0, 0, 0, 0, 0, 0, 0;
            0, 0, 0, 0, 0, 0, 0, 0;
            1, 1, 1, 1, 1, 1, 1, 1;
            1, 1, 1, 1, 1, 1, 1, 1;
            0, 0, 0, 0, 0, 0, 0, 0;
        ];
        assert_masks_eq(&fill_gaps(&new, &older, &tiny()).unwrap(), &new);
    }

    /// Two keyframes: a stroke at frame 10, then a second stroke touching its end, whose first
    /// ink showed at `second_first` and which is complete 8 frames later.
    fn two_strokes(second_first: u64, p: &PaperParams) -> Vec<GridElement> {
        let first = mask![1, 1, 1, 0, 0, 0; 0, 0, 0, 0, 0, 0; 0, 0, 0, 0, 0, 0];
        let both = mask![1, 1, 1, 1, 1, 1; 0, 0, 0, 0, 0, 0; 0, 0, 0, 0, 0, 0];
        let mut first_on = vec![u64::MAX; 18];
        first_on[..3].fill(8);
        first_on[3..6].fill(second_first);
        let keys = [
            Keyframe {
                frame: 10,
                mask: first,
            },
            Keyframe {
                frame: second_first + 8,
                mask: both,
            },
        ];
        extract_elements(grid_of(&keys[0].mask), &keys, &first_on, p)
            .unwrap()
            .1
    }

    #[test]
    fn touching_strokes_painted_right_after_each_other_are_one_element() {
        let e = two_strokes(22, &tiny());
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!((e[0].strokes, e[0].keyframe, e[0].first_frame), (2, 30, 8));
        assert_eq!(e[0].mask.count(), 6);
    }

    #[test]
    fn with_merge_off_touching_strokes_stay_two_elements() {
        let p = PaperParams {
            merge: false,
            ..tiny()
        };
        let e = two_strokes(22, &p);
        assert_eq!(
            e.iter()
                .map(|e| (e.strokes, e.keyframe, e.first_frame, e.mask.count()))
                .collect::<Vec<_>>(),
            [(1, 10, 8, 3), (1, 30, 22, 3)]
        );
    }

    #[test]
    fn touching_strokes_with_a_trip_to_the_dish_between_them_stay_two_elements() {
        let e = two_strokes(10 + tiny().merge_gap + 1, &tiny());
        assert_eq!(e.len(), 2, "{e:?}");
    }

    #[test]
    fn strokes_that_do_not_touch_are_not_merged() {
        let first = mask![1, 1, 0, 0, 0, 0];
        let both = mask![1, 1, 0, 0, 1, 1];
        let first_on = vec![5, 5, u64::MAX, u64::MAX, 12, 12];
        let keys = [
            Keyframe {
                frame: 10,
                mask: first,
            },
            Keyframe {
                frame: 14,
                mask: both,
            },
        ];
        let (_, e) = extract_elements(grid_of(&keys[0].mask), &keys, &first_on, &tiny()).unwrap();
        assert_eq!(e.iter().map(|e| e.strokes).collect::<Vec<_>>(), [1, 1]);
    }

    #[test]
    fn an_element_dates_from_when_most_of_its_ink_first_showed() {
        let m = mask![1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1];
        // One cell was once a shadow taken for ink at frame 2.
        let first_on = vec![2, 40, 40, 41, 41, 42, 42, 43, 43, 44, 44];
        assert_eq!(first_ink(&m, &first_on, 0.1), Some(40));
        assert_eq!(
            first_ink(&GridMask::empty(grid_of(&m)), &first_on, 0.1),
            None
        );
    }

    /// A grey frame of paper (220) with dark ink (40) on `ink`.
    fn frame(ink: &GridMask) -> Mat {
        to_mat(&GridMask {
            width: ink.width,
            height: ink.height,
            data: ink
                .data
                .iter()
                .map(|&v| if v == 0 { 220 } else { 40 })
                .collect(),
        })
        .unwrap()
    }

    fn square(grid: Grid, x0: usize, y0: usize, side: usize) -> GridMask {
        let mut m = GridMask::empty(grid);
        for y in y0..y0 + side {
            m.data[y * grid.width + x0..y * grid.width + x0 + side].fill(255);
        }
        m
    }

    #[test]
    fn a_blank_sheet_gives_empty_masks_and_no_elements() {
        let grid = Grid::new(48, 40, 1);
        let inside = square(grid, 0, 0, 40);
        let mut m = PaperMethod::new(grid, &inside, PaperParams::default());
        for i in 0..30 {
            m.push_mat(i, &frame(&GridMask::empty(grid))).unwrap();
        }
        let out = m.finish_stream().unwrap();
        assert_eq!(out.candidates.len(), 30);
        assert!(
            out.candidates
                .iter()
                .all(|c| c.dropped_by == Some(DropStage::EmptyMask))
        );
        assert!(out.elements.is_empty());
    }

    #[test]
    fn a_blot_painted_and_left_alone_is_one_element_from_its_keyframe() {
        let grid = Grid::new(48, 48, 1);
        let inside = GridMask {
            width: 48,
            height: 48,
            data: vec![255; 48 * 48],
        };
        let p = PaperParams {
            window: 3,
            ..PaperParams::default()
        };
        let mut m = PaperMethod::new(grid, &inside, p);
        let blot = square(grid, 20, 20, 6);
        for i in 0..40 {
            let ink = if i < 10 {
                GridMask::empty(grid)
            } else {
                blot.clone()
            };
            m.push_mat(i, &frame(&ink)).unwrap();
        }
        let out = m.finish_stream().unwrap();
        let kept: Vec<_> = out
            .candidates
            .iter()
            .filter(|c| c.dropped_by.is_none())
            .map(|c| c.frame)
            .collect();
        // The blot is stable once the window has seen it in all 3 frames.
        assert_eq!(kept, [12]);
        assert_eq!(out.elements.len(), 1);
        let e = &out.elements[0];
        assert_eq!((e.keyframe, e.first_frame, e.strokes), (12, 12, 1));
        assert_masks_eq(&e.mask, &blot);
    }

    #[test]
    fn a_frame_of_the_wrong_size_or_type_is_an_error_not_a_panic() {
        let grid = Grid::new(20, 20, 1);
        let inside = square(grid, 0, 0, 20);
        let mut m = PaperMethod::new(grid, &inside, PaperParams::default());
        assert!(m.push_mat(0, &Mat::default()).is_err());
        let small = frame(&GridMask::empty(Grid::new(10, 20, 1)));
        assert!(m.push_mat(1, &small).is_err());
        let colour =
            Mat::new_rows_cols_with_default(20, 20, core::CV_8UC3, Scalar::all(0.0)).unwrap();
        assert!(m.push_mat(2, &colour).is_err());
        assert!(m.finish_stream().unwrap().elements.is_empty());
    }
}
