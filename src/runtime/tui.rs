//! The review's imperative shell: opens a session folder, owns the terminal (restored on
//! panic, error, Ctrl-C, SIGTERM and SIGHUP), turns terminal events into keys for the pure
//! [`Review`], and carries out its effects: decoding frames, saving session.json atomically,
//! exporting, reloading, zooming. It watches session.json and the keymap files with notify.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use image::RgbaImage;
use notify::Watcher;

use super::frames::Frames;
use super::session::{self, SESSION_JSON};
use crate::review::keymap::{Code, Key, Keymap};
use crate::review::{Action, BigView, Colours, Display, Effect, Review, update};

/// How the review was asked to look and behave.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// A keymap file merged over the default and the user's file.
    pub keymap: Option<PathBuf>,
    pub no_images: bool,
}

/// The keymap files in effect, in merge order (the default is built in).
#[must_use]
pub fn keymap_files(explicit: Option<&Path>) -> Vec<PathBuf> {
    let config = std::env::var_os("XDG_CONFIG_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")));
    let mut files: Vec<PathBuf> = config
        .map(|c| c.join("sumie").join("keymap.toml"))
        .filter(|p| p.is_file())
        .into_iter()
        .collect();
    files.extend(explicit.map(Path::to_owned));
    files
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

/// The colours the terminal says it has.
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
    scan: Option<Receiver<Option<(RgbaImage, f64)>>>,
}

/// The longest side of the scan as the review holds it.
const SCAN_SIDE: u32 = 1200;

/// Opens `dir` as a review: the session, the keymap, the element crops and the current frame;
/// the scan loads in the background.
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
    let mut review = Review::new(session, &name, keymap, display);
    load_elements(dir, &mut review);
    let (frames, frames_error) = match Frames::open(Path::new(&review.session.inputs.video)) {
        Ok(f) => (Some(f), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let scan_path = PathBuf::from(&review.session.inputs.scan);
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let img = image::open(&scan_path).ok().map(|i| {
            let (w, h) = (i.width(), i.height());
            let s = (f64::from(SCAN_SIDE) / f64::from(w.max(h))).min(1.0);
            let small = i.resize(
                ((f64::from(w) * s) as u32).max(1),
                ((f64::from(h) * s) as u32).max(1),
                image::imageops::FilterType::Triangle,
            );
            (small.to_rgba8(), s)
        });
        let _ = tx.send(img);
    });
    let mut assets = Assets {
        dir: dir.to_owned(),
        frames,
        frames_error,
        on_disk,
        scan: Some(rx),
    };
    if let Some(e) = &assets.frames_error {
        review.status = format!("no frames: {e}; the rest of the review works");
    }
    let f = review.frame;
    load_frame(&mut review, &mut assets, f);
    Ok((review, assets))
}

fn load_elements(dir: &Path, review: &mut Review) {
    review.pictures.elements.clear();
    for e in &review.session.proposal.elements {
        if let Ok(img) = image::open(dir.join(&e.image)) {
            review
                .pictures
                .elements
                .insert(e.id, Arc::new(img.to_rgba8()));
        }
    }
}

/// Decodes frame `f` into the review's pictures (the status says why when it cannot).
pub fn load_frame(review: &mut Review, assets: &mut Assets, f: u64) {
    let Some(frames) = assets.frames.as_mut() else {
        return;
    };
    match frames.frame(f) {
        Ok(img) => review.pictures.frame = Some((f, img)),
        Err(e) => review.status = format!("cannot show frame {f}: {e}"),
    }
}

/// Takes the scan if the background load has finished; waits for it when `wait`.
pub fn poll_scan(review: &mut Review, assets: &mut Assets, wait: bool) {
    let Some(rx) = &assets.scan else { return };
    let got = if wait {
        rx.recv().ok()
    } else {
        rx.try_recv().ok()
    };
    if let Some(img) = got {
        if let Some((img, s)) = img {
            review.pictures.scan = Some(Arc::new(img));
            review.pictures.scan_scale = s;
        } else {
            review.status = format!("cannot read the scan {}", review.session.inputs.scan);
        }
        assets.scan = None;
    }
}

/// Saves the review's session.json.
/// Saves the review's session.json, unless the file on disk is no longer the one we last read
/// or wrote (another program, or a watcher that replaced the whole folder): that is refused
/// with [`ChangedOnDisk`], so nothing of theirs is overwritten.
pub fn save(review: &Review, assets: &mut Assets) -> Result<()> {
    if changed_on_disk(assets) {
        return Err(ChangedOnDisk.into());
    }
    assets.on_disk = session::save(&assets.dir, &review.session)?;
    Ok(())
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
struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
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
    let (mut review, mut assets) = load(dir, opts, colours())?;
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
    let guard = TerminalGuard;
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
        // Decisions are saved as they are made; this keeps the place too.
        let _ = update(&mut review, Action::Quit);
        if !review.conflict {
            let _ = save(&review, &mut assets);
        }
    }
    drop(guard);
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
    loop {
        poll_scan(review, assets, false);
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
                Err(e) => review.status = format!("keymap not reloaded: {e:#}"),
            }
        }
    }
}

