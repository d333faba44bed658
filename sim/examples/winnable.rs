//! Which layouts can blue win at all? A bound of another kind than the lookahead's:
//! no policy, clairvoyant or not, wins a layout on which no sequence of blue's
//! macro-actions wins.
//!
//! The game and the expert are deterministic given blue's decisions, so each layout
//! either has a winning sequence of decisions or not. For each of EPISODES layouts
//! this plays up to TRIES episodes with different blue decisions and stops at the
//! first win. Try 0 is "always chase" (chase > support > search > escape); try t >= 1
//! takes, at each decision, a uniformly random valid macro-action with probability
//! p_t and otherwise always chase's, with p_t cycling through 0.05, 0.1, 0.2, 0.35,
//! 0.5 and 1 (random blue), each try with its own seeded random stream. It prints, for
//! K = 1, 10, 100, ... up to TRIES, the share of layouts that one of the first K tries
//! wins (and draws at least): the share of layouts known winnable, a lower bound on
//! the true share that grows with K. Where it levels off below a target win rate, no
//! macro-level policy reaches that target on these layouts.
//!
//! With `WINNABLE_OUTCOMES=FILE` it also writes each layout's best outcome over the
//! TRIES (2 won, 1 drawn at best, 0 lost in every try) as one line of digits, the
//! format of the `lookahead` and `distill` examples' outcome files, so that the
//! layouts each search wins can be compared and joined.
//!
//! Layouts: seeds 200000+ as in the `heuristic` example, or with EVAL_SEED exactly
//! the layouts of `swarm eval --seed EVAL_SEED` (batches of 10). Arguments of the
//! form `key=value` override the `paper` profile as `--set` does (for example
//! `world.episode_steps=600`), to ask what a change to the game would allow.
//!
//! `cargo run --release -p swarm-sim --example winnable -- v4 100 1000 1000`

mod common;

use common::{fail, layout_seed, play, write_outcomes, CHASE};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::Arc;
use swarm_sim::rollout::{preferred, random_valid};
use swarm_sim::{scenario_from, MacroAction, Observation, Outcome, Scenario};

/// The random share of each try after the first, in turn.
const MIX: [f64; 6] = [0.05, 0.1, 0.2, 0.35, 0.5, 1.0];

/// One episode of try `t` on the layout of `seed`.
fn attempt(sc: &Arc<Scenario>, seed: u64, t: u64) -> Outcome {
    let p = if t == 0 {
        0.0
    } else {
        MIX[(t - 1) as usize % MIX.len()]
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ t);
    let mut decide = |obs: &Observation| -> Vec<Option<MacroAction>> {
        (0..obs.must_decide.len())
            .map(|i| {
                obs.must_decide[i].then(|| {
                    if p > 0.0 && rng.random_bool(p) {
                        random_valid(&obs.avail[i], &mut rng)
                    } else {
                        preferred(&CHASE, &obs.avail[i])
                    }
                })
            })
            .collect()
    };
    play(sc, seed, |_, obs| decide(obs)).0
}

/// What the tries found on one layout.
#[derive(Clone, Copy, Default)]
struct Found {
    /// The first try that wins (None: none of them).
    win: Option<u64>,
    /// The first try that draws or wins.
    draw: Option<u64>,
}

impl Found {
    /// The best outcome of the tries.
    fn best(&self) -> Outcome {
        match (self.win, self.draw) {
            (Some(_), _) => Outcome::Win,
            (None, Some(_)) => Outcome::Draw,
            (None, None) => Outcome::Loss,
        }
    }
}

/// Plays tries on the layout of `seed` until one wins or `tries` have been played.
fn layout(sc: &Arc<Scenario>, seed: u64, tries: u64) -> Found {
    let mut found = Found::default();
    for t in 0..tries {
        match attempt(sc, seed, t) {
            Outcome::Win => {
                found.win = Some(t);
                found.draw = found.draw.or(Some(t));
                break;
            }
            Outcome::Draw => found.draw = found.draw.or(Some(t)),
            Outcome::Loss => {}
        }
    }
    found
}

fn main() {
    let (overrides, args): (Vec<String>, Vec<String>) =
        std::env::args().partition(|a| a.contains('='));
    let usage = "usage: winnable SCALE EPISODES TRIES [EVAL_SEED] [key=value ...] (for example: winnable v4 100 1000 1000)";
    let (Some(scale), Some(episodes), Some(tries)) = (args.get(1), args.get(2), args.get(3)) else {
        fail(usage);
    };
    let episodes: u64 = episodes.parse().unwrap_or_else(|_| fail(usage));
    let tries: u64 = tries.parse().unwrap_or_else(|_| fail(usage));
    if episodes == 0 || tries == 0 {
        fail(usage);
    }
    let eval_seed: Option<u64> = args
        .get(4)
        .map(|s| s.parse().unwrap_or_else(|_| fail(usage)));
    let sc =
        scenario_from(scale, "paper", None, &overrides).unwrap_or_else(|e| fail(&e.to_string()));
    let results: Vec<Found> = (0..episodes)
        .into_par_iter()
        .map(|k| layout(&sc, layout_seed(eval_seed, k), tries))
        .collect();
    write_outcomes("WINNABLE_OUTCOMES", results.iter().map(Found::best));
    let share = |pick: fn(&Found) -> Option<u64>, k: u64| {
        let n = results
            .iter()
            .filter(|r| pick(r).is_some_and(|t| t < k))
            .count();
        100.0 * n as f64 / episodes as f64
    };
    let mut k = 1;
    loop {
        let k_now = k.min(tries);
        println!(
            "{scale} {episodes} layouts, first {k_now} tries: won on {:.1} %, won or drawn on {:.1} %",
            share(|r| r.win, k_now),
            share(|r| r.draw, k_now)
        );
        if k_now == tries {
            break;
        }
        k *= 10;
    }
}
