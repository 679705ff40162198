//! darl-plus on MiniGrid's symbolic view picks the transition table by
//! itself and detects the wall's gap moving, on a learning PPO's own
//! transitions, without false alarms; a stationary room stays quiet.
//!
//! The numbers: on the dev seeds 0–2 of `chapter3-minigrid-quick` (3000
//! episodes, changes at 1000 and 2000) darl-plus declared every change 3–6
//! episodes after it and nothing else; here a shorter room run (seed 0,
//! 800 episodes, the layout 0 → 1 at episode 400) must declare the change
//! within the 25-episode tolerance of Chapter 3 and raise nothing else.
//!
//! Needs `python3` (or `$NSRL_PYTHON`) with Gymnasium and MiniGrid; skipped
//! (with a line saying why) when they are not importable.

mod common;
use common::{detects_once_and_stays_quiet, python_has};

use nsrl_methods::ExperimentConfig;

/// The MiniGrid room with `chapter3-minigrid`'s PPO; `change` moves the
/// gap (layout 0 → 1) at episode 400.
fn experiment(change: bool) -> ExperimentConfig {
    let mut c = nsrl_methods::presets::minigrid_quick("darl-plus-minigrid", &["darl-plus"]);
    c.episodes = 800;
    c.seeds = 1;
    c.env_overrides.schedule = change.then(|| {
        nsrl_envs::schedule::Schedule::episodes(
            vec![
                nsrl_envs::schedule::Stage::new(&[("layout", 0.0)]),
                nsrl_envs::schedule::Stage::new(&[("layout", 1.0)]),
            ],
            vec![400],
            Some(800),
        )
    });
    c
}

#[test]
fn darl_plus_detects_the_moved_wall_and_stays_quiet_without_a_change() {
    if !python_has("gymnasium") || !python_has("minigrid") {
        return;
    }
    detects_once_and_stays_quiet("darl-plus-minigrid", 400, experiment);
}
