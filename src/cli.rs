//! The command line, as clap structs: what each command and flag means, with examples in
//! `--help`. Parsing only; [`crate::runtime`] acts on it.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

const EXAMPLES: &str = "\
Examples:
  # Review a capture: run the pipeline, then open the review TUI
  sumie painting.mp4 painting-scan.png

  # Reopen a session folder in the review TUI (nothing is re-run)
  sumie painting.sumie

  # A folder of sessions (what sumie watch fills): list them by state, open one
  sumie ~/sessions

  # Batch: accept the pipeline's proposals and export, no TUI
  sumie --auto painting.mp4 painting-scan.png --out painting.sumie

  # Make a synthetic capture with ground truth, then score a session against it
  sumie synth --preset orchid --seed 1 /tmp/orchid
  sumie --auto /tmp/orchid/capture.mp4 /tmp/orchid/scan.png --out /tmp/orchid.sumie
  sumie score /tmp/orchid.sumie /tmp/orchid

  # Capture machine: process each capture copied into ~/inbox, sessions into ~/sessions
  sumie watch ~/inbox --out ~/sessions
  sumie watch --status ~/sessions

  # Export a session's plant for Blender and glTF, then build and render it in Blender
  sumie export painting.sumie --wind gusty --height 0.6
  blender -b --python painting.sumie/scene/scene.py -- --save plant.blend --render plant.png";

const EXPORT_EXAMPLES: &str = "\
Examples:
  # The plant half a metre tall, painting itself at the artist's tempo, then a breeze
  sumie export /tmp/orchid.sumie

  # A taller plant in a storm, the painting replayed four times faster; and a preview
  sumie export /tmp/orchid.sumie --wind storm --height 0.8 --replay 4 --preview

  # Build the Blender scene headless and save it; render the rest frame, or frame 48 of
  # the wind (scene.py's options below override the export's)
  blender -b --python /tmp/orchid.sumie/scene/scene.py -- --save orchid.blend
  blender -b --python /tmp/orchid.sumie/scene/scene.py -- --render rest.png --frame rest
  blender -b --python /tmp/orchid.sumie/scene/scene.py -- --render f48.png --frame wind+48

  # Check the glTF scene with the Khronos validator (scripts/setup installs it)
  node scripts/gltf-validate/validate.mjs /tmp/orchid.sumie/scene/plant.glb

