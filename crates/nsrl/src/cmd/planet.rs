//! `nsrl bench planet` (issue 13): the two costs of a PlaNet run, on one
//! thread: one world-model update (a batch of `batch_size` sequences of
//! `chunk_size` frames: encoder, RSSM filtering, decoder, reward model,
//! backward, gradient clip and Adam step) and one CEM plan (`optimisation_iters`
//! iterations of `candidates` sequences rolled `planning_horizon` steps
//! through the RSSM prior and the reward model), at a preset's sizes
//! (`planet`: PlaNet's, 3×64×64; `quick`: nsrl's quick budget).
//!
//! With `--torch` (default) it then times the same two operations in
//! PyTorch (`scripts/gen_planet_reference.py --bench`, one thread, float32)
//! with `NSRL_PYTHON` (default `python3`), and prints nsrl's time over
//! PyTorch's, both from this run, and the cost of a full training run
//! implied by the figures (updates and plans per episode times episodes).

use std::time::Instant;

use anyhow::Context;
use clap::Args;
use nsrl_agents::planet::{ActMode, Planet, PlanetConfig};
use nsrl_envs::{Action, Env, EnvError, Info, Space, Step};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `nsrl bench planet` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Sizes: `planet` (PlaNet's) or `quick`.
    #[arg(long, default_value = "planet")]
    pub config: String,
    /// Image side: 64 or 32.
    #[arg(long, default_value_t = 64)]
    pub size: usize,
    /// Timed repetitions of each operation (after one warm-up), 1 to 100.
    #[arg(long, default_value_t = 3)]
    pub iters: usize,
    /// Episodes of a full training run, for the implied cost (PlaNet's
    /// cartpole runs: 1000 episodes of 1000 env steps).
    #[arg(long, default_value_t = 1000)]
    pub episodes: u64,
    /// Also time PyTorch in the same run (needs torch).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub torch: bool,
}

/// Random frames, episodes of 1000 steps, a 1-d action (only the cost matters).
struct NoiseEnv {
    obs_space: Space,
    act_space: Space,
    rng: ChaCha8Rng,
    t: usize,
}

impl NoiseEnv {
    fn new(size: usize) -> Self {
        let n = size * size * 3;
        NoiseEnv {
            obs_space: Space::Box {
                low: vec![0.0; n],
                high: vec![1.0; n],
                shape: vec![size, size, 3],
            },
            act_space: Space::Box {
                low: vec![-1.0],
                high: vec![1.0],
                shape: vec![1],
            },
            rng: ChaCha8Rng::seed_from_u64(0),
            t: 0,
        }
    }

    fn frame(&mut self) -> Vec<f32> {
        let n = self.obs_space.flat_dim();
        (0..n).map(|_| self.rng.random::<f32>()).collect()
    }
}

impl Env for NoiseEnv {
    fn id(&self) -> &str {
        "noise"
    }
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }
    fn action_space(&self) -> &Space {
        &self.act_space
    }
    fn reset(&mut self, _seed: Option<u64>) -> Result<(Vec<f32>, Info), EnvError> {
        self.t = 0;
        Ok((self.frame(), Info::default()))
    }
    fn step(&mut self, _action: &Action) -> Result<Step, EnvError> {
        self.t += 1;
        Ok(Step {
            obs: self.frame(),
            reward: 0.0,
            terminated: false,
            truncated: self.t >= 1000,
            info: Info::default(),
        })
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the benchmark.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    if !(1..=100).contains(&a.iters) {
        anyhow::bail!("--iters must be in 1..=100, got {}", a.iters);
    }
    if a.size != 64 && a.size != 32 {
        anyhow::bail!("--size must be 64 or 32, got {}", a.size);
    }
    let cfg = PlanetConfig::preset(&a.config)?;
    let mut env = NoiseEnv::new(a.size);
    let mut agent = Planet::new(
        cfg.clone(),
        &env.obs_space.clone(),
        &env.act_space.clone(),
        0,
    )?;
    // One random episode: 1000 / action_repeat agent steps to sample from.
    agent.collect(&mut env, ActMode::Random)?;
    let mut update_ms = Vec::new();
    for k in 0..=a.iters {
        let t = Instant::now();
        agent
            .update()?
            .context("the replay holds no chunk (episode shorter than chunk_size)")?;
        if k > 0 {
            update_ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let obs = env.frame();
    agent.reset_filter()?;
    let mut plan_ms = Vec::new();
    for k in 0..=a.iters {
        let t = Instant::now();
        agent.act(&obs, ActMode::Plan)?;
        if k > 0 {
            plan_ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let (upd, plan) = (median(update_ms), median(plan_ms));
    let plans_per_episode = 1000 / cfg.action_repeat as u64;
    let run_hours = |u: f64, p: f64| {
        a.episodes as f64 * (cfg.updates_per_episode as f64 * u + plans_per_episode as f64 * p)
            / 3.6e6
    };
    let mut out = serde_json::json!({
        "config": a.config,
        "image": [3, a.size, a.size],
        "batch": cfg.batch_size,
        "chunk": cfg.chunk_size,
        "candidates": cfg.candidates,
        "iters": cfg.optimisation_iters,
        "horizon": cfg.planning_horizon,
        "params": agent.model().num_params(),
        "threads": 1,
        "nsrl_update_ms": upd,
        "nsrl_plan_ms": plan,
        "nsrl_run_hours": run_hours(upd, plan),
        "run_episodes": a.episodes,
    });
    if a.torch {
        let (size, iters) = (a.size.to_string(), a.iters.to_string());
        let t = super::bench::torch_timing(
            "gen_planet_reference.py",
            &["--config", &a.config, "--size", &size, "--iters", &iters],
        )?;
        let (tu, tp) = (
            t["update_ms"].as_f64().unwrap_or(f64::NAN),
            t["plan_ms"].as_f64().unwrap_or(f64::NAN),
        );
        out["torch"] = t;
        out["update_over_torch"] = (upd / tu).into();
        out["plan_over_torch"] = (plan / tp).into();
        out["torch_run_hours"] = run_hours(tu, tp).into();
    }
    println!("{out}");
    Ok(())
}
