//! What the `swarm-sim` examples share: the exit on bad input, "always chase" (from
//! `swarm_sim::yardstick`), the layouts they play, one episode under a policy
//! closure, and per-episode outcome files. Each example uses a part of it.
#![allow(dead_code)]

use std::sync::Arc;
use swarm_sim::rollout::play_out;
use swarm_sim::yardstick::protocol_seed;
use swarm_sim::{Env, EnvOptions, MacroAction, Observation, Outcome, Scenario, N_MACRO};

/// Prints the reason and exits with code 2, the code for bad input.
pub fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(2)
}

/// Always chase: chase > support > search > escape (the preference `3201`).
pub const CHASE: [MacroAction; N_MACRO] = swarm_sim::yardstick::CHASE;

/// The seed of layout `k`: with an EVAL_SEED exactly the layouts of `swarm eval
/// --seed EVAL_SEED` (batches of 10 episodes), otherwise 200000 + k, the `heuristic`
/// example's.
pub fn layout_seed(eval_seed: Option<u64>, k: u64) -> u64 {
    match eval_seed {
        Some(seed) => protocol_seed(seed, 10, k),
        None => 200_000 + k,
    }
}

/// An outcome and return, comparable with `>`: win > draw > loss, then the higher
/// return.
pub fn score(outcome: Outcome, ret: f32) -> (i32, f32) {
    (outcome.rank(), ret)
}

/// One episode on the layout of `seed`, blue agents against the red expert, no
/// recording; `policy` decides at every step, the first included. Returns the
/// outcome and blue's return.
pub fn play(
    sc: &Arc<Scenario>,
    seed: u64,
    mut policy: impl FnMut(&Env, &Observation) -> Vec<Option<MacroAction>>,
) -> (Outcome, f32) {
    let mut env =
        Env::new(sc.clone(), EnvOptions::default()).unwrap_or_else(|e| fail(&e.to_string()));
    let obs = env.reset(seed).unwrap_or_else(|e| fail(&e.to_string()));
    let first = policy(&env, &obs);
    play_out(&mut env, &first, policy).unwrap_or_else(|e| fail(&e.to_string()))
}

/// When the environment variable `var` names a file, writes the outcomes into it as
/// one line of digits (2 win, 1 draw, 0 loss), for comparisons on the same layouts.
pub fn write_outcomes(var: &str, outcomes: impl Iterator<Item = Outcome>) {
    if let Ok(path) = std::env::var(var) {
        let digits: String = outcomes
            .map(|o| char::from(b'0' + o.rank() as u8))
            .collect();
        std::fs::write(&path, digits + "\n").unwrap_or_else(|e| fail(&format!("{path}: {e}")));
    }
}
