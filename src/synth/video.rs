//! Renders the capture's video: a textured table and the sheet seen in perspective, ink revealed
//! pixel by pixel as the brush passes, the painter's sleeve, hand and brush with a cast shadow,
//! drifting and flickering light, sensor noise, and OpenCV's lossy encoder at the end.

use noise::{NoiseFn, Perlin};
use opencv::core::{Mat, Point, Scalar, Size, Vector};
use opencv::prelude::*;
use opencv::videoio::VideoWriter;

use super::cv::{self, CvResult};
use super::preset::{PAPER_MM, Plan};
use super::stroke::StrokeRaster;
use super::timeline::{DISH, Timeline, Tip};
use crate::scene::{Mat3, invert, mul};

pub const WIDTH: usize = 640;
pub const HEIGHT: usize = 480;
/// Resolution of the sheet as the video renders it, px per mm.
pub const VIDEO_PX_PER_MM: f64 = 1.6;
/// Per-channel exponents on ink transmittance (B, G, R): sumi ink is a cool black.
pub const INK_TINT: [f32; 3] = [0.93, 1.0, 1.06];
/// The camera's centre above the paper plane, mm: heights are seen with this parallax.
const CAMERA: (f64, f64, f64) = (150.0, 900.0, 700.0);

/// Maps paper millimetres to a canvas of `k` px/mm (integer = pixel centre).
#[must_use]
pub fn mm_to_canvas(k: f64) -> Mat3 {
    [[k, 0.0, -0.5], [0.0, k, -0.5], [0.0, 0.0, 1.0]]
}

/// The sheet's corners in millimetres: TL, TR, BR, BL.
#[must_use]
pub fn paper_corners_mm() -> [(f64, f64); 4] {
    let (w, h) = PAPER_MM;
    [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
}

/// One camera pose, made ready for fast per-frame compositing.
struct PoseRender {
    mm_to_frame: Mat3,
    canvas_to_frame: Mat3,
    background: Vec<u8>,
    alpha: Vec<f32>,
}

/// The paper as the video sees it: per-pixel paper colour and ink transmittance.
struct VideoCanvas {
    width: usize,
    height: usize,
    paper: Vec<[f32; 3]>,
    transmittance: Vec<f32>,
    image: Vec<u8>,
}

impl VideoCanvas {
    fn new(seed: u32) -> Self {
        let k = VIDEO_PX_PER_MM;
        let (width, height) = (
            (PAPER_MM.0 * k).round() as usize,
            (PAPER_MM.1 * k).round() as usize,
        );
        let fibre = Perlin::new(seed);
        let mut paper = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                let (u, v) = ((x as f64 + 0.5) / k, (y as f64 + 0.5) / k);
                let f = 1.0 + 0.015 * fibre.get([u / 1.7, v / 1.7]);
                paper.push([210.0 * f as f32, 222.0 * f as f32, 229.0 * f as f32]);
            }
        }
        let mut c = Self {
            width,
            height,
            paper,
            transmittance: vec![1.0; width * height],
            image: vec![0; width * height * 3],
        };
        for i in 0..width * height {
            c.repaint(i);
        }
        c
    }

    fn repaint(&mut self, i: usize) {
        let t = self.transmittance[i];
        for (ch, tint) in INK_TINT.iter().enumerate() {
            self.image[i * 3 + ch] = (self.paper[i][ch] * t.powf(*tint)).round() as u8;
        }
    }
}

