//! Error types. Every error names the config field, agent or value at fault.

use thiserror::Error;

/// An invalid robot or environment configuration.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("`{field}`: {message}")]
pub struct ConfigError {
    /// Dotted path of the offending field, e.g. `cables[2].anchor`.
    pub field: String,
    pub message: String,
}

impl ConfigError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: field.into(), message: message.into() }
    }
}

/// An invalid call on an environment (wrong action shape, non-finite action, ...).
#[derive(Debug, Clone, Error, PartialEq)]
pub enum EnvError {
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error("expected {expected} actions (one per cable), got {got}")]
    ActionCount { expected: usize, got: usize },
    #[error("action of agent cable_{cable} is not finite ({value})")]
    NonFiniteAction { cable: usize, value: f64 },
    #[error("step() called before reset()")]
    NotReset,
    #[error("the episode has ended (terminated or truncated); call reset() first")]
    EpisodeOver,
    #[error("{0}")]
    Infeasible(String),
}

/// An invalid call on a batch: the env at fault (`None` for the batch as a whole) and why.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("{}{source}", env.map(|i| format!("env {i}: ")).unwrap_or_default())]
pub struct BatchError {
    pub env: Option<usize>,
    pub source: EnvError,
}

impl BatchError {
    pub fn env(env: usize, source: EnvError) -> Self {
        Self { env: Some(env), source }
    }

    pub fn batch(source: EnvError) -> Self {
        Self { env: None, source }
    }
}

impl From<EnvError> for BatchError {
    fn from(source: EnvError) -> Self {
        Self::batch(source)
    }
}
