//! `nsrl run --backend slurm`, `nsrl status` and `--resume` on a real
//! one-node Slurm cluster started by the tests ([`slurm_support`]; no mock
//! of sbatch): the runs of a job array are byte for byte the local runner's,
//! a cancelled task shows as cancelled and is the only one a resume
//! resubmits, and bad input is one line with exit code 2.
//!
//! Slurm missing is a failure that says what to install; `NSRL_SKIP_SLURM=1`
//! skips these tests.

mod slurm_support;

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

use slurm_support::{shared, skipped, Cluster};

/// `ppo` and `darl-plus`, 2 seeds, 300 episodes, with Table 3.1's stages
/// moved to episodes 100 and 200 (darl-plus detects both within a few
/// episodes). A run takes a second or two here.
const EXPERIMENT: &str = r#"name = "slurm-test"
env = "cartpole"
episodes = 300
seeds = 2
methods = ["ppo", "darl-plus"]
tolerance = 25

[env_overrides.schedule]
unit = "episodes"
change_points = [100, 200]
stages = [
  { gravity = 9.8, masspole = 0.1, force_mag = 10.0 },
  { gravity = 20.0, masspole = 10.0, force_mag = 10.0 },
  { gravity = 9.8, masspole = 0.1, force_mag = 30.0 },
]
"#;

