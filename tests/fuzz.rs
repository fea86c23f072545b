//! Fuzzing every parser of a file a user (or a colleague) hands sumie: session.json (strict,
//! and the session list's lenient reading), elements.json, registration.json and truth.json
//! (through `sumie score`), the keymap and layout TOML files and the watcher's ledger. A
//! seeded mutator (bit flips, splices, tokens, and edits of the parsed JSON tree) grows inputs
//! from real files; no input may panic, and every error must name the file. CI runs a short
//! pass; `scripts/fuzz` runs 10⁶ inputs per parser (`SUMIE_FUZZ_INPUTS`).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

use crate::reliability::{orchid_session, scratch};

/// Pieces of JSON and TOML that parsers trip on.
const TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    "\"",
    ":",
    ",",
    "null",
    "true",
    "false",
    "-",
    "-0",
    "0",
    "1e999",
    "-1e999",
    "18446744073709551616",
    "4294967296",
    "-9223372036854775809",
    "1e-400",
    "NaN",
    "\\u0000",
    "\\ud800",
    "\"format\"",
    "\"version\"",
    "\"image\"",
    "\"../../etc/hostname\"",
    "[[[[[[[[[[[[[[[[",
    "]]]]]]]]",
    "=",
    "[[",
    "]]",
    "'''",
    "\"\"\"",
    "\n",
    "#",
    "inf",
    "nan",
    "1979-05-27T07:32:00Z",
    "0x7fffffffffffffff",
    "\"quit\"",
    "\"accept\"",
    "C-S-A-x",
    "F99",
    "[normal]",
    "[[plants]]",
    "seed = ",
    "clones = 1000000",
    "é",
    "\u{feff}",
];

/// Values a JSON node is replaced with.
fn odd_value(rng: &mut ChaCha8Rng) -> Value {
    match rng.random_range(0..14) {
        0 => Value::Null,
        1 => Value::Bool(rng.random()),
        2 => (-1).into(),
        3 => u64::MAX.into(),
        4 => i64::MIN.into(),
        5 => 1e308.into(),
        6 => (-0.5).into(),
        7 => u64::from(u32::MAX).into(),
        8 => "".into(),
        9 => "../../../etc/hostname".into(),
        10 => "x".repeat(rng.random_range(1..5000)).into(),
        11 => Value::Array(vec![Value::Null; rng.random_range(0..50)]),
        12 => Value::Object(serde_json::Map::new()),
        _ => rng.random_range(0..100_000u64).into(),
    }
}

/// One edit somewhere in the tree: a node replaced, a key dropped or added, an array
/// shortened or repeated.
fn mutate_value(v: &mut Value, rng: &mut ChaCha8Rng) {
    let descend = rng.random_bool(0.7);
    match v {
        Value::Object(m) if !m.is_empty() && descend => {
            let k = m.keys().nth(rng.random_range(0..m.len())).cloned().unwrap();
            mutate_value(m.get_mut(&k).unwrap(), rng);
        }
        Value::Array(a) if !a.is_empty() && descend => {
            let i = rng.random_range(0..a.len());
            mutate_value(&mut a[i], rng);
        }
        Value::Object(m) => match rng.random_range(0..3) {
            0 if !m.is_empty() => {
                let k = m.keys().nth(rng.random_range(0..m.len())).cloned().unwrap();
                m.remove(&k);
            }
            1 => {
                let key = [
                    "format", "version", "image", "segments", "elements", "extra",
                ][rng.random_range(0..6)];
                m.insert(key.into(), odd_value(rng));
            }
            _ => *v = odd_value(rng),
        },
        Value::Array(a) => match rng.random_range(0..3) {
            0 if !a.is_empty() => {
                a.remove(rng.random_range(0..a.len()));
            }
            1 if !a.is_empty() => {
                let one = a[rng.random_range(0..a.len())].clone();
                let n = rng.random_range(1..200);
                a.extend(std::iter::repeat_n(one, n));
            }
            _ => *v = odd_value(rng),
        },
        _ => *v = odd_value(rng),
    }
}

/// Grows inputs from seed files.
struct Mutator {
    rng: ChaCha8Rng,
    seeds: Vec<Vec<u8>>,
    trees: Vec<Value>,
}

