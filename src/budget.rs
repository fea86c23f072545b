//! Pixel budgets, checked from a file's header before anything is decoded, so a small file
//! claiming a huge picture (a crafted PNG, a broken video header) is refused instead of
//! taking gigabytes. The figures keep a whole run (pipeline and export) within 600 MB.
//!
//! How the scan budget was set (`scripts/bench-memory`): peak memory of `sumie --auto` on the
//! orchid capture, its scan and video resized, grows with the scan and with the frames' size.
//! With 640×480 frames: 140 MB at 3 MP, 235 MB at 12 MP, 353 MB at 20 MP. With 1920×1080
//! frames, the largest working size: 546 MB at 12 MP, 619 MB at 16 MP, 687 MB at 20 MP. So
//! 12 MP keeps every capture under 600 MB; a 4K video is read at half size (488 MB at 12 MP).

use std::io::BufReader;
use std::path::{Path, PathBuf};

/// The memory a run stays within, in MB.
pub const PEAK_MB: u64 = 600;
/// The largest scan, in pixels (an A4 sheet at about 350 dpi).
pub const MAX_SCAN_PIXELS: u64 = 12_000_000;
/// The largest image in a session folder (an element crop is at most the scan).
pub const MAX_IMAGE_PIXELS: u64 = MAX_SCAN_PIXELS;
/// The largest video frame, in pixels: 4096×2304, so DCI and UHD 4K fit.
pub const MAX_VIDEO_PIXELS: u64 = 4096 * 2304;
/// The most frames a video may claim: 12 hours at 60 fps.
pub const MAX_VIDEO_FRAMES: u64 = 12 * 3600 * 60;

/// What an image is, for the limit and the advice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Scan,
    /// An image in a session folder (an element crop).
    Crop,
}

impl Kind {
    fn noun(self) -> &'static str {
        match self {
            Self::Scan => "scans",
            Self::Crop => "element images",
        }
    }

    fn max(self) -> u64 {
        match self {
            Self::Scan => MAX_SCAN_PIXELS,
            Self::Crop => MAX_IMAGE_PIXELS,
        }
    }

    fn advice(self) -> &'static str {
        match self {
            Self::Scan => {
                "scan at a lower resolution (300 dpi is plenty; an A4 sheet is then 8.7 megapixels)"
            }
            Self::Crop => {
                "this session folder was not made by sumie from a scan it accepts; make it again"
            }
        }
    }
}

/// An image too large to decode within the budget, or whose header cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum BudgetError {
    #[error(
        "{} is {width}×{height} px ({:.1} megapixels); sumie reads {} up to {:.0} megapixels, so a run stays within {PEAK_MB} MB of memory: {}",
        path.display(),
        f64::from(*width) * f64::from(*height) / 1e6,
        kind.noun(),
        kind.max() as f64 / 1e6,
        kind.advice()
    )]
    TooLarge {
        path: PathBuf,
        kind: Kind,
        width: u32,
        height: u32,
    },
    #[error("{} is not an image sumie can read (PNG, JPEG or TIFF): {why}", path.display())]
    Unreadable { path: PathBuf, why: String },
    #[error("cannot read {}: {why}", path.display())]
    Io { path: PathBuf, why: String },
}

/// Opens `path` only if it is a regular file (a pipe would block the read for good).
fn open_file(path: &Path) -> Result<std::fs::File, BudgetError> {
    let io = |why: String| BudgetError::Io {
        path: path.to_owned(),
        why,
    };
    let meta = std::fs::metadata(path).map_err(|e| io(e.to_string()))?;
    if !meta.is_file() {
        return Err(io("it is not a regular file".into()));
    }
    std::fs::File::open(path).map_err(|e| io(e.to_string()))
}

fn reader(path: &Path) -> Result<image::ImageReader<BufReader<std::fs::File>>, BudgetError> {
    image::ImageReader::new(BufReader::new(open_file(path)?))
        .with_guessed_format()
        .map_err(|e| BudgetError::Io {
            path: path.to_owned(),
            why: e.to_string(),
        })
}

