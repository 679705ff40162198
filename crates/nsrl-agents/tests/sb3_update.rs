//! nsrl's PPO update against Stable-Baselines3's, step for step (issue 18:
//! find the difference between the two PPOs or show there is none).
//!
//! `scripts/gen_sb3_update_reference.py` ran SB3 2.x's PPO with nsrl's
//! `thesis` preset on CartPole-v1 (seed 0) for one rollout of 128 steps and
//! recorded its parameters before and after the update, the rollout, its
//! advantages and returns, and the minibatch order it drew
//! (`tests/data/sb3/ppo_update.json`). Here nsrl's learner starts from
//! SB3's parameters and replays the same rollout in the same order: its GAE
//! must give SB3's advantages and returns, and its 16 minibatch steps
//! (loss, gradient, clipping, Adam) SB3's parameters after them, up to
//! float32 rounding (torch and nsrl sum in different orders).

mod reference;

use nsrl_agents::ppo::GradEngine;
use nsrl_agents::rollout::Rollout;
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::Space;
use reference::{floats, max_abs_diff};
use serde_json::Value;

/// The flat parameter vector of `learner`'s layout from the JSON's named
/// tensors (torch's layout, weight `[out, in]`, is nsrl's).
fn flat(learner: &Ppo, named: &Value) -> Vec<f32> {
    let mut out = Vec::new();
    for e in &learner.layout().entries {
        let v = floats(&named[&e.name]);
        assert_eq!(v.len(), e.len, "{}", e.name);
        out.extend(v);
    }
    out
}

fn reference() -> Value {
    reference::load("sb3/ppo_update.json")
}

fn rollout(r: &Value) -> Rollout {
    reference::sb3_rollout(r, floats)
}

#[test]
fn gae_gives_sb3s_advantages_and_returns() {
    let d = reference();
    let mut r = rollout(&d["rollout"]);
    r.compute_advantages(0.99, 0.95);
    let (adv, ret) = (
        floats(&d["rollout"]["advantages"]),
        floats(&d["rollout"]["returns"]),
    );
    assert!(
        max_abs_diff(&r.advantages, &adv) < 1e-4,
        "{}",
        max_abs_diff(&r.advantages, &adv)
    );
    assert!(
        max_abs_diff(&r.returns, &ret) < 1e-4,
        "{}",
        max_abs_diff(&r.returns, &ret)
    );
}

#[test]
fn one_update_from_sb3s_parameters_lands_on_sb3s_parameters() {
    let d = reference();
    let orders: Vec<Vec<usize>> = d["orders"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            o.as_array()
                .unwrap()
                .iter()
                .map(|i| i.as_u64().unwrap() as usize)
                .collect()
        })
        .collect();
    let (obs, act) = (Space::box_uniform(-1.0, 1.0, vec![4]), Space::discrete(2));
    for engine in [GradEngine::Fused, GradEngine::Candle] {
        let cfg = PpoConfig {
            grad_engine: engine,
            ..PpoConfig::thesis()
        };
        let mut learner = Ppo::new(cfg, &obs, &act, 0).unwrap();
        let before = flat(&learner, &d["before"]);
        let after = flat(&learner, &d["after"]);
        learner.restore(&before).unwrap();
        let mut r = rollout(&d["rollout"]);
        r.advantages = floats(&d["rollout"]["advantages"]);
        r.returns = floats(&d["rollout"]["returns"]);
        let stats = learner.update_in_order(&r, &mut NoHook, &orders).unwrap();
        assert_eq!(stats.minibatch_steps, 16);
        let moved = max_abs_diff(&before, &after);
        let off = max_abs_diff(learner.params(), &after);
        eprintln!("{engine:?}: moved {moved:.3e}, off {off:.3e}");
        // 16 Adam steps of lr 1e-3 move parameters by up to ~1.6e-2; nsrl
        // ends within float32 rounding of where SB3 ended.
        assert!(moved > 1e-3, "SB3's update moved the parameters by {moved}");
        assert!(
            off < 1e-5,
            "{engine:?}: {off} from SB3's parameters (the update moved them by {moved})"
        );
    }
}
