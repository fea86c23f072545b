//! The command line, as clap structs: what each command and flag means, with examples in
//! `--help`. Parsing only; [`crate::runtime`] acts on it.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

const EXAMPLES: &str = "\
Examples:
  # Review a capture: run the pipeline, then open the review TUI
  sumie painting.mp4 painting-scan.png

  # Batch: accept the pipeline's proposals and export, no TUI
  sumie --auto painting.mp4 painting-scan.png --out painting.sumie

  # Make a synthetic capture with ground truth, then score a session against it
  sumie synth --preset orchid --seed 1 /tmp/orchid
  sumie --auto /tmp/orchid/capture.mp4 /tmp/orchid/scan.png --out /tmp/orchid.sumie
  sumie score /tmp/orchid.sumie /tmp/orchid

  # Export a session's plant for Blender and glTF, then build and render it in Blender
  sumie export painting.sumie --wind gusty --height 0.6
  blender -b --python painting.sumie/scene/scene.py -- --save plant.blend --render plant.png";

const EXPORT_EXAMPLES: &str = "\
Examples:
  # The plant half a metre tall in a breeze (the defaults)
  sumie export /tmp/orchid.sumie

  # A taller plant in a storm
  sumie export /tmp/orchid.sumie --wind storm --height 0.8

  # Build the Blender scene headless and save it; render frame 48 of the wind
  blender -b --python /tmp/orchid.sumie/scene/scene.py -- --save orchid.blend
  blender -b --python /tmp/orchid.sumie/scene/scene.py -- --render f48.png --frame 48

  # Check the glTF scene with the Khronos validator (scripts/setup installs it)
  node scripts/gltf-validate/validate.mjs /tmp/orchid.sumie/scene/plant.glb";

fn compose_help() -> String {
    format!(
        "Examples:\n  sumie scene compose garden.toml --out /tmp/garden\n  \
         blender --background --python /tmp/garden/scene.py -- --save garden.blend\n\n\
         A layout file:\n\n{}",
        crate::export::compose::EXAMPLE
    )
}

