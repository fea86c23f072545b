//! The real binary in tmux, as a curator uses it: keys sent with `send-keys`, the screen read
//! with `capture-pane`, decisions read back from session.json; and what a kill -9, SIGTERM or
//! SIGHUP in the middle of a review leaves behind.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use sumie::scene::{Decision, SessionFile};

/// The timeline legend's last word: drawn last, so once it shows the whole screen is there.
const LEGEND_END: &str = "speck";

/// A session folder made by the real pipeline from the bundled orchid fixture, once per run.
fn fixture_session() -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    let root = DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/orchid");
        let out = Command::new(env!("CARGO_BIN_EXE_sumie"))
            .arg(fixtures.join("capture.mp4"))
            .arg(fixtures.join("scan.jpg"))
            .args(["--auto", "--out"])
            .arg(d.path().join("orchid.sumie"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        d
    });
    root.path().join("orchid.sumie")
}

/// A copy of the fixture session for one test.
fn copy_session(to: &Path) -> PathBuf {
    let from = fixture_session();
    let dir = to.join("orchid.sumie");
    let status = Command::new("cp")
        .arg("-r")
        .arg(&from)
        .arg(&dir)
        .status()
        .unwrap();
    assert!(status.success());
    dir
}

/// One tmux server per test (its own socket), killed on drop. sumie runs under `sh`, which
/// writes its exit status to a file (tmux's own `pane_dead_status` is not reliable).
struct Tmux {
    socket: String,
    status: PathBuf,
}

impl Tmux {
    fn start(name: &str, dir: &Path, width: u16, height: u16) -> Self {
        let root = dir.parent().unwrap();
        let t = Self {
            socket: format!("sumie-test-{name}-{}", std::process::id()),
            status: root.join("exit-status"),
        };
        let xdg = root.join("config");
        let script = format!(
            "'{}' '{}'; echo $? > '{}'; sleep 600",
            env!("CARGO_BIN_EXE_sumie"),
            dir.display(),
            t.status.display()
        );
        let ok = t
            .cmd()
            .args([
                "new-session",
                "-d",
                "-s",
                "main",
                "-x",
                &width.to_string(),
                "-y",
                &height.to_string(),
            ])
            .arg("-e")
            .arg(format!("XDG_CONFIG_HOME={}", xdg.display()))
            .args(["-e", "COLORTERM=truecolor", "-e", "TERM=xterm-256color"])
            .args(["sh", "-c", &script])
            .status()
            .unwrap();
        assert!(ok.success(), "tmux could not start");
        t
    }

    fn cmd(&self) -> Command {
        let mut c = Command::new("tmux");
        c.args(["-L", &self.socket]);
        c
    }

    fn keys(&self, keys: &[&str]) {
        let ok = self
            .cmd()
            .args(["send-keys", "-t", "main"])
            .args(keys)
            .status()
            .unwrap();
        assert!(ok.success());
    }

