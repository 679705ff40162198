//! Issue 16's property suite for the experiment file: random text, and a
//! valid experiment with one field replaced by a random (often absurd)
//! value, parsed and checked by the registry. Nothing may panic: each input
//! is accepted or refused with one line naming the cause.

use nsrl_methods::config::ExperimentConfig;
use nsrl_methods::registry::Registry;
use proptest::prelude::*;

const GOOD: &str = r#"name = "x"
env = "cartpole-ns"
episodes = 1500
seeds = 2
methods = ["ppo", "darl", "darl-plus", "gem"]
tolerance = 25
velocity_noise = 0.0
[ppo]
preset = "thesis"
[method.darl]
policy_window = 250
[method.darl-plus]
confirm = 3
"#;

/// TOML values from ordinary to absurd.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| {
            if v.is_finite() {
                format!("{v:e}")
            } else if v.is_nan() {
                "nan".into()
            } else if v > 0.0 {
                "inf".into()
            } else {
                "-inf".into()
            }
        }),
        Just("18446744073709551615".to_string()),
        Just("-1".to_string()),
        Just("0".to_string()),
        Just("\"\"".to_string()),
        Just("\"darl\"".to_string()),
        Just("[]".to_string()),
        Just("[1, -2, 3]".to_string()),
        Just("{ a = 1 }".to_string()),
        Just("true".to_string()),
        "[a-z\\-]{0,12}".prop_map(|s| format!("\"{s}\"")),
    ]
}

fn key() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec![
        "episodes",
        "seeds",
        "first_seed",
        "tolerance",
        "velocity_noise",
        "policy_window",
        "confirm",
        "env",
        "methods",
        "name",
        "mmd_permutations",
        "n_steps",
        "preset",
        "nonsense",
    ])
}

fn check(text: &str) {
    let reg = Registry::builtin();
    match ExperimentConfig::from_toml(text) {
        Ok(cfg) => {
            if let Err(e) = reg.check(&cfg) {
                let m = e.to_string();
                assert!(!m.is_empty() && !m.contains('\n'), "{m:?}");
            }
        }
        Err(e) => {
            let m = e.to_string();
            assert!(!m.is_empty() && !m.contains('\n'), "{m:?}");
        }
    }
}

proptest! {
    // A fixed seed: the same cases on every run (no unseeded randomness).
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(16),
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_text_never_panics(text in "\\PC{0,200}") {
        check(&text);
    }

    #[test]
    fn any_field_with_any_value_is_accepted_or_named(k in key(), v in value()) {
        // Replace the first line that sets `k` (in any table), or add it at
        // the top and inside [ppo] and [method.darl].
        let mut lines: Vec<String> = GOOD.lines().map(String::from).collect();
        match lines.iter().position(|l| l.starts_with(&format!("{k} ="))) {
            Some(i) => lines[i] = format!("{k} = {v}"),
            None => {
                lines.insert(0, format!("{k} = {v}"));
            }
        }
        check(&lines.join("\n"));
        let nested = GOOD
            .replace("[ppo]\n", &format!("[ppo]\n{k} = {v}\n"))
            .replace("[method.darl]\n", &format!("[method.darl]\n{k} = {v}\n"));
        check(&nested);
    }
}

#[test]
fn the_valid_experiment_is_valid() {
    let cfg = ExperimentConfig::from_toml(GOOD).unwrap();
    Registry::builtin().check(&cfg).unwrap();
}
