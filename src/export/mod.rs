//! Export (the paper's section 5): a session folder's elements become a Blender scene
//! (`scene.py`, with soft-body stiffness, keyframed wind and the paint-on replay) and a glTF
//! scene (`plant.glb`, elements appearing as painted, then a sway), written whole into
//! `DIR/scene/`; [`compose`] places several plants in one static scene. [`export`] is what
//! `sumie export`, `--auto`, the TUI and `sumie watch` call; [`preview`] renders it headless.
//!
//! - [`source`] reads and checks the session; [`shape`] meshes each element's ink; [`plant`]
//!   places it in metres and finds what grows from what;
//! - [`blender`] and [`gltf`] draw that one model; [`wind`] and [`replay`] hold the scenarios
//!   and the timeline both use.

pub mod blender;
pub mod compose;
pub mod gltf;
pub mod plant;
pub mod preview;
pub mod replay;
pub mod shape;
pub mod source;
pub mod wind;

use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

pub use compose::compose;
pub use plant::Inscriptions;
pub use replay::{BadReplay, Replay};
pub use wind::{UnknownWind, Wind};

use blender::{ReplayData, SceneOptions};
use plant::{Framing, PlantSpec, Scene};
use source::Source;

/// The folder `export` writes inside the session folder.
pub const SCENE_DIR: &str = "scene";
/// The Blender script.
pub const SCRIPT: &str = "scene.py";
/// The glTF scene of one plant (`sumie export`).
pub const PLANT_GLB: &str = "plant.glb";
/// The glTF scene of a composed scene (`sumie scene compose`).
pub const SCENE_GLB: &str = "scene.glb";
/// The scene's data as the script embeds it, for tools and curious readers.
pub const SCENE_JSON: &str = "scene.json";
/// The trimmed element textures the script loads.
pub const TEXTURES_DIR: &str = "textures";

/// How to export.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExportOptions {
    /// The wind scenario the scene starts with (every scenario is in the scene).
    pub wind: Wind,
    /// The plant's height, top of the ink to the bottom, in metres.
    pub height_m: f64,
    /// How the scene replays the painting before the wind.
    pub replay: Replay,
    /// How much gravity droops long thin leaves: 0 none, 1 the default, 2 twice as much.
    pub droop: f64,
    /// A floor under the plant, with its contact shadow.
    pub floor: bool,
    /// Inscriptions (signature, seal): left out, or flat decals.
    pub inscriptions: Inscriptions,
}

/// The most droop asked for.
pub const MAX_DROOP: f64 = 4.0;

impl Default for ExportOptions {
    /// A breeze, a plant half a metre tall, the painting replayed at the artist's tempo, the
    /// default droop, a floor, inscriptions left out.
    fn default() -> Self {
        Self {
            wind: Wind::Breeze,
            height_m: 0.5,
            replay: Replay::default(),
            droop: 1.0,
            floor: true,
            inscriptions: Inscriptions::Omit,
        }
    }
}

/// What an export wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportReport {
    /// The folder written (`DIR/scene`, or compose's `--out`).
    pub dir: PathBuf,
    /// The Blender script.
    pub script: PathBuf,
    /// The glTF binary.
    pub glb: PathBuf,
    /// The scene's data as JSON.
    pub data: PathBuf,
    /// How many textures `textures/` holds.
    pub textures: usize,
    pub plants: usize,
    /// Elements over all plants (a Blender object and a glTF mesh node each).
    pub elements: usize,
    /// Ids of the elements whose crop had stray specks cut off (in a composed scene, once per
    /// session that has them).
    pub trimmed: Vec<u32>,
    pub wind: Wind,
    /// The replay the scene starts with (off when the session cannot replay).
    pub replay: Replay,
    /// Inscriptions put in as decals.
    pub decals: usize,
    /// What the user should know (why the replay is off, say).
    pub notes: Vec<String>,
}

