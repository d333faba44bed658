//! A fixed macro-action preference against the red expert, as a yardstick for learned
//! policies: each deciding agent takes the first available action of ORDER (four
//! distinct digits: 0 search, 1 escape, 2 support, 3 chase), over 400 fresh layouts
//! (seeds 200000+). ORDER 3201 is the `chase` yardstick of `swarm_sim::yardstick`.
//!
//! `cargo run --release -p swarm-sim --example heuristic -- v4 3201` ("always chase").

mod common;

use common::{fail, layout_seed};
use swarm_sim::rollout::{parse_preference, play_episode, BlueKind};
use swarm_sim::scenario_from;
use swarm_sim::yardstick::Tally;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(scale), Some(order)) = (args.get(1), args.get(2)) else {
        fail("usage: heuristic SCALE ORDER (for example: heuristic v4 3201)");
    };
    let sc = scenario_from(scale, "paper", None, &[]).unwrap_or_else(|e| fail(&e.to_string()));
    let order = parse_preference(order).unwrap_or_else(|e| fail(&e));
    let tally: Tally = (0..400u64)
        .map(|e| {
            let (s, _) = play_episode(&sc, BlueKind::Prefer(order), e, layout_seed(None, e), false)
                .unwrap_or_else(|err| fail(&err.to_string()));
            s.outcome
        })
        .collect();
    let (w, d, l) = (tally.wins, tally.draws, tally.losses);
    let names: Vec<&str> = order.iter().map(|a| a.name()).collect();
    println!(
        "{scale} preference {}: {w} wins, {d} draws, {l} losses (win rate {:.1} %)",
        names.join(" > "),
        100.0 * tally.win_share()
    );
}
