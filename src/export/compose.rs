//! Static scenes (the paper's figure 11): a layout file places several sessions' plants, clones
//! them with random variation by seed, and drops or keeps elements by id; the result is the same
//! two outputs as an export. The layout is read in two steps: [`RawLayout`] mirrors the TOML,
//! [`Layout`] is checked and is what the code uses.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use super::blender::SceneOptions;
use super::plant::{Framing, PlantSpec, Scene};
use super::source::Source;
use super::{ExportError, ExportReport, Progress, SCENE_GLB, SCRIPT, Wind, write_scene};

/// An example layout, for `--help` and the README.
pub const EXAMPLE: &str = r#"# sumie scene compose LAYOUT.toml --out DIR
name = "garden"        # the scene's name (default: the layout file's name)
wind = "gusty"         # calm, breeze (default), gusty or storm
seed = 7               # the same seed gives the same clones
height = 0.5           # default plant height, metres

[[plant]]
session = "orchid.sumie"   # a session folder, relative to this file
position = [0.0, 0.0]      # metres: x to the right, y away from the viewer
rotation = 0.0             # degrees about the vertical
drop = [7, 8]              # leave these element ids out (or: keep = [0, 1, 2])
clones = 2                 # two more, scattered around position
spread = 0.6               # clones stand within this many metres of position
vary = 0.15                # clones vary: size ±15%, turn ±9°, each element leans ±3°

[[plant]]
session = "bamboo.sumie"
position = [0.5, 0.3]
height = 0.8
mirror = true              # flipped left to right
"#;

/// The layout file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLayout {
    pub name: Option<String>,
    pub wind: Option<Wind>,
    pub seed: Option<u64>,
    pub height: Option<f64>,
    #[serde(default)]
    pub plant: Vec<RawPlant>,
}

/// One `[[plant]]` table as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPlant {
    pub session: PathBuf,
    pub position: Option<[f64; 2]>,
    pub height: Option<f64>,
    pub rotation: Option<f64>,
    pub mirror: Option<bool>,
    pub drop: Option<Vec<u32>>,
    pub keep: Option<Vec<u32>>,
    pub clones: Option<u32>,
    pub spread: Option<f64>,
    pub vary: Option<f64>,
}

/// A checked layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub name: String,
    pub wind: Wind,
    pub seed: u64,
    pub plants: Vec<LayoutPlant>,
}

/// Which elements of a session a plant shows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pick {
    All,
    Drop(Vec<u32>),
    Keep(Vec<u32>),
}

impl Pick {
    fn includes(&self, id: u32) -> bool {
        match self {
            Self::All => true,
            Self::Drop(ids) => !ids.contains(&id),
            Self::Keep(ids) => ids.contains(&id),
        }
    }

    fn ids(&self) -> &[u32] {
        match self {
            Self::All => &[],
            Self::Drop(ids) | Self::Keep(ids) => ids,
        }
    }
}

/// A checked `[[plant]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutPlant {
    /// The session folder, resolved against the layout file's folder.
    pub session: PathBuf,
    pub position: [f64; 2],
    pub height_m: f64,
    /// Radians.
    pub rotation: f64,
    pub mirror: bool,
    pub pick: Pick,
    pub clones: u32,
    pub spread: f64,
    pub vary: f64,
}

/// The most clones one plant may have.
pub const MAX_CLONES: u32 = 200;

