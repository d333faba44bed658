//! One episode played by the learned policy: acting at decision points, stepping
//! the env, and (when training) feeding the ESS collector.

use crate::ess::{Collector, Episode};
use crate::policy::{epsilon_greedy, Policy};
use rand::Rng;
use serde::{Deserialize, Serialize};
use swarm_sim::{Env, Layout, MacroAction, Outcome, SimError};

/// What one episode produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    #[serde(rename = "return")]
    pub ret: f32,
    pub outcome: Outcome,
    pub steps: u32,
    /// Macro-action decisions taken by blue agents.
    pub decisions: u64,
    /// Decision points (steps at which at least one agent decided).
    pub decision_points: u64,
    /// Red robots killed, blue robots lost.
    pub kills: usize,
    pub deaths: usize,
    /// Decisions per macro-action (search, escape, support, chase).
    pub choices: [u64; 4],
}

/// Plays one episode with epsilon-greedy acting; returns the ESS episode when `collect`.
pub fn play(
    env: &mut Env,
    policy: &Policy,
    layout: Option<&Layout>,
    seed: u64,
    eps: f32,
    rng: &mut impl Rng,
    collect: bool,
) -> Result<(EpisodeResult, Option<Episode>), SimError> {
    let n = env.scenario().n;
    let d = policy.hidden_size();
    let mut obs = match layout {
        Some(l) => env.reset_with_layout(l, seed)?,
        None => env.reset(seed)?,
    };
    let obs_len = obs.obs.len() / n;
    let mut h = vec![0.0f32; n * d];
    let mut h_in = vec![0.0f32; n * d];
    let mut collector = collect.then(|| Collector::new(n, obs_len, d));
    let mut result = EpisodeResult {
        ret: 0.0,
        outcome: Outcome::Draw,
        steps: 0,
        decisions: 0,
        decision_points: 0,
        kills: 0,
        deaths: 0,
        choices: [0; 4],
    };
    let mut decisions: Vec<Option<MacroAction>> = vec![None; n];
    loop {
        let deciders: Vec<usize> = (0..n).filter(|&i| obs.must_decide[i]).collect();
        decisions.iter_mut().for_each(|x| *x = None);
        if !deciders.is_empty() {
            let mut hs = Vec::with_capacity(deciders.len() * d);
            let mut os = Vec::with_capacity(deciders.len() * obs_len);
            for &i in &deciders {
                hs.extend_from_slice(&h[i * d..(i + 1) * d]);
                os.extend_from_slice(&obs.obs[i * obs_len..(i + 1) * obs_len]);
            }
            let (h_new, q) = policy.forward(&hs, &os);
            let mut chosen: Vec<Option<u8>> = vec![None; n];
            for (k, &i) in deciders.iter().enumerate() {
                let a = epsilon_greedy(&q[k * 4..(k + 1) * 4], &obs.avail[i], eps, rng);
                chosen[i] = Some(a);
                result.choices[a as usize] += 1;
                decisions[i] = MacroAction::from_index(a as usize);
                h_in[i * d..(i + 1) * d].copy_from_slice(&h[i * d..(i + 1) * d]);
                h[i * d..(i + 1) * d].copy_from_slice(&h_new[k * d..(k + 1) * d]);
            }
            if let Some(c) = collector.as_mut() {
                let alive: Vec<bool> = (0..n).map(|i| env.world().robots[i].alive).collect();
                c.decision_point(&obs, &chosen, &alive, &h_in);
            }
            result.decisions += deciders.len() as u64;
            result.decision_points += 1;
        }
        let out = env.step(&decisions)?;
        result.ret += out.reward;
        for &k in &out.info.killed {
            if k < n {
                result.deaths += 1;
            } else {
                result.kills += 1;
            }
        }
        if let Some(c) = collector.as_mut() {
            c.step(out.reward);
        }
        if out.done {
            result.steps = env.steps();
            result.outcome = out.outcome.unwrap_or(Outcome::Draw);
            return Ok((result, collector.map(Collector::finish)));
        }
        obs = out.observation;
    }
}
