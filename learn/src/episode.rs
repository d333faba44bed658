//! One episode played by a learned policy: acting at decision points (every step for
//! primitive timing; every live agent through the actor every step for `per_step`
//! experience), stepping the env, and (when training) feeding the collector.

use crate::config::Experience;
use crate::ess::{Collector, Episode, PointInput};
use crate::policy::{epsilon_greedy, Policy};
use rand::Rng;
use serde::{Deserialize, Serialize};
use swarm_sim::config::Timing;
use swarm_sim::{Env, Layout, MacroAction, Outcome, SimError, N_MACRO};

/// What one episode produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    #[serde(rename = "return")]
    pub ret: f32,
    pub outcome: Outcome,
    pub steps: u32,
    /// Decisions taken by blue agents (macro-actions, or primitive commands).
    pub decisions: u64,
    /// Decision points (steps at which at least one agent decided).
    pub decision_points: u64,
    /// Red robots killed, blue robots lost.
    pub kills: usize,
    pub deaths: usize,
    /// Decisions per macro-action (search, escape, support, chase); zero under
    /// primitive timing.
    pub choices: [u64; 4],
}

impl EpisodeResult {
    fn new() -> Self {
        EpisodeResult {
            ret: 0.0,
            outcome: Outcome::Draw,
            steps: 0,
            decisions: 0,
            decision_points: 0,
            kills: 0,
            deaths: 0,
            choices: [0; 4],
        }
    }

    /// Counts a step's kills and deaths (blue robots are `0..n`).
    pub fn count_kills(&mut self, killed: &[usize], n: usize) {
        for &k in killed {
            if k < n {
                self.deaths += 1;
            } else {
                self.kills += 1;
            }
        }
    }
}

/// How an episode is played: exploration, and what the collector keeps (None: no
/// collection, as in evaluation).
#[derive(Clone, Copy, Debug)]
pub struct Acting {
    pub eps: f32,
    pub collect: Option<Experience>,
    /// Every live agent goes through the actor every step (its hidden state advances
    /// each step), as `per_step` experience trains it.
    pub every_step: bool,
}

/// Plays one episode with epsilon-greedy acting; returns the collected episodes (one,
/// or one per agent under `per_agent`) when collecting.
pub fn play(
    env: &mut Env,
    policy: &Policy,
    layout: Option<&Layout>,
    seed: u64,
    acting: Acting,
    rng: &mut impl Rng,
) -> Result<(EpisodeResult, Option<Vec<Episode>>), SimError> {
    let n = env.scenario().n;
    let primitive = env.scenario().cfg.macro_actions.timing == Timing::Primitive;
    let na = policy.dims().actions;
    let d = policy.hidden_size();
    let mut obs = match layout {
        Some(l) => env.reset_with_layout(l, seed)?,
        None => env.reset(seed)?,
    };
    let obs_len = obs.obs.len() / n;
    let mut h = vec![0.0f32; n * d];
    let mut h_in = vec![0.0f32; n * d];
    let mut collector = acting.collect.map(|e| Collector::new(n, obs_len, d, na, e));
    let mut result = EpisodeResult::new();
    let mut decisions: Vec<Option<MacroAction>> = vec![None; n];
    let mut commands: Vec<Option<usize>> = vec![None; n];
    let mut chosen: Vec<Option<u16>> = vec![None; n];
    let mut avail = vec![false; n * na];
    loop {
        let alive: Vec<bool> = (0..n).map(|i| env.world().robots[i].alive).collect();
        let acts: Vec<usize> = (0..n)
            .filter(|&i| obs.must_decide[i] || (acting.every_step && alive[i]))
            .collect();
        for i in 0..n {
            let row = &mut avail[i * na..(i + 1) * na];
            if primitive {
                row.fill(alive[i]);
            } else {
                row.copy_from_slice(&obs.avail[i][..N_MACRO.min(na)]);
            }
        }
        chosen.fill(None);
        if !acts.is_empty() {
            let mut hs = Vec::with_capacity(acts.len() * d);
            let mut os = Vec::with_capacity(acts.len() * obs_len);
            for &i in &acts {
                hs.extend_from_slice(&h[i * d..(i + 1) * d]);
                os.extend_from_slice(&obs.obs[i * obs_len..(i + 1) * obs_len]);
            }
            let (h_new, q) = policy.act(&hs, &os, &obs.state, &acts);
            for (k, &i) in acts.iter().enumerate() {
                h_in[i * d..(i + 1) * d].copy_from_slice(&h[i * d..(i + 1) * d]);
                h[i * d..(i + 1) * d].copy_from_slice(&h_new[k * d..(k + 1) * d]);
                if obs.must_decide[i] {
                    let a = epsilon_greedy(
                        &q[k * na..(k + 1) * na],
                        &avail[i * na..(i + 1) * na],
                        acting.eps,
                        rng,
                    );
                    chosen[i] = Some(a);
                }
            }
        }
        let deciders = chosen.iter().filter(|c| c.is_some()).count() as u64;
        if let Some(c) = collector.as_mut() {
            if deciders > 0 || c.every_step() {
                let advanced: Vec<bool> = (0..n).map(|i| acts.contains(&i)).collect();
                c.point(PointInput {
                    obs: &obs.obs,
                    avail: &avail,
                    state: &obs.state,
                    chosen: &chosen,
                    advanced: &advanced,
                    alive: &alive,
                    h_in: &h_in,
                });
            }
        }
        if deciders > 0 {
            result.decisions += deciders;
            result.decision_points += 1;
        }
        let out = if primitive {
            for (c, x) in commands.iter_mut().zip(&chosen) {
                *c = x.map(usize::from);
            }
            env.step_primitive(&commands)?
        } else {
            for (dec, x) in decisions.iter_mut().zip(&chosen) {
                *dec = x.and_then(|a| MacroAction::from_index(usize::from(a)));
                if let Some(a) = dec {
                    result.choices[a.index()] += 1;
                }
            }
            env.step(&decisions)?
        };
        result.ret += out.reward;
        result.count_kills(&out.info.killed, n);
        if let Some(c) = collector.as_mut() {
            let alive_after: Vec<bool> = (0..n).map(|i| env.world().robots[i].alive).collect();
            c.step(out.reward, &alive_after);
        }
        if out.done {
            result.steps = env.steps();
            result.outcome = out.outcome.unwrap_or(Outcome::Draw);
            return Ok((result, collector.map(Collector::finish)));
        }
        obs = out.observation;
    }
}
