//! Unit tests: every hand-written gradient against central finite
//! differences (tanh networks, so that the loss is smooth), the config's
//! checks, and determinism.

use nsrl_envs::Space;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::mlp::Mlp;
use super::*;
use crate::policy::Activation;

/// Checks `grad` against central differences of `loss` on every `stride`-th
/// coordinate: |fd − g| ≤ 2e-3 + 2 % · |g| (f32 losses, h = 1e-2; the
/// curvature error of a tanh network at this h is ≈ 1e-4).
fn check_fd(theta: &[f32], grad: &[f32], stride: usize, loss: impl Fn(&[f32]) -> f64) {
    let h = 1e-2f32;
    let mut checked = 0;
    for i in (0..theta.len()).step_by(stride) {
        let mut t = theta.to_vec();
        t[i] += h;
        let up = loss(&t);
        t[i] -= 2.0 * h;
        let down = loss(&t);
        let fd = (up - down) / (2.0 * h as f64);
        let g = grad[i] as f64;
        assert!(
            (fd - g).abs() <= 2e-3 + 0.02 * g.abs(),
            "coordinate {i}: finite difference {fd}, gradient {g}"
        );
        checked += 1;
    }
    assert!(checked > 10, "too few coordinates checked");
}

fn randn(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n).map(|_| rng.sample(StandardNormal)).collect()
}

#[test]
fn mlp_gradients_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mlp = Mlp::new(vec![3, 8, 5, 2], Activation::Tanh);
    let p = mlp.init(&mut rng);
    let b = 4;
    let x = randn(b * 3, &mut rng);
    let w = randn(b * 2, &mut rng);
    // L = Σ w ⊙ f(x).
    let loss = |p: &[f32], x: &[f32]| -> f64 {
        let a = mlp.forward(p, x, b);
        a.last()
            .unwrap()
            .iter()
            .zip(&w)
            .map(|(&o, &c)| (o * c) as f64)
            .sum()
    };
    let acts = mlp.forward(&p, &x, b);
    let mut g = vec![0f32; p.len()];
    let dx = mlp
        .backward(&p, &acts, w.clone(), b, Some(&mut g), true)
        .unwrap();
    check_fd(&p, &g, 1, |t| loss(t, &x));
    check_fd(&x, &dx, 1, |t| loss(&p, t));
}

/// A continuous-action learner with a small tanh network, random critics
/// and a random batch.
fn small(space: Space, seed: u64) -> (Sac, Batch) {
    let cfg = SacConfig {
        hidden_sizes: vec![16, 16],
        activation: Activation::Tanh,
        ..SacConfig::sb3()
    };
    let obs = Space::box1(vec![-1.0; 3], vec![1.0; 3]);
    let sac = Sac::new(cfg, &obs, &space, seed).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
    let b = 8;
    let ad = sac.act_dim;
    let actions = if sac.is_discrete() {
        (0..b)
            .map(|_| rng.random_range(0..sac.n_actions) as f32)
            .collect()
    } else {
        (0..b * ad).map(|_| rng.random_range(-0.9..0.9)).collect()
    };
    let batch = Batch {
        len: b,
        obs: randn(b * 3, &mut rng),
        actions,
        rewards: randn(b, &mut rng),
        next_obs: randn(b * 3, &mut rng),
        dones: (0..b).map(|i| (i % 3 == 0) as u8 as f32).collect(),
    };
    (sac, batch)
}

#[test]
fn continuous_actor_gradient_matches_finite_differences() {
    let (sac, batch) = small(Space::box1(vec![-2.0, -1.0], vec![2.0, 1.0]), 1);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let eps = randn(batch.len * 2, &mut rng);
    let alpha = 0.7;
    let pi = sac.squashed(&sac.actor_p, &batch.obs, &eps, batch.len);
    let (_, g, _) = sac.actor_grad_continuous(&batch.obs, &pi, &eps, alpha, false);
    check_fd(&sac.actor_p, &g, 3, |t| {
        let pi = sac.squashed(t, &batch.obs, &eps, batch.len);
        sac.actor_grad_continuous(&batch.obs, &pi, &eps, alpha, false)
            .0
    });
}

#[test]
fn discrete_actor_gradient_matches_finite_differences() {
    let (sac, batch) = small(Space::Discrete { n: 3, start: 0 }, 2);
    let alpha = 0.4;
    let z = sac.actor.forward(&sac.actor_p, &batch.obs, batch.len);
    let (_, g, _) = sac.actor_grad_discrete(&batch.obs, &z, alpha, false);
    check_fd(&sac.actor_p, &g, 3, |t| {
        let z = sac.actor.forward(t, &batch.obs, batch.len);
        sac.actor_grad_discrete(&batch.obs, &z, alpha, false).0
    });
}

