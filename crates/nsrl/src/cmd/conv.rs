//! `nsrl bench conv` (owner: convolutions): milliseconds of one forward +
//! backward + Adam step of the thesis's image networks on CPU, one thread,
//! with nsrl's im2col convolutions and with candle's own, printed as one JSON
//! object.
//!
//! Workloads (issue 7):
//! * `thesis_encoder_b64`: [`ThesisEncoder`] (4 conv 3×3, 16 maps, stride 2,
//!   padding 1, ReLU, linear head to 32), input 64×1×64×80, loss = mean of the
//!   squared output.
//! * `planet_b64`: [`PlanetEncoder`] + [`PlanetDecoder`] (decoder fed the
//!   1024-d encoder output), input 64×3×64×64, loss = mean squared encoder
//!   output + mean squared reconstruction error.
//!
//! Both take an Adam step (lr 1e-3) as one flat loop
//! ([`nsrl_agents::adam::Adam`]), for nsrl's convolutions and candle's alike.
//!
//! Each `*_ms` key is the median wall-clock time of the timed steps (the
//! development VM's speed wanders by ±20 % from run to run; the median is the
//! steadier figure), each `*_mean_ms` key their mean and each `*_cpu_ms` key
//! the process's CPU time per step (all threads; steadier than wall time when other
//! jobs share the cores, but it also counts idle spinning of candle's rayon
//! worker, which candle's own convolutions run on).
//!
//! The PyTorch figures to compare with come from
//! `python3 scripts/gen_conv_reference.py --bench` (same networks, same loss,
//! `torch.optim.Adam`, one thread, median step). Measured back to back on the
//! 2-core development VM, release build, four rounds, median ms: thesis
//! encoder nsrl 18–32, PyTorch 2.15 26–39; PlaNet nsrl 279–465, PyTorch
//! 332–454 (the VM's speed drifts by up to half between rounds; within a
//! round nsrl took at most 1.26× PyTorch's time). The issue's
//! quiet-machine PyTorch figures are 20 ms and 263 ms. Time the release
//! build: a dev build of nsrl's own crates keeps debug assertions and
//! overflow checks and measured 15–20 % slower on PlaNet, 25–55 % on the
//! thesis encoder.

use anyhow::{bail, Context};
use candle_core::{DType, Device, Module, Tensor, Var};
use candle_nn::VarMap;
use clap::Args;
use nsrl_agents::adam::Adam;
use nsrl_agents::conv::{
    seeded_var_builder, ConvImpl, PlanetDecoder, PlanetEncoder, ThesisEncoder,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// `nsrl bench conv` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Timed steps of the thesis encoder (after 2 warm-up steps), 1 to 10000.
    #[arg(long, default_value_t = 50)]
    pub thesis_iters: usize,
    /// Timed steps of PlaNet's encoder + decoder (after 1 warm-up step), 1 to 10000.
    #[arg(long, default_value_t = 10)]
    pub planet_iters: usize,
    /// Skip the (slow) runs with candle's own convolutions.
    #[arg(long)]
    pub skip_candle: bool,
    /// Threads for the matrix products (candle's and nsrl's gemm), 1 to 256.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

/// The two benchmarked networks (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Workload {
    Thesis,
    Planet,
}

/// Uniform [0, 1) pixels from a seeded generator.
fn images(shape: (usize, usize, usize, usize), seed: u64) -> candle_core::Result<Tensor> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = shape.0 * shape.1 * shape.2 * shape.3;
    let v: Vec<f32> = (0..n).map(|_| rng.random::<f32>()).collect();
    Tensor::from_vec(v, shape, &Device::Cpu)
}

/// CPU time of this process in seconds (user + system, all threads: candle
/// runs some kernels on its worker pool), from `/proc/self/stat` in clock
/// ticks of 1/100 s (Linux's USER_HZ); `None` off Linux. Less disturbed than
/// wall time when other processes compete for the cores.
fn process_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the ")" closing the command name: state is field 3, utime 14, stime 15.
    let rest: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = rest.get(11)?.parse::<f64>().ok()? + rest.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Median and mean wall-clock and mean process-CPU milliseconds per forward +
/// backward + Adam step of `w` on `imp`.
fn time_step(
    w: Workload,
    imp: ConvImpl,
    warmup: usize,
    iters: usize,
) -> candle_core::Result<StepTimes> {
    let dev = Device::Cpu;
    let (map, vb): (VarMap, _) = seeded_var_builder(0, DType::F32, &dev);
    let loss_fn: Box<dyn Fn() -> candle_core::Result<Tensor>> = match w {
        Workload::Thesis => {
            let enc = ThesisEncoder::new(vb, (1, 64, 80), 32)?.with_impl(imp);
            let x = images((64, 1, 64, 80), 1)?;
            Box::new(move || enc.forward(&x)?.sqr()?.mean_all())
        }
        Workload::Planet => {
            let enc = PlanetEncoder::new(vb.pp("encoder"), (3, 64, 64))?.with_impl(imp);
            let dec = PlanetDecoder::new(vb.pp("decoder"), enc.out_dim(), 3)?.with_impl(imp);
            let x = images((64, 3, 64, 64), 2)?;
            Box::new(move || {
                let e = enc.forward(&x)?;
                let r = dec.forward(&e)?;
                e.sqr()?.mean_all()? + (r - &x)?.sqr()?.mean_all()?
            })
        }
    };
    let mut opt = FlatAdam::new(map.all_vars())?;
    let mut step = || -> candle_core::Result<()> {
        let loss = loss_fn()?;
        let grads = loss.backward()?;
        opt.step(&grads, 1e-3)
    };
    for _ in 0..warmup {
        step()?;
    }
    let c0 = process_cpu_s();
    let mut steps = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t0 = Instant::now();
        step()?;
        steps.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let cpu = c0
        .zip(process_cpu_s())
        .map(|(a, b)| (b - a) * 1e3 / iters as f64);
    let mean = steps.iter().sum::<f64>() / iters as f64;
    steps.sort_by(f64::total_cmp);
    let median = if iters % 2 == 1 {
        steps[iters / 2]
    } else {
        (steps[iters / 2 - 1] + steps[iters / 2]) / 2.0
    };
    Ok(StepTimes { median, mean, cpu })
}

