//! `sumie review-bench DIR` (scripts/bench-review): the review's speed on a real session folder,
//! drawn into an off-screen 200×60 buffer: reopening to the first screen, a redraw with the
//! frame picture, and stepping a frame forward and back (decode + redraw) at key-repeat pace.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Result;
use ratatui::Terminal;
use ratatui::backend::TestBackend;

use super::tui::{self, Options};
use crate::review::{Action, Colours, Effect, Review, update};

fn draw(t: &mut Terminal<TestBackend>, r: &Review) -> Result<()> {
    t.draw(|f| f.render_widget(r, f.area()))?;
    Ok(())
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

fn summary(name: &str, v: &mut [Duration], budget_ms: f64) {
    v.sort();
    let mean = v.iter().map(|d| ms(*d)).sum::<f64>() / v.len().max(1) as f64;
    let p95 = ms(v[(v.len() * 95 / 100).min(v.len() - 1)]);
    let max = ms(*v.last().expect("samples"));
    outln!(
        "{name:<34} mean {mean:7.2} ms  p95 {p95:7.2} ms  max {max:7.2} ms  (budget {budget_ms} ms: {})",
        if max <= budget_ms { "ok" } else { "OVER" }
    );
}

/// Runs the benchmark and prints its figures.
pub fn run(dir: &Path) -> Result<()> {
    let opts = Options::default();
    let mut t = Terminal::new(TestBackend::new(200, 60))?;
    let mut open = Vec::new();
    for _ in 0..5 {
        let started = Instant::now();
        let (mut r, _assets) = tui::load(dir, &opts, Colours::True)?;
        update(&mut r, Action::Resized(200, 60));
        draw(&mut t, &r)?;
        open.push(started.elapsed());
    }
    let (mut r, mut assets) = tui::load(dir, &opts, Colours::True)?;
    tui::poll_scan(&mut r, &mut assets, true);
    update(&mut r, Action::Resized(200, 60));
    outln!(
        "session {}: {} frames, {} elements; 200×60 cells",
        dir.display(),
        r.session.inputs.frames,
        r.derived.elements.len()
    );
    summary("reopen to first screen", &mut open, 500.0);
    let mut redraw = Vec::new();
    for _ in 0..100 {
        let started = Instant::now();
        draw(&mut t, &r)?;
        redraw.push(started.elapsed());
    }
    summary("redraw with the frame picture", &mut redraw, 16.0);
    let start = r.frame.min(r.last_frame().saturating_sub(120));
    tui::load_frame(&mut r, &mut assets, start);
    r.frame = start;
    for (name, action) in [
        ("step +1 frame (decode + redraw)", Action::NextFrame),
        ("step -1 frame (decode + redraw)", Action::PrevFrame),
    ] {
        let mut v = Vec::new();
        for _ in 0..100 {
            // At a held key's repeat rate (30 a second), not faster: keys that come faster
            // than frames are coalesced by the runtime anyway.
            std::thread::sleep(Duration::from_millis(33));
            let started = Instant::now();
            for fx in update(&mut r, action) {
                if let Effect::LoadFrame(f) = fx {
                    tui::load_frame(&mut r, &mut assets, f);
                }
            }
            draw(&mut t, &r)?;
            v.push(started.elapsed());
        }
        summary(name, &mut v, 30.0);
    }
    Ok(())
}

/// Draws the screen after `keys` into a PNG, two by two pixels per cell (half-block cells as
/// their two colours, text cells as their colours), to look at what the review shows.
pub fn picture(dir: &Path, keys: &str, out: &Path) -> Result<()> {
    use ratatui::style::Color;
    let (mut r, mut assets) = tui::load(dir, &Options::default(), Colours::True)?;
    tui::poll_scan(&mut r, &mut assets, true);
    update(&mut r, Action::Resized(200, 60));
    for fx in crate::review::press(&mut r, keys)? {
        if let Effect::LoadFrame(f) = fx {
            tui::load_frame(&mut r, &mut assets, f);
        }
    }
    let mut t = Terminal::new(TestBackend::new(200, 60))?;
    draw(&mut t, &r)?;
    let buf = t.backend().buffer();
    let rgb = |c: Color, dflt: [u8; 3]| match c {
        Color::Rgb(r, g, b) => [r, g, b],
        Color::Reset => dflt,
        Color::White | Color::Gray => [200, 200, 200],
        Color::Green => [0, 170, 0],
        Color::Red => [200, 0, 0],
        Color::Yellow => [200, 170, 0],
        Color::Blue => [0, 0, 170],
        Color::Cyan => [0, 170, 170],
        Color::Magenta => [170, 0, 170],
        _ => [120, 120, 120],
    };
    let mut img = image::RgbImage::new(400, 120);
    for y in 0..60u16 {
        for x in 0..200u16 {
            let c = &buf[(x, y)];
            let (top, bottom) = if c.symbol() == "▀" {
                (rgb(c.fg, [0, 0, 0]), rgb(c.bg, [0, 0, 0]))
            } else if c.symbol().trim().is_empty() {
                let b = rgb(c.bg, [0, 0, 0]);
                (b, b)
            } else {
                let f = rgb(c.fg, [200, 200, 200]);
                (f, f)
            };
            for dx in 0..2 {
                img.put_pixel(u32::from(x) * 2 + dx, u32::from(y) * 2, image::Rgb(top));
                img.put_pixel(
                    u32::from(x) * 2 + dx,
                    u32::from(y) * 2 + 1,
                    image::Rgb(bottom),
                );
            }
        }
    }
    img.save(out)?;
    outln!("{}", crate::review::view::text(buf));
    Ok(())
}
