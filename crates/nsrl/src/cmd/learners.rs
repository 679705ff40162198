//! `nsrl bench learners`: the update cost of PPO, TRPO and BGPG at the same
//! batch (issue 12), on CartPole, one thread: each learner collects and
//! updates on `n_envs × n_steps` transitions for `--steps` env steps; the
//! JSON line per learner gives its milliseconds per collect and per update
//! and its update time over PPO's, timed in the same run.

use std::time::Instant;

use clap::Args;
use nsrl_agents::bgpg::{Bgpg, BgpgConfig};
use nsrl_agents::learner::Learner;
use nsrl_agents::trpo::{Trpo, TrpoConfig};
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};

/// `nsrl bench learners` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Env steps timed per learner.
    #[arg(long, default_value_t = 32768)]
    pub steps: u64,
    /// Envs stepped at once.
    #[arg(long, default_value_t = 8)]
    pub n_envs: usize,
    /// Steps per env per update (the batch is n_envs × n_steps).
    #[arg(long, default_value_t = 256)]
    pub n_steps: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Times the three learners.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    if !(1..=100_000_000).contains(&a.steps) {
        anyhow::bail!("--steps must be in 1..=100000000, got {}", a.steps);
    }
    if !(1..=256).contains(&a.n_envs) || !(8..=100_000).contains(&a.n_steps) {
        anyhow::bail!("--n-envs must be in 1..=256 and --n-steps in 8..=100000");
    }
    let ppo_cfg = PpoConfig {
        n_envs: a.n_envs,
        n_steps: a.n_steps,
        ..PpoConfig::preset("sb3")?
    };
    let trpo_cfg = TrpoConfig {
        n_envs: a.n_envs,
        n_steps: a.n_steps,
        ..TrpoConfig::sb3()
    };
    let probe = SyncVectorEnv::make("cartpole", 1, a.seed)?;
    let (o, act) = (
        probe.single_observation_space().clone(),
        probe.single_action_space().clone(),
    );
    let mut ppo_update_ms = None;
    for name in ["ppo", "trpo", "bgpg"] {
        let learner: Box<dyn Learner> = match name {
            "ppo" => Box::new(Ppo::new(ppo_cfg.clone(), &o, &act, a.seed)?),
            "trpo" => Box::new(Trpo::new(trpo_cfg.clone(), &o, &act, a.seed)?),
            _ => Box::new(Bgpg::new(
                ppo_cfg.clone(),
                BgpgConfig::default(),
                &o,
                &act,
                a.seed,
            )?),
        };
        let (collect_ms, update_ms, updates) = time(learner, &a)?;
        let base = *ppo_update_ms.get_or_insert(update_ms);
        super::emit(serde_json::json!({
            "bench": "learners",
            "env": "cartpole",
            "learner": name,
            "batch": a.n_envs * a.n_steps,
            "updates": updates,
            "ms_per_collect": collect_ms,
            "ms_per_update": update_ms,
            "update_time_x_ppo": update_ms / base,
            "threads": std::env::var("RAYON_NUM_THREADS").unwrap_or_default(),
        }));
    }
    Ok(())
}

/// Mean milliseconds per collect and per update, and the update count.
fn time(mut l: Box<dyn Learner>, a: &BenchArgs) -> anyhow::Result<(f64, f64, u64)> {
    let mut envs = SyncVectorEnv::make("cartpole", a.n_envs, a.seed)?;
    let (mut collect_s, mut update_s) = (0.0, 0.0);
    while l.env_steps() < a.steps {
        let t = Instant::now();
        let r = l.collect(&mut envs)?;
        collect_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        l.update(&r, &mut NoHook)?;
        update_s += t.elapsed().as_secs_f64();
    }
    let n = l.updates().max(1) as f64;
    Ok((collect_s * 1e3 / n, update_s * 1e3 / n, l.updates()))
}