/// Wood grain with plank seams, and the ink dish, at a point of the table plane (mm).
fn table(u: f64, v: f64, n: &Perlin) -> [f64; 3] {
    let d = (u - DISH.x).hypot(v - DISH.y);
    if d < 30.0 {
        return [22.0, 22.0, 26.0];
    }
    if d < 38.0 {
        let rim = 1.0 - (d - 34.0).abs() / 4.0;
        let c = 170.0 + 40.0 * rim;
        return [c, c, c + 4.0];
    }
    let warp = 14.0 * n.get([u / 140.0, v / 45.0]);
    let grain = 0.5 + 0.5 * (std::f64::consts::TAU * (v + warp) / 6.5).sin();
    let plank = ((v + 1000.0) / 140.0).fract();
    let seam = if plank < 0.012 { 0.55 } else { 1.0 };
    let stain = 1.0 + 0.12 * n.get([u / 60.0 + 31.0, v / 60.0]);
    let s = seam * stain * (0.86 + 0.14 * grain);
    [62.0 * s, 98.0 * s, 142.0 * s]
}

impl PoseRender {
    fn new(corners: [(f64, f64); 4], canvas: &VideoCanvas, seed: u32) -> CvResult<Self> {
        let mm_to_frame = cv::homography(paper_corners_mm(), corners)?;
        let canvas_to_mm = invert(&mm_to_canvas(VIDEO_PX_PER_MM)).expect("scale is invertible");
        let canvas_to_frame = mul(&mm_to_frame, &canvas_to_mm);
        let frame_to_mm =
            invert(&mm_to_frame).expect("a homography from four corners is invertible");
        let n = Perlin::new(seed.wrapping_add(101));
        let mut background = Vec::with_capacity(WIDTH * HEIGHT * 3);
        for y in 0..HEIGHT {
            for x in 0..WIDTH {
                let p = crate::scene::apply(
                    &frame_to_mm,
                    crate::scene::Point {
                        x: x as f64,
                        y: y as f64,
                    },
                );
                background.extend(table(p.x, p.y, &n).map(|c| c.clamp(0.0, 255.0) as u8));
            }
        }
        let ones = cv::from_bytes(
            canvas.width,
            canvas.height,
            1,
            &vec![255; canvas.width * canvas.height],
        )?;
        let a = cv::warp(&ones, &canvas_to_frame, WIDTH, HEIGHT, false)?;
        let alpha = a
            .data_bytes()?
            .iter()
            .map(|&v| f32::from(v) / 255.0)
            .collect();
        Ok(Self {
            mm_to_frame,
            canvas_to_frame,
            background,
            alpha,
        })
    }

    /// A point in 3D (mm, z up from the paper) as the camera sees it.
    fn project(&self, p: [f64; 3]) -> (f64, f64) {
        let (cx, cy, cz) = CAMERA;
        let f = cz / (cz - p[2]).max(1.0);
        let q = crate::scene::Point {
            x: cx + (p[0] - cx) * f,
            y: cy + (p[1] - cy) * f,
        };
        let r = crate::scene::apply(&self.mm_to_frame, q);
        (r.x, r.y)
    }

    /// Where the point's shadow falls, as the camera sees it.
    fn shadow(&self, p: [f64; 3], dir: (f64, f64)) -> (f64, f64) {
        self.project([p[0] + p[2] * dir.0, p[1] + p[2] * dir.1, 0.0])
    }
}

/// A limb or tool piece: a tapered capsule between two 3D points, widths in mm.
struct Piece {
    a: [f64; 3],
    b: [f64; 3],
    wa: f64,
    wb: f64,
    colour: [f64; 3],
}

fn add(p: [f64; 3], d: [f64; 3], s: f64) -> [f64; 3] {
    [p[0] + d[0] * s, p[1] + d[1] * s, p[2] + d[2] * s]
}

