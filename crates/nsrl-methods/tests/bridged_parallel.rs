//! The runner steps a bridged environment's sub-environments in parallel
//! worker processes ([`make_run_envs`]) with exactly the results of the
//! sequential copies ([`make_envs`]): the same observations, rewards,
//! episode ends and stages on every step, the stage switching at the same
//! episode counted over all sub-environments.
//!
//! Needs `python3` (or `$NSRL_PYTHON`) with Gymnasium; skipped (with a line
//! saying why) when Gymnasium is not importable.

mod common;
use common::python_has;
use std::path::PathBuf;

use nsrl_envs::vector::VectorEnv;
use nsrl_envs::Action;
use nsrl_methods::registry::Registry;
use nsrl_methods::run::progress::NoProgress;
use nsrl_methods::run::recorder::Recorder;
use nsrl_methods::run::{make_envs, make_run_envs, run_one};
use nsrl_methods::{ExperimentConfig, RunContext};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "nsrl-bridged-parallel-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Bridged CartPole (`env`) with a schedule over all sub-envs' episodes
/// (gravity 9.8 → 20 → 5 at episodes `cps`), nsrl's time limit of `limit`
/// steps on top of Gymnasium's, and a fixed pole length.
fn experiment(
    env: &str,
    limit: u64,
    cps: [u64; 2],
    episodes: u64,
    n_envs: usize,
) -> ExperimentConfig {
    let text = format!(
        r#"
name = "bridged-parallel"
env = "{env}"
episodes = {episodes}
seeds = 1
methods = ["ppo"]
[ppo]
n_envs = {n_envs}
n_steps = 32
batch_size = 32
n_epochs = 1
[env_overrides]
max_episode_steps = {limit}
params = {{ length = 0.7 }}
[env_overrides.schedule]
unit = "episodes"
stages = [{{ gravity = 9.8 }}, {{ gravity = 20.0 }}, {{ gravity = 5.0 }}]
change_points = [{}, {}]
"#,
        cps[0], cps[1]
    );
    ExperimentConfig::from_toml(&text).unwrap()
}

/// A fixed pseudo-random action sequence, so episodes end at different
/// steps in different sub-envs.
fn actions(t: u64, n: usize) -> Vec<Action> {
    (0..n as u64)
        .map(|i| {
            let x = (t * 7919 + i * 104_729).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 61;
            Action::Discrete((x & 1) as i64)
        })
        .collect()
}

#[test]
fn parallel_bridged_sub_envs_step_exactly_as_sequential_ones() {
    if !python_has("gymnasium") {
        return;
    }
    // nsrl's time limit of 30 (explicit resets after a truncation nsrl
    // makes), and Gymnasium's own limit of 5 steps: then every sub-env's
    // episode ends on the same step, the workers reset them, and a change
    // point falls between two sub-envs' resets of one step.
    let cases = [
        ("gym:CartPole-v1", 30, 30.0),
        ("gym:CartPole-v1?max_episode_steps=5", 1000, 5.0),
    ];
    for (n, (env, limit, longest)) in [2usize, 3, 4]
        .into_iter()
        .flat_map(|n| cases.map(|c| (n, c)))
    {
        let cfg = experiment(env, limit, [5, 13], 100, n);
        let mut seq = make_envs(&cfg, n, 11).unwrap();
        let (mut par, cps) = make_run_envs(&cfg, n, 11).unwrap();
        assert_eq!(cps, vec![5, 13]);
        assert_eq!(cps, seq.envs()[0].change_points());
        assert_eq!(
            seq.single_observation_space(),
            par.single_observation_space()
        );
        assert_eq!(seq.single_action_space(), par.single_action_space());
        assert_eq!(
            seq.reset(None).unwrap(),
            par.reset(None).unwrap(),
            "{env}, n = {n}"
        );
        assert_eq!(seq.stages(), par.stages());
        let (mut ends, mut switched) = (Vec::new(), false);
        for t in 0..400 {
            let a = actions(t, n);
            let s = seq.step(&a).unwrap();
            let p = par.step(&a).unwrap();
            assert_eq!(s, p, "{env}, n = {n}, step {t}");
            assert_eq!(seq.stages(), par.stages(), "{env}, n = {n}, step {t}");
            ends.extend(s.episode.iter().flatten().map(|e| (e.ret, e.stage)));
            switched |= s.episode.iter().flatten().any(|e| e.stage == 2);
        }
        assert!(switched, "{env}, n = {n}: the second change was reached");
        // Exactly the first 5 episodes started ran under stage 0 (n by the
        // reset, the rest autoresets), and 8 under stage 1.
        let under = |k| ends.iter().filter(|e| e.1 == k).count();
        assert_eq!((under(0), under(1)), (5, 8), "{env}, n = {n}: {ends:?}");
        assert!(ends.iter().all(|e| e.0 <= longest), "the time limit holds");
    }
}

#[test]
fn a_run_with_parallel_bridged_envs_logs_what_sequential_envs_give() {
    if !python_has("gymnasium") {
        return;
    }
    let cfg = experiment("gym:CartPole-v1", 30, [8, 16], 24, 3);
    let reg = Registry::builtin();
    let spec = reg.specs(&cfg).unwrap().remove(0);
    let dir = tmp("run");
    let result = run_one(&cfg, spec, 0, &dir, &NoProgress).unwrap();
    // The runner's loop, by hand, on the sequential copies.
    let options = cfg.options(spec.def.options_key());
    let mut envs = make_envs(&cfg, 3, 0).unwrap();
    let cps = envs.envs()[0].change_points();
    let label = spec.label();
    let own = tmp("by-hand");
    std::fs::create_dir_all(&own).unwrap();
    let ctx = RunContext {
        config: &cfg,
        options: &options,
        label: &label,
        oracle: false,
        seed: 0,
        change_points: &cps,
        obs_space: &envs.single_observation_space().clone(),
        act_space: &envs.single_action_space().clone(),
        dir: &own,
    };
    let mut method = spec.def.build(&ctx).unwrap();
    let mut rec = Recorder::new(&mut envs);
    let (mut returns, mut stages) = (Vec::new(), Vec::new());
    while (returns.len() as u64) < cfg.episodes {
        method.step(&mut rec).unwrap();
        for f in rec.drain() {
            returns.push(f.end.ret);
            stages.push(f.end.stage);
        }
    }
    returns.truncate(cfg.episodes as usize);
    stages.truncate(cfg.episodes as usize);
    assert_eq!(result.returns, returns);
    assert_eq!(result.record.env_steps, rec.env_steps());
    // The logged stages (episodes.csv's `stage` column) are the same too.
    let csv = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    let mut lines = csv.lines();
    let col = lines
        .next()
        .unwrap()
        .split(',')
        .position(|h| h == "stage")
        .unwrap();
    let logged: Vec<usize> = lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    assert_eq!(logged, stages);
    assert!(stages.contains(&2), "{stages:?}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&own);
}
