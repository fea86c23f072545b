//! A session folder read for export: `elements.json` validated and every element's RGBA crop
//! checked, trimmed of stray specks (a pale element's box can pick up far-off cells) and
//! capped in size, with when its ink arrived (from `timing/arrival.png`) for the paint-on
//! replay. Errors name the file; everything after this step works on sound data.

use std::path::{Path, PathBuf};

use image::{DynamicImage, RgbaImage, imageops};

use super::ExportError;
use crate::scene::{ARRIVAL_PNG, ELEMENTS_JSON};
use crate::scene::{BoxNorm, ElementEntry, ElementsFile, Role};
use crate::timing::ArrivalMap;

/// The longest side a texture keeps: the scan's own resolution up to this; larger crops (from
/// very high-resolution scans) are scaled down, the most GPUs and engines take.
pub const MAX_TEXTURE_SIDE: u32 = 4096;

/// Alpha at or above this counts as ink when trimming and measuring.
const INK_ALPHA: u8 = 8;

/// A connected piece of ink smaller than this share of the element's ink, apart from the rest,
/// is a stray speck and is cut away.
const SPECK_SHARE: f64 = 0.02;

/// One element ready to export.
#[derive(Clone, Debug)]
pub struct SourceElement {
    /// The element as `elements.json` has it (its fields go into the outputs as extras).
    pub entry: ElementEntry,
    /// The crop, trimmed to its ink and capped at [`MAX_TEXTURE_SIDE`].
    pub texture: RgbaImage,
    /// The trimmed crop's box, normalised to the scan like `entry.bbox`.
    pub bbox: BoxNorm,
    /// Whether stray specks were cut off the crop.
    pub trimmed: bool,
    /// Where the element's ink lies: the centres of the small cells holding ink, normalised to
    /// the scan. Enough to measure reach and centre within a cell.
    pub ink: Vec<[f64; 2]>,
    /// When each part of its ink arrived, if the session recorded it.
    pub timing: Option<Timing>,
    /// The paper around it in the scan.
    pub paper: [u8; 3],
}

/// When an element's ink arrived, on a grid of cells over its trimmed crop (the arrival map's
/// cell size), for the replay to reveal it as the artist laid it down.
#[derive(Clone, Debug, PartialEq)]
pub struct Timing {
    pub cols: u32,
    pub rows: u32,
    /// Per cell, row-major from the crop's top: the video frame its ink arrived in. Cells
    /// without ink of this element, or whose ink the video did not time, hold the nearest
    /// timed ink's frame, so the reveal can be interpolated smoothly.
    pub frames: Vec<u64>,
    /// The earliest and latest frame of the element's timed ink.
    pub first: u64,
    pub last: u64,
    /// The frame by which half its ink had arrived: when a whole-element reveal (glTF) shows it.
    pub median: u64,
    /// The crop's share of the grid, across and up (the last column and row may overhang it).
    pub uv_scale: [f64; 2],
}

impl Timing {
    /// The cells as a 16-bit grey image, `first` → 0 and `last` → 65535, for the material.
    #[must_use]
    pub fn image(&self) -> image::ImageBuffer<image::Luma<u16>, Vec<u16>> {
        let span = (self.last - self.first).max(1) as f64;
        let data = self
            .frames
            .iter()
            .map(|&f| ((f.saturating_sub(self.first)) as f64 / span * 65535.0).round() as u16)
            .collect();
        image::ImageBuffer::from_raw(self.cols, self.rows, data).expect("cols × rows cells")
    }
}

impl SourceElement {
    /// `more` with the element's fields from `elements.json` (and whether it was trimmed)
    /// added: what every output carries about an element.
    #[must_use]
    pub fn with_config(&self, more: serde_json::Value) -> serde_json::Value {
        let mut v = serde_json::json!({
            "id": self.entry.id,
            "order": self.entry.order,
            "keyframe": self.entry.keyframe,
            "strokes": self.entry.strokes,
            "image": self.entry.image,
            "bbox": self.entry.bbox,
            "bbox_px": self.entry.bbox_px,
            "trimmed": self.trimmed,
        });
        if let (Some(v), serde_json::Value::Object(more)) = (v.as_object_mut(), more) {
            v.extend(more);
        }
        v
    }
}

