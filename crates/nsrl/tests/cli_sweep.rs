//! The bad-input sweep of issue 16: a table of command lines across every
//! subcommand, run against the built binary, each with the exit code it must
//! give and the word(s) its output must contain.
//!
//! For every row: no panic (no "panicked" on stderr, exit code not 101, not
//! killed by a signal), no hang (killed after [`DEADLINE`]), the expected exit
//! code, and for exit code 2 exactly one non-empty line on stderr (no usage
//! block after it) that contains every word. For exit code 0 the words must
//! be on stdout. All failing rows are reported together at the end.
//!
//! Rows are written as one string of whitespace-separated arguments:
//! `{d}` is the row's own temporary folder (its files are written there and
//! it is the working directory), `{s}` a folder shared by the rows marked
//! `shared` (run in table order), `''` an empty argument and `\xff` a
//! non-UTF-8 byte in an argument.

use std::ffi::OsString;
use std::os::unix::ffi::OsStringExt;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A row that runs longer than this is killed and reported as a hang.
const DEADLINE: Duration = Duration::from_secs(20);

/// One command line of the sweep.
struct Row {
    args: String,
    files: Vec<(String, Vec<u8>)>,
    stdin: Option<Vec<u8>>,
    code: i32,
    words: Vec<String>,
    /// Runs in table order with the other shared rows (they use `{s}`).
    shared: bool,
    /// A clap parse error (clap prints a usage block after its line).
    clap: bool,
    /// Runs under `ulimit -v` of this many KiB (rows whose input would
    /// make today's binary allocate without bound).
    vmem_kib: Option<u64>,
}

impl Row {
    fn f(mut self, name: &str, contents: impl AsRef<[u8]>) -> Self {
        self.files
            .push((name.to_string(), contents.as_ref().to_vec()));
        self
    }
    fn stdin(mut self, contents: impl AsRef<[u8]>) -> Self {
        self.stdin = Some(contents.as_ref().to_vec());
        self
    }
    fn shared(mut self) -> Self {
        self.shared = true;
        self
    }
    fn clap(mut self) -> Self {
        self.clap = true;
        self
    }
    fn vmem_kib(mut self, kib: u64) -> Self {
        self.vmem_kib = Some(kib);
        self
    }
}

fn row(code: i32, args: &str, words: &[&str]) -> Row {
    Row {
        args: args.to_string(),
        files: Vec::new(),
        stdin: None,
        code,
        words: words.iter().map(|w| w.to_string()).collect(),
        shared: false,
        clap: false,
        vmem_kib: None,
    }
}

/// A user error: exit code 2, one line on stderr with every word.
fn err(args: &str, words: &[&str]) -> Row {
    row(2, args, words)
}

/// A valid quick command: exit code 0, every word on stdout.
fn ok(args: &str, words: &[&str]) -> Row {
    row(0, args, words)
}

/// Small deterministic noise in [-0.5, 0.5).
fn noise(i: usize) -> f64 {
    ((i * 7919 + 13) % 101) as f64 / 101.0 - 0.5
}

/// A scalar stream of `n` rows with a header; the mean jumps by 5 at n/2.
fn scalar(n: usize) -> String {
    let mut s = String::from("x\n");
    for i in 0..n {
        let shift = if i >= n / 2 { 5.0 } else { 0.0 };
        s.push_str(&format!("{}\n", shift + noise(i)));
    }
    s
}

/// `n` rows of `dim` columns, no header; the mean jumps by 3 at n/2.
fn multi(n: usize, dim: usize) -> String {
    let mut s = String::new();
    for i in 0..n {
        let shift = if i >= n / 2 { 3.0 } else { 0.0 };
        let r: Vec<String> = (0..dim)
            .map(|j| format!("{}", shift + noise(i * dim + j)))
            .collect();
        s.push_str(&r.join(","));
        s.push('\n');
    }
    s
}

/// Compositional rows (positive, summing to 1) that change at n/2.
fn compositional(n: usize) -> String {
    let mut s = String::new();
    for i in 0..n {
        let base = if i >= n / 2 {
            [0.6, 0.3, 0.1]
        } else {
            [0.2, 0.3, 0.5]
        };
        let w: Vec<f64> = (0..3)
            .map(|j| base[j] * (1.0 + 0.2 * noise(i * 3 + j)))
            .collect();
        let t: f64 = w.iter().sum();
        s.push_str(&format!("{},{},{}\n", w[0] / t, w[1] / t, w[2] / t));
    }
    s
}

/// Episode-structured rows: `episodes` groups of `per` rows, the first
/// column the group index, then `dim` values that shift at half-way.
fn grouped(episodes: usize, per: usize, dim: usize) -> String {
    let mut s = String::new();
    for e in 0..episodes {
        let shift = if e >= episodes / 2 { 3.0 } else { 0.0 };
        for k in 0..per {
            let i = e * per + k;
            let r: Vec<String> = (0..dim)
                .map(|j| format!("{}", shift + noise(i * dim + j)))
                .collect();
            s.push_str(&format!("{e},{}\n", r.join(",")));
        }
    }
    s
}

/// Transitions `episode, s..., a, s'...` of a linear system whose gain on
/// the action changes at half-way (state of `dim` values, one action).
fn transitions(episodes: usize, per: usize, dim: usize) -> String {
    let mut s = String::new();
    for e in 0..episodes {
        let gain = if e >= episodes / 2 { 0.3 } else { 0.1 };
        for k in 0..per {
            let i = e * per + k;
            let st: Vec<f64> = (0..dim).map(|j| noise(i * dim + j)).collect();
            let a = noise(i * 31 + 7);
            let next: Vec<f64> = st
                .iter()
                .enumerate()
                .map(|(j, x)| 0.9 * x + gain * a + 0.001 * noise(i * 17 + j))
                .collect();
            let f = |v: &[f64]| {
                v.iter()
                    .map(|x| format!("{x}"))
                    .collect::<Vec<_>>()
                    .join(",")
            };
            s.push_str(&format!("{e},{},{a},{}\n", f(&st), f(&next)));
        }
    }
    s
}

/// A tiny stationary experiment file (one method, one seed).
fn tiny(name: &str, episodes: u64, methods: &str) -> String {
    format!(
        "name = \"{name}\"\nenv = \"cartpole\"\nepisodes = {episodes}\nseeds = 1\nmethods = [{methods}]\ntolerance = 5\n"
    )
}

