//! PlaNet on nsrl's native pixel cartpole (dm_control's physics and
//! reward, rendered in Rust), from scratch, on one thread:
//!
//! ```sh
//! cargo run --release -p nsrl-agents --example planet_cartpole -- \
//!     [ENV_ID] [EPISODES] [PRESET] [SEED]
//! # defaults: dmc-cartpole-balance-32 30 quick 0
//! ```
//!
//! It first plays 5 episodes of uniformly random actions in a fresh copy of
//! the env (the random policy's return), then trains: PlaNet's seed
//! episodes, then per episode its model updates and one planned,
//! exploring episode; each line gives the episode's return (1000 env
//! steps, action repeat 8), the mean losses of the updates before it, and
//! the wall time. At the end: the mean return of the last 5 episodes
//! beside the random policy's.

use std::time::Instant;

use nsrl_agents::planet::{ActMode, Planet, PlanetConfig};
use nsrl_envs::{make, Action, Env};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_return(env: &mut dyn Env, rng: &mut ChaCha8Rng, seed: u64) -> f64 {
    let (_, _) = env.reset(Some(seed)).expect("reset");
    let mut ret = 0.0;
    loop {
        let a: f32 = rng.random_range(-1.0..=1.0);
        // The same action repeat as PlaNet's cartpole (8).
        let mut done = false;
        for _ in 0..8 {
            let s = env.step(&Action::Continuous(vec![a])).expect("step");
            ret += s.reward;
            if s.terminated || s.truncated {
                done = true;
                break;
            }
        }
        if done {
            return ret;
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    nsrl_agents::single_threaded();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let id = args
        .first()
        .map_or("dmc-cartpole-balance-32", |s| s.as_str());
    let episodes: u64 = args.get(1).map_or(Ok(30), |s| s.parse())?;
    let cfg = PlanetConfig::preset(args.get(2).map_or("quick", |s| s.as_str()))?;
    let seed: u64 = args.get(3).map_or(Ok(0), |s| s.parse())?;

    let mut probe = make(id, seed + 1000)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1000);
    let random: Vec<f64> = (0..5)
        .map(|k| random_return(probe.as_mut(), &mut rng, seed + 1000 + k))
        .collect();
    let random_mean = random.iter().sum::<f64>() / random.len() as f64;
    println!("random policy: mean return {random_mean:.1} over 5 episodes {random:.1?}");

    let mut env = make(id, seed)?;
    let (o, a) = (env.observation_space().clone(), env.action_space().clone());
    let mut agent = Planet::new(cfg, &o, &a, seed)?;
    println!(
        "planet on {id}: {} parameters, seed {seed}",
        agent.model().num_params()
    );
    let t0 = Instant::now();
    let mut returns = Vec::new();
    for ep in 0..episodes {
        let st = agent.train_episode(env.as_mut())?;
        returns.push(st.ret);
        let l = st.losses.map_or(String::from("(seed episode)"), |l| {
            format!(
                "obs {:.1} reward {:.4} kl {:.2} |g| {:.1}",
                l.observation, l.reward, l.kl, l.grad_norm
            )
        });
        println!(
            "episode {ep:>3}: return {:>7.1}  {l}  [{:.0} s]",
            st.ret,
            t0.elapsed().as_secs_f64()
        );
    }
    let last = &returns[returns.len().saturating_sub(5)..];
    let mean = last.iter().sum::<f64>() / last.len().max(1) as f64;
    // The planner without exploration noise, on the trained model.
    let eval = agent.collect(env.as_mut(), ActMode::Plan)?;
    println!(
        "last 5 training episodes: mean return {mean:.1}; one noise-free episode {eval:.1}; random policy {random_mean:.1}; {:.0} s",
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
