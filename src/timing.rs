//! When each bit of ink arrived: `timing/arrival.png`, a 16-bit grey image aligned with the scan
//! holding the frame index + 1 of each cell's arrival (0: no ink). The pipeline writes it, the
//! export reads it to replay the painting at the artist's tempo. Kept free of OpenCV so every
//! layer can use it.

use std::path::{Path, PathBuf};

/// Why an arrival map could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TimingError {
    #[error(
        "{path} is {got_w}×{got_h}, which is not the scan's {scan_w}×{scan_h} divided by a whole number; write it again with `sumie --auto`"
    )]
    Misaligned {
        path: PathBuf,
        got_w: u32,
        got_h: u32,
        scan_w: u32,
        scan_h: u32,
    },
    #[error("cannot write {path}: {why}")]
    Write { path: PathBuf, why: String },
    /// Too large to decode within the memory budget, or no image at all.
    #[error(transparent)]
    Budget(#[from] crate::budget::BudgetError),
}

/// Per-cell arrival frames over the scan, at `scale` scan pixels per cell.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ArrivalMap {
    pub width: u32,
    pub height: u32,
    /// Scan pixels per cell side: cell `(x, y)` covers scan pixels `[x·s, (x+1)·s)`.
    pub scale: u32,
    /// Row-major: frame index + 1 at which the cell's ink arrived, 0 where there is no ink.
    pub cells: Vec<u16>,
}

impl ArrivalMap {
    /// An empty map (no ink anywhere) over a `scan_w`×`scan_h` scan at `scale`.
    #[must_use]
    pub fn empty(scan_w: u32, scan_h: u32, scale: u32) -> Self {
        let scale = scale.max(1);
        let (width, height) = (scan_w.div_ceil(scale), scan_h.div_ceil(scale));
        Self {
            width,
            height,
            scale,
            cells: vec![0; (width * height) as usize],
        }
    }

    /// Marks cell `i` as arrived at video frame `frame` (saturating at the format's range).
    pub fn set(&mut self, i: usize, frame: u64) {
        self.cells[i] = u16::try_from(frame + 1).unwrap_or(u16::MAX);
    }

    /// The frame at which the ink at scan pixel `(x, y)` arrived, if there is ink there.
    #[must_use]
    pub fn at_scan(&self, x: u32, y: u32) -> Option<u64> {
        let (cx, cy) = (x / self.scale, y / self.scale);
        if cx >= self.width || cy >= self.height {
            return None;
        }
        match self.cells[(cy * self.width + cx) as usize] {
            0 => None,
            v => Some(u64::from(v) - 1),
        }
    }

    /// Writes the map as a 16-bit grey PNG, creating its folder.
    pub fn write(&self, path: &Path) -> Result<(), TimingError> {
        let fail = |why: String| TimingError::Write {
            path: path.to_owned(),
            why,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| fail(e.to_string()))?;
        }
        let img: image::ImageBuffer<image::Luma<u16>, Vec<u16>> =
            image::ImageBuffer::from_raw(self.width, self.height, self.cells.clone())
                .expect("cells hold width × height values");
        img.save(path).map_err(|e| fail(e.to_string()))
    }

    /// Reads the map at `path` for a `scan_w`×`scan_h` scan, finding its scale from its size.
    pub fn read(path: &Path, scan_w: u32, scan_h: u32) -> Result<Self, TimingError> {
        // A session folder may come from anyone: its size is checked before it is decoded.
        let img = crate::budget::open_image(path, crate::budget::Kind::Crop)?.into_luma16();
        let (w, h) = img.dimensions();
        let misaligned = || TimingError::Misaligned {
            path: path.to_owned(),
            got_w: w,
            got_h: h,
            scan_w,
            scan_h,
        };
        if w == 0 || h == 0 {
            return Err(misaligned());
        }
        let scale = (f64::from(scan_w) / f64::from(w)).round().max(1.0) as u32;
        if scan_w.div_ceil(scale) != w || scan_h.div_ceil(scale) != h {
            return Err(misaligned());
        }
        Ok(Self {
            width: w,
            height: h,
            scale,
            cells: img.into_raw(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_round_trips_through_its_png_and_answers_in_scan_pixels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("timing/arrival.png");
        let mut m = ArrivalMap::empty(1001, 1500, 4);
        assert_eq!((m.width, m.height), (251, 375));
        m.set(0, 0);
        m.set(251 + 2, 70_000);
        m.write(&path).unwrap();
        let back = ArrivalMap::read(&path, 1001, 1500).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.at_scan(3, 3), Some(0));
        assert_eq!(back.at_scan(4, 0), None);
        assert_eq!(back.at_scan(9, 5), Some(u64::from(u16::MAX) - 1));
        assert_eq!(back.at_scan(5000, 5), None);
    }

    #[test]
    fn a_map_for_another_scan_size_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("arrival.png");
        ArrivalMap::empty(1000, 1000, 4).write(&path).unwrap();
        let e = ArrivalMap::read(&path, 1000, 1400).unwrap_err().to_string();
        assert!(e.contains("arrival.png") && e.contains("1000×1400"), "{e}");
    }
}
