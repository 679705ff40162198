//! # nsrl-eval
//!
//! Scoring of detections against true change points (precision, recall, F1,
//! delay), reward statistics over seeds, and report plots.
#![warn(missing_docs)]

pub mod matching;
pub mod report;
pub mod reward;

pub use matching::{score, DetectionScore};
pub use reward::{cumulative, episodes_to_recover, mean_after, mean_ci, per_episode_ci, MeanCi};
