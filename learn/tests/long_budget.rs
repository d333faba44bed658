//! Budget `long` beats budget `paper` on a small setting: V8 against the red expert
//! with a narrow network (token width 32 instead of 64), the same seed, each budget's
//! file as it is. Both policies are then evaluated greedily on the same 200 fresh
//! layouts, held out from training and from the protocol's. Measured on 4 seeds
//! (docs/results/learning.md, "Budget `long`"), `long` won 15-29 more of them than
//! `paper` (seed 0: 89 against 60); the test asks for 8. The two trainings run on two
//! threads: 393 s on 2 cores.

use burn::prelude::*;
use swarm_learn::config::Budget;
use swarm_learn::eval::{evaluate, LayoutKind, Seeds};
use swarm_learn::{RunSpec, Trainer};
use swarm_sim::Outcome;

/// The small setting: only the network is narrowed, the same for both budgets.
const SMALL: [&str; 4] = [
    "network.d=32",
    "network.ff=64",
    "network.hypernet=32",
    "network.qmix_embed=16",
];

/// Trains `ours` at V8 under `budget`, then plays the held-out layouts: the outcome of
/// each, in layout order.
fn train_and_evaluate(budget: Budget) -> Vec<bool> {
    let sets: Vec<String> = SMALL.iter().map(|s| s.to_string()).collect();
    let spec = RunSpec::with_budget("ours", "v8", "paper", budget, 0, &sets).unwrap();
    let mut t = Trainer::new(spec, &Device::flex()).unwrap();
    while !t.is_finished() {
        t.train_episode().unwrap();
    }
    let held_out = Seeds {
        episodes: 10,
        batches: 20,
        seed: 9000,
    };
    let report = evaluate(&t.spec, &t.policy(), held_out, LayoutKind::Fresh, 0.0, None).unwrap();
    report
        .per_episode
        .iter()
        .map(|e| e.outcome == Outcome::Win)
        .collect()
}

#[test]
fn long_beats_paper_at_v8_on_held_out_layouts() {
    let (long, paper) = std::thread::scope(|s| {
        let long = s.spawn(|| train_and_evaluate(Budget::Long));
        let paper = s.spawn(|| train_and_evaluate(Budget::Paper));
        (long.join().unwrap(), paper.join().unwrap())
    });
    assert_eq!(long.len(), 200);
    assert_eq!(paper.len(), 200);
    let wins = |v: &[bool]| v.iter().filter(|w| **w).count();
    let (l, p) = (wins(&long), wins(&paper));
    // Paired by layout: the layouts only `long` wins against those only `paper` wins.
    let only_long = long.iter().zip(&paper).filter(|(a, b)| **a && !**b).count();
    let only_paper = long.iter().zip(&paper).filter(|(a, b)| !**a && **b).count();
    println!(
        "long {l}/200, paper {p}/200 wins; layouts only long wins {only_long}, only paper {only_paper}"
    );
    assert!(
        l >= p + 8,
        "long wins {l} of 200 held-out layouts, paper {p}: long must win 4 points more"
    );
}
