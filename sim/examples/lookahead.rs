//! How far can macro-level play go against the red expert? A one-step lookahead
//! ("rollout") policy with perfect foresight, as a generous ceiling for learned
//! policies under the event-driven mechanism.
//!
//! Blue plays a base policy: each deciding agent takes the first available
//! macro-action of BASE (four digits as in the `heuristic` example; 3201 is "always
//! chase"). At every decision point the lookahead improves on it agent by agent: for
//! each valid macro-action of the deciding agent it clones the env and plays the
//! episode out to its end with the base policy, then keeps the action with the best
//! outcome (win > draw > loss, then the higher return). The game and the expert are
//! deterministic given blue's decisions, so one playout values an action exactly for
//! that continuation: the lookahead sees the future, which no learner can. It plays
//! EPISODES fresh layouts: seeds 200000+ as in the `heuristic` example, or with
//! EVAL_SEED exactly the layouts of `swarm eval --seed EVAL_SEED` (batches of 10).
//!
//! DEPTH (default 1) nests it: the playouts of depth d follow the lookahead of depth
//! d - 1 (depth 0 is the base policy itself), at about 30 times the cost per level.
//!
//! With `LOOKAHEAD_OUTCOMES=FILE` it also writes each episode's outcome (2 win,
//! 1 draw, 0 loss) as one line of digits, as the `distill` and `winnable` examples do.
//!
//! `cargo run --release -p swarm-sim --example lookahead -- v4 400 3201 1`

mod common;

use common::{fail, layout_seed, play, score, write_outcomes};
use rayon::prelude::*;
use std::sync::Arc;
use swarm_sim::rollout::{parse_preference, play_out, preferred};
use swarm_sim::{scenario_from, Env, MacroAction, Observation, Outcome, Scenario, N_MACRO};

fn base_decisions(order: &[MacroAction; N_MACRO], obs: &Observation) -> Vec<Option<MacroAction>> {
    (0..obs.must_decide.len())
        .map(|i| obs.must_decide[i].then(|| preferred(order, &obs.avail[i])))
        .collect()
}

/// Steps `env` with `first`, then plays to the end with the lookahead of `depth`
/// (depth 0: the base policy).
fn playout(
    mut env: Env,
    first: &[Option<MacroAction>],
    order: &[MacroAction; N_MACRO],
    depth: u32,
) -> (Outcome, f32) {
    play_out(&mut env, first, |env, obs| {
        choose(env, obs, order, depth, &mut (0, 0))
    })
    .expect("valid decisions")
}

/// The decisions of the lookahead of `depth` at the current step of `env`: the base
/// policy's, improved agent by agent, each valued by playouts of the lookahead of
/// `depth - 1`. Counts (changed, total) decisions in `counts`.
fn choose(
    env: &Env,
    obs: &Observation,
    order: &[MacroAction; N_MACRO],
    depth: u32,
    counts: &mut (u32, u32),
) -> Vec<Option<MacroAction>> {
    let mut decisions = base_decisions(order, obs);
    if depth == 0 {
        return decisions;
    }
    for i in 0..decisions.len() {
        let Some(default) = decisions[i] else {
            continue;
        };
        counts.1 += 1;
        let mut best = (default, score(Outcome::Loss, f32::NEG_INFINITY));
        for a in (0..N_MACRO).filter_map(MacroAction::from_index) {
            if !obs.avail[i][a.index()] {
                continue;
            }
            decisions[i] = Some(a);
            let (o, r) = playout(env.clone(), &decisions, order, depth - 1);
            let s = score(o, r);
            // Ties keep the base action, so the lookahead changes only what it improves.
            if s > best.1 || (s == best.1 && a == default) {
                best = (a, s);
            }
        }
        decisions[i] = Some(best.0);
        counts.0 += u32::from(best.0 != default);
    }
    decisions
}

/// One episode of the lookahead policy; returns its outcome, its return, and the
/// decisions it changed of those it took.
fn episode(
    sc: &Arc<Scenario>,
    order: &[MacroAction; N_MACRO],
    depth: u32,
    seed: u64,
) -> (Outcome, f32, u32, u32) {
    let mut counts = (0, 0);
    let (outcome, ret) = play(sc, seed, |env, obs| {
        choose(env, obs, order, depth, &mut counts)
    });
    (outcome, ret, counts.0, counts.1)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage =
        "usage: lookahead SCALE EPISODES BASE [DEPTH [EVAL_SEED]] (for example: lookahead v4 200 3201 1)";
    let (Some(scale), Some(episodes), Some(order)) = (args.get(1), args.get(2), args.get(3)) else {
        fail(usage);
    };
    let episodes: u64 = episodes.parse().unwrap_or_else(|_| fail(usage));
    let depth: u32 = args
        .get(4)
        .map_or(Ok(1), |d| d.parse())
        .unwrap_or_else(|_| fail(usage));
    let eval_seed: Option<u64> = args
        .get(5)
        .map(|s| s.parse().unwrap_or_else(|_| fail(usage)));
    let sc = scenario_from(scale, "paper", None, &[]).unwrap_or_else(|e| fail(&e.to_string()));
    let order = parse_preference(order).unwrap_or_else(|e| fail(&e));
    let results: Vec<(Outcome, f32, u32, u32)> = (0..episodes)
        .into_par_iter()
        .map(|k| episode(&sc, &order, depth, layout_seed(eval_seed, k)))
        .collect();
    write_outcomes("LOOKAHEAD_OUTCOMES", results.iter().map(|r| r.0));
    let count = |o: Outcome| results.iter().filter(|r| r.0 == o).count();
    let (w, d, l) = (
        count(Outcome::Win),
        count(Outcome::Draw),
        count(Outcome::Loss),
    );
    let mean_return = results.iter().map(|r| f64::from(r.1)).sum::<f64>() / episodes as f64;
    let changed: u32 = results.iter().map(|r| r.2).sum();
    let total: u32 = results.iter().map(|r| r.3).sum();
    let names: Vec<&str> = order.iter().map(|a| a.name()).collect();
    println!(
        "{scale} lookahead of depth {depth} over {}: {w} wins, {d} draws, {l} losses (win rate {:.1} %), mean return {mean_return:.1}; changed {changed} of {total} decisions",
        names.join(" > "),
        100.0 * w as f64 / episodes as f64
    );
}
