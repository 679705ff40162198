//! [`SharedCounter`]: one episode (or step) count shared by several
//! environments. It depends on nothing else in the crate, so the [`Env`]
//! trait can take it (`Env::share_schedule_counter`) without depending on
//! the schedule that reads it.
//!
//! [`Env`]: crate::env::Env

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// A schedule counter shared by several environments (the sub-environments
/// of a vector env), so that change points count the episodes (or steps) of
/// all of them together: with a shared counter and 4 copies of
/// `cartpole-ns`, the change comes at the 500th episode started by any copy.
/// Each copy switches at its own next reset (episodes) or step (steps).
/// Attach it with [`crate::Env::share_schedule_counter`] before the first
/// reset; [`crate::SyncVectorEnv::share_schedule`] does it for a vector env.
///
/// ```
/// use nsrl_envs::SharedCounter;
/// let c = SharedCounter::new();
/// let copy = c.clone(); // the same count
/// assert_eq!((c.get(), copy.get()), (0, 0));
/// ```
#[derive(Debug, Clone, Default)]
pub struct SharedCounter(Arc<AtomicU64>);

impl SharedCounter {
    /// A counter at 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Episodes (or steps) counted so far by every environment sharing it.
    pub fn get(&self) -> u64 {
        self.0.load(Ordering::SeqCst)
    }

    /// Counts one more episode (or step) and returns the count before it.
    pub(crate) fn next(&self) -> u64 {
        self.0.fetch_add(1, Ordering::SeqCst)
    }
}
