//! Every number that decides a result, in one tree of `…Params` structs: each field has a unit
//! and the reason for its default, so a threshold is a claim that can be logged, swept and
//! overridden (`--params FILE.toml`). session.json records the tree a run used.

use serde::{Deserialize, Serialize};

use super::arrival::ArrivalParams;
use super::ink::LightParams;
use super::lens::LensParams;
use super::paper::PaperParams;
use super::project::ProjectParams;
use super::register::RegisterParams;
use super::roles::RoleParams;
use super::scan::ScanParams;
use super::scan_ink::ScanInkParams;
use super::specks::SpeckParams;
use super::track::TrackParams;
use super::video::VideoParams;

/// Which method turns frames into elements.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Per-pixel ink-arrival times, clustered in time (beats the paper on hands, joins and pale ink).
    #[default]
    Arrival,
    /// The paper's literal method: thresholds, temporal AND, Hu moments, four keyframe stages.
    Paper,
}

impl Method {
    /// Every method, by name, with a line on what it is.
    pub const ALL: [(Self, &'static str, &'static str); 2] = [
        (
            Self::Arrival,
            "arrival",
            "per-pixel ink-arrival times clustered in time (the default)",
        ),
        (
            Self::Paper,
            "paper",
            "the paper's literal method: adaptive threshold, temporal AND, Hu moments, four keyframe stages",
        ),
    ];

    #[must_use]
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|m| m.0 == self)
            .map_or("arrival", |m| m.1)
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .iter()
            .find(|m| m.1 == s)
            .map(|m| m.0)
            .ok_or_else(|| format!("unknown method `{s}`; use `arrival` or `paper`"))
    }
}

/// The frame rate assumed when a container gives none (frames per second): webcams record at
/// 30. The default of `check.fallback_fps`, and what the decoder and the review fall back on.
pub const FALLBACK_FPS: f64 = 30.0;

/// Checks on the inputs as a whole.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CheckParams {
    /// A video is truncated when the decoder delivers less than this share of the frames its
    /// header claims (0–1). Containers round their frame counts, and a dropped frame or two at
    /// the end is normal; a copy cut short loses far more.
    pub min_decoded_share: f64,
    /// Headers of videos shorter than this (frames) are too rough to judge truncation by.
    pub min_frames_for_truncation: u64,
    /// Below this share (0–1) of the scan's ink seen dark at the video's end, the scan is not
    /// this painting. `scripts/bench-mismatch` measured, over every preset × seeds 1–3 (135
    /// runs): at least 0.868 for a capture's own scan, at most 0.34 for another subject's
    /// painting.
    pub min_agreement: f64,
    /// Below this share (0–1), but above `min_agreement`, the run goes on with a warning in the
    /// summary, session.json and the review: another painting of the same subject measured up
    /// to 0.804 (`scripts/bench-mismatch`), a capture's own scan at least 0.868.
    pub warn_agreement: f64,
    /// The frame rate assumed when the container gives none (frames per second): webcams
    /// record at 30.
    pub fallback_fps: f64,
}

impl Default for CheckParams {
    fn default() -> Self {
        Self {
            min_decoded_share: 0.97,
            min_frames_for_truncation: 30,
            min_agreement: 0.5,
            warn_agreement: 0.83,
            fallback_fps: FALLBACK_FPS,
        }
    }
}

/// Everything the pipeline can be told. `Default` is what a run uses unless `--params` says
/// otherwise.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Which ink method turns frames into elements: `arrival` or `paper`.
    pub method: Method,
    /// Checks on the inputs as a whole.
    pub check: CheckParams,
    /// Reading the video's frames.
    pub video: VideoParams,
    /// Finding the sheet, in the video and on the scanner bed, and the feature fit.
    pub register: RegisterParams,
    /// The camera's lens, found from the sheet's bowed edges.
    pub lens: LensParams,
    /// Following the sheet through the video.
    pub track: TrackParams,
    /// The paper's light in each rectified frame.
    pub light: LightParams,
    /// The scan as a whole.
    pub scan: ScanParams,
    /// The scan's ink, against the paper around it.
    pub scan_ink: ScanInkParams,
    /// The arrival method.
    pub arrival: ArrivalParams,
    /// The paper's literal method.
    pub paper: PaperParams,
    /// Elements at scan resolution, and the anchor.
    pub project: ProjectParams,
    /// What each element depicts: plant, signature (text) or seal.
    pub roles: RoleParams,
    /// Drops from the brush: specks on bare paper, or ink of the element they touch.
    pub specks: SpeckParams,
}

