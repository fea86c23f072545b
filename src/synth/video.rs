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
use crate::scene::{Mat3, invert};

/// Resolution of the sheet as the video renders it, px per mm.
pub const VIDEO_PX_PER_MM: f64 = 1.6;
pub use super::stroke::INK_TINT;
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

/// How an image sees the paper: a camera pose (the video's frames) or the paper grid itself
/// (the stage harness's frames), as the homography from paper millimetres to its pixels.
#[derive(Clone, Copy, Debug)]
pub struct View {
    pub mm_to_image: Mat3,
    pub width: usize,
    pub height: usize,
    /// 3 for BGR (the video), 1 for grey (what an ink method sees, rendered directly).
    pub channels: usize,
}

impl View {
    /// A point in 3D (mm, z up from the paper) as the camera sees it.
    fn project(&self, p: [f64; 3]) -> (f64, f64) {
        let (cx, cy, cz) = CAMERA;
        let f = cz / (cz - p[2]).max(1.0);
        let q = crate::scene::Point {
            x: cx + (p[0] - cx) * f,
            y: cy + (p[1] - cy) * f,
        };
        let r = crate::scene::apply(&self.mm_to_image, q);
        (r.x, r.y)
    }

    /// Where the point's shadow falls, as the camera sees it.
    fn shadow(&self, p: [f64; 3], dir: (f64, f64)) -> (f64, f64) {
        self.project([p[0] + p[2] * dir.0, p[1] + p[2] * dir.1, 0.0])
    }
}

/// OpenCV's BGR-to-grey weights.
pub const GREY: [f32; 3] = [0.114, 0.587, 0.299];

/// A BGR colour as a `channels`-channel pixel value.
fn colour_in(c: [f64; 3], channels: usize) -> Scalar {
    if channels == 1 {
        Scalar::all(c.iter().zip(GREY).map(|(v, k)| v * f64::from(k)).sum())
    } else {
        Scalar::new(c[0], c[1], c[2], 0.0)
    }
}

/// One view, made ready for fast per-frame compositing: the table with the paper over it is
/// kept as a base image, and only the pixels an inked canvas pixel touches are redone.
struct PoseRender {
    view: View,
    background: Vec<u8>,
    /// How much of each pixel the sheet covers (0–1).
    alpha: Vec<f32>,
    /// Per pixel (and channel), the paper canvas sampled bilinearly there.
    paper: Vec<f32>,
    /// Table and paper blended: every frame starts from this.
    base: Vec<u8>,
    /// Per canvas pixel, the view pixels that sample it and with what weight (CSR: `refs[i]`
    /// for canvas pixel `i` is `taps[starts[i]..starts[i + 1]]`).
    starts: Vec<u32>,
    taps: Vec<(u32, f32)>,
}

/// The paper as the video sees it: per-pixel paper colour and ink transmittance.
struct VideoCanvas {
    width: usize,
    height: usize,
    paper: Vec<[f32; 3]>,
    /// Per pixel and channel (B, G, R), the share of light the ink lets through.
    transmittance: Vec<[f32; 3]>,
    image: Vec<u8>,
    /// The same in grey, for grey views.
    grey: Vec<u8>,
}

impl VideoCanvas {
    fn new(plan: &Plan) -> Self {
        let k = VIDEO_PX_PER_MM;
        let (width, height) = (
            (PAPER_MM.0 * k).round() as usize,
            (PAPER_MM.1 * k).round() as usize,
        );
        let texture = super::paper::PaperTexture::new(&plan.paper, plan.texture_seed)
            .canvas(k, width, height);
        let paper = texture
            .iter()
            .map(|f| [210.0 * f, 222.0 * f, 229.0 * f])
            .collect();
        let mut c = Self {
            width,
            height,
            paper,
            transmittance: vec![[1.0; 3]; width * height],
            image: vec![0; width * height * 3],
            grey: vec![0; width * height],
        };
        for i in 0..width * height {
            c.repaint(i);
        }
        c
    }

    /// Pixel `i` in BGR.
    fn pixel(&self, i: usize) -> [u8; 3] {
        [
            self.image[i * 3],
            self.image[i * 3 + 1],
            self.image[i * 3 + 2],
        ]
    }

