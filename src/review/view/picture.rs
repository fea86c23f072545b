//! Pictures in a character grid: a raster two pixels per cell tall, drawn as `▀` with the top
//! pixel as foreground and the bottom as background. Works in any terminal, over SSH, in tmux
//! and in a `TestBackend`; colours fall back to the 256 or 16 the terminal has.

use image::RgbaImage;
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Color;

use crate::review::Colours;
use crate::scene::Point;

pub type Rgb = [u8; 3];

/// A pixel buffer the size of a pane (width cells × 2·height cells).
pub struct Raster {
    pub width: usize,
    pub height: usize,
    pub px: Vec<Rgb>,
}

/// Where an image sits in a raster: raster = offset + image · scale.
#[derive(Clone, Copy, Debug)]
pub struct Fit {
    pub scale: f64,
    pub ox: f64,
    pub oy: f64,
}

impl Fit {
    /// An image of `w`×`h` as large as fits, centred.
    #[must_use]
    pub fn new(w: f64, h: f64, raster: &Raster) -> Self {
        Self::within(w, h, raster.width, raster.height)
    }

    /// An image of `w`×`h` as large as fits a `rw`×`rh` raster, centred.
    #[must_use]
    pub fn within(w: f64, h: f64, rw: usize, rh: usize) -> Self {
        let scale = (rw as f64 / w.max(1.0)).min(rh as f64 / h.max(1.0));
        Self {
            scale,
            ox: (rw as f64 - w * scale) / 2.0,
            oy: (rh as f64 - h * scale) / 2.0,
        }
    }

    /// Image coordinates to raster coordinates.
    #[must_use]
    pub fn to_raster(&self, p: Point) -> Point {
        Point {
            x: self.ox + p.x * self.scale,
            y: self.oy + p.y * self.scale,
        }
    }

    /// The centre of raster pixel (x, y) in image coordinates.
    #[must_use]
    pub fn to_image(&self, x: usize, y: usize) -> Point {
        Point {
            x: (x as f64 + 0.5 - self.ox) / self.scale - 0.5,
            y: (y as f64 + 0.5 - self.oy) / self.scale - 0.5,
        }
    }
}

impl Raster {
    #[must_use]
    pub fn new(area: Rect, fill: Rgb) -> Self {
        let (width, height) = (usize::from(area.width), usize::from(area.height) * 2);
        Self {
            width,
            height,
            px: vec![fill; width * height],
        }
    }

    /// Sets every pixel `f` gives a colour for (in image coordinates through `fit`).
    pub fn paint(&mut self, fit: &Fit, mut f: impl FnMut(Point) -> Option<Rgb>) {
        for y in 0..self.height {
            for x in 0..self.width {
                if let Some(c) = f(fit.to_image(x, y)) {
                    self.px[y * self.width + x] = c;
                }
            }
        }
    }

    /// Blends `c` into pixel (x, y) by `alpha` in 0..=1.
    pub fn blend(&mut self, x: i64, y: i64, c: Rgb, alpha: f64) {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return;
        }
        let p = &mut self.px[y as usize * self.width + x as usize];
        for k in 0..3 {
            p[k] = (f64::from(p[k]) * (1.0 - alpha) + f64::from(c[k]) * alpha).round() as u8;
        }
    }

    /// A line in raster coordinates.
    pub fn line(&mut self, a: Point, b: Point, c: Rgb) {
        self.line_over(a, b, c, 1.0);
    }

    /// A line blended in by `alpha`.
    pub fn line_over(&mut self, a: Point, b: Point, c: Rgb, alpha: f64) {
        let n = (b.x - a.x).abs().max((b.y - a.y).abs()).ceil().max(1.0) as usize;
        if n > 20_000 || !(a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite())
        {
            return;
        }
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let x = a.x + (b.x - a.x) * t;
            let y = a.y + (b.y - a.y) * t;
            self.blend(x.floor() as i64, y.floor() as i64, c, alpha);
        }
    }

    /// A closed polygon in raster coordinates.
    pub fn polygon(&mut self, pts: &[Point], c: Rgb) {
        self.polygon_over(pts, c, 1.0);
    }

    /// A closed polygon blended in by `alpha`, so what is under it still shows.
    pub fn polygon_over(&mut self, pts: &[Point], c: Rgb, alpha: f64) {
        for (i, &a) in pts.iter().enumerate() {
            self.line_over(a, pts[(i + 1) % pts.len()], c, alpha);
        }
    }

    /// A small cross in raster coordinates.
    pub fn cross(&mut self, p: Point, r: f64, c: Rgb) {
        self.line(
            Point { x: p.x - r, y: p.y },
            Point { x: p.x + r, y: p.y },
            c,
        );
        self.line(
            Point { x: p.x, y: p.y - r },
            Point { x: p.x, y: p.y + r },
            c,
        );
    }

    /// Draws into `buf` at `area`, one cell per two pixels, in the colours the terminal has.
    pub fn blit(&self, buf: &mut Buffer, area: Rect, colours: Colours) {
        for cy in 0..area.height {
            for cx in 0..area.width {
                let (x, y) = (usize::from(cx), usize::from(cy) * 2);
                if x >= self.width || y >= self.height {
                    continue;
                }
                let top = self.px[y * self.width + x];
                let bottom = self
                    .px
                    .get((y + 1) * self.width + x)
                    .copied()
                    .unwrap_or(top);
                if let Some(cell) = buf.cell_mut((area.x + cx, area.y + cy)) {
                    cell.set_symbol("▀")
                        .set_fg(colour_at(top, colours, x, y))
                        .set_bg(colour_at(bottom, colours, x, y + 1));
                }
            }
        }
    }
}

