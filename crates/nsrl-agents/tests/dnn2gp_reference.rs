//! DNN2GP and FDA's functional regulariser against PyTorch autograd.
//!
//! The vectors in `tests/data/dnn2gp/reference.json` come from
//! `scripts/gen_dnn2gp_reference.py` (PyTorch 2.15, float64 from float32
//! inputs; `vmap(jacrev)` Jacobians): an MLP policy (4 → 8 → 8 → 3 actions,
//! tanh, 6 states) and a conv policy (9 × 11 × 2 images, the thesis encoder
//! to 8 features, tanh, 8 hidden, 2 actions, 3 states). nsrl computes the
//! Jacobians, posterior precision, variances and kernels in f64 (compared at
//! relative 1e-6) and the regulariser in its f32 candle graph.

use nsrl_agents::adapters::functional::FunctionalPrior;
use nsrl_agents::dnn2gp::Dnn2Gp;
use nsrl_agents::policy::{ActorCritic, EncoderKind, NetConfig};
use nsrl_envs::Space;
use serde_json::Value;

fn load() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/dnn2gp/reference.json"
    );
    let text = std::fs::read_to_string(path)
        .expect("reference.json (run scripts/gen_dnn2gp_reference.py)");
    serde_json::from_str(&text).expect("reference.json parses")
}

/// All numbers of a (nested) array, flattened in order.
fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().expect("number")],
        other => panic!("not a number array: {other}"),
    }
}

fn close(what: &str, got: &[f64], want: &[f64], rel: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-300);
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= rel * (w.abs() + 1e-3 * scale),
            "{what}[{k}]: nsrl {g} vs PyTorch {w}"
        );
    }
}

struct Case {
    net: ActorCritic,
    gp: Dnn2Gp,
    theta: Vec<f32>,
    prev: Vec<f32>,
    obs: Vec<f32>,
    batch: usize,
    c: Value,
}

fn case(c: &Value) -> Case {
    let usize_of = |k: &str| c[k].as_u64().expect(k) as usize;
    let hidden: Vec<usize> = floats(&c["hidden"]).iter().map(|&h| h as usize).collect();
    let obs_dim = usize_of("obs_dim");
    let (space, cfg) = match &c["image"] {
        Value::Array(s) => {
            let shape: Vec<usize> = s.iter().map(|v| v.as_u64().unwrap() as usize).collect();
            let cfg = NetConfig {
                hidden_sizes: hidden,
                encoder: EncoderKind::Thesis,
                encoder_features: usize_of("encoder_features"),
                ..NetConfig::default()
            };
            let space = Space::Box {
                low: vec![0.0; obs_dim],
                high: vec![1.0; obs_dim],
                shape,
            };
            (space, cfg)
        }
        _ => {
            let cfg = NetConfig {
                hidden_sizes: hidden,
                ..NetConfig::default()
            };
            let space = Space::Box {
                low: vec![-10.0; obs_dim],
                high: vec![10.0; obs_dim],
                shape: vec![obs_dim],
            };
            (space, cfg)
        }
    };
    assert_eq!(c["activation"], "tanh");
    let act = Space::Discrete {
        n: usize_of("n_actions") as u64,
        start: 0,
    };
    let net = ActorCritic::new(&cfg, &space, &act).unwrap();
    let gp = Dnn2Gp::new(&net).unwrap();
    assert_eq!(gp.params(), usize_of("n_params"), "actor parameters");
    let full = |key: &str| {
        let mut t = vec![0f32; net.layout().len()];
        for (v, p) in t[gp.param_range()].iter_mut().zip(floats(&c[key])) {
            *v = p as f32;
        }
        t
    };
    let obs: Vec<f32> = floats(&c["obs"]).iter().map(|&v| v as f32).collect();
    Case {
        theta: full("params"),
        prev: full("prev_params"),
        batch: obs.len() / obs_dim,
        obs,
        gp,
        net,
        c: c.clone(),
    }
}

/// Jacobians, probabilities, posterior precision, variances, noise and
/// kernels equal PyTorch's at relative 1e-6.
#[test]
fn dnn2gp_matches_pytorch() {
    let r = load();
    for c in r["cases"].as_array().unwrap() {
        let k = case(c);
        let name = k.c["name"].as_str().unwrap().to_string();
        let j = k.gp.jacobians(&k.theta, &k.obs, k.batch).unwrap();
        close(
            &format!("{name} logits"),
            &j.logits,
            &floats(&k.c["logits"]),
            1e-6,
        );
        close(
            &format!("{name} probs"),
            &j.probs,
            &floats(&k.c["probs"]),
            1e-6,
        );
        close(
            &format!("{name} jacobian"),
            &j.jac,
            &floats(&k.c["jacobian"]),
            1e-6,
        );
        let prec = j.posterior_precision(k.c["delta"].as_f64().unwrap());
        close(
            &format!("{name} post_prec"),
            &prec,
            &floats(&k.c["post_prec"]),
            1e-6,
        );
        let m = j.marginals(&prec);
        close(&format!("{name} var"), &m.var, &floats(&k.c["var"]), 1e-6);
        close(
            &format!("{name} noise"),
            &m.noise,
            &floats(&k.c["noise"]),
            1e-6,
        );
        let kern: Vec<f64> = j.kernels(&prec, 0.0).concat();
        close(
            &format!("{name} kernel"),
            &kern,
            &floats(&k.c["kernel"]),
            1e-6,
        );
    }
}

/// The functional regulariser (Eq. 5.14 with the prior at `prev_params`)
/// and its gradient equal PyTorch autograd's (f32 graph: value 1e-4,
/// gradient 1e-3 relative to the largest entry's scale).
#[test]
fn functional_regulariser_matches_pytorch() {
    let r = load();
    for c in r["cases"].as_array().unwrap() {
        let k = case(c);
        let name = k.c["name"].as_str().unwrap().to_string();
        let prior = FunctionalPrior::new(
            &k.gp,
            &k.prev,
            &k.obs,
            k.batch,
            k.c["delta"].as_f64().unwrap(),
            k.c["eps"].as_f64().unwrap(),
            1.0,
        )
        .unwrap();
        let vars = k.net.vars(&k.theta).unwrap();
        let loss = prior.loss(&k.net, &vars).unwrap();
        let value = f64::from(loss.to_scalar::<f32>().unwrap());
        let want = k.c["reg"]["value"].as_f64().unwrap();
        assert!(
            (value - want).abs() <= 1e-4 * want.abs(),
            "{name}: R {value} vs {want}"
        );
        let grads = loss.backward().unwrap();
        let g = k.net.flat_grad(&vars, &grads).unwrap();
        let g: Vec<f64> = g[k.gp.param_range()]
            .iter()
            .map(|&v| f64::from(v))
            .collect();
        close(
            &format!("{name} reg grad"),
            &g,
            &floats(&k.c["reg"]["grad"]),
            1e-3,
        );
    }
}