    fn screen(&self) -> String {
        let out = self
            .cmd()
            .args(["capture-pane", "-p", "-t", "main"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Waits up to 30 s for the screen to show `text` (CI runs it beside video-heavy tests on
    /// two cores; a pass takes well under a second).
    fn wait_for(&self, text: &str) -> String {
        let start = Instant::now();
        loop {
            let s = self.screen();
            if s.contains(text) {
                return s;
            }
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "no {text:?} on screen:\n{s}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// sumie's process id (the child of the pane's shell).
    fn pid(&self) -> i32 {
        let out = self
            .cmd()
            .args(["display-message", "-p", "-t", "main", "#{pane_pid}"])
            .output()
            .unwrap();
        let shell = String::from_utf8_lossy(&out.stdout).trim().to_owned();
        let out = Command::new("pgrep").args(["-P", &shell]).output().unwrap();
        let pids = String::from_utf8_lossy(&out.stdout);
        pids.lines()
            .next()
            .expect("sumie runs under the shell")
            .trim()
            .parse()
            .unwrap()
    }

    /// Waits up to 20 s for sumie to exit; its exit status as the shell saw it.
    fn wait_exit(&self) -> String {
        let start = Instant::now();
        loop {
            if let Ok(s) = std::fs::read_to_string(&self.status)
                && s.ends_with('\n')
            {
                return s.trim().to_owned();
            }
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "sumie did not exit:\n{}",
                self.screen()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd().arg("kill-server").status();
    }
}

fn decisions(dir: &Path) -> Vec<Decision> {
    let s: SessionFile =
        serde_json::from_slice(&std::fs::read(dir.join("session.json")).unwrap()).unwrap();
    s.decisions
}

/// Waits up to 20 s for session.json to hold `n` decisions.
fn wait_decisions(dir: &Path, n: usize) -> Vec<Decision> {
    let start = Instant::now();
    loop {
        let d = decisions(dir);
        if d.len() >= n {
            return d;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "{} decisions, wanted {n}",
            d.len()
        );
        std::thread::sleep(Duration::from_millis(30));
    }
}

#[test]
fn a_curator_rejects_an_element_in_tmux_and_it_reaches_session_json() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    let t = Tmux::start("reject", &dir, 160, 48);
    // The legend is drawn last: once it shows, the whole first screen is there.
    let s = t.wait_for(LEGEND_END);
    assert!(s.contains("sumie · orchid.sumie · frame 0/909"), "{s}");
    assert!(s.contains("elements") && s.contains("timeline"), "{s}");
    assert!(s.contains("▀"), "the frame is drawn in half blocks:\n{s}");
    t.keys(&["n", "n", "x"]);
    let s = t.wait_for("rejected element 1");
    assert!(s.contains("1 rejected"), "{s}");
    let d = wait_decisions(&dir, 2);
    assert_eq!(d.last(), Some(&Decision::Reject { element: 1 }));
    t.keys(&["?"]);
    t.wait_for("keys · type to filter");
    // Esc and q sent together read as Alt-q, as in any terminal; a person pauses between.
    t.keys(&["Escape"]);
    let start = Instant::now();
    while t.screen().contains("keys · type to filter") {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "help did not close"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    t.keys(&["q"]);
    t.wait_for("1 decision since the last export");
    t.keys(&["q"]);
    assert_eq!(t.wait_exit(), "0");
    let s = t.screen();
    assert!(
        !s.contains("timeline"),
        "the terminal is restored after quitting:\n{s}"
    );
}

#[test]
fn a_kill_9_while_deciding_loses_at_most_the_decision_being_made() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    let t = Tmux::start("kill", &dir, 120, 40);
    t.wait_for("sumie · orchid.sumie");
    t.keys(&["n", "x", "x"]);
    let before = wait_decisions(&dir, 3);
    // The next decision and the kill race; whichever wins, nothing before it is lost.
    t.keys(&["x"]);
    let ok = Command::new("kill")
        .args(["-9", &t.pid().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    assert_eq!(t.wait_exit(), "137", "killed by SIGKILL");
    let after = decisions(&dir);
    assert!(
        after.len() == before.len() || after.len() == before.len() + 1,
        "{after:?}"
    );
    assert_eq!(after[..before.len()], before[..]);
    let stray: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(
        stray.len() <= 1,
        "at most one interrupted temp file: {stray:?}"
    );
}

#[test]
fn sigterm_and_sighup_end_the_review_with_every_decision_and_the_place_saved() {
    for (sig, name) in [("-TERM", "term"), ("-HUP", "hup")] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = copy_session(tmp.path());
        let t = Tmux::start(name, &dir, 120, 40);
        t.wait_for("sumie · orchid.sumie");
        t.keys(&["n", "a", "Right", "Right"]);
        wait_decisions(&dir, 2);
        // Where the keys left the cursor, wherever the pipeline put the keyframes: the frame
        // in the title once it has held still for a second (a loaded machine is slow to move).
        let frame = || -> u64 {
            let screen = t.screen();
            let after = screen
                .split("· frame ")
                .nth(1)
                .expect("the title shows the frame");
            after.split('/').next().unwrap().trim().parse().unwrap()
        };
        let start = Instant::now();
        let (mut here, mut still) = (frame(), 0);
        while still < 4 {
            assert!(start.elapsed() < Duration::from_secs(20), "{}", t.screen());
            std::thread::sleep(Duration::from_millis(250));
            let now = frame();
            still = if now == here { still + 1 } else { 0 };
            here = now;
        }
        let ok = Command::new("kill")
            .args([sig, &t.pid().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
        assert_eq!(t.wait_exit(), "0", "{sig} ends the review cleanly");
        let s: SessionFile =
            serde_json::from_slice(&std::fs::read(dir.join("session.json")).unwrap()).unwrap();
        assert_eq!(
            s.decisions.last(),
            Some(&Decision::Accept { element: 0 }),
            "{sig}"
        );
        assert_eq!(s.place.frame, here, "{sig}: the place is kept");
    }
}

#[test]
fn a_session_json_changed_by_another_program_is_not_overwritten() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    let t = Tmux::start("conflict", &dir, 160, 48);
    t.wait_for("sumie · orchid.sumie");
    let mut other: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("session.json")).unwrap()).unwrap();
    other["decisions"] = serde_json::json!([{"decision": "reject", "element": 3}]);
    std::fs::write(
        dir.join("session.json"),
        serde_json::to_vec_pretty(&other).unwrap(),
    )
    .unwrap();
    t.wait_for("CHANGED ON DISK");
    t.keys(&["n", "a"]);
    t.wait_for("reload it first");
    assert_eq!(
        decisions(&dir),
        vec![Decision::Reject { element: 3 }],
        "not overwritten"
    );
    t.keys(&["L"]);
    t.wait_for("reloaded session.json: 1 decision");
    t.keys(&["x"]);
    let d = wait_decisions(&dir, 2);
    assert_eq!(d[0], Decision::Reject { element: 3 });
    t.keys(&["q"]);
    t.wait_for("quits anyway");
    t.keys(&["q"]);
    t.wait_exit();
}

#[test]
fn a_changed_keymap_file_is_picked_up_by_the_running_review() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    let config = tmp.path().join("config/sumie");
    std::fs::create_dir_all(&config).unwrap();
    std::fs::write(config.join("keymap.toml"), "[normal]\nj = \"next_frame\"\n").unwrap();
    let t = Tmux::start("keymap", &dir, 160, 48);
    t.wait_for("sumie · orchid.sumie");
    t.keys(&["j"]);
    t.wait_for("frame 1/909");
    std::fs::write(
        config.join("keymap.toml"),
        "[normal]\nj = \"forward_second\"\n",
    )
    .unwrap();
    t.wait_for("keymap file changed: reloaded");
    t.keys(&["j"]);
    t.wait_for("frame 31/909");
    t.keys(&["q"]);
    t.wait_exit();
}

#[test]
fn a_folder_of_sessions_lists_their_states_and_opens_one() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("root");
    std::fs::create_dir_all(&root).unwrap();
    copy_session(&root);
    // What the watcher leaves for a failed capture: the error file and the ledger's reason.
    std::fs::write(
        root.join("bad.error.txt"),
        "sumie watch could not process…\n",
    )
    .unwrap();
    let file = |f: &str| sumie::watch::ledger::FileIdentity {
        file: f.into(),
        size: 1,
        mtime_ns: 1,
        head_blake3: String::new(),
    };
    let mut ledger = sumie::watch::ledger::Ledger::default();
    ledger.runs.push(sumie::watch::ledger::Run {
        capture: "bad".into(),
        run: 1,
        identity: sumie::watch::ledger::Identity {
            video: file("bad.mp4"),
            scan: file("bad.jpg"),
        },
        outcome: sumie::watch::ledger::Outcome::Failed,
        session: None,
        elements: None,
        error: Some("no sheet of paper in view".into()),
        started: 0,
        finished: 0,
        secs: 0.0,
    });
    ledger.store(&root).unwrap();
    let t = Tmux::start("list", &root, 120, 30);
    let s = t.wait_for("sessions in");
    assert!(s.contains("no sheet of paper in view"), "{s}");
    assert!(
        s.lines()
            .any(|l| l.contains("orchid") && l.contains("auto") && l.contains("exported")),
        "--auto's session has a state of its own: {s}"
    );
    t.keys(&["Down", "Enter"]);
    t.wait_for("sumie · orchid.sumie · frame");
    t.wait_for("no decisions of yours yet");
    t.keys(&["n", "x"]);
    wait_decisions(&root.join("orchid.sumie"), 2);
    t.keys(&["q"]);
    t.wait_for("quits anyway");
    t.keys(&["q"]);
    let s = t.wait_for("sessions in");
    let row = s.lines().find(|l| l.contains("orchid")).unwrap();
    assert!(row.contains("reviewed") && row.contains(" 1 "), "{row}");
    t.keys(&["q"]);
    assert_eq!(t.wait_exit(), "0");
}

#[test]
fn a_session_folder_replaced_under_the_review_is_not_written_over() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    let t = Tmux::start("replaced", &dir, 160, 48);
    t.wait_for(LEGEND_END);
    t.keys(&["n", "x"]);
    wait_decisions(&dir, 2);
    // What `sumie watch` does when the capture runs again: a new folder renamed into place.
    let fresh = tmp.path().join("fresh.sumie");
    let status = Command::new("cp")
        .arg("-r")
        .arg(fixture_session())
        .arg(&fresh)
        .status()
        .unwrap();
    assert!(status.success());
    std::fs::rename(&dir, tmp.path().join("orchid.sumie.reviewed-1")).unwrap();
    std::fs::rename(&fresh, &dir).unwrap();
    // Two things notice it, each in its own time: the changed session.json, and the lock
    // that is gone with the old folder. The review ends up read-only either way.
    t.wait_for("CHANGED ON DISK");
    t.wait_for(" READ-ONLY ");
    t.keys(&["x"]);
    t.wait_for("read-only: this session's lock is gone");
    assert_eq!(
        decisions(&dir),
        vec![Decision::AcceptAll],
        "the new run is left as it is"
    );
    // A read-only review has nothing to save, so it leaves at once.
    t.keys(&["q"]);
    assert_eq!(t.wait_exit(), "0");
    assert_eq!(
        decisions(&dir),
        vec![Decision::AcceptAll],
        "quitting does not write it either"
    );
}

/// The proposed elements of a session folder (not the strokes kept for splitting).
fn proposed(dir: &Path) -> Vec<sumie::scene::ProposedElement> {
    let s: SessionFile =
        serde_json::from_slice(&std::fs::read(dir.join("session.json")).unwrap()).unwrap();
    s.proposal
        .elements
        .into_iter()
        .filter(|e| e.part_of.is_none())
        .collect()
}

/// The id after every id the session's proposal uses.
fn next_id(dir: &Path) -> u32 {
    let s = sumie::runtime::session::read(dir).unwrap();
    s.proposal.elements.iter().map(|e| e.id).max().unwrap() + 1
}

#[test]
fn a_curator_splits_an_element_at_a_frame_and_the_quit_prompt_exports_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    // The element painted over the most frames, and a frame halfway through its painting.
    let els = proposed(&dir);
    let (k, e) = els
        .iter()
        .enumerate()
        .max_by_key(|(_, e)| e.frames.map_or(0, |f| f[1] - f[0]))
        .unwrap();
    let [first, last] = e.frames.unwrap();
    let mid = u64::midpoint(first, last);
    let t = Tmux::start("split", &dir, 120, 40);
    t.wait_for(LEGEND_END);
    t.wait_for("accepted as proposed by --auto and exported");
    for _ in 0..k {
        t.keys(&["Down"]);
    }
    t.keys(&["g"]);
    t.keys(&[&mid.to_string(), "Enter"]);
    t.wait_for(&format!("frame {mid}/"));
    t.keys(&["S"]);
    let s = t.wait_for("split element");
    // The new element's id comes after every id the proposal used (strokes included).
    let next = next_id(&dir);
    let d = wait_decisions(&dir, 2);
    assert_eq!(
        d.last(),
        Some(&Decision::SplitAtFrame {
            element: e.id,
            frame: mid,
            into: next,
        }),
        "{s}"
    );
    t.keys(&["q"]);
    t.wait_for("1 decision since the last export");
    t.wait_for("E exports and quits");
    t.keys(&["E"]);
    assert_eq!(t.wait_exit(), "0", "exported, then quit");
    let el: sumie::scene::ElementsFile =
        serde_json::from_slice(&std::fs::read(dir.join("elements.json")).unwrap()).unwrap();
    let Some(Decision::SplitAtFrame { into, .. }) = decisions(&dir).last().cloned() else {
        panic!()
    };
    assert!(
        el.elements.iter().any(|x| x.id == into),
        "the new element is exported under the id the review gave it"
    );
    let s: SessionFile =
        serde_json::from_slice(&std::fs::read(dir.join("session.json")).unwrap()).unwrap();
    assert_eq!(s.exported, Some(s.decisions.len()));
}

/// A left-button press, drag or release at a cell, as a terminal reports it (SGR 1006).
fn mouse(t: &Tmux, kind: &str, col: u16, row: u16) {
    let (b, end) = match kind {
        "down" => (0, 'M'),
        "drag" => (32, 'M'),
        _ => (0, 'm'),
    };
    t.keys(&["-l", &format!("\x1b[<{b};{};{}{end}", col + 1, row + 1)]);
    std::thread::sleep(Duration::from_millis(60));
}

#[test]
fn a_curator_lassos_ink_with_the_mouse_and_gives_it_to_a_new_element() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    let next = next_id(&dir);
    let t = Tmux::start("lasso", &dir, 120, 40);
    t.wait_for(LEGEND_END);
    t.keys(&["v", "v"]);
    t.wait_for("big picture: scan");
    // The scan is drawn (not its size in words while it loads) before the mouse goes to it.
    let start = Instant::now();
    while t
        .screen()
        .lines()
        .nth(3)
        .is_none_or(|l| !l.starts_with("│▀"))
    {
        assert!(start.elapsed() < Duration::from_secs(30), "{}", t.screen());
        std::thread::sleep(Duration::from_millis(50));
    }
    // A rectangle dragged over the middle of the scan; dragged again if the review was still
    // reading the arrival cells the lasso takes ink from (a loaded machine).
    let lasso = || {
        mouse(&t, "down", 20, 10);
        for (c, r) in [
            (30, 10),
            (45, 10),
            (45, 18),
            (45, 26),
            (30, 26),
            (20, 26),
            (20, 18),
        ] {
            mouse(&t, "drag", c, r);
        }
        mouse(&t, "up", 20, 18);
    };
    lasso();
    let start = Instant::now();
    while !t.screen().contains("REGION") && start.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_secs(2));
        if !t.screen().contains("REGION") {
            lasso();
        }
    }
    let s = t.wait_for("REGION");
    assert!(s.contains("lasso of") && s.contains("ink px"), "{s}");
    t.keys(&["n"]);
    t.wait_for("gave the ink of a");
    let d = wait_decisions(&dir, 2);
    let Some(Decision::GiveInk { to, region, .. }) = d.last() else {
        panic!("{d:?}")
    };
    assert_eq!(*to, next, "a new element, after every proposed id");
    assert!(region.len() >= 4, "{region:?}");
    t.keys(&["q"]);
    t.wait_for("quits anyway");
    t.keys(&["q"]);
    assert_eq!(t.wait_exit(), "0");
}