scene.py's own options (blender --background --python DIR/scene/scene.py -- OPTIONS):
  --save FILE.blend      save the scene, textures packed
  --render FILE.png      render one frame
  --frame N|rest|wind+N  the frame to render: a scene frame, the painting finished and still,
                         or N frames into the wind (default: rest)
  --wind NAME            the wind scenario: calm, breeze, gusty or storm (default: the export's)
  --replay SPEED|off     replay the painting at SPEED (1: the artist's tempo) or not at all
                         (default: the export's)
  --droop N              gravity on long thin leaves, 0 to 4 (default: the export's)
  --floor on|off         the floor and its contact shadow (default: the export's)
  --motion sumie|paper   sumie: stiffness along each element, tips free, living base; paper:
                         the paper's straight-line stiffness, goals 0.6-1, as sumie did before
  --percent P            render at P% of the camera's resolution (default 100)
  --samples S            Eevee render samples (default 16, 8 for a preview)
  --preview DIR          render the replay and a breeze to DIR/preview.mp4 and its frames";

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
///
/// Limits, so a run stays within 600 MB of memory: a scan up to 12 megapixels (an A4 sheet at
/// about 350 dpi; 300 dpi is plenty), a video up to 4096×2304 and 12 hours (any container
/// OpenCV's FFmpeg reads; frames larger than HD are read at half size or less). Both are
/// checked from the files' headers before anything is decoded.
#[derive(Debug, Parser)]
#[command(name = "sumie", version, after_help = EXAMPLES, args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,

    /// The video of the painting being made (any format OpenCV reads: .mp4, .avi, .mkv, …),
    /// a session folder to reopen in the review TUI, or a folder of session folders to list.
    #[arg(value_name = "VIDEO|SESSION_DIR")]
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

    #[command(flatten)]
    pub pipeline: PipelineArgs,

    /// A keymap file merged over the default and your own ($XDG_CONFIG_HOME/sumie/keymap.toml);
    /// keymaps/vim.toml is one. `sumie keys` prints the result.
    #[arg(long, value_name = "FILE")]
    pub keymap: Option<PathBuf>,

    /// Draw no pictures in the review (text only; for slow links or screen readers): the
    /// element list and the timeline take their space.
    #[arg(long)]
    pub no_images: bool,

    /// Colours for the review's pictures: `auto` reads COLORTERM and TERM (truecolor only when
    /// COLORTERM says so, which SSH and tmux often do not pass on); `256` and `16` map greys
    /// to the terminal's grey levels, dithered. `color = "256"` in
    /// $XDG_CONFIG_HOME/sumie/config.toml sets it for good.
    #[arg(long, value_enum, value_name = "auto|truecolor|256|16", default_value_t = crate::runtime::tui::ColourChoice::Auto, hide_default_value = true, hide_possible_values = true)]
    pub color: crate::runtime::tui::ColourChoice,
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
    /// IoU ≥ 0.5), mean IoU over truth elements, `worst_whole` (the smallest share of a truth
    /// element that one session element holds: below 1, part of it is elsewhere),
    /// painting-order accuracy, keyframe-in-window rate, and the median registration error in
    /// video pixels. A missing or malformed session scores zero and says why.
    #[command(after_help = "Example:\n  sumie score /tmp/orchid.sumie /tmp/orchid")]
    Score(ScoreArgs),

    /// Run ink methods on synthetic captures rendered straight onto the paper grid and measure
    /// each stage against its own truth (the stage harness).
    ///
    /// No camera, encoder or decoder: each frame is drawn on the grid the pipeline would use,
    /// with the hand, shadow, light and noise of the video. Figures per capture: arrival times
    /// (`timed`: share of ink cells timed; `arr-ok`: timed from 10 frames before to 15 after
    /// the truth), arrival intervals (`in-int`: share of cells whose truth arrival lies in the
    /// interval from last seen bare to first seen ink, same tolerance; `int-w`: its median
    /// width in frames), strokes (recall, precision), elements (recall, precision, mean IoU on
    /// the grid), the worst stroke's share held by one element, overlaps held by both owners,
    /// keyframes in their window, and painting order. Without --preset, every preset at seeds
    /// 1-3.
    #[command(
        after_help = "Examples:\n  sumie stages\n  sumie stages --preset bamboo --seed 2 --method paper\n  sumie stages --preset calligraphy --seed 1,2,3 --arm\n  sumie stages --params mine.toml --json"
    )]
    Stages(StagesArgs),

    /// Print every pipeline parameter with its default, as a TOML file for --params.
    #[command(
        after_help = "Example:\n  sumie params > mine.toml   # edit, then: sumie --auto … --params mine.toml"
    )]
    Params,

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

    /// Print the review's key bindings in effect (default keymap, your file, --keymap).
    #[command(after_help = "Examples:\n  sumie keys\n  sumie keys --keymap keymaps/vim.toml")]
    Keys {
        /// A keymap file merged over the default and your own.
        #[arg(long, value_name = "FILE")]
        keymap: Option<PathBuf>,
    },

    /// Time the review on a session folder: first screen, redraw, frame steps (scripts/bench-review).
    #[command(hide = true)]
    ReviewBench {
        #[arg(value_name = "SESSION_DIR")]
        session: PathBuf,
        /// Also draw the first screen's colours into this PNG (2×2 pixels per cell).
        #[arg(long, value_name = "FILE")]
        png: Option<PathBuf>,
        /// Keys to press before the PNG is drawn.
        #[arg(long, default_value = "")]
        keys: String,
        /// The screen's size for the PNG, in cells.
        #[arg(long, default_value = "200x60")]
        size: String,
        /// The colours for the PNG.
        #[arg(long, value_enum, default_value_t = crate::runtime::tui::ColourChoice::Truecolor)]
        color: crate::runtime::tui::ColourChoice,
    },
    /// Capture machine: process each capture that lands in INBOX, once, into ROOT/NAME.sumie.
    ///
    /// A capture is a video and a scan with the same stem (NAME.mp4 + NAME.png/.jpg/.tif) or a
    /// folder NAME/ holding one of each. A file counts once it was closed after writing (or
    /// renamed in) and its size and time stayed the same for --settle seconds; .part, .tmp and
    /// dot-files are ignored, so `rsync` and `scp` copies work as they are. Captures already in
    /// INBOX at start are processed too. ROOT/watch-ledger.json records every capture's files
    /// (name, size, time, hash of the first MiB) and outcome, so nothing runs twice and a
    /// restart resumes; a changed file is a new run (once it is written, the old session is
    /// kept as NAME.sumie.previous). A bad capture gets ROOT/NAME.error.txt and the watcher goes on.
    /// Only regular files (and symlinks to them) are read; a pipe, socket, device or broken
    /// symlink is ignored with one log line. Ctrl-C or SIGTERM stops within the running job's
    /// next step, abandoning it (nothing half-written is left; it runs again at the next start);
    /// a second one exits at once. Killed outright, the next watcher picks up where it was.
    /// ROOT is locked while a watcher runs: a second one on the same ROOT refuses to start.
    #[command(after_help = WATCH_EXAMPLES)]
    Watch(WatchArgs),
    /// Export a session's plant: a Blender scene that paints itself and then moves in the wind,
    /// and a glTF scene.
    ///
    /// Writes SESSION_DIR/scene/: scene.py (a Blender 3.4+ script: each element's ink as a
    /// mesh, stiff where it attaches and free at its tip along its own length, as a Soft Body
    /// goal; the plant leaning about its anchor; the painting replayed stroke by stroke from
    /// timing/arrival.png; wind scenarios; an orthographic camera that sees the scan at rest;
    /// a floor), plant.glb (glTF 2.0: elements appearing as painted, then a sway that bends
    /// them), scene.json and textures/. The folder is replaced whole, never left half-written.
    /// Only plant elements go into the plant: inscriptions (role text or seal) are left out
    /// unless --inscriptions decal.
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

const WATCH_EXAMPLES: &str = "\
Examples:
  # Sessions next to the captures, in the inbox itself
  sumie watch ~/inbox

  # Sessions elsewhere, two at a time, a file complete after 10 s unchanged
  sumie watch ~/inbox --out ~/sessions --jobs 2 --settle 10

  # A network share, where file-system events miss remote writes: poll every 5 s
  sumie watch /mnt/share/inbox --out ~/sessions --poll=5

  # What a watcher has done and is doing (another terminal, or after it stopped)
  sumie watch --status ~/sessions";

#[derive(Debug, Args)]
pub struct WatchArgs {
    /// The folder captures are copied into.
    #[arg(value_name = "INBOX", required_unless_present = "status")]
    pub inbox: Option<PathBuf>,

    /// Where the sessions, error files and the ledger go [default: INBOX].
    #[arg(long, value_name = "ROOT")]
    pub out: Option<PathBuf>,

    /// Seconds a closed file's size and time must stay unchanged before it counts as complete.
    #[arg(long, value_name = "SECS", default_value_t = 5.0, value_parser = positive_secs)]
    pub settle: f64,

    /// Captures processed at once (each keeps about two cores busy).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64))]
    pub jobs: u16,

    /// Poll INBOX every SECS seconds [default: 2] instead of using file-system events: for
    /// network shares, where events miss remote writes. Then only the settle time decides
    /// when a file is complete. Write it as --poll or --poll=SECS.
    #[arg(long, value_name = "SECS", num_args = 0..=1, require_equals = true, default_missing_value = "2", value_parser = positive_secs)]
    pub poll: Option<f64>,

    /// Print what the watcher writing to ROOT has done and is doing (the queue, and each
    /// capture not ready yet with what it waits for), and exit.
    #[arg(long, value_name = "ROOT", conflicts_with_all = ["inbox", "out", "poll"])]
    pub status: Option<PathBuf>,

    #[command(flatten)]
    pub pipeline: PipelineArgs,
}

/// How the pipeline runs, for every command that runs it (`sumie`, `watch`, `stages`).
#[derive(Debug, Default, Args)]
pub struct PipelineArgs {
    /// Never propose merging two consecutive strokes into one element (two-stroke leaves).
    #[arg(long)]
    pub no_merge: bool,

    /// How frames become elements: `arrival` (per-pixel ink-arrival times; the default, and
    /// better) or `paper` (the paper's literal method, to reproduce and compare its figures).
    #[arg(long, value_parser = method_parser())]
    pub method: Option<crate::pipeline::Method>,

    /// A TOML file of pipeline parameters over the defaults, e.g. `[arrival]` then
    /// `dark_fraction = 0.1`; `sumie params` prints every one with its unit and reason.
    /// session.json records the parameters a run used, and the summary names those changed.
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
}

/// `--method`'s names, with their lines in `--help`.
fn method_parser() -> impl clap::builder::TypedValueParser<Value = crate::pipeline::Method> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        crate::pipeline::Method::ALL.map(|(_, name, help)| PossibleValue::new(name).help(help)),
    )
    .map(|s| s.parse().expect("a possible value is a method"))
}