/// The pixel of `img` nearest to `p`, or `None` outside it. (Casts, not `round`: this runs
/// for every pixel of every pane on every redraw.)
#[must_use]
#[inline]
pub fn sample(img: &RgbaImage, p: Point) -> Option<[u8; 4]> {
    let (fx, fy) = (p.x + 0.5, p.y + 0.5);
    if !(fx >= 0.0 && fy >= 0.0) {
        return None;
    }
    let (x, y) = (fx as u32, fy as u32);
    let (w, h) = img.dimensions();
    if x >= w || y >= h {
        return None;
    }
    let i = (y as usize * w as usize + x as usize) * 4;
    let raw = img.as_raw();
    Some([raw[i], raw[i + 1], raw[i + 2], raw[i + 3]])
}

/// The colour of `img` over the footprint of one raster pixel centred at `p`, `radius` image
/// pixels each way: the mean of nine samples, pulled a third of the way towards the darkest, so
/// a stroke thinner than a pixel of the pane still shows (sumi-e is thin lines on white).
#[must_use]
pub fn sample_area(img: &RgbaImage, p: Point, radius: f64) -> Option<[u8; 4]> {
    if radius < 0.75 {
        return sample(img, p);
    }
    let centre = sample(img, p)?;
    let (mut sum, mut n) = ([0u32; 3], 0u32);
    let (mut dark, mut darkest) = ([255u8; 3], u32::MAX);
    let d = radius * 2.0 / 3.0;
    for j in [-d, 0.0, d] {
        for i in [-d, 0.0, d] {
            let q = Point {
                x: p.x + i,
                y: p.y + j,
            };
            if let Some(c) = sample(img, q) {
                for k in 0..3 {
                    sum[k] += u32::from(c[k]);
                }
                n += 1;
                let l = 77 * u32::from(c[0]) + 150 * u32::from(c[1]) + 29 * u32::from(c[2]);
                if l < darkest {
                    darkest = l;
                    dark = [c[0], c[1], c[2]];
                }
            }
        }
    }
    let mix = |k: usize| {
        // mean − (mean − darkest) / 3, in thirds of a level, rounded.
        let three_mean = 3 * sum[k];
        let v = (2 * three_mean + 3 * n * u32::from(dark[k]) + 9 * n / 2) / (9 * n);
        v.min(255) as u8
    };
    Some([mix(0), mix(1), mix(2), centre[3]])
}

/// `top` over `under` by `top`'s alpha.
#[must_use]
pub fn over(top: [u8; 4], under: Rgb) -> Rgb {
    let a = f64::from(top[3]) / 255.0;
    [0, 1, 2].map(|k| (f64::from(top[k]) * a + f64::from(under[k]) * (1.0 - a)).round() as u8)
}

/// Light grey checks that show transparency: light, so ink (dark) stands out on them in any
/// number of colours.
#[must_use]
pub fn checker(p: Point, size: f64) -> Rgb {
    if ((p.x / size).floor() + (p.y / size).floor()) as i64 % 2 == 0 {
        [190, 190, 190]
    } else {
        [232, 232, 232]
    }
}

pub use crate::review::measure::luma;

/// A terminal colour for `c` with the colours the terminal has, without dithering (for
/// flat colours such as outlines).
#[must_use]
pub fn colour(c: Rgb, colours: Colours) -> Color {
    match colours {
        Colours::True => Color::Rgb(c[0], c[1], c[2]),
        Colours::Ansi256 => Color::Indexed(ansi256(c)),
        Colours::Ansi16 => ansi16(c),
    }
}

/// 4×4 Bayer thresholds, centred on zero, in 0..1 steps.
const BAYER: [[f64; 4]; 4] = [
    [0.0, 8.0, 2.0, 10.0],
    [12.0, 4.0, 14.0, 6.0],
    [3.0, 11.0, 1.0, 9.0],
    [15.0, 7.0, 13.0, 5.0],
];

