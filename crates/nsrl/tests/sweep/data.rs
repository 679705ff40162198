//! Inputs the sweep writes for its rows: streams, transitions, experiment files, detectors.

/// Small deterministic noise in [-0.5, 0.5).
pub(crate) fn noise(i: usize) -> f64 {
    ((i * 7919 + 13) % 101) as f64 / 101.0 - 0.5
}

/// A scalar stream of `n` rows with a header; the mean jumps by 5 at n/2.
pub(crate) fn scalar(n: usize) -> String {
    let mut s = String::from("x\n");
    for i in 0..n {
        let shift = if i >= n / 2 { 5.0 } else { 0.0 };
        s.push_str(&format!("{}\n", shift + noise(i)));
    }
    s
}

/// `n` rows of `dim` columns, no header; the mean jumps by 3 at n/2.
pub(crate) fn multi(n: usize, dim: usize) -> String {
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
pub(crate) fn compositional(n: usize) -> String {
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
pub(crate) fn grouped(episodes: usize, per: usize, dim: usize) -> String {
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
pub(crate) fn transitions(episodes: usize, per: usize, dim: usize) -> String {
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
pub(crate) fn tiny(name: &str, episodes: u64, methods: &str) -> String {
    format!(
        "name = \"{name}\"\nenv = \"cartpole\"\nepisodes = {episodes}\nseeds = 1\nmethods = [{methods}]\ntolerance = 5\n"
    )
}

/// A tiny experiment with a schedule on `cartpole`: change points and
/// stages as given (TOML), 120 episodes.
pub(crate) fn scheduled(change_points: &str, stages: &str) -> String {
    format!(
        "name = \"sched\"\nenv = \"cartpole\"\nepisodes = 120\nseeds = 1\nmethods = [\"ppo\"]\n\n[env_overrides.schedule]\nunit = \"episodes\"\nchange_points = {change_points}\nstages = {stages}\n"
    )
}

pub(crate) const STAGES3: &str = "[{ gravity = 9.8 }, { gravity = 20.0 }, { gravity = 9.8 }]";

/// Every detector: id, a valid input file, `--set` options that make it
/// valid (may be empty), an unknown key's expected allowed key, a value of
/// the wrong type (key=value), an out-of-range value (key=value).
pub(crate) struct Det {
    pub(crate) id: &'static str,
    pub(crate) data: String,
    pub(crate) set: &'static str,
    pub(crate) known_key: &'static str,
    pub(crate) wrong_type: &'static str,
    pub(crate) out_of_range: &'static str,
}

pub(crate) fn detectors() -> Vec<Det> {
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
