//! The yardsticks every learned method is compared with: built-in blue policies
//! without learning (uniformly random valid macro-actions, always chase, and the
//! distilled early-escape rule) and the winnable bound (the layouts that any of many
//! varied blue trajectories wins, which no policy can pass). All of them play the
//! layouts of the evaluation protocol (`protocol_seed`, the seeds of `swarm eval`), so
//! that a comparison with a learned policy is paired layout by layout.

use crate::batch::episode_seed;
use crate::env::{Control, Env, Observation, Outcome};
use crate::macro_action::{MacroAction, N_MACRO};
use crate::rollout::{preferred, random_valid};
use crate::state::World;
use crate::SimError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Always chase: chase > support > search > escape (the preference `3201`).
pub const CHASE: [MacroAction; N_MACRO] = [
    MacroAction::Chase,
    MacroAction::Support,
    MacroAction::Search,
    MacroAction::Escape,
];

/// The seed of the `k`-th layout of the evaluation protocol, batch-major: what
/// `swarm eval --episodes E --batches B --seed S` plays as episode `k % E` of batch
/// `k / E` (`episode_seed(S, k / E + 1, k % E)`). `episodes_per_batch` (E) must be at
/// least 1.
pub fn protocol_seed(seed: u64, episodes_per_batch: u64, k: u64) -> u64 {
    episode_seed(seed, k / episodes_per_batch + 1, k % episodes_per_batch)
}

/// The seeds of all `episodes * batches` layouts of the protocol, in batch-major order.
pub fn protocol_seeds(seed: u64, episodes: u64, batches: u64) -> Vec<u64> {
    (0..episodes * batches)
        .map(|k| protocol_seed(seed, episodes, k))
        .collect()
}

/// Always chase's macro-action, except escape where `escape` says so and escape is
/// available: the form of every distilled rule. `escape` is only asked when escape
/// is available.
pub fn chase_or_escape(avail: &[bool; N_MACRO], escape: impl FnOnce() -> bool) -> MacroAction {
    if avail[MacroAction::Escape.index()] && escape() {
        MacroAction::Escape
    } else {
        preferred(&CHASE, avail)
    }
}

/// The cosine of robot `i`'s angle-off towards its nearest seen enemy (1: heading
/// straight at it), or None when it sees no enemy.
pub fn nearest_enemy_aim(world: &World, i: usize) -> Option<f32> {
    let me = &world.robots[i];
    let mut nearest: Option<(f32, f32)> = None;
    for j in world.seen_enemies(i) {
        let d = world.dist(i, j);
        if nearest.is_none_or(|(best, _)| d < best) {
            let to_c = (world.robots[j].p - me.p) / d.max(1e-6);
            nearest = Some((d, me.forward().dot(&to_c)));
        }
    }
    nearest.map(|(_, aim)| aim)
}

/// The rule distilled from the lookahead (the `distill` example's `early:100`, the
/// trees' main split at V8 and V12): always chase, except escape in the first
/// `steps` steps of the episode when the agent faces its nearest seen enemy.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EarlyRule {
    /// Escape only while the episode's step count is at most this.
    pub steps: u32,
    /// "Faces": the cosine of the angle-off towards the nearest seen enemy is above
    /// this.
    pub aim: f32,
}

impl Default for EarlyRule {
    fn default() -> Self {
        EarlyRule {
            steps: 100,
            aim: 0.7,
        }
    }
}

impl EarlyRule {
    /// Whether the rule escapes at episode step `step` with cosine `aim` towards the
    /// nearest seen enemy (0 when none is seen).
    pub fn escapes(&self, step: u32, aim: f32) -> bool {
        step <= self.steps && aim > self.aim
    }

    /// Whether the rule escapes, read from an agent's observation matrix alone (rows
    /// of `nf` features, as `perception::observe` writes them with
    /// `perception.obs_time`): the step from the elapsed share at feature
    /// `time_feature` of the self row (times `episode_steps`), the aim from the
    /// nearest seen enemy row's body-frame position. With noise-free positions this is
    /// [`EarlyRule::escapes`] on the world: everything the rule needs is observed.
    pub fn escapes_observed(
        &self,
        obs: &[f32],
        nf: usize,
        time_feature: usize,
        episode_steps: u32,
    ) -> bool {
        let Some(me) = obs.get(..nf) else {
            return false;
        };
        let step = (me.get(time_feature).copied().unwrap_or(0.0) * episode_steps as f32).round();
        let mut nearest: Option<(f32, f32)> = None;
        for row in obs.chunks_exact(nf).skip(1).filter(|r| r[7] == 1.0) {
            let d = (row[0] * row[0] + row[1] * row[1]).sqrt();
            if nearest.is_none_or(|(best, _)| d < best) {
                nearest = Some((d, row[0] / d.max(1e-6)));
            }
        }
        self.escapes(step as u32, nearest.map_or(0.0, |(_, aim)| aim))
    }

