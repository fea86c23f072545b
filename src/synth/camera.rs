//! What a real camera does to the picture after the scene is composited: the sheet's drift on
//! the table, the lens's barrel distortion, auto exposure and white balance lagging behind the
//! sleeve, mains flicker, and the blocking of cheap compression. Kept apart from the compositor
//! so the stage harness (which renders straight onto the paper grid) stays as fast as it was.

use opencv::core::{Mat, Scalar, Vector};
use opencv::prelude::*;

use super::cv::CvResult;
use super::preset::{CameraPlan, Plan};
use super::timeline::Timeline;
use crate::scene::{IDENTITY, Mat3, Point, apply, invert, mul};

/// Smoothstep: a slide starts and ends gently, as a dragged sheet does.
fn ease(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The sheet's drift at time `t` (seconds) as a homography of the camera's undistorted
/// pixels: the slides so far, each spread over the painting of its elements.
#[must_use]
pub fn drift_at(plan: &Plan, timeline: &Timeline, t: f64) -> Mat3 {
    if plan.camera.drift.is_empty() {
        return IDENTITY;
    }
    let (mut dx, mut dy, mut turn) = (0.0, 0.0, 0.0);
    for d in &plan.camera.drift {
        let spans: Vec<(f64, f64)> = timeline
            .stroke_times
            .iter()
            .zip(&timeline.stroke_element)
            .filter(|(_, e)| (d.element..d.element + d.elements.max(1)).contains(*e))
            .map(|(s, _)| *s)
            .collect();
        let (Some(first), Some(last)) = (spans.first(), spans.last()) else {
            continue;
        };
        let u = ease((t - first.0) / (last.1 - first.0).max(1e-6));
        dx += d.dx * u;
        dy += d.dy * u;
        turn += d.turn_deg * u;
    }
    let c = plan.poses[0].corners;
    let centre = (
        c.iter().map(|p| p.0).sum::<f64>() / 4.0,
        c.iter().map(|p| p.1).sum::<f64>() / 4.0,
    );
    let (s, co) = turn.to_radians().sin_cos();
    let to = [
        [1.0, 0.0, centre.0 + dx],
        [0.0, 1.0, centre.1 + dy],
        [0.0, 0.0, 1.0],
    ];
    let rot = [[co, -s, 0.0], [s, co, 0.0], [0.0, 0.0, 1.0]];
    let from = [
        [1.0, 0.0, -centre.0],
        [0.0, 1.0, -centre.1],
        [0.0, 0.0, 1.0],
    ];
    mul(&to, &mul(&rot, &from))
}

/// The camera's exposure as it follows the scene: a gain per channel (B, G, R) each frame.
pub struct AutoExposure {
    plan: Option<super::preset::Exposure>,
    /// +1 when the sleeve is darker than the scene (the camera brightens), −1 when lighter.
    sign: f64,
    gain: f64,
    last_t: Option<f64>,
}

/// A sleeve darker than this grey level makes the camera brighten the frame: the table and
/// the sheet together meter at about 150.
const SCENE_GREY: f64 = 128.0;

impl AutoExposure {
    #[must_use]
    pub fn new(plan: &Plan) -> Self {
        let s = plan.hand.sleeve;
        let grey = 0.114 * s[0] + 0.587 * s[1] + 0.299 * s[2];
        Self {
            plan: plan.camera.exposure.clone(),
            sign: if grey < SCENE_GREY { 1.0 } else { -1.0 },
            gain: 1.0,
            last_t: None,
        }
    }

    /// Whether there is anything to meter (no exposure plan: the gain is always 1).
    #[must_use]
    pub fn active(&self) -> bool {
        self.plan.is_some()
    }

    /// The per-channel gain at time `t` with `cover` (0–1) of the view under the sleeve.
    pub fn step(&mut self, t: f64, cover: f64) -> [f32; 3] {
        let Some(e) = &self.plan else {
            return [1.0; 3];
        };
        let target = 1.0 + self.sign * e.amount * (cover / e.full_cover.max(1e-6)).min(1.0);
        let dt = self.last_t.map_or(0.0, |l| t - l);
        self.last_t = Some(t);
        self.gain = if dt == 0.0 {
            target
        } else {
            self.gain + (target - self.gain) * (1.0 - (-dt / e.lag_s.max(1e-3)).exp())
        };
        let flicker = 1.0 + e.flicker * (std::f64::consts::TAU * e.flicker_hz * t).sin();
        let g = self.gain * flicker;
        // White balance swings with the exposure: warmer as the camera opens up.
        let wb = e.white_balance * (self.gain - 1.0);
        [g * (1.0 - wb), g, g * (1.0 + wb)].map(|v| v as f32)
    }
}

/// The camera's optics and encoder on each composited frame.
pub struct Optics {
    width: usize,
    height: usize,
    /// Per output pixel, where its light comes from in the undistorted image (x, y).
    undistorted: Option<Vec<(f32, f32)>>,
    jpeg_quality: Option<i32>,
    /// The remap tables and the drift they were built for.
    maps: Option<(Mat3, Mat, Mat)>,
}

impl Optics {
    #[must_use]
    pub fn new(camera: &CameraPlan) -> Self {
        let (w, h) = (camera.width, camera.height);
        let undistorted = camera.lens.map(|lens| {
            let size = (w as u32, h as u32);
            (0..w * h)
                .map(|i| {
                    let p = lens.undistort(
                        Point {
                            x: (i % w) as f64,
                            y: (i / w) as f64,
                        },
                        size,
                    );
                    (p.x as f32, p.y as f32)
                })
                .collect()
        });
        Self {
            width: w,
            height: h,
            undistorted,
            jpeg_quality: camera.jpeg_quality,
            maps: None,
        }
    }

    /// `frame` (the undistorted, undrifted scene) as the camera records it with the sheet
    /// drifted by `drift`.
    pub fn record(&mut self, frame: &Mat, drift: &Mat3) -> CvResult<Mat> {
        let seen = if self.undistorted.is_none() && *drift == IDENTITY {
            frame.try_clone()?
        } else {
            if self.maps.as_ref().is_none_or(|m| m.0 != *drift) {
                self.maps = Some(self.build(drift)?);
            }
            let (_, m1, m2) = self.maps.as_ref().expect("just built");
            let mut out = Mat::default();
            opencv::imgproc::remap(
                frame,
                &mut out,
                m1,
                m2,
                opencv::imgproc::INTER_LINEAR,
                opencv::core::BORDER_REPLICATE,
                Scalar::all(0.0),
            )?;
            out
        };
        let Some(q) = self.jpeg_quality else {
            return Ok(seen);
        };
        let params: Vector<i32> = [opencv::imgcodecs::IMWRITE_JPEG_QUALITY, q]
            .into_iter()
            .collect();
        let mut buf = Vector::<u8>::new();
        opencv::imgcodecs::imencode(".jpg", &seen, &mut buf, &params)?;
        opencv::imgcodecs::imdecode(&buf, opencv::imgcodecs::IMREAD_COLOR)
    }

    fn build(&self, drift: &Mat3) -> CvResult<(Mat3, Mat, Mat)> {
        let (w, h) = (self.width, self.height);
        let back = invert(drift).unwrap_or(IDENTITY);
        let mut xy = Mat::new_rows_cols_with_default(
            h as i32,
            w as i32,
            opencv::core::CV_32FC2,
            Scalar::all(0.0),
        )?;
        {
            let d: &mut [opencv::core::Vec2f] = xy.data_typed_mut()?;
            for (i, v) in d.iter_mut().enumerate() {
                let (x, y) = self
                    .undistorted
                    .as_ref()
                    .map_or(((i % w) as f32, (i / w) as f32), |u| u[i]);
                let p = apply(
                    &back,
                    Point {
                        x: f64::from(x),
                        y: f64::from(y),
                    },
                );
                *v = opencv::core::Vec2f::from([p.x as f32, p.y as f32]);
            }
        }
        let (m1, m2) = crate::pipeline::rectify::fixed_point_maps(&xy)?;
        Ok((*drift, m1, m2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::preset::plan;

    #[test]
    fn the_drift_holds_still_before_its_element_and_is_whole_after() {
        let p = plan("drift", 3).unwrap();
        let tl = Timeline::new(&p);
        assert_eq!(drift_at(&p, &tl, 0.0), IDENTITY);
        let end = drift_at(&p, &tl, tl.duration);
        let c = p.poses[0].corners[0];
        let moved = apply(&end, Point { x: c.0, y: c.1 });
        let d = moved.dist(Point { x: c.0, y: c.1 });
        assert!(d > 0.3 && d < 20.0 * p.camera.scale(), "{d}");
    }

    #[test]
    fn exposure_follows_the_sleeve_with_a_lag() {
        let p = plan("webcam", 2).unwrap();
        let mut ae = AutoExposure::new(&p);
        let e = p.camera.exposure.clone().unwrap();
        assert!((ae.step(0.0, 0.0)[1] - 1.0).abs() < 0.03);
        // The dark sleeve covers the view: a second later the gain is most of the way there.
        let mut g = 1.0;
        for k in 1..=30 {
            g = f64::from(ae.step(f64::from(k) / 30.0, 1.0)[1]);
        }
        let want = 1.0 + e.amount;
        assert!(g > 1.0 + 0.4 * e.amount && g < want + 0.03, "{g} vs {want}");
    }
}
