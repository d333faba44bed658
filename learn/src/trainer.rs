//! The training loop, readable in one sitting:
//!
//! ```text
//! for each episode:
//!     epsilon <- linear schedule over the first `eps_anneal` of the episodes
//!     learning rate <- linear from lr to lr x lr_end_share over the episodes
//!     play one episode with the current actor (batched epsilon-greedy acting),
//!         collecting its ESS decision points (and, when asked, recording it with
//!         every decision explained)
//!     push the episode into the replay buffer
//!     `updates_per_episode` times: sample B sequences, one QMIX train step
//!     every `eval_every` episodes: the greedy policy on fixed validation layouts
//! ```
//!
//! A training instance keeps one layout for all its episodes (`fixed_layout`). Every
//! random choice comes from the run seed, so one seed fixes the run.

use crate::buffer::ReplayBuffer;
use crate::checkpoint;
use crate::config::{Budget, Experience, LearnConfig, TrainConfig, LEARN_SECTIONS};
use crate::episode::{play, Acting, EpisodeResult};
use crate::error::LearnError;
use crate::eval::{evaluate, EvalReport, LayoutKind, Seeds};
use crate::learner::{Learner, RuleView};
use crate::lookahead::Lookahead;
use crate::nets::Dims;
use crate::policy::Policy;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;
use swarm_sim::batch::episode_seed;
use swarm_sim::perception::STATE_FEATURES;
use swarm_sim::yardstick::EarlyRule;
use swarm_sim::{Control, Env, EnvOptions, GameConfig, Layout, Map, Recording, Scenario};

/// Everything that defines a run, resolved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    pub method: String,
    pub scenario: String,
    pub n: usize,
    pub seed: u64,
    /// The training schedule `learn` was resolved with (its values are in `learn`).
    /// Absent in specs written before it existed: `paper`.
    #[serde(default)]
    pub budget: Budget,
    pub game: GameConfig,
    pub map: Map,
    pub learn: LearnConfig,
}

impl RunSpec {
    /// Resolves a method preset on a scenario at the `paper` budget; `overrides` go to
    /// the game config or the learning config by their first key (`train.lr=...`,
    /// `combat.rho_a=...`).
    pub fn new(
        method: &str,
        scenario: &str,
        profile: &str,
        seed: u64,
        overrides: &[String],
    ) -> Result<Self, LearnError> {
        Self::with_budget(method, scenario, profile, Budget::Paper, seed, overrides)
    }

    /// [`RunSpec::new`] at a budget: its file's values for the preset's row (learning
    /// and game, [`Budget::for_row`]) are laid over the row, under the overrides.
    pub fn with_budget(
        method: &str,
        scenario: &str,
        profile: &str,
        budget: Budget,
        seed: u64,
        overrides: &[String],
    ) -> Result<Self, LearnError> {
        let (learn_set, user_game_set): (Vec<String>, Vec<String>) =
            overrides.iter().cloned().partition(|o| {
                LEARN_SECTIONS
                    .iter()
                    .any(|s| o.starts_with(&format!("{s}.")) || o.starts_with(&format!("{s}=")))
            });
        let learn = LearnConfig::load_with(method, budget, &learn_set)?;
        // The method's decision timing is the game's macro-action timing; then the
        // budget's game values for this row; then the overrides, which win.
        let timing = learn.method.timing.game_name();
        let mut game_set = vec![format!("macro_actions.timing={timing}")];
        game_set.extend(budget.for_row(&learn.method)?.1);
        game_set.extend(user_game_set);
        // Loading the learned low level here refuses a bad pilot folder when the run
        // is specified (CLI, API, batch), not when a worker starts it.
        let sc = crate::lowlevel::attach(swarm_sim::scenario_from(
            scenario, profile, None, &game_set,
        )?)?;
        let spec = RunSpec {
            method: method.to_string(),
            scenario: scenario.to_string(),
            n: sc.n,
            seed,
            budget,
            game: sc.cfg.clone(),
            map: sc.map.clone(),
            learn,
        };
        spec.rule_view()?; // refuses a rule loss that cannot read its rule
        spec.refuse_targeted_without_tokens()?;
        Ok(spec)
    }

    /// Targeted macro-actions read each target's Q from the Transformer actor's entity
    /// token, so a row without that actor or without a macro level cannot take them.
    fn refuse_targeted_without_tokens(&self) -> Result<(), LearnError> {
        if self.game.macro_actions.targeted && !self.learn.method.takes("macro_actions.targeted") {
            return Err(swarm_sim::ConfigError::Invalid {
                key: "macro_actions.targeted".into(),
                message: "targeted macro-actions need the Transformer actor and a macro \
                          level (method.actor = \"transformer\", timing event or sync)"
                    .into(),
            }
            .into());
        }
        Ok(())
    }