    fn repaint(&mut self, i: usize) {
        let t = self.transmittance[i];
        let mut grey = 0.0;
        for (ch, tc) in t.iter().enumerate() {
            let v = self.paper[i][ch] * tc;
            self.image[i * 3 + ch] = v.round() as u8;
            grey += v * GREY[ch];
        }
        self.grey[i] = round_u8(grey);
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
    fn new(view: View, canvas: &VideoCanvas, seed: u32) -> Self {
        let (w, h, nc) = (view.width, view.height, view.channels);
        let frame_to_mm = invert(&view.mm_to_image).expect("a view's homography is invertible");
        let n = Perlin::new(seed.wrapping_add(101));
        // Per view pixel: the table under it, and bilinear taps into the canvas (pixel centres
        // at (i + ½) / k mm); taps off the canvas read 0, so the sheet's edge blends into the
        // table.
        let k = VIDEO_PX_PER_MM;
        let (cw, ch) = (canvas.width, canvas.height);
        let mut background = Vec::with_capacity(w * h * nc);
        let mut per_pixel: Vec<(u32, u32, f32)> = Vec::new();
        let mut alpha = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let p = crate::scene::apply(
                    &frame_to_mm,
                    crate::scene::Point {
                        x: x as f64,
                        y: y as f64,
                    },
                );
                let bgr = table(p.x, p.y, &n).map(|c| c.clamp(0.0, 255.0) as u8);
                if nc == 1 {
                    let g: f32 = bgr.iter().zip(GREY).map(|(v, k)| f32::from(*v) * k).sum();
                    background.push(round_u8(g));
                } else {
                    background.extend(bgr);
                }
                let (u, v) = (p.x * k - 0.5, p.y * k - 0.5);
                if u <= -1.0 || v <= -1.0 || u >= cw as f64 || v >= ch as f64 {
                    continue;
                }
                let (u0, v0) = (u.floor(), v.floor());
                let (fu, fv) = ((u - u0) as f32, (v - v0) as f32);
                let o = (y * w + x) as u32;
                for (du, dv, wt) in [
                    (0, 0, (1.0 - fu) * (1.0 - fv)),
                    (1, 0, fu * (1.0 - fv)),
                    (0, 1, (1.0 - fu) * fv),
                    (1, 1, fu * fv),
                ] {
                    let (cu, cv) = (u0 as i64 + du, v0 as i64 + dv);
                    if wt > 0.0 && cu >= 0 && cv >= 0 && (cu as usize) < cw && (cv as usize) < ch {
                        per_pixel.push(((cv as usize * cw + cu as usize) as u32, o, wt));
                        alpha[o as usize] += wt;
                    }
                }
            }
        }
        per_pixel.sort_unstable_by_key(|t| t.0);
        let mut starts = vec![0u32; cw * ch + 1];
        for t in &per_pixel {
            starts[t.0 as usize + 1] += 1;
        }
        for i in 0..cw * ch {
            starts[i + 1] += starts[i];
        }
        let taps: Vec<(u32, f32)> = per_pixel.into_iter().map(|(_, o, wt)| (o, wt)).collect();
        let mut r = Self {
            view,
            background,
            alpha,
            paper: vec![0.0; w * h * nc],
            base: vec![0; w * h * nc],
            starts,
            taps,
        };
        for i in 0..cw * ch {
            let px = if nc == 1 {
                [canvas.grey[i], 0, 0]
            } else {
                canvas.pixel(i)
            };
            r.change(i, [0; 3], px);
        }
        for o in 0..w * h {
            r.rebase(o);
        }
        r
    }

    /// Blends pixel `o`'s table and paper into the base image.
    fn rebase(&mut self, o: usize) {
        let nc = self.view.channels;
        let a = self.alpha[o];
        for c in 0..nc {
            let j = o * nc + c;
            let bg = f32::from(self.background[j]);
            self.base[j] = round_u8(bg + (self.paper[j] - bg) * a);
        }
    }

    /// Canvas pixel `i` changed from `old` to `new` (BGR, or grey first): redo what samples it.
    fn change(&mut self, i: usize, old: [u8; 3], new: [u8; 3]) {
        let nc = self.view.channels;
        let d: [f32; 3] = std::array::from_fn(|c| f32::from(new[c]) - f32::from(old[c]));
        for t in self.starts[i] as usize..self.starts[i + 1] as usize {
            let (o, wt) = self.taps[t];
            let o = o as usize;
            for (c, dc) in d.iter().enumerate().take(nc) {
                self.paper[o * nc + c] += wt * dc;
            }
            self.rebase(o);
        }
    }
}

