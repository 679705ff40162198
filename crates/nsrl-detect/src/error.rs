//! The error type of nsrl-detect: bad configuration values, malformed input.

use thiserror::Error;

/// Everything that can go wrong in nsrl-detect. Every variant names the
/// cause; configuration errors also name the allowed values.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DetectError {
    /// A configuration field is out of its allowed range.
    #[error("invalid value for `{field}`: {value} (allowed: {allowed})")]
    Config {
        /// The field's name.
        field: &'static str,
        /// The rejected value, as text.
        value: String,
        /// The allowed values or range.
        allowed: &'static str,
    },
    /// Input data of the wrong shape or content.
    #[error("bad input: {0}")]
    Input(String),
    /// An unknown detector id.
    #[error("unknown detector `{id}` (known: {known})")]
    UnknownDetector {
        /// The id asked for.
        id: String,
        /// The known ids, comma separated.
        known: String,
    },
    /// A bad `--set k=v` option for a detector.
    #[error("detector `{id}`: {message}")]
    Option {
        /// The detector's id.
        id: String,
        /// What is wrong, with the allowed options.
        message: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, DetectError>;

/// Builds a [`DetectError::Config`].
pub(crate) fn bad(
    field: &'static str,
    value: impl std::fmt::Display,
    allowed: &'static str,
) -> DetectError {
    DetectError::Config {
        field,
        value: value.to_string(),
        allowed,
    }
}
