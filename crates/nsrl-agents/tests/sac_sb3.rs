//! nsrl's SAC gradient step against Stable-Baselines3's, parameter by
//! parameter.
//!
//! `scripts/gen_sac_reference.py` ran SB3 2.9's SAC (defaults except a
//! `[32, 32]` network, lr 1e-3, batch 64) on Pendulum-v1 and recorded two
//! gradient steps: the parameters of the actor, both critics, both targets
//! and `log α` before and after each step, the two batches it trained on
//! (every fifth transition marked terminal), and the reparameterisation
//! noise it used (`tests/data/sac/sb3_sac_update.json`). Here nsrl's SAC
//! starts from SB3's parameters and takes the same two steps on the same
//! batches with the same noise.
//!
//! Tolerances (float32; torch and nsrl sum in different orders, and torch
//! computes the Gaussian term of log π from `u − μ` where nsrl's gradient
//! drops it as exactly zero): an Adam step moves a parameter by about
//! `lr = 1e-3`, so actor and critic parameters must agree to 1e-6 (0.1 % of
//! a step); the targets move by `τ · Δ ≈ 5e-6` per step, so they must agree
//! to 5e-7 (a wrong τ is caught); `log α` moves by 1e-3 per step and must
//! agree to 1e-7. Measured: at most 6.0e-8 (actor, critic), 1.5e-8
//! (targets), 1.4e-8 (`log α`) over the two steps, i.e. a few float32 ulps.

mod reference;

use nsrl_agents::sac::{Batch, Sac, SacConfig};
use nsrl_envs::Space;
use reference::{assert_sac_step, floats};
use serde_json::Value;

fn reference() -> Value {
    reference::load("sac/sb3_sac_update.json")
}

fn batch(v: &Value) -> Batch {
    let rewards = floats(&v["rewards"]);
    Batch {
        len: rewards.len(),
        obs: floats(&v["obs"]),
        actions: floats(&v["actions"]),
        rewards,
        next_obs: floats(&v["next_obs"]),
        dones: floats(&v["dones"]),
    }
}

/// nsrl's SAC configured as the script's SB3 model.
fn learner(r: &Value) -> Sac {
    let hidden: Vec<usize> = r["hidden_sizes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let cfg = SacConfig {
        hidden_sizes: hidden,
        learning_rate: r["learning_rate"].as_f64().unwrap(),
        batch_size: r["batch_size"].as_u64().unwrap() as usize,
        tau: r["tau"].as_f64().unwrap(),
        gamma: r["gamma"].as_f64().unwrap(),
        ..SacConfig::sb3()
    };
    // Pendulum-v1's spaces.
    let obs = Space::box1(vec![-1.0, -1.0, -8.0], vec![1.0, 1.0, 8.0]);
    let act = Space::box1(vec![-2.0], vec![2.0]);
    let mut sac = Sac::new(cfg, &obs, &act, 0).unwrap();
    assert_eq!(
        sac.target_entropy() as f64,
        r["target_entropy"].as_f64().unwrap()
    );
    let p = &r["params"][0];
    sac.set_params(
        &floats(&p["actor"]),
        &floats(&p["critic"]),
        &floats(&p["target"]),
        p["log_alpha"].as_f64().unwrap() as f32,
    )
    .unwrap();
    sac
}

#[test]
fn two_gradient_steps_match_sb3() {
    let r = reference();
    let mut sac = learner(&r);
    for k in 0..2 {
        let b = batch(&r["batches"][k]);
        let eps = &r["eps"][k];
        let stats = sac
            .update_on(&b, &floats(&eps["pi"]), &floats(&eps["next"]))
            .unwrap();
        assert_sac_step(&sac, &stats, &r, k, "SB3");
    }
}