#[test]
fn the_registration_magnifier_shows_the_corner_and_the_agreement_live() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    let t = Tmux::start("magnifier", &dir, 120, 40);
    t.wait_for(LEGEND_END);
    t.keys(&["n", "n"]);
    t.keys(&["e"]);
    t.wait_for("magnifier ×4");
    // Measured once the keyframe the keys went to is decoded.
    let s = t.wait_for("% →");
    assert!(s.contains("agreement"), "{s}");
    assert!(s.contains("esc cancels"), "{s}");
    t.keys(&["Right", "Right", "Right"]);
    t.wait_for("moved (+3.0, +0.0)");
    t.keys(&["+"]);
    t.wait_for("magnifier ×6");
    t.keys(&["Escape"]);
    t.wait_for("registration left as it was");
    assert_eq!(decisions(&dir), vec![Decision::AcceptAll], "nothing kept");
    t.keys(&["q"]);
    assert_eq!(t.wait_exit(), "0", "nothing to export: no question");
}

#[test]
fn a_second_review_of_one_session_is_read_only_and_names_who_holds_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = copy_session(tmp.path());
    let first = Tmux::start("held", &dir, 200, 48);
    first.wait_for("for help");
    let second = Tmux::start("readonly", &dir, 200, 48);
    let s = second.wait_for("READ-ONLY");
    assert!(
        s.contains("a sumie review (pid") && s.contains("nothing is saved here"),
        "{s}"
    );
    // Deciding in the read-only review is refused and reaches no file.
    second.keys(&["x"]);
    second.wait_for("read-only: a sumie review");
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(decisions(&dir).len(), 1, "only --auto's accept-all");
    second.keys(&["q"]);
    assert_eq!(second.wait_exit(), "0");
    // Both panes write one exit-status file: clear the second's before the first quits.
    std::fs::remove_file(&second.status).unwrap();
    // The first review still decides and saves.
    first.keys(&["x"]);
    let d = wait_decisions(&dir, 2);
    assert_eq!(d.last(), Some(&Decision::Reject { element: 0 }));
    // Not exported: the quit prompt asks, and q again quits anyway.
    first.keys(&["q"]);
    first.wait_for("quits anyway");
    first.keys(&["q"]);
    assert_eq!(first.wait_exit(), "0");
}
