//! `nsrl train --algo planet`: a config file's `[planet]` table resolves
//! over PlaNet's defaults; two runs write the same logs, and a run killed
//! after its checkpoint and resumed (replay restored, env replayed with the
//! action repeat) writes the same logs as one that was not.

use std::path::{Path, PathBuf};

use nsrl_methods::train::{TrainSpec, Trainer};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl-train-planet-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A tiny PlaNet on the 32×32 pixel cartpole: episodes of 1000 env steps at
/// action repeat 50 (20 agent steps), one seed episode, then 2 updates per
/// episode; 4 episodes.
fn spec() -> TrainSpec {
    let file = "env = \"dmc-cartpole-balance-32\"\nalgo = \"planet\"\nseed = 2\nsteps = 0\nepisodes = 4\n\
                checkpoint_every = 1\n[planet]\nbelief_size = 8\nstate_size = 4\nhidden_size = 8\n\
                cnn_depth = 1\nreward_layers = 1\nreward_units = 8\nbatch_size = 2\nchunk_size = 4\n\
                seed_episodes = 1\nupdates_per_episode = 2\naction_repeat = 50\n\
                planning_horizon = 3\noptimisation_iters = 2\ncandidates = 8\ntop_candidates = 2\n";
    TrainSpec::resolve(None, Some(file), |_| {}).unwrap()
}

fn logs(dir: &Path) -> String {
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    format!("{}{}", read("episodes.csv"), read("updates.csv"))
}

#[test]
fn planet_spec_resolves_over_planet_defaults() {
    let s = spec();
    let cfg = s.planet.clone().unwrap();
    assert_eq!(cfg.belief_size, 8);
    // Unnamed fields keep PlaNet's values.
    assert_eq!((cfg.free_nats, cfg.adam_eps, cfg.bit_depth), (3.0, 1e-4, 5));
    assert!(s.to_toml().contains("[planet]"));
    let e = TrainSpec::resolve(
        None,
        Some("algo = \"planet\"\n[planet]\nbit_depth = 9\n"),
        |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("planet.bit_depth") && e.contains("1..=8"), "{e}");
    // A discrete-action env is refused with the reason.
    let mut bad = spec();
    bad.env = "cartpole".into();
    let e = Trainer::create(bad, &tmp("bad")).err().unwrap().to_string();
    assert!(e.contains("planet needs image observations"), "{e}");
}

#[test]
fn planet_run_is_deterministic_and_resumes_bit_for_bit() {
    nsrl_agents::single_threaded();
    let run = |dir: &Path| {
        let mut t = Trainer::create(spec(), dir).unwrap();
        while !t.done() {
            t.step().unwrap();
        }
        let r = t.finish().unwrap();
        assert_eq!((r.env_steps, r.episodes, r.updates), (4000, 4, 4));
        logs(dir)
    };
    let (a, b, c) = (tmp("a"), tmp("b"), tmp("c"));
    let la = run(&a);
    assert_eq!(la, run(&b));
    // 4 episode rows, 4 update rows (+ headers); the seed episode's losses are NaN.
    assert_eq!(la.lines().count(), 10, "{la}");
    let mut t = Trainer::create(spec(), &c).unwrap();
    t.step().unwrap();
    t.step().unwrap();
    drop(t); // killed after the checkpoint of episode 2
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
