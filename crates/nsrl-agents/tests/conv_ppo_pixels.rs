//! PPO with the thesis's conv encoder learns CartPole from pixels.
//!
//! The environment is `nsrl_envs::pixels::CartPolePixels` (CartPole rendered
//! to 32×48 greyscale, two stacked frames), the network the thesis's ViZDoom
//! encoder ([`ThesisEncoder`]: 4 conv 3×3, 16 maps, stride 2, ReLU, linear)
//! as a shared trunk with a linear policy head and a linear value head.
//!
//! nsrl's `Ppo` learner works on a flat parameter vector for MLPs, so this
//! test runs a compact PPO update of its own around the encoder (clipped
//! surrogate ε = 0.2, GAE(λ) from `nsrl_agents::rollout::compute_gae`, value
//! loss, entropy bonus, Adam), with CleanRL's CartPole settings where they
//! apply (γ 0.99, λ 0.95, 4 epochs, value coefficient 0.5, entropy 0.01,
//! per-minibatch advantage normalisation), lr 1e-3, 8 envs × 128 steps per
//! update, 4 minibatches of 256, 32 updates (32 768 env steps).

use candle_core::{DType, Device, Module, Tensor, D};
use candle_nn::{linear, AdamW, Linear, Optimizer, ParamsAdamW, VarBuilder};
use nsrl_agents::conv::{seeded_var_builder, ThesisEncoder};
use nsrl_agents::rollout::compute_gae;
use nsrl_envs::classic::cartpole::CartPole;
use nsrl_envs::pixels::CartPolePixels;
use nsrl_envs::wrappers::time_limit::TimeLimit;
use nsrl_envs::{Action, Env};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const H: usize = 32;
const W: usize = 48;
const FRAMES: usize = 2;
const N_ENVS: usize = 8;
const N_STEPS: usize = 128;
const UPDATES: usize = 32;
const EPOCHS: usize = 4;
const MINIBATCH: usize = 256;
const LR: f64 = 1e-3;

type PixelEnv = TimeLimit<CartPolePixels<CartPole>>;

struct Net {
    enc: ThesisEncoder,
    actor: Linear,
    critic: Linear,
}

impl Net {
    fn new(vb: VarBuilder) -> candle_core::Result<Self> {
        Ok(Self {
            enc: ThesisEncoder::new(vb.pp("enc"), (FRAMES, H, W), 64)?,
            actor: linear(64, 2, vb.pp("actor"))?,
            critic: linear(64, 1, vb.pp("critic"))?,
        })
    }

    /// Logits `(b, 2)` and values `(b)` of flat H×W×C observations. The value
    /// head reads the trunk's features without training them: with a shared,
    /// value-trained trunk the policy collapsed to one action (return 12 after
    /// 3 updates) in this setting, with a policy-only trunk it learns.
    fn forward(&self, obs: &[f32], b: usize) -> candle_core::Result<(Tensor, Tensor)> {
        let x = Tensor::from_slice(obs, (b, H, W, FRAMES), &Device::Cpu)?
            .permute((0, 3, 1, 2))?
            .contiguous()?;
        let f = self.enc.forward(&x)?.relu()?;
        Ok((
            self.actor.forward(&f)?,
            self.critic.forward(&f.detach())?.squeeze(1)?,
        ))
    }
}

