//! Renders the scan of the finished sheet — at its own resolution, slightly rotated on a
//! scanner bed with uneven margins and the scanner's tone curve — and the per-element truth
//! masks in the same pixel grid.

use opencv::core::{Mat, Scalar};
use opencv::prelude::*;

use super::cv::{self, CvResult};
use super::preset::{PAPER_MM, Plan};
use super::stroke::StrokeRaster;
use super::video::{mm_to_canvas, paper_corners_mm};
use crate::scene::{BoxPx, Mat3, Point, apply, invert, mul};

/// Ink density below which a pixel is not part of an element's truth mask.
pub const MASK_DENSITY: f32 = 0.05;

/// A binary mask at scan resolution.
pub struct Mask {
    pub bbox: BoxPx,
    /// 0 or 255, the whole scan, row-major.
    pub pixels: Vec<u8>,
}

/// What rendering the scan produced.
pub struct ScanRender {
    pub paper_to_scan: Mat3,
    pub corners: [Point; 4],
    pub image: Mat,
    pub masks: Vec<Mask>,
}

/// The canvas the scan is rendered from: the sheet at the scan's own px/mm.
#[must_use]
pub fn canvas_size(plan: &Plan) -> (usize, usize) {
    let k = plan.scan.px_per_mm;
    (
        (PAPER_MM.0 * k).round() as usize,
        (PAPER_MM.1 * k).round() as usize,
    )
}

/// Maps paper millimetres to scan pixels: scaled, rotated by the skew about the sheet's centre
/// (counter-clockwise as seen), and centred where the sheet lies on the bed.
#[must_use]
pub fn paper_to_scan(plan: &Plan) -> Mat3 {
    let s = &plan.scan;
    let (sn, cs) = s.skew_deg.to_radians().sin_cos();
    let k = s.px_per_mm;
    let (mx, my) = (PAPER_MM.0 / 2.0, PAPER_MM.1 / 2.0);
    let (a, b, c, d) = (k * cs, k * sn, -k * sn, k * cs);
    [
        [a, b, s.centre.0 - (a * mx + b * my)],
        [c, d, s.centre.1 - (c * mx + d * my)],
        [0.0, 0.0, 1.0],
    ]
}

/// Renders the scan and every element's mask. `element_of` gives each raster's element.
pub fn render(
    plan: &Plan,
    rasters: &[StrokeRaster],
    element_of: &[usize],
    elements: usize,
) -> CvResult<ScanRender> {
    let sp = &plan.scan;
    let (cw, ch) = canvas_size(plan);
    let k = sp.px_per_mm;
    // Per pixel and channel (B, G, R): the share of light the ink and paste let through.
    let mut trans = vec![[1f32; 3]; cw * ch];
    for r in rasters {
        for (x, y, d, _) in r.inked(0.0) {
            for (c, t) in trans[y * cw + x].iter_mut().zip(r.transmits(d)) {
                *c *= t;
            }
        }
    }
    let texture = super::paper::PaperTexture::new(&plan.paper, plan.texture_seed).canvas(k, cw, ch);
    let mut paper = vec![0u8; cw * ch * 3];
    for y in 0..ch {
        for x in 0..cw {
            let i = y * cw + x;
            let f = f64::from(texture[i]);
            for c in 0..3 {
                let lin = (sp.paper[c] / 255.0 * f) as f32 * trans[i][c];
                paper[i * 3 + c] = (lin.clamp(0.0, 1.0) * 255.0).round() as u8;
            }
        }
    }
    let p2s = paper_to_scan(plan);
    let canvas_to_scan = mul(
        &p2s,
        &invert(&mm_to_canvas(k)).expect("scale is invertible"),
    );
    let (w, h) = (sp.width as usize, sp.height as usize);
    let warped = cv::warp(
        &cv::from_bytes(cw, ch, 3, &paper)?,
        &canvas_to_scan,
        w,
        h,
        false,
    )?;
    let alpha = cv::warp(
        &cv::from_bytes(cw, ch, 1, &vec![255; cw * ch])?,
        &canvas_to_scan,
        w,
        h,
        false,
    )?;
    // The bed, with the sheet's edge casting a thin shadow down and to the right.
    let shifted = [[1.0, 0.0, 1.5], [0.0, 1.0, 2.0], [0.0, 0.0, 1.0]];
    let edge = cv::blur(&cv::warp(&alpha, &shifted, w, h, false)?, 1.2)?;
    let lut: Vec<u8> = (0..256)
        .map(|v| {
            let x = f64::from(v) / 255.0;
            (sp.black + (sp.white - sp.black) * x.powf(sp.gamma))
                .round()
                .clamp(0.0, 255.0) as u8
        })
        .collect();
    let mut image = cv::zeros(w, h, 3)?;
    opencv::core::set_rng_seed(plan.seed as i32 ^ 0x5CA2)?;
    let mut noise = Mat::new_rows_cols_with_default(
        h as i32,
        w as i32,
        opencv::core::CV_32FC1,
        Scalar::all(0.0),
    )?;
    opencv::core::randn(&mut noise, &Scalar::all(0.0), &Scalar::all(0.8))?;
    {
        let out = image.data_bytes_mut()?;
        let (pb, ab, eb) = (
            warped.data_bytes()?,
            alpha.data_bytes()?,
            edge.data_bytes()?,
        );
        let nz: &[f32] = noise.data_typed()?;
        let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
        let reach = cx.hypot(cy);
        for i in 0..w * h {
            let a = f32::from(ab[i]) / 255.0;
            let bed = 236.0 * (1.0 - 0.25 * f32::from(eb[i]) / 255.0);
            // The scanner's light falls off toward the corners, as the square of the distance.
            let r = ((i % w) as f32 - cx).hypot((i / w) as f32 - cy) / reach;
            let light = 1.0 - sp.vignette as f32 * r * r;
            for c in 0..3 {
                let v = (bed + (f32::from(pb[i * 3 + c]) - bed) * a) * light * sp.cast[c] as f32
                    + nz[i];
                out[i * 3 + c] = lut[v.round().clamp(0.0, 255.0) as usize];
            }
        }
    }

    let mut masks = Vec::with_capacity(elements);
    for e in 0..elements {
        // Warp the element's density, not a thresholded mask, so thin tips survive resampling
        // exactly as they do in the scan itself.
        let mut m = vec![0u8; cw * ch];
        for (r, _) in rasters.iter().zip(element_of).filter(|(_, el)| **el == e) {
            for (x, y, d, _) in r.inked(0.0) {
                let v = (d * 255.0).round() as u8;
                m[y * cw + x] = m[y * cw + x].max(v);
            }
        }
        let wm = cv::warp(
            &cv::from_bytes(cw, ch, 1, &m)?,
            &canvas_to_scan,
            w,
            h,
            false,
        )?;
        let cut = (MASK_DENSITY * 255.0).round() as u8;
        let pixels: Vec<u8> = wm
            .data_bytes()?
            .iter()
            .map(|&v| if v >= cut { 255 } else { 0 })
            .collect();
        masks.push(Mask {
            bbox: bbox(&pixels, w),
            pixels,
        });
    }
    let corners = paper_corners_mm().map(|(x, y)| apply(&p2s, Point { x, y }));
    Ok(ScanRender {
        paper_to_scan: p2s,
        corners,
        image,
        masks,
    })
}