/// A limb or tool piece: a tapered capsule between two 3D points, widths in mm.
pub(crate) struct Piece {
    pub(crate) a: [f64; 3],
    pub(crate) b: [f64; 3],
    pub(crate) wa: f64,
    pub(crate) wb: f64,
    pub(crate) colour: [f64; 3],
}

/// The brush's bamboo handle and its hair, BGR.
pub(crate) const BAMBOO: [f64; 3] = [105.0, 160.0, 196.0];
pub(crate) const HAIR: [f64; 3] = [18.0, 18.0, 20.0];

pub(crate) fn add(p: [f64; 3], d: [f64; 3], s: f64) -> [f64; 3] {
    [p[0] + d[0] * s, p[1] + d[1] * s, p[2] + d[2] * s]
}

/// The painter's right arm, hand and brush for a tip position, back to front.
pub(crate) fn body(tip: Tip, plan: &Plan) -> Vec<Piece> {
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
            colour: BAMBOO,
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
            colour: HAIR,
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
fn scale_at(pose: &View, p: [f64; 3], shadow: Option<(f64, f64)>) -> f64 {
    let at = |q: [f64; 3]| shadow.map_or_else(|| pose.project(q), |d| pose.shadow(q, d));
    let (a, b) = (at(p), at(add(p, [1.0, 0.0, 0.0], 1.0)));
    (b.0 - a.0).hypot(b.1 - a.1)
}

/// Draws the body (or, with `shadow`, its shadow in white on a mask).
pub(crate) fn draw_body(
    img: &mut Mat,
    pose: &View,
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
        let channels = pose.channels;
        let colour = if shadow.is_some() {
            Scalar::all(255.0)
        } else {
            colour_in(p.colour, channels)
        };
        fill(img, capsule(a, b, ra, rb), colour)?;
        if shadow.is_none() && ra > 3.0 {
            // A highlight along the lit side gives the limb some roundness.
            let off = (ra * 0.25, -ra * 0.25);
            let lit = colour_in(p.colour.map(|c| (c * 1.12).min(255.0)), channels);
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

/// Writes the video and returns which pose each frame used.
pub fn render(
    plan: &Plan,
    timeline: &Timeline,
    rasters: &[StrokeRaster],
    path: &std::path::Path,
    progress: &mut dyn FnMut(u64, u64),
) -> CvResult<Vec<usize>> {
    let views = plan
        .poses
        .iter()
        .map(|p| {
            Ok(View {
                mm_to_image: mm_to_frame(p.corners)?,
                width: plan.camera.width,
                height: plan.camera.height,
                channels: 3,
            })
        })
        .collect::<CvResult<Vec<_>>>()?;
    let mut writer = open_writer(path, plan.fps, (plan.camera.width, plan.camera.height))?;
    let mut optics = super::camera::Optics::new(&plan.camera);
    let used = composite(
        plan,
        timeline,
        rasters,
        &views,
        &|t| timeline.pose_at(t),
        &mut |f, frame| {
            let drift = super::camera::drift_at(plan, timeline, timeline.clock.time(f));
            writer.write(&optics.record(frame, &drift)?)
        },
        progress,
    )?;
    writer.release()?;
    Ok(used)
}

/// Renders every frame of the capture through one of `views` (`pick` says which at a time,
/// seconds) and hands each (BGR or grey, as the view has it) to `sink`; returns which view
/// each frame used.
pub fn composite(
    plan: &Plan,
    timeline: &Timeline,
    rasters: &[StrokeRaster],
    views: &[View],
    pick: &dyn Fn(f64) -> usize,
    sink: &mut dyn FnMut(u64, &Mat) -> CvResult<()>,
    progress: &mut dyn FnMut(u64, u64),
) -> CvResult<Vec<usize>> {
    let mut canvas = VideoCanvas::new(plan);
    let mut poses: Vec<PoseRender> = views
        .iter()
        .map(|v| PoseRender::new(*v, &canvas, plan.texture_seed))
        .collect();

    // Every inked pixel of every stroke, in the order the brush reaches it.
    // Wet ink lands darker and lightens as it dries: later events of its own.
    let mut events: Vec<(f64, u32, [f32; 3])> = Vec::new();
    let strokes = plan.strokes();
    for ((r, &times), s) in rasters.iter().zip(&timeline.stroke_times).zip(strokes) {
        super::wet::events(plan.wet.as_ref(), s, r, times, canvas.width, &mut events);
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));

    let frames = timeline.clock.frames();
    let mut exposure = super::camera::AutoExposure::new(plan);
    let mut meter = Meter::new(plan)?;
    let mut next_event = 0;
    let mut buffers: Vec<Option<(Mat, Mat, Mat)>> = vec![None; poses.len()];
    let mut used = Vec::with_capacity(frames as usize);
    let light = &plan.light;
    for f in 0..frames {
        let t = timeline.clock.time(f);
        while next_event < events.len() && events[next_event].0 <= t {
            let (_, i, t) = events[next_event];
            let i = i as usize;
            let (old, old_grey) = (canvas.pixel(i), canvas.grey[i]);
            for (c, tc) in canvas.transmittance[i].iter_mut().zip(t) {
                *c *= tc;
            }
            canvas.repaint(i);
            for pose in &mut poses {
                if pose.view.channels == 1 {
                    pose.change(i, [old_grey, 0, 0], [canvas.grey[i], 0, 0]);
                } else {
                    pose.change(i, old, canvas.pixel(i));
                }
            }
            next_event += 1;
        }
        let pi = pick(t);
        used.push(pi);
        let pose = &poses[pi];
        let (w, h, nc) = (pose.view.width, pose.view.height, pose.view.channels);
        if buffers[pi].is_none() {
            buffers[pi] = Some((cv::zeros(w, h, nc)?, cv::zeros(w, h, 1)?, Mat::default()));
        }
        let (frame, mask, noise) = buffers[pi].as_mut().expect("just made");
        frame.data_bytes_mut()?.copy_from_slice(&pose.base);
        let tip = timeline.tip(t);
        let pieces = super::arm::body_at(plan, timeline, t, tip);
        let (shadow_strength, shadow_dir) = super::arm::shadow_at(plan, t);
        mask.set_to(&Scalar::all(0.0), &opencv::core::no_array())?;
        draw_body(mask, &pose.view, &pieces, Some(shadow_dir))?;
        // The shadow covers a small part of the view, or none: blur only around it.
        let sigma = 3.0 + tip.z.min(200.0) / 40.0;
        let drawn = opencv::imgproc::bounding_rect(&*mask)?;
        if drawn.width > 0 && drawn.height > 0 {
            let pad = (3.0 * sigma).ceil() as i32 + 1;
            let x0 = (drawn.x - pad).max(0);
            let y0 = (drawn.y - pad).max(0);
            let x1 = (drawn.x + drawn.width + pad).min(w as i32);
            let y1 = (drawn.y + drawn.height + pad).min(h as i32);
            let roi = opencv::core::Rect::new(x0, y0, x1 - x0, y1 - y0);
            let soft = cv::blur(&Mat::roi(mask, roi)?.try_clone()?, sigma)?;
            let out = frame.data_bytes_mut()?;
            let m = soft.data_bytes()?;
            let s = shadow_strength as f32 / 255.0;
            let rw = roi.width as usize;
            for (k, &v) in m.iter().enumerate() {
                if v > 0 {
                    let i = (y0 as usize + k / rw) * w + x0 as usize + k % rw;
                    let g = 1.0 - s * f32::from(v);
                    for ch in 0..nc {
                        out[i * nc + ch] = round_u8(f32::from(out[i * nc + ch]) * g);
                    }
                }
            }
        }
        draw_body(frame, &pose.view, &pieces, None)?;

        // Light: a slow drift, a drifting gradient across the table, and flicker.
        opencv::core::set_rng_seed((plan.seed as i32) ^ (f as i32).wrapping_mul(7919))?;
        let mut flick =
            Mat::new_rows_cols_with_default(1, 1, opencv::core::CV_32FC1, Scalar::all(0.0))?;
        opencv::core::randn(&mut flick, &Scalar::all(0.0), &Scalar::all(1.0))?;
        let flick = f64::from(*flick.at_2d::<f32>(0, 0)?);
        let wave = std::f64::consts::TAU * t / light.drift_period_s + light.phase;
        let g0 = 1.0 + light.drift * wave.sin() + light.flicker * flick;
        let cover = if exposure.active() {
            meter.cover(&pieces)?
        } else {
            0.0
        };
        let chan = exposure.step(t, cover);
        let chan: [f32; 3] = if nc == 1 {
            [chan.iter().zip(GREY).map(|(c, k)| c * k).sum(), 0.0, 0.0]
        } else {
            chan
        };
        let gx = light.gradient * (0.6 * wave + 1.0).sin();
        let gy = light.gradient * 0.6 * (0.8 * wave).cos();
        if noise.empty() {
            // Sensor noise: one table of normal deviates, read from a fresh random offset in
            // every frame, so each pixel's noise changes frame to frame at a fraction of the
            // cost of drawing it anew.
            *noise = Mat::new_rows_cols_with_default(
                1,
                (w * h * nc + NOISE_SLACK) as i32,
                opencv::core::CV_32FC1,
                Scalar::all(0.0),
            )?;
            // Grey mixes three channels' independent noise: its deviation is this much smaller.
            let sigma = if nc == 1 {
                light.noise * f64::from(GREY.iter().map(|k| k * k).sum::<f32>().sqrt())
            } else {
                light.noise
            };
            opencv::core::randn(noise, &Scalar::all(0.0), &Scalar::all(sigma))?;
        }
        let offset = {
            let mut r =
                Mat::new_rows_cols_with_default(1, 1, opencv::core::CV_32FC1, Scalar::all(0.0))?;
            opencv::core::randu(&mut r, &Scalar::all(0.0), &Scalar::all(NOISE_SLACK as f64))?;
            (*r.at_2d::<f32>(0, 0)? as usize).min(NOISE_SLACK - 1)
        };
        {
            let nz: &[f32] = &noise.data_typed::<f32>()?[offset..];
            let out = frame.data_bytes_mut()?;
            for y in 0..h {
                let yn = y as f64 / h as f64 - 0.5;
                let row = (g0 * (1.0 + gy * yn)) as f32;
                let slope = (g0 * gx / w as f64) as f32;
                let left = -(g0 * gx * 0.5) as f32;
                for x in 0..w {
                    let g = row + left + slope * x as f32;
                    let i = (y * w + x) * nc;
                    for ch in 0..nc {
                        out[i + ch] = round_u8(f32::from(out[i + ch]) * g * chan[ch] + nz[i + ch]);
                    }
                }
            }
        }
        sink(f, frame)?;
        progress(f + 1, frames);
    }
    Ok(used)
}

/// What the camera's exposure meters: how much of its view the painter's arm covers, drawn
/// on a small copy of the first pose's frame (the same for the video and the grid harness).
struct Meter {
    view: View,
    mask: Mat,
}

impl Meter {
    /// The metering image is this many times smaller than the camera's frame.
    const SHRINK: f64 = 8.0;

    fn new(plan: &Plan) -> CvResult<Self> {
        let s = 1.0 / Self::SHRINK;
        let shrink = [[s, 0.0, 0.0], [0.0, s, 0.0], [0.0, 0.0, 1.0]];
        let (w, h) = (
            (plan.camera.width as f64 * s).round() as usize,
            (plan.camera.height as f64 * s).round() as usize,
        );
        Ok(Self {
            view: View {
                mm_to_image: crate::scene::mul(&shrink, &mm_to_frame(plan.poses[0].corners)?),
                width: w,
                height: h,
                channels: 1,
            },
            mask: cv::zeros(w, h, 1)?,
        })
    }

    /// The share of the view the arm covers (0–1).
    fn cover(&mut self, pieces: &[Piece]) -> CvResult<f64> {
        self.mask
            .set_to(&Scalar::all(0.0), &opencv::core::no_array())?;
        // Drawn in its own colours on black: every covered pixel is nonzero.
        draw_body(&mut self.mask, &self.view, pieces, None)?;
        let n = opencv::core::count_non_zero(&self.mask)?;
        Ok(f64::from(n) / (self.view.width * self.view.height).max(1) as f64)
    }
}

/// How far the noise table's offset moves between frames, at most (values).
const NOISE_SLACK: usize = 1 << 16;

/// `v` rounded to the nearest grey level, clamped to 0–255 (a float-to-int cast saturates).
#[inline]
fn round_u8(v: f32) -> u8 {
    (v + 0.5) as u8
}

/// A lossy writer: H.264 as webcams record it, or MPEG-4 part 2 where OpenCV lacks x264.
fn open_writer(path: &std::path::Path, fps: f64, (w, h): (usize, usize)) -> CvResult<VideoWriter> {
    for code in [('a', 'v', 'c', '1'), ('m', 'p', '4', 'v')] {
        let fourcc = VideoWriter::fourcc(code.0, code.1, code.2, code.3)?;
        let writer = VideoWriter::new(path, fourcc, fps, Size::new(w as i32, h as i32), true)?;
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