/// A tiny experiment with a schedule on `cartpole`: change points and
/// stages as given (TOML), 120 episodes.
fn scheduled(change_points: &str, stages: &str) -> String {
    format!(
        "name = \"sched\"\nenv = \"cartpole\"\nepisodes = 120\nseeds = 1\nmethods = [\"ppo\"]\n\n[env_overrides.schedule]\nunit = \"episodes\"\nchange_points = {change_points}\nstages = {stages}\n"
    )
}

const STAGES3: &str = "[{ gravity = 9.8 }, { gravity = 20.0 }, { gravity = 9.8 }]";

/// Every detector: id, a valid input file, `--set` options that make it
/// valid (may be empty), an unknown key's expected allowed key, a value of
/// the wrong type (key=value), an out-of-range value (key=value).
struct Det {
    id: &'static str,
    data: String,
    set: &'static str,
    known_key: &'static str,
    wrong_type: &'static str,
    out_of_range: &'static str,
}

fn detectors() -> Vec<Det> {
    vec![
        Det {
            id: "policy-distance",
            data: scalar(300),
            set: "--set window=20",
            known_key: "window",
            wrong_type: "k=abc",
            out_of_range: "window=0",
        },
        Det {
            id: "mmd",
            data: grouped(20, 10, 2),
            set: "--set permutations=50",
            known_key: "permutations",
            wrong_type: "permutations=abc",
            out_of_range: "alpha=1.5",
        },
        Det {
            id: "behaviour-w1",
            data: grouped(20, 8, 2),
            set: "--set permutations=50,history=5,refractory=2",
            known_key: "refractory",
            wrong_type: "factor=abc",
            out_of_range: "permutations=1000000000",
        },
        Det {
            id: "surprise-welch",
            data: grouped(20, 10, 1),
            set: "",
            known_key: "alpha",
            wrong_type: "alpha=abc",
            out_of_range: "alpha=0",
        },
        Det {
            id: "bocpd",
            data: multi(200, 2),
            set: "",
            known_key: "max_run_length",
            wrong_type: "lambda=abc",
            out_of_range: "lambda=0.5",
        },
        Det {
            id: "crl-unsup",
            data: scalar(200),
            set: "",
            known_key: "threshold",
            wrong_type: "threshold=abc",
            out_of_range: "long=0",
        },
        Det {
            id: "odcp",
            data: compositional(200),
            set: "--set permutations=49",
            known_key: "min_window",
            wrong_type: "alpha=abc",
            out_of_range: "step=0",
        },
        Det {
            id: "wmmd",
            data: multi(200, 2),
            set: "--set permutations=50",
            known_key: "decay",
            wrong_type: "window=abc",
            out_of_range: "decay=1.5",
        },
        Det {
            id: "perm-kl",
            data: multi(200, 2),
            set: "--set permutations=50",
            known_key: "stride",
            wrong_type: "k=1.5",
            out_of_range: "k=0",
        },
        Det {
            id: "cusum",
            data: scalar(200),
            set: "",
            known_key: "warmup",
            wrong_type: "warmup=abc",
            out_of_range: "h=-1",
        },
        Det {
            id: "page-hinkley",
            data: scalar(200),
            set: "",
            known_key: "min_instances",
            wrong_type: "threshold=abc",
            out_of_range: "alpha=2",
        },
        Det {
            id: "adwin",
            data: scalar(200),
            set: "",
            known_key: "grace_period",
            wrong_type: "clock=abc",
            out_of_range: "delta=0",
        },
        Det {
            id: "dynamics-residual",
            data: transitions(20, 30, 1),
            set: "--set state_dim=1 --set action_dim=1",
            known_key: "state_dim",
            wrong_type: "ridge=abc",
            out_of_range: "state_dim=100000",
        },
    ]
}

