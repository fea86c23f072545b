//! The paper's literal method (`pipeline::paper`) on synthetic captures: the baseline the
//! default method is compared with. Frames are rectified with the truth's own homographies so
//! only the method is measured; the figures are printed for the comparison table and asserted
//! as lower bounds it reaches with margin.

use std::path::Path;

use opencv::core::{Mat, Point, Scalar, Size, Vector};
use opencv::prelude::*;
use sumie::pipeline::grid::{Grid, GridMask};
use sumie::pipeline::paper::{PaperMethod, PaperOutcome, PaperParams};
use sumie::scene::{DropStage, apply, invert, mul};
use sumie::synth::truth::Truth;

use crate::common::{capture, read_truth};

/// Scan pixels per grid cell, as the pipeline uses.
const SCALE: usize = 4;

/// Decodes `dir`'s video, rectifies each grey frame into `grid` with the truth homography of the
/// segment it lies in, and pushes it through the paper's method.
fn run(dir: &Path, truth: &Truth, grid: Grid) -> PaperOutcome {
    let inside = paper_mask(truth, grid);
    let mut method = PaperMethod::new(grid, &inside, PaperParams::default());
    let video = dir.join(&truth.video.file);
    let mut cap = opencv::videoio::VideoCapture::from_file(
        video.to_str().expect("temp paths are UTF-8"),
        opencv::videoio::CAP_ANY,
    )
    .expect("OpenCV opens the capture");
    let (mut bgr, mut grey) = (Mat::default(), Mat::default());
    let mut index = 0u64;
    while cap.read(&mut bgr).expect("the capture decodes") {
        opencv::imgproc::cvt_color_def(&bgr, &mut grey, opencv::imgproc::COLOR_BGR2GRAY)
            .expect("BGR converts to grey");
        let segment = truth
            .segment_at(index)
            .expect("the truth covers every frame");
        let frame_to_scan = invert(&segment.scan_to_frame).expect("a homography inverts");
        let frame_to_grid = mul(&grid.from_scan(), &frame_to_scan);
        let mut rectified = Mat::default();
        opencv::imgproc::warp_perspective(
            &grey,
            &mut rectified,
            &Mat::from_slice_2d(&frame_to_grid).expect("a 3×3 Mat"),
            Size::new(grid.width as i32, grid.height as i32),
            opencv::imgproc::INTER_LINEAR,
            opencv::core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .expect("the frame warps");
        method
            .push_mat(index, &rectified)
            .expect("a rectified frame is accepted");
        index += 1;
    }
    assert_eq!(index, truth.video.frames, "every frame decodes");
    method.finish_stream().expect("the method finishes")
}

/// The sheet's quadrilateral from the truth, mapped into the grid and filled.
fn paper_mask(truth: &Truth, grid: Grid) -> GridMask {
    let to_grid = grid.from_scan();
    let corners: Vector<Point> = truth
        .paper
        .corners_scan
        .iter()
        .map(|&c| {
            let p = apply(&to_grid, c);
            Point::new(p.x.round() as i32, p.y.round() as i32)
        })
        .collect();
    let mut m = Mat::new_rows_cols_with_default(
        grid.height as i32,
        grid.width as i32,
        opencv::core::CV_8UC1,
        Scalar::all(0.0),
    )
    .expect("a grid-sized Mat");
    opencv::imgproc::fill_convex_poly(
        &mut m,
        &corners,
        Scalar::all(255.0),
        opencv::imgproc::LINE_8,
        0,
    )
    .expect("the sheet fills");
    GridMask {
        width: grid.width,
        height: grid.height,
        data: m.data_bytes().expect("a new Mat is continuous").to_vec(),
    }
}

/// Each truth element's scan mask on the grid: a cell is on when at least half of the scan
/// pixels it covers are on.
fn truth_masks(dir: &Path, truth: &Truth, grid: Grid) -> Vec<GridMask> {
    truth
        .elements
        .iter()
        .map(|e| {
            let img = image::open(dir.join(&e.mask))
                .expect("the truth mask opens")
                .to_luma8();
            assert_eq!(
                (
                    (img.width() as usize).div_ceil(SCALE),
                    (img.height() as usize).div_ceil(SCALE)
                ),
                (grid.width, grid.height),
                "{} is scan-sized",
                e.mask
            );
            let (mut on, mut all) = (vec![0u32; grid.len()], vec![0u32; grid.len()]);
            for (x, y, p) in img.enumerate_pixels() {
                let c = (y as usize / SCALE) * grid.width + x as usize / SCALE;
                all[c] += 1;
                on[c] += u32::from(p[0] > 0);
            }
            GridMask {
                width: grid.width,
                height: grid.height,
                data: on
                    .iter()
                    .zip(&all)
                    .map(|(&o, &a)| if a > 0 && 2 * o >= a { 255 } else { 0 })
                    .collect(),
            }
        })
        .collect()
}

fn iou(a: &GridMask, b: &GridMask) -> f64 {
    let (mut both, mut either) = (0usize, 0usize);
    for (&x, &y) in a.data.iter().zip(&b.data) {
        both += usize::from(x != 0 && y != 0);
        either += usize::from(x != 0 || y != 0);
    }
    if either == 0 {
        0.0
    } else {
        both as f64 / either as f64
    }
}

/// How the method did on one capture.
struct Figures {
    /// Truth elements matched with IoU ≥ 0.5, over all truth elements.
    recall: f64,
    /// Elements matched with IoU ≥ 0.5, over all elements found.
    precision: f64,
    /// Over truth elements, the IoU of its match (0 when unmatched).
    mean_iou: f64,
    /// Over matches with IoU ≥ 0.5, the share whose keyframe lies in the truth's window.
    in_window: f64,
}

/// Matches elements to truth elements one to one, greedily by best IoU, and measures.
fn measure(label: &str, truth: &Truth, masks: &[GridMask], out: &PaperOutcome) -> Figures {
    let mut pairs = Vec::new();
    for (i, e) in out.elements.iter().enumerate() {
        for (j, t) in masks.iter().enumerate() {
            let v = iou(&e.mask, t);
            if v > 0.0 {
                pairs.push((v, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut used_e, mut used_t) = (vec![false; out.elements.len()], vec![false; masks.len()]);
    let mut matches = Vec::new();
    for (v, i, j) in pairs {
        if !used_e[i] && !used_t[j] {
            used_e[i] = true;
            used_t[j] = true;
            matches.push((v, i, j));
        }
    }
    matches.sort_by_key(|m| m.2);
    for &(v, i, j) in &matches {
        let (e, t) = (&out.elements[i], &truth.elements[j]);
        eprintln!(
            "paper {label}: truth {j} ({}, {} strokes, keyframe window {}..={}) ~ element {i} ({} strokes, keyframe {}, first ink {}): IoU {v:.3}",
            t.kind,
            t.strokes,
            t.keyframe_window.first,
            t.keyframe_window.last,
            e.strokes,
            e.keyframe,
            e.first_frame
        );
    }
    let good: Vec<_> = matches.iter().filter(|m| m.0 >= 0.5).collect();
    let in_window = good
        .iter()
        .filter(|m| {
            truth.elements[m.2]
                .keyframe_window
                .contains(out.elements[m.1].keyframe)
        })
        .count();
    Figures {
        recall: good.len() as f64 / masks.len().max(1) as f64,
        precision: good.len() as f64 / out.elements.len().max(1) as f64,
        mean_iou: matches.iter().map(|m| m.0).sum::<f64>() / masks.len().max(1) as f64,
        in_window: in_window as f64 / good.len().max(1) as f64,
    }
}

/// What any run must satisfy, however well it matches the truth.
fn assert_sane(label: &str, truth: &Truth, grid: Grid, out: &PaperOutcome) {
    let frames: Vec<u64> = out.candidates.iter().map(|c| c.frame).collect();
    assert_eq!(
        frames,
        (0..truth.video.frames).collect::<Vec<_>>(),
        "{label}: one candidate per frame, in order"
    );
    for c in &out.candidates {
        assert!(
            !c.reason.is_empty(),
            "{label}: frame {} has no reason",
            c.frame
        );
        assert_eq!(
            c.pixels == 0,
            c.dropped_by == Some(DropStage::EmptyMask),
            "{label}: frame {} ({} px) {:?}",
            c.frame,
            c.pixels,
            c.dropped_by
        );
    }
    let kept: Vec<u64> = out
        .candidates
        .iter()
        .filter(|c| c.dropped_by.is_none())
        .map(|c| c.frame)
        .collect();
    for e in &out.elements {
        assert_eq!((e.mask.width, e.mask.height), (grid.width, grid.height));
        assert!(e.mask.count() > 0, "{label}: an empty element");
        assert!(
            kept.contains(&e.keyframe),
            "{label}: keyframe {} was not kept",
            e.keyframe
        );
        assert!(
            e.first_frame <= e.keyframe,
            "{label}: ink after its keyframe"
        );
        assert!(
            (1..=2).contains(&e.strokes),
            "{label}: {} strokes",
            e.strokes
        );
    }
    assert!(
        out.elements
            .windows(2)
            .all(|w| w[0].first_frame <= w[1].first_frame),
        "{label}: elements are in painting order"
    );
}

/// Runs one capture, checks its sanity, and prints its figures for the comparison table.
fn figures(preset: &str, seed: u64) -> Figures {
    let dir = capture(preset, seed);
    let truth = read_truth(&dir);
    let grid = Grid::new(truth.scan.width as usize, truth.scan.height as usize, SCALE);
    let label = format!("{preset} seed {seed}");
    let started = std::time::Instant::now();
    let out = run(&dir, &truth, grid);
    let secs = started.elapsed().as_secs_f64();
    assert_sane(&label, &truth, grid, &out);
    let stages = [
        None,
        Some(DropStage::EmptyMask),
        Some(DropStage::FewerPixels),
        Some(DropStage::Intermediate),
        Some(DropStage::Duplicate),
    ]
    .map(|s| out.candidates.iter().filter(|c| c.dropped_by == s).count());
    let f = measure(&label, &truth, &truth_masks(&dir, &truth, grid), &out);
    eprintln!(
        "paper {label}: {} truth elements, {} found ({} merged); recall {:.2}, precision {:.2}, mean IoU {:.3}, keyframe in window {:.2}; candidates kept/empty/fewer/intermediate/duplicate {stages:?}; {secs:.1} s for {} frames",
        truth.elements.len(),
        out.elements.len(),
        out.elements.iter().filter(|e| e.strokes > 1).count(),
        f.recall,
        f.precision,
        f.mean_iou,
        f.in_window,
        truth.video.frames
    );
    f
}

#[test]
fn paper_method_finds_most_orchid_leaves_as_a_baseline() {
    let f = figures("orchid", 1);
    // Measured: recall 0.80, precision 0.89, mean IoU 0.73, keyframe in window 1.00. Leaves
    // painted over older ones (most of the leaf hidden) are its known losses.
    assert!(f.recall >= 0.6, "recall {:.2}", f.recall);
    assert!(f.precision >= 0.6, "precision {:.2}", f.precision);
    assert!(f.mean_iou >= 0.55, "mean IoU {:.3}", f.mean_iou);
    assert!(f.in_window >= 0.75, "keyframe in window {:.2}", f.in_window);
}

#[test]
fn paper_method_stays_sane_across_a_camera_bump() {
    let f = figures("bump", 1);
    // Measured: recall 0.71, precision 0.83, mean IoU 0.59, keyframe in window 0.80.
    assert!(f.recall >= 0.4, "recall {:.2}", f.recall);
    assert!(f.precision >= 0.5, "precision {:.2}", f.precision);
    assert!(f.mean_iou >= 0.4, "mean IoU {:.3}", f.mean_iou);
    assert!(f.in_window >= 0.6, "keyframe in window {:.2}", f.in_window);
}