impl Layout {
    /// Reads and checks the layout file `path`.
    pub fn read(path: &Path) -> Result<Self, ExportError> {
        let text = std::fs::read_to_string(path).map_err(|source| ExportError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Checks `text`, the layout file `path`.
    pub fn parse(path: &Path, text: &str) -> Result<Self, ExportError> {
        let bad = |why: String| ExportError::Layout {
            path: path.to_owned(),
            why,
        };
        let raw: RawLayout = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let default_height = raw.height.unwrap_or(0.5);
        if !(default_height.is_finite() && default_height > 0.0) {
            return Err(bad(format!(
                "height = {default_height}: a plant's height must be a positive number of metres"
            )));
        }
        if raw.plant.is_empty() {
            return Err(bad(
                "no [[plant]] tables: a layout places at least one plant (see sumie scene compose --help)"
                    .into(),
            ));
        }
        let mut plants = Vec::with_capacity(raw.plant.len());
        for (i, p) in raw.plant.into_iter().enumerate() {
            let at = format!("[[plant]] {} ({})", i + 1, p.session.display());
            let height_m = p.height.unwrap_or(default_height);
            if !(height_m.is_finite() && height_m > 0.0) {
                return Err(bad(format!(
                    "{at}: height = {height_m} must be a positive number of metres"
                )));
            }
            let pick = match (p.drop, p.keep) {
                (Some(_), Some(_)) => {
                    return Err(bad(format!("{at}: give drop or keep, not both")));
                }
                (Some(d), None) => Pick::Drop(d),
                (None, Some(k)) => Pick::Keep(k),
                (None, None) => Pick::All,
            };
            let clones = p.clones.unwrap_or(0);
            if clones > MAX_CLONES {
                return Err(bad(format!(
                    "{at}: clones = {clones}; at most {MAX_CLONES}"
                )));
            }
            let spread = p.spread.unwrap_or(height_m);
            if !(spread.is_finite() && spread >= 0.0) {
                return Err(bad(format!(
                    "{at}: spread = {spread} must be 0 or more metres"
                )));
            }
            let vary = p.vary.unwrap_or(0.1);
            if !(0.0..=1.0).contains(&vary) {
                return Err(bad(format!("{at}: vary = {vary} must be between 0 and 1")));
            }
            let position = p.position.unwrap_or([0.0, 0.0]);
            let rotation = p.rotation.unwrap_or(0.0);
            if !position.iter().chain([&rotation]).all(|v| v.is_finite()) {
                return Err(bad(format!("{at}: position and rotation must be finite")));
            }
            plants.push(LayoutPlant {
                session: base.join(&p.session),
                position,
                height_m,
                rotation: rotation.to_radians(),
                mirror: p.mirror.unwrap_or(false),
                pick,
                clones,
                spread,
                vary,
            });
        }
        let name = raw.name.unwrap_or_else(|| {
            path.file_stem()
                .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned())
        });
        Ok(Self {
            name,
            wind: raw.wind.unwrap_or_default(),
            seed: raw.seed.unwrap_or(1),
            plants,
        })
    }

    /// The scene this layout describes, reading each session once.
    pub fn scene(&self, path: &Path) -> Result<Scene, ExportError> {
        let mut scene = Scene::new(&self.name, self.wind, Framing::Fit);
        let mut loaded: HashMap<PathBuf, usize> = HashMap::new();
        let mut names: HashMap<String, u32> = HashMap::new();
        for (i, lp) in self.plants.iter().enumerate() {
            let key = std::fs::canonicalize(&lp.session).unwrap_or_else(|_| lp.session.clone());
            let s = if let Some(&s) = loaded.get(&key) {
                s
            } else {
                let src = Source::load(&lp.session).map_err(|e| ExportError::LayoutSession {
                    layout: path.to_owned(),
                    session: lp.session.clone(),
                    source: Box::new(e),
                })?;
                let s = scene.add_source(src);
                loaded.insert(key, s);
                s
            };
            let src = &scene.sources[s];
            let known: Vec<u32> = src.elements.iter().map(|e| e.entry.id).collect();
            if let Some(id) = lp.pick.ids().iter().find(|id| !known.contains(id)) {
                return Err(ExportError::Layout {
                    path: path.to_owned(),
                    why: format!(
                        "[[plant]] {} names element {id}, which {} does not have (its ids: {known:?})",
                        i + 1,
                        lp.session.display()
                    ),
                });
            }
            let include: Vec<bool> = src
                .elements
                .iter()
                .map(|e| lp.pick.includes(e.entry.id))
                .collect();
            if !include.contains(&true) {
                return Err(ExportError::Layout {
                    path: path.to_owned(),
                    why: format!("[[plant]] {} leaves no element of its session", i + 1),
                });
            }
            let mut first = PlantSpec::whole(src, lp.height_m);
            first.include = include;
            first.mirror = lp.mirror;
            first.yaw = lp.rotation;
            first.location = [lp.position[0], lp.position[1], 0.0];
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed.wrapping_add(i as u64 * 7919));
            for copy in 0..=lp.clones {
                let mut spec = first.clone();
                spec.name = unique(&mut names, &first.name);
                if copy > 0 {
                    vary(&mut spec, lp, &mut rng);
                }
                scene.add_plant(s, &spec);
            }
        }
        Ok(scene)
    }
}

