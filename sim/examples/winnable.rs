//! Which layouts can blue win at all? A bound of another kind than the lookahead's:
//! no policy, clairvoyant or not, wins a layout on which no sequence of blue's
//! macro-actions wins. The search is `swarm_sim::yardstick::bound` (also `swarm
//! bound`, on the layouts of `swarm eval`).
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

use common::{fail, layout_seed, write_outcomes};
use swarm_sim::yardstick::{bound_layouts, LayoutBound};
use swarm_sim::{scenario_from, Env, EnvOptions};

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
    let env = Env::new(sc, EnvOptions::default()).unwrap_or_else(|e| fail(&e.to_string()));
    let seeds: Vec<u64> = (0..episodes).map(|k| layout_seed(eval_seed, k)).collect();
    let results =
        bound_layouts(&env, &seeds, tries, |_| {}).unwrap_or_else(|e| fail(&e.to_string()));
    write_outcomes("WINNABLE_OUTCOMES", results.iter().map(LayoutBound::best));
    let share = |pick: fn(&LayoutBound) -> Option<u64>, k: u64| {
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
