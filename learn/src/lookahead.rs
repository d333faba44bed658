//! The lookahead target (`train.lookahead_share`): at a sampled decision of a training
//! episode, every valid action of the deciding agent is played out on a copy of the
//! env, the other agents deciding as they did, and every later decision of every blue
//! agent taken by always chase. The discounted, scaled return of each playout is
//! Q^chase(s, a), the value of the action followed by always chase: one step of policy
//! improvement over always chase, the signal `sim/examples/distill.rs` fitted its
//! rules to, given here to the network with its full view. The learner regresses the
//! agent's Q differences between these actions on the playouts' differences
//! (`learner`, step 5). With `train.lookahead_value = "outcome"` a playout is valued
//! by its outcome instead (win 1, draw 0, loss -1): the ranking of the depth-1
//! lookahead, whose win rate is the foresight ceiling of docs/results/learning.md.
//!
//! The game and the expert are deterministic given blue's decisions, so a playout
//! values an action exactly from the full state (with foresight); the network,
//! seeing only its observation, can learn only their expectation given what it sees.

use crate::config::LookaheadValue;
use swarm_sim::rollout::preferred;
use swarm_sim::yardstick::CHASE;
use swarm_sim::{Env, MacroAction, SimError, N_MACRO};

/// How the playouts are discounted and scaled: as the learner's targets are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lookahead {
    /// The share of decisions (with a choice) that get playouts.
    pub share: f32,
    /// Discount per step.
    pub gamma: f32,
    /// The learner trains on reward x this.
    pub reward_scale: f32,
    /// What a playout is valued by: its return (discounted, scaled) or its outcome.
    pub value: LookaheadValue,
}

/// Action index `a` of an agent's Q vector as the macro-action and target row the env
/// takes: 0..4 the plain macro-actions, 4 + r chase (enemy row r >= n) or support
/// (ally row r < n) of the robot of observation row r. None: out of range.
pub fn split_action(a: usize, n: usize) -> Option<(MacroAction, Option<usize>)> {
    if a < N_MACRO {
        return MacroAction::from_index(a).map(|m| (m, None));
    }
    let row = a - N_MACRO;
    (row < 2 * n).then(|| {
        let kind = if row >= n {
            MacroAction::Chase
        } else {
            MacroAction::Support
        };
        (kind, Some(row))
    })
}

/// The value of `env` played to its end from this step: this step with `decisions`
/// and `targets` (as [`Env::step_targeted`] takes them), then always chase for every
/// blue decision. The value is the discounted, scaled return, or with
/// [`LookaheadValue::Outcome`] the outcome (win 1, draw 0, loss -1). `env` is
/// consumed (pass a copy).
pub fn play_out_chase(
    mut env: Env,
    decisions: &[Option<MacroAction>],
    targets: &[Option<usize>],
    la: &Lookahead,
) -> Result<f32, SimError> {
    env.take_recording(); // a playout is not part of the recorded episode
    let mut out = env.step_targeted(decisions, targets)?;
    let (mut g, mut disc) = (0.0f32, 1.0f32);
    let mut next: Vec<Option<MacroAction>> = vec![None; decisions.len()];
    loop {
        g += disc * out.reward * la.reward_scale;
        if out.done {
            return Ok(match (la.value, out.outcome) {
                (LookaheadValue::Outcome, Some(o)) => (o.rank() - 1) as f32,
                _ => g,
            });
        }
        disc *= la.gamma;
        let obs = &out.observation;
        for (i, d) in next.iter_mut().enumerate() {
            *d = obs.must_decide[i].then(|| preferred(&CHASE, &obs.avail[i]));
        }
        out = env.step(&next)?;
    }
}

