//! Rows of the bad-input sweep (see `cli_sweep.rs`): top level, env, train, stat.

use super::data::*;
use super::*;

/// The `top level` rows.
pub(crate) fn top_level(t: &mut Vec<Row>) {
    t.push(ok("--version", &["nsrl"]));
    t.push(err("frobnicate", &["frobnicate"]).clap());
    t.push(err("--frobnicate", &["--frobnicate"]).clap());
    // Backends (issue 14): refused before Slurm is asked anything.
    let p = "run --preset chapter3-cartpole";
    t.push(err(&format!("{p} --backend cloud"), &["cloud", "slurm"]).clap());
    t.push(err(
        &format!("{p} --backend slurm --jobs 2"),
        &["--jobs", "--backend local"],
    ));
    t.push(err(
        &format!("{p} --partition debug"),
        &["--partition", "--backend slurm"],
    ));
    t.push(err(
        &format!("{p} --backend local --sbatch-arg=--qos=x"),
        &["--sbatch-arg", "--backend slurm"],
    ));
    t.push(err(
        &format!("{p} --backend slurm --cpus-per-task 0 --out {{d}}/x"),
        &["--cpus-per-task", "1 or more"],
    ));
    t.push(err(
        &format!("{p} --backend slurm --runs-per-task 0 --out {{d}}/x"),
        &["--runs-per-task", "1..=10000"],
    ));
    t.push(err(
        &format!("{p} --backend slurm --partition '' --out {{d}}/x"),
        &["--partition", "non-empty"],
    ));
    t.push(err(&format!("{p} --cpus-per-task abc"), &["abc"]).clap());
    t.push(err("status {d}", &["experiment.toml"]));
    t.push(err("status", &["DIR"]).clap());
    t.push(err("run-task {d} 0", &["experiment.toml"]));
    t.push(err("run-task {d}", &["INDEX"]).clap());
    t.push(err("run-task {d} -1", &["-1"]).clap());
}

/// The `env` rows.
pub(crate) fn env(t: &mut Vec<Row>) {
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
}

/// The `train` rows.
pub(crate) fn train(t: &mut Vec<Row>) {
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
}

/// The `stat` rows.
pub(crate) fn stat(t: &mut Vec<Row>) {
    let ab = "a.csv";
    let twocol = multi(40, 2);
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
}
