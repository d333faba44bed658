//! How much the lookahead's playouts tell apart: reads a run's replay buffer
//! (`train.lookahead_share` > 0) and counts the played-out decisions, the share in
//! which every action's playout has the same value, and the mean spread (best minus
//! worst). With `train.lookahead_value = "outcome"` it also counts how often the
//! action taken was among the best.
//!
//! `cargo run --release -p swarm-learn --example lookahead_spread -- RUN_DIR`

use burn::prelude::*;
use swarm_learn::Trainer;

fn main() {
    let Some(dir) = std::env::args().nth(1) else {
        eprintln!("usage: lookahead_spread RUN_DIR (a run folder or its checkpoint/)");
        std::process::exit(2);
    };
    let mut path = std::path::PathBuf::from(&dir);
    if path.join("checkpoint").is_dir() {
        path = path.join("checkpoint");
    }
    let t = match Trainer::resume(&path, &Device::flex()) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{dir}: {e}");
            std::process::exit(2);
        }
    };
    let na = t.learner.dims.actions;
    let (mut played, mut equal, mut taken_best) = (0usize, 0usize, 0usize);
    let mut spread = 0.0f64;
    for p in t.buffer.episodes().flat_map(|e| &e.points) {
        if p.lookahead.is_empty() {
            continue;
        }
        for (i, g) in p.lookahead.chunks(na).enumerate() {
            let v: Vec<f32> = g.iter().copied().filter(|x| !x.is_nan()).collect();
            if v.len() < 2 {
                continue;
            }
            let max = v.iter().copied().fold(f32::MIN, f32::max);
            let min = v.iter().copied().fold(f32::MAX, f32::min);
            played += 1;
            equal += usize::from(max == min);
            spread += f64::from(max - min);
            taken_best += usize::from(g[usize::from(p.actions[i])] == max);
        }
    }
    let share = |k: usize| 100.0 * k as f64 / played.max(1) as f64;
    println!(
        "{dir}: {} episodes, {played} played-out decisions; every action equal in {:.1} %; \
         mean spread {:.3}; the action taken among the best in {:.1} %",
        t.buffer.episodes().count(),
        share(equal),
        spread / played.max(1) as f64,
        share(taken_best)
    );
}
