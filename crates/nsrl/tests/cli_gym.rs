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
