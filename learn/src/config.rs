//! The learning configuration and the component table of learning.md.
//!
//! A method is a row of four orthogonal components (decision timing, experience,
//! actor, mixer); a preset names a row. The generic learner reads only the
//! components, never a preset's name, so a new method is a new row. A budget names a
//! training schedule (a file of config values, learning.md's "Budgets").

use serde::{Deserialize, Serialize};
use swarm_sim::layers::{check_range, Layers, Validate};
use swarm_sim::ConfigError;

const DEFAULTS: &str = include_str!("../configs/default.toml");
const BUDGET_PAPER: &str = include_str!("../configs/budgets/paper.toml");
const BUDGET_LONG: &str = include_str!("../configs/budgets/long.toml");

/// The sections of the learning config; every other section of a budget file or an
/// override is the game config's.
pub const LEARN_SECTIONS: &[&str] = &["method", "network", "train"];

/// A named training schedule (learning.md, "Budgets"): a file of plain config values
/// (`train.` keys, and game keys such as `macro_actions.targeted`) laid over the
/// defaults and a preset's row, under the `--set` overrides.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Budget {
    /// learning.md's schedule (90 episodes), the faithful reproduction: the defaults.
    #[default]
    Paper,
    /// The recipe that lifts `ours` to the distilled rule (`configs/budgets/long.toml`):
    /// 600 episodes on fresh layouts, targeted macro-actions, the time, the rule margin.
    Long,
}

/// Every budget, `paper` first.
pub const BUDGETS: &[Budget] = &[Budget::Paper, Budget::Long];

impl Budget {
    /// The name configs, the CLI (`--budget`) and the API write.
    pub fn name(self) -> &'static str {
        match self {
            Budget::Paper => "paper",
            Budget::Long => "long",
        }
    }

    /// One line on what the budget is.
    pub fn about(self) -> &'static str {
        match self {
            Budget::Paper => "learning.md's schedule (90 episodes), the faithful reproduction",
            Budget::Long => {
                "600 episodes of 4 updates on fresh layouts, with targeted macro-actions, \
                 the time in the observation and the rule margin (weight 3)"
            }
        }
    }

    /// The budget's file (`configs/budgets/<name>.toml`), comments included.
    pub fn toml(self) -> &'static str {
        match self {
            Budget::Paper => BUDGET_PAPER,
            Budget::Long => BUDGET_LONG,
        }
    }

    /// The training section this budget resolves to under `ours` (a row that cannot
    /// take one of its keys keeps its own value there: [`Components::takes`]).
    pub fn train(self) -> Result<TrainConfig, ConfigError> {
        Ok(LearnConfig::load_with("ours", self, &[])?.train)
    }

    /// Every value this budget's file sets, as `("section.KEY", value)` in file order.
    fn entries(self) -> Result<Vec<(String, toml::Value)>, ConfigError> {
        let file: toml::Table = self.toml().parse().map_err(|e| ConfigError::Invalid {
            key: "budget".into(),
            message: format!("{}.toml: {e}", self.name()),
        })?;
        let mut out = Vec::new();
        for (section, table) in file {
            for (key, value) in table.as_table().into_iter().flatten() {
                out.push((format!("{section}.{key}"), value.clone()));
            }
        }
        Ok(out)
    }

    /// The values this budget's file sets, as `{"section.KEY": value}` (`paper`: none).
    pub fn sets(self) -> Result<serde_json::Map<String, serde_json::Value>, ConfigError> {
        let mut out = serde_json::Map::new();
        for (key, value) in self.entries()? {
            let v = serde_json::to_value(&value).map_err(|e| ConfigError::Invalid {
                key: "budget".into(),
                message: e.to_string(),
            })?;
            out.insert(key, v);
        }
        Ok(out)
    }

    /// What this budget sets for a row, split into the learning config's values (a
    /// TOML document of its sections) and the game config's (`section.KEY=value`
    /// assignments), less the keys the row cannot take ([`Components::takes`]).
    pub fn for_row(self, row: &Components) -> Result<(String, Vec<String>), ConfigError> {
        let mut learn = toml::Table::new();
        let mut game = Vec::new();
        for (key, value) in self.entries()? {
            if !row.takes(&key) {
                continue;
            }
            let (section, name) = key.split_once('.').expect("entries are section.KEY");
            if LEARN_SECTIONS.contains(&section) {
                learn
                    .entry(section)
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                    .as_table_mut()
                    .expect("a section")
                    .insert(name.to_string(), value);
            } else {
                game.push(format!("{key}={value}"));
            }
        }
        Ok((toml::to_string(&learn).expect("a table serialises"), game))
    }

    /// The budget of a name, or an error that lists the names.
    pub fn from_name(name: &str) -> Result<Self, ConfigError> {
        BUDGETS
            .iter()
            .copied()
            .find(|b| b.name() == name)
            .ok_or_else(|| ConfigError::Invalid {
                key: "budget".into(),
                message: format!(
                    "unknown budget `{name}`: use one of {}",
                    budget_names().join(", ")
                ),
            })
    }
}

