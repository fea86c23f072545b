//! Scratch: found gaps between strokes of one element and between elements.
use sumie::pipeline::Params;
use sumie::synth::grid::GridCapture;

fn main() {
    let (mut within, mut between) = (Vec::new(), Vec::new());
    for preset in ["orchid", "bamboo", "flower", "bump", "skewed-scan", "rice-paper", "calligraphy"] {
        for seed in 1..=3 {
            let cap = GridCapture::new(preset, seed).unwrap();
            let _ = std::fs::remove_file("/tmp/dbg.txt");
            let (_, out) = sumie::stages::run(&cap, &Params::default()).unwrap();
            let dbg: Vec<(u64, u64, f64)> = std::fs::read_to_string("/tmp/dbg.txt").unwrap().lines().map(|l| { let v: Vec<&str> = l.split(' ').collect(); (v[0].parse().unwrap(), v[1].parse().unwrap(), v[2].parse().unwrap()) }).collect();
            let owner = |m: &sumie::pipeline::grid::GridMask| {
                let mut best = (0, usize::MAX);
                for (t, te) in cap.truth.elements.iter().enumerate() {
                    let n = m.cells().filter(|&c| te.mask.data[c] != 0).count();
                    if n > best.0 { best = (n, t); }
                }
                best.1
            };
            let fps = cap.truth.fps;
            for w in out.strokes.windows(2) {
                let stay = dbg.iter().find(|d| d.0 == w[0].last_frame && d.1 == w[1].first_frame).map_or(-1.0, |d| d.2);
                let gap = w[1].first_frame.saturating_sub(w[0].last_frame) as f64 / fps;
                let gap = (gap, stay);
                let (a, b) = (owner(&w[0].mask), owner(&w[1].mask));
                if a == b { within.push((gap, format!("{preset}-{seed}"))); } else { between.push((gap, format!("{preset}-{seed}"))); }
            }
        }
    }
    within.sort_by(|a, b| a.0.1.total_cmp(&b.0.1));
    between.sort_by(|a, b| b.0.1.total_cmp(&a.0.1));
    println!("within: n {} max {:?} top5 {:?}", within.len(), within.last(), &within[within.len().saturating_sub(5)..]);
    println!("between: n {} min {:?} low8 {:?}", between.len(), between.first(), &between[..8.min(between.len())]);
}