/// Carries out effects; `true` when the review is over.
fn carry_out(
    terminal: &mut ratatui::DefaultTerminal,
    review: &mut Review,
    assets: &mut Assets,
    input: &Input,
    effects: Vec<Effect>,
) -> Result<bool> {
    let mut frame = None;
    let mut quit = false;
    for fx in effects {
        match fx {
            Effect::Save => match save(review, assets) {
                Ok(()) => {}
                Err(e) if e.is::<ChangedOnDisk>() => {
                    update(review, Action::ChangedOnDisk);
                    review.status = "NOT SAVED: session.json changed on disk (another program, or sumie watch ran the capture again); L reloads it and the last decision is lost".into();
                }
                Err(e) => {
                    review.status = format!("NOT SAVED: {e:#}");
                    update(review, Action::Failed);
                }
            },
            // Only the last frame asked for matters when keys come faster than decoding.
            Effect::LoadFrame(f) => frame = Some(f),
            Effect::Export => {
                export(terminal, review, assets);
            }
            Effect::Reload => reload(review, assets),
            Effect::Zoom => zoom(terminal, review, input)?,
            Effect::Quit => quit = true,
        }
    }
    if let Some(f) = frame {
        load_frame(review, assets, f);
    }
    Ok(quit)
}

fn export(terminal: &mut ratatui::DefaultTerminal, review: &mut Review, assets: &mut Assets) {
    let started = Instant::now();
    review.status = "exporting elements…".into();
    let _ = terminal.draw(|f| f.render_widget(&*review, f.area()));
    let result =
        super::decided::write(&assets.dir, &review.session, &review.derived).and_then(|_| {
            let dir = assets.dir.clone();
            let scene = crate::export::export(
                &dir,
                &crate::export::ExportOptions::default(),
                &mut |step, done, total| {
                    review.status = format!("exporting: {step} {done}/{total}");
                    let _ = terminal.draw(|f| f.render_widget(&*review, f.area()));
                },
            )?;
            Ok(scene)
        });
    match result {
        Ok(report) => {
            review.session.exported = Some(review.session.decisions.len());
            if let Err(e) = save(review, assets) {
                review.status = format!("exported, but session.json not saved: {e:#}");
                return;
            }
            review.status = format!(
                "exported {report} in {:.1} s; {}",
                started.elapsed().as_secs_f64(),
                crate::export::preview::hint(&report.dir)
            );
            update(review, Action::Exported);
        }
        Err(e) => {
            review.status = format!("export failed: {e:#}");
            update(review, Action::Failed);
        }
    }
}

fn reload(review: &mut Review, assets: &mut Assets) {
    match session::read(&assets.dir) {
        Ok(s) => {
            assets.on_disk = std::fs::read(assets.dir.join(SESSION_JSON)).unwrap_or_default();
            let pictures = std::mem::take(&mut review.pictures);
            let mut fresh = Review::new(s, &review.name, review.keymap.clone(), review.display);
            fresh.pictures = pictures;
            fresh.size = review.size;
            load_elements(&assets.dir, &mut fresh);
            fresh.status = format!(
                "reloaded session.json: {} decision{}",
                fresh.session.decisions.len(),
                if fresh.session.decisions.len() == 1 {
                    ""
                } else {
                    "s"
                }
            );
            let f = fresh.frame;
            *review = fresh;
            load_frame(review, assets, f);
        }
        Err(e) => review.status = format!("cannot reload: {e}"),
    }
}

/// Shows the large picture at the terminal's full fidelity (kitty, iTerm2, sixel, or blocks)
/// outside the TUI until a key is pressed.
fn zoom(terminal: &mut ratatui::DefaultTerminal, review: &mut Review, input: &Input) -> Result<()> {
    let img = match review.view {
        BigView::Scan => review.pictures.scan.clone(),
        BigView::Element => review
            .element()
            .and_then(|e| review.pictures.elements.get(&e.id()).cloned()),
        BigView::Frame | BigView::Paper => review.pictures.frame.as_ref().map(|f| f.1.clone()),
    };
    let Some(img) = img else {
        review.status = "nothing to zoom into yet".into();
        return Ok(());
    };
    ratatui::restore();
    input.pause();
    crossterm::terminal::enable_raw_mode()?;
    let graphics = graphics();
    crossterm::terminal::disable_raw_mode()?;
    input.resume();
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
    let with = if graphics.is_empty() {
        "blocks".to_owned()
    } else {
        graphics
    };
    outln!(
        "\n{} ({with}) — press any key to go back",
        review.view.label()
    );
    crossterm::terminal::enable_raw_mode()?;
    loop {
        match input.events.recv() {
            Ok(Ok(Event::Key(k))) if k.kind == KeyEventKind::Press => break,
            Ok(Ok(_)) => {}
            Ok(Err(e)) => return Err(e.into()),
            Err(_) => bail!("the terminal's input is gone"),
        }
    }
    *terminal = ratatui::try_init()?;
    terminal.clear()?;
    review.status = match shown {
        Ok(_) => format!("zoomed: {}", review.view.label()),
        Err(e) => format!("zoom failed: {e}"),
    };
    Ok(())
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
            let row = crate::review::listing::Row {
                name: s.name,
                state: s.state.label().to_owned(),
                elements: s.elements,
                decisions: s.decisions,
                note: s.error.unwrap_or_default(),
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
        let guard = TerminalGuard;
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
