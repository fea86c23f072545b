//! Figures the review measures on the pictures it was handed: how well a registration lays the
//! scan's ink over the frame (the agreement shown while nudging corners), and the brightness of
//! bare paper that "dark" is judged against. Pure: pictures in, numbers out.

use image::RgbaImage;

use super::ink::Ink;
use super::{RegistrationEdit, Review, derive};
use crate::scene::{Mat3, Point, apply, invert};

/// A frame pixel is ink when it is darker than this share of the paper's brightness (the ink
/// overlay and the agreement figure use the same rule, so what is red is what counts).
pub const DARK: f64 = 0.72;

/// How many of the scan's ink points the agreement figure looks at, at most.
const POINTS: usize = 4000;

/// Perceived brightness, 0..=255.
#[must_use]
pub fn luma(c: [u8; 3]) -> f64 {
    0.299 * f64::from(c[0]) + 0.587 * f64::from(c[1]) + 0.114 * f64::from(c[2])
}

/// The brightness at `p`, interpolated between the four nearest pixels (so a tenth of a pixel
/// moves it), or `None` outside the image.
#[must_use]
pub fn luma_at(img: &RgbaImage, p: Point) -> Option<f64> {
    let (w, h) = (f64::from(img.width()), f64::from(img.height()));
    if !(p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0) {
        return None;
    }
    let (x0, y0) = (p.x.floor(), p.y.floor());
    let (fx, fy) = (p.x - x0, p.y - y0);
    let at = |x: f64, y: f64| {
        let px = img
            .get_pixel(x.min(w - 1.0) as u32, y.min(h - 1.0) as u32)
            .0;
        luma([px[0], px[1], px[2]])
    };
    let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1.0, y0) * fx;
    let bottom = at(x0, y0 + 1.0) * (1.0 - fx) + at(x0 + 1.0, y0 + 1.0) * fx;
    Some(top * (1.0 - fy) + bottom * fy)
}

/// The upper quartile of `levels`: bare paper dominates a sumi-e sheet.
#[must_use]
pub fn paper_level(mut levels: Vec<f64>) -> Option<f64> {
    if levels.is_empty() {
        return None;
    }
    levels.sort_by(f64::total_cmp);
    Some(levels[levels.len() * 3 / 4])
}

/// What the agreement figure is measured on.
pub struct Agreement<'a> {
    pub frame: &'a RgbaImage,
    /// The scan, scaled by `scan_scale` (its pixels per scan pixel).
    pub scan: &'a RgbaImage,
    pub scan_scale: f64,
    /// The sheet's corners in the scan.
    pub sheet: [Point; 4],
    /// Only ink that had arrived by `frame_index` counts, when the arrival map is known.
    pub ink: Option<&'a Ink>,
    pub frame_index: u64,
}

impl Agreement<'_> {
    /// The share of the scan's ink (that had arrived by the frame) which is dark in the frame
    /// when `frame_to_scan` lays the scan over it; `None` when there is nothing to measure.
    #[must_use]
    pub fn share(&self, frame_to_scan: &Mat3) -> Option<f64> {
        let back = invert(frame_to_scan)?;
        let paper = self.frame_paper(&back)?;
        let (mut seen, mut dark) = (0usize, 0usize);
        for p in self.scan_ink() {
            if let Some(l) = luma_at(self.frame, apply(&back, p)) {
                seen += 1;
                if l < paper * DARK {
                    dark += 1;
                }
            }
        }
        (seen > 0).then(|| dark as f64 / seen as f64)
    }

    /// Bare paper's brightness in the frame, sampled over the sheet as `back` places it.
    fn frame_paper(&self, back: &Mat3) -> Option<f64> {
        let [a, b, c, d] = self.sheet;
        let mut levels = Vec::with_capacity(1600);
        for j in 0..40 {
            for i in 0..40 {
                let (u, v) = ((f64::from(i) + 0.5) / 40.0, (f64::from(j) + 0.5) / 40.0);
                let top = lerp(a, b, u);
                let bottom = lerp(d, c, u);
                if let Some(l) = luma_at(self.frame, apply(back, lerp(top, bottom, v))) {
                    levels.push(l);
                }
            }
        }
        paper_level(levels)
    }

    /// Up to [`POINTS`] of the scan's clearly dark pixels, in scan pixels, in a fixed order.
    fn scan_ink(&self) -> Vec<Point> {
        let (w, h) = (self.scan.width(), self.scan.height());
        let step = ((f64::from(w) * f64::from(h) / 40_000.0).sqrt().floor() as u32).max(1);
        let mut levels = Vec::new();
        for y in (0..h).step_by(step as usize) {
            for x in (0..w).step_by(step as usize) {
                let c = self.scan.get_pixel(x, y).0;
                levels.push((x, y, luma([c[0], c[1], c[2]])));
            }
        }
        let Some(paper) = paper_level(levels.iter().map(|l| l.2).collect()) else {
            return Vec::new();
        };
        let s = self.scan_scale.max(1e-9);
        let mut pts: Vec<Point> = levels
            .into_iter()
            .filter(|l| l.2 < paper * DARK)
            .map(|(x, y, _)| Point {
                x: f64::from(x) / s,
                y: f64::from(y) / s,
            })
            .filter(|p| {
                self.ink.is_none_or(|ink| {
                    ink.cell_at(*p)
                        .and_then(|c| ink.arrived(c))
                        .is_some_and(|f| f <= self.frame_index)
                })
            })
            .collect();
        if pts.len() > POINTS {
            let keep = pts.len().div_ceil(POINTS);
            pts = pts.into_iter().step_by(keep).collect();
        }
        pts
    }
}

