//! Whole episodes with a built-in blue controller (the expert, uniformly random
//! valid macro-actions, or a fixed preference among them): what `swarm sim`, the
//! calibration tests, the heuristic yardstick and benchmarks play. `play_out` plays
//! an env to its end under any policy closure (the lookahead and distill examples).

use crate::env::{Control, Env, EnvOptions, Observation, Outcome};
use crate::macro_action::{MacroAction, N_MACRO};
use crate::record::Recording;
use crate::state::Scenario;
use crate::SimError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Who plays blue in a rollout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlueKind {
    Expert,
    Random,
    /// Each deciding agent takes the first available macro-action of this order.
    Prefer([MacroAction; N_MACRO]),
}

impl BlueKind {
    /// The macro-action this controller picks among the available ones, when it takes
    /// decisions through the env (random or a preference).
    fn choose(&self, avail: &[bool; N_MACRO], rng: &mut impl Rng) -> MacroAction {
        match self {
            BlueKind::Prefer(order) => preferred(order, avail),
            _ => random_valid(avail, rng),
        }
    }
}

/// The first available macro-action of `order` (search if none is).
pub fn preferred(order: &[MacroAction; N_MACRO], avail: &[bool; N_MACRO]) -> MacroAction {
    order
        .iter()
        .copied()
        .find(|a| avail[a.index()])
        .unwrap_or(MacroAction::Search)
}

/// A preference order written as the four distinct macro-action digits, most
/// preferred first (0 search, 1 escape, 2 support, 3 chase): "3201" is "always chase".
pub fn parse_preference(digits: &str) -> Result<[MacroAction; N_MACRO], String> {
    let bad = || {
        format!(
            "`{digits}`: a preference is the four macro-action digits 0-3 in order, for example 3201"
        )
    };
    let actions: Vec<MacroAction> = digits
        .chars()
        .map(|c| {
            c.to_digit(10)
                .and_then(|d| MacroAction::from_index(d as usize))
        })
        .collect::<Option<_>>()
        .ok_or_else(bad)?;
    let order: [MacroAction; N_MACRO] = actions.try_into().map_err(|_| bad())?;
    let mut seen = [false; N_MACRO];
    for a in order {
        if std::mem::replace(&mut seen[a.index()], true) {
            return Err(bad());
        }
    }
    Ok(order)
}

/// The result of one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    pub episode: u64,
    pub seed: u64,
    pub outcome: Outcome,
    pub steps: u32,
    pub blue_alive: usize,
    pub red_alive: usize,
    #[serde(rename = "return")]
    pub ret: f32,
    /// Robot-steps of live robots (both teams) with a contact, and live robot-steps:
    /// the low level's collision rate in battle.
    #[serde(default)]
    pub collisions: u64,
    #[serde(default)]
    pub robot_steps: u64,
}

/// Picks uniformly among the available macro-actions.
pub fn random_valid(avail: &[bool; N_MACRO], rng: &mut impl Rng) -> MacroAction {
    let count = avail.iter().filter(|a| **a).count();
    let k = rng.random_range(0..count.max(1));
    let idx = avail
        .iter()
        .enumerate()
        .filter(|(_, a)| **a)
        .nth(k)
        .map_or(0, |(i, _)| i);
    MacroAction::from_index(idx).expect("index below N_MACRO")
}

/// Plays one episode on a fresh layout drawn from `seed`.
pub fn play_episode(
    scenario: &Arc<Scenario>,
    blue: BlueKind,
    episode: u64,
    seed: u64,
    record: bool,
) -> Result<(EpisodeSummary, Option<Recording>), SimError> {
    let opts = EnvOptions {
        blue: match blue {
            BlueKind::Expert => Control::Expert,
            BlueKind::Random | BlueKind::Prefer(_) => Control::Agents,
        },
        red: Control::Expert,
        record,
    };
    let mut env = Env::new(scenario.clone(), opts)?;
    let mut obs = env.reset(seed)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_B1DE_0000_0001);
    let n = scenario.n;
    let mut decisions: Vec<Option<MacroAction>> =
        vec![None; if blue == BlueKind::Expert { 0 } else { n }];
    let mut ret = 0.0;
    let (mut collisions, mut robot_steps) = (0u64, 0u64);
    loop {
        for (i, d) in decisions.iter_mut().enumerate() {
            *d = obs.must_decide[i].then(|| blue.choose(&obs.avail[i], &mut rng));
        }
        let alive = env.world().robots.iter().filter(|r| r.alive).count() as u64;
        let out = env.step(&decisions)?;
        ret += out.reward;
        robot_steps += alive;
        collisions += out.info.collisions.iter().filter(|c| **c).count() as u64;
        if out.done {
            let summary = EpisodeSummary {
                episode,
                seed,
                outcome: out.outcome.unwrap_or(Outcome::Draw),
                steps: env.steps(),
                blue_alive: out.info.blue_alive,
                red_alive: out.info.red_alive,
                ret,
                collisions,
                robot_steps,
            };
            return Ok((summary, env.take_recording()));
        }
        obs = out.observation;
    }
}

/// Plays `env` to the end of its episode: `first` at the current step, then what
/// `policy` decides from the env and its new observation at every later step.
/// Returns the outcome and blue's return from the current step on. This is what a
/// lookahead's playouts and a scripted blue policy share.
pub fn play_out(
    env: &mut Env,
    first: &[Option<MacroAction>],
    mut policy: impl FnMut(&Env, &Observation) -> Vec<Option<MacroAction>>,
) -> Result<(Outcome, f32), SimError> {
    let mut ret = 0.0;
    let mut decisions = first.to_vec();
    loop {
        let out = env.step(&decisions)?;
        ret += out.reward;
        if out.done {
            return Ok((out.outcome.unwrap_or(Outcome::Draw), ret));
        }
        decisions = policy(env, &out.observation);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preferences_parse_from_four_distinct_digits() {
        use MacroAction::{Chase, Escape, Search, Support};
        assert_eq!(
            parse_preference("3201"),
            Ok([Chase, Support, Search, Escape])
        );
        for bad in ["", "320", "32011", "3301", "3204", "32a1"] {
            assert!(parse_preference(bad).is_err(), "{bad:?} was accepted");
        }
        let avail = [true, false, false, true];
        assert_eq!(preferred(&[Chase, Support, Search, Escape], &avail), Chase);
        assert_eq!(preferred(&[Escape, Support, Search, Chase], &avail), Search);
    }

    #[test]
    fn play_out_under_a_preference_replays_play_episode() {
        let sc = crate::scenario_from("v4", "paper", None, &[]).unwrap();
        let order = parse_preference("3201").unwrap();
        let policy = |obs: &Observation| -> Vec<Option<MacroAction>> {
            (0..obs.must_decide.len())
                .map(|i| obs.must_decide[i].then(|| preferred(&order, &obs.avail[i])))
                .collect()
        };
        for seed in [3, 4] {
            let (summary, _) = play_episode(&sc, BlueKind::Prefer(order), 0, seed, false).unwrap();
            let mut env = Env::new(sc.clone(), EnvOptions::default()).unwrap();
            let obs = env.reset(seed).unwrap();
            let (outcome, ret) = play_out(&mut env, &policy(&obs), |_, o| policy(o)).unwrap();
            assert_eq!(
                (outcome, ret),
                (summary.outcome, summary.ret),
                "seed {seed}"
            );
            assert!(env.is_done());
        }
    }
}
