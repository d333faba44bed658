//! Errors of the command line, with their exit codes: 2 for bad input, 128 + the
//! signal for a run stopped by one, 1 otherwise.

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
    /// Stopped by a signal after saving what is needed to go on; `code` is 128 plus
    /// the signal number (130 for SIGINT, 143 for SIGTERM).
    #[error("{message}")]
    Stopped { message: String, code: u8 },
}

impl CliError {
    /// A store that cannot be opened: a URL of no known engine is bad input (2), any
    /// other failure a runtime one, named by the URL without its password.
    pub fn store(url: &str, e: crate::store::StoreError) -> CliError {
        match e {
            crate::store::StoreError::Url(m) => CliError::Input(m),
            e => CliError::Runtime(format!("store {}: {e}", crate::store::redact(url))),
        }
    }

    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 2,
            CliError::Sim(SimError::Decision(_)) => 1,
            CliError::Sim(_) => 2,
            CliError::Runtime(_) => 1,
            CliError::Stopped { code, .. } => *code,
        }
    }
}