/// Milliseconds per step of one benchmark run.
struct StepTimes {
    /// Median wall-clock time of the timed steps.
    median: f64,
    /// Mean wall-clock time of the timed steps.
    mean: f64,
    /// Process CPU time per step (all threads), where measurable.
    cpu: Option<f64>,
}

/// `torch.optim.Adam` over candle variables, through nsrl's flat [`Adam`]
/// (one loop over all parameters; candle-nn's `AdamW` costs about ten
/// full-size tensor ops per parameter tensor, 120 ms per step for PlaNet's
/// 5.3 M parameters here, which would hide the convolutions' cost).
struct FlatAdam {
    vars: Vec<Var>,
    params: Vec<f32>,
    grad: Vec<f32>,
    adam: Adam,
}

impl FlatAdam {
    fn new(mut vars: Vec<Var>) -> candle_core::Result<Self> {
        // VarMap order is a hash order; Adam is elementwise, so the order only
        // has to stay fixed for the life of the optimizer.
        vars.sort_by_key(|v| std::cmp::Reverse(v.elem_count()));
        let mut params = Vec::new();
        for v in &vars {
            params.extend(v.flatten_all()?.to_vec1::<f32>()?);
        }
        let n = params.len();
        Ok(Self {
            vars,
            params,
            grad: Vec::with_capacity(n),
            adam: Adam::new(n, 1e-8),
        })
    }

    fn step(
        &mut self,
        grads: &candle_core::backprop::GradStore,
        lr: f64,
    ) -> candle_core::Result<()> {
        self.grad.clear();
        for v in &self.vars {
            match grads.get(v) {
                Some(g) => self.grad.extend(g.flatten_all()?.to_vec1::<f32>()?),
                None => self.grad.resize(self.grad.len() + v.elem_count(), 0.0),
            }
        }
        self.adam.step(&mut self.params, &self.grad, lr);
        let mut off = 0;
        for v in &self.vars {
            let n = v.elem_count();
            v.set(&Tensor::from_slice(
                &self.params[off..off + n],
                v.shape(),
                v.device(),
            )?)?;
            off += n;
        }
        Ok(())
    }
}

/// Runs the convolution benchmark and prints one JSON object.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    for (name, v) in [
        ("--thesis-iters", a.thesis_iters),
        ("--planet-iters", a.planet_iters),
    ] {
        if !(1..=10_000).contains(&v) {
            bail!("{name} must be between 1 and 10000, got {v}");
        }
    }
    if !(1..=256).contains(&a.threads) {
        bail!("--threads must be between 1 and 256, got {}", a.threads);
    }
    // candle (and nsrl's conv op, which follows candle's setting) read the
    // thread count from RAYON_NUM_THREADS at every matmul.
    std::env::set_var("RAYON_NUM_THREADS", a.threads.to_string());
    let mut out = serde_json::Map::new();
    out.insert("threads".into(), a.threads.into());
    out.insert(
        "candle_threads".into(),
        candle_core::utils::get_num_threads().into(),
    );
    let runs = [
        (
            "thesis_encoder_b64_ms",
            Workload::Thesis,
            ConvImpl::Auto,
            2,
            a.thesis_iters,
        ),
        (
            "planet_b64_ms",
            Workload::Planet,
            ConvImpl::Auto,
            1,
            a.planet_iters,
        ),
        (
            "candle_thesis_encoder_b64_ms",
            Workload::Thesis,
            ConvImpl::Candle,
            1,
            a.thesis_iters.div_ceil(5),
        ),
        (
            "candle_planet_b64_ms",
            Workload::Planet,
            ConvImpl::Candle,
            1,
            a.planet_iters.div_ceil(2),
        ),
    ];
    for (key, w, imp, warmup, iters) in runs {
        if imp == ConvImpl::Candle && a.skip_candle {
            continue;
        }
        match time_step(w, imp, warmup, iters) {
            Ok(t) => {
                let round2 = |v: f64| (v * 100.0).round() / 100.0;
                out.insert(key.into(), round2(t.median).into());
                out.insert(key.replace("_ms", "_mean_ms"), round2(t.mean).into());
                if let Some(c) = t.cpu {
                    let cpu_key = key.replace("_ms", "_cpu_ms");
                    out.insert(cpu_key, ((c * 10.0).round() / 10.0).into());
                }
            }
            // candle's own backward can fail on some shapes (issue #1212);
            // report that instead of a time.
            Err(e) if imp == ConvImpl::Candle => {
                out.insert(key.into(), serde_json::Value::Null);
                out.insert(
                    format!("{key}_error"),
                    e.to_string().lines().next().unwrap_or("").into(),
                );
            }
            Err(e) => return Err(e).with_context(|| format!("benchmark {key}")),
        }
    }
    super::emit(serde_json::Value::Object(out));
    Ok(())
}
