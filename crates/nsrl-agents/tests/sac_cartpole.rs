//! Discrete SAC (Christodoulou 2019) learns CartPole-v1: the mean return of
//! the last 10 training episodes (stochastic policy) is at least 150 after
//! 20 000 env steps, on 2 seeds (a random policy scores ≈ 22).
//!
//! Settings: SB3's SAC defaults except batch 64, `learning_starts` 1000, a
//! `[64, 64]` ReLU network and `target_entropy_scale` 0.5 (H̄ = 0.5 · log 2
//! ≈ 0.35 nats). Christodoulou's 0.98 · log |A| is, with two actions, 98 %
//! of the largest entropy there is: the policy cannot sharpen without
//! falling below it, so α only grows (measured with 0.98: α = 1 → 204 in
//! 20 k steps, the critic loss → 2.6e4, last-10 returns 152 and 182, still
//! climbing towards collapse). With 0.5, α settles near 0.8 and the last-10
//! returns are 195.0 (seed 0) and 224.0 (seed 1) (seeds 2 and 3, not run
//! here: 215.6 and 269.8), 8–13 s for both seeds on two threads of this
//! 2-core machine (other builds running). Variants
//! tried at 0.5 (all plateau near 200–250 within 20 k steps, as a
//! stochastic policy with ≈ 0.35 nats of entropy does): batch 256
//! (207 / 186), lr 1e-3 (203 / 180), τ 0.01 (252 / 249); scale 0.2
//! (206 / 240).

use nsrl_agents::sac::{Sac, SacConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};

fn run(seed: u64) -> (Vec<f64>, f64) {
    let t = std::time::Instant::now();
    let cfg = SacConfig {
        batch_size: 64,
        learning_starts: 1000,
        hidden_sizes: vec![64, 64],
        target_entropy_scale: 0.5,
        ..SacConfig::sb3()
    };
    let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, seed).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut sac = Sac::new(cfg, &o, &a, seed).unwrap();
    let eps = sac.learn(&mut envs, 20_000).unwrap();
    (
        eps.iter().map(|e| e.ret).collect(),
        t.elapsed().as_secs_f64(),
    )
}

#[test]
fn discrete_sac_learns_cartpole_in_20k_steps() {
    nsrl_agents::single_threaded();
    let handles: Vec<_> = [0u64, 1]
        .into_iter()
        .map(|s| (s, std::thread::spawn(move || run(s))))
        .collect();
    for (seed, h) in handles {
        let (rets, secs) = h.join().unwrap();
        let first10 = rets[..10].iter().sum::<f64>() / 10.0;
        let last10 = rets[rets.len() - 10..].iter().sum::<f64>() / 10.0;
        eprintln!(
            "seed {seed}: {} episodes, first 10 {first10:.1}, last 10 {last10:.1} ({secs:.1} s)",
            rets.len()
        );
        assert!(
            last10 >= 150.0,
            "seed {seed}: mean of the last 10 episodes {last10:.1} < 150"
        );
    }
}
