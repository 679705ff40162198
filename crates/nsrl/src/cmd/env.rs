//! `nsrl env list`, `nsrl env replay` and `nsrl bench env`.
//!
//! `replay` prints one JSON object per step,
//! `{"t":…,"obs":[…],"reward":…,"terminated":…,"truncated":…,"stage":…}`,
//! where `t` is the number of steps taken before this one (0 for the first
//! action, counted across autoresets) and `stage` the hidden stage that
//! produced the step. Every user error (unknown id, unknown or out-of-range
//! parameter, malformed state or actions file, action outside the space)
//! comes back as an `Err` naming the cause and the allowed values.
//!
//! `bench env` prints one JSON line per environment: steps per second of one
//! environment (`single_steps_per_s`) and of a `SyncVectorEnv`
//! (`vector_steps_per_s`, `vector_num_envs` copies), each also per second of
//! this thread's CPU time (`*_per_cpu_s`, which does not depend on how busy a
//! shared machine is), and the process's peak resident memory. Actions are
//! drawn from the action space in advance, so the figures time the
//! environment and its wrappers only.

use std::collections::BTreeMap;
use std::io::BufRead;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use nsrl_envs::{registry, Action, Env, EnvInfo, EnvOverrides, Space, SyncVectorEnv, VectorEnv};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Environment commands.
#[derive(Subcommand, Debug)]
pub enum EnvCmd {
    /// List every environment id with its spaces and hidden parameters.
    List(ListArgs),
    /// Reset an environment and apply a file of actions, printing one JSON
    /// line per step.
    Replay(ReplayArgs),
}

/// `nsrl env list` arguments.
#[derive(Args, Debug)]
pub struct ListArgs {
    /// Print the list as one JSON array instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `nsrl env replay` arguments.
#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// Environment id (see `nsrl env list`).
    #[arg(long)]
    pub env: String,
    /// Seed of the reset.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Hidden parameters to set, `name=value,name=value`.
    #[arg(long)]
    pub params: Option<String>,
    /// Exact physical state to start from, comma-separated (e.g. CartPole:
    /// x,x_dot,theta,theta_dot).
    #[arg(long, allow_hyphen_values = true)]
    pub state: Option<String>,
    /// File of actions, one per line (an integer, or comma-separated
    /// floats); `-` reads standard input. Blank lines and lines starting
    /// with `#` are skipped.
    #[arg(long)]
    pub actions: std::path::PathBuf,
    /// Keep going after an episode ends (reset with the continuing RNG
    /// stream) instead of stopping.
    #[arg(long)]
    pub autoreset: bool,
}

/// `nsrl bench env` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Environment id, or `all` for every native id.
    #[arg(long, default_value = "cartpole")]
    pub env: String,
    /// Environment steps per measurement.
    #[arg(long, default_value_t = 2_000_000)]
    pub steps: u64,
    /// Sub-environments of the vectorized measurement.
    #[arg(long, default_value_t = 8)]
    pub num_envs: usize,
}

/// Runs an environment command.
pub fn run(c: EnvCmd) -> anyhow::Result<()> {
    match c {
        EnvCmd::List(a) => list(a),
        EnvCmd::Replay(a) => replay(a),
    }
}

fn list(a: ListArgs) -> anyhow::Result<()> {
    let infos: Vec<EnvInfo> = registry::list()
        .into_iter()
        .map(|mut info| {
            // Bridged presets are made (a worker started) to learn their spaces.
            if info.bridged {
                if let Ok(env) = registry::make(&info.id, 0) {
                    info.observation_space = Some(env.observation_space().clone());
                    info.action_space = Some(env.action_space().clone());
                    info.hidden_params = env.hidden_params();
                    info.max_episode_steps = env.max_episode_steps();
                }
            }
            info
        })
        .collect();
    let mut out = super::Out::new();
    if a.json {
        out.line(format_args!("{}", serde_json::to_string_pretty(&infos)?));
        return Ok(());
    }
    for i in &infos {
        out.line(format_args!("{}  {}", i.id, i.description));
        let sp = |s: &Option<Space>| {
            s.as_ref()
                .map_or("(unknown until made)".to_string(), describe_space)
        };
        out.line(format_args!(
            "    observation: {}",
            sp(&i.observation_space)
        ));
        out.line(format_args!("    action:      {}", sp(&i.action_space)));
        if let Some(m) = i.max_episode_steps {
            out.line(format_args!("    time limit:  {m} steps"));
        }
        let params: Vec<String> = i
            .hidden_params
            .iter()
            .map(|p| format!("{}={} [{}, {}]", p.name, p.value, p.min, p.max))
            .collect();
        out.line(format_args!(
            "    hidden:      {}",
            if params.is_empty() {
                "(none)".to_string()
            } else {
                params.join(", ")
            }
        ));
        if let Some(s) = &i.schedule {
            let stages: Vec<String> = s
                .stages
                .iter()
                .map(|st| {
                    let kv: Vec<String> =
                        st.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
                    format!("({})", kv.join(" "))
                })
                .collect();
            out.line(format_args!(
                "    schedule:    {} stages, change points {:?} ({}){}",
                s.stages.len(),
                s.change_points,
                s.unit,
                s.total.map_or(String::new(), |t| format!(", total {t}"))
            ));
            out.line(format_args!("    stages:      {}", stages.join(" -> ")));
        }
    }
    Ok(())
}