/// A session folder ready to export.
#[derive(Clone, Debug)]
pub struct Source {
    /// The session folder.
    pub dir: PathBuf,
    /// A name for the plant: the folder's name without `.sumie`.
    pub name: String,
    pub config: ElementsFile,
    pub elements: Vec<SourceElement>,
    /// The video's frame rate, when the session recorded it and its arrival map.
    pub fps: Option<f64>,
    /// Why the replay is off for this session (no arrival map, say), in words for the user.
    pub no_replay: Option<String>,
    /// The paper's colour in the scan (sRGB), behind the ink at rest.
    pub paper: [u8; 3],
}

impl Source {
    /// Reads and checks the session folder `dir`.
    pub fn load(dir: &Path) -> Result<Self, ExportError> {
        let path = dir.join(ELEMENTS_JSON);
        if !path.is_file() {
            return Err(ExportError::MissingConfig { path });
        }
        let text = std::fs::read_to_string(&path).map_err(|source| ExportError::Read {
            path: path.clone(),
            source,
        })?;
        let config = parse_config(&path, &text)?;
        let (arrival, no_replay) = arrival(dir, &config);
        let crops = config
            .elements
            .iter()
            .enumerate()
            .map(|(i, entry)| {
                let image = crate::confine::within(
                    dir,
                    &entry.image,
                    &path,
                    &format!("elements[{i}].image"),
                )?;
                read_crop(&image, entry)
            })
            .collect::<Result<Vec<_>, ExportError>>()?;
        let owned = Owned::of(&config, &crops);
        let mut elements = Vec::with_capacity(config.elements.len());
        for (entry, rgba) in config.elements.iter().zip(crops) {
            elements.push(load_element(
                dir,
                entry,
                rgba,
                &config,
                &owned,
                arrival.as_ref(),
            )?);
        }
        let paper = paper(&elements);
        Ok(Self {
            dir: std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_owned()),
            name: plant_name(dir),
            fps: arrival.as_ref().and(config.fps),
            config,
            elements,
            no_replay,
            paper,
        })
    }

    /// The elements that make the plant (not the inscriptions).
    pub fn plant_elements(&self) -> impl Iterator<Item = (usize, &SourceElement)> {
        self.elements
            .iter()
            .enumerate()
            .filter(|(_, e)| e.entry.role == Role::Plant)
    }

    /// The plant's ink extent in scan pixels, top to bottom: what [`super::ExportOptions`]'s
    /// height measures.
    #[must_use]
    pub fn extent_px(&self) -> f64 {
        let top = self
            .elements
            .iter()
            .map(|e| e.bbox.y)
            .fold(f64::INFINITY, f64::min);
        let bottom = self
            .elements
            .iter()
            .map(|e| e.bbox.y + e.bbox.height)
            .fold(f64::NEG_INFINITY, f64::max);
        ((bottom - top) * f64::from(self.config.scan.height)).max(1.0)
    }
}

/// `text` as the `elements.json` at `path`, parsed and checked (not its images).
pub fn parse_config(path: &Path, text: &str) -> Result<ElementsFile, ExportError> {
    let invalid = |why: String| ExportError::InvalidConfig {
        path: path.to_owned(),
        why,
    };
    let config: ElementsFile = serde_json::from_str(text).map_err(|e| invalid(e.to_string()))?;
    check_config(&config).map_err(invalid)?;
    Ok(config)
}

/// The session's arrival map, or why there is none (the export goes on without a replay).
fn arrival(dir: &Path, config: &ElementsFile) -> (Option<ArrivalMap>, Option<String>) {
    let path = dir.join(ARRIVAL_PNG);
    if !path.is_file() {
        return (
            None,
            Some(format!(
                "replay off: {} is missing (a session from before sumie timed the ink; run `sumie --auto` again to replay the painting)",
                path.display()
            )),
        );
    }
    if !config.fps.is_some_and(|f| f.is_finite() && f > 0.0) {
        return (
            None,
            Some(format!(
                "replay off: {} gives no video fps (run `sumie --auto` again to replay the painting)",
                dir.join(ELEMENTS_JSON).display()
            )),
        );
    }
    match ArrivalMap::read(&path, config.scan.width, config.scan.height) {
        Ok(m) if m.cells.iter().any(|&c| c > 0) => (Some(m), None),
        Ok(_) => (
            None,
            Some(format!("replay off: {} times no ink", path.display())),
        ),
        Err(e) => (None, Some(format!("replay off: {e}"))),
    }
}