/// Returns the mean return of the episodes finished in each update.
fn train(seed: u64) -> Vec<f64> {
    nsrl_agents::single_threaded();
    let dev = Device::Cpu;
    let (map, vb) = seeded_var_builder(seed, DType::F32, &dev);
    let net = Net::new(vb).unwrap();
    let params = ParamsAdamW {
        lr: LR,
        weight_decay: 0.0,
        eps: 1e-5,
        ..Default::default()
    };
    let mut opt = AdamW::new(map.all_vars(), params).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut envs: Vec<PixelEnv> = (0..N_ENVS)
        .map(|i| {
            TimeLimit::new(
                CartPolePixels::new(CartPole::new(i as u64), H, W, FRAMES).unwrap(),
                500,
            )
        })
        .collect();
    let obs_dim = H * W * FRAMES;
    let mut obs: Vec<f32> = Vec::with_capacity(N_ENVS * obs_dim);
    for (i, e) in envs.iter_mut().enumerate() {
        obs.extend(e.reset(Some(seed * 100 + i as u64)).unwrap().0);
    }
    let mut ep_ret = [0f64; N_ENVS];
    let mut curve = Vec::new();
    for _update in 0..UPDATES {
        let n = N_STEPS * N_ENVS;
        let (mut all_obs, mut acts, mut logps, mut values) = (
            Vec::with_capacity(n * obs_dim),
            vec![0u32; n],
            vec![0f32; n],
            vec![0f32; n],
        );
        let (mut rewards, mut term, mut trunc, mut final_v) =
            (vec![0f32; n], vec![false; n], vec![false; n], vec![0f32; n]);
        let mut finished = Vec::new();
        for t in 0..N_STEPS {
            let (logits, v) = net.forward(&obs, N_ENVS).unwrap();
            let probs: Vec<Vec<f32>> = candle_nn::ops::softmax(&logits, D::Minus1)
                .unwrap()
                .to_vec2()
                .unwrap();
            let v: Vec<f32> = v.to_vec1().unwrap();
            all_obs.extend_from_slice(&obs);
            for e in 0..N_ENVS {
                let i = t * N_ENVS + e;
                let a = usize::from(rng.random::<f32>() >= probs[e][0]);
                acts[i] = a as u32;
                logps[i] = probs[e][a].max(1e-12).ln();
                values[i] = v[e];
                let s = envs[e].step(&Action::Discrete(a as i64)).unwrap();
                rewards[i] = s.reward as f32;
                ep_ret[e] += s.reward;
                term[i] = s.terminated;
                trunc[i] = s.truncated && !s.terminated;
                let mut next = s.obs;
                if trunc[i] {
                    final_v[i] = net.forward(&next, 1).unwrap().1.to_vec1::<f32>().unwrap()[0];
                }
                if s.terminated || s.truncated {
                    finished.push(ep_ret[e]);
                    ep_ret[e] = 0.0;
                    next = envs[e].reset(None).unwrap().0;
                }
                obs[e * obs_dim..(e + 1) * obs_dim].copy_from_slice(&next);
            }
        }
        let last_v: Vec<f32> = net.forward(&obs, N_ENVS).unwrap().1.to_vec1().unwrap();
        let (adv, ret) = compute_gae(
            &rewards, &values, &term, &trunc, &final_v, &last_v, N_ENVS, 0.99, 0.95,
        );
        let mut idx: Vec<usize> = (0..n).collect();
        for _ in 0..EPOCHS {
            idx.shuffle(&mut rng);
            for mb in idx.chunks(MINIBATCH) {
                let b = mb.len();
                let mut o = Vec::with_capacity(b * obs_dim);
                for &i in mb {
                    o.extend_from_slice(&all_obs[i * obs_dim..(i + 1) * obs_dim]);
                }
                let pick = |v: &[f32]| -> Vec<f32> { mb.iter().map(|&i| v[i]).collect() };
                let a_mb = Tensor::from_vec(
                    mb.iter().map(|&i| acts[i]).collect::<Vec<u32>>(),
                    (b, 1),
                    &dev,
                )
                .unwrap();
                let adv_mb = pick(&adv);
                let mean = adv_mb.iter().sum::<f32>() / b as f32;
                let std = (adv_mb.iter().map(|a| (a - mean).powi(2)).sum::<f32>()
                    / (b - 1).max(1) as f32)
                    .sqrt();
                let adv_t = Tensor::from_vec(
                    adv_mb
                        .iter()
                        .map(|a| (a - mean) / (std + 1e-8))
                        .collect::<Vec<f32>>(),
                    b,
                    &dev,
                )
                .unwrap();
                let old_logp = Tensor::from_vec(pick(&logps), b, &dev).unwrap();
                let ret_t = Tensor::from_vec(pick(&ret), b, &dev).unwrap();
                let (logits, v) = net.forward(&o, b).unwrap();
                let logp_all = candle_nn::ops::log_softmax(&logits, D::Minus1).unwrap();
                let logp = logp_all.gather(&a_mb, 1).unwrap().squeeze(1).unwrap();
                let ratio = (logp - old_logp).unwrap().exp().unwrap();
                let surr1 = (&ratio * &adv_t).unwrap();
                let surr2 = (ratio.clamp(0.8f32, 1.2f32).unwrap() * &adv_t).unwrap();
                let pg = surr1
                    .minimum(&surr2)
                    .unwrap()
                    .mean_all()
                    .unwrap()
                    .neg()
                    .unwrap();
                let vf = (v - ret_t).unwrap().sqr().unwrap().mean_all().unwrap();
                let ent = (logp_all.exp().unwrap() * &logp_all)
                    .unwrap()
                    .sum(1)
                    .unwrap()
                    .mean_all()
                    .unwrap()
                    .neg()
                    .unwrap();
                let loss = (pg + (vf * 0.5).unwrap()).unwrap();
                let loss = (loss - (ent * 0.01).unwrap()).unwrap();
                opt.backward_step(&loss).unwrap();
            }
        }
        let mean = if finished.is_empty() {
            f64::NAN
        } else {
            finished.iter().sum::<f64>() / finished.len() as f64
        };
        curve.push(mean);
    }
    curve
}

#[test]
fn ppo_with_the_conv_encoder_learns_pixel_cartpole() {
    let curve = train(1);
    eprintln!("mean episode return per update: {curve:.1?}");
    let first = curve[0];
    let last: f64 = curve[UPDATES - 3..].iter().sum::<f64>() / 3.0;
    // A uniformly random CartPole policy averages about 22 steps per episode
    // (first update here: 20.5, the untrained policy is near uniform). Require
    // the mean return over the last 3 updates to at least double it and exceed
    // 50 (measured: 73.8; curve 20.5, 21.8, 23.4, ... 69.2, 70.3, 81.8).
    assert!(
        first < 40.0,
        "the untrained policy should be near random, got {first:.1}"
    );
    assert!(
        last > 50.0 && last > 2.0 * first,
        "no learning: first {first:.1}, last {last:.1}"
    );
}