/// A space with its per-element bounds, e.g. `Box(low [-4.8, -inf], high [4.8, inf])`.
fn describe_space(s: &Space) -> String {
    match s {
        Space::Box { low, high, shape } if low.len() <= 8 => {
            let f = |v: &[f32]| {
                v.iter()
                    .map(|x| format!("{x}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            format!("Box(low [{}], high [{}], shape {shape:?})", f(low), f(high))
        }
        other => other.describe(),
    }
}

/// Parses `name=value,name=value`.
fn parse_params(s: &str) -> anyhow::Result<BTreeMap<String, f64>> {
    let mut out = BTreeMap::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (k, v) = part
            .split_once('=')
            .with_context(|| format!("--params: '{part}' is not of the form name=value"))?;
        let v: f64 = v
            .trim()
            .parse()
            .ok()
            .filter(|x: &f64| x.is_finite())
            .with_context(|| {
                format!(
                    "--params: value of '{}' ('{}') is not a finite number",
                    k.trim(),
                    v.trim()
                )
            })?;
        out.insert(k.trim().to_string(), v);
    }
    Ok(out)
}

fn parse_floats(s: &str) -> Result<Vec<f64>, String> {
    s.split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{}' is not a number", x.trim()))
        })
        .collect()
}

/// Parses one action line for `space`.
fn parse_action(line: &str, space: &Space) -> Result<Action, String> {
    match space {
        Space::Discrete { .. } => line.parse::<i64>().map(Action::Discrete).map_err(|_| {
            format!(
                "'{line}' is not an integer action (the action space is {})",
                space.describe()
            )
        }),
        Space::Box { low, .. } => {
            let v = parse_floats(line)
                .map_err(|e| format!("{e} (the action space is {})", space.describe()))?;
            if v.len() != low.len() {
                return Err(format!(
                    "expected {} comma-separated floats for {}, got {}",
                    low.len(),
                    space.describe(),
                    v.len()
                ));
            }
            Ok(Action::Continuous(
                v.into_iter().map(|x| x as f32).collect(),
            ))
        }
        Space::MultiDiscrete { nvec } => {
            let v: Result<Vec<u64>, _> = line.split(',').map(|x| x.trim().parse::<u64>()).collect();
            match v {
                Ok(v) if v.len() == nvec.len() => Ok(Action::MultiDiscrete(v)),
                _ => Err(format!(
                    "'{line}' is not {} comma-separated non-negative integers ({})",
                    nvec.len(),
                    space.describe()
                )),
            }
        }
    }
}

/// Reads and checks every action before anything is stepped.
fn read_actions(path: &std::path::Path, space: &Space) -> anyhow::Result<Vec<Action>> {
    let shown = path.display();
    let reader: Box<dyn BufRead> = if path.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        let f = std::fs::File::open(path)
            .with_context(|| format!("cannot open actions file '{shown}'"))?;
        Box::new(std::io::BufReader::new(f))
    };
    let mut out = Vec::new();
    for (i, line) in reader.lines().enumerate() {
        let line =
            line.with_context(|| format!("actions file '{shown}' line {}: cannot read", i + 1))?;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let a = parse_action(line, space)
            .map_err(|e| anyhow::anyhow!("actions file '{shown}' line {}: {e}", i + 1))?;
        if !space.contains(&a) {
            bail!(
                "actions file '{shown}' line {}: action '{line}' is outside the action space {}",
                i + 1,
                describe_space(space)
            );
        }
        out.push(a);
    }
    Ok(out)
}

fn replay(a: ReplayArgs) -> anyhow::Result<()> {
    let params = match &a.params {
        Some(p) => parse_params(p)?,
        None => BTreeMap::new(),
    };
    let ov = EnvOverrides {
        params,
        ..Default::default()
    };
    let mut env = registry::make_with(&a.env, a.seed, &ov)?;
    let actions = read_actions(&a.actions, env.action_space())?;
    env.reset(Some(a.seed))?;
    if let Some(s) = &a.state {
        let state = parse_floats(s).map_err(|e| anyhow::anyhow!("--state: {e}"))?;
        env.set_state(&state)?;
    }
    let mut out = super::Out::new();
    for (t, action) in actions.iter().enumerate() {
        let s = env.step(action)?;
        let line = serde_json::json!({
            "t": t,
            "obs": s.obs,
            "reward": s.reward,
            "terminated": s.terminated,
            "truncated": s.truncated,
            "stage": s.info.stage,
        });
        out.line(line);
        if s.terminated || s.truncated {
            if !a.autoreset {
                break;
            }
            env.reset(None)?;
        }
    }
    out.finish();
    Ok(())
}

