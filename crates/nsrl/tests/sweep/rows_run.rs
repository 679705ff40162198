//! Rows of the bad-input sweep (see `cli_sweep.rs`): detect, eval f1, run, report, bench.

use super::data::*;
use super::*;

/// The `detect` rows.
pub(crate) fn detect(t: &mut Vec<Row>) {
    let s200 = scalar(200);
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
}

/// The `eval f1` rows.
pub(crate) fn eval_f1(t: &mut Vec<Row>) {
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
}

/// The `run` rows.
pub(crate) fn run(t: &mut Vec<Row>) {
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
}

/// The `report` rows.
pub(crate) fn report(t: &mut Vec<Row>) {
    t.push(err("report {d}", &["experiment.toml"]));
    t.push(err("report {d}/nothing", &["nothing"]));
    t.push(err("report", &["<DIR>"]).clap());
    t.push(err("report {d}/exp", &["experiment.toml"]).f("exp/experiment.toml", "name = 3\n"));
    t.push(err("report {d}/exp", &["runs"]).f("exp/experiment.toml", tiny("x", 10, "\"ppo\"")));
}

/// The `bench` rows.
pub(crate) fn bench(t: &mut Vec<Row>) {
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
    t.push(err(
        "bench baseline --reference /nonexistent/sb3.json",
        &["cannot read the reference", "/nonexistent/sb3.json"],
    ));
    t.push(err("bench baseline --seeds 0", &["--seeds"]));
}
