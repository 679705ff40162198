//! The `nsrl stat`, `nsrl detect`, `nsrl eval f1` and `nsrl bench detect`
//! commands, run as a user would: JSON on stdout, one-line errors with exit
//! code 2 on bad input.

use std::path::PathBuf;
use std::process::{Command, Output};

fn nsrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args(args)
        .output()
        .unwrap()
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl_cli_detect_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(d: &std::path::Path, name: &str, text: &str) -> String {
    let p = d.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn json_lines(o: &Output) -> Vec<serde_json::Value> {
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn fails_with(o: &Output, needle: &str) {
    assert_eq!(
        o.status.code(),
        Some(2),
        "stdout: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(err.contains(needle), "`{needle}` not in: {err}");
}

#[test]
fn welch_matches_scipy() {
    let d = dir("welch");
    // scipy.stats.ttest_ind([1,2,3,4],[2,4,6,8,10],equal_var=False):
    // statistic -2.2514363231593695, pvalue 0.06913359319239237, df 5.520787746170677
    let a = write(&d, "a.csv", "x\n1\n2\n3\n4\n");
    let b = write(&d, "b.csv", "2\n4\n6\n8\n10\n");
    let v = &json_lines(&nsrl(&["stat", "welch", "--a", &a, "--b", &b]))[0];
    assert!((v["statistic"].as_f64().unwrap() + 2.2514363231593695).abs() < 1e-12);
    assert!((v["p_value"].as_f64().unwrap() - 0.06913359319239237).abs() < 1e-12);
    assert!((v["df"].as_f64().unwrap() - 5.520787746170677).abs() < 1e-9);
}

#[test]
fn wasserstein_and_mmd_with_and_without_permutations() {
    let d = dir("w");
    // Two points against one: W1 = 1 (each half-mass moves 1).
    let a = write(&d, "a.csv", "0,0\n2,0\n");
    let b = write(&d, "b.csv", "1,0\n");
    let v = &json_lines(&nsrl(&["stat", "wasserstein", "--a", &a, "--b", &b]))[0];
    assert!((v["statistic"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!(v.get("p_value").is_none(), "no permutations asked for");
    // MMD with a given bandwidth and a seeded permutation p-value: the same
    // seed gives the same p-value.
    let x: String = (0..20)
        .map(|i| format!("{},{}\n", i as f64 * 0.1, (i % 3) as f64))
        .collect();
    let y: String = (0..20)
        .map(|i| format!("{},{}\n", 3.0 + i as f64 * 0.1, (i % 3) as f64))
        .collect();
    let (a, b) = (write(&d, "x.csv", &x), write(&d, "y.csv", &y));
    let args = [
        "stat",
        "mmd",
        "--a",
        &a,
        "--b",
        &b,
        "--bandwidth",
        "1.0",
        "--permutations",
        "99",
        "--seed",
        "3",
    ];
    let v1 = json_lines(&nsrl(&args))[0].clone();
    let v2 = json_lines(&nsrl(&args))[0].clone();
    assert_eq!(v1, v2);
    // Fully separated samples: no relabelling reaches the observed MMD², so
    // p = 1/(1 + 99).
    assert_eq!(v1["p_value"].as_f64().unwrap(), 0.01);
    // Groups: two groups per side; 4 groups give 6 splits, 2 as extreme as
    // the observed one, so p is far above 0.01.
    let ga: String = (0..20).map(|i| format!("{}\n", i / 10)).collect();
    let (ga, gb) = (write(&d, "ga.csv", &ga), write(&d, "gb.csv", &ga));
    let groups = format!("{ga},{gb}");
    let mut gargs = args.to_vec();
    gargs.extend(["--groups", &groups]);
    let v = &json_lines(&nsrl(&gargs))[0];
    assert!(v["p_value"].as_f64().unwrap() > 0.1, "{v}");
}

#[test]
fn detect_prints_alarms_then_a_scored_summary() {
    let d = dir("detect");
    // ±1 alternating, +2 from row 100: the CUSUM doc example's stream, alarm at 105.
    let rows: String = (0..200)
        .map(|t| {
            format!(
                "{}\n",
                if t % 2 == 0 { 1.0 } else { -1.0 } + if t >= 100 { 2.0 } else { 0.0 }
            )
        })
        .collect();
    let f = write(&d, "s.csv", &rows);
    let out = json_lines(&nsrl(&[
        "detect",
        "--detector",
        "cusum",
        "--input",
        &f,
        "--truth",
        "100",
        "--tolerance",
        "25",
    ]));
    assert_eq!(out.len(), 2);
    assert_eq!(out[0]["t"], 105);
    let s = &out[1];
    assert_eq!(s["summary"], true);
    assert_eq!(
        (
            s["precision"].as_f64(),
            s["recall"].as_f64(),
            s["f1"].as_f64()
        ),
        (Some(1.0), Some(1.0), Some(1.0))
    );
    assert_eq!(s["delays"], serde_json::json!([5]));
    // --set changes an option: a higher threshold alarms later.
    let out = json_lines(&nsrl(&[
        "detect",
        "--detector",
        "cusum",
        "--set",
        "h=12",
        "--input",
        &f,
    ]));
    assert!(out[0]["t"].as_u64().unwrap() > 105);
}

#[test]
fn detect_episode_structured_dynamics_residual() {
    let d = dir("dyn");
    // s' = 0.9 s + g a + small deterministic noise; g flips at episode 12:
    // the dynamics-residual doc example, alarm at episode 12.
    let mut text = String::from("episode,s,a,s_next\n");
    let mut u = 0.3_f64;
    for ep in 0..20 {
        let gain = if ep >= 12 { -0.5 } else { 0.1 };
        let mut s = 0.0;
        for _ in 0..100 {
            u = (u * 3.7 + 0.1).fract();
            let a = if u > 0.5 { 1.0 } else { -1.0 };
            let s2 = 0.9 * s + gain * a + 0.01 * (u - 0.5);
            text.push_str(&format!("{ep},{s},{a},{s2}\n"));
            s = s2;
        }
    }
    let f = write(&d, "dyn.csv", &text);
    let out = json_lines(&nsrl(&[
        "detect",
        "--detector",
        "dynamics-residual",
        "--set",
        "state_dim=1",
        "--set",
        "action_dim=1",
        "--input",
        &f,
        "--truth",
        "12",
        "--tolerance",
        "0",
    ]));
    assert_eq!(out[0]["episode"], 12);
    assert_eq!(out[0]["t"], 12 * 100 + 99);
    assert_eq!(out.last().unwrap()["unit"], "episode");
    assert_eq!(out.last().unwrap()["f1"].as_f64(), Some(1.0));
    // Wrong width for the declared dimensions.
    fails_with(
        &nsrl(&[
            "detect",
            "--detector",
            "dynamics-residual",
            "--set",
            "state_dim=2",
            "--input",
            &f,
        ]),
        "expects 6",
    );
}

#[test]
fn eval_f1_prints_scores() {
    let v = &json_lines(&nsrl(&[
        "eval",
        "f1",
        "--detections",
        "505,1020,1300",
        "--truth",
        "500,1000",
        "--tolerance",
        "25",
    ]))[0];
    assert_eq!(v["delays"], serde_json::json!([5, 20]));
    assert!((v["precision"].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-12);
    assert!((v["f1"].as_f64().unwrap() - 0.8).abs() < 1e-12);
    // No detections: precision undefined (null), recall 0.
    let v = &json_lines(&nsrl(&["eval", "f1", "--detections", "", "--truth", "500"]))[0];
    assert!(v["precision"].is_null());
    assert_eq!(v["recall"].as_f64(), Some(0.0));
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let d = dir("bad");
    let good = write(&d, "good.csv", "1,2\n3,4\n5,6\n");
    let three = write(&d, "three.csv", "1,2,3\n3,4,5\n");
    let ragged = write(&d, "ragged.csv", "1,2\n3,4\n5\n");
    let text = write(&d, "text.csv", "a,b\n1,2\n3,oops\n");
    let empty = write(&d, "empty.csv", "");
    fails_with(
        &nsrl(&["stat", "mmd", "--a", &ragged, "--b", &good]),
        "line 3 has 1 columns",
    );
    fails_with(
        &nsrl(&["stat", "mmd", "--a", &text, "--b", &good]),
        "line 3 column 2: `oops` is not a number",
    );
    fails_with(
        &nsrl(&["stat", "mmd", "--a", &empty, "--b", &good]),
        "empty input",
    );
    fails_with(
        &nsrl(&["stat", "wasserstein", "--a", &good, "--b", &three]),
        "mismatched dimensions",
    );
    fails_with(
        &nsrl(&[
            "stat",
            "wasserstein",
            "--a",
            &good,
            "--b",
            &good,
            "--order",
            "3",
        ]),
        "1 or 2",
    );
    fails_with(
        &nsrl(&[
            "stat",
            "mmd",
            "--a",
            &good,
            "--b",
            &good,
            "--bandwidth",
            "-1",
        ]),
        "> 0",
    );
    fails_with(
        &nsrl(&["detect", "--detector", "nope", "--input", &good]),
        "known: policy-distance",
    );
    fails_with(
        &nsrl(&[
            "detect",
            "--detector",
            "adwin",
            "--set",
            "bogus=1",
            "--input",
            &good,
        ]),
        "expected one of",
    );
    fails_with(
        &nsrl(&[
            "detect",
            "--detector",
            "adwin",
            "--set",
            "delta=2",
            "--input",
            &good,
        ]),
        "(0, 1)",
    );
    fails_with(
        &nsrl(&["detect", "--detector", "adwin", "--input", &good]),
        "expects 1",
    );
    fails_with(
        &nsrl(&["detect", "--detector", "adwin", "--input", &empty]),
        "empty input",
    );
    fails_with(
        &nsrl(&["eval", "f1", "--detections", "1,x", "--truth", "2"]),
        "`x` is not an integer",
    );
}

#[test]
fn list_shows_every_detector_with_defaults() {
    let o = nsrl(&["detect", "--list"]);
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    for id in nsrl_detect::registry::IDS {
        assert!(s.lines().any(|l| l == id), "{id} missing from --list");
    }
    assert!(
        s.contains("--set min_q=10.0"),
        "dynamics-residual defaults listed"
    );
}

#[test]
fn bench_detect_quick_runs() {
    let out = json_lines(&nsrl(&["bench", "detect", "--quick"]));
    assert!(out.len() >= 10);
    assert!(out.iter().all(|v| v["seconds"].as_f64().unwrap() > 0.0));
}

/// Issue 16, defect 5: `stat wasserstein` and `detect --detector
/// behaviour-w1` on 1e155 exited 101 (a panic in ot.rs).
#[test]
fn defect5_large_finite_values_do_not_panic_ot() {
    let d = dir("defect5");
    let a = write(&d, "a.csv", "1e155\n0\n");
    let b = write(&d, "b.csv", "0\n1\n");
    let v = &json_lines(&nsrl(&["stat", "wasserstein", "--a", &a, "--b", &b]))[0];
    let w = v["statistic"].as_f64().unwrap();
    assert!((w / 5e154 - 1.0).abs() < 1e-12, "{w}");
    // Beyond the f64 range: one line, exit 2, the cause named.
    let c = write(&d, "c.csv", "1e308\n");
    let e = write(&d, "e.csv", "-1e308\n");
    fails_with(
        &nsrl(&["stat", "wasserstein", "--a", &c, "--b", &e]),
        "outside the f64 range",
    );
    // Through the detector: updates of embeddings with huge values.
    let mut rows = String::new();
    for u in 0..6 {
        for i in 0..4 {
            let z = if u >= 3 { 1e300 } else { i as f64 * 1e-310 };
            rows.push_str(&format!("{u},{z},{}\n", -z));
        }
    }
    let input = write(&d, "emb.csv", &rows);
    let o = nsrl(&["detect", "--detector", "behaviour-w1", "--input", &input]);
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(2),
        "{o:?}"
    );
    assert!(!String::from_utf8_lossy(&o.stderr).contains("panicked"));
}

/// Issue 16: the README's `--set state_dim=4,action_dim=1` was rejected;
/// `--set` type errors now name the option and the allowed type.
#[test]
fn robust_set_accepts_comma_separated_pairs_and_names_type_errors() {
    let d = dir("set_pairs");
    let mut rows = String::new();
    for e in 0..3 {
        for t in 0..5 {
            let s = e as f64 + t as f64 * 0.1;
            rows.push_str(&format!("{e},{s},0,0,0,1,{},0,0,0\n", s + 0.1));
        }
    }
    let input = write(&d, "transitions.csv", &rows);
    let v = json_lines(&nsrl(&[
        "detect",
        "--detector",
        "dynamics-residual",
        "--set",
        "state_dim=4,action_dim=1",
        "--input",
        &input,
    ]));
    assert_eq!(v.last().unwrap()["summary"], true);
    let typo = nsrl(&[
        "detect",
        "--detector",
        "cusum",
        "--set",
        "h=abc",
        "--input",
        &input,
    ]);
    fails_with(&typo, "`h`");
    fails_with(&typo, "allowed: a number");
    fails_with(
        &nsrl(&[
            "detect",
            "--detector",
            "mmd",
            "--set",
            "permutations=100000000",
            "--input",
            &input,
        ]),
        "MAX_PERMUTATIONS",
    );
}

/// Issue 16: tolerances near i64::MAX overflowed; negative ones and bad
/// integers are one line naming the option.
#[test]
fn robust_extreme_tolerances_saturate() {
    let v = &json_lines(&nsrl(&[
        "eval",
        "f1",
        "--detections",
        "9223372036854775807,1",
        "--truth",
        "0",
        "--tolerance",
        "9223372036854775807",
        "--pre",
        "9223372036854775807",
    ]))[0];
    assert_eq!(v["true_positives"], 1);
    fails_with(
        &nsrl(&[
            "eval",
            "f1",
            "--detections",
            "1",
            "--truth",
            "0",
            "--tolerance",
            "-1",
        ]),
        "--tolerance",
    );
    let d = dir("tol");
    let input = write(&d, "x.csv", "1\n2\n3\n");
    let o = nsrl(&[
        "detect",
        "--detector",
        "cusum",
        "--input",
        &input,
        "--truth",
        "1",
        "--tolerance",
        "9223372036854775807",
        "--pre",
        "9223372036854775807",
    ]);
    assert_eq!(json_lines(&o).last().unwrap()["summary"], true);
    fails_with(
        &nsrl(&[
            "detect",
            "--detector",
            "cusum",
            "--input",
            &input,
            "--pre",
            "-2",
        ]),
        "--pre",
    );
    fails_with(
        &nsrl(&[
            "detect",
            "--detector",
            "cusum",
            "--input",
            &input,
            "--tolerance",
            "x",
        ]),
        "--tolerance",
    );
}

/// Issue 16: malformed, huge-shaped CSV files and non-UTF-8 paths are one
/// clear line.
#[test]
fn robust_bad_csv_and_paths_are_one_line() {
    let d = dir("badcsv");
    let wide = write(
        &d,
        "wide.csv",
        &format!("{}\n", vec!["1"; 10_001].join(",")),
    );
    fails_with(
        &nsrl(&["detect", "--detector", "cusum", "--input", &wide]),
        "at most 10000",
    );
    let ragged = write(&d, "ragged.csv", "1,2\n3\n");
    fails_with(
        &nsrl(&["detect", "--detector", "cusum", "--input", &ragged]),
        "line 2",
    );
    let bad = write(&d, "bad.csv", "1\n\"unterminated\n");
    let o = nsrl(&["detect", "--detector", "cusum", "--input", &bad]);
    assert_eq!(o.status.code(), Some(2));
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let p = std::ffi::OsStr::from_bytes(b"/nonexistent/\xff.csv");
        let o = Command::new(env!("CARGO_BIN_EXE_nsrl"))
            .args(["detect", "--detector", "cusum", "--input"])
            .arg(p)
            .output()
            .unwrap();
        fails_with(&o, "cannot read");
        let o = Command::new(env!("CARGO_BIN_EXE_nsrl"))
            .args(["stat", "welch", "--b", "x.csv", "--a"])
            .arg(p)
            .output()
            .unwrap();
        fails_with(&o, "cannot read");
    }
}

/// Issue 16: output never panics: a pipe closed early ends the program
/// quietly (exit 0), a full disk is one line and exit 2.
#[test]
fn robust_closed_or_full_stdout_does_not_panic() {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args(["detect", "--list"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away before any write
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        matches!(o.status.code(), Some(0) | None),
        "{:?} {err}",
        o.status
    );
    assert!(!err.contains("panicked"), "{err}");
    #[cfg(target_os = "linux")]
    {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_nsrl"))
            .args(["detect", "--list"])
            .stdout(full)
            .output()
            .unwrap();
        fails_with(&o, "cannot write to stdout");
    }
}
