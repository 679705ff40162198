//! Native classic-control environments against Gymnasium 1.2.2, step for
//! step. The reference trajectories in `tests/data/classic_control.json`
//! come from `scripts/gen_classic_control.py` (Gymnasium and NumPy versions
//! are recorded in the file): several initial states, action sequences and
//! hidden-parameter settings per environment, including the three Table 3.1
//! CartPole stages. Each case is replayed from its recorded physical state
//! through `registry::make_with` (so the registered time limits apply too):
//! observations must lie within 1e-6 of Gymnasium's float32 observations,
//! rewards and termination/truncation flags must be identical.

use std::collections::BTreeMap;

use nsrl_envs::{registry, Action, EnvOverrides};
use serde_json::Value;

const DATA: &str = include_str!("data/classic_control.json");

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn native_envs_match_gymnasium_trajectories() {
    let data: Value = serde_json::from_str(DATA).unwrap();
    assert_eq!(data["gymnasium"], "1.2.2");
    let cases = data["cases"].as_array().unwrap();
    assert!(cases.len() >= 20);
    let mut seen = BTreeMap::new();
    let mut max_err = 0.0f64;
    for (ci, case) in cases.iter().enumerate() {
        let id = case["env"].as_str().unwrap();
        *seen.entry(id.to_string()).or_insert(0) += 1;
        let params: BTreeMap<String, f64> = case["params"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
            .collect();
        let ov = EnvOverrides {
            params,
            ..Default::default()
        };
        let mut env = registry::make_with(id, 0, &ov).unwrap();
        env.reset(Some(0)).unwrap();
        let obs0 = env.set_state(&floats(&case["state"])).unwrap();
        let want0 = floats(&case["obs0"]);
        for (a, b) in obs0.iter().zip(&want0) {
            assert!(
                (*a as f64 - b).abs() <= 1e-6,
                "case {ci} ({id}) obs0 {obs0:?} vs {want0:?}"
            );
        }
        let n = case["actions"].as_array().unwrap().len();
        for t in 0..n {
            let a = &case["actions"][t];
            let action = if let Some(i) = a.as_i64() {
                Action::Discrete(i)
            } else {
                Action::Continuous(floats(a).iter().map(|&x| x as f32).collect())
            };
            let s = env.step(&action).unwrap();
            let want = floats(&case["obs"][t]);
            assert_eq!(s.obs.len(), want.len());
            for (a, b) in s.obs.iter().zip(&want) {
                let e = (*a as f64 - b).abs();
                max_err = max_err.max(e);
                assert!(
                    e <= 1e-6,
                    "case {ci} ({id}, {}) step {t}: obs {:?} vs Gymnasium {want:?}",
                    case["policy"],
                    s.obs
                );
            }
            assert_eq!(
                s.reward,
                case["rewards"][t].as_f64().unwrap(),
                "case {ci} ({id}) step {t}: reward"
            );
            assert_eq!(
                s.terminated,
                case["terminated"][t].as_bool().unwrap(),
                "case {ci} ({id}) step {t}: terminated"
            );
            assert_eq!(
                s.truncated,
                case["truncated"][t].as_bool().unwrap(),
                "case {ci} ({id}) step {t}: truncated"
            );
        }
    }
    for id in [
        "cartpole",
        "acrobot",
        "mountaincar",
        "mountaincar-continuous",
        "pendulum",
    ] {
        assert!(
            seen.get(id).copied().unwrap_or(0) >= 3,
            "{id}: fewer than 3 cases"
        );
    }
    eprintln!("largest observation difference from Gymnasium: {max_err:e}");
}