/// The agreement of `frame_to_scan` on the review's current frame and scan, if both are there.
#[must_use]
pub fn agreement(r: &Review, frame_to_scan: &Mat3) -> Option<f64> {
    let (Some((f, frame)), Some(scan)) = (&r.pictures.frame, &r.pictures.scan) else {
        return None;
    };
    Agreement {
        frame,
        scan,
        scan_scale: r.pictures.scan_scale,
        sheet: r.session.proposal.scan_sheet,
        ink: r.ink.as_deref(),
        frame_index: *f,
    }
    .share(frame_to_scan)
}

/// "agreement 93.4 % → 95.1 %": before the edit and now, for the status and the magnifier.
#[must_use]
pub fn agreement_text(r: &Review, e: &RegistrationEdit) -> String {
    let now = derive::from_corners(&r.session, &e.corners);
    if r.pictures.frame.is_none() || r.pictures.scan.is_none() {
        return "agreement: waiting for the frame and the scan".into();
    }
    match (agreement(r, &e.before), now.and_then(|h| agreement(r, &h))) {
        (Some(a), Some(b)) => format!("agreement {:.1} % → {:.1} %", a * 100.0, b * 100.0),
        _ => "agreement: no ink had arrived by this frame; measure on a later one".into(),
    }
}

fn lerp(a: Point, b: Point, t: f64) -> Point {
    Point {
        x: a.x + (b.x - a.x) * t,
        y: a.y + (b.y - a.y) * t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::IDENTITY;

    /// A white 60×60 sheet with a dark 4-px-wide bar at x = 28..32, as frame and scan alike.
    fn bar() -> RgbaImage {
        RgbaImage::from_fn(60, 60, |x, _| {
            if (28..32).contains(&x) {
                image::Rgba([20, 20, 20, 255])
            } else {
                image::Rgba([235, 235, 230, 255])
            }
        })
    }

    fn sheet() -> [Point; 4] {
        [(0.0, 0.0), (59.0, 0.0), (59.0, 59.0), (0.0, 59.0)].map(|(x, y)| Point { x, y })
    }

    #[test]
    fn the_right_registration_agrees_and_a_shifted_one_agrees_less() {
        let (frame, scan) = (bar(), bar());
        let m = Agreement {
            frame: &frame,
            scan: &scan,
            scan_scale: 1.0,
            sheet: sheet(),
            ink: None,
            frame_index: 0,
        };
        let right = m.share(&IDENTITY).unwrap();
        assert!(right > 0.99, "{right}");
        let mut shifted = IDENTITY;
        shifted[0][2] = 2.0;
        let off = m.share(&shifted).unwrap();
        assert!(off < right - 0.3, "{off} vs {right}");
        let mut tenth = IDENTITY;
        tenth[0][2] = 1.5;
        let near = m.share(&tenth).unwrap();
        assert!(
            near > off,
            "half a pixel closer agrees more: {near} vs {off}"
        );
    }

    #[test]
    fn brightness_is_interpolated_between_pixels() {
        let img = RgbaImage::from_fn(2, 1, |x, _| {
            let v = if x == 0 { 0 } else { 200 };
            image::Rgba([v, v, v, 255])
        });
        let l = luma_at(&img, Point { x: 0.25, y: 0.0 }).unwrap();
        assert!((l - 50.0).abs() < 1e-6, "{l}");
        assert_eq!(luma_at(&img, Point { x: 1.5, y: 0.0 }), None);
    }
}
