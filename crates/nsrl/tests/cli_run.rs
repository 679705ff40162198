//! `nsrl run` / `nsrl report` end to end on tiny budgets: run folders and
//! their files, detections logged, resume after a kill, and bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn nsrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args(args)
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("runs the binary")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl-cli-run-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Table 3.1's stages with the changes moved to episodes 40 and 80 of 120,
/// so every method meets both changes within seconds.
fn tiny_experiment(dir: &Path, name: &str, methods: &[&str], episodes: u64) -> PathBuf {
    let ms: Vec<String> = methods.iter().map(|m| format!("\"{m}\"")).collect();
    let text = format!(
        r#"name = "{name}"
env = "cartpole"
episodes = {episodes}
seeds = 1
methods = [{}]
tolerance = 25

[env_overrides.schedule]
unit = "episodes"
change_points = [40, 80]
stages = [
  {{ gravity = 9.8, masspole = 0.1, force_mag = 10.0 }},
  {{ gravity = 20.0, masspole = 10.0, force_mag = 10.0 }},
  {{ gravity = 9.8, masspole = 0.1, force_mag = 30.0 }},
]

[method.darl]
policy_window = 10
"#,
        ms.join(", ")
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn lines(p: &Path) -> Vec<String> {
    std::fs::read_to_string(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .lines()
        .map(String::from)
        .collect()
}

#[test]
fn every_method_writes_its_run_folder_and_oracles_log_both_changes() {
    let d = tmp("all");
    let methods = [
        "ppo",
        "darl",
        "darl-policy-only",
        "darl-episodic-only",
        "darl-plus",
        "gem",
        "crl-unsup",
        "odcp",
        "darl-oracle",
        "restart-oracle",
        "crl-unsup-oracle",
    ];
    let f = tiny_experiment(&d, "tiny", &methods, 120);
    let out = d.join("out");
    let o = nsrl(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("| darl |") && stdout.contains("report: "),
        "{stdout}"
    );
    for m in methods {
        let run = out.join(format!("cartpole__{m}__0"));
        for f in [
            "config.toml",
            "episodes.csv",
            "detections.csv",
            "updates.csv",
            "run.json",
        ] {
            assert!(run.join(f).exists(), "{m}: {f} missing");
        }
        let eps = lines(&run.join("episodes.csv"));
        assert_eq!(
            eps[0],
            "episode,env_step,update,stage,charts/episodic_return,charts/episodic_length"
        );
        assert_eq!(eps.len(), 121, "{m}: one row per episode");
        // Ground truth: stage 1 from episode 40, stage 2 from 80.
        assert!(eps[41].split(',').nth(3) == Some("1") && eps[81].split(',').nth(3) == Some("2"));
        let det = lines(&run.join("detections.csv"));
        assert_eq!(
            det[0],
            "update,episode,env_step,detect/p_value,detect/score,detect/extent"
        );
        if m.ends_with("-oracle") || m == "gem" {
            // Oracle: declared at the first update after which episode c began.
            let eps_at: Vec<u64> = det[1..]
                .iter()
                .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
                .collect();
            assert_eq!(eps_at.len(), 2, "{m}: {det:?}");
            assert!(
                eps_at[0] >= 40 && eps_at[0] < 50 && eps_at[1] >= 80 && eps_at[1] < 90,
                "{m}: {eps_at:?}"
            );
        }
        if m == "ppo" {
            assert_eq!(det.len(), 1, "ppo detects nothing");
        }
        let rec: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
        let a = &rec["counters"];
        // Plain PPO has no adapter, so no counters; every other method
        // counts the changes it acted on.
        assert_eq!(a.get("changes").is_some(), m != "ppo", "{m}: {a}");
        let n = |k: &str| a.get(k).and_then(|v| v.as_u64()).unwrap_or(0);
        assert_eq!(
            n("changes") as usize,
            det.len() - 1,
            "{m}: the adapter acts on every declared change"
        );
        if m == "darl-oracle" {
            // After the first change every minibatch goes through the solver.
            assert!(
                n("full") + n("norm_dropped") + n("fallback") > 0,
                "{m}: {a}"
            );
        }
        if m == "gem" {
            assert!(n("projected") > 0, "{m}: {a}");
        }
    }
    // darl-plus sees the masspole ×100 change in the dynamics at once
    // (findings/dynamics-residual-study.md: q ≥ 10^5.6 at the first changed
    // episode).
    let det = lines(&out.join("cartpole__darl-plus__0/detections.csv"));
    let first: Vec<u64> = det[1..]
        .iter()
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert!(
        first.iter().any(|&e| (40..=45).contains(&e)),
        "darl-plus detections {first:?}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let m0 = &summary["methods"][0];
    for k in [
        "f1",
        "precision",
        "recall",
        "detections",
        "cumulative_reward",
        "mean_return_after_first_change",
    ] {
        assert!(m0.get(k).is_some(), "summary lacks {k}");
    }
    assert!(summary["wall_s"].as_f64().unwrap() > 0.0);
    assert!(m0["f1"].get("per_seed").is_some() && m0["cumulative_reward"].get("upper").is_some());
    for f in ["report.md", "rewards.png", "detections.png"] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The report can be rebuilt from the folder.
    std::fs::remove_file(out.join("report.md")).unwrap();
    let o = nsrl(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("report.md").exists());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_killed_run_resumes_keeping_its_episodes_and_finished_runs() {
    let d = tmp("resume");
    let f = tiny_experiment(&d, "res", &["ppo", "darl"], 400);
    let out = d.join("out");
    // Finish ppo first (one job, ppo first), then kill during darl.
    let mut child = Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args([
            "run",
            f.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--jobs",
            "1",
        ])
        .env("RAYON_NUM_THREADS", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let darl_eps = out.join("cartpole__darl__0/episodes.csv");
    let t0 = std::time::Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(50));
        let n = std::fs::read_to_string(&darl_eps)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if n > 50 {
            break;
        }
        assert!(t0.elapsed().as_secs() < 120, "darl never started logging");
        if let Ok(Some(_)) = child.try_wait() {
            panic!("finished before it could be killed; raise the budget");
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = lines(&darl_eps);
    assert!(!out.join("cartpole__darl__0/run.json").exists());
    let ppo_run = out.join("cartpole__ppo__0/run.json");
    let ppo_json = std::fs::read_to_string(&ppo_run).unwrap();
    let o = nsrl(&["run", "--resume", out.to_str().unwrap(), "--jobs", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let after = lines(&darl_eps);
    assert_eq!(after.len(), 401);
    // Every row logged before the kill is still there, unchanged (a torn last
    // row may have been dropped and regenerated).
    let keep = before.len() - 1;
    assert_eq!(after[..keep], before[..keep]);
    // The finished run was not redone (its record is byte-identical: a rerun
    // would have a new wall time).
    assert_eq!(std::fs::read_to_string(&ppo_run).unwrap(), ppo_json);
    std::fs::remove_dir_all(&d).ok();
}

/// Asserts exit code 2 with one line on stderr containing every needle.
fn one_line_exit_2(o: Output, needles: &[&str]) {
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    for n in needles {
        assert!(e.contains(n), "{e} lacks {n}");
    }
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let d = tmp("bad");
    let check = one_line_exit_2;
    check(
        nsrl(&["run", "--preset", "chapter9"]),
        &["chapter9", "chapter3-cartpole", "chapter3-frequency"],
    );
    check(
        nsrl(&[
            "run",
            "--preset",
            "chapter3-cartpole",
            "--methods",
            "darl,dral",
        ]),
        &["dral", "darl-plus", "crl-unsup"],
    );
    check(
        nsrl(&[
            "run",
            "--preset",
            "chapter3-cartpole",
            "--methods",
            "darl-oracle",
        ]),
        &["darl-oracle", "not part of", "darl-plus"],
    );
    let f = tiny_experiment(&d, "x", &["ppo"], 120);
    let text = std::fs::read_to_string(&f).unwrap();
    std::fs::write(&f, text.replace("tolerance = 25", "tolerence = 25")).unwrap();
    check(nsrl(&["run", f.to_str().unwrap()]), &["tolerence"]);
    std::fs::write(&f, text.replace("policy_window = 10", "policy_window = 1")).unwrap();
    check(
        nsrl(&["run", f.to_str().unwrap()]),
        &["method.darl.policy_window", "2..=100000"],
    );
    // FDA's options (issue 17): a memory of 0, δ out of range, an unknown
    // selection strategy.
    for (table, needles) in [
        ("memory = 0", &["method.fda.memory", "1..=10000"][..]),
        ("delta = 5000.0", &["method.fda.delta", "0 … 1000"][..]),
        (
            "selection = \"best\"",
            &["selection", "best", "boundary_reward", "reservoir"][..],
        ),
    ] {
        std::fs::write(&f, format!("{text}\n[method.fda]\n{table}\n")).unwrap();
        check(nsrl(&["run", f.to_str().unwrap()]), needles);
    }
    std::fs::write(&f, text.replace("episodes = 120", "episodes = 5")).unwrap();
    check(
        nsrl(&["run", f.to_str().unwrap()]),
        &["episodes", "10..=1000000"],
    );
    check(
        nsrl(&[
            "run",
            "--preset",
            "chapter3-cartpole",
            "--first-seed",
            "18446744073709551615",
        ]),
        &["first_seed", "0..=281474976710656"],
    );
    check(
        nsrl(&["run", "--resume", d.join("nothing").to_str().unwrap()]),
        &["experiment.toml"],
    );
    check(nsrl(&["report", d.to_str().unwrap()]), &["experiment.toml"]);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn nsrl_detect_replays_exactly_what_a_darl_plus_run_detected() {
    // darl-plus logs the transitions it feeds its detector; nsrl-detect's
    // dynamics-residual with darl-plus's options (confirm 3, margin 0.9 over
    // the empirical null, refractory 50 episodes, ±1 actions, f-test) on that
    // file declares the same changes: the same p-values and statistics, bit
    // for bit, each at an episode that had finished when the run declared it.
    let d = tmp("replay");
    let f = tiny_experiment(&d, "replay", &["darl-plus"], 120);
    let text = std::fs::read_to_string(&f).unwrap();
    std::fs::write(
        &f,
        format!("{text}\n[method.darl-plus]\nlog_transitions = true\n"),
    )
    .unwrap();
    let out = d.join("out");
    let o = nsrl(&["run", f.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = out.join("cartpole__darl-plus__0");
    let det = lines(&run.join("detections.csv"));
    assert!(det.len() > 1, "the run declared no change: {det:?}");
    let transitions = run.join("transitions.csv");
    let mut args = vec![
        "detect",
        "--detector",
        "dynamics-residual",
        "--input",
        transitions.to_str().unwrap(),
    ];
    for s in [
        "state_dim=4",
        "action_dim=1",
        "action_encoding=sign",
        "rule=f-test",
        "confirm=3",
        "null_margin=0.9",
        "refractory_episodes=50",
    ] {
        args.extend(["--set", s]);
    }
    let o = nsrl(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let alarms: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v.get("p_value").is_some())
        .collect();
    assert_eq!(alarms.len(), det.len() - 1, "{alarms:?} vs {det:?}");
    for (a, row) in alarms.iter().zip(&det[1..]) {
        let f: Vec<&str> = row.split(',').collect();
        let (done, p, score): (u64, f64, f64) = (
            f[1].parse().unwrap(),
            f[3].parse().unwrap(),
            f[4].parse().unwrap(),
        );
        assert_eq!(a["p_value"].as_f64(), Some(p), "{a} vs {row}");
        assert_eq!(a["score"].as_f64(), Some(score), "{a} vs {row}");
        assert!(a["episode"].as_u64().unwrap() < done, "{a} vs {row}");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn defect1_a_refused_run_leaves_the_folder_as_it_was() {
    // Issue 16, defect 1: a run refused because the folder holds another
    // experiment had already overwritten its experiment.toml.
    let d = tmp("defect1");
    let a = tiny_experiment(&d, "a", &["ppo"], 120);
    let out = d.join("out");
    let o = nsrl(&["run", a.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let exp = std::fs::read_to_string(out.join("experiment.toml")).unwrap();
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let b = d.join("b.toml");
    let text = std::fs::read_to_string(&a).unwrap();
    std::fs::write(&b, text.replace("tolerance = 25", "tolerance = 5")).unwrap();
    let o = nsrl(&["run", b.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("different experiment") && e.trim().lines().count() == 1,
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("experiment.toml")).unwrap(),
        exp
    );
    let o = nsrl(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The report is a's, unchanged but for the wall time it re-reads.
    let again = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert_eq!(again, summary);
    let o = nsrl(&["run", "--resume", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn defect2_two_processes_never_write_one_folder_together() {
    // Issue 16, defect 2: two `nsrl run` on one folder both ran and tore
    // each other's rows. Started together 20 times: one runs, the other is
    // refused with the owner's pid (or, if it started after the first had
    // finished, finds the runs done); every file stays whole.
    let d = tmp("defect2");
    let f = tiny_experiment(&d, "race", &["ppo"], 120);
    for i in 0..20 {
        let out = d.join(format!("out{i}"));
        let start = || {
            Command::new(env!("CARGO_BIN_EXE_nsrl"))
                .args(["run", f.to_str().unwrap(), "--out", out.to_str().unwrap()])
                .env("RAYON_NUM_THREADS", "1")
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (p, q) = (start(), start());
        let (p, q) = (p.wait_with_output().unwrap(), q.wait_with_output().unwrap());
        let codes = [p.status.code(), q.status.code()];
        assert!(codes.contains(&Some(0)), "round {i}: {codes:?}");
        for o in [&p, &q] {
            if o.status.code() == Some(2) {
                let e = String::from_utf8_lossy(&o.stderr);
                assert!(e.contains("in use by"), "round {i}: {e}");
            } else {
                assert_eq!(o.status.code(), Some(0), "round {i}");
            }
        }
        let eps = lines(&out.join("cartpole__ppo__0/episodes.csv"));
        assert_eq!(eps.len(), 121, "round {i}");
        for (k, row) in eps[1..].iter().enumerate() {
            assert_eq!(row.split(',').count(), 6, "round {i}: {row}");
            assert_eq!(row.split(',').next(), Some(k.to_string().as_str()));
        }
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn defect3_change_points_past_the_budget_are_never_silent() {
    // Issue 16, defect 3: change points after the last episode counted as
    // misses, silently (F1 1.00 → 0.80).
    let d = tmp("defect3");
    // In an experiment file: an error naming the budget and the changes.
    let f = tiny_experiment(&d, "past", &["ppo"], 60);
    let o = nsrl(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        d.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("episodes") && e.contains("[40, 80]"), "{e}");
    assert!(!d.join("x").join("experiment.toml").exists());
    // A preset cut short with --episodes: a warning, and only the reached
    // change is scored (and the report says so).
    let out = d.join("cut");
    let o = nsrl(&[
        "run",
        "--preset",
        "chapter3-cartpole",
        "--episodes",
        "520",
        "--seeds",
        "1",
        "--methods",
        "gem",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("warning") && e.contains("[1000]"), "{e}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["change_points"], serde_json::json!([500]));
    // gem declares the true change at 500: F1 1 over the reached part.
    assert_eq!(s["methods"][0]["f1"]["mean"].as_f64(), Some(1.0));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("not reached and are not scored"),
        "{report}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_fixed_param_that_a_stage_sets_again_is_warned_of() {
    // `[env_overrides.params] wind_power = 5` on lunarlander-ns looked like a
    // stationary control but lasted only until stage 2 set 10 (stop 28's
    // note). Here tiny_experiment's stage 1 sets gravity at episode 40.
    let d = tmp("replaced_param");
    let f = tiny_experiment(&d, "fixed", &["ppo"], 120);
    let text = std::fs::read_to_string(&f).unwrap() + "\n[env_overrides.params]\ngravity = 5.0\n";
    std::fs::write(&f, text).unwrap();
    let o = nsrl(&[
        "run",
        f.to_str().unwrap(),
        "--jobs",
        "1",
        "--out",
        d.join("x").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("env_overrides.params.gravity holds only for the first 40 episodes"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn first_seed_moves_a_presets_runs_to_other_seeds() {
    // Held-out seeds on a preset: `--first-seed 20 --seeds 2` runs seeds
    // 20 and 21, and the experiment file it records says so.
    let d = tmp("first_seed");
    let out = d.join("out");
    let o = nsrl(&[
        "run",
        "--preset",
        "chapter3-cartpole",
        "--methods",
        "ppo",
        "--episodes",
        "10",
        "--seeds",
        "2",
        "--first-seed",
        "20",
        "--jobs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for s in [20, 21] {
        let run = out.join(format!("cartpole-ns__ppo__{s}"));
        assert!(run.join("episodes.csv").exists(), "{}", run.display());
    }
    assert!(!out.join("cartpole-ns__ppo__0").exists());
    let t = std::fs::read_to_string(out.join("experiment.toml")).unwrap();
    assert!(t.contains("first_seed = 20"), "{t}");
    std::fs::remove_dir_all(&d).ok();
}

/// `nsrl run` on an experiment file of `text` in `d` fails with one line
/// naming `needles` and exit code 2.
fn run_file_one_line_exit_2(d: &Path, text: &str, needles: &[&str]) {
    let f = d.join("bad.toml");
    std::fs::write(&f, text).unwrap();
    let out = d.join("out");
    let _ = std::fs::remove_dir_all(&out);
    let o = nsrl(&["run", f.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    one_line_exit_2(o, needles);
}

#[test]
fn chapter6_bad_input_names_the_cause() {
    // Issue 13: a skybox colour out of range, an unknown dmc task, a pixel
    // method on a state env, and a PlaNet option out of range each give one
    // line and exit code 2.
    let d = tmp("chapter6");
    std::fs::create_dir_all(&d).unwrap();
    let exp = |env: &str, method: &str, extra: &str| {
        format!("name = \"c6\"\nenv = \"{env}\"\nepisodes = 10\nseeds = 1\nmethods = [\"{method}\"]\n{extra}")
    };
    for (text, needles) in [
        (
            exp(
                "dmc-cartpole-balance-32",
                "llcd",
                "[env_overrides.params]\nskybox_r = 300.0\n",
            ),
            &["skybox_r", "[0, 255]"][..],
        ),
        (
            exp("dmc-cartpole-balanse-32", "planet", ""),
            &["dmc-cartpole-balanse-32", "dmc-cartpole-balance-32"][..],
        ),
        (
            exp("cartpole", "planet", ""),
            &["planet needs image observations", "[32, 32, c]"][..],
        ),
        (
            exp(
                "dmc-cartpole-balance-32",
                "llcd",
                "[method.llcd.planet]\nbit_depth = 9\n",
            ),
            &["method.llcd.planet.bit_depth", "1..=8"][..],
        ),
    ] {
        run_file_one_line_exit_2(&d, &text, needles);
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn darl_plus_model_bad_input_names_the_cause() {
    // Issue 19: an unknown model class, a transition-table option out of
    // range or set by darl-plus itself, and the image model on state
    // vectors each give one line and exit code 2.
    let d = tmp("darl-plus-model");
    std::fs::create_dir_all(&d).unwrap();
    let exp = |extra: &str| {
        format!("name = \"m\"\nenv = \"cartpole\"\nepisodes = 10\nseeds = 1\nmethods = [\"darl-plus\"]\n[method.darl-plus]\n{extra}")
    };
    for (text, needles) in [
        (
            exp("model = \"grid\"\n"),
            &["grid", "auto", "table", "image"][..],
        ),
        (
            exp("[method.darl-plus.table]\nmin_rate = 2.0\n"),
            &["method.darl-plus.table", "min_rate", "[0, 1]"][..],
        ),
        (
            exp("[method.darl-plus.table]\nconfirm = 5\n"),
            &["method.darl-plus.table.confirm", "set by darl-plus itself"][..],
        ),
        (
            exp("model = \"image\"\n"),
            &["model = \"image\" needs image observations"][..],
        ),
    ] {
        run_file_one_line_exit_2(&d, &text, needles);
    }
    std::fs::remove_dir_all(&d).ok();
}