/// CPU time this thread has run, in seconds (Linux `schedstat`, ns
/// resolution), or `None` where unavailable. The machine is shared, so
/// steps per CPU-second is the figure that does not depend on the load.
fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Peak resident memory of this process in KiB (Linux `VmHWM`), or `None`.
fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// `(steps per wall-clock second, steps per CPU second)` of `f`.
fn timed(steps: u64, f: impl FnOnce() -> anyhow::Result<()>) -> anyhow::Result<(f64, Option<f64>)> {
    let c0 = thread_cpu_s();
    let t0 = Instant::now();
    f()?;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, thread_cpu_s()) {
        (Some(a), Some(b)) if b > a => Some(steps as f64 / (b - a)),
        _ => None,
    };
    Ok((steps as f64 / wall, cpu))
}

/// Steps per second of one environment and of a `SyncVectorEnv`.
fn bench_one(id: &str, steps: u64, num_envs: usize) -> anyhow::Result<serde_json::Value> {
    let mut env = registry::make(id, 0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // Pre-drawn actions, so the timing is the environment's, not the sampler's.
    let actions: Vec<Action> = (0..4096)
        .map(|_| env.action_space().sample(&mut rng))
        .collect();
    env.reset(Some(0))?;
    let mut episodes = 0u64;
    let (single, single_cpu) = timed(steps, || {
        for i in 0..steps as usize {
            let s = env.step(&actions[i % actions.len()])?;
            if s.terminated || s.truncated {
                env.reset(None)?;
                episodes += 1;
            }
        }
        Ok(())
    })?;

    let mut venv = SyncVectorEnv::make(id, num_envs, 0)?;
    venv.reset(Some(0))?;
    let batches: Vec<Vec<Action>> = (0..64)
        .map(|_| {
            (0..num_envs)
                .map(|_| venv.single_action_space().sample(&mut rng))
                .collect()
        })
        .collect();
    let rounds = (steps / num_envs as u64).max(1);
    let (vector, vector_cpu) = timed(rounds * num_envs as u64, || {
        for i in 0..rounds as usize {
            venv.step(&batches[i % batches.len()])?;
        }
        Ok(())
    })?;
    Ok(serde_json::json!({
        "env": id,
        "steps": steps,
        "episodes": episodes,
        "single_steps_per_s": single.round(),
        "single_steps_per_cpu_s": single_cpu.map(f64::round),
        "vector_num_envs": num_envs,
        "vector_steps_per_s": vector.round(),
        "vector_steps_per_cpu_s": vector_cpu.map(f64::round),
        "peak_rss_kib": peak_rss_kib(),
    }))
}

/// Most env steps per measurement of `nsrl bench env` (about a minute of a
/// native env at its speed here).
const MAX_BENCH_STEPS: u64 = 1_000_000_000;
/// Most sub-environments of its vectorized measurement.
const MAX_BENCH_ENVS: usize = 4096;

/// Runs the environment benchmark (one JSON line per environment).
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    if !(1..=MAX_BENCH_STEPS).contains(&a.steps) {
        bail!("--steps must be in 1..={MAX_BENCH_STEPS}, got {}", a.steps);
    }
    if !(1..=MAX_BENCH_ENVS).contains(&a.num_envs) {
        bail!(
            "--num-envs must be in 1..={MAX_BENCH_ENVS}, got {}",
            a.num_envs
        );
    }
    let ids: Vec<String> = if a.env == "all" {
        registry::NATIVE_IDS
            .iter()
            .map(|(id, _)| id.to_string())
            .collect()
    } else {
        vec![a.env.clone()]
    };
    for id in ids {
        // Gymnasium-bridged ids (gym:..., bridged presets): the bridge's own
        // benchmark, against the pure Python loop (issue 6).
        if let Some(r) = nsrl_envs::gym::bench(&id, a.steps, a.num_envs)? {
            super::emit(serde_json::to_string(&r)?);
            continue;
        }
        super::emit(bench_one(&id, a.steps, a.num_envs)?);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_and_actions_parse_or_name_the_problem() {
        let p = parse_params("gravity=20, masspole=10").unwrap();
        assert_eq!(p["gravity"], 20.0);
        assert!(parse_params("gravity")
            .unwrap_err()
            .to_string()
            .contains("name=value"));
        assert!(parse_params("gravity=x").is_err());
        let d = Space::discrete(2);
        assert_eq!(parse_action("1", &d).unwrap(), Action::Discrete(1));
        assert!(parse_action("1.5", &d)
            .unwrap_err()
            .contains("not an integer"));
        let b = Space::box1(vec![-1.0], vec![1.0]);
        assert_eq!(
            parse_action("0.5", &b).unwrap(),
            Action::Continuous(vec![0.5])
        );
        assert!(parse_action("0.5,1", &b)
            .unwrap_err()
            .contains("expected 1"));
    }
}
