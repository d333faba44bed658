//! # swarm-learn: Transformer QMIX with the experience selection scheme
//!
//! Learning for Swarm Arena, on the game of `swarm-sim` (and never on HTTP):
//!
//! - [`config`]: the component table of learning.md (timing, experience, actor,
//!   mixer) and the presets as its rows; training defaults as TOML.
//! - [`nets`]: the Transformer actor and mixer (burn, flex CPU backend or wgpu).
//! - [`ess`], [`buffer`]: decision points of event-driven episodes, sequence sampling.
//! - [`learner`]: double-Q QMIX targets with gamma^tau, the per-agent loss, Adam with
//!   global-norm clipping, target updates.
//! - [`lookahead`]: the optional lookahead targets, actions played out with always
//!   chase at sampled decisions.
//! - [`policy`], [`episode`], [`trainer`]: batched epsilon-greedy acting and the loop.
//! - [`checkpoint`], [`eval`]: resume exactly; the paper's Table II protocol for a
//!   learned policy or a yardstick.
//! - [`lowlevel`]: the learned low level, MADDPG on the planning reward in the game's
//!   navigation stage, and the pilot that replaces the reactive planner.
//! - [`experiment`], [`report`]: the grid of methods x scales x seeds with the
//!   yardsticks and the winnable bound, and its Table II, curves and figures.

pub mod buffer;
pub mod checkpoint;
pub mod config;
pub mod episode;
pub mod error;
pub mod ess;
pub mod eval;
pub mod experiment;
pub mod learner;
pub mod lookahead;
pub mod lowlevel;
pub mod nets;
pub mod policy;
pub mod report;
pub mod trainer;

pub use config::LearnConfig;
pub use error::LearnError;
pub use trainer::{EpisodeMetrics, RunSpec, Trainer};
