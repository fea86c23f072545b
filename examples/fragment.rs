//! Scratch: why a stage-harness capture grows a fragment element.
use sumie::pipeline::Params;
use sumie::synth::grid::GridCapture;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (preset, seed) = (&args[1], args[2].parse::<u64>().unwrap());
    let cap = GridCapture::new(preset, seed).unwrap();
    let (fig, out) = sumie::stages::run(&cap, &Params::default()).unwrap();
    println!("prec {:.3} recall {:.3}", fig.precision, fig.recall);
    for (k, e) in out.elements.iter().enumerate() {
        let cells: Vec<usize> = e.mask.cells().collect();
        let mut owners = std::collections::BTreeMap::new();
        for &c in &cells {
            for (t, te) in cap.truth.elements.iter().enumerate() {
                if te.mask.data[c] != 0 {
                    *owners.entry(t).or_insert(0) += 1;
                }
            }
        }
        let mut firsts: Vec<u64> = cells.iter().filter_map(|&c| cap.truth.arrival[c].map(|r| r.first)).collect();
        firsts.sort_unstable();
        let med = firsts.get(firsts.len() / 2).copied().unwrap_or(0);
        let mut found: Vec<u64> = cells.iter().filter_map(|&c| out.arrival[c]).collect();
        found.sort_unstable();
        let fmed = found.get(found.len() / 2).copied().unwrap_or(0);
        println!("found {k}: frames {}..{} kf {} cells {} truth-owners {:?} truth-first median {} found median {}", e.first_frame, e.last_frame, e.keyframe, cells.len(), owners, med, fmed);
    }
    if let Ok(k) = std::env::var("FRAG") {
        let k: usize = k.parse().unwrap();
        let e = &out.elements[k];
        let mut shown = 0;
        for c in e.mask.cells() {
            if let Some(t) = cap.truth.arrival[c] {
                if shown < 8 && c % 11 == 0 {
                    println!("cell {c} ({}, {}) truth {}..{} found {:?}", c % cap.grid.width, c / cap.grid.width, t.first, t.last, out.arrival[c]);
                    shown += 1;
                }
            }
        }
    }
    for (t, te) in cap.truth.elements.iter().enumerate() {
        println!("truth {t}: painted {}..{} cells {}", te.painted.first, te.painted.last, te.mask.count());
    }
    if let Some(frames) = args.get(3) {
        let want: Vec<u64> = frames.split(',').map(|f| f.parse().unwrap()).collect();
        let (w, h) = (cap.grid.width as u32, cap.grid.height as u32);
        cap.render(&mut |i, grey| {
            if want.contains(&i) {
                image::GrayImage::from_raw(w, h, grey).unwrap().save(format!("/tmp/frag-{i}.png")).unwrap();
            }
        }).unwrap();
    }
}