/// The image's size from its header, checked against the budget; nothing is decoded.
pub fn check_image(path: &Path, kind: Kind) -> Result<(u32, u32), BudgetError> {
    let (width, height) = reader(path)?
        .into_dimensions()
        .map_err(|e| BudgetError::Unreadable {
            path: path.to_owned(),
            why: e.to_string(),
        })?;
    if u64::from(width) * u64::from(height) > kind.max() {
        return Err(BudgetError::TooLarge {
            path: path.to_owned(),
            kind,
            width,
            height,
        });
    }
    Ok((width, height))
}

/// Decodes the image at `path` once its header is within the budget, with the decoder held to
/// it too (a header that lies about its size cannot allocate more).
pub fn open_image(path: &Path, kind: Kind) -> Result<image::DynamicImage, BudgetError> {
    let (w, h) = check_image(path, kind)?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(w);
    limits.max_image_height = Some(h);
    // The largest decoded form sumie reads: 16-bit RGBA.
    limits.max_alloc = Some(kind.max() * 8);
    let mut r = reader(path)?;
    r.limits(limits);
    r.decode().map_err(|e| BudgetError::Unreadable {
        path: path.to_owned(),
        why: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG claiming `w`×`h` pixels with next to no picture data: what a crafted file is.
    fn lying_png(path: &Path, w: u32, h: u32) {
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&w.to_be_bytes());
        ihdr.extend_from_slice(&h.to_be_bytes());
        ihdr.extend_from_slice(&[8, 6, 0, 0, 0]);
        let mut bytes = b"\x89PNG\r\n\x1a\n".to_vec();
        // An empty zlib stream, then the end.
        for (kind, data) in [
            (&b"IHDR"[..], &ihdr[..]),
            (b"IDAT", &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]),
            (b"IEND", &[]),
        ] {
            let mut chunk = kind.to_vec();
            chunk.extend_from_slice(data);
            bytes.extend_from_slice(&(data.len() as u32).to_be_bytes());
            bytes.extend_from_slice(&chunk);
            bytes.extend_from_slice(&crc32(&chunk).to_be_bytes());
        }
        std::fs::write(path, bytes).unwrap();
    }

    fn crc32(data: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in data {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    #[test]
    fn a_small_file_claiming_a_huge_picture_is_refused_before_decoding() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("scan.png");
        lying_png(&p, 30_000, 30_000);
        assert!(std::fs::metadata(&p).unwrap().len() < 100, "a tiny file");
        let e = open_image(&p, Kind::Scan).unwrap_err().to_string();
        for needle in [
            "scan.png",
            "30000×30000",
            "900.0 megapixels",
            "12 megapixels",
            "600 MB",
        ] {
            assert!(e.contains(needle), "{needle:?} not in {e}");
        }
        let e = check_image(&p, Kind::Crop).unwrap_err().to_string();
        assert!(e.contains("element images"), "{e}");
    }

    #[test]
    fn an_image_within_the_budget_decodes_and_a_lie_within_it_fails_cleanly() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("ok.png");
        image::RgbaImage::new(40, 30).save(&p).unwrap();
        assert_eq!(check_image(&p, Kind::Crop).unwrap(), (40, 30));
        assert_eq!(open_image(&p, Kind::Crop).unwrap().width(), 40);
        let lie = tmp.path().join("lie.png");
        lying_png(&lie, 3_000, 3_000);
        let e = open_image(&lie, Kind::Crop).unwrap_err().to_string();
        assert!(e.contains("lie.png") && e.contains("not an image"), "{e}");
    }

    #[test]
    fn only_regular_files_are_opened() {
        let tmp = tempfile::tempdir().unwrap();
        let fifo = tmp.path().join("scan.png");
        assert!(
            std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success()
        );
        let e = check_image(&fifo, Kind::Scan).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let e = check_image(&tmp.path().join("none.png"), Kind::Scan)
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.png"), "{e}");
    }
}
