//! The review's imperative shell: opens a session folder, owns the terminal (restored on
//! panic, error, Ctrl-C, SIGTERM and SIGHUP), turns terminal events (keys and the mouse) into
//! actions for the pure [`Review`], and carries out its effects: decoding frames, saving
//! session.json atomically (retrying when the disk is full), exporting, reloading, zooming.
//! What became of an effect goes back into the review as an action; the shell never writes
//! the status line itself. It watches session.json and the keymap files with notify.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use crossterm::event::{
    self, Event, KeyCode, KeyEventKind, KeyModifiers, MouseButton, MouseEvent, MouseEventKind,
};
use image::RgbaImage;
use notify::Watcher;

use super::frames::Frames;
use super::session::{self, ARRIVAL_PNG, BARE_PNG, SESSION_JSON};
use crate::budget::{Kind, open_image};
use crate::review::keymap::{Code, Key, Keymap};
use crate::review::{
    Action, BigView, Colours, Display, Effect, Ink, Mouse, MouseKind, Review, update,
};

/// How many colours to draw pictures with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColourChoice {
    /// From the terminal's COLORTERM and TERM.
    #[default]
    Auto,
    Truecolor,
    #[value(name = "256")]
    #[serde(rename = "256")]
    C256,
    #[value(name = "16")]
    #[serde(rename = "16")]
    C16,
}

/// How the review was asked to look and behave.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// A keymap file merged over the default and the user's file.
    pub keymap: Option<PathBuf>,
    pub no_images: bool,
    /// `--color`; `Auto` defers to the config file, then to the terminal.
    pub colours: ColourChoice,
}

/// sumie's folder in the user's configuration ($XDG_CONFIG_HOME/sumie or ~/.config/sumie).
fn config_dir() -> Option<PathBuf> {
    std::env::var_os("XDG_CONFIG_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))
        .map(|c| c.join("sumie"))
}

/// The keymap files in effect, in merge order (the default is built in).
#[must_use]
pub fn keymap_files(explicit: Option<&Path>) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = config_dir()
        .map(|c| c.join("keymap.toml"))
        .filter(|p| p.is_file())
        .into_iter()
        .collect();
    files.extend(explicit.map(Path::to_owned));
    files
}

/// `$XDG_CONFIG_HOME/sumie/config.toml` as written.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    /// auto, truecolor, 256 or 16.
    color: Option<ColourChoice>,
}

/// The colour choice of the user's config file, if it has one; an error names the file and
/// the line.
pub fn configured_colours() -> Result<ColourChoice> {
    let Some(path) = config_dir().map(|c| c.join("config.toml")) else {
        return Ok(ColourChoice::Auto);
    };
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(ColourChoice::Auto);
    };
    parse_config(&text, &path)
}

/// The colour choice `text` (the config file at `path`) makes.
fn parse_config(text: &str, path: &Path) -> Result<ColourChoice> {
    let raw: RawConfig = toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map_or(1, |s| text[..s.start.min(text.len())].matches('\n').count() + 1);
        anyhow::anyhow!(
            "{}:{line}: {}; the file knows one key, color = \"auto\" | \"truecolor\" | \"256\" | \"16\"",
            path.display(),
            e.message()
        )
    })?;
    Ok(raw.color.unwrap_or_default())
}

/// The colours to draw with: `--color`, else the config file, else what the terminal says.
pub fn choose_colours(flag: ColourChoice) -> Result<Colours> {
    let choice = match flag {
        ColourChoice::Auto => configured_colours()?,
        c => c,
    };
    Ok(match choice {
        ColourChoice::Auto => colours(),
        ColourChoice::Truecolor => Colours::True,
        ColourChoice::C256 => Colours::Ansi256,
        ColourChoice::C16 => Colours::Ansi16,
    })
}

/// The default keymap with the user's file and `explicit` merged over it.
pub fn load_keymap(explicit: Option<&Path>) -> Result<Keymap> {
    let mut map = Keymap::default_map();
    for f in keymap_files(explicit) {
        let text = std::fs::read_to_string(&f)
            .with_context(|| format!("reading the keymap {}", f.display()))?;
        map.merge(&text, &f.display().to_string())?;
    }
    Ok(map)
}