/// The paper's colour: the median of the paper around each crop's ink.
fn paper(elements: &[SourceElement]) -> [u8; 3] {
    let mut by_channel: [Vec<u8>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    for e in elements {
        for (channel, v) in by_channel.iter_mut().zip(e.paper) {
            channel.push(v);
        }
    }
    median_rgb(&mut by_channel)
}

fn check_config(c: &ElementsFile) -> Result<(), String> {
    if c.format != ElementsFile::FORMAT {
        return Err(format!(
            "its format is {:?}, not {:?}",
            c.format,
            ElementsFile::FORMAT
        ));
    }
    if c.version != ElementsFile::VERSION {
        return Err(format!(
            "it is version {}, and this sumie reads version {}; use a newer sumie",
            c.version,
            ElementsFile::VERSION
        ));
    }
    if c.scan.width == 0 || c.scan.height == 0 {
        return Err(format!(
            "the scan's size is {}×{}",
            c.scan.width, c.scan.height
        ));
    }
    if c.elements.is_empty() {
        return Err("it lists no elements: there is nothing to export".into());
    }
    let finite = |v: f64| v.is_finite();
    if !(finite(c.anchor.x) && finite(c.anchor.y)) {
        return Err("its anchor is not a finite point".into());
    }
    let mut ids = std::collections::HashSet::new();
    for e in &c.elements {
        if !ids.insert(e.id) {
            return Err(format!("element id {} appears twice", e.id));
        }
        let b = e.bbox;
        if ![b.x, b.y, b.width, b.height].into_iter().all(finite)
            || b.width <= 0.0
            || b.height <= 0.0
        {
            return Err(format!(
                "element {}'s bbox {b:?} is empty or not finite",
                e.id
            ));
        }
        if e.bbox_px.width == 0 || e.bbox_px.height == 0 {
            return Err(format!("element {}'s bbox_px is empty", e.id));
        }
        if e.image.is_empty() || Path::new(&e.image).is_absolute() {
            return Err(format!(
                "element {}'s image {:?} must be a path relative to the session folder",
                e.id, e.image
            ));
        }
    }
    Ok(())
}

/// Which scan pixels some element's crop holds as ink.
struct Owned {
    width: u32,
    height: u32,
    ink: Vec<bool>,
}

impl Owned {
    fn of(config: &ElementsFile, crops: &[RgbaImage]) -> Self {
        let (width, height) = (config.scan.width, config.scan.height);
        let mut ink = vec![false; width as usize * height as usize];
        for (e, img) in config.elements.iter().zip(crops) {
            for (x, y, p) in img.enumerate_pixels() {
                let (sx, sy) = (e.bbox_px.x + x, e.bbox_px.y + y);
                if p.0[3] >= 128 && sx < width && sy < height {
                    ink[sy as usize * width as usize + sx as usize] = true;
                }
            }
        }
        Self { width, height, ink }
    }

    fn at(&self, x: u32, y: u32) -> bool {
        x < self.width && y < self.height && self.ink[y as usize * self.width as usize + x as usize]
    }
}

/// An element's crop, checked to be RGBA of its box's size.
fn read_crop(path: &Path, entry: &ElementEntry) -> Result<RgbaImage, ExportError> {
    let path = path.to_owned();
    if !path.is_file() {
        return Err(ExportError::MissingImage { path, id: entry.id });
    }
    // Sized from its header first: a crafted PNG claiming a huge picture is never decoded.
    let img = crate::budget::open_image(&path, crate::budget::Kind::Crop).map_err(|e| match e {
        crate::budget::BudgetError::Unreadable { why, .. }
        | crate::budget::BudgetError::Io { why, .. } => ExportError::BadImage {
            path: path.clone(),
            id: entry.id,
            why,
        },
        too_large @ crate::budget::BudgetError::TooLarge { .. } => ExportError::Budget(too_large),
    })?;
    let rgba = match img {
        DynamicImage::ImageRgba8(i) => i,
        DynamicImage::ImageRgba16(_) | DynamicImage::ImageRgba32F(_) => img.to_rgba8(),
        other => {
            return Err(ExportError::NotRgba {
                path,
                id: entry.id,
                found: format!("{:?}", other.color()),
            });
        }
    };
    if (rgba.width(), rgba.height()) != (entry.bbox_px.width, entry.bbox_px.height) {
        return Err(ExportError::ImageSize {
            path,
            id: entry.id,
            found: (rgba.width(), rgba.height()),
            expected: (entry.bbox_px.width, entry.bbox_px.height),
        });
    }
    Ok(rgba)
}

fn load_element(
    dir: &Path,
    entry: &ElementEntry,
    rgba: RgbaImage,
    config: &ElementsFile,
    owned: &Owned,
    arrival: Option<&ArrivalMap>,
) -> Result<SourceElement, ExportError> {
    let path = dir.join(&entry.image);
    let (w, h) = rgba.dimensions();
    let Some(ink) = Ink::find(&rgba) else {
        return Err(ExportError::EmptyImage { path, id: entry.id });
    };
    // The ink's bounds, and room for its soft edge.
    let (x0, y0, x1, y1) = ink.bounds;
    let (x0, y0) = (x0.saturating_sub(EDGE), y0.saturating_sub(EDGE));
    let (x1, y1) = ((x1 + EDGE).min(w), (y1 + EDGE).min(h));
    let mut cut = imageops::crop_imm(&rgba, x0, y0, x1 - x0, y1 - y0).to_image();
    for (x, y, p) in cut.enumerate_pixels_mut() {
        if ink.stray(x + x0, y + y0) {
            p.0[3] = 0;
        }
    }
    let paper = paper_of(&cut);
    let (ox, oy) = (entry.bbox_px.x + x0, entry.bbox_px.y + y0);
    soften(&mut cut, paper, |x, y| owned.at(ox + x, oy + y));
    bleed(&mut cut);
    let trimmed = ink.specks > 0;
    let side = cut.width().max(cut.height());
    if side > MAX_TEXTURE_SIDE {
        let s = f64::from(MAX_TEXTURE_SIDE) / f64::from(side);
        let (nw, nh) = (
            ((f64::from(cut.width()) * s).round() as u32).max(1),
            ((f64::from(cut.height()) * s).round() as u32).max(1),
        );
        cut = imageops::resize(&cut, nw, nh, imageops::FilterType::Triangle);
    }
    let b = entry.bbox;
    let (fw, fh) = (b.width / f64::from(w), b.height / f64::from(h));
    let bbox = BoxNorm {
        x: b.x + f64::from(x0) * fw,
        y: b.y + f64::from(y0) * fh,
        width: f64::from(x1 - x0) * fw,
        height: f64::from(y1 - y0) * fh,
    };
    let ink_points = ink
        .cells()
        .map(|(cx, cy)| [b.x + cx * fw, b.y + cy * fh])
        .collect();
    let timing = arrival.map(|m| timing(m, &cut, bbox, config, entry));
    Ok(SourceElement {
        entry: entry.clone(),
        texture: cut,
        bbox,
        trimmed,
        ink: ink_points,
        timing,
        paper,
    })
}

/// Scan pixels around the ink mask that take part of its soft edge.
const EDGE: u32 = 2;

/// The paper around the ink in `img`: the median colour where alpha is 0 (merged crops leave
/// black where no member has ink: not paper).
fn paper_of(img: &RgbaImage) -> [u8; 3] {
    let mut by_channel: [Vec<u8>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    for p in img.pixels().step_by(3) {
        if p.0[3] == 0 && p.0[..3] != [0, 0, 0] {
            for (channel, &v) in by_channel.iter_mut().zip(&p.0[..3]) {
                channel.push(v);
            }
        }
    }
    median_rgb(&mut by_channel)
}

fn median_rgb(by_channel: &mut [Vec<u8>; 3]) -> [u8; 3] {
    let mut out = [235, 230, 220];
    for (c, v) in by_channel.iter_mut().enumerate() {
        if !v.is_empty() {
            let mid = v.len() / 2;
            out[c] = *v.select_nth_unstable(mid).1;
        }
    }
    out
}

fn luma(p: &[u8]) -> f64 {
    0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2])
}

