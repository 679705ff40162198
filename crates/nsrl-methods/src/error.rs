//! The error type of methods, experiments and runs: each variant names its
//! cause (and, for user input, the allowed values), so the command line can
//! print it as one line and exit with code 2.

/// Errors of methods and experiments.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A config field out of range.
    #[error("experiment field '{field}' = {value} is invalid; allowed: {allowed}")]
    Config {
        /// Dotted field name.
        field: String,
        /// Value given.
        value: String,
        /// Allowed values.
        allowed: String,
    },
    /// A TOML parse error (unknown or misspelt fields included).
    #[error("experiment file: {0}")]
    Parse(String),
    /// An unknown method name.
    #[error("unknown method '{name}'; known methods: {known}")]
    UnknownMethod {
        /// Name given.
        name: String,
        /// Known names.
        known: String,
    },
    /// An unknown preset.
    #[error("unknown preset '{name}'; known presets: {known}")]
    UnknownPreset {
        /// Name given.
        name: String,
        /// Known names.
        known: String,
    },
    /// Another invalid setting (from a component's own check).
    #[error("{0}")]
    Invalid(String),
    /// A file-system error.
    #[error("{path}: {message}")]
    Io {
        /// Path involved.
        path: String,
        /// Cause.
        message: String,
    },
    /// A folder another process is writing.
    #[error("folder {dir} is in use by {by}; wait for it to finish or use another --out folder")]
    Busy {
        /// The folder.
        dir: String,
        /// Who holds it (`pid N`).
        by: String,
    },
    /// A run folder that cannot be resumed.
    #[error("resume: {0}")]
    Resume(String),
    /// An error of a learner or its checkpoint.
    #[error("{0}")]
    Agent(#[from] nsrl_agents::AgentError),
    /// An error of an environment.
    #[error("env: {0}")]
    Env(#[from] nsrl_envs::EnvError),
    /// A run failed.
    #[error("run {run} failed: {message}")]
    Run {
        /// Which run.
        run: String,
        /// Why.
        message: String,
    },
}

impl ExperimentError {
    /// A field error: `field` = `value` is outside `allowed`.
    pub fn field(field: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        ExperimentError::Config {
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: &std::path::Path, e: std::io::Error) -> Self {
        ExperimentError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

/// Shorthand for results of this crate.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;
