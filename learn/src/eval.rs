//! Evaluation (paper Table II protocol): the greedy policy on fresh random layouts
//! (or the training layout), `batches` batches of `episodes` episodes, reported as
//! mean and standard deviation over the batches.

use crate::episode::play;
use crate::error::LearnError;
use crate::learner::Nets;
use crate::policy::Policy;
use crate::trainer::RunSpec;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use swarm_sim::batch::episode_seed;
use swarm_sim::Outcome;

/// Where evaluation episodes start.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LayoutKind {
    /// A fresh random layout per episode (the paper's protocol).
    Fresh,
    /// The training instance's layout.
    Train,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub win_rate_mean: f64,
    pub win_rate_std: f64,
    pub return_mean: f64,
    pub return_std: f64,
    pub draw_rate: f64,
    pub loss_rate: f64,
    pub kills_mean: f64,
    pub deaths_mean: f64,
    pub episodes: u64,
    /// Share of the decisions that chose each macro-action (search, escape, support, chase).
    pub macro_action_shares: [f64; 4],
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Evaluates the policy of `nets`: greedy with `epsilon = 0` (the protocol), and
/// uniformly random valid macro-actions with `epsilon = 1` (the random baseline on
/// exactly the same layouts and seeds).
pub fn evaluate(
    spec: &RunSpec,
    nets: &Nets,
    episodes: u64,
    batches: u64,
    seed: u64,
    layout: LayoutKind,
    epsilon: f32,
) -> Result<EvalReport, LearnError> {
    let scenario = spec.scenario()?;
    let mut env = spec.env(&scenario)?;
    let policy = Policy::new(&nets.actor, scenario.rows());
    let train_layout = match layout {
        LayoutKind::Train => Some(swarm_sim::env::draw_layout(&scenario, spec.seed)?),
        LayoutKind::Fresh => None,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut win_rates, mut returns) = (Vec::new(), Vec::new());
    let (mut draws, mut losses, mut kills, mut deaths, mut total) = (0u64, 0u64, 0u64, 0u64, 0u64);
    let mut choices = [0u64; 4];
    for b in 0..batches {
        let mut wins = 0u64;
        for e in 0..episodes {
            let s = episode_seed(seed, b + 1, e);
            let (r, _) = play(
                &mut env,
                &policy,
                train_layout.as_ref(),
                s,
                epsilon,
                &mut rng,
                false,
            )?;
            match r.outcome {
                Outcome::Win => wins += 1,
                Outcome::Draw => draws += 1,
                Outcome::Loss => losses += 1,
            }
            returns.push(f64::from(r.ret));
            kills += r.kills as u64;
            for (c, n) in choices.iter_mut().zip(r.choices) {
                *c += n;
            }
            deaths += r.deaths as u64;
            total += 1;
        }
        win_rates.push(wins as f64 / episodes.max(1) as f64);
    }
    // Returns: mean and std of the per-batch mean return.
    let batch_returns: Vec<f64> = returns
        .chunks(episodes.max(1) as usize)
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect();
    let (wm, ws) = mean_std(&win_rates);
    let (rm, rs) = mean_std(&batch_returns);
    let t = total.max(1) as f64;
    Ok(EvalReport {
        win_rate_mean: wm,
        win_rate_std: ws,
        return_mean: rm,
        return_std: rs,
        draw_rate: draws as f64 / t,
        loss_rate: losses as f64 / t,
        kills_mean: kills as f64 / t,
        deaths_mean: deaths as f64 / t,
        episodes: total,
        macro_action_shares: {
            let all = choices.iter().sum::<u64>().max(1) as f64;
            choices.map(|c| c as f64 / all)
        },
    })
}