/// Q^chase of each action of agent `agent` at the current step of `env`: `avail` is
/// its mask over the A actions, `decisions` and `targets` the step's joint decision
/// (agent `agent`'s entry is replaced by each action in turn). NaN for actions not
/// available.
pub fn action_values(
    env: &Env,
    decisions: &[Option<MacroAction>],
    targets: &[Option<usize>],
    agent: usize,
    avail: &[bool],
    la: &Lookahead,
) -> Result<Vec<f32>, SimError> {
    let n = decisions.len();
    let mut ds = decisions.to_vec();
    let mut ts: Vec<Option<usize>> = if targets.is_empty() {
        vec![None; n]
    } else {
        targets.to_vec()
    };
    avail
        .iter()
        .enumerate()
        .map(|(a, &ok)| {
            let Some((action, target)) = split_action(a, n).filter(|_| ok) else {
                return Ok(f32::NAN);
            };
            ds[agent] = Some(action);
            ts[agent] = target;
            play_out_chase(env.clone(), &ds, &ts, la)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_sim::{scenario_from, EnvOptions};

    #[test]
    fn action_indices_split_into_macro_actions_and_rows() {
        assert_eq!(split_action(1, 4), Some((MacroAction::Escape, None)));
        assert_eq!(split_action(4, 4), Some((MacroAction::Support, Some(0))));
        assert_eq!(split_action(7, 4), Some((MacroAction::Support, Some(3))));
        assert_eq!(split_action(8, 4), Some((MacroAction::Chase, Some(4))));
        assert_eq!(split_action(11, 4), Some((MacroAction::Chase, Some(7))));
        assert_eq!(split_action(12, 4), None);
    }

    /// The test's lookahead: every decision played out, gamma 0.99, reward x 0.1.
    fn lookahead(value: LookaheadValue) -> Lookahead {
        Lookahead {
            share: 1.0,
            gamma: 0.99,
            reward_scale: 0.1,
            value,
        }
    }

    /// Always chase's decision for every agent that must decide at `obs`.
    fn chase_all(obs: &swarm_sim::Observation) -> Vec<Option<MacroAction>> {
        (0..obs.must_decide.len())
            .map(|i| obs.must_decide[i].then(|| preferred(&CHASE, &obs.avail[i])))
            .collect()
    }

    /// `env` played by hand from `first`, then always chase, summed step by step: the
    /// discounted return (as [`lookahead`] discounts and scales it) and the outcome.
    fn by_hand(env: &Env, first: &[Option<MacroAction>]) -> (f32, swarm_sim::Outcome) {
        let mut env = env.clone();
        let (mut g, mut disc, mut decisions) = (0.0f32, 1.0f32, first.to_vec());
        loop {
            let out = env.step(&decisions).unwrap();
            g += disc * out.reward * 0.1;
            disc *= 0.99;
            if out.done {
                return (g, out.outcome.unwrap());
            }
            decisions = chase_all(&out.observation);
        }
    }

    #[test]
    fn the_value_of_chasing_at_the_first_decision_is_always_chases_discounted_return() {
        // At the first step every agent decides. With every agent chasing (the
        // preference order), agent 0's value of its preferred action is the
        // discounted return of the whole always-chase episode, summed here step by
        // step on another env; every other valid action differs from it only by what
        // agent 0 does first, and invalid ones are NaN.
        let la = lookahead(LookaheadValue::Return);
        let sc = scenario_from("v4", "paper", None, &[]).unwrap();
        let mut e = Env::new(sc, EnvOptions::default()).unwrap();
        let obs = e.reset(31).unwrap();
        let first = chase_all(&obs);
        assert!(first.iter().all(Option::is_some));
        let values = action_values(&e, &first, &[], 0, &obs.avail[0], &la).unwrap();
        let (g, _) = by_hand(&e, &first);
        let chosen = first[0].unwrap().index();
        assert_eq!(values[chosen], g);
        for (a, v) in values.iter().enumerate() {
            assert_eq!(v.is_nan(), !obs.avail[0][a], "action {a}: {v}");
        }
        // The env itself is untouched.
        assert_eq!(e.steps(), 0);
        // Playing out is deterministic.
        assert_eq!(
            values.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            action_values(&e, &first, &[], 0, &obs.avail[0], &la)
                .unwrap()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        );
    }

    #[test]
    fn valued_by_outcome_each_action_gets_the_outcome_of_its_always_chase_playout() {
        // Every valid action of agent 0 at the first decision, played by hand (that
        // action, the others' first decisions, then always chase), ends in the outcome
        // its value gives: win 1, draw 0, loss -1. Several layouts, so that both a
        // decided and an undecided battle occur.
        let la = lookahead(LookaheadValue::Outcome);
        let sc = scenario_from("v4", "paper", None, &[]).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..6 {
            let mut e = Env::new(sc.clone(), EnvOptions::default()).unwrap();
            let obs = e.reset(seed).unwrap();
            let first = chase_all(&obs);
            let values = action_values(&e, &first, &[], 0, &obs.avail[0], &la).unwrap();
            for (a, &v) in values.iter().enumerate() {
                if !obs.avail[0][a] {
                    assert!(v.is_nan());
                    continue;
                }
                let mut decisions = first.clone();
                decisions[0] = MacroAction::from_index(a);
                let (_, outcome) = by_hand(&e, &decisions);
                let want = match outcome {
                    swarm_sim::Outcome::Win => 1.0,
                    swarm_sim::Outcome::Draw => 0.0,
                    swarm_sim::Outcome::Loss => -1.0,
                };
                assert_eq!(v, want, "seed {seed}, action {a}");
                seen.insert(outcome.name());
            }
        }
        assert!(seen.len() >= 2, "only {seen:?} in these layouts");
    }
}
