//! # nsrl-eval
//!
//! Scoring of detections against true change points (precision, recall, F1,
//! delay), reward statistics over seeds, and report plots.
#![warn(missing_docs)]

pub mod matching;
pub mod report;
pub mod reward;
