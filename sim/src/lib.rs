//! # swarm-sim: the swarm confrontation game
//!
//! A 2D battlefield with walls where blue and red swarms of second-order
//! differential-drive robots fight with line of sight, missiles and reload
//! (Wu, Chen, Liu, Lü, "Event-Driven MARL for Collaborative Swarm Confrontation in
//! Asynchronous Environments"). Blue picks macro-actions that end by events (EDM);
//! red is an expert system. This crate is the game only: no learning.
//!
//! - [`config`]: every number of the game, layered TOML profiles (`paper`, `seed`).
//! - [`map`], [`geometry`]: maps and their walls as parry2d shapes in a BVH.
//! - [`dynamics`], [`perception`], [`combat`]: the rules of eqs. 1-10, 7-8 and 26.
//! - [`macro_action`], [`expert`], [`planner`], [`route`]: the high and low levels;
//!   [`lowlevel`], [`nav`]: the learned low level's interface and navigation stage.
//! - [`env`], [`batch`]: the env contract for learning, single and batched.
//! - [`record`], [`rollout`]: recordings, and episodes with built-in blue players.
//! - [`yardstick`]: the policies without learning that learned ones are compared with
//!   (random, always chase, the distilled rule) and the winnable bound, on the
//!   evaluation protocol's layouts.

pub mod batch;
pub mod combat;
pub mod config;
pub mod dynamics;
pub mod env;
pub mod error;
pub mod expert;
pub mod geometry;
pub mod layers;
pub mod lowlevel;
pub mod macro_action;
pub mod map;
pub mod nav;
pub mod perception;
pub mod planner;
pub mod record;
pub mod rollout;
pub mod route;
pub mod spawn;
pub mod state;
pub mod yardstick;

pub use batch::BatchEnv;
pub use config::GameConfig;
pub use env::{Control, Env, EnvOptions, Observation, Outcome, StepInfo, StepOutput};
pub use error::{ConfigError, MapError, SimError};
pub use macro_action::{MacroAction, N_MACRO};
pub use map::Map;
pub use record::Recording;
pub use state::{Layout, Pose, Scenario, Team, World};

/// Builds a scenario from a profile, an optional map file and `--set` overrides.
pub fn scenario_from(
    scenario: &str,
    profile: &str,
    map: Option<&str>,
    overrides: &[String],
) -> Result<std::sync::Arc<Scenario>, SimError> {
    let n = Scenario::parse_size(scenario).ok_or_else(|| {
        SimError::Scenario(format!(
            "unknown scenario `{scenario}`: use v4, v8, v12 or vN for N robots per team"
        ))
    })?;
    let cfg = GameConfig::load(profile, overrides)?;
    let map = match map {
        Some(path) => Some(Map::load(path)?),
        None => None,
    };
    Scenario::new(scenario, cfg, map, n)
}
