//! The `nsrl` binary with Gymnasium-bridged environments: replay through the
//! bridge equals the native replay, errors exit with code 2, and the bridge
//! benchmark reports its numbers.
//!
//! Needs `python3` with the packages in `python/requirements.txt`.

use std::process::{Command, Output};

fn nsrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args(args)
        .output()
        .expect("the nsrl binary runs")
}

fn actions_file(name: &str, actions: &[i64]) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("nsrl-cli-gym-{}-{name}", std::process::id()));
    let text: Vec<String> = actions.iter().map(|a| a.to_string()).collect();
    std::fs::write(&path, text.join("\n") + "\n").unwrap();
    path
}

#[test]
fn replay_through_the_bridge_equals_native_cartpole() {
    // An irregular pattern long enough to end the episode (terminated).
    let actions: Vec<i64> = (0..200).map(|t| (3 * t + t / 4) % 2).collect();
    let file = actions_file("replay", &actions);
    let file = file.to_str().unwrap();
    let state = "0.01,-0.02,0.03,0.04";
    let run = |env: &str| {
        let out = nsrl(&[
            "env",
            "replay",
            "--env",
            env,
            "--state",
            state,
            "--actions",
            file,
        ]);
        assert!(
            out.status.success(),
            "{env}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let bridged = run("gym:CartPole-v1");
    let native = run("cartpole");
    let lines: Vec<&str> = bridged.lines().collect();
    // Gymnasium's CartPole from this state terminates after 29 steps under
    // this pattern (scripts/gym_bridge_reference.py, cartpole_from_state).
    assert_eq!(lines.len(), 29);
    assert!(lines[28].contains("\"terminated\":true"), "{}", lines[28]);
    assert_eq!(bridged, native);
}

#[test]
fn bridge_errors_exit_with_code_2_and_one_line() {
    let file = actions_file("err", &[0, 1]);
    let out = nsrl(&[
        "env",
        "replay",
        "--env",
        "gym:NoSuchEnv-v0",
        "--actions",
        file.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.starts_with("error: ") && err.contains("NoSuchEnv"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

#[test]
fn bench_env_reports_bridge_and_python_loop_rates() {
    let out = nsrl(&[
        "bench",
        "env",
        "--env",
        "gym:CartPole-v1",
        "--steps",
        "3000",
        "--num-envs",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in [
        "python_loop_steps_per_s",
        "single_steps_per_s",
        "vector_steps_per_s",
    ] {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}: {v}");
    }
    assert_eq!(v["vector_num_envs"], 2);
}

fn python_has(module: &str) -> bool {
    let python = std::env::var("NSRL_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        eprintln!(
            "SKIPPED: Python module '{module}' is not importable by {python}; \
             install it with: python3 -m pip install -r python/requirements.txt"
        );
    }
    ok
}

/// `nsrl run` of ppo and darl for 12 episodes on `env`, optionally with a
/// schedule (`stages`, changes at episodes 4 and 8) from the experiment
/// file; returns each run's stage column.
fn smoke_run(name: &str, env: &str, stages: Option<&str>) -> Vec<Vec<String>> {
    let d = std::env::temp_dir().join(format!("nsrl-cli-gym-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    let schedule = stages
        .map(|st| {
            format!(
                "[env_overrides.schedule]\nunit = \"episodes\"\nchange_points = [4, 8]\nstages = {st}\n"
            )
        })
        // The presets' own schedules change at hundreds of episodes: a
        // 12-episode smoke run cuts the budget below them on purpose.
        .unwrap_or_else(|| "budget_cut = true\n".to_string());
    let (top, table) = if schedule.starts_with("budget_cut") {
        (schedule.as_str(), "")
    } else {
        ("", schedule.as_str())
    };
    let text = format!(
        r#"name = "smoke-{name}"
env = "{env}"
episodes = 12
seeds = 1
methods = ["ppo", "darl"]
{top}

[method.darl]
policy_window = 10

{table}"#
    );
    let f = d.join("exp.toml");
    std::fs::write(&f, text).unwrap();
    let out = d.join("out");
    let o = nsrl(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "1",
    ]);
    assert!(
        o.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut all = Vec::new();
    for m in ["ppo", "darl"] {
        let dir = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| {
                p.is_dir()
                    && p.file_name()
                        .unwrap()
                        .to_str()
                        .unwrap()
                        .ends_with(&format!("__{m}__0"))
            })
            .unwrap_or_else(|| panic!("{name}: no run folder for {m}"));
        let eps = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
        let stages: Vec<String> = eps
            .lines()
            .skip(1)
            .map(|r| r.split(',').nth(3).unwrap().to_string())
            .collect();
        assert!(stages.len() >= 12, "{name} {m}: {} episodes", stages.len());
        assert!(dir.join("run.json").exists(), "{name} {m}: unfinished");
        all.push(stages);
    }
    std::fs::remove_dir_all(&d).ok();
    all
}

/// The preset itself: 12 episodes, all before its first change point.
fn smoke_preset(preset: &str) {
    for stages in smoke_run(preset, preset, None) {
        assert!(stages.iter().all(|s| s == "0"), "{preset}: {stages:?}");
    }
}

/// The preset's base Gymnasium id with the preset's stages compressed to
/// changes at episodes 4 and 8, so the smoke run meets both changes.
fn smoke_compressed(name: &str, base: &str, stages: &str) {
    for s in smoke_run(name, base, Some(stages)) {
        assert_eq!(s[3], "0", "{name}: {s:?}");
        assert_eq!(s[4], "1", "{name}: {s:?}");
        assert_eq!(s[8], "2", "{name}: {s:?}");
    }
}

#[test]
fn nsrl_run_smoke_lunarlander_ns() {
    if python_has("Box2D") {
        smoke_preset("lunarlander-ns");
        smoke_compressed(
            "lunarlander-compressed",
            "gym:LunarLander-v3",
            "[{ enable_wind = 0.0, wind_power = 0.0 }, { enable_wind = 1.0, wind_power = 5.0 }, \
             { enable_wind = 1.0, wind_power = 10.0 }]",
        );
    }
}

#[test]
fn nsrl_run_smoke_minigrid_ns() {
    if python_has("minigrid") {
        smoke_preset("minigrid-ns");
    }
}

#[test]
fn nsrl_run_smoke_vizdoom_ns() {
    if python_has("vizdoom") {
        smoke_preset("vizdoom-ns");
        smoke_compressed(
            "vizdoom-compressed",
            "gym:nsrl_gym/VizdoomNS-v0",
            "[{ scenario = 0.0, light = 1.0 }, { scenario = 1.0, light = 1.0 }, \
             { scenario = 1.0, light = 0.5 }]",
        );
    }
}

#[test]
fn ppo_solves_gym_cartpole_through_the_bridge() {
    // The target of issue 3's native test (learn_cartpole.rs): PPO's sb3
    // preset reaches a mean return of the last 20 episodes >= 475 within
    // 100 k steps; here every step goes through Gymnasium's own CartPole-v1.
    for seed in ["0", "1"] {
        let out =
            std::env::temp_dir().join(format!("nsrl-cli-gym-{}-ppo-{seed}", std::process::id()));
        std::fs::remove_dir_all(&out).ok();
        let o = Command::new(env!("CARGO_BIN_EXE_nsrl"))
            .args([
                "train",
                "--env",
                "gym:CartPole-v1",
                "--preset",
                "sb3",
                "--steps",
                "100000",
            ])
            .args(["--seed", seed, "--out", out.to_str().unwrap()])
            .env("RAYON_NUM_THREADS", "1")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        let mean = s["extra"]["mean_return_last_20"].as_f64().unwrap();
        assert!(
            mean >= 475.0,
            "seed {seed}: mean return of the last 20 episodes {mean}"
        );
        assert_eq!(s["extra"]["env"], "gym:CartPole-v1");
        std::fs::remove_dir_all(&out).ok();
    }
}

#[test]
fn bridged_training_with_two_workers_is_deterministic() {
    // `nsrl train` steps a bridged id's sub-envs in worker processes (the
    // cleanrl preset's 4 envs over 2 workers, so they run on the second
    // core); the same seed must still give the same episodes.csv, byte for
    // byte, as the native envs do (issue 3's determinism rule).
    let run = |tag: &str| {
        let out =
            std::env::temp_dir().join(format!("nsrl-cli-gym-{}-workers-{tag}", std::process::id()));
        std::fs::remove_dir_all(&out).ok();
        let o = nsrl(&[
            "train",
            "--env",
            "gym:CartPole-v1",
            "--preset",
            "cleanrl",
            "--steps",
            "4096",
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
        std::fs::remove_dir_all(&out).ok();
        csv
    };
    let a = run("a");
    assert!(a.lines().count() > 20, "too few episodes logged:\n{a}");
    assert_eq!(a, run("b"));
}

/// `bada-plus` on pixels: its detector reads 16 features per frame from the
/// fixed encoder, logs those encoded transitions when asked, and
/// `nsrl detect --detector dynamics-residual` reads the log as written.
#[test]
fn bada_plus_on_pixels_logs_encoded_transitions_for_nsrl_detect() {
    if !python_has("vizdoom") {
        return;
    }
    let d = std::env::temp_dir().join(format!("nsrl-cli-gym-{}-badaplus", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("exp.toml");
    std::fs::write(
        &f,
        "name = \"bp\"\nenv = \"vizdoom-basic-ns\"\nepisodes = 12\nseeds = 1\nmethods = [\"bada-plus\"]\nbudget_cut = true\n\
         [ppo]\nencoder = \"thesis\"\nreward_scale = 0.01\n[method.bada-plus]\nlog_transitions = true\n",
    )
    .unwrap();
    let out = d.join("out");
    let o = nsrl(&["run", f.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = out
        .join("vizdoom-basic-ns__bada-plus__0")
        .join("transitions.csv");
    let text = std::fs::read_to_string(&log).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    // episode, s0..s15, a0, next_s0..next_s15
    assert_eq!(header.len(), 1 + 16 + 1 + 16, "{header:?}");
    assert!(text.lines().count() > 20);
    let o = nsrl(&[
        "detect",
        "--detector",
        "dynamics-residual",
        "--set",
        "state_dim=16,action_dim=3,action_encoding=one-hot",
        "--input",
        log.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_dir_all(&d).ok();
}
