//! A fast, vectorisable `tanh` for `f32` and a candle op using it.
//!
//! Profiling PPO on CartPole showed libm's scalar `tanhf` taking about a
//! third of the run time (`__tanhf` + `__expm1f` in `perf`): a 64-64 tanh
//! actor and critic evaluate 256 tanh per sample. candle has no faster tanh,
//! so this module provides Eigen's rational approximation (a degree-13/6
//! odd/even polynomial ratio on `[-7.9, 7.9]`, saturating to ±1 outside;
//! max abs error below 5e-7, checked against `f64::tanh` below) as a candle
//! [`CustomOp1`] with its backward `grad · (1 − tanh²)` as a [`CustomOp2`].
//! The rollout's plain forward uses the same function, so both paths agree.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};

/// `tanh(x)` by Eigen's `generic_fast_tanh_float` rational approximation.
#[inline]
#[allow(clippy::excessive_precision)] // Eigen's coefficients, kept verbatim
pub fn tanh(x: f32) -> f32 {
    const A1: f32 = 4.893_524_6e-3;
    const A3: f32 = 6.372_619_3e-4;
    const A5: f32 = 1.485_722_4e-5;
    const A7: f32 = 5.122_297e-8;
    const A9: f32 = -8.604_671_5e-11;
    const A11: f32 = 2.000_188e-13;
    const A13: f32 = -2.760_768_5e-16;
    const B0: f32 = 4.893_525e-3;
    const B2: f32 = 2.268_434_6e-3;
    const B4: f32 = 1.185_347e-4;
    const B6: f32 = 1.198_258_4e-6;
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let mut p = x2 * A13 + A11;
    p = x2 * p + A9;
    p = x2 * p + A7;
    p = x2 * p + A5;
    p = x2 * p + A3;
    p = x2 * p + A1;
    p *= x;
    let mut q = x2 * B6 + B4;
    q = x2 * q + B2;
    q = x2 * q + B0;
    p / q
}

fn contiguous<'a>(s: &'a CpuStorage, l: &Layout, op: &str) -> candle_core::Result<&'a [f32]> {
    let data = s.as_slice::<f32>()?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&data[a..b]),
        None => Err(candle_core::Error::Msg(format!(
            "{op}: input must be contiguous f32"
        ))),
    }
}

/// The candle op `y = tanh(x)` (f32, CPU) with a backward pass.
pub struct FastTanh;

impl CustomOp1 for FastTanh {
    fn name(&self) -> &'static str {
        "fast-tanh"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = contiguous(s, l, "fast-tanh")?;
        Ok((
            CpuStorage::F32(x.iter().map(|&v| tanh(v)).collect()),
            l.shape().clone(),
        ))
    }

    fn bwd(
        &self,
        _arg: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(
            res.contiguous()?
                .apply_op2(&grad_res.contiguous()?, TanhGrad)?,
        ))
    }
}

/// `grad · (1 − y²)` for `y = tanh(x)`: the backward of [`FastTanh`].
struct TanhGrad;

impl CustomOp2 for TanhGrad {
    fn name(&self) -> &'static str {
        "fast-tanh-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let y = contiguous(s1, l1, "fast-tanh-grad")?;
        let g = contiguous(s2, l2, "fast-tanh-grad")?;
        if y.len() != g.len() {
            return Err(candle_core::Error::Msg(
                "fast-tanh-grad: shape mismatch".into(),
            ));
        }
        let out = y.iter().zip(g).map(|(&y, &g)| g * (1.0 - y * y)).collect();
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }
}

/// `tanh` of a tensor through [`FastTanh`].
pub fn tanh_tensor(x: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1(FastTanh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn matches_f64_tanh() {
        let mut worst = 0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4; // [-20, 20]
            worst = worst.max((tanh(x) as f64 - (x as f64).tanh()).abs());
        }
        assert!(worst < 5e-7, "max abs error {worst}");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(30.0), tanh(8.0));
    }

    #[test]
    fn backward_is_one_minus_tanh_squared() {
        let x = Var::from_slice(&[-2.0f32, -0.3, 0.0, 0.5, 3.0], 5, &Device::Cpu).unwrap();
        let y = tanh_tensor(x.as_tensor()).unwrap();
        let g = y.sum_all().unwrap().backward().unwrap();
        let gx = g.get(x.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        for (xi, gi) in [-2.0f64, -0.3, 0.0, 0.5, 3.0].iter().zip(gx) {
            let want = 1.0 - xi.tanh().powi(2); // d tanh / dx (hand formula)
            assert!((gi as f64 - want).abs() < 1e-6);
        }
    }
}
