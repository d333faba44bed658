//! The learning configuration and the component table of learning.md.
//!
//! A method is a row of four orthogonal components (decision timing, experience,
//! actor, mixer); a preset names a row. The generic learner reads only the
//! components, never a preset's name, so a new method is a new row.

use serde::{Deserialize, Serialize};
use swarm_sim::layers::{check_range, Layers, Validate};
use swarm_sim::ConfigError;

const DEFAULTS: &str = include_str!("../configs/default.toml");

/// When agents choose macro-actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// EDM: an agent decides when its own macro-action ends.
    Event,
    /// Every `n_sync` steps of the game config (the no-EDM ablation).
    Sync,
}

/// How experience is turned into transitions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Experience {
    /// ESS: one joint transition per decision point, rewards summed in between.
    Ess,
}

/// The per-agent network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actor {
    /// Tokens [h, E z_1, ..., E z_I], masked self-attention, new h at token 0.
    Transformer,
}

/// How agent Q-values are mixed into Q_tot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mixer {
    /// Tokens [h_1..h_N, w_b1, w_W2, w_b2, E_s s_1..E_s s_I]; monotone mixing.
    Transformer,
}

/// A row of the component table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Components {
    pub timing: Timing,
    pub experience: Experience,
    pub actor: Actor,
    pub mixer: Mixer,
}

/// The presets of learning.md that this build implements, as rows of the table.
pub const PRESETS: &[(&str, Components)] = &[
    (
        "ours",
        Components {
            timing: Timing::Event,
            experience: Experience::Ess,
            actor: Actor::Transformer,
            mixer: Mixer::Transformer,
        },
    ),
    (
        "no_edm",
        Components {
            timing: Timing::Sync,
            experience: Experience::Ess,
            actor: Actor::Transformer,
            mixer: Mixer::Transformer,
        },
    ),
];

/// Names of the implemented presets.
pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    pub d: usize,
    pub heads: usize,
    pub blocks: usize,
    pub ff: usize,
}

/// How target networks follow the online networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetUpdate {
    Soft,
    Hard,
}

fn default_opponent() -> Opponent {
    Opponent::Expert
}

/// Who plays red during training and evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Opponent {
    /// The expert system of the game (the paper's protocol).
    Expert,
    /// Red holds still and fires by the combat rules (a curriculum, and tests).
    Idle,
}

impl Opponent {
    pub fn control(self) -> swarm_sim::Control {
        match self {
            Opponent::Expert => swarm_sim::Control::Expert,
            Opponent::Idle => swarm_sim::Control::Idle,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub episodes: u64,
    pub gamma: f32,
    pub gamma_tau: bool,
    /// Lambda of TD(lambda) targets over each sampled sequence (0: one-step targets).
    /// Absent in checkpoints written before it existed: 0.
    #[serde(default)]
    pub td_lambda: f32,
    pub batch: usize,
    pub seq_len: usize,
    pub lr: f64,
    pub grad_clip: f32,
    pub target_update: TargetUpdate,
    pub target_tau: f32,
    pub target_hard_every: u64,
    pub eps_start: f32,
    pub eps_end: f32,
    pub eps_anneal: f32,
    pub updates_per_episode: usize,
    pub agent_loss_weight: f32,
    pub reward_scale: f32,
    pub buffer_episodes: usize,
    /// Absent in checkpoints written before it existed: the expert.
    #[serde(default = "default_opponent")]
    pub opponent: Opponent,
    pub fixed_layout: bool,
    pub checkpoint_every: u64,
}

/// Everything that defines a learning run besides the game.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnConfig {
    pub method: Components,
    pub network: NetworkConfig,
    pub train: TrainConfig,
}

impl LearnConfig {
    /// The defaults with a preset's components and `key=value` overrides applied.
    pub fn load(preset: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        let components = PRESETS
            .iter()
            .find(|(n, _)| *n == preset)
            .map(|(_, c)| *c)
            .ok_or_else(|| ConfigError::Invalid {
                key: "method".into(),
                message: format!(
                    "unknown method `{preset}`: use one of {}",
                    preset_names().join(", ")
                ),
            })?;
        let mut layers = Layers::from_str(DEFAULTS, "learn defaults")?;
        let row = toml::to_string(&components).expect("components serialise");
        layers.overlay_str(&format!("[method]\n{row}"), &format!("preset {preset}"))?;
        for a in overrides {
            layers.set(a)?;
        }
        layers.build()
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
}

impl Validate for LearnConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let n = &self.network;
        check_range("network.d", n.d, 4, 1024, false)?;
        check_range("network.heads", n.heads, 1, 64, false)?;
        if !n.d.is_multiple_of(n.heads) {
            return Err(ConfigError::Invalid {
                key: "network.heads".into(),
                message: format!("must divide network.d = {}", n.d),
            });
        }
        check_range("network.blocks", n.blocks, 1, 16, false)?;
        check_range("network.ff", n.ff, 1, 8192, false)?;
        let t = &self.train;
        check_range("train.episodes", t.episodes, 1, 10_000_000, false)?;
        check_range("train.gamma", t.gamma, 0.0, 1.0, false)?;
        check_range("train.td_lambda", t.td_lambda, 0.0, 1.0, false)?;
        check_range("train.batch", t.batch, 1, 4096, false)?;
        check_range("train.seq_len", t.seq_len, 1, 1000, false)?;
        check_range("train.lr", t.lr, 0.0, 1.0, true)?;
        check_range("train.grad_clip", t.grad_clip, 0.0, 1e6, true)?;
        check_range("train.target_tau", t.target_tau, 0.0, 1.0, true)?;
        check_range(
            "train.target_hard_every",
            t.target_hard_every,
            1,
            10_000_000,
            false,
        )?;
        check_range("train.eps_start", t.eps_start, 0.0, 1.0, false)?;
        check_range("train.eps_end", t.eps_end, 0.0, t.eps_start, false)?;
        check_range("train.eps_anneal", t.eps_anneal, 0.0, 1.0, false)?;
        check_range(
            "train.updates_per_episode",
            t.updates_per_episode,
            0,
            10_000,
            false,
        )?;
        check_range(
            "train.agent_loss_weight",
            t.agent_loss_weight,
            0.0,
            1000.0,
            false,
        )?;
        check_range("train.reward_scale", t.reward_scale, 0.0, 1000.0, true)?;
        check_range(
            "train.buffer_episodes",
            t.buffer_episodes,
            1,
            10_000_000,
            false,
        )?;
        check_range(
            "train.checkpoint_every",
            t.checkpoint_every,
            1,
            10_000_000,
            false,
        )?;
        Ok(())
    }
}
