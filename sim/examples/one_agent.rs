//! What one agent's macro-action preference is worth, given its teammates: agent 0
//! chases first or escapes first (then support, search) while the other blue agents
//! play uniformly random valid macro-actions (as under epsilon = 1 early in training)
//! or always chase. Prints win rate and mean return over EPISODES fresh layouts
//! (seeds 300000+), the same layouts and teammate draws for both preferences.
//!
//! It tests one explanation of runs that learn to escape, relative overgeneralisation
//! (an action that is best with good teammates looks worse among random ones).
//!
//! `cargo run --release -p swarm-sim --example one_agent -- v4 1000`

mod common;

use common::{fail, play, CHASE};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use swarm_sim::rollout::{preferred, random_valid};
use swarm_sim::{scenario_from, MacroAction, Observation, Outcome};

/// Win rate, mean and std of the return of agent 0 preferring `first`, teammates
/// random or chasing.
fn prefer(
    scale: &str,
    episodes: u64,
    first: MacroAction,
    teammates_random: bool,
) -> (f64, f64, f64) {
    use MacroAction::{Chase, Search, Support};
    let sc = scenario_from(scale, "paper", None, &[]).unwrap_or_else(|e| fail(&e.to_string()));
    let (mut wins, mut sum, mut sum_sq) = (0u64, 0.0f64, 0.0f64);
    for e in 0..episodes {
        let mut rng = ChaCha8Rng::seed_from_u64(e);
        let mut decide = |obs: &Observation| -> Vec<Option<MacroAction>> {
            (0..obs.must_decide.len())
                .map(|i| {
                    obs.must_decide[i].then(|| {
                        let avail = &obs.avail[i];
                        let order = match i {
                            0 => [first, Support, Search, Chase],
                            _ if teammates_random => return random_valid(avail, &mut rng),
                            _ => CHASE,
                        };
                        preferred(&order, avail)
                    })
                })
                .collect()
        };
        let (outcome, ret) = play(&sc, 300_000 + e, |_, obs| decide(obs));
        let ret = f64::from(ret);
        wins += u64::from(outcome == Outcome::Win);
        sum += ret;
        sum_sq += ret * ret;
    }
    let n = episodes.max(1) as f64;
    let mean = sum / n;
    (
        100.0 * wins as f64 / n,
        mean,
        (sum_sq / n - mean * mean).max(0.0).sqrt(),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: one_agent SCALE EPISODES (for example: one_agent v4 1000)";
    let (Some(scale), Some(episodes)) = (args.get(1), args.get(2)) else {
        fail(usage);
    };
    let episodes: u64 = episodes.parse().unwrap_or_else(|_| fail(usage));
    for teammates_random in [true, false] {
        for first in [MacroAction::Chase, MacroAction::Escape] {
            let (w, r, sd) = prefer(scale, episodes, first, teammates_random);
            println!(
                "{scale}, teammates {}: agent 0 {} first: win rate {w:.1} %, return {r:.1} (std {sd:.1})",
                if teammates_random {
                    "random"
                } else {
                    "chasing"
                },
                first.name()
            );
        }
    }
}