/// Writes the upright scan `image` as `plan` stores it: turned on the bed, in its format.
pub fn write(
    path: &std::path::Path,
    image: &Mat,
    plan: &super::preset::ScanPlan,
) -> CvResult<bool> {
    use super::preset::ScanFile;
    let mut turned = image.clone();
    for _ in 0..plan.turns % 4 {
        let mut t = Mat::default();
        opencv::core::rotate(&turned, &mut t, opencv::core::ROTATE_90_COUNTERCLOCKWISE)?;
        turned = t;
    }
    let (img, params): (Mat, Vec<i32>) = match plan.file {
        ScanFile::Png | ScanFile::Tiff8 => (turned, Vec::new()),
        ScanFile::Jpeg(q) => (
            turned,
            vec![opencv::imgcodecs::IMWRITE_JPEG_QUALITY, i32::from(q)],
        ),
        ScanFile::Tiff16 => {
            // 16 bits a channel, as a scanner's "48-bit colour" writes them.
            let mut wide = Mat::default();
            turned.convert_to(&mut wide, opencv::core::CV_16UC3, 257.0, 0.0)?;
            (wide, Vec::new())
        }
    };
    opencv::imgcodecs::imwrite(path, &img, &params.into_iter().collect())
}

/// The bounding box of a mask's nonzero pixels (empty box at the origin when there are none).
#[must_use]
pub fn bbox(pixels: &[u8], width: usize) -> BoxPx {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for (i, _) in pixels.iter().enumerate().filter(|(_, v)| **v != 0) {
        let (x, y) = (i % width, i / width);
        x0 = x0.min(x);
        y0 = y0.min(y);
        x1 = x1.max(x);
        y1 = y1.max(y);
    }
    if x0 == usize::MAX {
        return BoxPx {
            x: 0,
            y: 0,
            width: 0,
            height: 0,
        };
    }
    BoxPx {
        x: x0 as u32,
        y: y0 as u32,
        width: (x1 - x0 + 1) as u32,
        height: (y1 - y0 + 1) as u32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bbox_spans_the_nonzero_pixels() {
        let mut px = vec![0u8; 5 * 4];
        px[6] = 255; // (1, 1)
        px[13] = 255; // (3, 2)
        assert_eq!(
            bbox(&px, 5),
            BoxPx {
                x: 1,
                y: 1,
                width: 3,
                height: 2
            }
        );
        assert_eq!(bbox(&[0; 4], 2).width, 0);
    }

    #[test]
    fn the_sheet_centre_lands_on_the_scan_centre_whatever_the_skew() {
        let mut plan = crate::synth::preset::plan("skewed-scan", 1).unwrap();
        plan.scan.skew_deg = 3.5;
        let m = paper_to_scan(&plan);
        let c = apply(&m, Point { x: 150.0, y: 200.0 });
        assert!((c.x - plan.scan.centre.0).abs() < 1e-9 && (c.y - plan.scan.centre.1).abs() < 1e-9);
        // Counter-clockwise as seen: the top edge rises to the right (y decreases).
        let tl = apply(&m, Point { x: 0.0, y: 0.0 });
        let tr = apply(&m, Point { x: 300.0, y: 0.0 });
        assert!(tr.y < tl.y);
    }
}
