//! Environment wrappers with Gymnasium's meaning: [`TimeLimit`] (truncation
//! after a number of steps) and [`EpisodeStatistics`] (the finished
//! episode's return and length in `info.episode`). The hidden-parameter
//! schedule wrapper is [`crate::schedule::ScheduledEnv`].
//!
//! Every wrapper forwards the ground-truth accessors (`stage`,
//! `change_points`, `episodes_started`, `share_schedule_counter`) and the
//! hidden parameters of the environment it wraps (with the crate's
//! `forward_env!` macro, see [`crate::env`]).

pub mod episode_statistics;
pub mod time_limit;

pub use episode_statistics::EpisodeStatistics;
pub use time_limit::TimeLimit;