/// Takes in the ink's soft edge: a scan pixel just outside the mask, darker than the paper and
/// held by no other element, becomes the neighbouring ink's colour at the alpha that, over the
/// paper, gives the scan's tone back (or, darker than that ink, itself, whole). Without it the
/// render's strokes are thinner and paler than the scan's, most where strokes meet at the root.
fn soften(img: &mut RgbaImage, paper: [u8; 3], owned: impl Fn(u32, u32) -> bool) {
    let (w, h) = img.dimensions();
    let p = luma(&paper);
    let src = img.clone();
    let r = i64::from(EDGE);
    for y in 0..h {
        for x in 0..w {
            let px = src.get_pixel(x, y).0;
            if px[3] != 0 || px[..3] == [0, 0, 0] || owned(x, y) {
                continue;
            }
            let l = luma(&px);
            if l >= p - 4.0 {
                continue;
            }
            // The nearest ink pixel's colour.
            let mut best: Option<(i64, [u8; 4])> = None;
            for dy in -r..=r {
                for dx in -r..=r {
                    let (nx, ny) = (i64::from(x) + dx, i64::from(y) + dy);
                    if nx < 0 || ny < 0 || nx >= i64::from(w) || ny >= i64::from(h) {
                        continue;
                    }
                    let q = src.get_pixel(nx as u32, ny as u32).0;
                    let d = dx * dx + dy * dy;
                    if q[3] == 255 && best.is_none_or(|b| d < b.0) {
                        best = Some((d, q));
                    }
                }
            }
            let Some((_, ink)) = best else { continue };
            let c = luma(&ink);
            if c >= p - 4.0 {
                continue;
            }
            if l <= c {
                img.put_pixel(x, y, image::Rgba([px[0], px[1], px[2], 255]));
                continue;
            }
            let a = ((p - l) / (p - c)).clamp(0.0, 1.0);
            if a > 0.05 {
                img.put_pixel(
                    x,
                    y,
                    image::Rgba([ink[0], ink[1], ink[2], (a * 255.0).round() as u8]),
                );
            }
        }
    }
}

