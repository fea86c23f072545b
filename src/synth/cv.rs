//! The few OpenCV conversions the generator needs, so the rest of `synth` reads as image maths
//! over plain buffers. `Mat` never leaves `synth/`.

use opencv::core::{CV_8UC1, CV_8UC3, Mat, Point2f, Scalar, Size, Vector};
use opencv::prelude::*;

use crate::scene::Mat3;

pub type CvResult<T> = opencv::Result<T>;

/// A homography as an OpenCV 3×3 `f64` matrix.
pub fn to_cv(m: &Mat3) -> CvResult<Mat> {
    Mat::from_slice_2d(m)
}

/// The homography mapping four points onto four others.
pub fn homography(src: [(f64, f64); 4], dst: [(f64, f64); 4]) -> CvResult<Mat3> {
    let pts = |p: [(f64, f64); 4]| -> Vector<Point2f> {
        p.iter()
            .map(|&(x, y)| Point2f::new(x as f32, y as f32))
            .collect()
    };
    let h =
        opencv::imgproc::get_perspective_transform(&pts(src), &pts(dst), opencv::core::DECOMP_LU)?;
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = *h.at_2d::<f64>(i as i32, j as i32)?;
        }
    }
    Ok(out)
}

/// A zeroed 8-bit image with `channels` channels (1 or 3).
pub fn zeros(width: usize, height: usize, channels: usize) -> CvResult<Mat> {
    let t = if channels == 1 { CV_8UC1 } else { CV_8UC3 };
    Mat::new_rows_cols_with_default(height as i32, width as i32, t, Scalar::all(0.0))
}

/// An 8-bit image holding a copy of `data` (row-major, `channels` interleaved).
pub fn from_bytes(width: usize, height: usize, channels: usize, data: &[u8]) -> CvResult<Mat> {
    let mut m = zeros(width, height, channels)?;
    m.data_bytes_mut()?.copy_from_slice(data);
    Ok(m)
}

/// `src` warped by the homography `h` (source pixels to destination pixels) into `size`.
pub fn warp(src: &Mat, h: &Mat3, width: usize, height: usize, nearest: bool) -> CvResult<Mat> {
    let mut dst = Mat::default();
    let interp = if nearest {
        opencv::imgproc::INTER_NEAREST
    } else {
        opencv::imgproc::INTER_LINEAR
    };
    opencv::imgproc::warp_perspective(
        src,
        &mut dst,
        &to_cv(h)?,
        Size::new(width as i32, height as i32),
        interp,
        opencv::core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(dst)
}

/// Gaussian blur with standard deviation `sigma` pixels.
pub fn blur(src: &Mat, sigma: f64) -> CvResult<Mat> {
    let mut dst = Mat::default();
    opencv::imgproc::gaussian_blur(
        src,
        &mut dst,
        Size::new(0, 0),
        sigma,
        sigma,
        opencv::core::BORDER_REPLICATE,
    )?;
    Ok(dst)
}

/// Writes an image with OpenCV's encoder chosen by extension.
pub fn write_image(path: &std::path::Path, img: &Mat) -> CvResult<bool> {
    let params: Vector<i32> = [opencv::imgcodecs::IMWRITE_JPEG_QUALITY, 92]
        .into_iter()
        .collect();
    opencv::imgcodecs::imwrite(path, img, &params)
}