/// The painter's right arm, hand and brush for a tip position, back to front.
fn body(tip: Tip, plan: &Plan) -> Vec<Piece> {
    let t = [tip.at.x, tip.at.y, tip.z];
    let dir = {
        let d: [f64; 3] = [0.24, 0.42, 1.0];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        d.map(|v| v / l)
    };
    let hand = add(add(t, dir, 72.0), [1.0, 0.6, 0.0], 8.0);
    let wrist = add(hand, [0.45, 0.8, 0.3], 55.0);
    let elbow = add(wrist, [0.35, 0.9, 0.3], 300.0);
    let skin = plan.hand.skin;
    let sleeve = plan.hand.sleeve;
    let bamboo = [105.0, 160.0, 196.0];
    vec![
        Piece {
            a: wrist,
            b: elbow,
            wa: 78.0,
            wb: 120.0,
            colour: sleeve,
        },
        Piece {
            a: add(t, dir, 22.0),
            b: add(t, dir, 200.0),
            wa: 8.0,
            wb: 9.0,
            colour: bamboo,
        },
        Piece {
            a: add(hand, [0.4, 0.7, 0.2], 28.0),
            b: hand,
            wa: 50.0,
            wb: 58.0,
            colour: skin,
        },
        Piece {
            a: hand,
            b: add(t, dir, 48.0),
            wa: 40.0,
            wb: 24.0,
            colour: skin,
        },
        Piece {
            a: t,
            b: add(t, dir, 24.0),
            wa: 1.0,
            wb: 9.5,
            colour: [18.0, 18.0, 20.0],
        },
    ]
}

fn capsule(a: (f64, f64), b: (f64, f64), ra: f64, rb: f64) -> Vector<Point> {
    const SHIFT: f64 = 8.0;
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let base = dy.atan2(dx);
    let mut pts = Vector::new();
    for (c, r, from) in [
        (b, rb, base - std::f64::consts::FRAC_PI_2),
        (a, ra, base + std::f64::consts::FRAC_PI_2),
    ] {
        for i in 0..=10 {
            let ang = from + std::f64::consts::PI * f64::from(i) / 10.0;
            pts.push(Point::new(
                ((c.0 + r * ang.cos()) * SHIFT).round() as i32,
                ((c.1 + r * ang.sin()) * SHIFT).round() as i32,
            ));
        }
    }
    pts
}

fn fill(img: &mut Mat, poly: Vector<Point>, colour: Scalar) -> CvResult<()> {
    let polys: Vector<Vector<Point>> = std::iter::once(poly).collect();
    opencv::imgproc::fill_poly(
        img,
        &polys,
        colour,
        opencv::imgproc::LINE_AA,
        3,
        Point::new(0, 0),
    )
}

/// Pixel scale of 1 mm at a 3D point.
fn scale_at(pose: &PoseRender, p: [f64; 3], shadow: Option<(f64, f64)>) -> f64 {
    let at = |q: [f64; 3]| shadow.map_or_else(|| pose.project(q), |d| pose.shadow(q, d));
    let (a, b) = (at(p), at(add(p, [1.0, 0.0, 0.0], 1.0)));
    (b.0 - a.0).hypot(b.1 - a.1)
}

/// Draws the body (or, with `shadow`, its shadow in white on a mask).
fn draw_body(
    img: &mut Mat,
    pose: &PoseRender,
    pieces: &[Piece],
    shadow: Option<(f64, f64)>,
) -> CvResult<()> {
    let at = |q: [f64; 3]| shadow.map_or_else(|| pose.project(q), |d| pose.shadow(q, d));
    for p in pieces {
        let (a, b) = (at(p.a), at(p.b));
        let (ra, rb) = (
            p.wa * 0.5 * scale_at(pose, p.a, shadow),
            p.wb * 0.5 * scale_at(pose, p.b, shadow),
        );
        let colour = if shadow.is_some() {
            Scalar::all(255.0)
        } else {
            Scalar::new(p.colour[0], p.colour[1], p.colour[2], 0.0)
        };
        fill(img, capsule(a, b, ra, rb), colour)?;
        if shadow.is_none() && ra > 3.0 {
            // A highlight along the lit side gives the limb some roundness.
            let off = (ra * 0.25, -ra * 0.25);
            let lit = Scalar::new(
                (p.colour[0] * 1.12).min(255.0),
                (p.colour[1] * 1.12).min(255.0),
                (p.colour[2] * 1.12).min(255.0),
                0.0,
            );
            fill(
                img,
                capsule(
                    (a.0 + off.0, a.1 + off.1),
                    (b.0 + off.0, b.1 + off.1),
                    ra * 0.5,
                    rb * 0.5,
                ),
                lit,
            )?;
        }
    }
    Ok(())
}

