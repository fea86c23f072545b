//! Frames to the paper grid: each registered frame warped into the grid (the scan's pixels at
//! about the video's resolution), through the camera's lens when it has one, with its local
//! paper light, ready for an ink method. All of the main loop's `Mat` handling is here.

use opencv::core::{Mat, Scalar};
use opencv::prelude::*;

use super::PipelineError;
use super::grid::Grid;
use super::ink::{GridFrame, Light, LightParams};
use super::track::Registered;
use crate::scene::{Lens, Mat3, Point, apply, invert, mul};

/// Rectifies frames into one grid.
pub struct Rectifier {
    grid: Grid,
    /// Registration maps undistorted pixels; the warp bends them back through this lens.
    lens: Option<Lens>,
    light: Light,
    /// The current warp as remap tables, with the frame→grid homography they were built for.
    maps: Option<(Mat3, Mat, Mat)>,
    /// Per segment, the homography its frames were rectified with and its last frame.
    finals: Vec<Option<(Mat3, Mat)>>,
}

impl Rectifier {
    #[must_use]
    pub fn new(grid: Grid, light: LightParams, lens: Option<Lens>) -> Self {
        Self {
            grid,
            lens,
            light: Light::new(grid, light),
            maps: None,
            finals: Vec::new(),
        }
    }

    /// `r` on the grid.
    pub fn rectify(&mut self, r: &Registered) -> Result<GridFrame, PipelineError> {
        let cv = |what| move |e| PipelineError::cv(what, e);
        let to_grid = mul(&self.grid.from_scan(), &r.frame_to_scan);
        // The warp's per-pixel source coordinates change only with the registration: compute
        // them once as fixed-point maps and remap every frame.
        if self.maps.as_ref().is_none_or(|m| m.0 != to_grid) {
            let size = (r.frame.cols() as u32, r.frame.rows() as u32);
            self.maps = Some(
                warp_maps(&to_grid, self.grid, self.lens.map(|l| (l, size)))
                    .map_err(cv("building the warp"))?,
            );
        }
        let (_, m1, m2) = self.maps.as_ref().expect("maps were just built");
        let mut rect = Mat::default();
        opencv::imgproc::remap(
            &r.frame,
            &mut rect,
            m1,
            m2,
            opencv::imgproc::INTER_LINEAR,
            opencv::core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .map_err(cv("rectifying a frame"))?;
        let grey = rect.data_bytes().map_err(cv("reading a frame"))?.to_vec();
        let frame = self.light.frame(r.index, grey)?;
        // Keep each segment's last frame: its painted features overconstrain the corners.
        if self.finals.len() <= r.segment {
            self.finals.resize_with(r.segment + 1, || None);
        }
        self.finals[r.segment] = Some((to_grid, rect));
        Ok(frame)
    }

    /// Per segment, the frame→grid homography and the last frame rectified with it.
    #[must_use]
    pub fn finals(self) -> Vec<Option<(Mat3, Mat)>> {
        self.finals
    }
}

/// Remap tables for warping a frame into the grid with `to_grid` (frame px → grid px), seen
/// through a lens (and the frame's size) when there is one.
fn warp_maps(
    to_grid: &Mat3,
    grid: Grid,
    lens: Option<(Lens, (u32, u32))>,
) -> opencv::Result<(Mat3, Mat, Mat)> {
    let inv = invert(to_grid).unwrap_or(crate::scene::IDENTITY);
    let (w, h) = (grid.width, grid.height);
    let mut xy = Mat::new_rows_cols_with_default(
        h as i32,
        w as i32,
        opencv::core::CV_32FC2,
        Scalar::all(0.0),
    )?;
    {
        let d: &mut [opencv::core::Vec2f] = xy.data_typed_mut()?;
        for y in 0..h {
            for x in 0..w {
                let mut p = apply(
                    &inv,
                    Point {
                        x: x as f64,
                        y: y as f64,
                    },
                );
                if let Some((l, size)) = lens {
                    p = l.distort(p, size);
                }
                d[y * w + x] = opencv::core::Vec2f::from([p.x as f32, p.y as f32]);
            }
        }
    }
    let (m1, m2) = fixed_point_maps(&xy)?;
    Ok((*to_grid, m1, m2))
}

/// A float `remap` map (`CV_32FC2`, x and y per pixel) as OpenCV's faster fixed-point pair.
pub fn fixed_point_maps(xy: &Mat) -> opencv::Result<(Mat, Mat)> {
    let (mut m1, mut m2) = (Mat::default(), Mat::default());
    opencv::imgproc::convert_maps(
        xy,
        &opencv::core::no_array(),
        &mut m1,
        &mut m2,
        opencv::core::CV_16SC2,
        false,
    )?;
    Ok((m1, m2))
}
