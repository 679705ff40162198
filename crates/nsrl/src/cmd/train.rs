//! `nsrl train` (train a learner, with a run folder, checkpoints and
//! `--resume`) and `nsrl bench ppo` (PPO training speed on CartPole).
//!
//! The engine is [`nsrl_methods::train::Trainer`]; this module parses the
//! flags, resolves the config (preset → `--config` file → flags), draws the
//! progress bar on stderr and prints where the run went.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use nsrl_agents::ppo::{GradEngine, PRESETS};
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};
use nsrl_methods::train::{TrainSpec, Trainer, ALGOS};

/// `nsrl train` arguments.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Environment id (see `nsrl env list`).
    #[arg(long)]
    pub env: Option<String>,
    /// Learner: ppo, sac or planet (SAC's and PlaNet's hyperparameters: the
    /// `[sac]` and `[planet]` tables of --config; SB3's and PlaNet's defaults
    /// otherwise).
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
    /// Gradient engines to time (comma-separated: fused, candle).
    #[arg(long, default_value = "fused,candle")]
    pub engines: String,
    /// Conv PPO updates timed (0 skips the conv timing).
    #[arg(long, default_value_t = 5)]
    pub conv_iters: usize,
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
            std::fs::read_to_string(p)
                .with_context(|| format!("cannot read --config {}", p.display()))?,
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
    let file_has_env = file
        .as_deref()
        .and_then(|f| f.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("env"));
    if a.env.is_none() && !file_has_env {
        anyhow::bail!(
            "--env is required (or --resume DIR); e.g. --env cartpole (see `nsrl env list`)"
        );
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
                PathBuf::from("runs")
                    .join(format!("{}__{}__{}__{t}", spec.env, spec.algo, spec.seed))
            });
            Trainer::create(spec, &dir)?
        }
    };
    let spec = trainer.spec().clone();
    let (len, unit) = if spec.steps > 0 {
        (spec.steps, "steps")
    } else {
        (spec.episodes, "episodes")
    };
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {prefix} {msg} [{elapsed_precise}]")
            .expect("a valid template"),
    );
    bar.set_prefix(unit);
    let session_start = Instant::now();
    let steps_at_start = trainer.env_steps();
    while !trainer.done() {
        trainer.step()?;
        let (env_steps, episodes) = (trainer.env_steps(), trainer.episodes());
        bar.set_position(if spec.steps > 0 { env_steps } else { episodes }.min(len));
        let sps =
            (env_steps - steps_at_start) as f64 / session_start.elapsed().as_secs_f64().max(1e-9);
        let recent = trainer
            .mean_return_last_20()
            .map_or("-".to_string(), |r| format!("{r:.1}"));
        bar.set_message(format!(
            "| {env_steps} steps, {episodes} episodes, return(last 20) {recent}, {sps:.0} steps/s"
        ));
    }
    bar.finish_and_clear();
    let dir = trainer.dir().to_path_buf();
    let last20 = trainer.mean_return_last_20();
    let s = trainer.finish()?;
    super::emit(format_args!(
        "{}: {} steps, {} episodes, mean return (last 20) {}, {:.0} steps/s, {:.1} s",
        dir.display(),
        s.env_steps,
        s.episodes,
        last20.map_or("-".to_string(), |r| format!("{r:.1}")),
        s.steps_per_s,
        s.wall_s
    ));
    if spec.episodes > 0 && s.episodes > spec.episodes {
        super::emit(format_args!(
            "note: {} episodes were asked for; the budget is checked after each rollout of {} steps, so the last one finished {} more (all logged)",
            spec.episodes,
            spec.ppo.n_steps * spec.ppo.n_envs,
            s.episodes - spec.episodes
        ));
    }
    Ok(())
}

/// Runs the PPO benchmark: trains each preset on CartPole for `--steps`
/// env steps with each gradient engine and prints one JSON object per run
/// (steps/s, and the time spent collecting versus updating), then times a
/// conv-policy PPO update.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    if !(1..=1_000_000_000).contains(&a.steps) {
        anyhow::bail!("--steps must be in 1..=1000000000, got {}", a.steps);
    }
    for name in a.presets.split(',').map(str::trim) {
        for engine in a.engines.split(',').map(str::trim) {
            let grad_engine = match engine {
                "fused" => GradEngine::Fused,
                "candle" => GradEngine::Candle,
                other => anyhow::bail!("unknown engine '{other}'; allowed: fused, candle"),
            };
            let cfg = PpoConfig {
                grad_engine,
                ..PpoConfig::preset(name)?
            };
            super::emit(format_args!(
                "{}",
                bench_preset(name, engine, cfg, a.steps, a.seed)?
            ));
        }
    }
    if a.conv_iters > 0 {
        let ms = conv_update_ms(a.conv_iters)?;
        let out = serde_json::json!({
            "bench": "ppo-conv-update",
            "net": "ThesisEncoder 4 x (conv 3x3, 16 maps, stride 2, ReLU) + linear 64, input 1x64x80, actor (3 actions) and critic heads",
            "batch": 64,
            "ms_per_update": ms,
            "pytorch_ms_reference": 20.0,
            "threads": std::env::var("RAYON_NUM_THREADS").unwrap_or_default(),
        });
        super::emit(out);
    }
    Ok(())
}