/// `sumie keys`: the bindings in effect, one per line.
pub fn print_keys(explicit: Option<&Path>) -> Result<()> {
    let map = load_keymap(explicit)?;
    let files = keymap_files(explicit);
    let mut from = String::from("built-in default");
    for f in &files {
        from += " + ";
        from += &f.display().to_string();
    }
    outln!("# keymap: {from}");
    for table in crate::review::Table::ALL {
        outln!("\n[{}]", table.name());
        for (action, keys) in map.bindings(table) {
            let ks: Vec<String> = keys.iter().map(ToString::to_string).collect();
            outln!(
                "{:<22} {:<24} {}",
                ks.join(" "),
                action.name().unwrap_or_default(),
                action.label()
            );
        }
    }
    Ok(())
}

/// The colours the terminal says it has (COLORTERM, then TERM).
#[must_use]
pub fn colours() -> Colours {
    let colorterm = std::env::var("COLORTERM").unwrap_or_default();
    let term = std::env::var("TERM").unwrap_or_default();
    if colorterm.contains("truecolor") || colorterm.contains("24bit") {
        Colours::True
    } else if term.contains("256") {
        Colours::Ansi256
    } else {
        Colours::Ansi16
    }
}

/// Everything a review needs besides its state: the session folder and the video.
pub struct Assets {
    pub dir: PathBuf,
    pub frames: Option<Frames>,
    /// Why there are no frames, when there are none.
    pub frames_error: Option<String>,
    /// The session.json bytes last written or read by us, to tell our writes from others'.
    pub on_disk: Vec<u8>,
    /// What is still loading in the background, and how many parts are left.
    background: Option<(Receiver<Loaded>, usize)>,
    /// The advisory lock this review holds on the folder (none when read-only).
    hold: Option<super::lock::Lock>,
}

/// A part of the session loaded in the background.
enum Loaded {
    /// The scan, scaled to [`SCAN_SIDE`], and its scale; `None` when it cannot be read.
    Scan(Option<(RgbaImage, f64)>),
    /// The proposal's crops by id, and the ink cells (timing/arrival.png over the crops).
    Crops(Crops, std::result::Result<Option<Ink>, String>),
}

type Crops = std::collections::HashMap<u32, Arc<RgbaImage>>;

/// The longest side of the scan as the review holds it.
const SCAN_SIDE: u32 = 1200;

