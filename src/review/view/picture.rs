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
        let scale = (raster.width as f64 / w.max(1.0)).min(raster.height as f64 / h.max(1.0));
        Self {
            scale,
            ox: (raster.width as f64 - w * scale) / 2.0,
            oy: (raster.height as f64 - h * scale) / 2.0,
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
        let n = (b.x - a.x).abs().max((b.y - a.y).abs()).ceil().max(1.0) as usize;
        if n > 20_000 || !(a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite())
        {
            return;
        }
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let x = a.x + (b.x - a.x) * t;
            let y = a.y + (b.y - a.y) * t;
            self.blend(x.floor() as i64, y.floor() as i64, c, 1.0);
        }
    }

    /// A closed polygon in raster coordinates.
    pub fn polygon(&mut self, pts: &[Point], c: Rgb) {
        for (i, &a) in pts.iter().enumerate() {
            self.line(a, pts[(i + 1) % pts.len()], c);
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

    /// Draws into `buf` at `area`, one cell per two pixels.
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
                        .set_fg(colour(top, colours))
                        .set_bg(colour(bottom, colours));
                }
            }
        }
    }
}

/// The pixel of `img` nearest to `p`, or `None` outside it.
#[must_use]
pub fn sample(img: &RgbaImage, p: Point) -> Option<[u8; 4]> {
    let (x, y) = (p.x.round(), p.y.round());
    if x < 0.0 || y < 0.0 || x >= f64::from(img.width()) || y >= f64::from(img.height()) {
        return None;
    }
    Some(img.get_pixel(x as u32, y as u32).0)
}

/// `top` over `under` by `top`'s alpha.
#[must_use]
pub fn over(top: [u8; 4], under: Rgb) -> Rgb {
    let a = f64::from(top[3]) / 255.0;
    [0, 1, 2].map(|k| (f64::from(top[k]) * a + f64::from(under[k]) * (1.0 - a)).round() as u8)
}

/// Grey checks that show transparency.
#[must_use]
pub fn checker(p: Point, size: f64) -> Rgb {
    if ((p.x / size).floor() + (p.y / size).floor()) as i64 % 2 == 0 {
        [70, 70, 70]
    } else {
        [100, 100, 100]
    }
}

/// Perceived brightness, 0..=255.
#[must_use]
pub fn luma(c: Rgb) -> f64 {
    0.299 * f64::from(c[0]) + 0.587 * f64::from(c[1]) + 0.114 * f64::from(c[2])
}

/// A terminal colour for `c` with the colours the terminal has.
#[must_use]
pub fn colour(c: Rgb, colours: Colours) -> Color {
    match colours {
        Colours::True => Color::Rgb(c[0], c[1], c[2]),
        Colours::Ansi256 => Color::Indexed(ansi256(c)),
        Colours::Ansi16 => ansi16(c),
    }
}

fn ansi256(c: Rgb) -> u8 {
    let [r, g, b] = c.map(i32::from);
    // Greys use the 24-step ramp, which is finer than the cube's diagonal.
    if (r - g).abs() < 10 && (g - b).abs() < 10 {
        let v = (r + g + b) / 3;
        if v < 8 {
            return 16;
        }
        if v > 238 {
            return 231;
        }
        return (232 + (v - 8) * 24 / 231) as u8;
    }
    let q = |v: i32| ((v * 5 + 127) / 255) as u8;
    16 + 36 * q(r) + 6 * q(g) + q(b)
}

fn ansi16(c: Rgb) -> Color {
    const PALETTE: [(Color, Rgb); 16] = [
        (Color::Black, [0, 0, 0]),
        (Color::Red, [170, 0, 0]),
        (Color::Green, [0, 170, 0]),
        (Color::Yellow, [170, 85, 0]),
        (Color::Blue, [0, 0, 170]),
        (Color::Magenta, [170, 0, 170]),
        (Color::Cyan, [0, 170, 170]),
        (Color::Gray, [170, 170, 170]),
        (Color::DarkGray, [85, 85, 85]),
        (Color::LightRed, [255, 85, 85]),
        (Color::LightGreen, [85, 255, 85]),
        (Color::LightYellow, [255, 255, 85]),
        (Color::LightBlue, [85, 85, 255]),
        (Color::LightMagenta, [255, 85, 255]),
        (Color::LightCyan, [85, 255, 255]),
        (Color::White, [255, 255, 255]),
    ];
    let d = |p: Rgb| -> i32 {
        (0..3)
            .map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2))
            .sum()
    };
    PALETTE
        .iter()
        .min_by_key(|(_, p)| d(*p))
        .map_or(Color::Reset, |(col, _)| *col)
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