impl std::str::FromStr for Budget {
    type Err = ConfigError;

    fn from_str(s: &str) -> Result<Self, ConfigError> {
        Budget::from_name(s)
    }
}

impl std::fmt::Display for Budget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Names of the budgets, `paper` first.
pub fn budget_names() -> Vec<&'static str> {
    BUDGETS.iter().map(|b| b.name()).collect()
}

/// When agents choose macro-actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// EDM: an agent decides when its own macro-action ends.
    Event,
    /// Every `n_sync` steps of the game config (the no-EDM ablation).
    Sync,
    /// Every step, a primitive command from the game's discrete set; no macro level
    /// (SMARL).
    Primitive,
}

impl Timing {
    /// The game's `macro_actions.timing` value for this timing.
    pub fn game_name(self) -> &'static str {
        match self {
            Timing::Event => "event",
            Timing::Sync => "sync",
            Timing::Primitive => "primitive",
        }
    }
}

/// How experience is turned into transitions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Experience {
    /// ESS: one joint transition per decision point, rewards summed in between.
    Ess,
    /// One joint transition every primitive step, with every agent's current
    /// macro-action, its current observation and the per-step reward; the actors'
    /// hidden states advance every step (the no-ESS ablation).
    PerStep,
    /// Independent per-agent transitions: from each agent's decision to its own next
    /// decision (or its death, or the end), its reward summed over its macro-action.
    PerAgent,
}

/// The per-agent network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actor {
    /// Tokens [h, E z_1, ..., E z_I], masked self-attention, new h at token 0.
    Transformer,
    /// Flattened observation, linear, ReLU, GRU cell, linear to Q (hidden network.d).
    MlpGru,
    /// No per-agent network: the `central` mixer's network acts for every agent.
    None,
}

/// How agent Q-values are mixed into Q_tot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mixer {
    /// Tokens [h_1..h_N, w_b1, w_W2, w_b2, E_s s_1..E_s s_I]; monotone mixing.
    Transformer,
    /// The standard QMIX hypernetworks on the flattened global state.
    Qmix,
    /// Independent learners: no Q_tot, each agent's own TD loss only.
    None,
    /// One network on the global state that outputs every agent's Q and acts for
    /// all of them; Q_tot is the sum of the live agents' Q (the joint action space
    /// is too large for one Q per joint action).
    Central,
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