/// Turn a sumi-e ink painting into a 2.5D plant that moves in the wind.
///
/// sumie reads a video of the artist painting and a scan of the finished painting. It finds each
/// brush-stroke element (leaf, petal, stalk segment), the order they were painted in, and their
/// pixels in the scan, then writes a session folder: element images, elements.json and a
/// Blender scene.
#[derive(Debug, Parser)]
#[command(name = "sumie", version, after_help = EXAMPLES, args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,

    /// The video of the painting being made (any format OpenCV reads: .mp4, .avi, .mkv, …).
    #[arg(value_name = "VIDEO")]
    pub video: Option<PathBuf>,

    /// The scan of the finished painting (.png, .jpg, .tif).
    #[arg(value_name = "SCAN")]
    pub scan: Option<PathBuf>,

    /// The session folder to write [default: <video-stem>.sumie next to the video].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// Accept the pipeline's proposals and export without opening the review TUI.
    #[arg(long)]
    pub auto: bool,

    /// Never propose merging two consecutive strokes into one element (two-stroke leaves).
    #[arg(long)]
    pub no_merge: bool,

    /// How frames become elements: `arrival` (per-pixel ink-arrival times; the default, and
    /// better) or `paper` (the paper's literal method, to reproduce and compare its figures).
    #[arg(long, value_enum, default_value_t = crate::pipeline::Method::Arrival)]
    pub method: crate::pipeline::Method,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Make a synthetic capture (video, scan and exact ground truth) for testing.
    ///
    /// OUTDIR gets capture.mp4 (640×480, lossy), scan.png, truth.json and truth/element_NNN.png
    /// (one mask per element at scan resolution). The same preset and seed always give the same
    /// files.
    #[command(
        after_help = "Examples:\n  sumie synth --list\n  sumie synth --preset bamboo --seed 3 /tmp/bamboo"
    )]
    Synth(SynthArgs),

    /// Score a session folder against a synthetic capture's truth; prints JSON.
    ///
    /// Figures: element recall and precision (one-to-one matching on mask IoU, a match needs
    /// IoU ≥ 0.5), mean IoU over truth elements, painting-order accuracy, keyframe-in-window
    /// rate, and the median registration error in video pixels. A missing or malformed session
    /// scores zero and says why.
    #[command(after_help = "Example:\n  sumie score /tmp/orchid.sumie /tmp/orchid")]
    Score(ScoreArgs),

    /// Decode a whole video as the pipeline does and report its frames and decoding speed.
    ///
    /// Checks a capture is readable end to end before a long run, and is the baseline the
    /// pipeline's speed is measured against (scripts/bench).
    #[command(after_help = "Example:\n  sumie probe painting.mp4")]
    Probe {
        /// The video to decode.
        #[arg(value_name = "VIDEO")]
        video: PathBuf,
    },

    /// Export a session's plant: a Blender scene with soft-body wind and a glTF scene.
    ///
    /// Writes SESSION_DIR/scene/: scene.py (a Blender 3.4+ script: one textured, subdivided
    /// grid per element on an empty at the anchor, cosine stiffness as a Soft Body goal, wind
    /// scenarios, camera and light), plant.glb (glTF 2.0 with a looping sway), scene.json and
    /// textures/. The folder is replaced whole, never left half-written.
    #[command(after_help = EXPORT_EXAMPLES)]
    Export(ExportArgs),

    /// Static scenes made of several sessions' plants.
    #[command(
        subcommand,
        after_help = "Example:\n  sumie scene compose garden.toml --out /tmp/garden   (see sumie scene compose --help)"
    )]
    Scene(SceneCommand),

    /// Draw a session's elements side by side on a checkerboard (alpha shows) into a PNG.
    #[command(after_help = "Example:\n  sumie sheet /tmp/orchid.sumie /tmp/orchid-elements.png")]
    Sheet {
        /// The session folder (holds elements.json and elements/).
        #[arg(value_name = "SESSION_DIR")]
        session: PathBuf,
        /// The PNG to write.
        #[arg(value_name = "OUT")]
        out: PathBuf,
        /// Tiles per row.
        #[arg(long, default_value_t = 5)]
        cols: u32,
    },
}

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// The scenario to paint (see --list).
    #[arg(long, required_unless_present = "list")]
    pub preset: Option<String>,

    /// Seeds every random choice; the same seed gives the same capture, bit for bit.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// List the presets and what each exercises.
    #[arg(long)]
    pub list: bool,

    /// How to store the scan: png (lossless) or jpg (small, for committed fixtures).
    #[arg(long, value_enum, default_value_t = crate::synth::ScanFormat::Png)]
    pub scan_format: crate::synth::ScanFormat,

    /// Stretch the capture to at least this many seconds with rests between elements (for
    /// benchmarks: `--duration 600` makes a 10-minute video).
    #[arg(long, value_name = "SECS")]
    pub duration: Option<f64>,

    /// Also write a contact sheet (frames + scan) to this PNG file.
    #[arg(long, value_name = "FILE")]
    pub contact_sheet: Option<PathBuf>,

    /// Where to write the capture (created if missing).
    #[arg(value_name = "OUTDIR", required_unless_present = "list")]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct ScoreArgs {
    /// The session folder to score (holds elements.json, elements/, registration.json).
    #[arg(value_name = "SESSION_DIR")]
    pub session: PathBuf,

    /// The synthetic capture folder (holds truth.json and truth/).
    #[arg(value_name = "TRUTH_DIR")]
    pub truth: PathBuf,

    /// Also draw truth (left) and session (right) elements to this PNG, matched pairs alike.
    #[arg(long, value_name = "FILE")]
    pub overlay: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The session folder (holds elements.json and elements/).
    #[arg(value_name = "SESSION_DIR")]
    pub session: PathBuf,

    /// The wind the scene starts with; every scenario is in the scene.
    #[arg(long, value_enum, value_name = "NAME", default_value_t = crate::export::Wind::Breeze)]
    pub wind: crate::export::Wind,

    /// The plant's height from the top of its ink to the bottom, in metres.
    #[arg(long, value_name = "METRES", default_value_t = 0.5)]
    pub height: f64,
}

#[derive(Debug, Subcommand)]
pub enum SceneCommand {
    /// Compose several plants into one static scene (the paper's figure 11).
    ///
    /// LAYOUT.toml places sessions' plants, clones them with random variation by seed, and
    /// drops or keeps elements by id. DIR gets scene.py, scene.glb, scene.json and textures/,
    /// written whole; an earlier composed scene there is replaced.
    #[command(after_help = compose_help())]
    Compose {
        /// The layout file (TOML; see below).
        #[arg(value_name = "LAYOUT.toml")]
        layout: PathBuf,
        /// The folder to write.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}
