//! Shared helpers of the tests that replay another library's update on
//! committed vectors (`sb3_update.rs`, `trpo_sb3.rs`, `sac_sb3.rs`,
//! `sac_discrete_reference.rs`): reading the JSON, SB3's rollout as
//! nsrl's, SAC's per-step comparison.
#![allow(dead_code)]

use nsrl_agents::rollout::Rollout;
use nsrl_agents::sac::{Sac, TrainStats};
use serde_json::Value;

/// The committed reference `tests/data/<rel>`.
pub fn load(rel: &str) -> Value {
    let path = format!("{}/tests/data/{rel}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A JSON array of numbers as `f32`.
pub fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number") as f32)
        .collect()
}

/// `max_i |a_i − b_i|` (same lengths).
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// SB3's one-env CartPole rollout `r` as nsrl's, its vectors decoded by
/// `floats` (episode starts turned into terminations: no episode reaches
/// CartPole's time limit in the recorded steps).
pub fn sb3_rollout(r: &Value, floats: fn(&Value) -> Vec<f32>) -> Rollout {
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

/// Asserts that `sac` after step `k` (0-based) with `stats` matches the
/// reference `r` (`params[k + 1]`, `stats[k]`) written by `who`: actor and
/// critics within 1e-6, targets within 5e-7, `log α` within 1e-7, losses
/// within 1e-5 relative (the tolerances' reasons: `sac_sb3.rs`).
pub fn assert_sac_step(sac: &Sac, stats: &TrainStats, r: &Value, k: usize, who: &str) {
    let want = &r["params"][k + 1];
    let s = &r["stats"][k];
    let d_actor = max_abs_diff(sac.actor_params(), &floats(&want["actor"]));
    let d_critic = max_abs_diff(sac.critic_params(), &floats(&want["critic"]));
    let d_target = max_abs_diff(sac.target_params(), &floats(&want["target"]));
    let d_alpha = (sac.log_alpha() - want["log_alpha"].as_f64().unwrap() as f32).abs();
    let num = |key: &str| s[key].as_f64().unwrap();
    eprintln!(
        "step {}: max |Δ| actor {d_actor:.3e}, critic {d_critic:.3e}, target \
         {d_target:.3e}, log α {d_alpha:.3e}; losses critic {:.6} ({who} {:.6}), actor \
         {:.6} ({who} {:.6})",
        k + 1,
        stats.critic_loss,
        num("critic_loss"),
        stats.actor_loss,
        num("actor_loss"),
    );
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (1.0 + b.abs());
    assert!(close(stats.critic_loss, num("critic_loss")));
    assert!(close(stats.actor_loss, num("actor_loss")));
    assert!(close(stats.ent_coef, num("ent_coef")));
    assert!(close(stats.ent_coef_loss.unwrap(), num("ent_coef_loss")));
    let step = k + 1;
    assert!(d_actor <= 1e-6, "step {step}: actor differs by {d_actor}");
    assert!(
        d_critic <= 1e-6,
        "step {step}: critic differs by {d_critic}"
    );
    assert!(
        d_target <= 5e-7,
        "step {step}: target differs by {d_target}"
    );
    assert!(d_alpha <= 1e-7, "step {step}: log α differs by {d_alpha}");
}