/// Opens `dir` as a review: the session, the keymap and the current frame; the scan, the
/// element crops and the timing load in the background (see [`poll_background`]), so the first
/// screen is there at once.
pub fn load(dir: &Path, opts: &Options, colours: Colours) -> Result<(Review, Assets)> {
    let session = session::read(dir)?;
    let on_disk = std::fs::read(dir.join(SESSION_JSON)).unwrap_or_default();
    let keymap = load_keymap(opts.keymap.as_deref())?;
    let name = dir
        .canonicalize()
        .unwrap_or_else(|_| dir.to_owned())
        .file_name()
        .map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
    let display = Display {
        images: !opts.no_images,
        colours,
    };
    let mut session = session;
    if let Some(n) = super::catalog::exported(
        &session.decisions,
        session.exported,
        dir.join("scene").is_dir(),
    ) {
        session.exported = Some(n);
    }
    let mut review = Review::new(session, &name, keymap, display);
    review.ink_pending = true;
    let (frames, frames_error) = match Frames::open(Path::new(&review.session.inputs.video)) {
        Ok(f) => (Some(f), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let scan_path = PathBuf::from(&review.session.inputs.scan);
    let (tx, rx) = channel();
    let crops_tx = tx.clone();
    let (folder, session) = (dir.to_owned(), review.session.clone());
    std::thread::spawn(move || {
        let crops = read_crops(&folder, &session);
        let ink = read_ink(&folder, &session, &crops);
        let _ = crops_tx.send(Loaded::Crops(crops, ink));
    });
    std::thread::spawn(move || {
        let img = open_image(&scan_path, Kind::Scan).ok().map(|i| {
            let (w, h) = (i.width(), i.height());
            let s = (f64::from(SCAN_SIDE) / f64::from(w.max(h))).min(1.0);
            let small = i.resize(
                ((f64::from(w) * s) as u32).max(1),
                ((f64::from(h) * s) as u32).max(1),
                image::imageops::FilterType::Triangle,
            );
            (small.to_rgba8(), s)
        });
        let _ = tx.send(Loaded::Scan(img));
    });
    let mut assets = Assets {
        dir: dir.to_owned(),
        frames,
        frames_error,
        on_disk,
        background: Some((rx, 2)),
        hold: None,
    };
    if let Some(e) = assets.frames_error.clone() {
        update(&mut review, Action::FramesMissing(e));
    }
    let f = review.frame;
    load_frame(&mut review, &mut assets, f);
    Ok((review, assets))
}

/// The ink cells of timing/arrival.png and the proposal's crops, with timing/bare.png's
/// intervals where the session has a usable one; `None` for a session made before sumie wrote
/// the arrival map, an error (in words) when it is there but unusable.
fn read_ink(
    dir: &Path,
    session: &crate::scene::SessionFile,
    crops: &Crops,
) -> std::result::Result<Option<Ink>, String> {
    let path = dir.join(ARRIVAL_PNG);
    if !path.is_file() {
        return Ok(None);
    }
    let (w, h) = (session.inputs.scan_width, session.inputs.scan_height);
    let arrival = crate::timing::ArrivalMap::read(&path, w, h).map_err(|e| e.to_string())?;
    let crops = session
        .proposal
        .elements
        .iter()
        .filter_map(|e| crops.get(&e.id).map(|img| (e.id, e.bbox_px, img.as_ref())));
    let ink = Ink::new(arrival, (w, h), crops);
    // The intervals only add to what the review says: without them it works as before.
    let bare = dir.join(BARE_PNG);
    Ok(Some(match crate::timing::ArrivalMap::read(&bare, w, h) {
        Ok(b) if bare.is_file() => ink.with_bare(b),
        _ => ink,
    }))
}

/// The proposal's crops that can be read, by id.
fn read_crops(dir: &Path, session: &crate::scene::SessionFile) -> Crops {
    session
        .proposal
        .elements
        .iter()
        .filter_map(|e| {
            let img = open_image(&dir.join(&e.image), Kind::Crop).ok()?;
            Some((e.id, Arc::new(img.to_rgba8())))
        })
        .collect()
}

/// Hands the review its crops and ink cells.
fn take_crops(review: &mut Review, crops: Crops, ink: std::result::Result<Option<Ink>, String>) {
    review.pictures.elements = crops;
    match ink {
        Ok(ink) => review.set_ink(ink.map(Arc::new)),
        Err(e) => {
            review.ink_pending = false;
            update(review, Action::TimingFailed(e));
        }
    }
    update(review, Action::PicturesChanged);
}

/// Decodes frame `f` into the review's pictures (the status says why when it cannot).
pub fn load_frame(review: &mut Review, assets: &mut Assets, f: u64) {
    let Some(frames) = assets.frames.as_mut() else {
        return;
    };
    match frames.frame(f) {
        Ok(img) => {
            review.pictures.frame = Some((f, img));
            update(review, Action::PicturesChanged);
        }
        Err(e) => {
            update(
                review,
                Action::FrameFailed {
                    frame: f,
                    why: e.to_string(),
                },
            );
        }
    }
}

/// Takes what the background loads have finished (the scan, the crops and timing); with
/// `wait`, waits for all of it.
pub fn poll_background(review: &mut Review, assets: &mut Assets, wait: bool) {
    while let Some((rx, left)) = &mut assets.background {
        let got = if wait {
            rx.recv().ok()
        } else {
            rx.try_recv().ok()
        };
        let Some(got) = got else {
            if wait {
                assets.background = None;
            }
            return;
        };
        match got {
            Loaded::Scan(Some((img, s))) => {
                review.pictures.scan = Some(Arc::new(img));
                review.pictures.scan_scale = s;
                update(review, Action::PicturesChanged);
            }
            Loaded::Scan(None) => {
                update(review, Action::ScanFailed);
            }
            Loaded::Crops(crops, ink) => take_crops(review, crops, ink),
        }
        *left -= 1;
        if *left == 0 {
            assets.background = None;
        }
    }
}

/// Saves the review's session.json, unless the file on disk is no longer the one we last read
/// or wrote (another program, or a watcher that replaced the whole folder): that is refused
/// with [`ChangedOnDisk`], so nothing of theirs is overwritten.
pub fn save(review: &Review, assets: &mut Assets) -> Result<()> {
    if let Some(why) = &review.read_only {
        bail!("read-only: {why}");
    }
    if changed_on_disk(assets) {
        return Err(ChangedOnDisk.into());
    }
    assets.on_disk = session::save(&assets.dir, &review.session)?;
    Ok(())
}

/// Saves, and tells the review what became of it.
pub fn save_and_answer(review: &mut Review, assets: &mut Assets) -> Vec<Effect> {
    let answer = match save(review, assets) {
        Ok(()) => Action::Saved,
        Err(e) if e.is::<ChangedOnDisk>() => Action::SaveRefused,
        Err(e) => Action::SaveFailed {
            file: assets.dir.join(SESSION_JSON).display().to_string(),
            why: e.root_cause().to_string(),
        },
    };
    update(review, answer)
}

/// session.json is not what this review last read or wrote.
#[derive(Debug, thiserror::Error)]
#[error("session.json changed on disk since this review read it; not overwritten")]
pub struct ChangedOnDisk;

fn changed_on_disk(assets: &Assets) -> bool {
    std::fs::read(assets.dir.join(SESSION_JSON)).unwrap_or_default() != assets.on_disk
}

/// A flag SIGTERM, SIGHUP (an SSH drop) and SIGINT raise, which the loops check.
fn stop_on_signals() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGHUP,
        signal_hook::consts::SIGINT,
    ] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    Ok(stop)
}