    /// The macro-action of agent `i` deciding at step `step` of `world` among `avail`.
    pub fn choose(
        &self,
        world: &World,
        step: u32,
        i: usize,
        avail: &[bool; N_MACRO],
    ) -> MacroAction {
        chase_or_escape(avail, || {
            self.escapes(step, nearest_enemy_aim(world, i).unwrap_or(0.0))
        })
    }
}

/// A built-in blue policy without learning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Yardstick {
    /// Uniformly random valid macro-actions.
    Random,
    /// Always chase (`CHASE`).
    Chase,
    /// The distilled early-escape rule.
    Rule(EarlyRule),
}

/// The names `Yardstick::parse` accepts.
pub const YARDSTICK_NAMES: [&str; 3] = ["random", "chase", "rule"];

impl Yardstick {
    pub fn name(&self) -> &'static str {
        match self {
            Yardstick::Random => "random",
            Yardstick::Chase => "chase",
            Yardstick::Rule(_) => "rule",
        }
    }

    /// `random`, `chase` or `rule` (the rule with its default parameters).
    pub fn parse(name: &str) -> Result<Yardstick, String> {
        match name {
            "random" => Ok(Yardstick::Random),
            "chase" => Ok(Yardstick::Chase),
            "rule" => Ok(Yardstick::Rule(EarlyRule::default())),
            _ => Err(format!(
                "unknown yardstick `{name}`: use one of {}",
                YARDSTICK_NAMES.join(", ")
            )),
        }
    }

    /// The macro-action of deciding agent `i` at the current step of `env`, whose
    /// observation is `obs`; `rng` is drawn from only by `Random`.
    pub fn choose(
        &self,
        env: &Env,
        obs: &Observation,
        i: usize,
        rng: &mut impl Rng,
    ) -> MacroAction {
        let avail = &obs.avail[i];
        match self {
            Yardstick::Random => random_valid(avail, rng),
            Yardstick::Chase => preferred(&CHASE, avail),
            Yardstick::Rule(rule) => rule.choose(env.world(), env.steps(), i, avail),
        }
    }

    /// The decisions at the current step: `Some` for exactly the agents that must
    /// decide.
    pub fn decide(
        &self,
        env: &Env,
        obs: &Observation,
        rng: &mut impl Rng,
    ) -> Vec<Option<MacroAction>> {
        (0..obs.must_decide.len())
            .map(|i| obs.must_decide[i].then(|| self.choose(env, obs, i, rng)))
            .collect()
    }
}

/// The random stream of a yardstick episode on `seed`: the one `rollout::play_episode`
/// gives random blue, so `random` plays the episodes of `swarm sim --blue random`.
fn episode_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_B1DE_0000_0001)
}

/// What one yardstick episode produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct YardstickEpisode {
    pub seed: u64,
    pub outcome: Outcome,
    #[serde(rename = "return")]
    pub ret: f32,
    pub steps: u32,
    /// Red robots killed and blue robots lost.
    pub kills: usize,
    pub deaths: usize,
    /// Decisions per macro-action (search, escape, support, chase).
    pub decisions: [u64; N_MACRO],
}

/// The error for an env whose blue team does not take decisions.
fn needs_agents(env: &Env) -> Result<(), SimError> {
    if env.options().blue == Control::Agents {
        Ok(())
    } else {
        Err(SimError::Scenario(
            "a yardstick plays blue: the env's blue team must be Control::Agents".into(),
        ))
    }
}

/// Plays one episode of `yardstick` as blue in `env` from `env.reset(seed)`, red as
/// `env` has it. A recording env keeps the episode's recording for
/// `env.take_recording()`.
pub fn play_yardstick(
    env: &mut Env,
    yardstick: Yardstick,
    seed: u64,
) -> Result<YardstickEpisode, SimError> {
    needs_agents(env)?;
    let n = env.scenario().n;
    let mut obs = env.reset(seed)?;
    let mut rng = episode_rng(seed);
    let mut episode = YardstickEpisode {
        seed,
        outcome: Outcome::Draw,
        ret: 0.0,
        steps: 0,
        kills: 0,
        deaths: 0,
        decisions: [0; N_MACRO],
    };
    let mut decisions: Vec<Option<MacroAction>> = vec![None; n];
    loop {
        for (i, d) in decisions.iter_mut().enumerate() {
            *d = obs.must_decide[i].then(|| yardstick.choose(env, &obs, i, &mut rng));
            if let Some(a) = d {
                episode.decisions[a.index()] += 1;
            }
        }
        let out = env.step(&decisions)?;
        episode.ret += out.reward;
        for &k in &out.info.killed {
            if k < n {
                episode.deaths += 1;
            } else {
                episode.kills += 1;
            }
        }
        if out.done {
            episode.steps = env.steps();
            episode.outcome = out.outcome.unwrap_or(Outcome::Draw);
            return Ok(episode);
        }
        obs = out.observation;
    }
}