    /// How the learner reads the rule margin's demonstrator from an observation; None
    /// when `train.rule_weight` is 0. The rule escapes only early in the episode, so
    /// the observation must show the time (`perception.obs_time`).
    pub fn rule_view(&self) -> Result<Option<RuleView>, LearnError> {
        if self.learn.train.rule_weight == 0.0 {
            return Ok(None);
        }
        let Some(time_feature) = swarm_sim::perception::time_feature(&self.game.perception) else {
            return Err(swarm_sim::ConfigError::Invalid {
                key: "train.rule_weight".into(),
                message: "the rule escapes only early in the episode, so the agents must see \
                          the time: set perception.obs_time = true"
                    .into(),
            }
            .into());
        };
        Ok(Some(RuleView {
            rule: EarlyRule::default(),
            obs_features: time_feature + 1,
            time_feature,
            episode_steps: self.game.world.episode_steps,
            escape_share: self.learn.train.rule_escape_share,
        }))
    }

    /// The run's scenario, with the learned low level loaded when its game config says
    /// `lowlevel = "learned:DIR"`.
    pub fn scenario(&self) -> Result<Arc<Scenario>, LearnError> {
        crate::lowlevel::attach(Scenario::new(
            &self.scenario,
            self.game.clone(),
            Some(self.map.clone()),
            self.n,
        )?)
    }

    /// The env this run's agents play in: blue by the agents, red by the opponent.
    pub fn env(&self, scenario: &Arc<Scenario>) -> Result<Env, LearnError> {
        self.env_recording(scenario, false)
    }

    /// [`RunSpec::env`], keeping a recording of every episode when `record`.
    pub fn env_recording(&self, scenario: &Arc<Scenario>, record: bool) -> Result<Env, LearnError> {
        let opts = EnvOptions {
            blue: Control::Agents,
            red: self.learn.train.opponent.control(),
            record,
        };
        Ok(Env::new(scenario.clone(), opts)?)
    }

    /// The shapes of this run's networks.
    pub fn dims(&self, scenario: &Arc<Scenario>) -> Result<Dims, LearnError> {
        let env = Env::new(scenario.clone(), EnvOptions::default())?;
        let targeted = scenario.cfg.macro_actions.targeted;
        let method = &self.learn.method;
        self.refuse_targeted_without_tokens()?;
        let actions = match method.timing {
            crate::config::Timing::Primitive => scenario.cfg.macro_actions.primitive_count(),
            _ if targeted => swarm_sim::N_MACRO + scenario.rows(),
            _ => swarm_sim::N_MACRO,
        };
        Ok(Dims {
            n: scenario.n,
            obs_rows: scenario.rows(),
            obs_features: env.obs_features(),
            state_rows: 2 * scenario.n,
            state_features: STATE_FEATURES,
            actions,
            targeted,
        })
    }

    /// How this run acts while training with exploration `eps`.
    pub fn acting(&self, eps: f32, collect: bool) -> Acting {
        let experience = self.learn.method.experience;
        let t = &self.learn.train;
        Acting {
            eps,
            collect: collect.then_some(experience),
            every_step: experience == Experience::PerStep,
            explain: false,
            lookahead: (collect && t.lookahead_share > 0.0).then_some(Lookahead {
                share: t.lookahead_share,
                gamma: t.gamma,
                reward_scale: t.reward_scale,
                value: t.lookahead_value,
            }),
        }
    }
}

/// The base seed of the validation layouts of the periodic evaluation during
/// training: fixed for every run, and not a seed the protocol's evaluation uses
/// (`swarm eval --seed 1000`, the harness's default).
pub const VALIDATION_SEED: u64 = 0x7A11_DA7E;

/// One training episode's metrics (a row of `metrics.csv`, a `--json` line).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    pub episode: u64,
    #[serde(rename = "return")]
    pub ret: f32,
    pub outcome: String,
    pub epsilon: f32,
    /// Mean loss of this episode's updates (None before the first update).
    pub loss: Option<f32>,
    pub decisions: u64,
    pub seconds: f64,
    /// The periodic greedy evaluation on the validation layouts, when one ran after
    /// this episode (`train.eval_every`).
    pub eval: Option<EvalReport>,
}

/// The header of a run's `metrics.csv`, one row per training episode
/// ([`EpisodeMetrics::csv_row`]).
pub const METRICS_HEADER: &str = "episode,return,outcome,epsilon,loss,decisions,seconds";