/// Restores the terminal however the review ends.
struct TerminalGuard {
    mouse: bool,
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        if self.mouse {
            let _ = crossterm::execute!(std::io::stdout(), crossterm::event::DisableMouseCapture);
        }
        ratatui::restore();
    }
}

/// `sumie DIR`: the review TUI on a session folder.
pub fn run(dir: &Path, opts: &Options) -> Result<()> {
    use std::io::IsTerminal;
    if !std::io::stdout().is_terminal() || !std::io::stdin().is_terminal() {
        bail!(
            "the review needs a terminal; {} is saved as it is. Open it from a terminal with `sumie {}`, or use --auto for batch runs",
            dir.display(),
            dir.display()
        );
    }
    let hold = super::lock::open_review(dir, super::lock::ask_terminal)?;
    let (mut review, mut assets) = load(dir, opts, choose_colours(opts.colours)?)?;
    match hold {
        super::lock::ReviewHold::Held(l) => assets.hold = Some(l),
        super::lock::ReviewHold::ReadOnly(why) => {
            update(&mut review, Action::ReadOnly(why));
        }
    }
    let stop = stop_on_signals()?;
    let (tx, events) = channel();
    let mut watcher = notify::recommended_watcher(tx)?;
    watcher.watch(dir, notify::RecursiveMode::NonRecursive)?;
    let keymaps = keymap_files(opts.keymap.as_deref());
    for k in &keymaps {
        if let Some(parent) = k.parent() {
            let _ = watcher.watch(parent, notify::RecursiveMode::NonRecursive);
        }
    }
    let mut terminal = ratatui::try_init()?;
    let guard = TerminalGuard { mouse: true };
    // Drags draw a lasso; crossterm's mouse reports work over SSH and in tmux.
    crossterm::execute!(std::io::stdout(), crossterm::event::EnableMouseCapture)?;
    let input = Input::start();
    let size = terminal.size()?;
    update(&mut review, Action::Resized(size.width, size.height));
    let result = event_loop(
        &mut terminal,
        &mut review,
        &mut assets,
        opts,
        &stop,
        (&input, &events),
        &keymaps,
    );
    if stop.load(Ordering::Relaxed) || result.is_err() {
        // Decisions are saved as they are made; this keeps the place too (and one more try
        // at what a full disk refused).
        let _ = update(&mut review, Action::Stop);
        if !review.conflict {
            let _ = save(&review, &mut assets);
        }
    }
    drop(guard);
    // What the review last said (an export's result, say) stays readable in the terminal.
    if result.is_ok() && !review.status.is_empty() {
        eprintln!("sumie: {}", review.status);
    }
    result
}

fn event_loop(
    terminal: &mut ratatui::DefaultTerminal,
    review: &mut Review,
    assets: &mut Assets,
    opts: &Options,
    stop: &AtomicBool,
    (input, events): (&Input, &Receiver<notify::Result<notify::Event>>),
    keymaps: &[PathBuf],
) -> Result<()> {
    let mut last_look = Instant::now();
    let mut last_retry = Instant::now();
    loop {
        poll_background(review, assets, false);
        terminal.draw(|f| f.render_widget(&*review, f.area()))?;
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        let mut effects = Vec::new();
        let first = match input.events.recv_timeout(Duration::from_millis(100)) {
            Ok(ev) => Some(ev),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => None,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                bail!("the terminal's input is gone")
            }
        };
        // Take every event already waiting before drawing again, so held keys never lag.
        for ev in first.into_iter().chain(input.events.try_iter()) {
            match ev? {
                Event::Key(k) if k.kind != KeyEventKind::Release => {
                    if let Some(key) = key(k.code, k.modifiers) {
                        effects.extend(crate::review::press_key(review, key));
                    }
                }
                Event::Resize(w, h) => {
                    effects.extend(update(review, Action::Resized(w, h)));
                }
                Event::Mouse(m) => {
                    if let Some(m) = mouse(m) {
                        effects.extend(update(review, Action::Pointer(m)));
                    }
                }
                _ => {}
            }
        }
        for ev in events.try_iter().flatten() {
            watched(review, assets, &ev, keymaps, opts);
        }
        // notify follows a folder that was moved away (a watcher replacing the session), so
        // look at the file itself now and then too.
        if last_look.elapsed() > Duration::from_secs(1) {
            last_look = Instant::now();
            if !review.conflict && changed_on_disk(assets) {
                update(review, Action::ChangedOnDisk);
            }
            if assets.hold.as_mut().is_some_and(|l| !l.refresh()) {
                assets.hold = None;
                let why = "this session's lock is gone (another review took it over, or the folder was replaced)";
                update(review, Action::ReadOnly(why.into()));
            }
        }
        // A save a full disk refused is tried again every few seconds.
        if review.unsaved && last_retry.elapsed() > Duration::from_secs(3) {
            last_retry = Instant::now();
            effects.extend(update(review, Action::RetrySave));
        }
        if carry_out(terminal, review, assets, input, effects)? {
            return Ok(());
        }
    }
}

