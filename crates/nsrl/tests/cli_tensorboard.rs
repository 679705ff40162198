//! The TensorBoard event files of `nsrl train` and `nsrl run` (issue 15),
//! read by TensorBoard's own `EventAccumulator`
//! (`scripts/check_tensorboard.py`): the tags of `episodes.csv`,
//! `updates.csv` and `detections.csv` and `ground_truth/stage`, each point
//! equal to its CSV row (as f32) at the row's env step, and after a resume
//! (a killed `nsrl train` continued from its checkpoint, an `nsrl run`
//! rerun from its seed) every row exactly once.
//!
//! Needs `python3` with the packages in `python/requirements.txt`
//! (tensorboard among them); without them the tests fail, they do not skip.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn nsrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args(args)
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("the nsrl binary runs")
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl-cli-tb-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `scripts/check_tensorboard.py` on `run`; returns the number of
/// points of each tag. Panics (the test fails) when python3 or tensorboard
/// is missing or the event file differs from the CSV files.
fn check_tb(run: &Path) -> serde_json::Map<String, serde_json::Value> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/check_tensorboard.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(run)
        .output()
        .expect(
            "python3 runs (install it and `python3 -m pip install -r python/requirements.txt`)",
        );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !err.contains("No module named"),
        "tensorboard (or numpy) is not importable: `python3 -m pip install -r python/requirements.txt`\n{err}"
    );
    // The script's message names the folder and the mismatch.
    assert!(out.status.success(), "{err}");
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value =
        serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"));
    v["tags"].as_object().unwrap().clone()
}

fn count(tags: &serde_json::Map<String, serde_json::Value>, tag: &str) -> u64 {
    tags.get(tag).and_then(|v| v.as_u64()).unwrap_or(0)
}