/// Writes the video and returns how many frames it holds and which pose each frame used.
pub fn render(
    plan: &Plan,
    timeline: &Timeline,
    rasters: &[StrokeRaster],
    path: &std::path::Path,
    progress: &mut dyn FnMut(u64, u64),
) -> CvResult<Vec<usize>> {
    let mut canvas = VideoCanvas::new(plan.texture_seed);
    let poses = plan
        .poses
        .iter()
        .map(|p| PoseRender::new(p.corners, &canvas, plan.texture_seed))
        .collect::<CvResult<Vec<_>>>()?;

    // Every inked pixel of every stroke, in the order the brush reaches it.
    let mut events: Vec<(f64, u32, f32)> = Vec::new();
    for (r, &(t0, t1)) in rasters.iter().zip(&timeline.stroke_times) {
        for (x, y, d, a) in r.inked(0.01) {
            events.push((
                t0 + f64::from(a) * (t1 - t0),
                (y * canvas.width + x) as u32,
                d,
            ));
        }
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));

    let mut writer = open_writer(path, plan.fps)?;
    let frames = timeline.frames(plan.fps);
    let mut next_event = 0;
    let mut frame = cv::zeros(WIDTH, HEIGHT, 3)?;
    let mut mask = cv::zeros(WIDTH, HEIGHT, 1)?;
    let mut noise = Mat::default();
    let mut used = Vec::with_capacity(frames as usize);
    let light = &plan.light;
    for f in 0..frames {
        let t = f as f64 / plan.fps;
        while next_event < events.len() && events[next_event].0 <= t {
            let (_, i, d) = events[next_event];
            let i = i as usize;
            canvas.transmittance[i] *= 1.0 - d;
            canvas.repaint(i);
            next_event += 1;
        }
        let pi = timeline.pose_at(t);
        used.push(pi);
        let pose = &poses[pi];
        let img = cv::from_bytes(canvas.width, canvas.height, 3, &canvas.image)?;
        let paper = cv::warp(&img, &pose.canvas_to_frame, WIDTH, HEIGHT, false)?;
        {
            let out = frame.data_bytes_mut()?;
            let pb = paper.data_bytes()?;
            for (i, a) in pose.alpha.iter().enumerate() {
                for ch in 0..3 {
                    let j = i * 3 + ch;
                    let bg = f32::from(pose.background[j]);
                    out[j] = (bg + (f32::from(pb[j]) - bg) * a).round() as u8;
                }
            }
        }
        let tip = timeline.tip(t);
        let pieces = body(tip, plan);
        mask.set_to(&Scalar::all(0.0), &opencv::core::no_array())?;
        draw_body(&mut mask, pose, &pieces, Some(plan.hand.shadow_dir))?;
        let soft = cv::blur(&mask, 3.0 + tip.z.min(200.0) / 40.0)?;
        {
            let out = frame.data_bytes_mut()?;
            let m = soft.data_bytes()?;
            let s = plan.hand.shadow_strength as f32 / 255.0;
            for (i, &v) in m.iter().enumerate() {
                if v > 0 {
                    let k = 1.0 - s * f32::from(v);
                    for ch in 0..3 {
                        out[i * 3 + ch] = (f32::from(out[i * 3 + ch]) * k).round() as u8;
                    }
                }
            }
        }
        draw_body(&mut frame, pose, &pieces, None)?;

        // Light: a slow drift, a drifting gradient across the table, and flicker.
        opencv::core::set_rng_seed((plan.seed as i32) ^ (f as i32).wrapping_mul(7919))?;
        let mut flick =
            Mat::new_rows_cols_with_default(1, 1, opencv::core::CV_32FC1, Scalar::all(0.0))?;
        opencv::core::randn(&mut flick, &Scalar::all(0.0), &Scalar::all(1.0))?;
        let flick = f64::from(*flick.at_2d::<f32>(0, 0)?);
        let w = std::f64::consts::TAU * t / light.drift_period_s + light.phase;
        let g0 = 1.0 + light.drift * w.sin() + light.flicker * flick;
        let gx = light.gradient * (0.6 * w + 1.0).sin();
        let gy = light.gradient * 0.6 * (0.8 * w).cos();
        noise = if noise.empty() {
            Mat::new_rows_cols_with_default(
                HEIGHT as i32,
                (WIDTH * 3) as i32,
                opencv::core::CV_32FC1,
                Scalar::all(0.0),
            )?
        } else {
            noise
        };
        opencv::core::randn(&mut noise, &Scalar::all(0.0), &Scalar::all(light.noise))?;
        {
            let nz: &[f32] = noise.data_typed()?;
            let out = frame.data_bytes_mut()?;
            for y in 0..HEIGHT {
                let yn = y as f64 / HEIGHT as f64 - 0.5;
                for x in 0..WIDTH {
                    let xn = x as f64 / WIDTH as f64 - 0.5;
                    let g = (g0 * (1.0 + gx * xn + gy * yn)) as f32;
                    let i = (y * WIDTH + x) * 3;
                    for ch in 0..3 {
                        out[i + ch] = (f32::from(out[i + ch]) * g + nz[i + ch])
                            .round()
                            .clamp(0.0, 255.0) as u8;
                    }
                }
            }
        }
        writer.write(&frame)?;
        progress(f + 1, frames);
    }
    writer.release()?;
    Ok(used)
}