fn table() -> Vec<Row> {
    let mut t: Vec<Row> = Vec::new();
    let s200 = scalar(200);
    let ab = "a.csv";
    let twocol = multi(40, 2);

    // ---------------------------------------------------------------- top level
    t.push(ok("--version", &["nsrl"]));
    t.push(err("frobnicate", &["frobnicate"]).clap());
    t.push(err("--frobnicate", &["--frobnicate"]).clap());

    // ---------------------------------------------------------------- env
    t.push(ok("env list", &["cartpole-ns", "gravity"]));
    t.push(ok("env list --json", &["cartpole"]));
    t.push(err("env lst", &["lst"]).clap());
    t.push(err("env list --jsn", &["--jsn"]).clap());
    t.push(
        ok(
            "env replay --env cartpole --state 0.01,0,0.02,0 --actions {d}/a.txt",
            &["\"reward\""],
        )
        .f("a.txt", "0\n1\n1\n"),
    );
    t.push(
        ok("env replay --env cartpole-ns --actions -", &["\"stage\""]).stdin("0\n1\n# c\n\n1\n"),
    );
    t.push(
        ok(
            "env replay --env pendulum --actions {d}/a.txt",
            &["\"obs\""],
        )
        .f("a.txt", "0.5\n-1.0\n"),
    );
    t.push(
        err(
            "env replay --env cartpol --actions {d}/a.txt",
            &["cartpol", "cartpole-ns"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(err(
        "env replay --env cartpole --actions {d}/missing.txt",
        &["missing.txt"],
    ));
    t.push(
        err(
            "env replay --env cartpole --actions {d}/a.txt",
            &["2", "Discrete"],
        )
        .f("a.txt", "0\n2\n"),
    );
    t.push(err("env replay --env cartpole --actions {d}/a.txt", &["abc"]).f("a.txt", "0\nabc\n"));
    t.push(err("env replay --env cartpole --actions {d}/a.txt", &["0.5"]).f("a.txt", "0.5\n"));
    t.push(err("env replay --env cartpole --actions {d}/a.txt", &["-1"]).f("a.txt", "-1\n"));
    t.push(
        err("env replay --env cartpole --actions {d}/a.txt", &["UTF-8"])
            .f("a.txt", b"0\n\xff\xfe\n"),
    );
    t.push(
        err(
            "env replay --env mountaincar-continuous --actions {d}/a.txt",
            &["line 1", "1", "got 2"],
        )
        .f("a.txt", "0.5,0.5\n"),
    );
    t.push(
        err(
            "env replay --env mountaincar-continuous --actions {d}/a.txt",
            &["nan"],
        )
        .f("a.txt", "nan\n"),
    );
    t.push(
        err(
            "env replay --env cartpole --params gravity=abc --actions {d}/a.txt",
            &["gravity", "abc"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(
        err(
            "env replay --env cartpole --params gravty=20 --actions {d}/a.txt",
            &["gravty", "gravity"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(
        err(
            "env replay --env cartpole --params gravity=1e300 --actions {d}/a.txt",
            &["gravity"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(
        err(
            "env replay --env cartpole --params gravity=nan --actions {d}/a.txt",
            &["gravity", "finite"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(
        err(
            "env replay --env cartpole --params gravity --actions {d}/a.txt",
            &["name=value"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(
        err(
            "env replay --env cartpole --state 0.01,0,0.02 --actions {d}/a.txt",
            &["state", "4"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(
        err(
            "env replay --env cartpole --state a,b,c,d --actions {d}/a.txt",
            &["state", "a"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(
        err(
            "env replay --env cartpole --state inf,0,0,0 --actions {d}/a.txt",
            &["state", "finite"],
        )
        .f("a.txt", "0\n"),
    );
    t.push(err("env replay --env cartpole", &["--actions"]).clap());
    t.push(err("env replay --env cartpole --seed -1 --actions -", &["-1"]).clap());
    t.push(
        ok(
            "env replay --env cartpole --actions {d}/\\xff.txt",
            &["\"reward\""],
        )
        .f("\\xff.txt", "0\n"),
    );

    // ---------------------------------------------------------------- train
    t.push(ok(
        "train --env cartpole --steps 256 --seed 1 --out {d}/run",
        &["run"],
    ));
    t.push(err(
        "train --env cartpole --algo dqn --out {d}/run",
        &["dqn", "ppo"],
    ));
    t.push(err(
        "train --env cartpole --preset sb4 --out {d}/run",
        &["sb4", "sb3", "cleanrl", "thesis"],
    ));
    t.push(err(
        "train --env cartpol --steps 256 --out {d}/run",
        &["cartpol", "cartpole-ns"],
    ));
    t.push(err("train --steps 256 --out {d}/run", &["--env"]));
    t.push(err(
        "train --env cartpole --steps 0 --out {d}/run",
        &["steps"],
    ));
    t.push(err(
        "train --env cartpole --episodes 0 --out {d}/run",
        &["episodes"],
    ));
    t.push(err(
        "train --env cartpole --steps 18446744073709551615 --out {d}/run",
        &["steps"],
    ));
    t.push(err("train --env cartpole --steps abc", &["abc"]).clap());
    t.push(err("train --env cartpole --steps -5", &["-5"]).clap());
    t.push(
        err(
            "train --env cartpole --steps 10 --episodes 10",
            &["--episodes"],
        )
        .clap(),
    );
    t.push(err("train --env cartpole --seed abc", &["abc"]).clap());
    t.push(err("train --resume {d} --env cartpole", &["--env"]).clap());
    t.push(err(
        "train --env cartpole --config {d}/missing.toml --out {d}/run",
        &["missing.toml"],
    ));
    t.push(
        err(
            "train --env cartpole --config {d}/c.toml --out {d}/run",
            &["lerning_rate"],
        )
        .f("c.toml", "[ppo]\nlerning_rate = 0.001\n"),
    );
    t.push(
        err(
            "train --env cartpole --config {d}/c.toml --out {d}/run",
            &["gamma"],
        )
        .f("c.toml", "[ppo]\ngamma = 1.5\n"),
    );
    t.push(
        err(
            "train --env cartpole --config {d}/c.toml --out {d}/run",
            &["learning_rate"],
        )
        .f("c.toml", "[ppo]\nlearning_rate = \"fast\"\n"),
    );
    t.push(
        err(
            "train --env cartpole --config {d}/c.toml --out {d}/run",
            &["n_steps"],
        )
        .f("c.toml", "[ppo]\nn_steps = 0\n"),
    );
    t.push(
        err(
            "train --env cartpole --config {d}/c.toml --out {d}/run",
            &["frobnicate"],
        )
        .f("c.toml", "frobnicate = 1\n"),
    );
    t.push(
        err("train --config {d}/c.toml --out {d}/run", &["nope"]).f("c.toml", "env = \"nope\"\n"),
    );
    t.push(
        err(
            "train --env cartpole --config {d}/c.toml --out {d}/run",
            &["c.toml"],
        )
        .f("c.toml", "[ppo\ngamma = \n"),
    );
    t.push(
        err(
            "train --env cartpole --config {d}/c.toml --out {d}/run",
            &["UTF-8"],
        )
        .f("c.toml", b"[ppo]\ngamma = 0.9 # \xff\xfe\n"),
    );
    t.push(err("train --resume {d}", &["config.toml"]));
    t.push(err("train --resume {d}/nothing", &["nothing"]));
    t.push(
        err("train --env cartpole --steps 256 --out {d}/file", &["file"]).f("file", "not a folder"),
    );

    // ---------------------------------------------------------------- stat
    for stat in ["mmd", "wasserstein", "welch"] {
        let one = scalar(30);
        let other = scalar(40);
        t.push(
            ok(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["statistic"],
            )
            .f("a.csv", &one)
            .f("b.csv", &other),
        );
        t.push(
            err(
                &format!("stat {stat} --a {{d}}/missing.csv --b {{d}}/b.csv"),
                &["missing.csv"],
            )
            .f("b.csv", &other),
        );
        t.push(
            err(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["a.csv", "empty"],
            )
            .f("a.csv", "")
            .f("b.csv", &other),
        );
        t.push(
            err(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["a.csv", "no data"],
            )
            .f("a.csv", "x\n")
            .f("b.csv", &other),
        );
        t.push(
            err(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["b.csv", "line 3"],
            )
            .f("a.csv", &one)
            .f("b.csv", "1\n2\n3,4\n5\n"),
        );
        t.push(
            err(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["a.csv", "abc"],
            )
            .f("a.csv", "1\n2\nabc\n")
            .f("b.csv", &other),
        );
        t.push(
            err(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["a.csv", "finite"],
            )
            .f("a.csv", "1\nNaN\n3\n")
            .f("b.csv", &other),
        );
        t.push(
            err(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["b.csv", "finite"],
            )
            .f("a.csv", &one)
            .f("b.csv", "1\n-inf\n3\n"),
        );
        t.push(
            err(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["a.csv", "UTF-8"],
            )
            .f("a.csv", b"1\n2\n\xff\xfe3\n")
            .f("b.csv", &other),
        );
        t.push(
            ok(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["statistic"],
            )
            .f("a.csv", "1e155\n0\n3e154\n")
            .f("b.csv", "0\n1\n2\n"),
        );
        t.push(
            ok(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["statistic"],
            )
            .f("a.csv", "1e308\n1.5e308\n1.2e308\n")
            .f("b.csv", "1.7e308\n1.1e308\n1.3e308\n"),
        );
        t.push(
            ok(
                &format!("stat {stat} --a {{d}}/a.csv --b {{d}}/b.csv"),
                &["statistic"],
            )
            .f("a.csv", "5e-324\n1e-320\n0\n")
            .f("b.csv", "2e-323\n0\n4e-322\n"),
        );
        t.push(err(&format!("stat {stat} --a {{d}}/a.csv"), &["--b"]).clap());
    }
    t.push(
        err("stat mmd --a {d}/a.csv --b {d}/b.csv", &["columns"])
            .f("a.csv", &twocol)
            .f("b.csv", scalar(20)),
    );
    t.push(
        err("stat wasserstein --a {d}/a.csv --b {d}/b.csv", &["columns"])
            .f("a.csv", scalar(20))
            .f("b.csv", &twocol),
    );
    t.push(
        err("stat welch --a {d}/a.csv --b {d}/b.csv", &["one column"])
            .f("a.csv", &twocol)
            .f("b.csv", &twocol),
    );
    t.push(
        err("stat welch --a {d}/a.csv --b {d}/b.csv", &["2"])
            .f("a.csv", "1\n")
            .f("b.csv", "2\n3\n"),
    );
    t.push(
        ok(
            "stat mmd --a {d}/a.csv --b {d}/b.csv --permutations 50 --seed 3",
            &["p_value"],
        )
        .f("a.csv", &twocol)
        .f("b.csv", multi(30, 2)),
    );
    t.push(
        err(
            "stat mmd --a {d}/a.csv --b {d}/b.csv --bandwidth 0",
            &["--bandwidth"],
        )
        .f(ab, &twocol)
        .f("b.csv", &twocol),
    );
    t.push(
        err(
            "stat mmd --a {d}/a.csv --b {d}/b.csv --bandwidth -1",
            &["--bandwidth"],
        )
        .f(ab, &twocol)
        .f("b.csv", &twocol),
    );
    t.push(
        err(
            "stat mmd --a {d}/a.csv --b {d}/b.csv --bandwidth nan",
            &["--bandwidth"],
        )
        .f(ab, &twocol)
        .f("b.csv", &twocol),
    );
    t.push(
        err(
            "stat mmd --a {d}/a.csv --b {d}/b.csv --permutations 1000000000000",
            &["permutations"],
        )
        .f(ab, &twocol)
        .f("b.csv", &twocol),
    );
    t.push(
        err(
            "stat mmd --a {d}/a.csv --b {d}/b.csv --permutations many",
            &["many"],
        )
        .clap(),
    );
    t.push(
        err(
            "stat mmd --a {d}/a.csv --b {d}/b.csv --groups {d}/ga.txt",
            &["FILE_A,FILE_B"],
        )
        .f(ab, &twocol)
        .f("b.csv", &twocol)
        .f("ga.txt", "a\n"),
    );
    t.push(
        err(
            "stat mmd --a {d}/a.csv --b {d}/b.csv --permutations 10 --groups {d}/ga.txt,{d}/gb.txt",
            &["ga.txt", "labels"],
        )
        .f(ab, &twocol)
        .f("b.csv", &twocol)
        .f("ga.txt", "a\nb\n")
        .f("gb.txt", "a\n".repeat(40)),
    );
    t.push(
        err("stat mmd --a {d}/a.csv --b {d}/b.csv", &["10000"])
            .f(ab, multi(6000, 1))
            .f("b.csv", multi(6000, 1)),
    );
    t.push(
        err(
            "stat wasserstein --a {d}/a.csv --b {d}/b.csv --order 3",
            &["--order", "1 or 2"],
        )
        .f(ab, &twocol)
        .f("b.csv", &twocol),
    );
    t.push(
        ok(
            "stat wasserstein --a {d}/a.csv --b {d}/b.csv --order 2 --permutations 20",
            &["p_value"],
        )
        .f(ab, &twocol)
        .f("b.csv", multi(30, 2)),
    );
    t.push(
        err("stat wasserstein --a {d}/a.csv --b {d}/b.csv", &["4000"])
            .f(ab, multi(2100, 1))
            .f("b.csv", multi(2100, 1)),
    );
    t.push(
        err("stat wasserstein --a {d}/a.csv --b {d}/b.csv", &["range"])
            .f(ab, "-1e308\n")
            .f("b.csv", "1e308\n"),
    );
    t.push(err("stat welch --a {d} --b {d}", &["directory"]));
    t.push(err("stat kl --a x --b y", &["kl"]).clap());

    // ---------------------------------------------------------------- detect
    t.push(ok("detect --list", &["page-hinkley", "dynamics-residual"]));
    t.push(
        err(
            "detect --detector nope --input {d}/x.csv",
            &["nope", "page-hinkley"],
        )
        .f("x.csv", &s200),
    );
    t.push(err("detect --detector cusum", &["--input"]).clap());
    for d in detectors() {
        let base = format!("detect --detector {} --input {{d}}/x.csv {}", d.id, d.set);
        t.push(ok(&base, &["\"summary\""]).f("x.csv", &d.data));
        t.push(err(&format!("{base} --set bogus=1"), &["bogus", d.known_key]).f("x.csv", &d.data));
        let key = d.wrong_type.split('=').next().unwrap();
        t.push(err(&format!("{base} --set {}", d.wrong_type), &[key]).f("x.csv", &d.data));
        let key = d.out_of_range.split('=').next().unwrap();
        t.push(err(&format!("{base} --set {}", d.out_of_range), &[key]).f("x.csv", &d.data));
    }
    let ph = "detect --detector page-hinkley --input {d}/x.csv";
    t.push(ok(&format!("{ph} --truth 100 --tolerance 20"), &["f1"]).f("x.csv", &s200));
    t.push(err(&ph.replace("x.csv", "missing.csv"), &["missing.csv"]));
    t.push(err(ph, &["x.csv", "empty"]).f("x.csv", ""));
    t.push(err(ph, &["x.csv", "no data"]).f("x.csv", "x\n"));
    t.push(err(ph, &["x.csv", "line 4"]).f("x.csv", "x\n1\n2\n3,3\n"));
    t.push(err(ph, &["x.csv", "finite"]).f("x.csv", "1\n2\nnan\n"));
    t.push(err(ph, &["x.csv", "finite"]).f("x.csv", "1\ninf\n2\n"));
    t.push(err(ph, &["x.csv", "finite"]).f("x.csv", "1\n2\n1e999\n"));
    t.push(err(ph, &["x.csv", "UTF-8"]).f("x.csv", b"1\n2\n\xc3\x28\n"));
    t.push(err(ph, &["x.csv", "columns"]).f("x.csv", multi(50, 2)));
    t.push(err(ph, &["x.csv", "abc"]).f("x.csv", "1\n2\nabc\n"));
    t.push(err(&format!("{ph} --truth 100,abc"), &["--truth", "abc"]).f("x.csv", &s200));
    t.push(
        err(
            &format!("{ph} --tolerance=-1 --truth 100"),
            &["--tolerance"],
        )
        .f("x.csv", &s200),
    );
    t.push(
        ok(
            &format!("{ph} --tolerance 9223372036854775807 --pre 9223372036854775807 --truth 100"),
            &["f1"],
        )
        .f("x.csv", &s200),
    );
    t.push(
        err(
            &format!("{ph} --set threshold"),
            &["threshold", "key=value"],
        )
        .f("x.csv", &s200),
    );
    t.push(err(&format!("{ph} --set =5"), &["empty key"]).f("x.csv", &s200));
    t.push(err(&format!("{ph} --set mode=sideways"), &["mode", "both"]).f("x.csv", &s200));
    t.push(err(&format!("{ph} --set threshold=nan"), &["threshold"]).f("x.csv", &s200));
    t.push(err(&format!("{ph} --set threshold=inf"), &["threshold"]).f("x.csv", &s200));
    t.push(err(&format!("{ph} --set min_instances=-5"), &["min_instances"]).f("x.csv", &s200));
    t.push(err(&format!("{ph} --set min_instances=1e3"), &["min_instances"]).f("x.csv", &s200));
    t.push(
        err(
            &format!("{ph} --set min_instances=99999999999999999999"),
            &["min_instances"],
        )
        .f("x.csv", &s200),
    );
    t.push(err(&format!("{ph} --seed -1"), &["-1"]).clap());
    t.push(
        ok(
            "detect --detector cusum --input {d}/\\xff.csv",
            &["\"summary\""],
        )
        .f("\\xff.csv", &s200),
    );
    t.push(
        ok(
            "detect --detector cusum --input {d}/x.csv",
            &["\"summary\""],
        )
        .f("x.csv", "1e300\n-1e300\n".repeat(50)),
    );
    t.push(
        ok(
            "detect --detector behaviour-w1 --input {d}/x.csv --set permutations=20",
            &["\"summary\""],
        )
        .f("x.csv", "0,1e155\n0,0\n1,0\n1,1\n2,1e155\n2,3\n3,0\n3,1\n"),
    );
    t.push(
        ok(
            "detect --detector wmmd --input {d}/x.csv --set permutations=20",
            &["\"summary\""],
        )
        .f("x.csv", "1e308\n-1e308\n".repeat(100)),
    );
    t.push(
        ok(
            "detect --detector dynamics-residual --set state_dim=4,action_dim=1 --input {d}/x.csv",
            &["\"summary\""],
        )
        .f("x.csv", transitions(20, 30, 4)),
    );
    // state_dim 0 (the default) infers the state from the columns.
    t.push(
        ok(
            "detect --detector dynamics-residual --input {d}/x.csv",
            &["\"summary\""],
        )
        .f("x.csv", transitions(20, 30, 1)),
    );
    t.push(
        err(
            "detect --detector dynamics-residual --input {d}/x.csv",
            &["x.csv", "columns", "state_dim"],
        )
        .f("x.csv", "0,0.1,0.2,0.3,0.4\n".repeat(40)),
    );
    t.push(
        err(
            "detect --detector dynamics-residual --set state_dim=2,action_dim=1 --input {d}/x.csv",
            &["columns"],
        )
        .f("x.csv", transitions(20, 30, 1)),
    );
    t.push(
        err(
            "detect --detector dynamics-residual --set state_dim=1,action_dim=1,action_encoding=ternary --input {d}/x.csv",
            &["action_encoding", "one-hot"],
        )
        .f("x.csv", transitions(20, 30, 1)),
    );
    t.push(
        err(
            "detect --detector mmd --input {d}/x.csv",
            &["x.csv", "episode"],
        )
        .f("x.csv", "0,1\n0,2\n2,1\n2,3\n1,1\n1,2\n"),
    );
    t.push(
        err(
            "detect --detector mmd --input {d}/x.csv",
            &["x.csv", "episode"],
        )
        .f("x.csv", "0,1\n0,2\n1.5,1\n1.5,3\n"),
    );
    t.push(
        err(
            "detect --detector surprise-welch --input {d}/x.csv",
            &["x.csv", "episode"],
        )
        .f("x.csv", "-1,1\n-1,2\n0,1\n0,3\n"),
    );
    t.push(
        err(
            "detect --detector bocpd --input {d}/x.csv --set rule=nope",
            &["rule", "map-drop"],
        )
        .f("x.csv", &s200),
    );
    t.push(
        err(
            "detect --detector mmd --input {d}/x.csv --set bandwidth=-2",
            &["bandwidth"],
        )
        .f("x.csv", grouped(20, 10, 2)),
    );
    t.push(
        err(
            "detect --detector wmmd --input {d}/x.csv --set window=100000000",
            &["window"],
        )
        .f("x.csv", &s200),
    );

    // A path is any bytes: a file whose name is not UTF-8 is read.
    t.push(
        ok("stat welch --a {d}/\\xff.csv --b {d}/b.csv", &["statistic"])
            .f("\\xff.csv", scalar(20))
            .f("b.csv", scalar(30)),
    );
    t.push(
        ok(
            "train --env cartpole --steps 256 --config {d}/\\xff.toml --out {d}/run",
            &["run"],
        )
        .f("\\xff.toml", "[ppo]\ngamma = 0.9\n"),
    );
    t.push(
        ok("run {d}/\\xff.toml --out {d}/out --jobs 1", &["report"])
            .f("\\xff.toml", tiny("u", 10, "\"ppo\"")),
    );

    // ---------------------------------------------------------------- eval f1
    t.push(err(
        "eval f1 --detections \\xff --truth 5",
        &["--detections", "UTF-8"],
    ));
    t.push(ok(
        "eval f1 --detections 505,1020,1300 --truth 500,1000 --tolerance 25",
        &["\"f1\""],
    ));
    t.push(ok(
        "eval f1 --detections '' --truth 500,1000",
        &["\"recall\""],
    ));
    t.push(err(
        "eval f1 --detections 5,abc --truth 5",
        &["--detections", "abc"],
    ));
    t.push(err(
        "eval f1 --detections 5 --truth 5,,x",
        &["--truth", "x"],
    ));
    t.push(err(
        "eval f1 --detections 5 --truth 99999999999999999999",
        &["--truth", "99999999999999999999"],
    ));
    t.push(err(
        "eval f1 --detections 5 --truth 5 --tolerance=-1",
        &["--tolerance"],
    ));
    t.push(err("eval f1 --detections 5 --truth 5 --pre=-1", &["--pre"]));
    t.push(ok(
        "eval f1 --detections 5 --truth 9223372036854775807 --tolerance 9223372036854775807 --pre 9223372036854775807",
        &["\"f1\""],
    ));
    t.push(ok(
        "eval f1 --detections -9223372036854775808,9223372036854775807 --truth -9223372036854775808 --tolerance 5",
        &["\"f1\""],
    ));
    // Unsorted true change points are scored as if sorted.
    t.push(ok(
        "eval f1 --detections 505,1002 --truth 1000,500 --tolerance 25",
        &["\"f1\":1.0"],
    ));
    t.push(err("eval f1 --detections 5", &["--truth"]).clap());
    t.push(err("eval f1 --detections 5 --truth 5 --tolerance x", &["x"]).clap());
    t.push(err("eval f2 --detections 5 --truth 5", &["f2"]).clap());

    // ---------------------------------------------------------------- run
    t.push(ok("run --list", &["chapter3-cartpole", "darl-plus"]));
    t.push(err(
        "run --preset chapter9",
        &["chapter9", "chapter3-cartpole", "chapter3-frequency"],
    ));
    t.push(err(
        "run --preset chapter3-cartpole --methods darl,dral",
        &["dral", "darl-plus"],
    ));
    t.push(err(
        "run --preset chapter3-cartpole --methods darl-oracle",
        &["darl-oracle", "not part of"],
    ));
    t.push(err(
        "run --preset chapter3-cartpole --methods ''",
        &["unknown method", "darl-plus"],
    ));
    t.push(err(
        "run --preset chapter3-cartpole --seeds 0",
        &["seeds", "1..=100"],
    ));
    t.push(err(
        "run --preset chapter3-cartpole --seeds 1000",
        &["seeds", "1..=100"],
    ));
    t.push(err(
        "run --preset chapter3-cartpole --episodes 0",
        &["episodes"],
    ));
    t.push(err(
        "run --preset chapter3-cartpole --episodes 18446744073709551615",
        &["episodes", "1000000"],
    ));
    t.push(err("run --preset chapter3-cartpole --jobs 0", &["jobs"]));
    t.push(err("run --preset chapter3-cartpole --seeds abc", &["abc"]).clap());
    t.push(err("run --resume {d} --preset chapter3-cartpole", &["--preset"]).clap());
    t.push(err("run {d}/nofile.toml", &["nofile.toml"]));
    t.push(
        err("run {d}/e.toml --preset chapter3-cartpole", &["--preset"])
            .f("e.toml", tiny("e", 10, "\"ppo\"")),
    );
    let base = tiny("bad", 10, "\"ppo\"");
    let exp =
        |text: String, words: &[&str]| err("run {d}/e.toml --out {d}/out", words).f("e.toml", text);
    t.push(exp(base.replace("tolerance", "tolerence"), &["tolerence"]));
    t.push(exp(
        base.replace("episodes = 10", "episodes = 5"),
        &["episodes", "10..=1000000"],
    ));
    t.push(exp(
        base.replace("episodes = 10", "episodes = 99999999999"),
        &["episodes", "10..=1000000"],
    ));
    t.push(exp(
        base.replace("episodes = 10", "episodes = -10"),
        &["episodes"],
    ));
    t.push(exp(
        base.replace("episodes = 10", "episodes = \"ten\""),
        &["episodes"],
    ));
    t.push(exp(
        base.replace("seeds = 1", "seeds = 0"),
        &["seeds", "1..=100"],
    ));
    t.push(exp(
        base.replace("seeds = 1", "seeds = 101"),
        &["seeds", "1..=100"],
    ));
    t.push(exp(
        base.replace("tolerance = 5", "tolerance = 20000"),
        &["tolerance", "10000"],
    ));
    t.push(exp(
        format!("{base}velocity_noise = -1.0\n"),
        &["velocity_noise"],
    ));
    t.push(exp(
        format!("{base}velocity_noise = nan\n"),
        &["velocity_noise"],
    ));
    t.push(exp(
        format!("{base}velocity_noise = 11.0\n"),
        &["velocity_noise"],
    ));
    t.push(exp(
        base.replace("\"cartpole\"", "\"cartpol\""),
        &["cartpol", "cartpole-ns"],
    ));
    t.push(exp(
        base.replace("[\"ppo\"]", "[\"dral\"]"),
        &["dral", "darl-plus"],
    ));
    t.push(exp(base.replace("[\"ppo\"]", "[]"), &["methods"]));
    t.push(exp(
        base.replace("name = \"bad\"", "name = \"\""),
        &["name"],
    ));
    t.push(exp(base.replace("name = \"bad\"\n", ""), &["name"]));
    t.push(exp(
        format!("{base}\n[method.nope]\nx = 1\n"),
        &["nope", "darl"],
    ));
    t.push(exp(
        format!("{base}\n[method.darl]\npolcy_window = 10\n"),
        &["polcy_window", "policy_window"],
    ));
    t.push(exp(
        format!("{base}\n[method.darl]\npolicy_window = 1\n"),
        &["method.darl.policy_window", "2..=100000"],
    ));
    t.push(exp(
        format!("{base}\n[method.darl]\npolicy_window = \"ten\"\n"),
        &["policy_window"],
    ));
    t.push(exp(
        format!("{base}\n[method.darl]\nmmd_alpha = 1.5\n"),
        &["mmd_alpha"],
    ));
    t.push(exp(
        format!("{base}\n[method.darl-plus]\ndetector = {{ bogus = 1 }}\n"),
        &["bogus"],
    ));
    t.push(exp(
        format!("{base}\n[method.gem]\nmemory_size = 0\n"),
        &["memory_size"],
    ));
    t.push(exp(
        format!("{base}\n[method.odcp]\npermutations = 1000000000\n"),
        &["permutations"],
    ));
    t.push(exp(
        format!("{base}\n[ppo]\npreset = \"sb4\"\n"),
        &["sb4", "sb3"],
    ));
    t.push(exp(
        format!("{base}\n[ppo]\nlerning_rate = 0.1\n"),
        &["lerning_rate"],
    ));
    t.push(exp(
        format!("{base}\n[ppo]\nlearning_rate = -1.0\n"),
        &["learning_rate"],
    ));
    t.push(exp(
        format!("{base}\n[ppo]\nbatch_size = 0\n"),
        &["batch_size"],
    ));
    t.push(exp(
        format!("{base}\n[ppo]\nn_steps = 99999999999\n"),
        &["n_steps"],
    ));
    t.push(exp(
        format!("{base}\n[env_overrides]\nfrobnicate = 1\n"),
        &["frobnicate"],
    ));
    t.push(exp(scheduled("[-5, 40]", STAGES3), &["change_points"]));
    t.push(exp(
        scheduled("[80, 40]", STAGES3),
        &["change_points", "increasing"],
    ));
    t.push(exp(scheduled("[40, 40]", STAGES3), &["change_points"]));
    t.push(exp(scheduled("[40]", STAGES3), &["stages"]));
    t.push(exp(scheduled("[40, 200]", STAGES3), &["200", "120"]));
    t.push(exp(
        scheduled("[40, 80]", "[{ gravty = 20.0 }, {}, {}]"),
        &["gravty", "gravity"],
    ));
    t.push(exp(
        scheduled("[40, 80]", "[{ gravity = -5.0 }, {}, {}]"),
        &["gravity"],
    ));
    t.push(exp(
        scheduled("[40, 80]", STAGES3).replace("\"episodes\"", "\"fortnights\""),
        &["fortnights", "episodes"],
    ));
    t.push(exp("name = \"x\"\nepisodes = [\n".to_string(), &["e.toml"]));
    t.push(exp(String::new(), &["e.toml"]));
    t.push(
        err("run {d}/e.toml --out {d}/out", &["e.toml", "UTF-8"])
            .f("e.toml", [base.as_bytes(), b"# \xff\xfe\n"].concat()),
    );
    t.push(
        err(
            "run {d}/e.toml --out {d}/out --methods dral",
            &["dral", "darl-plus"],
        )
        .f("e.toml", &base),
    );
    t.push(err("run --resume {d}/notexp", &["experiment.toml"]).f("notexp/hello.txt", "hello\n"));
    t.push(err("run --resume {d}/nothing", &["nothing"]));
    t.push(
        err("run --resume {d}/exp", &["experiment.toml"]).f("exp/experiment.toml", "garbage = [\n"),
    );
    // An experiment run into the shared folder, its report, a second run
    // with another configuration (refused), then the report and a resume
    // that must still work.
    t.push(
        ok("run {s}/a.toml --out {s}/exp --jobs 1", &["report"])
            .f("a.toml", tiny("a", 10, "\"ppo\""))
            .shared(),
    );
    t.push(ok("report {s}/exp", &["report"]).shared());
    t.push(
        err("run {s}/b.toml --out {s}/exp --jobs 1", &["different"])
            .f("b.toml", tiny("b", 12, "\"ppo\""))
            .shared(),
    );
    t.push(ok("report {s}/exp", &["report"]).shared());
    t.push(ok("run --resume {s}/exp --jobs 1", &["report"]).shared());
    t.push(
        err("run {s}/a.toml --out {s}/exp/ppo.txt", &["ppo.txt"])
            .f("exp/ppo.txt", "a file, not a folder")
            .shared(),
    );

    // ---------------------------------------------------------------- report
    t.push(err("report {d}", &["experiment.toml"]));
    t.push(err("report {d}/nothing", &["nothing"]));
    t.push(err("report", &["<DIR>"]).clap());
    t.push(err("report {d}/exp", &["experiment.toml"]).f("exp/experiment.toml", "name = 3\n"));
    t.push(err("report {d}/exp", &["runs"]).f("exp/experiment.toml", tiny("x", 10, "\"ppo\"")));

    // ---------------------------------------------------------------- bench
    t.push(ok(
        "bench env --env cartpole --steps 1000 --num-envs 2",
        &["steps_per_s"],
    ));
    t.push(err(
        "bench env --env nope --steps 10",
        &["nope", "cartpole"],
    ));
    t.push(err("bench env --steps 0", &["steps"]));
    t.push(err("bench env --num-envs 0 --steps 10", &["num-envs"]));
    t.push(err("bench env --steps 18446744073709551615", &["steps"]));
    t.push(err("bench env --num-envs 100000000 --steps 10", &["num-envs"]).vmem_kib(4 << 20));
    t.push(err("bench env --steps abc", &["abc"]).clap());
    t.push(err("bench ppo --presets sb4 --steps 256", &["sb4", "sb3"]));
    t.push(err(
        "bench ppo --engines turbo --steps 256",
        &["turbo", "fused"],
    ));
    t.push(err("bench ppo --steps 0", &["steps"]));
    t.push(err("bench ppo --steps 18446744073709551615", &["steps"]));
    t.push(err(
        "bench conv --thesis-iters 0",
        &["thesis-iters", "10000"],
    ));
    t.push(err(
        "bench conv --planet-iters 100000",
        &["planet-iters", "10000"],
    ));
    t.push(err("bench conv --threads 0", &["threads", "256"]));
    t.push(err("bench conv --threads 1000", &["threads", "256"]));
    t.push(err("bench detect --quik", &["--quik"]).clap());
    t.push(err("bench nope", &["nope"]).clap());
    t
}

/// Where a row ran, and what it gave.
struct Outcome {
    code: Option<i32>,
    signal: Option<i32>,
    hung: bool,
    stdout: String,
    stderr: String,
    secs: f64,
}

fn expand(tok: &str, d: &Path, s: &Path) -> OsString {
    if tok == "''" {
        return OsString::new();
    }
    os(&tok
        .replace("{d}", d.to_str().unwrap())
        .replace("{s}", s.to_str().unwrap()))
}

/// `t` with each `\xff` replaced by the byte 0xff (not UTF-8).
fn os(t: &str) -> OsString {
    let mut bytes = Vec::new();
    let mut rest = t;
    while let Some(i) = rest.find("\\xff") {
        bytes.extend_from_slice(&rest.as_bytes()[..i]);
        bytes.push(0xff);
        rest = &rest[i + 4..];
    }
    bytes.extend_from_slice(rest.as_bytes());
    OsString::from_vec(bytes)
}

fn run_row(r: &Row, d: &Path, s: &Path) -> Outcome {
    std::fs::create_dir_all(d).unwrap();
    let files_at = if r.shared { s } else { d };
    for (name, contents) in &r.files {
        let p = files_at.join(os(name));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, contents).unwrap();
    }
    let args: Vec<OsString> = r.args.split_whitespace().map(|t| expand(t, d, s)).collect();
    let io = std::env::temp_dir().join(format!(
        "nsrl-sweep-io-{}-{}",
        std::process::id(),
        d.file_name().unwrap().to_str().unwrap()
    ));
    std::fs::create_dir_all(&io).unwrap();
    let (out_p, err_p) = (io.join("stdout"), io.join("stderr"));
    let stdin = match &r.stdin {
        Some(text) => {
            let p = io.join("stdin");
            std::fs::write(&p, text).unwrap();
            Stdio::from(std::fs::File::open(p).unwrap())
        }
        None => Stdio::null(),
    };
    let t0 = Instant::now();
    let bin = env!("CARGO_BIN_EXE_nsrl");
    let mut cmd = match r.vmem_kib {
        Some(kib) => {
            let mut c = Command::new("sh");
            c.arg("-c")
                .arg(format!("ulimit -v {kib} && exec \"$0\" \"$@\""))
                .arg(bin);
            c
        }
        None => Command::new(bin),
    };
    let mut child = cmd
        .args(&args)
        .current_dir(d)
        .env("RAYON_NUM_THREADS", "1")
        .env_remove("NSRL_LOG")
        .stdin(stdin)
        .stdout(std::fs::File::create(&out_p).unwrap())
        .stderr(std::fs::File::create(&err_p).unwrap())
        .spawn()
        .expect("the nsrl binary starts");
    let mut hung = false;
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if t0.elapsed() > DEADLINE {
            hung = true;
            child.kill().ok();
            break child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let read =
        |p: &Path| String::from_utf8_lossy(&std::fs::read(p).unwrap_or_default()).into_owned();
    let o = Outcome {
        code: status.code(),
        signal: status.signal(),
        hung,
        stdout: read(&out_p),
        stderr: read(&err_p),
        secs: t0.elapsed().as_secs_f64(),
    };
    std::fs::remove_dir_all(&io).ok();
    o
}

/// What is wrong with an outcome (empty: the row passes).
fn problems(r: &Row, o: &Outcome) -> Vec<String> {
    let mut p = Vec::new();
    if o.hung {
        p.push(format!("hang: killed after {} s", DEADLINE.as_secs()));
    }
    if let Some(sig) = o.signal {
        if !o.hung {
            p.push(format!("killed by signal {sig}"));
        }
    }
    if o.stderr.contains("panicked") || o.code == Some(101) {
        p.push("panic".to_string());
    }
    if o.code != Some(r.code) && !o.hung {
        p.push(format!("exit code {:?}, expected {}", o.code, r.code));
    }
    if r.code == 0 {
        for w in &r.words {
            if !o.stdout.contains(w.as_str()) {
                p.push(format!("`{w}` not on stdout"));
            }
        }
    } else {
        let lines: Vec<&str> = o.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        if lines.len() != 1 {
            p.push(format!(
                "{} non-empty lines on stderr, expected 1",
                lines.len()
            ));
        }
        let first = lines.first().copied().unwrap_or("");
        for w in &r.words {
            if !first.contains(w.as_str()) {
                p.push(format!("`{w}` not in the stderr line"));
            }
        }
    }
    p
}

fn first_lines(text: &str, n: usize) -> String {
    let l: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let mut s = l.iter().take(n).copied().collect::<Vec<_>>().join(" ⏎ ");
    if l.len() > n {
        s.push_str(&format!(" ⏎ … ({} lines)", l.len()));
    }
    s
}

#[test]
fn bad_input_sweep_one_line_exit_2_no_panic_no_hang() {
    let rows = table();
    assert!(rows.len() >= 150, "only {} rows", rows.len());
    let root: PathBuf = std::env::temp_dir().join(format!("nsrl-cli-sweep-{}", std::process::id()));
    std::fs::remove_dir_all(&root).ok();
    let shared = root.join("shared");
    std::fs::create_dir_all(&shared).unwrap();

    let t0 = Instant::now();
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new((0..rows.len()).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    let dir_of = |i: usize| root.join(format!("r{i:03}"));
    std::thread::scope(|sc| {
        // The shared rows, in table order, on one thread.
        sc.spawn(|| {
            for (i, r) in rows.iter().enumerate().filter(|(_, r)| r.shared) {
                let o = run_row(r, &dir_of(i), &shared);
                results.lock().unwrap()[i] = Some(o);
            }
        });
        // The others, two at a time.
        for _ in 0..2 {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= rows.len() {
                    break;
                }
                if rows[i].shared {
                    continue;
                }
                let o = run_row(&rows[i], &dir_of(i), &shared);
                results.lock().unwrap()[i] = Some(o);
            });
        }
    });
    let results = results.into_inner().unwrap();

    let mut failures = Vec::new();
    let mut clap_rows = Vec::new();
    let mut slow = Vec::new();
    for (i, (r, o)) in rows.iter().zip(&results).enumerate() {
        let o = o.as_ref().expect("every row ran");
        let p = problems(r, o);
        let cmd = r.args.split_whitespace().next().unwrap_or("");
        let shown = r.args.replace("{d}", "D").replace("{s}", "S");
        if r.clap {
            clap_rows.push(format!(
                "  [{}] nsrl {shown}",
                if p.is_empty() {
                    "complies"
                } else {
                    "usage block"
                }
            ));
        }
        if o.secs > 5.0 {
            slow.push(format!("  {:.1} s  nsrl {shown}", o.secs));
        }
        if !p.is_empty() {
            failures.push(format!(
                "#{i:03} [{cmd}]{} nsrl {shown}\n      expected exit {} with {:?}; {}\n      exit {:?}{}; stderr: {}\n      stdout: {}",
                if r.clap { " (clap)" } else { "" },
                r.code,
                r.words,
                p.join("; "),
                o.code,
                o.signal.map_or(String::new(), |s| format!(" signal {s}")),
                first_lines(&o.stderr, 3),
                first_lines(&o.stdout, 1).chars().take(200).collect::<String>(),
            ));
        }
    }
    let total = t0.elapsed().as_secs_f64();
    println!(
        "{} rows, {} pass, {} fail, {total:.1} s",
        rows.len(),
        rows.len() - failures.len(),
        failures.len()
    );
    println!("clap parse-error rows:\n{}", clap_rows.join("\n"));
    if !slow.is_empty() {
        println!("slow rows:\n{}", slow.join("\n"));
    }
    std::fs::remove_dir_all(&root).ok();
    assert!(
        failures.is_empty(),
        "{} of {} rows fail ({total:.1} s):\n{}",
        failures.len(),
        rows.len(),
        failures.join("\n")
    );
}
