//! Errors of the command line, with their exit codes: 2 for bad input, 1 otherwise.

use swarm_sim::SimError;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CliError {
    /// Bad flags, configs or map files.
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A failure while running (for example writing output).
    #[error("{0}")]
    Runtime(String),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 2,
            CliError::Sim(SimError::Decision(_)) => 1,
            CliError::Sim(_) => 2,
            CliError::Runtime(_) => 1,
        }
    }
}
