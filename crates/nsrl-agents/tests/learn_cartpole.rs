//! PPO with the `sb3` preset solves CartPole-v1 (issue 3): mean return of
//! the last 20 episodes >= 475 within 100 k steps. Target from the issue
//! (SB3 itself reaches 500 there on this machine). Measured with this
//! preset: all of seeds 0–4 reach 500, first crossing 475 after 28–39 k
//! steps.

mod common;

use nsrl_agents::{NoHook, PpoConfig};

fn train(seed: u64, steps: u64) -> (f64, Vec<f64>) {
    let (mut ppo, mut envs) = common::ppo_on("cartpole", PpoConfig::sb3(), seed);
    let mut rets = Vec::new();
    let t0 = std::time::Instant::now();
    while ppo.env_steps() < steps {
        let r = ppo.collect(&mut envs).unwrap();
        rets.extend(r.episodes.iter().map(|e| e.ret));
        ppo.update(&r, &mut NoHook).unwrap();
    }
    let last: Vec<f64> = rets.iter().rev().take(20).cloned().collect();
    let mean = last.iter().sum::<f64>() / last.len() as f64;
    eprintln!(
        "seed {seed}: mean last 20 = {mean:.1}, {} episodes, {:.1} s",
        rets.len(),
        t0.elapsed().as_secs_f64()
    );
    (mean, rets)
}

#[test]
fn sb3_preset_solves_cartpole_within_100k_steps() {
    nsrl_agents::single_threaded();
    let seeds = [0u64, 1, 2];
    let solved = seeds
        .iter()
        .filter(|&&s| train(s, 100_000).0 >= 475.0)
        .count();
    assert_eq!(
        solved,
        seeds.len(),
        "every seed of {seeds:?} must reach a mean last-20 return >= 475"
    );
}
