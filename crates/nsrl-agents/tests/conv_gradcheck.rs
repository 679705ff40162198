//! Finite-difference checks of nsrl's convolution gradients, needing no
//! reference: central differences in float64 of a nonlinear loss through
//! conv2d and conv_transpose2d, over odd sizes and several strides, paddings
//! and kernels; plus the regression shapes of candle issue #1212.

use candle_core::{DType, Device, Tensor, Var};
use nsrl_agents::conv::{conv2d, conv2d_act, conv_transpose2d, conv_transpose2d_act, Activation};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_var(rng: &mut ChaCha8Rng, shape: &[usize]) -> Var {
    let n: usize = shape.iter().product();
    let v: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    Var::from_tensor(&Tensor::from_vec(v, shape, &Device::Cpu).unwrap()).unwrap()
}

/// A nonlinear scalar loss of the layer output: sum(tanh(y) · r) for a fixed r.
type Layer = dyn Fn(&Tensor, &Tensor, &Tensor) -> Tensor;

fn check(layer: &Layer, x_shape: &[usize], w_shape: &[usize], c_out: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = rand_var(&mut rng, x_shape);
    let w = rand_var(&mut rng, w_shape);
    let b = rand_var(&mut rng, &[c_out]);
    let y = layer(&x, &w, &b);
    let r = rand_var(&mut rng, y.dims());
    let loss = |x: &Tensor, w: &Tensor, b: &Tensor| -> f64 {
        (layer(x, w, b).tanh().unwrap() * r.as_tensor())
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f64>()
            .unwrap()
    };
    let l = (y.tanh().unwrap() * r.as_tensor())
        .unwrap()
        .sum_all()
        .unwrap();
    let grads = l.backward().unwrap();
    let eps = 1e-6;
    let mut worst = 0f64;
    for (which, var) in [(0, &x), (1, &w), (2, &b)] {
        let analytic: Vec<f64> = grads
            .get(var)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let base: Vec<f64> = var.flatten_all().unwrap().to_vec1().unwrap();
        // At most 40 coordinates per tensor (chosen at random) keep it fast.
        let n = base.len();
        let picks: Vec<usize> = if n <= 40 {
            (0..n).collect()
        } else {
            (0..40).map(|_| rng.random_range(0..n)).collect()
        };
        for i in picks {
            let perturbed = |d: f64| {
                let mut v = base.clone();
                v[i] += d;
                Tensor::from_vec(v, var.dims(), &Device::Cpu).unwrap()
            };
            let (p, m) = (perturbed(eps), perturbed(-eps));
            let (lp, lm) = match which {
                0 => (loss(&p, &w, &b), loss(&m, &w, &b)),
                1 => (loss(&x, &p, &b), loss(&x, &m, &b)),
                _ => (loss(&x, &w, &p), loss(&x, &w, &m)),
            };
            let numeric = (lp - lm) / (2.0 * eps);
            let err = (numeric - analytic[i]).abs() / (1.0 + numeric.abs());
            worst = worst.max(err);
        }
    }
    worst
}

#[test]
fn conv2d_gradients_match_finite_differences() {
    // (batch, c_in, c_out, h, w, kernel, stride, padding)
    let cases = [
        (1, 1, 1, 7, 7, 3, 2, 0),
        (2, 3, 4, 9, 8, 3, 2, 1),
        (3, 2, 3, 11, 10, 4, 2, 1),
        (1, 2, 2, 13, 12, 5, 2, 0),
        (2, 2, 2, 12, 13, 6, 2, 1),
        (2, 3, 2, 10, 9, 4, 3, 2),
        (1, 2, 3, 6, 6, 3, 1, 1),
    ];
    for (i, &(b, ci, co, h, w, k, s, p)) in cases.iter().enumerate() {
        let layer =
            move |x: &Tensor, wt: &Tensor, bias: &Tensor| conv2d(x, wt, Some(bias), s, p).unwrap();
        let err = check(&layer, &[b, ci, h, w], &[co, ci, k, k], co, i as u64);
        // Central differences with eps 1e-6 in f64: truncation ~1e-12, rounding ~1e-10.
        assert!(err < 1e-6, "case {i}: finite-difference error {err:e}");
    }
}

#[test]
fn conv_transpose2d_gradients_match_finite_differences() {
    // (batch, c_in, c_out, h, w, kernel, stride, padding, output_padding)
    let cases = [
        (1, 2, 3, 3, 3, 5, 2, 0, 0),
        (2, 3, 2, 4, 5, 6, 2, 0, 0),
        (1, 1, 1, 5, 4, 3, 2, 1, 1),
        (2, 2, 2, 3, 3, 4, 3, 1, 2),
        (1, 2, 2, 4, 4, 3, 1, 1, 0),
    ];
    for (i, &(b, ci, co, h, w, k, s, p, op)) in cases.iter().enumerate() {
        let layer = move |x: &Tensor, wt: &Tensor, bias: &Tensor| {
            conv_transpose2d(x, wt, Some(bias), s, p, op).unwrap()
        };
        let err = check(&layer, &[b, ci, h, w], &[ci, co, k, k], co, 100 + i as u64);
        assert!(err < 1e-6, "case {i}: finite-difference error {err:e}");
    }
}

