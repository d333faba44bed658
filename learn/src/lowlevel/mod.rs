//! The learned low level (game.md, Low level): a pilot trained with MADDPG on the
//! planning reward (eqs. 12-13) in the game's navigation stage, that replaces the
//! reactive planner for both teams when a config says `lowlevel = "learned:DIR"`.
//!
//! - [`LowLevelConfig`]: the navigation task, the primitive observation and MADDPG's
//!   numbers (`configs/lowlevel.toml`).
//! - [`nets`]: the deterministic actor (shared by all robots) and the centralised critic.
//! - [`maddpg`]: replay, the update, and the training loop of `swarm train-lowlevel`.
//! - [`pilot`]: the trained actor as a [`swarm_sim::lowlevel::Pilot`], saved to and
//!   loaded from a folder; [`attach`] puts it into a scenario.

pub mod maddpg;
pub mod nets;
pub mod pilot;

use crate::error::LearnError;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use swarm_sim::layers::{check_range, Layers, Validate};
use swarm_sim::lowlevel::{LowLevel, ObsSpec};
use swarm_sim::nav::NavTask;
use swarm_sim::{ConfigError, Scenario};

pub use maddpg::{train, LowLevelReport, TrainProgress};
pub use pilot::LearnedPilot;

const DEFAULTS: &str = include_str!("../../configs/lowlevel.toml");

/// The shipped defaults document (with its comments), for `swarm config show`.
pub fn defaults_toml() -> &'static str {
    DEFAULTS
}

/// Everything `swarm train-lowlevel` needs besides the game.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowLevelConfig {
    pub task: NavTask,
    pub observation: ObsSpec,
    pub maddpg: MaddpgConfig,
    pub eval: NavEvalConfig,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaddpgConfig {
    pub hidden: usize,
    pub critic_hidden: usize,
    pub gamma: f32,
    /// Steps of the critic's return before it bootstraps (1: the one-step target).
    pub nstep: usize,
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub tau: f32,
    pub batch: usize,
    pub buffer: usize,
    pub warmup_steps: u64,
    /// Who acts during the warm-up: the reactive planner or uniform random commands.
    pub warmup: Warmup,
    pub update_every: u64,
    pub noise_start: f32,
    pub noise_end: f32,
    pub action_reg: f32,
    pub grad_clip: f32,
    pub macro_share: f32,
}

/// The behaviour policy of the warm-up steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Warmup {
    Planner,
    Random,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavEvalConfig {
    pub episodes: u64,
    pub seed: u64,
}

impl LowLevelConfig {
    /// The defaults with `key=value` overrides applied.
    pub fn load(overrides: &[String]) -> Result<Self, ConfigError> {
        let mut layers = Layers::from_str(DEFAULTS, "lowlevel defaults")?;
        for a in overrides {
            layers.set(a)?;
        }
        layers.build()
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
}

impl Validate for LowLevelConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let t = &self.task;
        check_range("task.steps", t.steps, 1, 100_000, false)?;
        check_range("task.goal_min", t.goal_min, 0.0, 1000.0, true)?;
        check_range("task.goal_max", t.goal_max, t.goal_min, 1000.0, false)?;
        check_range("task.arrive_radius", t.arrive_radius, 0.0, 100.0, true)?;
        check_range("task.goal_steps", t.goal_steps, 1, 100_000, false)?;
        let o = &self.observation;
        check_range("observation.rays", o.rays, 1, 256, false)?;
        check_range("observation.ray_range", o.ray_range, 0.0, 1000.0, true)?;
        check_range("observation.neighbours", o.neighbours, 0, 64, false)?;
        check_range(
            "observation.neighbour_range",
            o.neighbour_range,
            0.0,
            1000.0,
            true,
        )?;
        check_range("observation.goal_range", o.goal_range, 0.0, 1000.0, true)?;
        let m = &self.maddpg;
        check_range("maddpg.hidden", m.hidden, 1, 4096, false)?;
        check_range("maddpg.critic_hidden", m.critic_hidden, 1, 4096, false)?;
        check_range("maddpg.gamma", m.gamma, 0.0, 1.0, false)?;
        check_range("maddpg.nstep", m.nstep, 1, 1000, false)?;
        check_range("maddpg.actor_lr", m.actor_lr, 0.0, 1.0, true)?;
        check_range("maddpg.critic_lr", m.critic_lr, 0.0, 1.0, true)?;
        check_range("maddpg.tau", m.tau, 0.0, 1.0, true)?;
        check_range("maddpg.batch", m.batch, 1, 1 << 20, false)?;
        check_range("maddpg.buffer", m.buffer, 1, 10_000_000, false)?;
        check_range("maddpg.warmup_steps", m.warmup_steps, 0, 100_000_000, false)?;
        check_range("maddpg.update_every", m.update_every, 1, 1_000_000, false)?;
        check_range("maddpg.noise_start", m.noise_start, 0.0, 10.0, false)?;
        check_range("maddpg.noise_end", m.noise_end, 0.0, 10.0, false)?;
        check_range("maddpg.action_reg", m.action_reg, 0.0, 100.0, false)?;
        check_range("maddpg.grad_clip", m.grad_clip, 0.0, 1e6, true)?;
        check_range("maddpg.macro_share", m.macro_share, 0.0, 1.0, false)?;
        check_range("eval.episodes", self.eval.episodes, 0, 1_000_000, false)?;
        Ok(())
    }
}

/// The scenario with the low level its config names: unchanged for `planner`; for
/// `learned:DIR`, the pilot saved in DIR loaded and attached (an unreadable folder is
/// an input error that names it).
pub fn attach(scenario: Arc<Scenario>) -> Result<Arc<Scenario>, LearnError> {
    match scenario.low_level() {
        LowLevel::Planner => Ok(scenario),
        LowLevel::Learned(_) if scenario.pilot.is_some() => Ok(scenario),
        LowLevel::Learned(dir) => {
            let pilot = LearnedPilot::load(std::path::Path::new(&dir), &scenario.cfg.robot)?;
            Ok(scenario.with_pilot(Arc::new(pilot))?)
        }
    }
}
