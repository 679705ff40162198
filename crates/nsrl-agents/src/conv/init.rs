//! Seeded variable initialisation for candle networks.
//!
//! candle 0.11's CPU device cannot be seeded (`Device::set_seed` errors on
//! CPU and `VarMap` draws its initial values from `rand::rng()`), so two
//! networks built from the same seed would differ. [`seeded_var_builder`]
//! returns a `VarBuilder` over an ordinary [`VarMap`] whose *new* variables are
//! drawn from a `ChaCha8Rng` seeded by the caller, in creation order, with the
//! same distributions as candle's [`Init`]. The `VarMap` is then used as usual
//! (optimizers, `save`, `load`).

use candle_core::{DType, Device, Result, Shape, Tensor, Var};
use candle_nn::init::NormalOrUniform;
use candle_nn::var_builder::SimpleBackend;
use candle_nn::{Init, VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::sync::Mutex;

/// A `VarMap` backend whose new variables come from a seeded generator.
struct SeededVarMap {
    map: VarMap,
    rng: Mutex<ChaCha8Rng>,
}

impl SeededVarMap {
    /// Draws `n` values following `init` for a variable of shape `shape`.
    fn draw(&self, init: Init, shape: &Shape) -> Vec<f64> {
        let n = shape.elem_count();
        let mut rng = self.rng.lock().expect("seeded var map rng poisoned");
        let uniform = |rng: &mut ChaCha8Rng, lo: f64, up: f64| -> Vec<f64> {
            (0..n)
                .map(|_| lo + (up - lo) * rng.random::<f64>())
                .collect()
        };
        let normal = |rng: &mut ChaCha8Rng, mean: f64, std: f64| -> Vec<f64> {
            (0..n)
                .map(|_| {
                    mean + std * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng)
                })
                .collect()
        };
        match init {
            Init::Const(v) => vec![v; n],
            Init::Uniform { lo, up } => uniform(&mut rng, lo, up),
            Init::Randn { mean, stdev } => normal(&mut rng, mean, stdev),
            Init::Kaiming {
                dist,
                fan,
                non_linearity,
            } => {
                // Same formula as candle_nn::Init::var.
                let std = non_linearity.gain() / (fan.for_shape(shape) as f64).sqrt();
                match dist {
                    NormalOrUniform::Uniform => {
                        let bound = 3f64.sqrt() * std;
                        uniform(&mut rng, -bound, bound)
                    }
                    NormalOrUniform::Normal => normal(&mut rng, 0.0, std),
                }
            }
        }
    }
}

impl SimpleBackend for SeededVarMap {
    fn get(&self, s: Shape, name: &str, h: Init, dtype: DType, dev: &Device) -> Result<Tensor> {
        let mut data = self.map.data().lock().expect("var map poisoned");
        if let Some(v) = data.get(name) {
            if v.shape() != &s {
                candle_core::bail!("shape mismatch on {name}: {s:?} <> {:?}", v.shape());
            }
            return Ok(v.as_tensor().clone());
        }
        let values = self.draw(h, &s);
        let t = Tensor::from_vec(values, s, dev)?.to_dtype(dtype)?;
        let var = Var::from_tensor(&t)?;
        let out = var.as_tensor().clone();
        data.insert(name.to_string(), var);
        Ok(out)
    }

    fn get_unchecked(&self, name: &str, _dtype: DType, _dev: &Device) -> Result<Tensor> {
        candle_core::bail!("seeded var map: `get_unchecked` needs a shape; use `get` for {name}")
    }

    fn contains_tensor(&self, name: &str) -> bool {
        self.map
            .data()
            .lock()
            .expect("var map poisoned")
            .contains_key(name)
    }
}

/// A `VarBuilder` whose new variables are drawn from `ChaCha8Rng::seed_from_u64(seed)`
/// (in the order the network creates them), stored in the returned [`VarMap`].
///
/// ```
/// use candle_core::{DType, Device};
/// use nsrl_agents::conv::{seeded_var_builder, ThesisEncoder};
/// let (map_a, vb) = seeded_var_builder(7, DType::F32, &Device::Cpu);
/// ThesisEncoder::new(vb, (1, 16, 16), 4).unwrap();
/// let (map_b, vb) = seeded_var_builder(7, DType::F32, &Device::Cpu);
/// ThesisEncoder::new(vb, (1, 16, 16), 4).unwrap();
/// let get = |m: &candle_nn::VarMap| m.data().lock().unwrap()["head.weight"].to_vec2::<f32>().unwrap();
/// assert_eq!(get(&map_a), get(&map_b));
/// ```
pub fn seeded_var_builder(
    seed: u64,
    dtype: DType,
    device: &Device,
) -> (VarMap, VarBuilder<'static>) {
    let map = VarMap::new();
    let backend = SeededVarMap {
        map: map.clone(),
        rng: Mutex::new(ChaCha8Rng::seed_from_u64(seed)),
    };
    let vb = VarBuilder::from_backend(Box::new(backend), dtype, device.clone());
    (map, vb)
}