fn positive_secs(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 86_400.0 => Ok(v),
        _ => Err(format!(
            "{s:?} is not a number of seconds between 0 and 86400"
        )),
    }
}

/// `1280x720` as (1280, 720); frame sizes from 64 to 4096 px a side.
fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("`{s}` is not a frame size: write WIDTHxHEIGHT, like 1280x720");
    let (w, h) = s.split_once(['x', 'X', '×']).ok_or_else(bad)?;
    let (w, h): (usize, usize) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(64..=4096).contains(&w) || !(64..=4096).contains(&h) {
        return Err(format!("`{s}`: a frame must be 64 to 4096 px a side"));
    }
    Ok((w, h))
}

#[derive(Debug, Args)]
#[allow(clippy::struct_excessive_bools)] // independent command-line switches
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

    /// How to store the scan: png (lossless) or jpg (small, for committed fixtures). Left
    /// out, the preset decides (most write PNG; turned-scan draws JPEG or 8/16-bit TIFF).
    #[arg(long, value_enum)]
    pub scan_format: Option<crate::synth::ScanFormat>,

    /// Stretch the capture to at least this many seconds with rests between elements (for
    /// benchmarks: `--duration 600` makes a 10-minute video).
    #[arg(long, value_name = "SECS")]
    pub duration: Option<f64>,

    /// The camera's frame size instead of the preset's, as WIDTHxHEIGHT (`1280x720`): the
    /// same framing, seen by a bigger or smaller sensor.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(usize, usize)>,

    /// The camera's frame rate instead of the preset's (frames per second).
    #[arg(long, value_name = "FPS")]
    pub fps: Option<f64>,

    /// Sign and seal the painting after its last element: a few small strokes in a column
    /// near a free corner and a red seal (the `signed` preset always is).
    #[arg(long)]
    pub signed: bool,

    /// Spatter the painting with 3–8 drops of 2–10 mm from the loaded brush, most on bare
    /// paper (truth.json lists those as specks), some on a leaf's edge (the `splatter` preset
    /// always is).
    #[arg(long)]
    pub drops: bool,
    /// Paint in wet ink: it lands darker and lightens by 10–35 % over 2–12 s as it dries, and
    /// its edge bleeds 1–3 mm into the paper over its first 0.3–1.5 s (drawn per seed; the
    /// `wet` preset always is).
    #[arg(long)]
    pub wet: bool,
    /// Paint one or two more leaves last, each over a dry earlier leaf from near its base, so
    /// that 50–90 % of the later leaf's ink lies on the earlier one's (drawn per seed; leaf
    /// presets: orchid, bamboo and what is painted from them; the `overlap` preset always is).
    #[arg(long)]
    pub overlap: bool,

    /// Rest the painter's forearm and sleeve low over the paper while each stroke is painted,
    /// over the lower right of the brush and turned toward the stroke's start, so fresh ink is
    /// hidden until the arm lifts 0.05–1.5 s after the stroke; the shadow comes and goes (all
    /// drawn per seed; the `arm` preset always does).
    #[arg(long)]
    pub arm: bool,

    /// Paint from a loaded brush: one dip in the ink dish for every 2–4 elements (drawn per
    /// seed), the brush going straight on from one element's end to the next one's start.
    #[arg(long)]
    pub loaded: bool,

    /// Take the frames at a variable rate, as a webcam under load or in low light does: each
    /// frame's duration varies from 0.5× to 1.5× the nominal period, with slow runs of
    /// 0.4–3 s every 1–6 s where frames last 1.5–2× as long (±0.5× jitter); the container
    /// stores each frame's own timestamp (whole ms) and truth.json lists them (drawn per
    /// seed; the painting is the same as without; needs ffmpeg).
    #[arg(long)]
    pub vfr: bool,

    /// Also write a contact sheet (frames + scan) to this PNG file.
    #[arg(long, value_name = "FILE")]
    pub contact_sheet: Option<PathBuf>,

    /// Where to write the capture (created if missing).
    #[arg(value_name = "OUTDIR", required_unless_present_any = ["list", "out_dir"])]
    pub out: Option<PathBuf>,

    /// The same as OUTDIR, for those used to `sumie VIDEO SCAN --out DIR`.
    #[arg(long = "out", value_name = "OUTDIR", conflicts_with = "out")]
    pub out_dir: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct StagesArgs {
    /// One preset (`sumie synth --list`); every preset when left out.
    #[arg(long)]
    pub preset: Option<String>,
    /// Seeds to run (repeat or comma-separate); 1, 2 and 3 when left out.
    #[arg(long, value_delimiter = ',')]
    pub seed: Vec<u64>,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
    /// Rest the painter's arm on the paper, as `sumie synth --arm` does (rows read
    /// PRESET+arm).
    #[arg(long)]
    pub arm: bool,
    /// Paint from a loaded brush, as `sumie synth --loaded` does (rows read PRESET+loaded).
    #[arg(long)]
    pub loaded: bool,
    /// Print the figures as JSON lines instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also draw each capture's arrival errors (green right, red early, blue late, grey
    /// untimed) beside its found elements into DIR/PRESET-SEED-METHOD.png.
    #[arg(long, value_name = "DIR")]
    pub pictures: Option<PathBuf>,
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

    /// Replay the painting's creation before the wind, SPEED times faster than the artist
    /// painted it (1: the artist's tempo), or off. Sessions without timing/arrival.png export
    /// with the replay off.
    #[arg(long, value_name = "SPEED|off", default_value = "1")]
    pub replay: crate::export::Replay,

    /// How much gravity droops long thin leaves: 0 none, 1 the default, up to 4.
    #[arg(long, value_name = "N", default_value_t = 1.0)]
    pub droop: f64,

    /// Leave out the floor (and its contact shadow); with it, no element goes below it.
    #[arg(long)]
    pub no_floor: bool,

    /// What to do with inscriptions (elements whose role is text or seal).
    #[arg(long, value_enum, value_name = "WHAT", default_value_t = crate::export::Inscriptions::Omit)]
    pub inscriptions: crate::export::Inscriptions,

    /// Also render a preview headless in Blender (Eevee): the replay, then a breeze, to
    /// scene/preview.mp4, and six of its frames side by side to scene/preview.png.
    #[arg(long)]
    pub preview: bool,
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
