//! Continuous actions learn (issue 3): PPO with a diagonal Gaussian policy
//! on Pendulum-v1. The first 20 episodes (near-random policy) average about
//! −1200 (measured: −1233 and −1202 for seeds 0 and 1, the usual figure for
//! a random Pendulum policy); after 60 k steps the mean of the last 20
//! episodes must exceed −700 on every seed (measured: −327 and −207).
//! Hyperparameters: the RL-Zoo's Pendulum PPO settings (4 envs, γ 0.9,
//! lr 1e-3, 10 epochs) without its observation/reward normalisation and
//! gSDE, and 256 steps per env per rollout.

mod common;

use nsrl_agents::{NoHook, PpoConfig};

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

#[test]
fn gaussian_ppo_improves_on_pendulum() {
    nsrl_agents::single_threaded();
    for seed in [0u64, 1] {
        let cfg = PpoConfig {
            n_envs: 4,
            n_steps: 256,
            batch_size: 64,
            n_epochs: 10,
            learning_rate: 1e-3,
            gamma: 0.9,
            gae_lambda: 0.95,
            ..PpoConfig::sb3()
        };
        let (mut ppo, mut envs) = common::ppo_on("pendulum", cfg, seed);
        let mut rets = Vec::new();
        while ppo.env_steps() < 60_000 {
            let r = ppo.collect(&mut envs).unwrap();
            rets.extend(r.episodes.iter().map(|e| e.ret));
            ppo.update(&r, &mut NoHook).unwrap();
        }
        let (first, last) = (mean(&rets[..20]), mean(&rets[rets.len() - 20..]));
        eprintln!("seed {seed}: first 20 {first:.1}, last 20 {last:.1}");
        assert!(
            first < -900.0,
            "seed {seed}: the start should be near random (≈ −1200), got {first}"
        );
        assert!(
            last > -700.0,
            "seed {seed}: mean of the last 20 episodes {last} <= −700"
        );
    }
}
