//! nsrl's `conv2d` / `conv_transpose2d` against PyTorch: outputs and the
//! gradients of `sum(y * gy)` with respect to input, weight and bias.
//!
//! The vectors in `tests/data/conv/reference.json` come from
//! `scripts/gen_conv_reference.py` (PyTorch 2.15, computed in float64 from
//! float32 inputs; 17 cases: odd sizes with stride 2, padding 0 and 1 (and 2),
//! kernels 3 to 6, strides 1 to 3, batch 1, 2, 3 and 64, one and several
//! channels, output_padding 0 to 2).

use candle_core::{DType, Device, Tensor, Var};
use nsrl_agents::conv::{conv2d, conv_transpose2d};
use serde_json::Value;

fn load() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/conv/reference.json"
    );
    let text =
        std::fs::read_to_string(path).expect("reference.json (run scripts/gen_conv_reference.py)");
    serde_json::from_str(&text).expect("reference.json parses")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn dims(v: &Value) -> Vec<usize> {
    v.as_array()
        .expect("shape")
        .iter()
        .map(|x| x.as_u64().expect("dim") as usize)
        .collect()
}

fn usize_of(v: &Value) -> usize {
    v.as_u64().expect("integer") as usize
}

/// Largest absolute difference relative to the largest reference magnitude.
fn rel_err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len(), "length");
    let scale = want.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-30);
    got.iter()
        .zip(want)
        .fold(0f64, |m, (a, b)| m.max((a - b).abs()))
        / scale
}

/// Runs one case in `dtype` and returns the worst relative error over
/// (y, gx, gw, gb).
fn run_case(case: &Value, dtype: DType) -> f64 {
    let dev = Device::Cpu;
    // The inputs are float32 values; cast through f32 so both dtypes see
    // exactly the numbers PyTorch saw.
    let tensor = |key: &str, shape: &[usize]| {
        let v: Vec<f32> = floats(&case[key]).iter().map(|&x| x as f32).collect();
        Tensor::from_vec(v, shape, &dev)
            .unwrap()
            .to_dtype(dtype)
            .unwrap()
    };
    let x_shape = dims(&case["x_shape"]);
    let w_shape = dims(&case["w_shape"]);
    let y_shape = dims(&case["y_shape"]);
    let x = Var::from_tensor(&tensor("x", &x_shape)).unwrap();
    let w = Var::from_tensor(&tensor("w", &w_shape)).unwrap();
    let c_out = y_shape[1];
    let b = Var::from_tensor(&tensor("b", &[c_out])).unwrap();
    let gy = tensor("gy", &y_shape);
    let (s, p, op) = (
        usize_of(&case["stride"]),
        usize_of(&case["padding"]),
        usize_of(&case["output_padding"]),
    );
    let y = match case["kind"].as_str().unwrap() {
        "conv" => conv2d(&x, &w, Some(&b), s, p).unwrap(),
        "deconv" => conv_transpose2d(&x, &w, Some(&b), s, p, op).unwrap(),
        k => panic!("unknown kind {k}"),
    };
    assert_eq!(
        y.dims(),
        y_shape.as_slice(),
        "{}: output shape",
        case["name"]
    );
    let grads = (&y * &gy).unwrap().sum_all().unwrap().backward().unwrap();
    let flat = |t: &Tensor| -> Vec<f64> {
        t.flatten_all()
            .unwrap()
            .to_dtype(DType::F64)
            .unwrap()
            .to_vec1()
            .unwrap()
    };
    let checks = [
        ("y", flat(&y)),
        ("gx", flat(grads.get(&x).expect("grad x"))),
        ("gw", flat(grads.get(&w).expect("grad w"))),
        ("gb", flat(grads.get(&b).expect("grad b"))),
    ];
    let mut worst = 0f64;
    for (key, got) in checks {
        let e = rel_err(&got, &floats(&case[key]));
        let tol = if dtype == DType::F32 { 1e-4 } else { 1e-8 };
        assert!(
            e <= tol,
            "{} {key} ({dtype:?}): relative error {e:e} > {tol:e}",
            case["name"]
        );
        worst = worst.max(e);
    }
    worst
}

#[test]
fn outputs_and_gradients_match_pytorch_f32() {
    let doc = load();
    let cases = doc["cases"].as_array().unwrap();
    assert!(cases.len() >= 17);
    let worst = cases
        .iter()
        .map(|c| run_case(c, DType::F32))
        .fold(0f64, f64::max);
    eprintln!("worst f32 relative error over all cases: {worst:e}");
    // f32 accumulation over at most 6·6·4 terms: expect ~1e-7, require 1e-4.
    assert!(worst < 1e-4, "worst f32 relative error {worst:e}");
}

#[test]
fn outputs_and_gradients_match_pytorch_f64() {
    let doc = load();
    let worst = doc["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| run_case(c, DType::F64))
        .fold(0f64, f64::max);
    eprintln!("worst f64 relative error over all cases: {worst:e}");
    // The stored references have 10 significant digits.
    assert!(worst < 1e-8, "worst f64 relative error {worst:e}");
}

#[test]
fn reference_covers_the_required_shapes() {
    // The issue asks for odd sizes with stride 2, padding 0 and 1, kernels 3
    // to 6, batch 1 and 64, one and several channels: check the data does.
    let doc = load();
    let cases = doc["cases"].as_array().unwrap();
    let has = |f: &dyn Fn(&Value) -> bool| cases.iter().any(f);
    let xs = |c: &Value| dims(&c["x_shape"]);
    let conv = |c: &Value| c["kind"] == "conv";
    for k in 3..=6 {
        assert!(has(&|c| dims(&c["w_shape"])[2] == k), "kernel {k}");
    }
    for p in 0..=1 {
        assert!(
            has(&|c| conv(c)
                && usize_of(&c["padding"]) == p
                && usize_of(&c["stride"]) == 2
                && (xs(c)[2] % 2 == 1 || xs(c)[3] % 2 == 1)),
            "odd input, stride 2, padding {p}"
        );
    }
    for b in [1, 64] {
        assert!(has(&|c| conv(c) && xs(c)[0] == b), "conv batch {b}");
        assert!(has(&|c| !conv(c) && xs(c)[0] == b), "deconv batch {b}");
    }
    assert!(
        has(&|c| xs(c)[1] == 1 && dims(&c["w_shape"])[0] == 1),
        "single channel"
    );
    assert!(
        has(&|c| xs(c)[1] > 1 && dims(&c["y_shape"])[1] > 1),
        "several channels"
    );
}