fn dither(x: usize, y: usize) -> f64 {
    (BAYER[y % 4][x % 4] + 0.5) / 16.0 - 0.5
}

/// The terminal colour for picture pixel `c` at raster `(x, y)`: ordered dithering between the
/// palette's levels, so greys between the 16 colours' four, and strokes on paper, still read.
#[must_use]
pub fn colour_at(c: Rgb, colours: Colours, x: usize, y: usize) -> Color {
    match colours {
        Colours::True => Color::Rgb(c[0], c[1], c[2]),
        // The grey ramp is 10 levels a step: dither greys by a step. The cube's steps are 40,
        // and dithering them shows as speckle on a wooden table; colours are not dithered.
        Colours::Ansi256 => {
            let d = if neutral(c) { dither(x, y) * 10.0 } else { 0.0 };
            Color::Indexed(ansi256(
                c.map(|v| (f64::from(v) + d).round().clamp(0.0, 255.0) as u8),
            ))
        }
        // The four greys are about 100 levels apart: dithering by half of that keeps mid
        // greys (wash, shadow) between them without peppering the paper. Colours, whose
        // nearest of 16 is rarely close, are not dithered (that only adds noise).
        Colours::Ansi16 => {
            let d = if neutral(c) { dither(x, y) * 64.0 } else { 0.0 };
            ansi16(c.map(|v| (f64::from(v) + d).round().clamp(0.0, 255.0) as u8))
        }
    }
}

/// Near-neutral: paper, ink, shadow and wash, which must stay grey and never turn into the
/// palettes' pink or yellow.
fn neutral(c: Rgb) -> bool {
    let (hi, lo) = (
        c.iter().max().copied().unwrap_or(0),
        c.iter().min().copied().unwrap_or(0),
    );
    i32::from(hi) - i32::from(lo) <= 12 + i32::from(hi) / 8
}

/// xterm's 6×6×6 cube levels.
const CUBE: [u8; 6] = [0, 95, 135, 175, 215, 255];

fn nearest_cube(v: u8) -> usize {
    (0..6)
        .min_by_key(|&i| (i32::from(CUBE[i]) - i32::from(v)).abs())
        .unwrap_or(0)
}

fn dist(a: Rgb, b: Rgb) -> i32 {
    // Weighted like the eye: green counts most, blue least.
    let w = [3, 4, 2];
    (0..3)
        .map(|k| w[k] * (i32::from(a[k]) - i32::from(b[k])).pow(2))
        .sum()
}

/// The nearest of the 256 colours: greys on the 24-step ramp (or black and white), other
/// colours on the cube unless a grey is nearer.
fn ansi256(c: Rgb) -> u8 {
    let v = (luma(c).round() as i32).clamp(0, 255);
    // Ramp entry i (232 + i) is 8 + 10·i; black (16) and white (231) close the ends.
    let grey = if v < 4 {
        (16u8, 0)
    } else if v > 246 {
        (231u8, 255)
    } else {
        let i = ((v - 8 + 5) / 10).clamp(0, 23);
        (232 + i as u8, 8 + 10 * i)
    };
    if neutral(c) {
        return grey.0;
    }
    let q = c.map(nearest_cube);
    let cube = [CUBE[q[0]], CUBE[q[1]], CUBE[q[2]]];
    let g = grey.1 as u8;
    if dist(c, [g, g, g]) < dist(c, cube) {
        grey.0
    } else {
        16 + 36 * q[0] as u8 + 6 * q[1] as u8 + q[2] as u8
    }
}

/// xterm's default 16 colours.
const PALETTE: [(Color, Rgb); 16] = [
    (Color::Black, [0, 0, 0]),
    (Color::Red, [205, 0, 0]),
    (Color::Green, [0, 205, 0]),
    (Color::Yellow, [205, 205, 0]),
    (Color::Blue, [0, 0, 238]),
    (Color::Magenta, [205, 0, 205]),
    (Color::Cyan, [0, 205, 205]),
    (Color::Gray, [229, 229, 229]),
    (Color::DarkGray, [127, 127, 127]),
    (Color::LightRed, [255, 0, 0]),
    (Color::LightGreen, [0, 255, 0]),
    (Color::LightYellow, [255, 255, 0]),
    (Color::LightBlue, [92, 92, 255]),
    (Color::LightMagenta, [255, 0, 255]),
    (Color::LightCyan, [0, 255, 255]),
    (Color::White, [255, 255, 255]),
];

/// The nearest of the 16 colours; a near-neutral pixel only ever gets one of the four greys.
fn ansi16(c: Rgb) -> Color {
    let greys = [0, 7, 8, 15];
    let candidates: Vec<&(Color, Rgb)> = if neutral(c) {
        greys.iter().map(|&i| &PALETTE[i]).collect()
    } else {
        PALETTE.iter().collect()
    };
    candidates
        .into_iter()
        .min_by_key(|(_, p)| dist(*p, c))
        .map_or(Color::Reset, |(col, _)| *col)
}

