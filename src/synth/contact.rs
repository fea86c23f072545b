//! Contact sheets: a grid of decoded video frames beside the scan, so a person can see what a
//! capture looks like in one picture (`sumie synth --contact-sheet FILE`).

use std::path::Path;

use opencv::core::{Mat, Rect, Scalar, Size};
use opencv::prelude::*;
use opencv::videoio::{CAP_ANY, CAP_PROP_POS_FRAMES, VideoCapture};

use super::cv::{self, CvResult};

/// Tiles `frames` (indices) of `video` in a grid of `cols` columns, 320 px wide each, with the
/// scan scaled to the grid's height on the right, and writes it to `out`.
pub fn write(video: &Path, scan: &Path, frames: &[u64], cols: usize, out: &Path) -> CvResult<()> {
    const TW: i32 = 320;
    const TH: i32 = 240;
    let mut cap = VideoCapture::from_file(video, CAP_ANY)?;
    let rows = frames.len().div_ceil(cols) as i32;
    let scan_img = opencv::imgcodecs::imread(scan, opencv::imgcodecs::IMREAD_COLOR)?;
    let gh = rows * TH;
    let sw = if scan_img.empty() {
        0
    } else {
        (f64::from(gh) * f64::from(scan_img.cols()) / f64::from(scan_img.rows())).round() as i32
    };
    let mut sheet = Mat::new_rows_cols_with_default(
        gh,
        cols as i32 * TW + sw,
        opencv::core::CV_8UC3,
        Scalar::all(40.0),
    )?;
    for (i, &f) in frames.iter().enumerate() {
        cap.set(CAP_PROP_POS_FRAMES, f as f64)?;
        let mut frame = Mat::default();
        if !cap.read(&mut frame)? || frame.empty() {
            continue;
        }
        let mut small = Mat::default();
        opencv::imgproc::resize(
            &frame,
            &mut small,
            Size::new(TW, TH),
            0.0,
            0.0,
            opencv::imgproc::INTER_AREA,
        )?;
        let label = format!("frame {f}");
        opencv::imgproc::put_text(
            &mut small,
            &label,
            opencv::core::Point::new(6, 18),
            opencv::imgproc::FONT_HERSHEY_SIMPLEX,
            0.5,
            Scalar::new(0.0, 255.0, 255.0, 0.0),
            1,
            opencv::imgproc::LINE_AA,
            false,
        )?;
        let (c, r) = ((i % cols) as i32, (i / cols) as i32);
        let mut roi = Mat::roi_mut(&mut sheet, Rect::new(c * TW, r * TH, TW, TH))?;
        small.copy_to(&mut roi)?;
    }
    if sw > 0 {
        let mut small = Mat::default();
        opencv::imgproc::resize(
            &scan_img,
            &mut small,
            Size::new(sw, gh),
            0.0,
            0.0,
            opencv::imgproc::INTER_AREA,
        )?;
        let mut roi = Mat::roi_mut(&mut sheet, Rect::new(cols as i32 * TW, 0, sw, gh))?;
        small.copy_to(&mut roi)?;
    }
    if cv::write_image(out, &sheet)? {
        Ok(())
    } else {
        Err(opencv::Error::new(
            opencv::core::StsError,
            format!("cannot write {}", out.display()),
        ))
    }
}
