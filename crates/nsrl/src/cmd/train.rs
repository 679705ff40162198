//! `nsrl train` (train a learner, with a run folder, checkpoints and
//! `--resume`) and `nsrl bench ppo` (PPO training speed on CartPole).
//!
//! The engine is [`nsrl_agents::trainer::Trainer`]; this module parses the
//! flags, resolves the config (preset → `--config` file → flags), draws the
//! progress bar on stderr and prints where the run went.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use nsrl_agents::ppo::PRESETS;
use nsrl_agents::trainer::{TrainSpec, Trainer, ALGOS};
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};

/// `nsrl train` arguments.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Environment id (see `nsrl env list`).
    #[arg(long)]
    pub env: Option<String>,
    /// Learner: ppo.
    #[arg(long)]
    pub algo: Option<String>,
    /// Hyperparameter preset: sb3, cleanrl or thesis (default sb3).
    #[arg(long)]
    pub preset: Option<String>,
    /// TOML file with any fields of a run's config.toml (overrides the preset).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed (default 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Budget in env steps (default 100000).
    #[arg(long, conflicts_with = "episodes")]
    pub steps: Option<u64>,
    /// Budget in episodes.
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Run folder (default runs/{env}__{algo}__{seed}__{unix time}).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder from its last checkpoint.
    #[arg(long, conflicts_with_all = ["env", "algo", "preset", "config", "seed", "steps", "episodes", "out"])]
    pub resume: Option<PathBuf>,
}

/// `nsrl bench ppo` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Env steps timed per preset.
    #[arg(long, default_value_t = 20480)]
    pub steps: u64,
    /// Presets to time (comma-separated).
    #[arg(long, default_value = "sb3,cleanrl")]
    pub presets: String,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn resolve(a: &TrainArgs) -> anyhow::Result<TrainSpec> {
    if let Some(algo) = &a.algo {
        if !ALGOS.contains(&algo.as_str()) {
            anyhow::bail!("unknown algo '{algo}'; allowed: {}", ALGOS.join(", "));
        }
    }
    if let Some(p) = &a.preset {
        if !PRESETS.contains(&p.as_str()) {
            anyhow::bail!("unknown preset '{p}'; allowed: {}", PRESETS.join(", "));
        }
    }
    let file = match &a.config {
        Some(p) => Some(
            std::fs::read_to_string(p).with_context(|| format!("cannot read --config {}", p.display()))?,
        ),
        None => None,
    };
    let spec = TrainSpec::resolve(a.preset.as_deref(), file.as_deref(), |s| {
        if let Some(e) = &a.env {
            s.env = e.clone();
        }
        if let Some(al) = &a.algo {
            s.algo = al.clone();
        }
        if let Some(seed) = a.seed {
            s.seed = seed;
        }
        if let Some(n) = a.steps {
            s.steps = n;
            s.episodes = 0;
        }
        if let Some(n) = a.episodes {
            s.episodes = n;
            s.steps = 0;
        }
    })
    .map_err(|e| match &a.config {
        Some(p) => anyhow::anyhow!("{}: {e}", p.display()),
        None => anyhow::anyhow!("{e}"),
    })?;
    if a.env.is_none() && file.as_deref().is_none_or(|f| !f.contains("env")) {
        anyhow::bail!("--env is required (or --resume DIR); e.g. --env cartpole (see `nsrl env list`)");
    }
    Ok(spec)
}

/// Runs training.
pub fn run(a: TrainArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    let mut trainer = match &a.resume {
        Some(dir) => Trainer::resume(dir)?,
        None => {
            let spec = resolve(&a)?;
            let dir = a.out.clone().unwrap_or_else(|| {
                let t = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_secs())
                    .unwrap_or(0);
                PathBuf::from("runs").join(format!("{}__{}__{}__{t}", spec.env, spec.algo, spec.seed))
            });
            Trainer::create(spec, &dir)?
        }
    };
    let spec = trainer.spec().clone();
    let (len, unit) = if spec.steps > 0 { (spec.steps, "steps") } else { (spec.episodes, "episodes") };
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {prefix} {msg} [{elapsed_precise}]")
            .expect("a valid template"),
    );
    bar.set_prefix(unit);
    let session_start = Instant::now();
    let steps_at_start = trainer.ppo().env_steps();
    while !trainer.done() {
        trainer.step()?;
        let ppo = trainer.ppo();
        bar.set_position(if spec.steps > 0 { ppo.env_steps() } else { ppo.episodes() }.min(len));
        let sps = (ppo.env_steps() - steps_at_start) as f64 / session_start.elapsed().as_secs_f64().max(1e-9);
        let recent = trainer
            .mean_return_last_20()
            .map_or("-".to_string(), |r| format!("{r:.1}"));
        bar.set_message(format!(
            "| {} steps, {} episodes, return(last 20) {recent}, {sps:.0} steps/s",
            ppo.env_steps(),
            ppo.episodes()
        ));
    }
    bar.finish_and_clear();
    let dir = trainer.dir().to_path_buf();
    let s = trainer.finish()?;
    println!(
        "{}: {} steps, {} episodes, mean return (last 20) {}, {:.0} steps/s, {:.1} s",
        dir.display(),
        s.env_steps,
        s.episodes,
        s.mean_return_last_20.map_or("-".to_string(), |r| format!("{r:.1}")),
        s.steps_per_s,
        s.wall_s
    );
    Ok(())
}

/// Runs the PPO benchmark: trains each preset on CartPole for `--steps`
/// env steps and prints one JSON object per preset (steps/s, and the time
/// spent collecting versus updating).
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    if a.steps == 0 {
        anyhow::bail!("--steps must be >= 1, got 0");
    }
    for name in a.presets.split(',').map(str::trim) {
        let cfg = PpoConfig::preset(name)?;
        let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, a.seed)?;
        let (o, act) = (envs.single_observation_space().clone(), envs.single_action_space().clone());
        let mut ppo = Ppo::new(cfg.clone(), &o, &act, a.seed)?;
        ppo.set_lr_horizon(nsrl_agents::ppo::LrHorizon::Steps(a.steps));
        let (mut collect_s, mut update_s, mut mb_steps) = (0.0, 0.0, 0usize);
        let t0 = Instant::now();
        while ppo.env_steps() < a.steps {
            let t = Instant::now();
            let r = ppo.collect(&mut envs)?;
            collect_s += t.elapsed().as_secs_f64();
            let t = Instant::now();
            mb_steps += ppo.update(&r, &mut NoHook)?.minibatch_steps;
            update_s += t.elapsed().as_secs_f64();
        }
        let wall = t0.elapsed().as_secs_f64();
        let out = serde_json::json!({
            "bench": "ppo",
            "env": "cartpole",
            "preset": name,
            "n_envs": cfg.n_envs,
            "env_steps": ppo.env_steps(),
            "wall_s": wall,
            "steps_per_s": ppo.env_steps() as f64 / wall,
            "collect_s": collect_s,
            "update_s": update_s,
            "minibatch_updates": mb_steps,
            "us_per_minibatch_update": update_s * 1e6 / mb_steps.max(1) as f64,
            "us_per_env_step_collect": collect_s * 1e6 / ppo.env_steps() as f64,
            "threads": std::env::var("RAYON_NUM_THREADS").unwrap_or_default(),
        });
        println!("{out}");
    }
    Ok(())
}
