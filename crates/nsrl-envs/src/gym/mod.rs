//! The Gymnasium bridge: `gym:<ID>[?k=v&...]` environments served by Python
//! worker processes, and the bridged presets (`lunarlander-ns`, ...).

use crate::env::{Env, EnvError};

/// Makes a bridged environment, or returns `Ok(None)` when `id` is not a
/// bridged id (neither `gym:...` nor a bridged preset).
pub fn make(id: &str, seed: u64) -> Result<Option<Box<dyn Env>>, EnvError> {
    let _ = (id, seed);
    Ok(None)
}

/// The bridged preset ids with a one-line description each.
pub fn preset_ids() -> Vec<(&'static str, &'static str)> {
    Vec::new()
}