impl fmt::Display for ExportReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} element{} in {} plant{} (wind {}, replay {}{}{}) to {}: {}, {}",
            self.elements,
            if self.elements == 1 { "" } else { "s" },
            self.plants,
            if self.plants == 1 { "" } else { "s" },
            self.wind,
            self.replay,
            if self.decals == 0 {
                String::new()
            } else {
                format!(
                    ", {} inscription decal{}",
                    self.decals,
                    if self.decals == 1 { "" } else { "s" }
                )
            },
            if self.trimmed.is_empty() {
                String::new()
            } else {
                format!(", {} trimmed of stray specks", self.trimmed.len())
            },
            self.dir.display(),
            file_name(&self.script),
            file_name(&self.glb),
        )?;
        for n in &self.notes {
            write!(f, "; {n}")?;
        }
        Ok(())
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Why an export stopped. Each names the file and says what to do.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(
        "{} is missing: is {} a sumie session folder? (make one with `sumie --auto VIDEO SCAN --out DIR`)",
        path.display(),
        path.parent().map_or_else(String::new, |p| p.display().to_string())
    )]
    MissingConfig { path: PathBuf },
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} is not a valid sumie elements.json: {why}", path.display())]
    InvalidConfig { path: PathBuf, why: String },
    #[error("{} is missing: elements.json names it as element {id}'s image", path.display())]
    MissingImage { path: PathBuf, id: u32 },
    #[error("{} (element {id}) is not a readable image: {why}", path.display())]
    BadImage { path: PathBuf, id: u32, why: String },
    #[error(
        "{} (element {id}) is {found}, not RGBA: element images need an alpha channel, 0 off the element",
        path.display()
    )]
    NotRgba {
        path: PathBuf,
        id: u32,
        found: String,
    },
    #[error(
        "{} (element {id}) is {}×{} pixels but elements.json's bbox_px says {}×{}",
        path.display(), found.0, found.1, expected.0, expected.1
    )]
    ImageSize {
        path: PathBuf,
        id: u32,
        found: (u32, u32),
        expected: (u32, u32),
    },
    #[error("{} (element {id}) is fully transparent: it has no ink to export", path.display())]
    EmptyImage { path: PathBuf, id: u32 },
    #[error("the plant's height must be a positive number of metres, not {0}")]
    BadHeight(f64),
    #[error("--droop {0}: give a number from 0 (no droop) to {MAX_DROOP} (1 is the default)")]
    BadDroop(f64),
    #[error(transparent)]
    UnknownWind(#[from] UnknownWind),
    #[error("{}: {why}", path.display())]
    Layout { path: PathBuf, why: String },
    #[error("{} names the session {}, which cannot be exported: {source}", layout.display(), session.display())]
    LayoutSession {
        layout: PathBuf,
        session: PathBuf,
        source: Box<ExportError>,
    },
    #[error(
        "{} holds files that are not a sumie scene (no {SCRIPT}); choose an empty or new folder",
        path.display()
    )]
    OutOccupied { path: PathBuf },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Outside(#[from] crate::confine::Outside),
    #[error(transparent)]
    Budget(crate::budget::BudgetError),
}