#[test]
fn critic_gradient_matches_finite_differences() {
    for space in [
        Space::box1(vec![-1.0], vec![1.0]),
        Space::Discrete { n: 2, start: 0 },
    ] {
        let (sac, batch) = small(space, 3);
        let (od, ad, b) = (sac.obs_dim, sac.act_dim, batch.len);
        let x = if sac.is_discrete() {
            batch.obs.clone()
        } else {
            update::concat_rows(&batch.obs, od, &batch.actions, ad, b)
        };
        let col = |i: usize| {
            if sac.is_discrete() {
                batch.actions[i] as usize
            } else {
                0
            }
        };
        let (_, g, dx) = sac.critic_grad(&x, b, &batch.rewards, col, true);
        check_fd(&sac.critic_p, &g, 5, |t| {
            let mut s = sac.clone();
            s.critic_p.copy_from_slice(t);
            s.critic_grad(&x, b, &batch.rewards, col, false).0
        });
        check_fd(&x, &dx.unwrap(), 1, |t| {
            sac.critic_grad(t, b, &batch.rewards, col, false).0
        });
    }
}

#[test]
fn squashed_log_prob_is_the_change_of_variables() {
    // One dimension, μ = 0 forced by zero output weights and biases:
    // log π(tanh u) = log N(u; 0, σ) − log(1 − tanh² u + 1e-6).
    let (mut sac, batch) = small(Space::box1(vec![-1.0], vec![1.0]), 4);
    sac.actor_p.iter_mut().for_each(|v| *v = 0.0);
    let eps = vec![0.5f32; batch.len];
    let s = sac.squashed(&sac.actor_p, &batch.obs, &eps, batch.len);
    let u = 0.5f64; // σ = exp(0) = 1
    let want = -0.5 * u * u
        - 0.5 * (2.0 * std::f64::consts::PI).ln()
        - (1.0 - u.tanh().powi(2) + 1e-6).ln();
    for &lp in &s.logp {
        assert!((lp as f64 - want).abs() < 1e-5, "{lp} vs {want}");
    }
}

#[test]
fn config_errors_name_the_field() {
    let cfg = SacConfig {
        tau: 1.5,
        ..SacConfig::sb3()
    };
    let e = cfg.check().unwrap_err().to_string();
    assert!(e.contains("sac.tau") && e.contains("[0, 1]"), "{e}");
    let cfg: SacConfig = toml::from_str("learning_rate = 1e-3\nbatch_size = 64").unwrap();
    assert_eq!(cfg.batch_size, 64);
    assert_eq!(cfg.tau, 0.005);
    assert!(toml::from_str::<SacConfig>("bogus = 1").is_err());
}

#[test]
fn training_twice_gives_the_same_numbers() {
    let run = || {
        let cfg = SacConfig {
            batch_size: 32,
            hidden_sizes: vec![16, 16],
            ..SacConfig::pendulum()
        };
        let mut envs = nsrl_envs::SyncVectorEnv::make("pendulum", 1, 5).unwrap();
        let (o, a) = (
            envs.single_observation_space().clone(),
            envs.single_action_space().clone(),
        );
        let mut sac = Sac::new(cfg, &o, &a, 5).unwrap();
        sac.learn(&mut envs, 400).unwrap();
        assert_eq!(sac.grad_steps(), 300);
        (sac.actor_p.clone(), sac.critic_p.clone(), sac.log_alpha)
    };
    assert_eq!(run(), run());
}

#[test]
fn pixel_critic_gradient_reaches_the_encoder() {
    // 8 × 8 × 2 images, the thesis encoder (ReLU convs) with a tanh head;
    // the critic loss's gradient with respect to the encoder's parameters
    // (MLP input gradient → candle backward) against finite differences.
    let cfg = SacConfig {
        hidden_sizes: vec![16],
        activation: Activation::Tanh,
        encoder: crate::policy::EncoderKind::Thesis,
        encoder_features: 8,
        ..SacConfig::sb3()
    };
    let obs_space = Space::Box {
        low: vec![0.0; 128],
        high: vec![1.0; 128],
        shape: vec![8, 8, 2],
    };
    let act = Space::box1(vec![-1.0], vec![1.0]);
    let sac = Sac::new(cfg, &obs_space, &act, 9).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let b = 4;
    let obs: Vec<f32> = (0..b * 128).map(|_| rng.random_range(0.0..1.0)).collect();
    let actions: Vec<f32> = (0..b).map(|_| rng.random_range(-1.0..1.0)).collect();
    let y = randn(b, &mut rng);
    let fd = sac.feat_dim;
    let loss_at = |s: &Sac| {
        let (f, _) = s.feats(update::Net::Critic, &obs, b).unwrap();
        let x = update::concat_rows(&f, fd, &actions, 1, b);
        s.critic_grad(&x, b, &y, |_| 0, false).0
    };
    let (f, t) = sac.feats(update::Net::Critic, &obs, b).unwrap();
    let x = update::concat_rows(&f, fd, &actions, 1, b);
    let (_, _, dx) = sac.critic_grad(&x, b, &y, |_| 0, true);
    let d: Vec<f32> = dx
        .unwrap()
        .chunks_exact(fd + 1)
        .flat_map(|r| r[..fd].to_vec())
        .collect();
    let enc = &sac.encoders.as_ref().unwrap().critic;
    let g = enc.backward(&t.unwrap(), d).unwrap();
    let p = enc.params();
    let gmax = g.iter().fold(0f32, |m, v| m.max(v.abs()));
    assert!(
        gmax > 0.05,
        "the check needs sizeable gradients, max |g| = {gmax}"
    );
    check_fd(&p, &g, 7, |t| {
        let s = sac.clone();
        s.encoders.as_ref().unwrap().critic.set_params(t).unwrap();
        loss_at(&s)
    });
}
