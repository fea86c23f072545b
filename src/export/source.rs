//! A session folder read for export: `elements.json` validated and every element's RGBA crop
//! checked, trimmed of stray specks (a pale element's box can pick up far-off cells) and
//! capped in size. Errors name the file; everything after this step works on sound data.

use std::path::{Path, PathBuf};

use image::{DynamicImage, RgbaImage, imageops};

use super::ExportError;
use crate::scene::ELEMENTS_JSON;
use crate::scene::{BoxNorm, ElementEntry, ElementsFile};

/// The longest side a texture keeps; larger crops (from very high-resolution scans) are scaled
/// down so a scene stays light enough for real-time engines.
pub const MAX_TEXTURE_SIDE: u32 = 2048;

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
        let mut elements = Vec::with_capacity(config.elements.len());
        for (i, entry) in config.elements.iter().enumerate() {
            let image =
                crate::confine::within(dir, &entry.image, &path, &format!("elements[{i}].image"))?;
            elements.push(load_element(&image, entry)?);
        }
        Ok(Self {
            dir: std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_owned()),
            name: plant_name(dir),
            config,
            elements,
        })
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

fn load_element(path: &Path, entry: &ElementEntry) -> Result<SourceElement, ExportError> {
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
    let (w, h) = rgba.dimensions();
    let Some(ink) = Ink::find(&rgba) else {
        return Err(ExportError::EmptyImage { path, id: entry.id });
    };
    let (x0, y0, x1, y1) = ink.bounds;
    let mut cut = imageops::crop_imm(&rgba, x0, y0, x1 - x0, y1 - y0).to_image();
    for (x, y, p) in cut.enumerate_pixels_mut() {
        if ink.stray(x + x0, y + y0) {
            p.0[3] = 0;
        }
    }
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
    Ok(SourceElement {
        entry: entry.clone(),
        texture: cut,
        bbox,
        trimmed,
        ink: ink_points,
    })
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
    fn a_fully_transparent_crop_has_no_ink() {
        assert!(Ink::find(&RgbaImage::new(10, 10)).is_none());
    }

    #[test]
    fn plant_names_drop_the_session_extension_and_odd_characters() {
        assert_eq!(plant_name(Path::new("/no/such/orchid.sumie")), "orchid");
        assert_eq!(plant_name(Path::new("/no/such/my plant.sumie")), "my_plant");
    }
}