fn rows(p: &Path) -> usize {
    std::fs::read_to_string(p).unwrap().lines().count() - 1
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The only file in `run/tb`, with TensorBoard's kind of name.
fn event_file(run: &Path) -> PathBuf {
    let files: Vec<PathBuf> = std::fs::read_dir(run.join("tb"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    assert_eq!(
        files[0].file_name().unwrap().to_str(),
        Some("events.out.tfevents.0.nsrl")
    );
    files[0].clone()
}

#[test]
fn train_writes_its_csv_rows_as_scalars_and_a_resume_keeps_each_once() {
    let root = tmp("train");
    let cfg = root.join("ck.toml");
    std::fs::write(&cfg, "checkpoint_every = 1\n").unwrap();
    let args = |dir: &Path| -> Vec<String> {
        [
            "train",
            "--env",
            "cartpole",
            "--preset",
            "cleanrl",
            "--seed",
            "5",
            "--steps",
            "61440",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    // Uninterrupted.
    let a = root.join("a");
    let out = Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args(args(&a))
        .output()
        .unwrap();
    ok(&out);
    let tags = check_tb(&a);
    let (episodes, updates) = (rows(&a.join("episodes.csv")), rows(&a.join("updates.csv")));
    assert!(episodes > 100 && updates == 120, "{episodes} {updates}");
    for t in [
        "charts/episodic_return",
        "charts/episodic_length",
        "ground_truth/stage",
    ] {
        assert_eq!(count(&tags, t), episodes as u64, "{t}");
    }
    for t in [
        "losses/policy_loss",
        "losses/value_loss",
        "losses/entropy",
        "losses/approx_kl",
        "losses/clipfrac",
        "charts/learning_rate",
    ] {
        assert_eq!(count(&tags, t), updates as u64, "{t}");
    }
    assert!(
        !tags.contains_key("detect/change"),
        "a learner declares no change"
    );
    event_file(&a);

    // Killed once a checkpoint exists (maybe mid-record), then resumed: the
    // kept rows are written again from the CSV files, the rest appended.
    let c = root.join("c");
    let mut child = Command::new(env!("CARGO_BIN_EXE_nsrl"))
        .args(args(&c))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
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
    assert!(
        !c.join("run.json").exists(),
        "the run finished before it could be interrupted"
    );
    ok(&nsrl(&["train", "--resume", c.to_str().unwrap()]));
    assert_eq!(check_tb(&c), tags);
    for f in ["episodes.csv", "updates.csv"] {
        assert_eq!(read(&c.join(f)), read(&a.join(f)), "{f}");
    }
    event_file(&c);
    let _ = std::fs::remove_dir_all(root);
}

/// cli_run's tiny experiment: Table 3.1's stages with the changes at
/// episodes 40 and 80 of 120.
fn tiny_experiment(dir: &Path) -> PathBuf {
    let text = r#"name = "tb"
env = "cartpole"
episodes = 120
seeds = 1
methods = ["darl-plus", "restart-oracle"]
tolerance = 25

[env_overrides.schedule]
unit = "episodes"
change_points = [40, 80]
stages = [
  { gravity = 9.8, masspole = 0.1, force_mag = 10.0 },
  { gravity = 20.0, masspole = 10.0, force_mag = 10.0 },
  { gravity = 9.8, masspole = 0.1, force_mag = 30.0 },
]
"#;
    let p = dir.join("tb.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Keeps the header and the first `n` rows of a CSV file, plus a torn row.
fn cut(p: &Path, n: usize) {
    let text = read(p);
    let lines: Vec<&str> = text.lines().collect();
    let mut kept = lines[..=n.min(lines.len() - 1)].join("\n");
    kept.push_str("\n12,3");
    std::fs::write(p, kept).unwrap();
}

#[test]
fn run_writes_detections_and_ground_truth_and_a_rerun_resume_rewrites_the_file() {
    let d = tmp("run");
    let f = tiny_experiment(&d);
    let out = d.join("out");
    ok(&nsrl(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let plus = out.join("cartpole__darl-plus__0");
    let oracle = out.join("cartpole__restart-oracle__0");
    let tags = check_tb(&plus);
    assert_eq!(count(&tags, "charts/episodic_return"), 120);
    assert_eq!(count(&tags, "ground_truth/stage"), 120);
    let detections = rows(&plus.join("detections.csv")) as u64;
    assert!(detections > 0, "darl-plus declared no change");
    assert_eq!(count(&tags, "detect/change"), detections);
    assert_eq!(count(&tags, "detect/p_value"), detections);
    assert_eq!(count(&tags, "detect/score"), detections);
    assert!(count(&tags, "losses/approx_kl") > 0);
    // The true stages 0, 1, 2 are all there (the script checked each value
    // against episodes.csv).
    let stages: std::collections::BTreeSet<String> = read(&plus.join("episodes.csv"))
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().to_string())
        .collect();
    assert_eq!(stages.into_iter().collect::<Vec<_>>(), ["0", "1", "2"]);
    // The oracle declares the two true changes, with no p-value or score.
    let t = check_tb(&oracle);
    assert_eq!(count(&t, "detect/change"), 2);
    assert!(!t.contains_key("detect/p_value"), "{t:?}");

    // As if killed mid-way: run.json gone, the CSV files cut (a torn last
    // row each), the event file left with every scalar of the whole run.
    // The rerun regenerates the kept rows (checked, not written again) and
    // appends the rest: the event file must hold each row once.
    let csv: Vec<String> = ["episodes.csv", "updates.csv", "detections.csv"]
        .iter()
        .map(|f| read(&plus.join(f)))
        .collect();
    std::fs::remove_file(plus.join("run.json")).unwrap();
    cut(&plus.join("episodes.csv"), 50);
    cut(&plus.join("updates.csv"), 5);
    cut(&plus.join("detections.csv"), 0);
    ok(&nsrl(&["run", "--resume", out.to_str().unwrap()]));
    assert_eq!(check_tb(&plus), tags);
    for (i, name) in ["episodes.csv", "updates.csv", "detections.csv"]
        .iter()
        .enumerate()
    {
        assert_eq!(read(&plus.join(name)), csv[i], "{name}");
    }
    event_file(&plus);
    std::fs::remove_dir_all(&d).ok();
}