/// Gives every transparent pixel the colour of the nearest ink (breadth first), so filtering
/// and mipmaps that mix colours without weighting by alpha never pale the stroke's edge.
fn bleed(img: &mut RgbaImage) {
    let (w, h) = img.dimensions();
    let mut done: Vec<bool> = img.pixels().map(|p| p.0[3] > 0).collect();
    let mut front: Vec<(u32, u32)> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| done[(y * w + x) as usize])
        .collect();
    while !front.is_empty() {
        let mut next = Vec::new();
        for &(x, y) in &front {
            let c = img.get_pixel(x, y).0;
            for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                let (nx, ny) = (i64::from(x) + dx, i64::from(y) + dy);
                if nx < 0 || ny < 0 || nx >= i64::from(w) || ny >= i64::from(h) {
                    continue;
                }
                let (nx, ny) = (nx as u32, ny as u32);
                let i = (ny * w + nx) as usize;
                if !done[i] {
                    done[i] = true;
                    img.put_pixel(nx, ny, image::Rgba([c[0], c[1], c[2], 0]));
                    next.push((nx, ny));
                }
            }
        }
        front = next;
    }
}

/// When the ink of the crop `img` (at `bbox` in the scan) arrived, cell by cell.
fn timing(
    m: &ArrivalMap,
    img: &RgbaImage,
    bbox: BoxNorm,
    config: &ElementsFile,
    entry: &ElementEntry,
) -> Timing {
    let (sw, sh) = (f64::from(config.scan.width), f64::from(config.scan.height));
    let (x0, y0, w, h) = (bbox.x * sw, bbox.y * sh, bbox.width * sw, bbox.height * sh);
    let s = f64::from(m.scale);
    let cols = ((w / s).ceil() as u32).max(1);
    let rows = ((h / s).ceil() as u32).max(1);
    let (tw, th) = img.dimensions();
    // Texture pixels per scan pixel (below 1 when the crop was scaled down).
    let (kx, ky) = (f64::from(tw) / w.max(1e-9), f64::from(th) / h.max(1e-9));
    let mut frames: Vec<Option<u64>> = vec![None; (cols * rows) as usize];
    for j in 0..rows {
        for i in 0..cols {
            let (sx0, sy0) = (f64::from(i) * s, f64::from(j) * s);
            let (px0, py0) = ((sx0 * kx) as u32, (sy0 * ky) as u32);
            let px1 = (((sx0 + s) * kx).ceil() as u32).min(tw);
            let py1 = (((sy0 + s) * ky).ceil() as u32).min(th);
            let inked =
                (py0..py1).any(|y| (px0..px1).any(|x| img.get_pixel(x, y).0[3] >= INK_ALPHA));
            if !inked {
                continue;
            }
            let (cx, cy) = (x0 + sx0 + s / 2.0, y0 + sy0 + s / 2.0);
            if cx >= 0.0 && cy >= 0.0 {
                frames[(j * cols + i) as usize] = m.at_scan(cx as u32, cy as u32);
            }
        }
    }
    let mut timed: Vec<u64> = frames.iter().flatten().copied().collect();
    let fallback = entry.frames.map_or(entry.keyframe, |f| f[1]);
    if timed.is_empty() {
        timed.push(fallback);
        frames[0] = Some(fallback);
    }
    let mid = timed.len() / 2;
    let median = *timed.select_nth_unstable(mid).1;
    let first = timed.iter().copied().min().unwrap_or(fallback);
    let last = timed.iter().copied().max().unwrap_or(fallback);
    Timing {
        cols,
        rows,
        frames: fill_nearest(&frames, cols, rows),
        first,
        last,
        median,
        uv_scale: [w / (f64::from(cols) * s), h / (f64::from(rows) * s)],
    }
}

