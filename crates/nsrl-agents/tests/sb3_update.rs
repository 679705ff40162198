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

use nsrl_agents::ppo::GradEngine;
use nsrl_agents::rollout::Rollout;
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::Space;
use serde_json::Value;

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number") as f32)
        .collect()
}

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
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/sb3/ppo_update.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("the reference file")).unwrap()
}

/// SB3's rollout as nsrl's (its episode starts turned into terminations:
/// no episode reaches CartPole's time limit in 128 steps).
fn rollout(r: &Value) -> Rollout {
    let starts = floats(&r["episode_starts"]);
    let t = starts.len();
    let mut terminated: Vec<bool> = (1..t).map(|i| starts[i] == 1.0).collect();
    terminated.push(r["last_done"].as_bool().unwrap());
    Rollout {
        n_envs: 1,
        n_steps: t,
        obs_dim: 4,
        act_dim: 1,
        obs: floats(&r["obs"]),
        actions: floats(&r["actions"]),
        rewards: floats(&r["rewards"]),
        terminated,
        truncated: vec![false; t],
        values: floats(&r["values"]),
        log_probs: floats(&r["log_probs"]),
        final_values: vec![0.0; t],
        last_values: vec![r["last_value"].as_f64().unwrap() as f32],
        stages: vec![0; t],
        ..Rollout::default()
    }
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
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
