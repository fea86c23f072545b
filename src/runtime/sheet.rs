//! A contact sheet of a session's elements: every RGBA crop in painting order on a light
//! checkerboard (so alpha shows), each scaled into an equal tile — what a curator or a
//! reviewer looks at to judge the cut-outs at a glance.

use std::path::Path;

use anyhow::{Context, Result};
use image::{Rgba, RgbaImage, imageops};

use crate::scene::ElementsFile;

const TILE: u32 = 240;
const PAD: u32 = 8;

/// Draws `session`'s elements into `out` (PNG), `cols` tiles a row.
pub fn write(session: &Path, out: &Path, cols: u32) -> Result<()> {
    let path = session.join(super::session::ELEMENTS_JSON);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let el: ElementsFile = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a valid elements.json", path.display()))?;
    let n = el.elements.len() as u32;
    let cols = cols.clamp(1, n.max(1));
    let rows = n.div_ceil(cols).max(1);
    let mut sheet = RgbaImage::from_pixel(
        cols * (TILE + PAD) + PAD,
        rows * (TILE + PAD) + PAD,
        Rgba([70, 70, 70, 255]),
    );
    for (k, e) in el.elements.iter().enumerate() {
        let p = crate::confine::within(session, &e.image, &path, &format!("elements[{k}].image"))?;
        let img = crate::budget::open_image(&p, crate::budget::Kind::Crop)
            .with_context(|| format!("reading {}", p.display()))?
            .to_rgba8();
        let scale = (f64::from(TILE) / f64::from(img.width().max(img.height()))).min(1.0);
        let (w, h) = (
            ((f64::from(img.width()) * scale) as u32).max(1),
            ((f64::from(img.height()) * scale) as u32).max(1),
        );
        let small = imageops::resize(&img, w, h, imageops::FilterType::Triangle);
        let (c, r) = (k as u32 % cols, k as u32 / cols);
        let (x0, y0) = (PAD + c * (TILE + PAD), PAD + r * (TILE + PAD));
        for y in 0..TILE {
            for x in 0..TILE {
                let light = ((x / 12) + (y / 12)) % 2 == 0;
                sheet.put_pixel(
                    x0 + x,
                    y0 + y,
                    if light {
                        Rgba([250, 250, 250, 255])
                    } else {
                        Rgba([225, 225, 225, 255])
                    },
                );
            }
        }
        let tile = imageops::crop_imm(&sheet, x0, y0, TILE, TILE).to_image();
        let mut tile = tile;
        imageops::overlay(
            &mut tile,
            &small,
            i64::from((TILE - w) / 2),
            i64::from((TILE - h) / 2),
        );
        imageops::replace(&mut sheet, &tile, i64::from(x0), i64::from(y0));
    }
    sheet
        .save(out)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}
