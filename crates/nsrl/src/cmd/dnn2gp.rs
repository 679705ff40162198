//! `nsrl bench dnn2gp` (issue 17): the DNN2GP pass FDA runs per update —
//! per-sample Jacobians of the logits, the diagonal posterior precision,
//! the per-class variances and the per-class B × B kernels — at the
//! thesis's batch, on one thread, for the CartPole MLP policy (4 → 64 → 64
//! → 2) and the ViZDoom conv policy (64 × 80 × 1 frames, the thesis
//! encoder to 64 features, 64 → 64 → 3), B = 64.
//!
//! With `--torch` (default) it then runs the same pass in PyTorch
//! (`scripts/gen_dnn2gp_reference.py --bench`: `torch.func.vmap(jacrev)`,
//! one thread, float32 and float64) with `NSRL_PYTHON` (default
//! `python3`) and prints nsrl's time over PyTorch's, both timed in this
//! run. nsrl computes in f64, so the like-for-like ratio is against
//! PyTorch's float64 time; the float32 one is printed beside it.

use std::time::Instant;

use clap::Args;
use nsrl_agents::dnn2gp::Dnn2Gp;
use nsrl_agents::policy::{ActorCritic, EncoderKind, NetConfig};
use nsrl_envs::Space;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `nsrl bench dnn2gp` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Timed passes per network (after one warm-up), 1 to 1000.
    #[arg(long, default_value_t = 10)]
    pub iters: usize,
    /// Also time PyTorch's pass in the same run (needs torch).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub torch: bool,
}

/// Median milliseconds of `iters` DNN2GP passes of `net` on `b` random
/// observations.
fn time_pass(net: &ActorCritic, b: usize, iters: usize) -> anyhow::Result<f64> {
    let gp = Dnn2Gp::new(net)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let theta = net.init_params(&mut rng);
    let obs: Vec<f32> = (0..b * net.obs_dim())
        .map(|_| rng.random::<f32>())
        .collect();
    let mut times = Vec::new();
    for k in 0..=iters {
        let t = Instant::now();
        let j = gp.jacobians(&theta, &obs, b)?;
        let prec = j.posterior_precision(1e-3);
        let m = j.marginals(&prec);
        let kern = j.kernels(&prec, 0.0);
        std::hint::black_box((m, kern));
        if k > 0 {
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

fn boxed(shape: Vec<usize>, high: f32) -> Space {
    let n = shape.iter().product();
    Space::Box {
        low: vec![0.0; n],
        high: vec![high; n],
        shape,
    }
}

/// Runs the benchmark.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    nsrl_agents::single_threaded();
    if !(1..=1000).contains(&a.iters) {
        anyhow::bail!("--iters must be in 1..=1000, got {}", a.iters);
    }
    let mlp = ActorCritic::new(
        &NetConfig::default(),
        &boxed(vec![4], 1.0),
        &Space::Discrete { n: 2, start: 0 },
    )?;
    let conv_cfg = NetConfig {
        encoder: EncoderKind::Thesis,
        encoder_features: 64,
        ..NetConfig::default()
    };
    let conv = ActorCritic::new(
        &conv_cfg,
        &boxed(vec![64, 80, 1], 1.0),
        &Space::Discrete { n: 3, start: 0 },
    )?;
    let (pm, pc) = (Dnn2Gp::new(&mlp)?.params(), Dnn2Gp::new(&conv)?.params());
    let mlp_ms = time_pass(&mlp, 64, a.iters * 2)?;
    let conv_ms = time_pass(&conv, 64, a.iters)?;
    let mut out = serde_json::json!({
        "batch": 64,
        "threads": 1,
        "mlp_params": pm,
        "conv_params": pc,
        "nsrl_mlp_f64_ms": mlp_ms,
        "nsrl_conv_f64_ms": conv_ms,
    });
    if a.torch {
        let iters = a.iters.to_string();
        let t = super::bench::torch_timing("gen_dnn2gp_reference.py", &["--iters", &iters])?;
        let ratio = |ours: f64, key: &str| t[key].as_f64().map(|v| ours / v);
        out["torch"] = t.clone();
        out["mlp_over_torch_f64"] = ratio(mlp_ms, "mlp_f64_ms").into();
        out["mlp_over_torch_f32"] = ratio(mlp_ms, "mlp_f32_ms").into();
        out["conv_over_torch_f64"] = ratio(conv_ms, "conv_f64_ms").into();
        out["conv_over_torch_f32"] = ratio(conv_ms, "conv_f32_ms").into();
    }
    println!("{out}");
    Ok(())
}