/// The header of a run's `evals.csv`, one row per periodic evaluation
/// ([`EpisodeMetrics::eval_row`]); `episode` counts the episodes trained by then.
pub const EVALS_HEADER: &str = "episode,win_rate,return_mean,draw_rate,loss_rate";

impl EpisodeMetrics {
    /// This episode's row of `metrics.csv`, with its newline.
    pub fn csv_row(&self) -> String {
        let loss = self.loss.map_or(String::new(), |l| l.to_string());
        format!(
            "{},{},{},{},{},{},{:.3}\n",
            self.episode, self.ret, self.outcome, self.epsilon, loss, self.decisions, self.seconds
        )
    }

    /// The row of `evals.csv` of the evaluation after this episode, if one ran.
    pub fn eval_row(&self) -> Option<String> {
        let e = self.eval.as_ref()?;
        Some(format!(
            "{},{},{},{},{}\n",
            self.episode + 1,
            e.win_rate_mean,
            e.return_mean,
            e.draw_rate,
            e.loss_rate
        ))
    }
}

/// Counters and random state that a checkpoint must hold to resume exactly.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Progress {
    /// Episodes completed.
    pub episode: u64,
    pub env_steps: u64,
    pub epsilon: f32,
    pub layout: Option<Layout>,
    pub rng: ChaCha8Rng,
    /// Seconds of training so far (the first run and every resume), periodic evaluations not included.
    pub seconds: f64,
}

pub struct Trainer {
    pub spec: RunSpec,
    pub scenario: Arc<Scenario>,
    pub env: Env,
    pub learner: Learner,
    pub buffer: ReplayBuffer,
    pub progress: Progress,
}

/// The device the networks run on: the flex CPU backend, or wgpu when built with it.
pub fn device(name: &str) -> Result<burn::prelude::Device, LearnError> {
    match name {
        "cpu" | "flex" => Ok(burn::prelude::Device::flex()),
        #[cfg(feature = "wgpu")]
        "wgpu" | "gpu" => Ok(burn::prelude::Device::wgpu(Default::default())),
        other => Err(LearnError::Config(swarm_sim::ConfigError::Invalid {
            key: "device".into(),
            message: format!(
                "unknown device `{other}`: use cpu{}",
                if cfg!(feature = "wgpu") {
                    " or wgpu"
                } else {
                    " (build with --features wgpu for a GPU)"
                }
            ),
        })),
    }
}

impl Trainer {
    pub fn new(spec: RunSpec, device: &burn::prelude::Device) -> Result<Self, LearnError> {
        let scenario = spec.scenario()?;
        let timing = spec.learn.method.timing.game_name();
        if crate::config::component_name(&scenario.cfg.macro_actions.timing) != timing {
            return Err(LearnError::Config(swarm_sim::ConfigError::Invalid {
                key: "macro_actions.timing".into(),
                message: format!("the method's timing is `{timing}`; set method.timing instead"),
            }));
        }
        let env = spec.env(&scenario)?;
        let dims = spec.dims(&scenario)?;
        let mut learner = Learner::new(spec.learn.clone(), dims, device, spec.seed);
        learner.rule = spec.rule_view()?;
        let layout = if spec.learn.train.fixed_layout {
            Some(swarm_sim::env::draw_layout(&scenario, spec.seed)?)
        } else {
            None
        };
        let progress = Progress {
            episode: 0,
            env_steps: 0,
            epsilon: spec.learn.train.eps_start,
            layout,
            rng: ChaCha8Rng::seed_from_u64(spec.seed ^ 0x7EA4_0000_0000_0001),
            seconds: 0.0,
        };
        Ok(Trainer {
            buffer: ReplayBuffer::new(spec.learn.train.buffer_episodes),
            spec,
            scenario,
            env,
            learner,
            progress,
        })
    }

    /// Resumes from a checkpoint folder.
    pub fn resume(
        dir: &std::path::Path,
        device: &burn::prelude::Device,
    ) -> Result<Self, LearnError> {
        checkpoint::load(dir, device)
    }

    pub fn save(&self, dir: &std::path::Path) -> Result<(), LearnError> {
        checkpoint::save(self, dir)
    }

    pub fn is_finished(&self) -> bool {
        self.progress.episode >= self.spec.learn.train.episodes
    }

    /// Epsilon for an episode: linear from eps_start to eps_end over the first
    /// `eps_anneal` share of the episodes, constant within an episode.
    pub fn epsilon_for(&self, episode: u64) -> f32 {
        let t = &self.spec.learn.train;
        let span = (t.eps_anneal as f64 * t.episodes as f64).max(1.0);
        let frac = (episode as f64 / span).min(1.0) as f32;
        t.eps_start + (t.eps_end - t.eps_start) * frac
    }

