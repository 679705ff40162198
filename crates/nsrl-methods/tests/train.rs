//! Same seed, same numbers (issue 3): two runs write identical
//! `episodes.csv` and `updates.csv`; a run checkpointed, dropped and
//! resumed writes the same files as one that was not interrupted; bad specs
//! are rejected by name.

use std::path::{Path, PathBuf};

use nsrl_methods::train::{TrainSpec, Trainer};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl-train-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn spec(steps: u64) -> TrainSpec {
    let mut s = TrainSpec::new("cartpole", "cleanrl").unwrap();
    s.seed = 11;
    s.steps = steps;
    s.checkpoint_every = 3;
    s
}

fn run(dir: &Path, steps: u64) -> String {
    let mut t = Trainer::create(spec(steps), dir).unwrap();
    while !t.done() {
        t.step().unwrap();
    }
    t.finish().unwrap();
    logs(dir)
}

fn logs(dir: &Path) -> String {
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    format!("{}{}", read("episodes.csv"), read("updates.csv"))
}

#[test]
fn same_seed_same_episodes_and_resume_is_bit_identical() {
    nsrl_agents::single_threaded();
    let steps = 512 * 12;
    let (a, b, c) = (tmp("a"), tmp("b"), tmp("c"));
    let csv_a = run(&a, steps);
    let csv_b = run(&b, steps);
    assert!(csv_a.lines().count() > 20, "{csv_a}");
    assert!(csv_a.starts_with(nsrl_methods::run::folder::EPISODES_HEADER));
    assert_eq!(csv_a, csv_b);

    // Interrupted: 5 updates (checkpoint at update 3), then the process "dies"
    // (the trainer is dropped without finishing) and the run is resumed.
    let mut t = Trainer::create(spec(steps), &c).unwrap();
    for _ in 0..5 {
        t.step().unwrap();
    }
    drop(t);
    let mut t = Trainer::resume(&c).unwrap();
    assert_eq!(t.ppo().unwrap().updates(), 3);
    while !t.done() {
        t.step().unwrap();
    }
    let s = t.finish().unwrap();
    assert_eq!(logs(&c), csv_a);
    assert_eq!(s.env_steps, steps);
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(c.join("run.json")).unwrap()).unwrap();
    for k in ["env_steps", "episodes", "wall_s", "steps_per_s"] {
        assert!(record.get(k).is_some(), "run.json lacks {k}");
    }
    assert!(record["extra"].get("mean_return_last_20").is_some());
    // Resuming a finished run changes nothing.
    let t = Trainer::resume(&c).unwrap();
    assert!(t.done());
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_specs_name_the_field() {
    let e = TrainSpec::resolve(None, Some("[ppo]\nlerning_rate = 0.1\n"), |_| {}).unwrap_err();
    assert!(e.to_string().contains("lerning_rate"), "{e}");
    let e = TrainSpec::resolve(None, Some("[ppo]\nlearning_rate = 5.0\n"), |_| {}).unwrap_err();
    assert!(
        e.to_string().contains("ppo.learning_rate") && e.to_string().contains("(0, 1]"),
        "{e}"
    );
    let e = TrainSpec::resolve(Some("sb4"), None, |_| {}).unwrap_err();
    assert!(e.to_string().contains("sb3, cleanrl, thesis"), "{e}");
    let e = TrainSpec::resolve(None, None, |s| s.algo = "dqn".into()).unwrap_err();
    assert!(e.to_string().contains("ppo"), "{e}");
    let ok = TrainSpec::resolve(
        None,
        Some("preset = \"thesis\"\nseed = 4\n[ppo.net]\nhidden_sizes = [32]\n"),
        |_| {},
    )
    .unwrap();
    assert_eq!(
        (
            ok.seed,
            ok.ppo.learning_rate,
            ok.ppo.net.hidden_sizes.clone()
        ),
        (4, 1e-3, vec![32])
    );
    // The resolved config.toml parses back to the same spec.
    let back = TrainSpec::resolve(None, Some(&ok.to_toml()), |_| {}).unwrap();
    assert_eq!(back, ok);
    let dir = tmp("empty");
    std::fs::create_dir_all(&dir).unwrap();
    let e = Trainer::resume(&dir).err().unwrap();
    assert!(e.to_string().contains("config.toml"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn defect4_a_run_killed_before_its_first_checkpoint_resumes_keeping_its_rows() {
    // Issue 16, defect 4: `nsrl train` killed before its first checkpoint
    // left a folder that neither --resume nor a new run accepted.
    nsrl_agents::single_threaded();
    let steps = 512 * 6;
    let (a, c) = (tmp("nock-a"), tmp("nock-c"));
    let full = run(&a, steps);
    let mut s = spec(steps);
    s.checkpoint_every = 1000;
    let mut t = Trainer::create(s.clone(), &c).unwrap();
    for _ in 0..2 {
        t.step().unwrap();
    }
    // While it runs, the folder is locked against a second writer.
    let e = Trainer::resume(&c).err().unwrap().to_string();
    assert!(e.contains("in use by pid"), "{e}");
    drop(t);
    assert!(!c.join("checkpoint/state.safetensors").exists());
    let logged = logs(&c);
    let mut t = Trainer::resume(&c).unwrap();
    while !t.done() {
        t.step().unwrap();
    }
    t.finish().unwrap();
    // The same rows as a run that was never interrupted (checkpoint_every
    // does not change the numbers), the ones logged before the kill kept.
    assert_eq!(logs(&c), full);
    assert!(logged.lines().count() > 3);
    for d in [a, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}
