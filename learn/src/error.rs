//! Errors of learning: bad configs, the game refusing a scenario, checkpoints that
//! cannot be read or written.

use swarm_sim::{ConfigError, SimError};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum LearnError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A checkpoint or run folder that cannot be used (bad input).
    #[error("checkpoint `{path}`: {message}")]
    Checkpoint { path: String, message: String },
    /// A file that cannot be written.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// Stopped on request between episodes (a server job asked to end).
    #[error("interrupted on request")]
    Interrupted,
}

impl LearnError {
    pub fn io(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        LearnError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }

    pub fn checkpoint(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        LearnError::Checkpoint {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }

    /// True for errors caused by the user's input (exit code 2).
    pub fn is_input(&self) -> bool {
        !matches!(
            self,
            LearnError::Io { .. }
                | LearnError::Sim(SimError::Decision(_))
                | LearnError::Interrupted
        )
    }
}