/// The presets of learning.md, as rows of the component table: the method and its
/// baselines (paper Fig. 2), then the ablations (Fig. 3).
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
        "smarl",
        Components {
            timing: Timing::Primitive,
            experience: Experience::PerStep,
            actor: Actor::MlpGru,
            mixer: Mixer::Qmix,
        },
    ),
    (
        "fc_hmarl",
        Components {
            timing: Timing::Event,
            experience: Experience::Ess,
            actor: Actor::None,
            mixer: Mixer::Central,
        },
    ),
    (
        "fd_hmarl",
        Components {
            timing: Timing::Event,
            experience: Experience::PerAgent,
            actor: Actor::MlpGru,
            mixer: Mixer::None,
        },
    ),
    (
        "ctde_hmarl",
        Components {
            timing: Timing::Event,
            experience: Experience::Ess,
            actor: Actor::MlpGru,
            mixer: Mixer::Qmix,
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
    (
        "no_ess",
        Components {
            timing: Timing::Event,
            experience: Experience::PerStep,
            actor: Actor::Transformer,
            mixer: Mixer::Transformer,
        },
    ),
    (
        "no_ta",
        Components {
            timing: Timing::Event,
            experience: Experience::Ess,
            actor: Actor::MlpGru,
            mixer: Mixer::Transformer,
        },
    ),
    (
        "no_tc",
        Components {
            timing: Timing::Event,
            experience: Experience::Ess,
            actor: Actor::Transformer,
            mixer: Mixer::Qmix,
        },
    ),
];

/// The name of a component value as configs and `swarm presets` write it.
pub fn component_name<T: Serialize>(value: &T) -> String {
    serde_json::to_value(value)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The `train.` keys that work on macro-actions: refused, when on, under primitive
/// timing, and left out of a budget for such a row.
const MACRO_ONLY_KEYS: &[&str] = &[
    "train.lookahead_share",
    "train.lookahead_weight",
    "train.lookahead_value",
    "train.rule_weight",
    "train.rule_margin",
    "train.rule_escape_share",
];

impl Components {
    /// Whether this row can take a budget's `key` (`section.KEY`): the keys of the
    /// macro level are not a primitive-timing row's, and targeted macro-actions read
    /// their Q from the Transformer actor's entity tokens. A budget's key the row
    /// cannot take leaves the row's own value.
    pub fn takes(&self, key: &str) -> bool {
        let macro_level = self.timing != Timing::Primitive;
        match key {
            k if MACRO_ONLY_KEYS.contains(&k) => macro_level,
            "macro_actions.targeted" => macro_level && self.actor == Actor::Transformer,
            _ => true,
        }
    }

    /// The preset this row is, if any.
    pub fn preset(&self) -> Option<&'static str> {
        PRESETS.iter().find(|(_, c)| c == self).map(|(n, _)| *n)
    }

    /// Refuses rows that do not make a method.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |key: &str, message: &str| {
            Err(ConfigError::Invalid {
                key: key.into(),
                message: message.into(),
            })
        };
        if (self.actor == Actor::None) != (self.mixer == Mixer::Central) {
            return invalid(
                "method.actor",
                "`none` goes with the `central` mixer, which acts for every agent, and only with it",
            );
        }
        if self.experience == Experience::PerAgent && self.mixer != Mixer::None {
            return invalid(
                "method.mixer",
                "`per_agent` experience has no joint transitions to mix: use mixer `none`",
            );
        }
        Ok(())
    }
}

/// The components of the preset called `name` (None for a name that is no preset).
pub fn preset(name: &str) -> Option<Components> {
    PRESETS.iter().find(|(n, _)| *n == name).map(|(_, c)| *c)
}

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
    /// QMIX mixer: width of the mixing layer (the hypernetworks' output).
    /// Absent in checkpoints written before it existed: 32.
    #[serde(default = "default_qmix_embed")]
    pub qmix_embed: usize,
    /// QMIX mixer: hidden width of the hypernetworks. Absent before it existed: 64.
    #[serde(default = "default_hypernet")]
    pub hypernet: usize,
}

fn default_qmix_embed() -> usize {
    32
}

fn default_hypernet() -> usize {
    64
}

/// Where a sampled sequence of T + 1 decision points starts within its episode of L.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SequenceStart {
    /// Uniformly among the L points (learning.md): point k lies in min(k, T) + 1 of
    /// the possible sequences, so the first points (first contact) train up to T + 1
    /// times less often than mid-episode ones.
    #[default]
    Uniform,
    /// A window of T trained points (and the target's next one) uniformly among the
    /// L + T - 1 whose trained points overlap the episode, cut to its part inside:
    /// every point is trained by exactly T windows, so every point trains equally
    /// often (the early windows are shorter).
    Cover,
}