#[test]
fn fused_relu_layers_match_finite_differences() {
    // The encoders use the fused conv + bias + ReLU op; check its backward too.
    let relu = Activation::Relu;
    let conv =
        move |x: &Tensor, w: &Tensor, b: &Tensor| conv2d_act(x, w, Some(b), 2, 1, relu).unwrap();
    let err = check(&conv, &[2, 3, 9, 11], &[4, 3, 3, 3], 4, 200);
    assert!(err < 1e-6, "conv2d + relu: finite-difference error {err:e}");
    let deconv = move |x: &Tensor, w: &Tensor, b: &Tensor| {
        conv_transpose2d_act(x, w, Some(b), 2, 0, 0, relu).unwrap()
    };
    let err = check(&deconv, &[2, 3, 3, 4], &[3, 2, 5, 5], 2, 201);
    assert!(
        err < 1e-6,
        "conv_transpose2d + relu: finite-difference error {err:e}"
    );
}

#[test]
fn fused_relu_equals_conv_then_relu() {
    // Fused op vs the same layer composed from candle's relu: identical
    // forward values and gradients (the fused op only removes passes).
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let x = rand_var(&mut rng, &[3, 2, 10, 9]);
    let w = rand_var(&mut rng, &[5, 2, 4, 4]);
    let b = rand_var(&mut rng, &[5]);
    let fused = conv2d_act(&x, &w, Some(&b), 2, 1, Activation::Relu).unwrap();
    let plain = conv2d(&x, &w, Some(&b), 2, 1).unwrap().relu().unwrap();
    let diff = |a: &Tensor, b: &Tensor| -> f64 {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f64>()
            .unwrap()
    };
    assert!(diff(&fused, &plain) < 1e-12);
    let gf = fused.sqr().unwrap().sum_all().unwrap().backward().unwrap();
    let gp = plain.sqr().unwrap().sum_all().unwrap().backward().unwrap();
    for v in [&x, &w, &b] {
        assert!(diff(gf.get(v).unwrap(), gp.get(v).unwrap()) < 1e-10);
    }
}

#[test]
fn issue_1212_strided_backward_has_the_input_shapes() {
    // candle issue #1212 (and DESIGN.md): a stride-2 conv whose input size is
    // not divisible by the stride failed in backward. Check every gradient has
    // its variable's shape, for the sizes reported (60x80, 224x224 k7 p3) and
    // for height/width with different remainders.
    for &(h, w, k, s, p) in &[
        (60, 80, 3, 2, 1),
        (61, 80, 3, 2, 1),
        (6, 7, 3, 2, 0),
        (7, 6, 3, 2, 0),
        (33, 34, 7, 2, 3),
    ] {
        let dev = Device::Cpu;
        let x = Var::randn(0f32, 1., (2, 3, h, w), &dev).unwrap();
        let wt = Var::randn(0f32, 1., (4, 3, k, k), &dev).unwrap();
        let y = conv2d(&x, &wt, None, s, p).unwrap();
        let oh = (h + 2 * p - k) / s + 1;
        let ow = (w + 2 * p - k) / s + 1;
        assert_eq!(y.dims(), &[2, 4, oh, ow]);
        let g = y.sqr().unwrap().sum_all().unwrap().backward().unwrap();
        assert_eq!(g.get(&x).unwrap().dims(), x.dims(), "{h}x{w}");
        assert_eq!(g.get(&wt).unwrap().dims(), wt.dims(), "{h}x{w}");
        assert_eq!(g.get(&x).unwrap().dtype(), DType::F32);
    }
}

#[test]
fn bad_shapes_are_errors_not_panics() {
    let dev = Device::Cpu;
    let x = Tensor::zeros((1, 2, 5, 5), DType::F32, &dev).unwrap();
    let w_bad_c = Tensor::zeros((3, 4, 3, 3), DType::F32, &dev).unwrap();
    let w_big = Tensor::zeros((3, 2, 9, 9), DType::F32, &dev).unwrap();
    assert!(conv2d(&x, &w_bad_c, None, 2, 0).is_err());
    assert!(conv2d(&x, &w_big, None, 1, 0).is_err());
    assert!(conv2d(
        &x,
        &Tensor::zeros((3, 2, 3, 3), DType::F32, &dev).unwrap(),
        None,
        0,
        0
    )
    .is_err());
    let wt = Tensor::zeros((2, 3, 3, 3), DType::F32, &dev).unwrap();
    assert!(
        conv_transpose2d(&x, &wt, None, 2, 0, 2).is_err(),
        "output_padding >= stride"
    );
    let bias = Tensor::zeros(5, DType::F32, &dev).unwrap();
    assert!(
        conv_transpose2d(&x, &wt, Some(&bias), 2, 0, 0).is_err(),
        "bias length"
    );
}
