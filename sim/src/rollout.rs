//! Whole episodes with a built-in blue controller (the expert, uniformly random
//! valid macro-actions, or a fixed preference among them): what `swarm sim`, the
//! calibration tests, the heuristic yardstick and benchmarks play.

use crate::env::{Control, Env, EnvOptions, Outcome};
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
            BlueKind::Prefer(order) => order
                .iter()
                .copied()
                .find(|a| avail[a.index()])
                .unwrap_or(MacroAction::Search),
            _ => random_valid(avail, rng),
        }
    }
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
    loop {
        for (i, d) in decisions.iter_mut().enumerate() {
            *d = obs.must_decide[i].then(|| blue.choose(&obs.avail[i], &mut rng));
        }
        let out = env.step(&decisions)?;
        ret += out.reward;
        if out.done {
            let summary = EpisodeSummary {
                episode,
                seed,
                outcome: out.outcome.unwrap_or(Outcome::Draw),
                steps: env.steps(),
                blue_alive: out.info.blue_alive,
                red_alive: out.info.red_alive,
                ret,
            };
            return Ok((summary, env.take_recording()));
        }
        obs = out.observation;
    }
}