/// A lossy writer: H.264 as webcams record it, or MPEG-4 part 2 where OpenCV lacks x264.
fn open_writer(path: &std::path::Path, fps: f64) -> CvResult<VideoWriter> {
    for code in [('a', 'v', 'c', '1'), ('m', 'p', '4', 'v')] {
        let fourcc = VideoWriter::fourcc(code.0, code.1, code.2, code.3)?;
        let writer = VideoWriter::new(
            path,
            fourcc,
            fps,
            Size::new(WIDTH as i32, HEIGHT as i32),
            true,
        )?;
        if writer.is_opened()? {
            return Ok(writer);
        }
    }
    Err(opencv::Error::new(
        opencv::core::StsError,
        format!(
            "OpenCV has no H.264 or MPEG-4 encoder to write {}",
            path.display()
        ),
    ))
}

/// The pose's homography from paper millimetres to video pixels.
pub fn mm_to_frame(corners: [(f64, f64); 4]) -> CvResult<Mat3> {
    cv::homography(paper_corners_mm(), corners)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::stroke::Mm;

    #[test]
    fn the_dish_is_dark_and_the_table_is_wood_coloured() {
        let n = Perlin::new(1);
        let dish = table(DISH.x, DISH.y, &n);
        let wood = table(-60.0, 200.0, &n);
        assert!(dish.iter().all(|c| *c < 40.0));
        assert!(wood[2] > wood[1] && wood[1] > wood[0], "{wood:?}");
    }

    #[test]
    fn the_brush_tip_is_drawn_where_it_touches() {
        let plan = crate::synth::preset::plan("orchid", 1).unwrap();
        let pieces = body(
            Tip {
                at: Mm::new(100.0, 100.0),
                z: 0.0,
                painting: true,
            },
            &plan,
        );
        let hair = pieces.last().unwrap();
        assert!(
            hair.a
                .iter()
                .zip([100.0, 100.0, 0.0])
                .all(|(a, b)| (a - b).abs() < 1e-12)
        );
        assert!(hair.b[2] > 20.0);
    }
}
