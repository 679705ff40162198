//! Test support shared by the methods' tests: a short CartPole run
//! through the runner.

use nsrl_envs::schedule::{Schedule, Stage};

use crate::presets::base;
use crate::registry::Registry;
use crate::run::folder::RunResult;
use crate::run::{run_one, NoProgress};

/// `method` (with `[method.<key>]` = `options`, TOML) for 60 episodes of
/// cartpole-ns with the pole length 0.5 → 1.5 at episode 30, 2 envs × 128
/// steps, seed 3, in a temporary folder named by `tag`.
pub fn short_cartpole_run(method: &str, options: &str, tag: &str) -> RunResult {
    let reg = Registry::builtin();
    let mut cfg = base("methods-test", "cartpole-ns", &[method]);
    cfg.episodes = 60;
    cfg.ppo.n_steps = Some(128);
    cfg.ppo.n_envs = Some(2);
    cfg.env_overrides.schedule = Some(Schedule::episodes(
        [0.5, 1.5]
            .iter()
            .map(|&l| Stage::new(&[("length", l)]))
            .collect(),
        vec![30],
        None,
    ));
    let key = method.trim_end_matches("-oracle");
    let table: toml::Table = toml::from_str(options).unwrap();
    cfg.method.insert(key.into(), table);
    reg.check(&cfg).unwrap();
    let spec = reg.parse(method).unwrap();
    let dir = std::env::temp_dir().join(format!("nsrl-methods-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let r = run_one(&cfg, spec, 3, &dir, &NoProgress).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    r
}

/// A run's returns as bits (for bit-for-bit comparisons).
pub fn bits(r: &RunResult) -> Vec<u64> {
    r.returns.iter().map(|x| x.to_bits()).collect()
}