/// What the lookahead's playouts value an action by (`train.lookahead_value`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LookaheadValue {
    /// The discounted, scaled return of the playout: the paper's reward, the objective
    /// the TD losses maximise.
    #[default]
    Return,
    /// The playout's outcome, in the learner's units: win 1, draw 0, loss -1. The
    /// depth-1 lookahead of docs/results/learning.md ranks actions by it.
    Outcome,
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
    /// Where a sampled sequence starts within its episode. Absent in checkpoints
    /// written before it existed: `uniform`.
    #[serde(default)]
    pub start: SequenceStart,
    /// Decision points unrolled before each sampled sequence to refresh its recurrent
    /// state with the current networks (0: the state stored at acting time, as in
    /// learning.md). Absent in checkpoints written before it existed: 0.
    #[serde(default)]
    pub burn_in: usize,
    /// Play each episode on a second thread while the learner runs the updates of the
    /// episodes before it (the new episode is sampled from one episode later). Absent
    /// in checkpoints written before it existed: false.
    #[serde(default)]
    pub overlap_acting: bool,
    pub lr: f64,
    /// The learning rate falls linearly over the episodes from `lr` at the first to
    /// `lr x lr_end_share` at the last (1: constant, learning.md). Absent in
    /// checkpoints written before it existed: 1.
    #[serde(default = "default_lr_end_share")]
    pub lr_end_share: f64,
    pub grad_clip: f32,
    pub target_update: TargetUpdate,
    pub target_tau: f32,
    pub target_hard_every: u64,
    pub eps_start: f32,
    pub eps_end: f32,
    pub eps_anneal: f32,
    pub updates_per_episode: usize,
    pub agent_loss_weight: f32,
    /// The share of training decisions (with a choice) whose actions are each played
    /// out with always chase, for the lookahead loss (0: none). Absent in checkpoints
    /// written before it existed: 0.
    #[serde(default)]
    pub lookahead_share: f32,
    /// Weight of the lookahead loss: the agent's Q differences between its valid
    /// actions regressed on the playouts' (`lookahead`). Absent before it existed: 1.
    #[serde(default = "default_lookahead_weight")]
    pub lookahead_weight: f32,
    /// What a playout values its action by: the return, or the outcome. Absent in
    /// checkpoints written before it existed: the return.
    #[serde(default)]
    pub lookahead_value: LookaheadValue,
    /// Weight of the rule margin loss (0: none): DQfD's large-margin term with the
    /// distilled early-escape rule as the demonstrator, on the escape decision, the
    /// rule's escapes weighing `rule_escape_share` of each batch and its chases the
    /// rest (`learner`, step 6). Needs `perception.obs_time`, since the rule reads the
    /// time. Absent in checkpoints written before it existed: 0.
    #[serde(default)]
    pub rule_weight: f32,
    /// The margin of the rule loss, in the learner's units (reward x `reward_scale`).
    /// Absent before it existed: 0.8.
    #[serde(default = "default_rule_margin")]
    pub rule_margin: f32,
    /// The share of the rule loss's weight in a batch that goes to the decisions where
    /// the rule escapes; its chases get the rest (1: its escapes only; 0: its chases
    /// only). Absent before it existed: 0.5.
    #[serde(default = "default_rule_escape_share")]
    pub rule_escape_share: f32,
    pub reward_scale: f32,
    pub buffer_episodes: usize,
    /// Absent in checkpoints written before it existed: the expert.
    #[serde(default = "default_opponent")]
    pub opponent: Opponent,
    pub fixed_layout: bool,
    pub checkpoint_every: u64,
    /// Episodes between periodic greedy evaluations on the validation layouts (0: none).
    /// Absent in checkpoints written before it existed: 0.
    #[serde(default)]
    pub eval_every: u64,
    /// Validation layouts per periodic evaluation. Absent before it existed: 20.
    #[serde(default = "default_eval_episodes")]
    pub eval_episodes: u64,
}

fn default_lr_end_share() -> f64 {
    1.0
}

fn default_lookahead_weight() -> f32 {
    1.0
}

fn default_rule_margin() -> f32 {
    0.8
}

fn default_rule_escape_share() -> f32 {
    0.5
}

