//! Error types of the simulator: configuration, map files, spawning and decisions.
//! Every message names what is wrong (file, key, allowed range) in one line, so the
//! command line can print it as it is and exit with code 2.

use thiserror::Error;

/// A configuration that cannot be used: bad TOML, an unknown key, a wrong type or a
/// value outside its allowed range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    #[error("{source_name}: cannot read: {message}")]
    Io {
        source_name: String,
        message: String,
    },
    /// `position` is the 1-based line and column of the error in the file.
    #[error("{source_name}{}: invalid TOML: {message}", at(.position))]
    Parse {
        source_name: String,
        position: Option<(usize, usize)>,
        message: String,
    },
    #[error("unknown config key `{key}`{hint}")]
    UnknownKey { key: String, hint: String },
    #[error("config key `{key}`: {message}")]
    Invalid { key: String, message: String },
    #[error("config key `{key}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        key: String,
        value: String,
        allowed: String,
    },
    #[error("unknown profile `{0}`: use one of {1} or a path to a TOML file")]
    UnknownProfile(String, String),
    #[error("--set expects key=value, got `{0}`")]
    BadAssignment(String),
}

/// A map file that cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MapError {
    #[error("map `{source_name}`: cannot read: {message}")]
    Io {
        source_name: String,
        message: String,
    },
    /// `position` is the 1-based line and column of the error in the file.
    #[error("map {source_name}{}: invalid TOML: {message}", at(.position))]
    Parse {
        source_name: String,
        position: Option<(usize, usize)>,
        message: String,
    },
    #[error("map `{source_name}`: {reason}")]
    Invalid { source_name: String, reason: String },
}

/// `:LINE:COL` after a file name, as compilers and editors write positions.
fn at(position: &Option<(usize, usize)>) -> String {
    position.map_or(String::new(), |(line, col)| format!(":{line}:{col}"))
}

/// Anything that stops a scenario from being built or an episode from running.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("scenario `{scenario}`: cannot place {n} robots per team on map `{map}` after {tries} tries ({reason})")]
    Spawn {
        scenario: String,
        map: String,
        n: usize,
        tries: u32,
        reason: String,
    },
    #[error("invalid decision: {0}")]
    Decision(String),
    #[error("invalid scenario: {0}")]
    Scenario(String),
}
