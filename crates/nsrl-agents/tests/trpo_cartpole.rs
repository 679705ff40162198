//! TRPO learns CartPole-v1 (issue 12: TRPO as Chapter 4's baseline).
//!
//! Config: rl-baselines3-zoo's tuned sb3-contrib TRPO for CartPole-v1
//! (`hyperparams/trpo.yml`: 2 envs × 512 steps, critic minibatch 512,
//! 20 critic epochs, damping 1e-3, λ 0.98, γ 0.99, lr 1e-3; 1e5 steps), the
//! rest sb3-contrib's defaults. Threshold: mean return of the last 10
//! episodes ≥ 195 within the zoo's 1e5 steps, 195 being Gym's "solved"
//! threshold of CartPole (`reward_threshold` of CartPole-v0; v1's 475 is
//! reported beside it, not asserted).
//!
//! Measured (this machine, one thread): seed 0 reaches 500.0, seed 1
//! 439.3, 98 of 98 steps accepted, about 7 s per seed. sb3-contrib 2.9
//! with the same config (`TRPO("MlpPolicy", make_vec_env("CartPole-v1",
//! n_envs=2, seed=s), ..., seed=s)`, 1e5 steps): 500.0 and 443.5, in 123 s
//! and 84 s.

use nsrl_agents::trpo::{Trpo, TrpoConfig};
use nsrl_agents::NoHook;
use nsrl_envs::{SyncVectorEnv, VectorEnv};

fn zoo() -> TrpoConfig {
    TrpoConfig {
        n_envs: 2,
        n_steps: 512,
        batch_size: 512,
        n_critic_updates: 20,
        cg_damping: 1e-3,
        gae_lambda: 0.98,
        gamma: 0.99,
        learning_rate: 1e-3,
        ..TrpoConfig::sb3()
    }
}

fn train(seed: u64, steps: u64) -> f64 {
    let cfg = zoo();
    let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, seed).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut trpo = Trpo::new(cfg, &o, &a, seed).unwrap();
    let t0 = std::time::Instant::now();
    let (mut rets, mut accepted, mut updates) = (Vec::new(), 0, 0);
    while trpo.env_steps() < steps {
        let r = trpo.collect(&mut envs).unwrap();
        rets.extend(r.episodes.iter().map(|e| e.ret));
        trpo.update(&r, &mut NoHook).unwrap();
        updates += 1;
        accepted += trpo.last_policy_step().unwrap().accepted as usize;
    }
    let last: Vec<f64> = rets.iter().rev().take(10).cloned().collect();
    let mean = last.iter().sum::<f64>() / last.len() as f64;
    let first_475 = rets
        .windows(10)
        .position(|w| w.iter().sum::<f64>() / 10.0 >= 475.0);
    eprintln!(
        "seed {seed}: mean last 10 = {mean:.1}, {} episodes, {accepted}/{updates} steps accepted, \
         first 10-episode mean >= 475 at episode {first_475:?}, {:.1} s",
        rets.len(),
        t0.elapsed().as_secs_f64()
    );
    mean
}

#[test]
fn zoo_config_solves_cartpole_within_100k_steps() {
    nsrl_agents::single_threaded();
    let means: Vec<f64> = [0u64, 1].iter().map(|&s| train(s, 100_000)).collect();
    assert!(
        means.iter().all(|&m| m >= 195.0),
        "mean last-10 returns {means:?}; each must be >= 195"
    );
}
