//! # nsrl-agents
//!
//! Learners (PPO first), networks, flat-gradient plumbing, checkpoints and
//! adapters on candle.
#![warn(missing_docs)]

pub mod adapters;
pub mod conv;
