//! nsrl's PlaNet world model against PyTorch: one update's loss parts and
//! the gradient of the total loss for every weight, from the same weights
//! and batch.
//!
//! The vectors in `tests/data/planet/reference.json` come from
//! `scripts/gen_planet_reference.py` (a PyTorch transcription of
//! Kaixhin/PlaNet's encoder, `TransitionModel` with a `GRUCell`,
//! `ObservationModel`, `RewardModel` and `main.py`'s loss; PyTorch 2.15,
//! evaluated in float64 from float32 weights and inputs), two cases: 64×64
//! images (4 convs, 4 transposed convs, batch 2 × 3 steps, 2-d actions) and
//! 32×32 (3 and 3, batch 2 × 4 steps, 1-d action), free nats between the
//! per-step KLs so the max clamps some steps and not others.

use candle_core::{Device, Tensor};
use nsrl_agents::planet::{PlanetConfig, SequenceBatch, WorldModel};
use serde_json::Value;

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number") as f32)
        .collect()
}

/// Largest absolute difference relative to the largest reference magnitude.
fn rel_err(got: &[f32], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len(), "length");
    let scale = want.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-30);
    got.iter()
        .zip(want)
        .fold(0f64, |m, (&a, &b)| m.max((a as f64 - b).abs()))
        / scale
}

fn run_case(case: &Value) {
    let name = case["name"].as_str().unwrap();
    let u = |k: &str| case[k].as_u64().unwrap() as usize;
    let (size, b, l, a) = (u("size"), u("batch"), u("length"), u("action_dim"));
    let c = &case["config"];
    let cu = |k: &str| c[k].as_u64().unwrap() as usize;
    let cf = |k: &str| c[k].as_f64().unwrap();
    let cfg = PlanetConfig {
        belief_size: cu("belief_size"),
        state_size: cu("state_size"),
        hidden_size: cu("hidden_size"),
        min_std: cf("min_std"),
        cnn_depth: cu("cnn_depth"),
        reward_layers: cu("reward_layers"),
        reward_units: cu("reward_units"),
        free_nats: cf("free_nats"),
        kl_scale: cf("kl_scale"),
        reward_scale: cf("reward_scale"),
        ..PlanetConfig::planet()
    };
    let model = WorldModel::new(&cfg, (3, size, size), a, 0).unwrap();
    let dev = Device::Cpu;
    let weights = case["weights"].as_object().unwrap();
    let vars = model.vars();
    assert_eq!(vars.len(), weights.len(), "{name}: same variables");
    for (k, v) in &vars {
        let w = &weights[k.as_str()];
        let shape: Vec<usize> = w["shape"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(v.dims(), shape.as_slice(), "{name}: shape of {k}");
        v.set(&Tensor::from_vec(floats(&w["values"]), shape, &dev).unwrap())
            .unwrap();
    }
    // Observations: 5-bit integers dequantised as q/32 − 0.5 + 1/64.
    let obs: Vec<f32> = case["observations_q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| q.as_u64().unwrap() as f32 / 32.0 - 0.5 + 1.0 / 64.0)
        .collect();
    let batch = SequenceBatch {
        observations: Tensor::from_vec(obs, (l, b, 3, size, size), &dev).unwrap(),
        actions: Tensor::from_vec(floats(&case["actions"]), (l - 1, b, a), &dev).unwrap(),
        rewards: Tensor::from_vec(floats(&case["rewards"]), (l - 1, b), &dev).unwrap(),
    };
    let noise = Tensor::from_vec(floats(&case["noise"]), (l - 1, b, cfg.state_size), &dev).unwrap();
    let parts = model.loss(&batch, &noise).unwrap();
    let scalar = |t: &Tensor| t.to_scalar::<f32>().unwrap();
    for (what, got, key) in [
        (
            "observation",
            scalar(&parts.observation),
            "observation_loss",
        ),
        ("reward", scalar(&parts.reward), "reward_loss"),
        ("kl", scalar(&parts.kl), "kl_loss"),
    ] {
        let want = case[key].as_f64().unwrap();
        let rel = (got as f64 - want).abs() / want.abs();
        assert!(
            rel < 1e-5,
            "{name}: {what} loss {got} vs PyTorch {want} (rel {rel:.2e})"
        );
    }
    let grads = parts.total.backward().unwrap();
    let ref_grads = case["grads"].as_object().unwrap();
    let mut worst = (0f64, String::new());
    for (k, v) in &vars {
        let g = grads
            .get(v.as_tensor())
            .unwrap_or_else(|| panic!("{name}: no gradient for {k}"))
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let want: Vec<f64> = ref_grads[k.as_str()]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let e = rel_err(&g, &want);
        if e > worst.0 {
            worst = (e, k.clone());
        }
    }
    assert!(
        worst.0 < 1e-5,
        "{name}: worst gradient {} at relative {:.2e}",
        worst.1,
        worst.0
    );
    eprintln!(
        "{name}: worst gradient relative error {:.2e} ({})",
        worst.0, worst.1
    );
}

#[test]
fn planet_loss_and_gradients_match_pytorch() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/planet/reference.json"
    );
    let text = std::fs::read_to_string(path)
        .expect("reference.json (run scripts/gen_planet_reference.py)");
    let data: Value = serde_json::from_str(&text).unwrap();
    let cases = data["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 2);
    for case in cases {
        // Some steps clamped by the free nats and some not.
        let (k, n) = (
            case["clamped_steps"].as_u64().unwrap(),
            case["steps"].as_u64().unwrap(),
        );
        assert!(k > 0 && k < n);
        run_case(case);
    }
}