/// Trains one preset for `steps` env steps; the JSON line with its speed.
fn bench_preset(
    name: &str,
    engine: &str,
    cfg: PpoConfig,
    steps: u64,
    seed: u64,
) -> anyhow::Result<serde_json::Value> {
    let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, seed)?;
    let (o, act) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut ppo = Ppo::new(cfg.clone(), &o, &act, seed)?;
    ppo.set_lr_horizon(nsrl_agents::ppo::LrHorizon::Steps(steps));
    let (mut collect_s, mut update_s, mut mb_steps) = (0.0, 0.0, 0usize);
    let t0 = Instant::now();
    while ppo.env_steps() < steps {
        let t = Instant::now();
        let r = ppo.collect(&mut envs)?;
        collect_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        mb_steps += ppo.update(&r, &mut NoHook)?.minibatch_steps;
        update_s += t.elapsed().as_secs_f64();
    }
    let wall = t0.elapsed().as_secs_f64();
    Ok(serde_json::json!({
        "bench": "ppo",
        "env": "cartpole",
        "preset": name,
        "engine": engine,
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
    }))
}

/// Milliseconds per PPO update step of a conv policy on a batch of 64
/// images: the thesis's encoder (`nsrl_agents::conv::ThesisEncoder`), a
/// categorical actor head and a value head, the clipped-surrogate and value
/// losses, backward, and an Adam step (candle-nn's AdamW without decay).
fn conv_update_ms(iters: usize) -> anyhow::Result<f64> {
    use candle_core::{DType, Device, Module, Tensor, D};
    use candle_nn::{Optimizer, VarBuilder, VarMap};
    let dev = Device::Cpu;
    let map = VarMap::new();
    let vb = VarBuilder::from_varmap(&map, DType::F32, &dev);
    let enc = nsrl_agents::conv::ThesisEncoder::new(vb.pp("enc"), (1, 64, 80), 64)?;
    let pi = candle_nn::linear(64, 3, vb.pp("pi"))?;
    let vf = candle_nn::linear(64, 1, vb.pp("vf"))?;
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let x: Vec<f32> = (0..64 * 64 * 80)
        .map(|_| rand::Rng::random::<f32>(&mut rng))
        .collect();
    let x = Tensor::from_vec(x, (64, 1, 64, 80), &dev)?;
    let acts = Tensor::from_vec((0..64u32).map(|i| i % 3).collect::<Vec<_>>(), (64, 1), &dev)?;
    let adv = Tensor::from_vec(
        (0..64).map(|i| (i as f32 / 32.0) - 1.0).collect::<Vec<_>>(),
        64,
        &dev,
    )?;
    let old_lp = Tensor::full(-(3f32.ln()), 64, &dev)?;
    let ret = Tensor::ones(64, DType::F32, &dev)?;
    let params = candle_nn::ParamsAdamW {
        lr: 3e-4,
        weight_decay: 0.0,
        ..Default::default()
    };
    let mut opt = candle_nn::AdamW::new(map.all_vars(), params)?;
    let mut step = || -> anyhow::Result<()> {
        let h = enc.forward(&x)?;
        let logp = candle_nn::ops::log_softmax(&pi.forward(&h)?, D::Minus1)?
            .gather(&acts, 1)?
            .squeeze(1)?;
        let ratio = (logp - &old_lp)?.exp()?;
        let s1 = (&ratio * &adv)?;
        let s2 = (ratio.clamp(0.8, 1.2)? * &adv)?;
        let v = vf.forward(&h)?.squeeze(1)?;
        let loss = (s1.minimum(&s2)?.mean_all()?.neg()? + ((v - &ret)?.sqr()?.mean_all()? * 0.5)?)?;
        opt.backward_step(&loss)?;
        Ok(())
    };
    step()?;
    let t0 = Instant::now();
    for _ in 0..iters {
        step()?;
    }
    Ok(t0.elapsed().as_secs_f64() * 1e3 / iters as f64)
}
