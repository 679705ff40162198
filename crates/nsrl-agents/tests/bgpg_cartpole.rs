//! BGPG learns CartPole-v1 at least as well as PPO at the same budget
//! (issue 12). Both run rl-baselines3-zoo's tuned PPO for CartPole-v1
//! (`hyperparams/ppo.yml`: 8 envs × 32 steps, minibatch 256, 20 epochs,
//! γ 0.98, λ 0.8, lr 1e-3, no entropy bonus; the zoo anneals lr and clip
//! linearly, nsrl keeps them constant) for 60 k steps (the zoo trains
//! 1e5) on the same seeds; BGPG adds its W₁ trust region (β = 0.5, SPEC's
//! Φ) on top. Score per seed: the mean return of the last 20 episodes.

use nsrl_agents::bgpg::{Bgpg, BgpgConfig};
use nsrl_agents::learner::Learner;
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};

fn zoo() -> PpoConfig {
    let mut c = PpoConfig::preset("sb3").unwrap();
    c.n_envs = 8;
    c.n_steps = 32;
    c.batch_size = 256;
    c.n_epochs = 20;
    c.gamma = 0.98;
    c.gae_lambda = 0.8;
    c.learning_rate = 1e-3;
    c.ent_coef = 0.0;
    c
}

fn train(bgpg: bool, seed: u64, steps: u64) -> f64 {
    let cfg = zoo();
    let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, seed).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut l: Box<dyn Learner> = if bgpg {
        Box::new(Bgpg::new(cfg, BgpgConfig::default(), &o, &a, seed).unwrap())
    } else {
        Box::new(Ppo::new(cfg, &o, &a, seed).unwrap())
    };
    let mut rets = Vec::new();
    while l.env_steps() < steps {
        let r = l.collect(&mut envs).unwrap();
        rets.extend(r.episodes.iter().map(|e| e.ret));
        l.update(&r, &mut NoHook).unwrap();
    }
    let tail = &rets[rets.len().saturating_sub(20)..];
    tail.iter().sum::<f64>() / tail.len() as f64
}

#[test]
fn bgpg_reaches_ppos_return_on_cartpole() {
    nsrl_agents::single_threaded();
    let mut diffs = Vec::new();
    for seed in [0, 1] {
        let (p, b) = (train(false, seed, 60_000), train(true, seed, 60_000));
        eprintln!("seed {seed}: ppo {p:.1}, bgpg {b:.1}");
        diffs.push((p, b));
    }
    let mean = |f: fn(&(f64, f64)) -> f64| diffs.iter().map(f).sum::<f64>() / 2.0;
    let (p, b) = (mean(|d| d.0), mean(|d| d.1));
    assert!(b >= p, "bgpg {b:.1} below ppo {p:.1}");
}