/// Every empty cell takes the value of the nearest full one (breadth first, 8-connected).
fn fill_nearest(cells: &[Option<u64>], cols: u32, rows: u32) -> Vec<u64> {
    let mut out: Vec<Option<u64>> = cells.to_vec();
    let mut front: Vec<usize> = (0..out.len()).filter(|&i| out[i].is_some()).collect();
    while !front.is_empty() {
        let mut next = Vec::new();
        for &i in &front {
            let (x, y) = (i64::from(i as u32 % cols), i64::from(i as u32 / cols));
            for (dx, dy) in [
                (-1, 0),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (1, 1),
                (-1, 1),
                (1, -1),
            ] {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= i64::from(cols) || ny >= i64::from(rows) {
                    continue;
                }
                let j = (ny as u32 * cols + nx as u32) as usize;
                if out[j].is_none() {
                    out[j] = out[i];
                    next.push(j);
                }
            }
        }
        front = next;
    }
    out.into_iter().map(|v| v.unwrap_or(0)).collect()
}

/// The plant's name: the session folder's name without `.sumie`.
fn plant_name(dir: &Path) -> String {
    let full = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_owned());
    let name = full
        .file_name()
        .map_or_else(|| "plant".into(), |n| n.to_string_lossy().into_owned());
    let name = name.strip_suffix(".sumie").unwrap_or(&name);
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || "-_".contains(c) {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    if clean.is_empty() {
        "plant".into()
    } else {
        clean
    }
}

/// An element's ink on a grid of small cells, split into connected pieces; pieces far from the
/// rest and tiny against it are stray specks.
struct Ink {
    cell: u32,
    cols: u32,
    /// Per cell: 0 no ink, 1 kept ink, 2 a stray speck.
    state: Vec<u8>,
    /// Pixel bounds of the kept ink, `x0, y0, x1, y1` with the ends exclusive.
    bounds: (u32, u32, u32, u32),
    specks: usize,
}