/// The random share of the winnable bound's tries after the first, in turn.
pub const MIX: [f64; 6] = [0.05, 0.1, 0.2, 0.35, 0.5, 1.0];

/// The random share p_t of try `t` of the bound: 0 for try 0 (always chase), then
/// `MIX` in turn.
pub fn mix_share(t: u64) -> f64 {
    if t == 0 {
        0.0
    } else {
        MIX[(t - 1) as usize % MIX.len()]
    }
}

/// Try `t` of the bound on the layout of `seed`, in `env`: at each decision a
/// uniformly random valid macro-action with probability `mix_share(t)`, always
/// chase's otherwise, from a random stream of its own per layout and try. Returns the
/// outcome.
pub fn bound_try(env: &mut Env, seed: u64, t: u64) -> Result<Outcome, SimError> {
    needs_agents(env)?;
    let p = mix_share(t);
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ t);
    let mut obs = env.reset(seed)?;
    let mut decisions: Vec<Option<MacroAction>> = vec![None; env.scenario().n];
    loop {
        for (i, d) in decisions.iter_mut().enumerate() {
            *d = obs.must_decide[i].then(|| {
                if p > 0.0 && rng.random_bool(p) {
                    random_valid(&obs.avail[i], &mut rng)
                } else {
                    preferred(&CHASE, &obs.avail[i])
                }
            });
        }
        let out = env.step(&decisions)?;
        if out.done {
            return Ok(out.outcome.unwrap_or(Outcome::Draw));
        }
        obs = out.observation;
    }
}

/// What the bound's tries found on one layout.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LayoutBound {
    /// The first try that wins (None: none of them).
    pub win: Option<u64>,
    /// The first try that draws or wins.
    pub draw: Option<u64>,
}

impl LayoutBound {
    /// The best outcome of the tries.
    pub fn best(&self) -> Outcome {
        match (self.win, self.draw) {
            (Some(_), _) => Outcome::Win,
            (None, Some(_)) => Outcome::Draw,
            (None, None) => Outcome::Loss,
        }
    }
}

/// The winnable bound on the layout of `seed`: plays `bound_try` 0, 1, ... in `env`
/// until one wins or `tries` have been played. The game and the expert are
/// deterministic given blue's decisions, so a layout that no try wins is one no
/// policy is known to win.
pub fn bound(env: &mut Env, seed: u64, tries: u64) -> Result<LayoutBound, SimError> {
    let mut found = LayoutBound::default();
    for t in 0..tries {
        match bound_try(env, seed, t)? {
            Outcome::Win => {
                found.win = Some(t);
                found.draw = found.draw.or(Some(t));
                break;
            }
            Outcome::Draw => found.draw = found.draw.or(Some(t)),
            Outcome::Loss => {}
        }
    }
    Ok(found)
}

/// The bound on each layout of `seeds`, in parallel (on the current rayon pool),
/// each in a clone of `env`; results in the order of `seeds`. `on_layout` is called
/// once per finished layout (for progress).
pub fn bound_layouts(
    env: &Env,
    seeds: &[u64],
    tries: u64,
    on_layout: impl Fn(&LayoutBound) + Sync,
) -> Result<Vec<LayoutBound>, SimError> {
    needs_agents(env)?;
    seeds
        .par_iter()
        .map(|&seed| {
            let found = bound(&mut env.clone(), seed, tries)?;
            on_layout(&found);
            Ok(found)
        })
        .collect()
}

/// Wins, draws and losses of a set of episodes (or layouts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tally {
    pub wins: u64,
    pub draws: u64,
    pub losses: u64,
}

impl Tally {
    pub fn add(&mut self, outcome: Outcome) {
        match outcome {
            Outcome::Win => self.wins += 1,
            Outcome::Draw => self.draws += 1,
            Outcome::Loss => self.losses += 1,
        }
    }

    pub fn total(&self) -> u64 {
        self.wins + self.draws + self.losses
    }

    /// The share of wins (0 when empty).
    pub fn win_share(&self) -> f64 {
        self.wins as f64 / self.total().max(1) as f64
    }
}

impl FromIterator<Outcome> for Tally {
    fn from_iter<I: IntoIterator<Item = Outcome>>(outcomes: I) -> Self {
        let mut tally = Tally::default();
        outcomes.into_iter().for_each(|o| tally.add(o));
        tally
    }
}