/// Long steps report `(step, done, total)`.
pub type Progress<'a> = &'a mut dyn FnMut(&'static str, u64, u64);

/// Exports the session folder `dir` into `dir/scene/`: `scene.py`, `plant.glb`, `scene.json`
/// and `textures/`. The folder is written beside it under a temporary name and renamed into
/// place, so `scene/` is never half-written; an earlier `scene/` is replaced.
pub fn export(
    dir: &Path,
    opts: &ExportOptions,
    progress: Progress,
) -> Result<ExportReport, ExportError> {
    if !(opts.height_m.is_finite() && opts.height_m > 0.0) {
        return Err(ExportError::BadHeight(opts.height_m));
    }
    if !(0.0..=MAX_DROOP).contains(&opts.droop) {
        return Err(ExportError::BadDroop(opts.droop));
    }
    progress("read", 0, 1);
    let source = Source::load(dir)?;
    progress("read", 1, 1);
    let mut notes: Vec<String> = source.no_replay.iter().cloned().collect();
    let mut scene = Scene::new(&source.name, opts.wind, Framing::Scan);
    let mut spec = PlantSpec::whole(&source, opts.height_m);
    spec.inscriptions = opts.inscriptions;
    let inscriptions = source.elements.len() - source.plant_elements().count();
    if inscriptions > 0 && opts.inscriptions == Inscriptions::Omit {
        notes.push(format!(
            "{inscriptions} inscription{} (signature or seal) left out of the plant (--inscriptions decal keeps them as flat decals)",
            if inscriptions == 1 { "" } else { "s" }
        ));
    }
    let s = scene.add_source(source);
    scene.add_plant(s, &spec);
    let replay = replay_data(&scene, opts.replay);
    let scene_opts = SceneOptions {
        replay,
        floor: opts.floor,
        droop: opts.droop,
        notes,
    };
    write_scene(
        &dir.join(SCENE_DIR),
        &scene,
        PLANT_GLB,
        &scene_opts,
        progress,
    )
}

/// The painting's clock for `scene`'s first plant: the video frames its ink (and its decals')
/// arrived in, if the session timed them.
fn replay_data(scene: &Scene, replay: Replay) -> Option<ReplayData> {
    let p = scene.plants.first()?;
    let src = &scene.sources[p.source];
    let fps = src.fps?;
    let timings: Vec<_> = p
        .elements
        .iter()
        .chain(&p.decals)
        .filter_map(|e| src.elements[e.source].timing.as_ref())
        .collect();
    Some(ReplayData {
        replay,
        video_fps: fps,
        first: timings.iter().map(|t| t.first).min()?,
        last: timings.iter().map(|t| t.last).max()?,
    })
}

/// Writes `scene` into the folder `out` (textures, script, data, `glb_name`), whole or not at
/// all ([`crate::publish::publish_dir`]: an earlier folder there comes back on failure).
pub(crate) fn write_scene(
    out: &Path,
    scene: &Scene,
    glb_name: &str,
    opts: &SceneOptions,
    progress: Progress,
) -> Result<ExportReport, ExportError> {
    crate::publish::publish_dir(out, |tmp| fill(tmp, scene, glb_name, opts, progress))?;
    let trimmed = scene
        .textures
        .iter()
        .map(|&(s, k)| &scene.sources[s].elements[k])
        .filter(|e| e.trimmed)
        .map(|e| e.entry.id)
        .collect();
    Ok(ExportReport {
        dir: out.to_owned(),
        script: out.join(SCRIPT),
        glb: out.join(glb_name),
        data: out.join(SCENE_JSON),
        textures: scene.textures.len(),
        plants: scene.plants.len(),
        elements: scene.element_count(),
        trimmed,
        wind: scene.wind,
        replay: opts.replay.map_or(Replay::Off, |r| r.replay),
        decals: scene.plants.iter().map(|p| p.decals.len()).sum(),
        notes: opts.notes.clone(),
    })
}

fn fill(
    tmp: &Path,
    scene: &Scene,
    glb_name: &str,
    opts: &SceneOptions,
    progress: Progress,
) -> Result<(), ExportError> {
    let textures = tmp.join(TEXTURES_DIR);
    fs::create_dir_all(&textures).map_err(|source| ExportError::Write {
        path: textures.clone(),
        source,
    })?;
    let n = scene.textures.len() as u64;
    let mut pngs = Vec::with_capacity(scene.textures.len());
    for (t, &(s, k)) in scene.textures.iter().enumerate() {
        progress("textures", t as u64, n);
        let element = &scene.sources[s].elements[k];
        let name = scene.texture_name(t);
        let png = encode(
            image::DynamicImage::ImageRgba8(element.texture.clone()),
            &textures.join(&name),
        )?;
        write_file(&textures.join(&name), &png)?;
        pngs.push(png);
        if let Some(timing) = &element.timing {
            let path = textures.join(blender::timing_name(&name));
            let png = encode(image::DynamicImage::ImageLuma16(timing.image()), &path)?;
            write_file(&path, &png)?;
        }
    }
    progress("textures", n, n);
    progress("scene", 0, 2);
    let data = blender::scene_json(scene, TEXTURES_DIR, opts);
    let mut json = serde_json::to_string_pretty(&data).expect("scene JSON serialises");
    json.push('\n');
    write_file(&tmp.join(SCENE_JSON), json.as_bytes())?;
    write_file(&tmp.join(SCRIPT), blender::script(&data).as_bytes())?;
    progress("scene", 1, 2);
    let timeline = opts.replay.map_or(replay::Timeline::OFF, |r| {
        replay::Timeline::new(r.replay, r.video_fps, r.first, r.last)
    });
    write_file(&tmp.join(glb_name), &gltf::glb(scene, &pngs, &timeline))?;
    progress("scene", 2, 2);
    Ok(())
}

/// `img` as PNG bytes (for the file `path`, named if it fails).
fn encode(img: image::DynamicImage, path: &Path) -> Result<Vec<u8>, ExportError> {
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| ExportError::Write {
            path: path.to_owned(),
            source: std::io::Error::other(e),
        })?;
    Ok(png)
}

/// Writes and syncs a file, so the rename that publishes the folder publishes whole files.
fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    Ok(crate::publish::write_file(path, bytes)?)
}

impl From<crate::publish::WriteError> for ExportError {
    fn from(e: crate::publish::WriteError) -> Self {
        Self::Write {
            path: e.path,
            source: e.io,
        }
    }
}
