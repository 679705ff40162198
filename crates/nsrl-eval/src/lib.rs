//! # nsrl-eval
//!
//! Scoring of detections against true change points (precision, recall, F1,
//! delay), reward statistics over seeds, an experiment's summary, and report
//! plots. No deep-learning dependency: usable on any detector's output.
//!
//! * [`matching`]: detections against true change points;
//! * [`reward`]: means and t-intervals over seeds, reward after a change;
//! * [`summary`]: `summary.json`, per method over seeds;
//! * [`report`]: the report's plots and markdown page, from a summary.
#![warn(missing_docs)]

pub mod matching;
pub mod report;
pub mod reward;
pub mod summary;

pub use matching::{score, DetectionScore};
pub use reward::{cumulative, episodes_to_recover, mean_after, mean_ci, per_episode_ci, MeanCi};
pub use summary::{summarize_method, MethodSummary, RunOutcome, Summary};