impl Ink {
    fn find(img: &RgbaImage) -> Option<Self> {
        let (w, h) = img.dimensions();
        // Cells a fiftieth of the crop's long side: pieces a cell or two apart stay together.
        let cell = w.max(h).div_ceil(50).max(3);
        let (cols, rows) = (w.div_ceil(cell), h.div_ceil(cell));
        let mut mass = vec![0u32; (cols * rows) as usize];
        for (x, y, p) in img.enumerate_pixels() {
            if p.0[3] >= INK_ALPHA {
                mass[((y / cell) * cols + x / cell) as usize] += 1;
            }
        }
        let total: u64 = mass.iter().map(|&m| u64::from(m)).sum();
        if total == 0 {
            return None;
        }
        let mut label = vec![u32::MAX; mass.len()];
        let mut pieces: Vec<u64> = Vec::new();
        for start in 0..mass.len() {
            if mass[start] == 0 || label[start] != u32::MAX {
                continue;
            }
            let id = pieces.len() as u32;
            let mut sum = 0u64;
            let mut stack = vec![start];
            label[start] = id;
            while let Some(i) = stack.pop() {
                sum += u64::from(mass[i]);
                let (cx, cy) = (i64::from(i as u32 % cols), i64::from(i as u32 / cols));
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (nx, ny) = (cx + dx, cy + dy);
                        if nx < 0 || ny < 0 || nx >= i64::from(cols) || ny >= i64::from(rows) {
                            continue;
                        }
                        let j = (ny as u32 * cols + nx as u32) as usize;
                        if mass[j] > 0 && label[j] == u32::MAX {
                            label[j] = id;
                            stack.push(j);
                        }
                    }
                }
            }
            pieces.push(sum);
        }
        let largest = pieces.iter().copied().max().unwrap_or(0);
        let keep: Vec<bool> = pieces
            .iter()
            .map(|&m| m == largest || m as f64 >= SPECK_SHARE * total as f64)
            .collect();
        let state: Vec<u8> = label
            .iter()
            .map(|&l| match l {
                u32::MAX => 0,
                l if keep[l as usize] => 1,
                _ => 2,
            })
            .collect();
        let mut b: Option<(u32, u32, u32, u32)> = None;
        for (x, y, p) in img.enumerate_pixels() {
            if p.0[3] >= INK_ALPHA && state[((y / cell) * cols + x / cell) as usize] == 1 {
                b = Some(b.map_or((x, y, x + 1, y + 1), |(x0, y0, x1, y1)| {
                    (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1))
                }));
            }
        }
        Some(Self {
            cell,
            cols,
            specks: keep.iter().filter(|k| !**k).count(),
            state,
            bounds: b?,
        })
    }

    fn stray(&self, x: u32, y: u32) -> bool {
        self.state[((y / self.cell) * self.cols + x / self.cell) as usize] == 2
    }

    /// Centres of the kept cells, in the crop's pixels (edges at whole numbers).
    fn cells(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let c = f64::from(self.cell);
        self.state
            .iter()
            .enumerate()
            .filter(|(_, s)| **s == 1)
            .map(move |(i, _)| {
                let (cx, cy) = (i as u32 % self.cols, i as u32 / self.cols);
                ((f64::from(cx) + 0.5) * c, (f64::from(cy) + 0.5) * c)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgba;

    fn blob(img: &mut RgbaImage, x0: u32, y0: u32, w: u32, h: u32) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                img.put_pixel(x, y, Rgba([20, 20, 20, 255]));
            }
        }
    }

    #[test]
    fn a_far_speck_is_trimmed_off_an_element() {
        // A petal at the top of a tall box, and a 3×4 speck at its bottom (the orchid's quirk).
        let mut img = RgbaImage::new(100, 780);
        blob(&mut img, 10, 0, 80, 150);
        blob(&mut img, 40, 774, 3, 4);
        let ink = Ink::find(&img).unwrap();
        assert_eq!(ink.bounds, (10, 0, 90, 150));
        assert_eq!(ink.specks, 1);
        assert!(ink.stray(41, 775) && !ink.stray(50, 50));
    }

    #[test]
    fn two_big_pieces_of_one_element_are_both_kept() {
        let mut img = RgbaImage::new(200, 200);
        blob(&mut img, 0, 0, 50, 50);
        blob(&mut img, 150, 150, 40, 40);
        let ink = Ink::find(&img).unwrap();
        assert_eq!(ink.bounds, (0, 0, 190, 190));
        assert_eq!(ink.specks, 0);
    }

    #[test]
    fn the_soft_edge_no_other_element_holds_is_taken_in_at_the_scans_tone() {
        // Paper 200, ink 40 in the mask; next to it a pixel of 120 (the stroke's soft edge),
        // one of 20 (darker ink no crop holds) and one of 120 another element holds.
        let paper = Rgba([200, 200, 200, 0]);
        let mut img = RgbaImage::from_pixel(6, 3, paper);
        img.put_pixel(0, 1, Rgba([40, 40, 40, 255]));
        img.put_pixel(1, 1, Rgba([120, 120, 120, 0]));
        img.put_pixel(0, 0, Rgba([20, 20, 20, 0]));
        img.put_pixel(0, 2, Rgba([120, 120, 120, 0]));
        soften(&mut img, [200, 200, 200], |x, y| (x, y) == (0, 2));
        let edge = img.get_pixel(1, 1).0;
        // Over the paper, ink at half alpha gives the scan's 120 back.
        assert_eq!(&edge[..3], &[40, 40, 40]);
        assert!((i32::from(edge[3]) - 128).abs() <= 1, "{edge:?}");
        assert_eq!(img.get_pixel(0, 0).0, [20, 20, 20, 255]);
        assert_eq!(
            img.get_pixel(0, 2).0[3],
            0,
            "another element's ink stays its"
        );
        assert_eq!(img.get_pixel(4, 1).0[3], 0, "paper stays clear");
        bleed(&mut img);
        assert_eq!(
            img.get_pixel(5, 2).0,
            [40, 40, 40, 0],
            "the ink's colour under the clear paper"
        );
    }

    #[test]
    fn untimed_cells_take_the_nearest_timed_frame() {
        // 5 in the top-left corner, 9 in the bottom-right of a 4×2 grid: no cell is as near
        // to both.
        let mut cells = [None; 8];
        (cells[0], cells[7]) = (Some(5), Some(9));
        assert_eq!(fill_nearest(&cells, 4, 2), vec![5, 5, 9, 9, 5, 5, 9, 9]);
    }

    #[test]
    fn a_crop_keeps_the_scans_resolution_up_to_4096_px() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("elements")).unwrap();
        let mut entries = Vec::new();
        for (k, w) in [3000u32, 5000].into_iter().enumerate() {
            let mut img = RgbaImage::new(w, 8);
            blob(&mut img, 0, 0, w, 8);
            img.save(dir.path().join(format!("elements/e{k}.png")))
                .unwrap();
            entries.push(serde_json::json!({
                "id": k, "image": format!("elements/e{k}.png"), "order": k, "keyframe": 0,
                "strokes": 1, "bbox_px": {"x": 0, "y": 10 * k, "width": w, "height": 8},
                "bbox": {"x": 0.0, "y": 0.0, "width": f64::from(w) / 6000.0, "height": 0.001}
            }));
        }
        let file = serde_json::json!({
            "format": "sumie-elements", "version": 1,
            "scan": {"file": "scan.png", "width": 6000, "height": 8000},
            "anchor": {"x": 0.5, "y": 0.5}, "elements": entries
        });
        std::fs::write(dir.path().join(ELEMENTS_JSON), file.to_string()).unwrap();
        let s = Source::load(dir.path()).unwrap();
        assert_eq!(s.elements[0].texture.width(), 3000);
        assert_eq!(s.elements[1].texture.width(), MAX_TEXTURE_SIDE);
        assert!(
            s.no_replay
                .as_deref()
                .is_some_and(|n| n.contains("arrival.png"))
        );
    }

    #[test]
    fn a_fully_transparent_crop_has_no_ink() {
        assert!(Ink::find(&RgbaImage::new(10, 10)).is_none());
    }

    #[test]
    fn plant_names_drop_the_session_extension_and_odd_characters() {
        assert_eq!(plant_name(Path::new("/no/such/orchid.sumie")), "orchid");
        assert_eq!(plant_name(Path::new("/no/such/my plant.sumie")), "my_plant");
    }
}
