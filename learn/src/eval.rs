//! Evaluation (paper Table II protocol): a blue player (a learned policy, or any other
//! player such as a yardstick) on fresh random layouts (or the training layout),
//! `batches` batches of `episodes` episodes, reported as mean and standard deviation
//! over the batches, with every episode's outcome kept for paired comparisons.
//!
//! Episode e of batch b plays `env.reset(episode_seed(seed, b + 1, e))`: the same seed
//! gives the same layouts to every player, so comparisons are paired. Recorded episodes
//! of a learned policy carry its explained decisions (Q-values, attention).

use crate::episode::{play, Acting, EpisodeResult};
use crate::error::LearnError;
use crate::policy::Policy;
use crate::trainer::RunSpec;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use swarm_sim::batch::episode_seed;
use swarm_sim::{Env, Layout, Outcome, Recording};

/// Where evaluation episodes start.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LayoutKind {
    /// A fresh random layout per episode (the paper's protocol).
    Fresh,
    /// The training instance's layout.
    Train,
}

/// Which episodes an evaluation plays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Seeds {
    /// Episodes per batch.
    pub episodes: u64,
    pub batches: u64,
    pub seed: u64,
}

impl Seeds {
    /// The env seed of the k-th episode in batch-major order.
    pub fn episode(&self, k: u64) -> u64 {
        let per = self.episodes.max(1);
        episode_seed(self.seed, k / per + 1, k % per)
    }

    pub fn total(&self) -> u64 {
        self.episodes * self.batches
    }
}

/// One evaluation episode, in layout order.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    pub seed: u64,
    pub outcome: Outcome,
    #[serde(rename = "return")]
    pub ret: f32,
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
    /// Share of the decisions that were targeted (chase or support of a chosen robot;
    /// `macro_actions.targeted`). Absent in reports written before it existed: 0.
    #[serde(default)]
    pub targeted_share: f64,
    /// Every episode, in layout order (batch-major).
    pub per_episode: Vec<EpisodeOutcome>,
}

/// Mean and sample standard deviation (n - 1; 0 for one value), as the report's tables.
fn mean_std(v: &[f64]) -> (f64, f64) {
    crate::report::mean_std(v).unwrap_or((0.0, 0.0))
}

/// A callback that receives the recording of evaluation episode k (layout order).
pub type OnRecording<'a> = &'a mut dyn FnMut(u64, Recording) -> Result<(), LearnError>;

/// Evaluates `policy` for `spec`: greedy with `epsilon = 0` (the protocol), and
/// uniformly random valid actions with `epsilon = 1` (the random baseline on exactly
/// the same layouts and seeds). With `record`, every episode is recorded, each decision
/// explained on its frame, and handed to it; the report is the same either way.
pub fn evaluate(
    spec: &RunSpec,
    policy: &Policy,
    seeds: Seeds,
    layout: LayoutKind,
    epsilon: f32,
    record: Option<OnRecording>,
) -> Result<EvalReport, LearnError> {
    let scenario = spec.scenario()?;
    let mut env = spec.env_recording(&scenario, record.is_some())?;
    let train_layout = match layout {
        LayoutKind::Train => Some(swarm_sim::env::draw_layout(&scenario, spec.seed)?),
        LayoutKind::Fresh => None,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seeds.seed);
    // Recorded episodes of a learned policy carry its explained decisions.
    let acting = Acting {
        explain: record.is_some(),
        ..spec.acting(epsilon, false)
    };
    evaluate_with(
        &mut env,
        seeds,
        train_layout.as_ref(),
        record,
        |env, layout, s| Ok(play(env, policy, layout, s, acting, &mut rng)?.0),
    )
}

