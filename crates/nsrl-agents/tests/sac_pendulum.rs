//! SAC solves Pendulum (issue 13): the mean return of the last 10 episodes
//! exceeds −250 within 20 000 env steps (100 episodes), on 2 seeds.
//!
//! Settings: [`SacConfig::pendulum`], the RL-Zoo's Pendulum-v1 SAC
//! (`hyperparams/sac.yml`: 20 k steps, `learning_rate: 1e-3`, the rest SB3's
//! defaults: batch 256, buffer 1e6, learning starts 100, τ 0.005, γ 0.99,
//! automatic α) with a `[64, 64]` ReLU network instead of `[256, 256]`, so
//! that one gradient step costs ~16× fewer multiply-adds. The two seeds run
//! on two threads. Measured (the run is deterministic, so these are the
//! numbers it prints): mean of the last 10 episodes −207.9 (seed 0) and
//! −133.2 (seed 1), first 10 about −1370 (random); seeds 2 and 3, not run
//! here, gave −152.0 and −166.2. Runtime: about 15 s of CPU per seed, 44 s
//! wall for the test on this 2-core machine with other builds running.

use nsrl_agents::sac::{Sac, SacConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};

fn run(seed: u64) -> (Vec<f64>, f64) {
    let t = std::time::Instant::now();
    let cfg = SacConfig::pendulum();
    let mut envs = SyncVectorEnv::make("pendulum", cfg.n_envs, seed).unwrap();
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
fn sac_solves_pendulum_in_20k_steps() {
    nsrl_agents::single_threaded();
    let handles: Vec<_> = [0u64, 1]
        .into_iter()
        .map(|s| (s, std::thread::spawn(move || run(s))))
        .collect();
    for (seed, h) in handles {
        let (rets, secs) = h.join().unwrap();
        assert_eq!(rets.len(), 100, "Pendulum episodes last 200 steps");
        let last10 = rets[rets.len() - 10..].iter().sum::<f64>() / 10.0;
        let first10 = rets[..10].iter().sum::<f64>() / 10.0;
        eprintln!("seed {seed}: first 10 {first10:.1}, last 10 {last10:.1} ({secs:.1} s)");
        assert!(
            last10 > -250.0,
            "seed {seed}: mean of the last 10 episodes {last10:.1} <= -250"
        );
    }
}

/// Where the time goes (ignored: a measurement, not a check): the cost of
/// one gradient step of [`SacConfig::pendulum`] (batch 256, `[64, 64]`)
/// against the rest of an env step (acting and stepping Pendulum).
#[test]
#[ignore]
fn sac_pendulum_step_timing() {
    nsrl_agents::single_threaded();
    let (mut sac, mut envs) = {
        let cfg = SacConfig {
            learning_starts: u64::MAX / 4,
            ..SacConfig::pendulum()
        };
        let envs = SyncVectorEnv::make("pendulum", 1, 0).unwrap();
        let (o, a) = (
            envs.single_observation_space().clone(),
            envs.single_action_space().clone(),
        );
        (Sac::new(cfg, &o, &a, 0).unwrap(), envs)
    };
    let t = std::time::Instant::now();
    sac.learn(&mut envs, 2000).unwrap();
    let env_us = t.elapsed().as_secs_f64() * 1e6 / 2000.0;
    let t = std::time::Instant::now();
    for _ in 0..2000 {
        sac.train_step().unwrap();
    }
    let grad_us = t.elapsed().as_secs_f64() * 1e6 / 2000.0;
    eprintln!("per env step (random actions, no training): {env_us:.1} us; per gradient step: {grad_us:.1} us");
}
