//! darl-plus on LunarLander detects the wind through its cell model (one
//! least-squares model per action and leg-contact cell, tested a group of
//! 8 episodes at a time), the change its single linear model missed on
//! every seed; a stationary lander stays quiet.
//!
//! The rule was chosen on dev runs (seeds 0–7); its held-out numbers
//! (seeds 20–24 of `chapter3-lunarlander`) are in the closing note and the
//! report, not here. This test checks the behaviour on seed 0: the wind
//! switched on (wind power 5, Table 3.1's first change) at episode 300 of
//! 600 must be declared once within Chapter 3's 25-episode tolerance, and
//! the same 600 episodes without wind not at all.
//!
//! Needs `python3` (or `$NSRL_PYTHON`) with Gymnasium and Box2D; skipped
//! (with a line saying why) when they are not importable.

mod common;
use common::{detects_once_and_stays_quiet, python_has};

use nsrl_envs::schedule::{Schedule, Stage};
use nsrl_methods::ExperimentConfig;

/// `chapter3-lunarlander`'s learner; `change` turns the wind on at
/// episode 300.
fn experiment(change: bool) -> ExperimentConfig {
    let mut c = nsrl_methods::presets::lunarlander("darl-plus-lunarlander", &["darl-plus"]);
    c.env = "gym:LunarLander-v3".into();
    c.episodes = 600;
    c.seeds = 1;
    let calm = Stage::new(&[("enable_wind", 0.0), ("wind_power", 0.0)]);
    let windy = Stage::new(&[("enable_wind", 1.0), ("wind_power", 5.0)]);
    c.env_overrides.schedule = Some(if change {
        Schedule::episodes(vec![calm, windy], vec![300], Some(600))
    } else {
        Schedule::episodes(vec![calm], vec![], Some(600))
    });
    c
}

#[test]
fn darl_plus_detects_the_wind_and_stays_quiet_without_it() {
    if !python_has("gymnasium") || !python_has("Box2D") {
        return;
    }
    detects_once_and_stays_quiet("darl-plus-lunarlander", 300, experiment);
}