/// The experiment's run folders, in (method, seed) order: the array tasks'
/// order.
const RUNS: [&str; 4] = [
    "cartpole__ppo__0",
    "cartpole__ppo__1",
    "cartpole__darl-plus__0",
    "cartpole__darl-plus__1",
];

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nsrl-slurm-test-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn nsrl(c: &Cluster, args: &[&str]) -> Output {
    c.cmd(env!("CARGO_BIN_EXE_nsrl"))
        .args(args)
        .output()
        .expect("runs the binary")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Submits the test experiment through Slurm into a fresh folder `name`:
/// the folder, its experiment folder and `nsrl run`'s output (checked to
/// have succeeded).
fn submit(c: &Cluster, name: &str) -> (PathBuf, PathBuf, Output) {
    let d = tmp(name);
    let out = d.join("out");
    let o = nsrl(
        c,
        &[
            "run",
            s(&experiment_file(&d)),
            "--backend",
            "slurm",
            "--out",
            s(&out),
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    (d, out, o)
}

/// The experiment file, written into `d`.
fn experiment_file(d: &Path) -> PathBuf {
    let f = d.join("experiment.toml.in");
    std::fs::write(&f, EXPERIMENT).unwrap();
    f
}

/// The experiment run by the local runner, once per cluster (the tests
/// sharing it compare with it).
fn reference(c: &Cluster) -> &Path {
    c.once.get_or_init(|| {
        let d = c.dir.join("reference");
        std::fs::create_dir_all(&d).unwrap();
        let out = d.join("out");
        let o = nsrl(
            c,
            &[
                "run",
                s(&experiment_file(&d)),
                "--out",
                s(&out),
                "--jobs",
                "2",
            ],
        );
        assert!(o.status.success(), "local run: {}", text(&o.stderr));
        out
    })
}

/// `summary.json` without what depends on the machine's speed.
fn summary_numbers(dir: &Path) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                for k in ["wall_s", "steps_per_s", "wall_s_per_run", "time_vs_ppo"] {
                    m.remove(k);
                }
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let p = dir.join("summary.json");
    let mut v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap();
    strip(&mut v);
    v
}

/// Every run's logs in `out` are byte-identical to the local run's, and
/// the summary has the same numbers.
fn assert_same_as_reference(c: &Cluster, out: &Path) {
    let r = reference(c);
    for run in RUNS {
        for f in [
            "episodes.csv",
            "detections.csv",
            "updates.csv",
            "config.toml",
        ] {
            let (a, b) = (r.join(run).join(f), out.join(run).join(f));
            let (a, b) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
            assert!(a == b, "{run}/{f} differs from the local run's");
        }
    }
    assert_eq!(summary_numbers(out), summary_numbers(r));
}

/// Polls `cond` every 20 ms for up to `secs` seconds.
fn wait_for(secs: u64, what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(
            t0.elapsed() < Duration::from_secs(secs),
            "{what}: not after {secs} s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `nsrl status DIR`'s state of each run.
fn states(c: &Cluster, dir: &Path) -> (Option<i32>, Vec<(String, String)>, String) {
    let o = nsrl(c, &["status", s(dir)]);
    let out = text(&o.stdout);
    let runs = out
        .lines()
        .filter(|l| l.starts_with("  "))
        .map(|l| {
            let mut w = l.split_whitespace();
            (w.next().unwrap().to_string(), w.next().unwrap().to_string())
        })
        .collect();
    (o.status.code(), runs, out + &text(&o.stderr))
}

/// One line on stderr with every word, exit code 2.
fn assert_refused(o: &Output, words: &[&str]) {
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}{}", text(&o.stdout));
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    for w in words {
        assert!(e.contains(w), "{e} lacks {w}");
    }
}

fn submission_tasks(dir: &Path) -> Vec<serde_json::Value> {
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("backend.json")).unwrap()).unwrap();
    assert_eq!(rec["backend"], "slurm");
    rec["submissions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["tasks"].clone())
        .collect()
}

#[test]
fn runs_through_slurm_equal_the_local_runs() {
    if skipped() {
        return;
    }
    let c = shared();
    let (d, out, o) = submit(&c, "same");
    let said = text(&o.stdout);
    assert!(
        said.contains("submitted 4 run(s) in 4 task(s)") && said.contains("nsrl status"),
        "{said}"
    );
    assert_eq!(
        submission_tasks(&out),
        [serde_json::json!(RUNS.map(|r| [r]))]
    );
    wait_for(180, "every run done", || states(&c, &out).0 == Some(0));
    let (_, runs, all) = states(&c, &out);
    assert_eq!(runs.len(), 4, "{all}");
    assert!(runs.iter().all(|(_, st)| st == "done"), "{all}");
    // The report job rebuilds summary.json after the array.
    wait_for(60, "the report job's summary.json", || {
        out.join("summary.json").exists() && out.join("report.md").exists()
    });
    assert_same_as_reference(&c, &out);
    // Each task logs into slurm/logs/, where the status reads them.
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("backend.json")).unwrap()).unwrap();
    let job = rec["submissions"][0]["array_job"].as_str().unwrap();
    let log = std::fs::read_to_string(out.join(format!("slurm/logs/{job}_0.out"))).unwrap();
    assert!(
        log.contains("cartpole__ppo__0: done, 300 episodes"),
        "{log}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_cancelled_task_shows_as_cancelled_and_resume_reruns_only_it() {
    if skipped() {
        return;
    }
    let c = shared();
    let (d, out, _) = submit(&c, "cancel");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("backend.json")).unwrap()).unwrap();
    let job = rec["submissions"][0]["array_job"]
        .as_str()
        .unwrap()
        .to_string();
    // Cancel darl-plus seed 0 (task 2) once it has logged 50 episodes.
    let victim = out.join(RUNS[2]);
    wait_for(180, "darl-plus seed 0 logging", || {
        std::fs::read_to_string(victim.join("episodes.csv"))
            .map(|t| t.lines().count() > 50)
            .unwrap_or(false)
    });
    let o = c.slurm("scancel", &[&format!("{job}_2")]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        !victim.join("run.json").exists(),
        "the run finished before it could be cancelled; raise the budget"
    );
    let before = std::fs::read_to_string(victim.join("episodes.csv")).unwrap();
    // The other three finish; the cancelled one stays cancelled.
    wait_for(180, "the other tasks ending", || {
        let (_, runs, _) = states(&c, &out);
        runs.iter().all(|(_, st)| st == "done" || st == "cancelled")
    });
    let (code, runs, all) = states(&c, &out);
    assert_eq!(code, Some(1), "not all done: {all}");
    for (name, st) in &runs {
        let want = if name == RUNS[2] { "cancelled" } else { "done" };
        assert_eq!(st, want, "{name}: {all}");
    }
    assert!(
        all.contains("CANCELLED") && all.contains("--resume"),
        "the cancelled run's last stderr line and what to do: {all}"
    );
    // The local backend does not touch a Slurm folder.
    assert_refused(
        &nsrl(&c, &["run", "--resume", s(&out)]),
        &["slurm backend", "--backend slurm"],
    );
    let done: Vec<Vec<u8>> = [0, 1, 3]
        .iter()
        .map(|&i| std::fs::read(out.join(RUNS[i]).join("run.json")).unwrap())
        .collect();
    c.wait_idle(120);
    let o = nsrl(&c, &["run", "--resume", s(&out), "--backend", "slurm"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let said = text(&o.stdout);
    assert!(
        said.contains("submitted 1 run(s) in 1 task(s)") && said.contains("3 finished run(s) kept"),
        "{said}"
    );
    let subs = submission_tasks(&out);
    assert_eq!(subs.len(), 2);
    assert_eq!(
        subs[1],
        serde_json::json!([[RUNS[2]]]),
        "only the cancelled run"
    );
    wait_for(180, "every run done", || states(&c, &out).0 == Some(0));
    c.wait_idle(60);
    // The rows logged before the cancel were kept, the finished runs were
    // not redone, and everything equals an uninterrupted run.
    let after = std::fs::read_to_string(victim.join("episodes.csv")).unwrap();
    let kept = before.rfind('\n').map(|i| &before[..=i]).unwrap_or("");
    assert!(
        after.starts_with(kept),
        "rows logged before the cancel changed"
    );
    for (k, &i) in [0, 1, 3].iter().enumerate() {
        assert_eq!(
            std::fs::read(out.join(RUNS[i]).join("run.json")).unwrap(),
            done[k],
            "{} was redone",
            RUNS[i]
        );
    }
    assert_same_as_reference(&c, &out);
    // Everything finished: a resume submits nothing and rebuilds the report.
    let o = nsrl(&c, &["run", "--resume", s(&out), "--backend", "slurm"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("nothing to submit"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(submission_tasks(&out).len(), 2);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn bad_input_is_one_line_and_exit_code_2_and_loses_nothing() {
    if skipped() {
        return;
    }
    let c = shared();
    let d = tmp("bad");
    // Ten-episode runs: milliseconds each.
    let tiny = d.join("tiny.toml");
    std::fs::write(
        &tiny,
        EXPERIMENT
            .replace("episodes = 300", "episodes = 10")
            .replace("seeds = 2", "seeds = 3")
            .replace("[\"ppo\", \"darl-plus\"]", "[\"ppo\"]")
            .replace("[100, 200]", "[4, 8]"),
    )
    .unwrap();
    let run = |out: &Path, more: &[&str]| {
        let mut a = vec!["run", s(&tiny), "--out", s(out), "--backend", "slurm"];
        a.extend_from_slice(more);
        nsrl(&c, &a)
    };

    // No sbatch on PATH: nothing is written.
    let out = d.join("nosbatch");
    let o = c
        .cmd(env!("CARGO_BIN_EXE_nsrl"))
        .args(["run", s(&tiny), "--out", s(&out), "--backend", "slurm"])
        .env("PATH", d.join("empty"))
        .output()
        .unwrap();
    assert_refused(&o, &["sbatch", "PATH", "--backend local"]);
    assert!(!out.exists());

    // An unknown partition: named, with the cluster's.
    let out = d.join("partition");
    assert_refused(
        &run(&out, &["--partition", "nope"]),
        &["unknown partition 'nope'", "debug"],
    );
    assert!(!out.join("backend.json").exists());

    // A submission sbatch refuses: its reason, and the folder is nobody's.
    let out = d.join("rejected");
    assert_refused(
        &run(&out, &["--time", "bogus"]),
        &["sbatch refused", "time"],
    );
    assert!(!out.join("backend.json").exists());

    // A folder of the local backend is not taken over, and its finished
    // runs stay as they are.
    let out = d.join("local");
    let o = nsrl(&c, &["run", s(&tiny), "--out", s(&out)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let rj = std::fs::read(out.join("cartpole__ppo__0/run.json")).unwrap();
    assert_refused(&run(&out, &[]), &["local backend", "nsrl run --resume"]);
    assert_refused(
        &nsrl(&c, &["run", "--resume", s(&out), "--backend", "slurm"]),
        &["local backend"],
    );
    assert_refused(&nsrl(&c, &["run-task", s(&out), "0"]), &["local backend"]);
    assert_eq!(
        std::fs::read(out.join("cartpole__ppo__0/run.json")).unwrap(),
        rj
    );
    let (code, runs, all) = states(&c, &out);
    assert_eq!(code, Some(0), "{all}");
    assert_eq!(runs.len(), 3, "{all}");

    // Several runs per task; a held submission is still queued, so a
    // second one is refused until it is cancelled.
    let out = d.join("held");
    let o = run(&out, &["--runs-per-task", "2", "--sbatch-arg=--hold"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        submission_tasks(&out),
        [serde_json::json!([
            ["cartpole__ppo__0", "cartpole__ppo__1"],
            ["cartpole__ppo__2"]
        ])]
    );
    let (code, runs, all) = states(&c, &out);
    assert_eq!(code, Some(1));
    assert!(runs.iter().all(|(_, st)| st == "pending"), "{all}");
    assert_refused(
        &nsrl(&c, &["run", "--resume", s(&out), "--backend", "slurm"]),
        &["still has 2 task(s) queued or running", "scancel"],
    );
    assert_refused(&nsrl(&c, &["run", "--resume", s(&out)]), &["slurm backend"]);
    assert_refused(
        &nsrl(&c, &["run-task", s(&out), "3"]),
        &["run index 3", "0..=2"],
    );
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("backend.json")).unwrap()).unwrap();
    let held = rec["submissions"][0]["array_job"]
        .as_str()
        .unwrap()
        .to_string();
    let report = rec["submissions"][0]["report_job"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(c.slurm("scancel", &[&held, &report]).status.success());
    wait_for(60, "the held jobs leaving", || {
        let o = c.slurm(
            "squeue",
            &["-h", "-j", &format!("{held},{report}"), "-o", "%i"],
        );
        o.stdout.iter().all(u8::is_ascii_whitespace)
    });
    // Cancelled while pending: no log, but the queue remembers.
    let (_, runs, all) = states(&c, &out);
    assert!(runs.iter().all(|(_, st)| st == "cancelled"), "{all}");
    // Resubmitted without the hold (the options given replace the earlier
    // ones): the three runs in two tasks of two runs per task.
    let o = nsrl(
        &c,
        &[
            "run",
            "--resume",
            s(&out),
            "--backend",
            "slurm",
            "--sbatch-arg=--comment=again",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        submission_tasks(&out)[1],
        serde_json::json!([
            ["cartpole__ppo__0", "cartpole__ppo__1"],
            ["cartpole__ppo__2"]
        ])
    );
    wait_for(120, "the grouped runs", || states(&c, &out).0 == Some(0));

    // A task the controller has forgotten (accounting disabled): its log
    // decides, and the status says where the state came from.
    let out = d.join("forgotten");
    std::fs::create_dir_all(out.join("slurm/logs")).unwrap();
    std::fs::copy(d.join("held/experiment.toml"), out.join("experiment.toml")).unwrap();
    std::fs::write(
        out.join("backend.json"),
        r#"{"backend":"slurm","submissions":[{"array_job":"987654","report_job":null,"submitted_at":0.0,
        "tasks":[["cartpole__ppo__0"],["cartpole__ppo__1"],["cartpole__ppo__2"]],"options":{"partition":null,"time":null,"cpus_per_task":null,"mem":null,"sbatch_args":[],"runs_per_task":null}}]}"#,
    )
    .unwrap();
    std::fs::write(
        out.join("slurm/logs/987654_0.err"),
        "slurmstepd-vm: error: *** JOB 9 ON vm CANCELLED AT 2026-12-15T06:04:07 ***\n",
    )
    .unwrap();
    std::fs::write(
        out.join("slurm/logs/987654_1.err"),
        "error: run ppo seed 1 failed: env: boom\n",
    )
    .unwrap();
    let (code, runs, all) = states(&c, &out);
    assert_eq!(code, Some(1));
    let st: Vec<&str> = runs.iter().map(|(_, s)| s.as_str()).collect();
    assert_eq!(st, ["cancelled", "failed", "failed"], "{all}");
    assert!(
        all.contains("accounting is disabled")
            && all.contains("error: run ppo seed 1 failed: env: boom"),
        "{all}"
    );
    c.wait_idle(60);
    std::fs::remove_dir_all(&d).ok();
}