impl Mutator {
    fn new(seeds: Vec<Vec<u8>>, seed: u64) -> Self {
        let trees = seeds
            .iter()
            .filter_map(|s| serde_json::from_slice(s).ok())
            .collect();
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            seeds,
            trees,
        }
    }

    fn next(&mut self) -> Vec<u8> {
        let rng = &mut self.rng;
        let mut v = if !self.trees.is_empty() && rng.random_bool(0.3) {
            let mut t = self.trees[rng.random_range(0..self.trees.len())].clone();
            for _ in 0..rng.random_range(1..4) {
                mutate_value(&mut t, rng);
            }
            serde_json::to_vec(&t).unwrap()
        } else {
            self.seeds[rng.random_range(0..self.seeds.len())].clone()
        };
        for _ in 0..rng.random_range(0..5) {
            let len = v.len();
            let at = rng.random_range(0..=len);
            match rng.random_range(0..8) {
                0 if len > 0 => {
                    let i = rng.random_range(0..len);
                    v[i] ^= 1 << rng.random_range(0..8);
                }
                1 if len > 0 => {
                    let i = rng.random_range(0..len);
                    v[i] = *b"\0\xff\"\\{[0-\n\x80"
                        .get(rng.random_range(0..10))
                        .unwrap();
                }
                2 => {
                    let end = (at + rng.random_range(1..32)).min(len);
                    v.drain(at..end);
                }
                3 => {
                    let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                    v.splice(at..at, t.iter().copied());
                }
                4 if len > 0 => {
                    let from = rng.random_range(0..len);
                    let end = (from + rng.random_range(1..64)).min(len);
                    let piece: Vec<u8> = v[from..end].to_vec();
                    for _ in 0..rng.random_range(1..20) {
                        v.splice(at..at, piece.iter().copied());
                    }
                }
                5 => v.truncate(at),
                6 => {
                    let other = &self.seeds[rng.random_range(0..self.seeds.len())];
                    if !other.is_empty() {
                        let from = rng.random_range(0..other.len());
                        let end = (from + rng.random_range(1..256)).min(other.len());
                        v.splice(at..at, other[from..end].iter().copied());
                    }
                }
                _ => {
                    // A number's digits replaced by an extreme.
                    if let Some(i) = (at..len).find(|&i| v[i].is_ascii_digit()) {
                        let end = (i..len).find(|&j| !v[j].is_ascii_digit()).unwrap_or(len);
                        let t = ["99999999999999999999", "-1", "1e400", "0", "4294967295"]
                            [rng.random_range(0..5)];
                        v.splice(i..end, t.bytes());
                    }
                }
            }
        }
        v
    }
}

/// Parses one input; the error texts (none when it is taken).
pub type Parser = Box<dyn FnMut(&[u8]) -> Vec<String>>;

/// One parser under the fuzzer: `run` parses the input and returns its error's text, if any;
/// `names` is what that text must contain (the file).
pub struct Target {
    pub name: &'static str,
    pub seeds: Vec<Vec<u8>>,
    pub names: String,
    pub run: Parser,
    /// Holds the files the target reads.
    pub _dir: tempfile::TempDir,
}

/// What a fuzzing pass found.
#[derive(Debug, Default)]
pub struct Found {
    pub tried: u64,
    /// Inputs the parser refused (with an error naming the file).
    pub refused: u64,
    pub panics: Vec<String>,
    pub unnamed: Vec<String>,
}

/// Feeds `inputs` mutated inputs to `t`; failing inputs are saved under
/// `target/fuzz-failures/` to replay.
pub fn fuzz(t: &mut Target, inputs: u64, seed: u64) -> Found {
    let mut m = Mutator::new(t.seeds.clone(), seed);
    let mut found = Found::default();
    let keep = |name: &str, n: u64, input: &[u8]| {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-failures");
        let _ = std::fs::create_dir_all(&dir);
        let p = dir.join(format!("{name}-{seed}-{n}.bin"));
        let _ = std::fs::write(&p, input);
        p
    };
    for n in 0..inputs {
        let input = m.next();
        found.tried += 1;
        match catch_unwind(AssertUnwindSafe(|| (t.run)(&input))) {
            Err(p) => {
                let why = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                    .unwrap_or_default();
                let at = keep(t.name, n, &input);
                found.panics.push(format!("{why} ({})", at.display()));
            }
            Ok(errors) => {
                if !errors.is_empty() {
                    found.refused += 1;
                }
                for e in errors.into_iter().filter(|e| !e.contains(&t.names)) {
                    let at = keep(t.name, n, &input);
                    found.unnamed.push(format!("{e} ({})", at.display()));
                }
            }
        }
        if found.panics.len() + found.unnamed.len() >= 20 {
            break;
        }
    }
    found
}

/// A parser's answer as the harness takes it: the error's text, if any.
fn errors<T, E: std::fmt::Display>(r: Result<T, E>) -> Vec<String> {
    r.err().map(|e| e.to_string()).into_iter().collect()
}