fn default_eval_episodes() -> u64 {
    20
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
    /// The defaults with a preset's components and `key=value` overrides applied, at
    /// the `paper` budget.
    pub fn load(preset: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        Self::load_with(preset, Budget::Paper, overrides)
    }

    /// The defaults, then a preset's components, then a budget's learning values for
    /// that row, then the `key=value` overrides (which win). The budget's game values
    /// are [`Budget::for_row`]'s, applied by [`crate::RunSpec::with_budget`].
    pub fn load_with(
        preset: &str,
        budget: Budget,
        overrides: &[String],
    ) -> Result<Self, ConfigError> {
        let components = self::preset(preset).ok_or_else(|| ConfigError::Invalid {
            key: "method".into(),
            message: format!(
                "unknown method `{preset}`: use one of {}",
                preset_names().join(", ")
            ),
        })?;
        let mut layers = Layers::from_str(DEFAULTS, "learn defaults")?;
        let row = toml::to_string(&components).expect("components serialise");
        layers.overlay_str(&format!("[method]\n{row}"), &format!("preset {preset}"))?;
        // The budget's file is filtered by the row the overrides leave (`method.` keys
        // may change the preset's): the same row `RunSpec::with_budget` filters by.
        let row = match budget {
            Budget::Paper => components,
            _ => Self::load_with(preset, Budget::Paper, overrides)?.method,
        };
        let (budget_learn, _) = budget.for_row(&row)?;
        layers.overlay_str(&budget_learn, &format!("budget {}", budget.name()))?;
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
        check_range("network.qmix_embed", n.qmix_embed, 1, 4096, false)?;
        check_range("network.hypernet", n.hypernet, 1, 8192, false)?;
        self.method.validate()?;
        let t = &self.train;
        check_range("train.episodes", t.episodes, 1, 10_000_000, false)?;
        check_range("train.gamma", t.gamma, 0.0, 1.0, false)?;
        check_range("train.td_lambda", t.td_lambda, 0.0, 1.0, false)?;
        check_range("train.batch", t.batch, 1, 4096, false)?;
        check_range("train.seq_len", t.seq_len, 1, 1000, false)?;
        check_range("train.burn_in", t.burn_in, 0, 1000, false)?;
        check_range("train.lr", t.lr, 0.0, 1.0, true)?;
        check_range("train.lr_end_share", t.lr_end_share, 0.0, 1.0, false)?;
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
        // Keys that work on macro-actions, refused when they are on under primitive timing.
        let macro_only = |on: bool, key: &str, what: &str| {
            if on && self.method.timing == Timing::Primitive {
                return Err(ConfigError::Invalid {
                    key: key.into(),
                    message: format!("{what}: it needs timing event or sync, not primitive"),
                });
            }
            Ok(())
        };
        check_range("train.lookahead_share", t.lookahead_share, 0.0, 1.0, false)?;
        macro_only(
            t.lookahead_share > 0.0,
            "train.lookahead_share",
            "the lookahead plays out macro-actions",
        )?;
        check_range(
            "train.lookahead_weight",
            t.lookahead_weight,
            0.0,
            1000.0,
            false,
        )?;
        check_range("train.rule_weight", t.rule_weight, 0.0, 1000.0, false)?;
        check_range("train.rule_margin", t.rule_margin, 0.0, 1000.0, true)?;
        check_range(
            "train.rule_escape_share",
            t.rule_escape_share,
            0.0,
            1.0,
            false,
        )?;
        macro_only(
            t.rule_weight > 0.0,
            "train.rule_weight",
            "the rule decides between macro-actions",
        )?;
        check_range("train.reward_scale", t.reward_scale, 0.0, 1000.0, true)?;
        check_range(
            "train.buffer_episodes",
            t.buffer_episodes,
            1,
            10_000_000,
            false,
        )?;
        check_range("train.eval_every", t.eval_every, 0, 10_000_000, false)?;
        check_range("train.eval_episodes", t.eval_episodes, 1, 100_000, false)?;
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

/// The shipped learning defaults (`configs/default.toml`) as written, comments
/// included: the base document of [`LearnConfig::load`], and where `swarm config show`
/// reads each key's meaning.
pub fn defaults_toml() -> &'static str {
    DEFAULTS
}