/// Asks the terminal which picture protocols it speaks (viuer reads the answers from stdin, so
/// the input thread must be paused); viuer remembers them.
fn graphics() -> String {
    let mut has = Vec::new();
    if viuer::get_kitty_support() != viuer::KittySupport::None {
        has.push("kitty graphics");
    }
    if viuer::is_iterm_supported() {
        has.push("iTerm2 images");
    }
    if viuer::is_sixel_supported() {
        has.push("sixel");
    }
    has.join(", ")
}

/// Terminal events on a thread of their own: crossterm's reader can spin on a terminal that
/// has gone (an SSH drop), and the main loop must still see SIGHUP and leave. It can be
/// paused, so another reader of stdin (viuer asking the terminal what it speaks) gets the
/// terminal's answers instead of the review taking them for keys.
struct Input {
    events: Receiver<std::io::Result<Event>>,
    paused: Arc<AtomicBool>,
    idle: Arc<AtomicBool>,
    gone: Arc<AtomicBool>,
}

impl Drop for Input {
    fn drop(&mut self) {
        // Stop reading before the next screen starts its own reader.
        self.gone.store(true, Ordering::Release);
        self.pause();
    }
}

impl Input {
    fn start() -> Self {
        let (tx, events) = channel();
        let paused = Arc::new(AtomicBool::new(false));
        let idle = Arc::new(AtomicBool::new(false));
        let gone = Arc::new(AtomicBool::new(false));
        let (p, i, g) = (paused.clone(), idle.clone(), gone.clone());
        std::thread::spawn(move || {
            loop {
                if g.load(Ordering::Acquire) {
                    i.store(true, Ordering::Release);
                    return;
                }
                if p.load(Ordering::Acquire) {
                    i.store(true, Ordering::Release);
                    std::thread::sleep(Duration::from_millis(10));
                    continue;
                }
                i.store(false, Ordering::Release);
                let ev = match event::poll(Duration::from_millis(50)) {
                    Ok(false) => continue,
                    Ok(true) => event::read(),
                    Err(e) => Err(e),
                };
                let failed = ev.is_err();
                if tx.send(ev).is_err() || failed {
                    return;
                }
            }
        });
        Self {
            events,
            paused,
            idle,
            gone,
        }
    }

