//! `nsrl train --algo sac`: a config file's `[sac]` table resolves over
//! SB3's defaults; two runs write the same logs, and a run killed after
//! its checkpoint and resumed writes the same logs as one that was not.

use std::path::{Path, PathBuf};

use nsrl_methods::train::{TrainSpec, Trainer};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl-train-sac-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn spec() -> TrainSpec {
    let file = "env = \"pendulum\"\nalgo = \"sac\"\nseed = 3\nsteps = 2500\n\
                checkpoint_every = 1\n[sac]\nbatch_size = 32\nhidden_sizes = [16, 16]\n";
    TrainSpec::resolve(None, Some(file), |_| {}).unwrap()
}

fn logs(dir: &Path) -> String {
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    format!("{}{}", read("episodes.csv"), read("updates.csv"))
}

#[test]
fn sac_spec_resolves_over_sb3_defaults() {
    let s = spec();
    let cfg = s.sac.clone().unwrap();
    assert_eq!(cfg.batch_size, 32);
    assert_eq!(cfg.tau, 0.005);
    assert!(s.to_toml().contains("[sac]"));
    let ppo = TrainSpec::resolve(None, None, |_| {}).unwrap();
    assert!(ppo.sac.is_none() && !ppo.to_toml().contains("[sac]"));
    let e = TrainSpec::resolve(None, Some("algo = \"sac\"\n[sac]\ntau = 2.0\n"), |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("sac.tau"), "{e}");
}

#[test]
fn sac_run_is_deterministic_and_resumes_bit_for_bit() {
    nsrl_agents::single_threaded();
    let run = |dir: &Path| {
        let mut t = Trainer::create(spec(), dir).unwrap();
        while !t.done() {
            t.step().unwrap();
        }
        let r = t.finish().unwrap();
        assert_eq!((r.env_steps, r.updates), (2500, 3));
        logs(dir)
    };
    let (a, b, c) = (tmp("a"), tmp("b"), tmp("c"));
    let la = run(&a);
    assert_eq!(la, run(&b));
    assert!(la.lines().count() > 12, "{la}");
    let mut t = Trainer::create(spec(), &c).unwrap();
    t.step().unwrap();
    t.step().unwrap();
    drop(t); // killed after the checkpoint of update 2
    let mut t = Trainer::resume(&c).unwrap();
    assert_eq!((t.updates(), t.env_steps()), (2, 2000));
    while !t.done() {
        t.step().unwrap();
    }
    t.finish().unwrap();
    assert_eq!(logs(&c), la);
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}
