//! `nsrl train` from the outside (issue 3): bad input gives one `error:`
//! line and exit code 2; the same seed gives the same `episodes.csv`; a run
//! killed mid-way and resumed with `--resume` writes the same file as one
//! that was not interrupted; `run.json` holds the promised keys.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn nsrl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nsrl"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl-cli-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(args: &[&str]) -> Output {
    nsrl().args(args).output().expect("the nsrl binary runs")
}

/// Exit code 2 and a single `error: ...` line on stderr that contains `needle`.
fn assert_user_error(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one line, got: {err}");
    assert!(lines[0].starts_with("error:"), "{err}");
    assert!(lines[0].contains(needle), "'{needle}' not in: {err}");
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let out_dir = dir.join("run");
    let o = out_dir.to_str().unwrap();
    assert_user_error(
        &run(&["train", "--env", "cartpole", "--algo", "dqn", "--out", o]),
        "allowed: ppo",
    );
    assert_user_error(
        &run(&["train", "--env", "cartpole", "--preset", "sb4", "--out", o]),
        "allowed: sb3, cleanrl, thesis",
    );
    let misspelt = dir.join("misspelt.toml");
    std::fs::write(&misspelt, "[ppo]\nlerning_rate = 0.001\n").unwrap();
    assert_user_error(
        &run(&[
            "train",
            "--env",
            "cartpole",
            "--config",
            misspelt.to_str().unwrap(),
            "--out",
            o,
        ]),
        "lerning_rate",
    );
    let range = dir.join("range.toml");
    std::fs::write(&range, "[ppo]\ngamma = 1.5\n").unwrap();
    assert_user_error(
        &run(&[
            "train",
            "--env",
            "cartpole",
            "--config",
            range.to_str().unwrap(),
            "--out",
            o,
        ]),
        "ppo.gamma",
    );
    assert_user_error(&run(&["train", "--env", "cartpol", "--out", o]), "cartpole");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert_user_error(
        &run(&["train", "--resume", empty.to_str().unwrap()]),
        "config.toml",
    );
    assert!(
        !out_dir.join("config.toml").exists(),
        "a rejected run must not leave a run folder"
    );
    let _ = std::fs::remove_dir_all(dir);
}

fn train(dir: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "train", "--env", "cartpole", "--preset", "cleanrl", "--seed", "3", "--out",
    ];
    args.push(dir.to_str().unwrap());
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    logs(dir)
}

/// `episodes.csv` and `updates.csv`, one after the other.
fn logs(dir: &Path) -> String {
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    format!("{}{}", read("episodes.csv"), read("updates.csv"))
}

#[test]
fn same_seed_same_csv_and_killed_then_resumed_run_matches() {
    let root = tmp("det");
    std::fs::create_dir_all(&root).unwrap();
    let cfg = root.join("ck.toml");
    std::fs::write(&cfg, "checkpoint_every = 1\n").unwrap();
    let cfg_s = cfg.to_str().unwrap();
    let steps = ["--steps", "30720", "--config", cfg_s];
    let (a, b, c) = (root.join("a"), root.join("b"), root.join("c"));
    let csv_a = train(&a, &steps);
    assert_eq!(
        csv_a.lines().next(),
        Some("episode,env_step,update,stage,charts/episodic_return,charts/episodic_length")
    );
    assert!(csv_a.lines().count() > 50);
    assert_eq!(train(&b, &steps), csv_a);
    assert!(csv_a.contains("\nupdate,env_step,episodes,losses/policy_loss,"));
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("run.json")).unwrap()).unwrap();
    for k in ["env_steps", "episodes", "wall_s", "steps_per_s"] {
        assert!(record.get(k).is_some(), "run.json lacks {k}");
    }
    assert!(record["extra"].get("mean_return_last_20").is_some());
    assert_eq!(record["env_steps"], 30720);
    let config = std::fs::read_to_string(a.join("config.toml")).unwrap();
    assert!(
        config.contains("learning_rate") && config.contains("hidden_sizes"),
        "{config}"
    );

    // Start the same run, kill it once a checkpoint exists, resume it.
    let mut child = nsrl()
        .args([
            "train",
            "--env",
            "cartpole",
            "--preset",
            "cleanrl",
            "--seed",
            "3",
            "--out",
            c.to_str().unwrap(),
        ])
        .args(steps)
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let ck = c.join("checkpoint").join("state.safetensors");
    let t0 = Instant::now();
    while !ck.exists() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(30));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(ck.exists());
    assert!(
        !c.join("run.json").exists(),
        "the run finished before it could be interrupted"
    );
    let out = run(&["train", "--resume", c.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(logs(&c), csv_a);
    let _ = std::fs::remove_dir_all(root);
}

#[test]
fn bench_ppo_prints_one_json_line_per_preset_and_engine() {
    // A smoke test of `nsrl bench ppo` (the speed itself is not asserted).
    let out = run(&[
        "bench",
        "ppo",
        "--steps",
        "1024",
        "--engines",
        "fused,candle",
        "--conv-iters",
        "1",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 5, "{text}");
    for r in &rows[..4] {
        assert!(r["steps_per_s"].as_f64().unwrap() > 0.0);
        assert!(r["env_steps"].as_u64().unwrap() >= 1024);
    }
    assert_eq!(rows[0]["preset"], "sb3");
    assert_eq!(rows[2]["preset"], "cleanrl");
    assert!(rows[4]["ms_per_update"].as_f64().unwrap() > 0.0);
    assert_user_error(
        &run(&["bench", "ppo", "--presets", "sb4"]),
        "sb3, cleanrl, thesis",
    );
}
