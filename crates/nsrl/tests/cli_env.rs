//! `nsrl env list`, `nsrl env replay` and `nsrl bench env`, run as a user
//! runs them: the built binary, its stdout, stderr and exit code.

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn nsrl(args: &[&str], stdin: Option<&str>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the nsrl binary runs");
    {
        let mut input = child.stdin.take().unwrap();
        if let Some(s) = stdin {
            input.write_all(s.as_bytes()).unwrap();
        }
    }
    child.wait_with_output().unwrap()
}

fn tmp_file(name: &str, contents: &str) -> String {
    let dir = std::env::temp_dir().join(format!("nsrl-cli-env-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p.to_string_lossy().into_owned()
}

/// A user error: exit code 2 and exactly one line on stderr containing every `needles`.
fn assert_user_error(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected, got: {err}"
    );
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "'{n}' missing from: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

fn json_lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn list_shows_every_id_with_spaces_and_params() {
    let out = nsrl(&["env", "list"], None);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    for id in [
        "cartpole-ns-10",
        "cartpole-ns-5",
        "acrobot",
        "mountaincar-continuous",
        "pendulum",
    ] {
        assert!(s.contains(id), "{id} missing");
    }
    assert!(s.contains("Discrete(2)") && s.contains("gravity=9.8 [0, 100]"));
    assert!(s.contains("change points [500, 1000]"));
    let out = nsrl(&["env", "list", "--json"], None);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.as_array().unwrap().len() >= 9);
}

/// CartPole case 0 of the Gymnasium reference data (Table 3.1 stage 1,
/// random actions, 17 steps until termination), through the command line.
#[test]
fn replay_matches_gymnasium_and_stops_at_the_end() {
    let data: serde_json::Value = serde_json::from_str(include_str!(
        "../../nsrl-envs/tests/data/classic_control.json"
    ))
    .unwrap();
    // Case 3: stage 2 of Table 3.1 (gravity 20, masspole 10), random actions.
    let case = &data["cases"][3];
    assert_eq!(case["env"], "cartpole");
    let state: Vec<String> = case["state"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.to_string())
        .collect();
    let actions: Vec<String> = case["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.to_string())
        .collect();
    // Extra actions after the episode's end must be ignored without --autoreset.
    let file = tmp_file(
        "cp.txt",
        &format!("# stage 2\n{}\n1\n0\n", actions.join("\n")),
    );
    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpole",
            "--params",
            "gravity=20,masspole=10,force_mag=10",
            "--state",
            &state.join(","),
            "--actions",
            &file,
        ],
        None,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = json_lines(&out);
    assert_eq!(lines.len(), actions.len());
    for (t, l) in lines.iter().enumerate() {
        assert_eq!(l["t"], t);
        let obs = l["obs"].as_array().unwrap();
        for (a, b) in obs.iter().zip(case["obs"][t].as_array().unwrap()) {
            assert!((a.as_f64().unwrap() - b.as_f64().unwrap()).abs() <= 1e-6);
        }
        assert_eq!(l["reward"], case["rewards"][t]);
        assert_eq!(l["terminated"], case["terminated"][t]);
        assert_eq!(l["truncated"], case["truncated"][t]);
        assert_eq!(l["stage"], 0);
    }
    assert_eq!(lines.last().unwrap()["terminated"], true);
}

#[test]
fn replay_reads_stdin_and_autoresets() {
    // Always pushing left ends a CartPole episode in about 10 steps; 100
    // actions with --autoreset therefore span several episodes.
    let actions = "0\n".repeat(100);
    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpole",
            "--seed",
            "4",
            "--actions",
            "-",
            "--autoreset",
        ],
        Some(&actions),
    );
    assert!(out.status.success());
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 100);
    assert!(lines.iter().filter(|l| l["terminated"] == true).count() >= 3);
    let out2 = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpole",
            "--seed",
            "4",
            "--actions",
            "-",
        ],
        Some(&actions),
    );
    let first = json_lines(&out2);
    assert!(first.len() < 30 && first.last().unwrap()["terminated"] == true);
    assert_eq!(first[..], lines[..first.len()]); // same seed, same episode
                                                 // Continuous actions: MountainCarContinuous with one float per line.
    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "mountaincar-continuous",
            "--actions",
            "-",
        ],
        Some("0.5\n-1\n1.0\n"),
    );
    assert_eq!(json_lines(&out).len(), 3);
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let ok_actions = tmp_file("ok.txt", "0\n1\n");
    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpol",
            "--actions",
            &ok_actions,
        ],
        None,
    );
    assert_user_error(
        &out,
        &[
            "unknown environment id 'cartpol'",
            "cartpole-ns-10",
            "pendulum",
        ],
    );

    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpole",
            "--params",
            "gravty=3",
            "--actions",
            &ok_actions,
        ],
        None,
    );
    assert_user_error(
        &out,
        &[
            "gravty",
            "gravity [0, 100]",
            "masspole [0.001, 100]",
            "force_mag [0, 1000]",
        ],
    );

    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpole",
            "--params",
            "masspole=500",
            "--actions",
            &ok_actions,
        ],
        None,
    );
    assert_user_error(&out, &["masspole", "500", "[0.001, 100]"]);

    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpole",
            "--params",
            "gravity",
            "--actions",
            &ok_actions,
        ],
        None,
    );
    assert_user_error(&out, &["name=value"]);

    let bad = tmp_file("bad.txt", "0\n1\n2\n");
    let out = nsrl(
        &["env", "replay", "--env", "cartpole", "--actions", &bad],
        None,
    );
    assert_user_error(&out, &["line 3", "outside the action space", "Discrete(2)"]);
    assert!(
        out.stdout.is_empty(),
        "nothing is stepped before the whole file checks out"
    );

    let bad = tmp_file("bad2.txt", "0\nleft\n");
    let out = nsrl(
        &["env", "replay", "--env", "cartpole", "--actions", &bad],
        None,
    );
    assert_user_error(&out, &["line 2", "'left' is not an integer"]);

    let out = nsrl(
        &["env", "replay", "--env", "pendulum", "--actions", "-"],
        Some("0.5\n3.0\n"),
    );
    assert_user_error(&out, &["line 2", "outside the action space"]);

    let out = nsrl(
        &["env", "replay", "--env", "pendulum", "--actions", "-"],
        Some("0.5,1\n"),
    );
    assert_user_error(&out, &["line 1", "expected 1 comma-separated floats"]);

    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpole",
            "--state",
            "0,0,0",
            "--actions",
            &ok_actions,
        ],
        None,
    );
    assert_user_error(&out, &["invalid state", "4 values"]);

    let out = nsrl(
        &[
            "env",
            "replay",
            "--env",
            "cartpole",
            "--actions",
            "/no/such/file",
        ],
        None,
    );
    assert_user_error(&out, &["cannot open actions file '/no/such/file'"]);

    let out = nsrl(&["bench", "env", "--env", "nope", "--steps", "10"], None);
    assert_user_error(&out, &["unknown environment id 'nope'", "cartpole"]);
}

#[test]
fn bench_prints_json_for_single_and_vectorized() {
    let out = nsrl(
        &[
            "bench",
            "env",
            "--env",
            "cartpole",
            "--steps",
            "20000",
            "--num-envs",
            "4",
        ],
        None,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0]["env"], "cartpole");
    assert!(lines[0]["single_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(lines[0]["vector_steps_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(lines[0]["vector_num_envs"], 4);
}