fn text(input: &[u8]) -> String {
    String::from_utf8_lossy(input).into_owned()
}

/// A small but whole session.json: the orchid's, its lists cut short and decisions of every
/// kind added, so mutations reach every part quickly.
fn session_seed() -> Vec<u8> {
    let mut s = sumie::runtime::session::read(&orchid_session()).unwrap();
    s.proposal.candidates.truncate(4);
    s.proposal.elements.truncate(3);
    s.proposal.specks.truncate(2);
    let h = s.proposal.registration[0].frame_to_scan;
    s.decisions.extend([
        sumie::scene::Decision::Reject { element: 1 },
        sumie::scene::Decision::Merge {
            element: 0,
            with: 1,
        },
        sumie::scene::Decision::SetRegistration {
            segment: 0,
            frame_to_scan: h,
        },
        sumie::scene::Decision::SetAnchor {
            anchor: sumie::scene::Point { x: 10.0, y: 20.0 },
        },
        sumie::scene::Decision::Promote { frame: 3 },
    ]);
    serde_json::to_vec_pretty(&s).unwrap()
}

fn file(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}

fn manifest(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Every parser, each with its seeds and a folder of its own.
pub fn targets() -> Vec<Target> {
    let mut out = Vec::new();

    let dir = scratch();
    let d = dir.path().to_owned();
    out.push(Target {
        name: "session.json",
        seeds: vec![session_seed()],
        names: d.join("session.json").display().to_string(),
        run: Box::new(move |b| errors(sumie::runtime::session::from_bytes(&d, b))),
        _dir: dir,
    });

    let dir = scratch();
    let root = dir.path().to_owned();
    std::fs::create_dir_all(root.join("a.sumie")).unwrap();
    let json = root.join("a.sumie/session.json");
    out.push(Target {
        name: "session-list",
        seeds: vec![session_seed()],
        names: json.display().to_string(),
        run: Box::new(move |b| {
            std::fs::write(&json, b).unwrap();
            let rows = sumie::runtime::catalog::catalog(&root).unwrap();
            assert_eq!(rows.len(), 1, "the session is listed whatever it holds");
            rows.into_iter().filter_map(|r| r.error).collect()
        }),
        _dir: dir,
    });

    let mut elements: Value =
        serde_json::from_slice(&file(&orchid_session().join("elements.json"))).unwrap();
    elements["elements"].as_array_mut().unwrap().truncate(3);
    let dir = scratch();
    let p = dir.path().join("elements.json");
    out.push(Target {
        name: "elements.json",
        seeds: vec![serde_json::to_vec_pretty(&elements).unwrap()],
        names: p.display().to_string(),
        run: Box::new(move |b| errors(sumie::export::source::parse_config(&p, &text(b)))),
        _dir: dir,
    });

    // registration.json and truth.json are read by `sumie score`: a session with no elements
    // and a truth with none keep each run quick, so the parser is what is exercised.
    let truth_seed = file(&manifest("fixtures/orchid/truth.json"));
    let mut empty_truth: Value = serde_json::from_slice(&truth_seed).unwrap();
    empty_truth["elements"] = Value::Array(Vec::new());
    let mut empty_elements = elements.clone();
    empty_elements["elements"] = Value::Array(Vec::new());
    let scored = |name: &'static str, seed: Vec<u8>, fuzzed: &'static str| {
        let dir = scratch();
        let (session, truth) = (dir.path().join("s.sumie"), dir.path().join("truth"));
        std::fs::create_dir_all(&session).unwrap();
        std::fs::create_dir_all(&truth).unwrap();
        std::fs::write(
            session.join("elements.json"),
            serde_json::to_vec(&empty_elements).unwrap(),
        )
        .unwrap();
        std::fs::write(
            session.join("registration.json"),
            file(&orchid_session().join("registration.json")),
        )
        .unwrap();
        std::fs::write(
            truth.join("truth.json"),
            serde_json::to_vec(&empty_truth).unwrap(),
        )
        .unwrap();
        let target = if fuzzed == "registration.json" {
            session.join(fuzzed)
        } else {
            truth.join(fuzzed)
        };
        Target {
            name,
            seeds: vec![seed],
            names: dir.path().display().to_string(),
            run: Box::new(move |b| {
                std::fs::write(&target, b).unwrap();
                sumie::score::score(&session, &truth).problems
            }),
            _dir: dir,
        }
    };
    out.push(scored(
        "registration.json",
        file(&orchid_session().join("registration.json")),
        "registration.json",
    ));
    out.push(scored("truth.json", truth_seed, "truth.json"));

    let dir = scratch();
    out.push(Target {
        name: "keymap",
        seeds: vec![
            file(&manifest("keymaps/default.toml")),
            file(&manifest("keymaps/vim.toml")),
        ],
        names: "/home/you/.config/sumie/keymap.toml".into(),
        run: Box::new(|b| {
            let mut map = sumie::review::Keymap::default_map();
            errors(map.merge(&text(b), "/home/you/.config/sumie/keymap.toml"))
        }),
        _dir: dir,
    });

    let dir = scratch();
    let p = dir.path().join("garden.toml");
    out.push(Target {
        name: "layout",
        seeds: vec![sumie::export::compose::EXAMPLE.as_bytes().to_vec()],
        names: p.display().to_string(),
        run: Box::new(move |b| errors(sumie::export::compose::Layout::parse(&p, &text(b)))),
        _dir: dir,
    });

    let dir = scratch();
    let p = dir.path().join("watch-ledger.json");
    out.push(Target {
        name: "ledger",
        seeds: vec![ledger_seed().into_bytes()],
        names: p.display().to_string(),
        run: Box::new(move |b| errors(sumie::watch::ledger::Ledger::parse(&text(b), &p))),
        _dir: dir,
    });
    out
}

/// A ledger with a bit of everything: runs of each outcome, a job in progress, the queue, a
/// watcher and events.
fn ledger_seed() -> String {
    use sumie::watch::ledger::{
        FileIdentity, Identity, Ledger, Outcome, Run, Started, WatcherInfo,
    };
    let file = |f: &str, n: u64| FileIdentity {
        file: f.into(),
        size: n,
        mtime_ns: 1_700_000_000_000_000_000 + n,
        head_blake3: format!("{n:064x}"),
    };
    let id = |n| Identity {
        video: file("a.mp4", n),
        scan: file("a.jpg", n),
    };
    let mut l = Ledger::default();
    for (i, outcome) in [Outcome::Done, Outcome::Failed, Outcome::Abandoned]
        .into_iter()
        .enumerate()
    {
        l.runs.push(Run {
            capture: format!("c{i}"),
            run: 1,
            identity: id(i as u64),
            outcome,
            session: Some(format!("c{i}.sumie")),
            elements: Some(3),
            error: (outcome == Outcome::Failed).then(|| "the video has no frames".into()),
            started: 1_700_000_000,
            finished: 1_700_000_010,
            secs: 10.0,
        });
    }
    l.jobs.push(Started {
        capture: "d".into(),
        run: 2,
        identity: id(9),
        video: "/in/d.mp4".into(),
        scan: "/in/d.jpg".into(),
        session: "d.sumie".into(),
        started_ns: 1_700_000_000_000_000_000,
    });
    l.queue.push("e".into());
    l.running.push("d".into());
    l.watcher = Some(WatcherInfo {
        pid: 42,
        inbox: "/in".into(),
        started: 1_700_000_000,
        settle_secs: 5.0,
        jobs: 1,
        poll_secs: Some(2.0),
    });
    l.log(1_700_000_000, "watching /in".into());
    l.to_json()
}

/// How many inputs per parser: `SUMIE_FUZZ_INPUTS`, or a short pass.
fn inputs(short: u64) -> u64 {
    std::env::var("SUMIE_FUZZ_INPUTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(short)
}

fn run_all(n: u64, seed: u64) {
    let mut bad = Vec::new();
    // `SUMIE_FUZZ_ONLY=truth.json,ledger`: just those parsers.
    let only = std::env::var("SUMIE_FUZZ_ONLY").unwrap_or_default();
    let chosen = |name: &str| only.is_empty() || only.split(',').any(|o| o.trim() == name);
    for mut t in targets().into_iter().filter(|t| chosen(t.name)) {
        let started = std::time::Instant::now();
        let f = fuzz(&mut t, n, seed);
        eprintln!(
            "fuzz {:<18} {} inputs ({} refused, each naming the file) in {:.1} s: {} panics, {} errors not naming the file",
            t.name,
            f.tried,
            f.refused,
            started.elapsed().as_secs_f64(),
            f.panics.len(),
            f.unnamed.len()
        );
        for p in f.panics.iter().chain(&f.unnamed).take(5) {
            bad.push(format!("{}: {p}", t.name));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn no_input_makes_a_parser_panic_and_every_error_names_the_file() {
    run_all(inputs(3_000), 1);
}

/// `scripts/fuzz`: the long pass, 10⁶ inputs per parser unless `SUMIE_FUZZ_INPUTS` says.
#[test]
#[ignore = "long: run by scripts/fuzz"]
fn fuzz_long() {
    let seed = std::env::var("SUMIE_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(7);
    run_all(inputs(1_000_000), seed);
}
