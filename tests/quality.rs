//! The pipeline's quality on every synthetic preset at three seeds, scored against exact truth:
//! the figures issue 3 asks of the default method, asserted; the paper's literal method's table
//! printed beside them for comparison.

use std::path::Path;

use sumie::pipeline::{Method, Params};
use sumie::runtime::session::{self, Sources};
use sumie::score::Score;
use sumie::synth::preset::PRESETS;

use crate::common::capture;

const SEEDS: [u64; 3] = [1, 2, 3];

fn run(dir: &Path, method: Method, out: &Path) -> Score {
    let (video, scan) = (dir.join("capture.mp4"), dir.join("scan.png"));
    let params = Params {
        method,
        ..Params::default()
    };
    match sumie::pipeline::run(&video, &scan, &params, &mut |_, _, _| {}) {
        Ok(p) => {
            let src = Sources {
                video: &video,
                scan: &scan,
                method,
                merge: true,
            };
            session::write(out, &src, &p, vec![sumie::scene::Decision::AcceptAll])
                .expect("the session is written");
        }
        // A failed run scores zero: the scorer reports the missing session.
        Err(e) => eprintln!("{}: {e}", dir.display()),
    }
    sumie::score::score(out, dir)
}

struct Row {
    name: String,
    s: Score,
}

fn table(method: Method) -> Vec<Row> {
    let jobs: Vec<(&str, u64)> = PRESETS
        .iter()
        .flat_map(|p| SEEDS.iter().map(move |s| (p.name, *s)))
        .collect();
    let out = tempfile::tempdir().unwrap();
    // Two workers: the machine has two cores and each capture is made once for all tests.
    let rows = std::sync::Mutex::new(Vec::new());
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|sc| {
        for _ in 0..2 {
            sc.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(&(p, seed)) = jobs.get(k) else { break };
                    let dir = capture(p, seed);
                    let s = run(&dir, method, &out.path().join(format!("{p}-{seed}.sumie")));
                    rows.lock().unwrap().push((
                        k,
                        Row {
                            name: format!("{p}-{seed}"),
                            s,
                        },
                    ));
                }
            });
        }
    });
    let mut rows = rows.into_inner().unwrap();
    rows.sort_by_key(|r| r.0);
    let rows: Vec<Row> = rows.into_iter().map(|r| r.1).collect();
    eprintln!(
        "{method:?} method:\n{:<16} {:>6} {:>6} {:>6} {:>6} {:>6} {:>7}",
        "capture", "recall", "prec", "mIoU", "order", "kf-win", "reg-px"
    );
    for r in &rows {
        let s = &r.s;
        eprintln!(
            "{:<16} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>6.3} {:>7}",
            r.name,
            s.recall,
            s.precision,
            s.mean_iou,
            s.order_accuracy,
            s.keyframe_in_window,
            s.registration_error_px
                .map_or("none".into(), |v| format!("{v:.3}"))
        );
    }
    rows
}

fn mean(rows: &[Row], f: impl Fn(&Score) -> f64) -> f64 {
    rows.iter().map(|r| f(&r.s)).sum::<f64>() / rows.len() as f64
}

#[test]
fn the_arrival_method_beats_the_issues_bar_on_every_preset() {
    let rows = table(Method::Arrival);
    let (recall, precision, iou) = (
        mean(&rows, |s| s.recall),
        mean(&rows, |s| s.precision),
        mean(&rows, |s| s.mean_iou),
    );
    let (order, window) = (
        mean(&rows, |s| s.order_accuracy),
        mean(&rows, |s| s.keyframe_in_window),
    );
    let worst_reg = rows
        .iter()
        .map(|r| r.s.registration_error_px.unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    let worst_recall = rows.iter().map(|r| r.s.recall).fold(1.0, f64::min);
    eprintln!(
        "mean recall {recall:.3}, precision {precision:.3}, IoU {iou:.3}, order {order:.3}, keyframe-in-window {window:.3}; \
         worst registration {worst_reg:.3} px, worst recall {worst_recall:.3}"
    );
    assert!(recall >= 0.9, "mean recall {recall:.3}");
    assert!(precision >= 0.9, "mean precision {precision:.3}");
    assert!(iou >= 0.8, "mean IoU {iou:.3}");
    assert!(order >= 0.95, "mean order accuracy {order:.3}");
    assert!(window >= 0.9, "mean keyframe-in-window {window:.3}");
    assert!(
        worst_reg <= 0.5,
        "worst registration error {worst_reg:.3} px"
    );
    assert!(worst_recall >= 0.75, "worst recall {worst_recall:.3}");
}

#[test]
fn the_papers_method_runs_on_every_preset_and_is_tabled() {
    let rows = table(Method::Paper);
    // The paper's method is the baseline to beat, not held to the bar; it must run, register
    // as well as the default (registration is shared), and never crash.
    for r in &rows {
        assert!(
            r.s.registration_error_px.is_some_and(|e| e <= 0.5),
            "{}: {:?}",
            r.name,
            r.s.registration_error_px
        );
    }
    eprintln!(
        "paper method means: recall {:.3}, precision {:.3}, IoU {:.3}",
        mean(&rows, |s| s.recall),
        mean(&rows, |s| s.precision),
        mean(&rows, |s| s.mean_iou)
    );
}