/// A clone's random variation: where it stands within `spread`, its size, turn and the lean of
/// each element, all within `vary`.
fn vary(spec: &mut PlantSpec, lp: &LayoutPlant, rng: &mut ChaCha8Rng) {
    let r = lp.spread * rng.random::<f64>().sqrt();
    let a = rng.random::<f64>() * std::f64::consts::TAU;
    spec.location[0] += r * a.cos();
    spec.location[1] += r * a.sin();
    let v = lp.vary;
    let mut jitter = |scale: f64| scale * v * (2.0 * rng.random::<f64>() - 1.0);
    spec.height_m *= 1.0 + jitter(1.0);
    spec.yaw += jitter(60f64.to_radians());
    for t in &mut spec.tilts {
        *t = jitter(20f64.to_radians());
    }
}

/// `base`, or `base.2`, `base.3`… when already taken.
fn unique(names: &mut HashMap<String, u32>, base: &str) -> String {
    let n = names.entry(base.to_owned()).or_insert(0);
    *n += 1;
    if *n == 1 {
        base.to_owned()
    } else {
        format!("{base}.{n}")
    }
}

/// Composes the scene that the layout file `layout` describes into the folder `out`
/// (`scene.py`, `scene.glb`, `scene.json`, `textures/`), whole or not at all. An earlier
/// composed scene in `out` is replaced; a folder holding anything else is refused.
pub fn compose(layout: &Path, out: &Path, progress: Progress) -> Result<ExportReport, ExportError> {
    if out.exists() {
        let empty = std::fs::read_dir(out)
            .map_err(|source| ExportError::Read {
                path: out.to_owned(),
                source,
            })?
            .next()
            .is_none();
        if !out.is_dir() || (!empty && !out.join(SCRIPT).is_file()) {
            return Err(ExportError::OutOccupied {
                path: out.to_owned(),
            });
        }
    }
    progress("read", 0, 1);
    let scene = Layout::read(layout)?.scene(layout)?;
    progress("read", 1, 1);
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|source| ExportError::Write {
            path: parent.to_owned(),
            source,
        })?;
    }
    // A composed scene stands still until the wind: several paintings have no one clock.
    let opts = SceneOptions {
        replay: None,
        floor: true,
        droop: 1.0,
        notes: Vec::new(),
    };
    write_scene(out, &scene, SCENE_GLB, &opts, progress)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Layout, ExportError> {
        Layout::parse(Path::new("/layouts/garden.toml"), text)
    }

    #[test]
    fn the_example_layout_parses() {
        let l = parse(EXAMPLE).unwrap();
        assert_eq!(l.name, "garden");
        assert_eq!(l.wind, Wind::Gusty);
        assert_eq!(l.plants.len(), 2);
        assert_eq!(l.plants[0].session, Path::new("/layouts/orchid.sumie"));
        assert_eq!(l.plants[0].pick, Pick::Drop(vec![7, 8]));
        assert_eq!(l.plants[0].clones, 2);
        assert!((l.plants[1].height_m - 0.8).abs() < 1e-12 && l.plants[1].mirror);
    }

    #[test]
    fn a_layout_without_plants_is_refused() {
        let e = parse("wind = \"calm\"\n").unwrap_err().to_string();
        assert!(e.contains("garden.toml") && e.contains("[[plant]]"), "{e}");
    }

    #[test]
    fn an_unknown_wind_in_a_layout_names_the_file_and_the_line() {
        let e = parse("wind = \"hurricane\"\n[[plant]]\nsession = \"a\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("garden.toml") && e.contains("hurricane") && e.contains("line 1"),
            "{e}"
        );
    }

    #[test]
    fn drop_and_keep_together_are_refused() {
        let e = parse("[[plant]]\nsession = \"a\"\ndrop = [1]\nkeep = [2]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not both"), "{e}");
    }

    #[test]
    fn a_misspelt_key_is_refused() {
        let e = parse("[[plant]]\nsession = \"a\"\nclone = 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("clone"), "{e}");
    }

    #[test]
    fn clone_names_are_unique() {
        let mut names = HashMap::new();
        assert_eq!(unique(&mut names, "orchid"), "orchid");
        assert_eq!(unique(&mut names, "orchid"), "orchid.2");
        assert_eq!(unique(&mut names, "bamboo"), "bamboo");
    }
}
