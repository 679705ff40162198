//! The error type of the agents crate: every variant names its cause.

/// Errors from learners, networks, checkpoints and configs.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// A config field holds a value outside its allowed range.
    #[error("config field '{field}' = {value} is invalid; allowed: {allowed}")]
    Config {
        /// The offending field (dotted path, e.g. `ppo.batch_size`).
        field: String,
        /// The value given, formatted.
        value: String,
        /// The allowed values or range.
        allowed: String,
    },
    /// An unknown preset name.
    #[error("unknown preset '{name}'; allowed: {allowed}")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The known presets, comma-separated.
        allowed: String,
    },
    /// A space the learner cannot handle.
    #[error("unsupported space: {0}")]
    UnsupportedSpace(String),
    /// Vectors or tensors of inconsistent lengths (e.g. a flat gradient of
    /// the wrong size written back).
    #[error("length mismatch for {what}: expected {expected}, got {got}")]
    Length {
        /// What was being checked.
        what: String,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A checkpoint that cannot be read or does not match the learner.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// A failure inside candle.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    /// A failure of the environment.
    #[error(transparent)]
    Env(#[from] nsrl_envs::EnvError),
    /// A file-system error, with the path involved.
    #[error("{path}: {error}")]
    Io {
        /// The path being read or written.
        path: String,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A config file that does not parse or has unknown fields.
    #[error("invalid config: {0}")]
    ConfigFile(String),
    /// A folder that holds no (resumable) run.
    #[error("{dir} holds no run to resume: {why}")]
    NotARun {
        /// The folder given.
        dir: String,
        /// What is missing.
        why: String,
    },
    /// A hook (adapter) failed.
    #[error("update hook: {0}")]
    Hook(String),
    /// A non-finite value appeared in the loss or gradient.
    #[error("non-finite value in {0}")]
    NonFinite(String),
}

/// Result alias of the agents crate.
pub type Result<T> = std::result::Result<T, AgentError>;

impl AgentError {
    /// A [`AgentError::Config`] error.
    pub fn config(field: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        AgentError::Config {
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    /// An [`AgentError::Io`] error for `path`.
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        AgentError::Io {
            path: path.as_ref().display().to_string(),
            error: source,
        }
    }
}