    /// The learning rate of an episode's updates: linear from `lr` at the first
    /// episode to `lr x lr_end_share` at the last (constant at the default share 1).
    pub fn lr_for(&self, episode: u64) -> f64 {
        let t = &self.spec.learn.train;
        let frac = (episode as f64 / (t.episodes.saturating_sub(1)).max(1) as f64).min(1.0);
        t.lr * (1.0 + (t.lr_end_share - 1.0) * frac)
    }

    /// Plays one episode, stores it, and runs the episode's updates.
    pub fn train_episode(&mut self) -> Result<EpisodeMetrics, LearnError> {
        Ok(self.train_episode_recorded(false)?.0)
    }

    /// [`Trainer::train_episode`], and with `record` the episode's recording (its
    /// outcome set), every decision explained on the frame it was taken from. Recording
    /// changes nothing else: the same actions, random draws, updates and metrics.
    pub fn train_episode_recorded(
        &mut self,
        record: bool,
    ) -> Result<(EpisodeMetrics, Option<Recording>), LearnError> {
        let started = Instant::now();
        let e = self.progress.episode;
        let eps = self.epsilon_for(e);
        self.progress.epsilon = eps;
        self.learner.lr = self.lr_for(e);
        let policy = self.policy();
        let seed = episode_seed(self.spec.seed, 0, e);
        // The trainer's env records exactly the episodes asked for.
        self.env.set_recording(record);
        let acting = Acting {
            explain: record,
            ..self.spec.acting(eps, true)
        };
        let t = &self.spec.learn.train;
        let (env, buffer, learner) = (&mut self.env, &mut self.buffer, &mut self.learner);
        let (layout, rng) = (self.progress.layout.as_ref(), &mut self.progress.rng);
        let (played, mut losses) = if t.overlap_acting {
            // The episode is played on a second thread with its own generator while
            // the learner trains on the episodes before it; it joins the buffer after.
            // Each side's inputs are fixed before they start, so the run does not
            // depend on which thread finishes first.
            let mut acting_rng = ChaCha8Rng::seed_from_u64(episode_seed(self.spec.seed, 1, e));
            std::thread::scope(|scope| {
                let player =
                    scope.spawn(|| play(env, &policy, layout, seed, acting, &mut acting_rng));
                let losses = updates(learner, buffer, t, rng);
                let played = player
                    .join()
                    .unwrap_or_else(|p| std::panic::resume_unwind(p));
                (played, losses)
            })
        } else {
            (play(env, &policy, layout, seed, acting, rng), Vec::new())
        };
        let (result, episodes) = played?;
        let recording = if record { env.take_recording() } else { None };
        for ep in episodes.into_iter().flatten() {
            buffer.push(ep);
        }
        // Sequentially, the episode's updates follow it; overlapped, the last episode's
        // are caught up here, so both run `episodes x updates_per_episode` updates.
        if !t.overlap_acting || e + 1 >= t.episodes {
            losses.extend(updates(learner, buffer, t, rng));
        }
        self.progress.episode += 1;
        self.progress.env_steps += u64::from(result.steps);
        let seconds = started.elapsed().as_secs_f64();
        self.progress.seconds += seconds;
        // The periodic evaluation is not training: its time is not in `seconds`.
        let every = self.spec.learn.train.eval_every;
        let eval = if every > 0 && self.progress.episode.is_multiple_of(every) {
            Some(self.validate()?)
        } else {
            None
        };
        let mut m = metrics(e, &result, eps, &losses, seconds);
        m.eval = eval;
        Ok((m, recording))
    }

    /// The acting copy of the current actor.
    pub fn policy(&self) -> Policy {
        Policy::new(
            &self.learner.nets.actor,
            self.learner.dims,
            self.spec.learn.network.d,
        )
    }

    /// The greedy policy on the validation layouts (`train.eval_episodes` fresh layouts
    /// from [`VALIDATION_SEED`]).
    pub fn validate(&self) -> Result<EvalReport, LearnError> {
        let episodes = self.spec.learn.train.eval_episodes;
        evaluate(
            &self.spec,
            &self.policy(),
            Seeds {
                episodes,
                batches: 1,
                seed: VALIDATION_SEED,
            },
            LayoutKind::Fresh,
            0.0,
            None,
        )
    }
}