/// Why a parameters file was refused.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ParamsError {
    pub path: std::path::PathBuf,
    pub message: String,
}

impl Params {
    /// Defaults with merging of two-stroke elements switched on or off.
    #[must_use]
    pub fn with_merge(merge: bool) -> Self {
        let mut p = Self::default();
        p.set_merge(merge);
        p
    }

    /// Switches merging of two-stroke elements on or off in every method.
    pub fn set_merge(&mut self, merge: bool) {
        self.arrival.merge = merge;
        self.paper.merge = merge;
    }

    /// Whether the chosen method merges two-stroke elements.
    #[must_use]
    pub fn merges(&self) -> bool {
        match self.method {
            Method::Arrival => self.arrival.merge,
            Method::Paper => self.paper.merge,
        }
    }

    /// These parameters with a TOML file's values over them (tables as the fields nest:
    /// `[arrival]`, `dark_fraction = 0.1`). An unknown key or a wrong type is an error that
    /// names the file and the line.
    pub fn overridden_by(&self, path: &std::path::Path, text: &str) -> Result<Self, ParamsError> {
        let fail = |message: String| ParamsError {
            path: path.to_owned(),
            message,
        };
        // The text alone first, for a message with its line (missing fields are defaults).
        toml::from_str::<Self>(text).map_err(|e| fail(one_line(&e)))?;
        let mut base = toml::Table::try_from(self).map_err(|e| fail(e.to_string()))?;
        let over: toml::Table = toml::from_str(text).map_err(|e| fail(one_line(&e)))?;
        merge(&mut base, over);
        base.try_into()
            .map_err(|e: toml::de::Error| fail(one_line(&e)))
    }

    /// The fields that differ from the defaults, as `path = value (default d)`.
    #[must_use]
    pub fn changes(&self) -> Vec<String> {
        let (a, b) = (
            serde_json::to_value(self).expect("params serialise"),
            serde_json::to_value(Self::default()).expect("params serialise"),
        );
        let mut out = Vec::new();
        diff("", &a, &b, &mut out);
        out
    }
}

/// A TOML error on one line: "line 3, column 1: unknown field `x`, expected …".
fn one_line(e: &toml::de::Error) -> String {
    let text = e.to_string();
    let head = text.lines().next().unwrap_or_default();
    let message = e.message().trim();
    match head.strip_prefix("TOML parse error at ") {
        Some(at) => format!("{at}: {message}"),
        None => message.to_owned(),
    }
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

fn diff(at: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            for (k, v) in x {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                diff(&path, v, y.get(k).unwrap_or(&serde_json::Value::Null), out);
            }
        }
        _ if a != b => out.push(format!("{at} = {a} (default {b})")),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn a_file_overrides_only_what_it_names() {
        let p = Params::default()
            .overridden_by(
                Path::new("mine.toml"),
                "method = \"paper\"\n[arrival]\ndark_fraction = 0.2\n",
            )
            .unwrap();
        assert_eq!(p.method, Method::Paper);
        assert!((p.arrival.dark_fraction - 0.2).abs() < 1e-6);
        assert_eq!(p.paper, PaperParams::default());
        assert_eq!(p.changes().len(), 2, "{:?}", p.changes());
        assert!(
            p.changes()[0].starts_with("arrival.dark_fraction = 0.2"),
            "{:?}",
            p.changes()
        );
    }

    #[test]
    fn an_unknown_key_names_the_file_and_the_line() {
        let e = Params::default()
            .overridden_by(Path::new("mine.toml"), "[arrival]\n\ndark_fractoin = 0.2\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("mine.toml: line 3"), "{e}");
        assert!(e.contains("dark_fractoin"), "{e}");
    }

    #[test]
    fn a_wrong_type_is_an_error_too() {
        let e = Params::default()
            .overridden_by(Path::new("p.toml"), "[check]\nmin_agreement = \"half\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.toml: line 2"), "{e}");
    }

    #[test]
    fn the_defaults_have_no_changes_and_survive_a_round_trip() {
        assert!(Params::default().changes().is_empty());
        let text = toml::to_string(&Params::default()).unwrap();
        let back = Params::default()
            .overridden_by(Path::new("all.toml"), &text)
            .unwrap();
        assert_eq!(back, Params::default());
    }
}
