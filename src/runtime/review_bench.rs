//! `sumie review-bench DIR` (scripts/bench-review): the review's speed on a real session folder,
//! drawn into off-screen buffers of 200×60 and 80×24 cells: reopening to the first screen, a
//! redraw with the frame picture, and stepping a frame forward and back (decode + redraw) at
//! key-repeat pace. Also draws any screen into a PNG, to look at what the review shows.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

use super::tui::{self, ColourChoice, Options};
use crate::review::{Action, Effect, Review, update};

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
        "{name:<40} mean {mean:7.2} ms  p95 {p95:7.2} ms  max {max:7.2} ms  (budget {budget_ms} ms: {})",
        if max <= budget_ms { "ok" } else { "OVER" }
    );
}

/// A review of `dir` at `size`, its scan loaded, as it is once the first screen settles.
fn open(dir: &Path, size: (u16, u16)) -> Result<(Review, tui::Assets)> {
    let opts = Options::default();
    let (mut r, mut assets) = tui::load(dir, &opts, crate::review::Colours::True)?;
    tui::poll_background(&mut r, &mut assets, true);
    update(&mut r, Action::Resized(size.0, size.1));
    Ok((r, assets))
}

/// Runs the benchmark and prints its figures.
pub fn run(dir: &Path) -> Result<()> {
    let opts = Options::default();
    let (mut open_times, mut loaded) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        let mut t = Terminal::new(TestBackend::new(200, 60))?;
        let started = Instant::now();
        let (mut r, mut assets) = tui::load(dir, &opts, crate::review::Colours::True)?;
        update(&mut r, Action::Resized(200, 60));
        draw(&mut t, &r)?;
        open_times.push(started.elapsed());
        tui::poll_background(&mut r, &mut assets, true);
        draw(&mut t, &r)?;
        loaded.push(started.elapsed());
    }
    let (r, _) = open(dir, (200, 60))?;
    outln!(
        "session {}: {} frames, {} elements, {}",
        dir.display(),
        r.session.inputs.frames,
        r.derived.elements.len(),
        if r.ink.is_some() {
            "with timing/arrival.png"
        } else {
            "no timing"
        }
    );
    summary("reopen to first screen", &mut open_times, 500.0);
    summary("… and scan, crops, timing all in", &mut loaded, 1000.0);
    for (w, h) in [(200u16, 60u16), (80, 24)] {
        let (mut r, mut assets) = open(dir, (w, h))?;
        let mut t = Terminal::new(TestBackend::new(w, h))?;
        for (what, keys) in [("", ""), (", registration", "e"), (", region", "b")] {
            let mut r2 = r.clone();
            crate::review::press(&mut r2, keys)?;
            let mut redraw = Vec::new();
            for _ in 0..100 {
                let started = Instant::now();
                draw(&mut t, &r2)?;
                redraw.push(started.elapsed());
            }
            summary(&format!("redraw {w}×{h}{what}"), &mut redraw, 16.0);
        }
        let start = r.frame.min(r.last_frame().saturating_sub(120));
        tui::load_frame(&mut r, &mut assets, start);
        r.frame = start;
        for (name, action) in [
            ("step +1 frame", Action::NextFrame),
            ("step -1 frame", Action::PrevFrame),
        ] {
            let mut v = Vec::new();
            for _ in 0..100 {
                // At a held key's repeat rate (30 a second), not faster: keys that come faster
                // than frames are coalesced by the runtime anyway.
                std::thread::sleep(Duration::from_millis(33));
                let started = Instant::now();
                for fx in update(&mut r, action.clone()) {
                    if let Effect::LoadFrame(f) = fx {
                        tui::load_frame(&mut r, &mut assets, f);
                    }
                }
                draw(&mut t, &r)?;
                v.push(started.elapsed());
            }
            summary(&format!("{name} {w}×{h} (decode + redraw)"), &mut v, 30.0);
        }
    }
    Ok(())
}

/// Draws the screen after `keys` at `size` ("200x60") in `colour` into a PNG, two by two
/// pixels per cell (half-block cells as their two colours, text cells as their colours), and
/// prints it as text.
pub fn picture(dir: &Path, keys: &str, out: &Path, size: &str, colour: ColourChoice) -> Result<()> {
    let (w, h) = size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u16>().ok()?, h.parse::<u16>().ok()?)))
        .with_context(|| format!("--size {size}: write it as WIDTHxHEIGHT, like 80x24"))?;
    if colour == ColourChoice::Auto {
        bail!("--color auto is the terminal's; give truecolor, 256 or 16");
    }
    let (mut r, mut assets) = open(dir, (w, h))?;
    r.display.colours = tui::choose_colours(colour)?;
    for fx in crate::review::press(&mut r, keys)? {
        if let Effect::LoadFrame(f) = fx {
            tui::load_frame(&mut r, &mut assets, f);
        }
    }
    let mut t = Terminal::new(TestBackend::new(w, h))?;
    draw(&mut t, &r)?;
    let buf = t.backend().buffer();
    let rgb = |c, dflt: [u8; 3]| crate::review::view::picture::shown(c).unwrap_or(dflt);
    let mut img = image::RgbImage::new(u32::from(w) * 2, u32::from(h) * 2);
    for y in 0..h {
        for x in 0..w {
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
    img.save(out)
        .with_context(|| format!("writing {}", out.display()))?;
    outln!("{}", crate::review::view::text(buf));
    Ok(())
}