/// One episode's `updates_per_episode` train steps on batches sampled from `buffer`
/// (fewer while it is empty); their losses.
fn updates(
    learner: &mut Learner,
    buffer: &ReplayBuffer,
    t: &TrainConfig,
    rng: &mut ChaCha8Rng,
) -> Vec<f32> {
    let mut losses = Vec::new();
    for _ in 0..t.updates_per_episode {
        let Some(batch) = buffer.sample_from(t.batch, t.seq_len, t.start, t.burn_in, rng) else {
            break;
        };
        losses.push(learner.train_step(&batch).loss);
    }
    losses
}

fn metrics(
    episode: u64,
    r: &EpisodeResult,
    eps: f32,
    losses: &[f32],
    seconds: f64,
) -> EpisodeMetrics {
    EpisodeMetrics {
        episode,
        ret: r.ret,
        outcome: r.outcome.name().to_string(),
        epsilon: eps,
        loss: (!losses.is_empty()).then(|| losses.iter().sum::<f32>() / losses.len() as f32),
        decisions: r.decisions,
        seconds,
        eval: None,
    }
}

#[cfg(test)]
mod tests {
    use crate::policy::tests::tiny_trainer;

    /// A run's metrics, `seconds` left out (the only field that may differ).
    fn strip(m: &super::EpisodeMetrics) -> super::EpisodeMetrics {
        super::EpisodeMetrics {
            seconds: 0.0,
            ..m.clone()
        }
    }

    #[test]
    fn recording_every_episode_trains_exactly_as_without() {
        let sets = [
            "train.episodes=3",
            "train.updates_per_episode=1",
            "train.batch=2",
            "train.seq_len=3",
            "train.eval_every=0",
        ];
        let mut plain = tiny_trainer("ours", &sets);
        let mut watched = tiny_trainer("ours", &sets);
        while !plain.is_finished() {
            let (m0, none) = plain.train_episode_recorded(false).unwrap();
            let (m1, rec) = watched.train_episode_recorded(true).unwrap();
            assert!(none.is_none());
            assert_eq!(strip(&m0), strip(&m1));
            let rec = rec.expect("a recorded episode");
            assert_eq!(rec.outcome.map(|o| o.name().to_string()), Some(m1.outcome));
            let decisions: usize = rec.frames.iter().map(|f| f.decisions.len()).sum();
            assert_eq!(decisions as u64, m1.decisions);
            assert!(rec
                .frames
                .iter()
                .flat_map(|f| &f.decisions)
                .all(|d| d.attention.is_some()));
        }
        assert!(watched.is_finished());
        assert!(plain.env.recording().is_none() && watched.env.recording().is_none());
        assert!(watched.learner.updates > 0, "the run trained");
        assert_eq!(plain.learner.updates, watched.learner.updates);
        // train_episode is train_episode_recorded(false).
        let mut again = tiny_trainer("ours", &sets);
        let m = again.train_episode().unwrap();
        let mut fresh = tiny_trainer("ours", &sets);
        assert_eq!(
            strip(&m),
            strip(&fresh.train_episode_recorded(false).unwrap().0)
        );
    }

    #[test]
    fn the_learning_rate_falls_linearly_to_its_end_share_and_is_constant_by_default() {
        let base = [
            "train.episodes=5",
            "train.eval_every=0",
            "train.lr=0.001",
            "train.updates_per_episode=1",
            "train.batch=2",
            "train.seq_len=3",
        ];
        let constant = tiny_trainer("ours", &base);
        assert!((0..5).all(|e| constant.lr_for(e) == 0.001));
        let sets = [&base[..], &["train.lr_end_share=0.1"]].concat();
        let mut decayed = tiny_trainer("ours", &sets);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(decayed.lr_for(0), 0.001) && close(decayed.lr_for(4), 0.0001));
        assert!(close(decayed.lr_for(2), 0.00055));
        // The updates of each episode use that episode's rate, and they change the run.
        let mut plain = tiny_trainer("ours", &base);
        let mut seen = Vec::new();
        let mut losses = (Vec::new(), Vec::new());
        while !decayed.is_finished() {
            losses.0.push(decayed.train_episode().unwrap().loss);
            seen.push(decayed.learner.lr);
            losses.1.push(plain.train_episode().unwrap().loss);
        }
        assert!(seen
            .iter()
            .enumerate()
            .all(|(e, lr)| close(*lr, decayed.lr_for(e as u64))));
        // Episode 0 updates at the same rate in both runs, and episode 1's loss is taken
        // before its own update, so the losses part from episode 2 on.
        assert_eq!(losses.0[..2], losses.1[..2]);
        assert_ne!(losses.0, losses.1, "a decaying rate trains another run");
    }
}