    /// Stops reading stdin until `resume`; returns once the thread has stopped.
    fn pause(&self) {
        self.paused.store(true, Ordering::Release);
        let start = Instant::now();
        while !self.idle.load(Ordering::Acquire) && start.elapsed() < Duration::from_millis(500) {
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn resume(&self) {
        self.paused.store(false, Ordering::Release);
    }
}

/// Reacts to a change on disk: someone else's session.json, or a keymap file.
fn watched(
    review: &mut Review,
    assets: &Assets,
    ev: &notify::Event,
    keymaps: &[PathBuf],
    opts: &Options,
) {
    if matches!(ev.kind, notify::EventKind::Access(_)) {
        return;
    }
    for p in &ev.paths {
        if p.file_name().is_some_and(|n| n == SESSION_JSON) && p.starts_with(&assets.dir) {
            let now = std::fs::read(assets.dir.join(SESSION_JSON)).unwrap_or_default();
            if now != assets.on_disk && !review.conflict {
                update(review, Action::ChangedOnDisk);
            }
        } else if keymaps.iter().any(|k| k.file_name() == p.file_name()) {
            match load_keymap(opts.keymap.as_deref()) {
                Ok(map) => {
                    if map != review.keymap {
                        review.keymap = map;
                        update(review, Action::KeymapReloaded);
                    }
                }
                Err(e) => {
                    update(review, Action::KeymapFailed(format!("{e:#}")));
                }
            }
        }
    }
}

/// Carries out effects, and those the review asks for in answer; `true` when it is over.
fn carry_out(
    terminal: &mut ratatui::DefaultTerminal,
    review: &mut Review,
    assets: &mut Assets,
    input: &Input,
    effects: Vec<Effect>,
) -> Result<bool> {
    let mut frame = None;
    let mut quit = false;
    let mut queue: VecDeque<Effect> = effects.into();
    while let Some(fx) = queue.pop_front() {
        let more = match fx {
            Effect::Save => save_and_answer(review, assets),
            // Only the last frame asked for matters when keys come faster than decoding.
            Effect::LoadFrame(f) => {
                frame = Some(f);
                Vec::new()
            }
            Effect::Export => export(terminal, review, assets),
            Effect::Reload => {
                reload(review, assets);
                Vec::new()
            }
            Effect::Zoom => {
                zoom(terminal, review, input)?;
                Vec::new()
            }
            Effect::Quit => {
                quit = true;
                Vec::new()
            }
        };
        queue.extend(more);
    }
    if let Some(f) = frame {
        load_frame(review, assets, f);
    }
    Ok(quit)
}

/// Writes the decided elements and the scene; the review hears how it went.
pub fn export_and_answer(
    review: &mut Review,
    assets: &Assets,
    redraw: &mut dyn FnMut(&Review),
) -> Vec<Effect> {
    let started = Instant::now();
    redraw(review);
    let result = super::decided::write(
        &assets.dir,
        &review.session,
        &review.derived,
        review.ink.as_deref(),
    )
    .and_then(|_| {
        let dir = assets.dir.clone();
        let scene = crate::export::export(
            &dir,
            &crate::export::ExportOptions::default(),
            &mut |step, done, total| {
                update(
                    review,
                    Action::ExportProgress {
                        step: step.to_owned(),
                        done,
                        total,
                    },
                );
                redraw(review);
            },
        )?;
        Ok(scene)
    });
    let (answer, hint) = match result {
        Ok(report) => (
            Action::Exported {
                report: report.to_string(),
                millis: started.elapsed().as_millis() as u64,
            },
            Some(crate::export::preview::hint(&report.dir)),
        ),
        Err(e) => (Action::ExportFailed(format!("{e:#}")), None),
    };
    let effects = update(review, answer);
    if let Some(h) = hint {
        review.status = format!("{}; {h}", review.status);
    }
    effects
}

fn export(
    terminal: &mut ratatui::DefaultTerminal,
    review: &mut Review,
    assets: &mut Assets,
) -> Vec<Effect> {
    export_and_answer(review, assets, &mut |r| {
        let _ = terminal.draw(|f| f.render_widget(r, f.area()));
    })
}

fn reload(review: &mut Review, assets: &mut Assets) {
    match session::read(&assets.dir) {
        Ok(s) => {
            assets.on_disk = std::fs::read(assets.dir.join(SESSION_JSON)).unwrap_or_default();
            let pictures = std::mem::take(&mut review.pictures);
            let mut fresh = Review::new(s, &review.name, review.keymap.clone(), review.display);
            fresh.pictures = pictures;
            fresh.size = review.size;
            fresh.read_only.clone_from(&review.read_only);
            // A watcher may have replaced the whole folder: its crops and timing too.
            let crops = read_crops(&assets.dir, &fresh.session);
            let ink = read_ink(&assets.dir, &fresh.session, &crops);
            take_crops(&mut fresh, crops, ink);
            let f = fresh.frame;
            *review = fresh;
            update(review, Action::Reloaded);
            load_frame(review, assets, f);
        }
        Err(e) => {
            update(review, Action::ReloadFailed(e.to_string()));
        }
    }
}

/// Shows the large picture at the terminal's full fidelity (kitty, iTerm2 or sixel) outside
/// the TUI until a key is pressed; where the terminal has none of them, full-screen half
/// blocks in the review's own colour mapping, so the two views agree.
fn zoom(terminal: &mut ratatui::DefaultTerminal, review: &mut Review, input: &Input) -> Result<()> {
    let img = match review.view {
        BigView::Scan => review.pictures.scan.clone(),
        BigView::Element => review
            .element()
            .and_then(|e| review.pictures.elements.get(&e.id()).cloned()),
        BigView::Frame | BigView::Paper => review.pictures.frame.as_ref().map(|f| f.1.clone()),
    };
    let Some(img) = img else {
        update(
            review,
            Action::ZoomFailed("nothing to zoom into yet".into()),
        );
        return Ok(());
    };
    input.pause();
    let graphics = graphics();
    input.resume();
    if graphics.is_empty() {
        terminal.draw(|f| zoom_blocks(f, &img, review))?;
        wait_key(input)?;
        terminal.clear()?;
        update(review, Action::Zoomed("blocks".into()));
        return Ok(());
    }
    ratatui::restore();
    let (w, h) = crossterm::terminal::size().unwrap_or((80, 24));
    // The largest size with the picture's own shape, a cell being about twice as tall as wide.
    let (cols, rows) = (f64::from(w), f64::from(h.saturating_sub(2)) * 2.0);
    let aspect = f64::from(img.width()) / f64::from(img.height().max(1));
    let width = cols.min(rows * aspect).max(1.0);
    let config = viuer::Config {
        width: Some(width as u32),
        height: Some(((width / aspect) / 2.0).max(1.0) as u32),
        absolute_offset: false,
        ..viuer::Config::default()
    };
    print!("\x1b[2J\x1b[H");
    let shown = viuer::print(&image::DynamicImage::ImageRgba8((*img).clone()), &config);
    outln!(
        "\n{} ({graphics}) — press any key to go back",
        review.view.label()
    );
    crossterm::terminal::enable_raw_mode()?;
    wait_key(input)?;
    *terminal = ratatui::try_init()?;
    crossterm::execute!(std::io::stdout(), crossterm::event::EnableMouseCapture)?;
    terminal.clear()?;
    update(
        review,
        match shown {
            Ok(_) => Action::Zoomed(graphics),
            Err(e) => Action::ZoomFailed(e.to_string()),
        },
    );
    Ok(())
}

/// The whole screen as one half-block picture of `img`, with a line saying how to go back.
fn zoom_blocks(f: &mut ratatui::Frame, img: &RgbaImage, review: &Review) {
    use crate::review::view::picture::{Fit, Raster, sample_area};
    let area = f.area();
    let pic = ratatui::layout::Rect::new(area.x, area.y, area.width, area.height.saturating_sub(1));
    let mut raster = Raster::new(pic, [0, 0, 0]);
    let fit = Fit::new(f64::from(img.width()), f64::from(img.height()), &raster);
    let radius = 0.5 / fit.scale;
    raster.paint(&fit, |p| {
        sample_area(img, p, radius).map(|c| [c[0], c[1], c[2]])
    });
    raster.blit(f.buffer_mut(), pic, review.display.colours);
    let line = ratatui::layout::Rect::new(area.x, area.bottom().saturating_sub(1), area.width, 1);
    f.render_widget(
        ratatui::widgets::Paragraph::new(format!(
            "{} in {} colours (no kitty, iTerm2 or sixel here) — press any key to go back",
            review.view.label(),
            review.display.colours.label()
        )),
        line,
    );
}

fn wait_key(input: &Input) -> Result<()> {
    loop {
        match input.events.recv() {
            Ok(Ok(Event::Key(k))) if k.kind == KeyEventKind::Press => return Ok(()),
            Ok(Ok(_)) => {}
            Ok(Err(e)) => return Err(e.into()),
            Err(_) => bail!("the terminal's input is gone"),
        }
    }
}

/// The left button's press, drag and release, as the review's mouse.
#[must_use]
pub fn mouse(m: MouseEvent) -> Option<Mouse> {
    let kind = match m.kind {
        MouseEventKind::Down(MouseButton::Left) => MouseKind::Down,
        MouseEventKind::Drag(MouseButton::Left) => MouseKind::Drag,
        MouseEventKind::Up(MouseButton::Left) => MouseKind::Up,
        _ => return None,
    };
    Some(Mouse {
        kind,
        col: m.column,
        row: m.row,
    })
}

/// A crossterm key as the review's key.
#[must_use]
pub fn key(code: KeyCode, mods: KeyModifiers) -> Option<Key> {
    let code = match code {
        KeyCode::Char(c) => Code::Char(c),
        KeyCode::Left => Code::Left,
        KeyCode::Right => Code::Right,
        KeyCode::Up => Code::Up,
        KeyCode::Down => Code::Down,
        KeyCode::Home => Code::Home,
        KeyCode::End => Code::End,
        KeyCode::PageUp => Code::PageUp,
        KeyCode::PageDown => Code::PageDown,
        KeyCode::Enter => Code::Enter,
        KeyCode::Esc => Code::Esc,
        KeyCode::Tab => Code::Tab,
        KeyCode::BackTab => Code::BackTab,
        KeyCode::Backspace => Code::Backspace,
        KeyCode::Delete => Code::Delete,
        KeyCode::F(n) => Code::F(n),
        _ => return None,
    };
    Some(
        Key {
            code,
            ctrl: mods.contains(KeyModifiers::CONTROL),
            alt: mods.contains(KeyModifiers::ALT),
            shift: mods.contains(KeyModifiers::SHIFT),
        }
        .normalised(),
    )
}

/// The rows of the session list from `root`'s catalog, and each row's session folder.
fn list_rows(root: &Path) -> Result<(Vec<crate::review::listing::Row>, Vec<Option<PathBuf>>)> {
    Ok(super::catalog::catalog(root)?
        .into_iter()
        .map(|s| {
            let openable = s.dir.as_deref().is_some_and(session::is_session);
            let note = s.error.unwrap_or_else(|| {
                if s.state == super::catalog::SessionState::Auto {
                    "accepted as proposed and exported (--auto or watch)".into()
                } else {
                    String::new()
                }
            });
            let row = crate::review::listing::Row {
                name: s.name,
                state: s.state.label().to_owned(),
                elements: s.elements,
                decisions: s.decisions,
                note,
                openable,
            };
            (row, s.dir)
        })
        .unzip())
}

/// `sumie ROOT`: the sessions in a folder (what `sumie watch` fills); return opens one in the
/// review, and quitting the review comes back to the list.
pub fn run_list(root: &Path, opts: &Options) -> Result<()> {
    use std::io::IsTerminal;
    let (rows, mut dirs) = list_rows(root)?;
    if rows.is_empty() {
        bail!(
            "{} holds no session folders (NAME.sumie/ with a session.json); make one with `sumie VIDEO SCAN --out DIR` or `sumie watch INBOX --out {}`",
            root.display(),
            root.display()
        );
    }
    if !std::io::stdout().is_terminal() || !std::io::stdin().is_terminal() {
        bail!(
            "the session list needs a terminal; `sumie watch --status {}` prints it",
            root.display()
        );
    }
    let keymap = load_keymap(opts.keymap.as_deref())?;
    let mut list = crate::review::listing::Listing::new(&root.display().to_string(), rows, keymap);
    let stop = stop_on_signals()?;
    loop {
        let mut terminal = ratatui::try_init()?;
        let guard = TerminalGuard { mouse: false };
        let input = Input::start();
        let chosen = loop {
            terminal.draw(|f| f.render_widget(&list, f.area()))?;
            if stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            let ev = match input.events.recv_timeout(Duration::from_millis(200)) {
                Ok(ev) => ev?,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    bail!("the terminal's input is gone")
                }
            };
            let Event::Key(k) = ev else { continue };
            if k.kind == KeyEventKind::Release {
                continue;
            }
            let Some(key) = key(k.code, k.modifiers) else {
                continue;
            };
            match list.press(key) {
                Some(crate::review::listing::ListEffect::Open(i)) => break i,
                Some(crate::review::listing::ListEffect::Refresh) => {
                    let (rows, d) = list_rows(root)?;
                    list.replace(rows);
                    dirs = d;
                    list.status = format!("read {} again", root.display());
                }
                Some(crate::review::listing::ListEffect::Quit) => return Ok(()),
                None => {}
            }
        };
        drop(input);
        drop(guard);
        let Some(dir) = dirs.get(chosen).cloned().flatten() else {
            continue;
        };
        if let Err(e) = run(&dir, opts) {
            list.status = format!("{}: {e:#}", list.rows[chosen].name);
        }
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        let (rows, d) = list_rows(root)?;
        list.replace(rows);
        dirs = d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_file_sets_the_colours_and_a_mistake_names_the_file_and_line() {
        let p = Path::new("/home/u/.config/sumie/config.toml");
        assert_eq!(
            parse_config("color = \"256\"\n", p).unwrap(),
            ColourChoice::C256
        );
        assert_eq!(
            parse_config("color = \"16\"\n", p).unwrap(),
            ColourChoice::C16
        );
        assert_eq!(parse_config("", p).unwrap(), ColourChoice::Auto);
        let e = parse_config("\ncolor = \"257\"\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/home/u/.config/sumie/config.toml:2:"), "{e}");
        assert!(e.contains("color = \"auto\""), "{e}");
        let e = parse_config("colour = \"256\"\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("config.toml:1:") && e.contains("colour"), "{e}");
    }
}