/// The RGB a terminal shows for `c` (xterm's palette), for screenshots and tests.
#[must_use]
pub fn shown(c: Color) -> Option<Rgb> {
    Some(match c {
        Color::Rgb(r, g, b) => [r, g, b],
        Color::Indexed(n) if n < 16 => PALETTE[usize::from(n)].1,
        Color::Indexed(n) if n < 232 => {
            let n = usize::from(n - 16);
            [CUBE[n / 36], CUBE[(n / 6) % 6], CUBE[n % 6]]
        }
        Color::Indexed(n) => {
            let v = 8 + 10 * (n - 232);
            [v, v, v]
        }
        Color::Reset => return None,
        named => PALETTE.iter().find(|(p, _)| *p == named)?.1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_fall_back_to_the_nearest_the_terminal_has() {
        assert_eq!(colour([255, 0, 0], Colours::True), Color::Rgb(255, 0, 0));
        assert_eq!(colour([255, 0, 0], Colours::Ansi256), Color::Indexed(196));
        assert_eq!(
            colour([128, 128, 128], Colours::Ansi256),
            Color::Indexed(244)
        );
        assert_eq!(colour([250, 250, 250], Colours::Ansi16), Color::White);
        assert_eq!(colour([10, 10, 10], Colours::Ansi16), Color::Black);
        assert_eq!(colour([0, 160, 0], Colours::Ansi16), Color::Green);
    }

    #[test]
    fn warm_paper_stays_grey_in_256_and_16_colours() {
        // A webcam's paper is a little warm; the cube's nearest entry would be yellow.
        for paper in [[240, 236, 225], [228, 222, 214], [200, 196, 188]] {
            let Color::Indexed(n) = colour(paper, Colours::Ansi256) else {
                panic!()
            };
            let [r, g, b] = shown(Color::Indexed(n)).unwrap();
            assert!(r == g && g == b, "{paper:?} became {n} = {:?}", [r, g, b]);
            let c16 = colour(paper, Colours::Ansi16);
            assert!(
                [Color::Gray, Color::White, Color::DarkGray].contains(&c16),
                "{paper:?} became {c16:?}"
            );
        }
        // A real colour keeps its hue: a red seal, a green stalk.
        assert_eq!(colour([200, 30, 30], Colours::Ansi16), Color::Red);
        let Color::Indexed(n) = colour([60, 140, 60], Colours::Ansi256) else {
            panic!()
        };
        let [r, g, b] = shown(Color::Indexed(n)).unwrap();
        assert!(g > r && g > b, "{:?}", [r, g, b]);
    }

    #[test]
    fn dithering_keeps_a_mid_grey_between_the_16_colours_greys() {
        // Over a 4×4 tile, a grey halfway between dark grey and grey shows as both, in about
        // equal parts, so its brightness survives on average.
        let mut sum = 0.0;
        for y in 0..4 {
            for x in 0..4 {
                sum += luma(shown(colour_at([178, 178, 178], Colours::Ansi16, x, y)).unwrap());
            }
        }
        let mean = sum / 16.0;
        assert!((mean - 178.0).abs() < 30.0, "{mean}");
        let flat = luma(shown(colour([178, 178, 178], Colours::Ansi16)).unwrap());
        assert!(
            (flat - 178.0).abs() > (mean - 178.0).abs(),
            "{flat} vs {mean}"
        );
    }

    #[test]
    fn a_thin_dark_line_survives_downsampling() {
        let img = RgbaImage::from_fn(10, 10, |x, _| {
            let v = if x == 5 { 0 } else { 240 };
            image::Rgba([v, v, v, 255])
        });
        let near = sample(&img, Point { x: 6.4, y: 5.0 }).unwrap();
        let area = sample_area(&img, Point { x: 6.4, y: 5.0 }, 2.0).unwrap();
        assert_eq!(near[0], 240, "nearest misses the line");
        assert!(area[0] < 180, "the footprint holds it: {area:?}");
    }

    #[test]
    fn two_pixels_make_one_half_block_cell() {
        let area = Rect::new(0, 0, 2, 1);
        let mut r = Raster::new(area, [0, 0, 0]);
        r.px[0] = [255, 0, 0];
        r.px[2] = [0, 0, 255];
        let mut buf = Buffer::empty(area);
        r.blit(&mut buf, area, Colours::True);
        let c = &buf[(0, 0)];
        assert_eq!(c.symbol(), "▀");
        assert_eq!(c.fg, Color::Rgb(255, 0, 0));
        assert_eq!(c.bg, Color::Rgb(0, 0, 255));
        assert_eq!(buf[(1, 0)].fg, Color::Rgb(0, 0, 0));
    }
}
