//! darl-plus on ViZDoom's frames detects a dimmer screen, the change its
//! residual rule cannot see (darker frames are easier to predict under the
//! old world's model), through the test of the episodes' first frames; a
//! stationary room stays quiet.
//!
//! The numbers: on the held-out seeds 20–24 of `chapter3-vizdoom-quick`
//! (changes at 500 and 1000 of 1500) darl-plus declared every change 5–14
//! episodes after it and nothing else; before the first-frame test, seeds
//! 10–12 missed the light change twice. Here `basic` at full light, then
//! at light 0.5 from episode 300 (seed 0, 600 episodes), must be declared
//! once within Chapter 3's 25-episode tolerance, and the same room without
//! the change not at all.
//!
//! Needs `python3` (or `$NSRL_PYTHON`) with Gymnasium and ViZDoom; skipped
//! (with a line saying why) when they are not importable.

mod common;
use common::{detects_once_and_stays_quiet, python_has};

use nsrl_envs::schedule::{Schedule, Stage};
use nsrl_methods::ExperimentConfig;

/// `chapter3-vizdoom-quick`'s learner on `basic`; `change` dims the
/// screen to light 0.5 at episode 300.
fn experiment(change: bool) -> ExperimentConfig {
    let mut c = nsrl_methods::presets::vizdoom_quick("darl-plus-vizdoom", &["darl-plus"]);
    c.env = "gym:nsrl_gym/VizdoomNS-v0".into();
    c.episodes = 600;
    c.seeds = 1;
    let look = |light: f64| Stage::new(&[("scenario", 1.0), ("light", light)]);
    c.env_overrides.schedule = Some(if change {
        Schedule::episodes(vec![look(1.0), look(0.5)], vec![300], Some(600))
    } else {
        Schedule::episodes(vec![look(1.0)], vec![], Some(600))
    });
    c
}

#[test]
fn darl_plus_detects_a_dimmer_screen_and_stays_quiet_without_a_change() {
    if !python_has("gymnasium") || !python_has("vizdoom") {
        return;
    }
    detects_once_and_stays_quiet("darl-plus-vizdoom", 300, experiment);
}