/// The protocol for any blue player: `play_one(env, layout, seed)` plays one episode
/// in `env` from that layout (or the seed's fresh one) and seed.
pub fn evaluate_with(
    env: &mut Env,
    seeds: Seeds,
    layout: Option<&Layout>,
    mut record: Option<OnRecording>,
    mut play_one: impl FnMut(&mut Env, Option<&Layout>, u64) -> Result<EpisodeResult, LearnError>,
) -> Result<EvalReport, LearnError> {
    let (mut win_rates, mut batch_returns) = (Vec::new(), Vec::new());
    let (mut draws, mut losses, mut kills, mut deaths) = (0u64, 0u64, 0u64, 0u64);
    let mut choices = [0u64; 4];
    let mut targeted = 0u64;
    let mut per_episode = Vec::with_capacity(seeds.total() as usize);
    for b in 0..seeds.batches {
        let (mut wins, mut ret) = (0u64, 0.0f64);
        for e in 0..seeds.episodes {
            let k = b * seeds.episodes + e;
            let s = seeds.episode(k);
            let r = play_one(env, layout, s)?;
            if let (Some(cb), Some(rec)) = (record.as_mut(), env.take_recording()) {
                cb(k, rec)?;
            }
            match r.outcome {
                Outcome::Win => wins += 1,
                Outcome::Draw => draws += 1,
                Outcome::Loss => losses += 1,
            }
            ret += f64::from(r.ret);
            kills += r.kills as u64;
            deaths += r.deaths as u64;
            for (c, n) in choices.iter_mut().zip(r.choices) {
                *c += n;
            }
            targeted += r.targeted;
            per_episode.push(EpisodeOutcome {
                seed: s,
                outcome: r.outcome,
                ret: r.ret,
            });
        }
        let per = seeds.episodes.max(1) as f64;
        win_rates.push(wins as f64 / per);
        batch_returns.push(ret / per);
    }
    // Win rate and return: mean and std of the per-batch means.
    let (wm, ws) = mean_std(&win_rates);
    let (rm, rs) = mean_std(&batch_returns);
    let t = seeds.total().max(1) as f64;
    Ok(EvalReport {
        win_rate_mean: wm,
        win_rate_std: ws,
        return_mean: rm,
        return_std: rs,
        draw_rate: draws as f64 / t,
        loss_rate: losses as f64 / t,
        kills_mean: kills as f64 / t,
        deaths_mean: deaths as f64 / t,
        episodes: seeds.total(),
        macro_action_shares: {
            let all = choices.iter().sum::<u64>().max(1) as f64;
            choices.map(|c| c as f64 / all)
        },
        targeted_share: targeted as f64 / choices.iter().sum::<u64>().max(1) as f64,
        per_episode,
    })
}

/// Evaluates a yardstick (a built-in blue policy of `swarm_sim::yardstick`) on the
/// protocol's episodes of `seeds`, in `spec`'s game, exactly as [`evaluate`] plays a
/// learned policy: the same layouts and env seeds, the same report.
pub fn evaluate_yardstick(
    spec: &RunSpec,
    yardstick: swarm_sim::yardstick::Yardstick,
    seeds: Seeds,
    record: Option<OnRecording>,
) -> Result<EvalReport, LearnError> {
    let scenario = spec.scenario()?;
    let mut env = spec.env_recording(&scenario, record.is_some())?;
    evaluate_with(&mut env, seeds, None, record, |env, _, s| {
        let y = swarm_sim::yardstick::play_yardstick(env, yardstick, s)?;
        Ok(EpisodeResult {
            ret: y.ret,
            outcome: y.outcome,
            steps: y.steps,
            decisions: y.decisions.iter().sum(),
            decision_points: 0,
            kills: y.kills,
            deaths: y.deaths,
            choices: y.decisions,
            targeted: 0,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::tests::tiny_trainer;

    #[test]
    fn recorded_evaluations_of_a_learned_policy_carry_explained_decisions() {
        let t = tiny_trainer("ours", &[]);
        let policy = t.policy();
        let seeds = Seeds {
            episodes: 2,
            batches: 1,
            seed: 5,
        };
        let plain = evaluate(&t.spec, &policy, seeds, LayoutKind::Fresh, 0.0, None).unwrap();
        let mut recordings = Vec::new();
        let mut keep = |k: u64, rec: Recording| {
            recordings.push((k, rec));
            Ok(())
        };
        let recorded = evaluate(
            &t.spec,
            &policy,
            seeds,
            LayoutKind::Fresh,
            0.0,
            Some(&mut keep),
        )
        .unwrap();
        assert_eq!(plain, recorded, "recording changes no result");
        assert_eq!(recordings.len(), 2);
        for (k, rec) in &recordings {
            let decisions: Vec<_> = rec.frames.iter().flat_map(|f| &f.decisions).collect();
            assert!(!decisions.is_empty(), "episode {k}");
            for d in decisions {
                assert!(!d.explored, "greedy evaluation never explores");
                assert!(d.attention.as_ref().is_some_and(|a| a.memory.is_some()));
            }
            assert_eq!(rec.outcome, Some(recorded.per_episode[*k as usize].outcome));
        }
        // Yardsticks record as before: no decisions.
        let mut yard = Vec::new();
        let mut keep = |_: u64, rec: Recording| {
            yard.push(rec);
            Ok(())
        };
        let y = swarm_sim::yardstick::Yardstick::Chase;
        evaluate_yardstick(&t.spec, y, seeds, Some(&mut keep)).unwrap();
        assert!(yard
            .iter()
            .all(|r| r.frames.iter().all(|f| f.decisions.is_empty())));
    }
}
