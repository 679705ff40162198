//! The `extra_loss` path of the update hook, exercised by
//! [`QuadraticPenalty`]: its term is differentiated by candle's autodiff
//! together with the PPO loss, so (a) the gradient with the hook minus the
//! plain gradient is the penalty's closed-form gradient `λ · w ⊙ (θ − a)`,
//! (b) the total gradient agrees with central finite differences of the
//! total loss (as in `gradients.rs`), and (c) an update with a strong
//! penalty ends nearer the anchor than a plain update.

mod common;

use common::cartpole_rollout as setup;
use nsrl_agents::adapters::quadratic::QuadraticPenalty;
use nsrl_agents::ppo::GradEngine;
use nsrl_agents::rollout::Minibatch;
use nsrl_agents::{NoHook, Ppo, PpoConfig};

/// A small MLP (one hidden layer of 8) on CartPole with every loss term on.
fn small_net(engine: GradEngine) -> PpoConfig {
    PpoConfig {
        n_steps: 64,
        batch_size: 64,
        ent_coef: 0.01,
        grad_engine: engine,
        net: nsrl_agents::policy::NetConfig {
            hidden_sizes: vec![8],
            ..Default::default()
        },
        ..PpoConfig::sb3()
    }
}

/// An anchor 0.1–0.3 away from `theta` in each coordinate, weights in
/// {0, 0.5, 1} and one whole tensor (the last, the critic's output bias)
/// with weight 0.
fn penalty(ppo: &Ppo, theta: &[f32], lambda: f64) -> QuadraticPenalty {
    let anchor: Vec<f32> = theta
        .iter()
        .enumerate()
        .map(|(i, t)| t + [0.1, -0.2, 0.3][i % 3])
        .collect();
    let mut weights: Vec<f32> = (0..theta.len()).map(|i| (i % 3) as f32 * 0.5).collect();
    let last = ppo.layout().entries.last().unwrap();
    last.slice_mut(&mut weights).fill(0.0);
    QuadraticPenalty::new(anchor, weights, lambda).unwrap()
}

/// The small learner, its first minibatch, its parameters and a penalty
/// of strength `lambda` around them.
fn fixture(engine: GradEngine, lambda: f64) -> (Ppo, Minibatch, Vec<f32>, QuadraticPenalty) {
    let (ppo, r) = setup(small_net(engine));
    let mb = r.minibatch(&(0..64).collect::<Vec<_>>());
    let theta = ppo.snapshot();
    let hook = penalty(&ppo, &theta, lambda);
    (ppo, mb, theta, hook)
}

#[test]
fn hook_gradient_minus_plain_gradient_is_the_penalty_gradient() {
    // Both gradients from candle's graph (the hook forces it; the plain one
    // is asked for with the candle engine), so the PPO part is the same
    // computation and the difference is the penalty's gradient up to one
    // f32 rounding of the sum.
    let (ppo, mb, theta, mut hook) = fixture(GradEngine::Candle, 10.0);
    let plain = ppo.loss().loss_and_grad(&theta, &mb, None).unwrap();
    let with = ppo
        .loss()
        .loss_and_grad(&theta, &mb, Some(&mut hook))
        .unwrap();
    let want = hook.gradient(&theta);
    let scale = want.iter().fold(0f32, |m, x| m.max(x.abs()));
    assert!(scale > 1.0, "{scale}");
    for (i, ((w, p), q)) in with.grad.iter().zip(&plain.grad).zip(&want).enumerate() {
        assert!(
            ((w - p) - q).abs() <= 1e-5 * scale,
            "param {i}: with − plain = {} vs λ·w·(θ − a) = {q}",
            w - p
        );
    }
    // The zero-weight tensor gets no penalty gradient at all.
    let last = ppo.layout().entries.last().unwrap();
    assert_eq!(last.slice(&with.grad), last.slice(&plain.grad));
    // The loss carries the penalty; the reported PPO terms do not.
    let p = hook.penalty(&theta);
    assert!(((with.loss - plain.loss) - p).abs() < 1e-5 * p, "{p}");
    assert_eq!(
        (with.policy_loss, with.value_loss, with.entropy),
        (plain.policy_loss, plain.value_loss, plain.entropy)
    );
}

#[test]
fn total_gradient_matches_finite_differences_of_the_total_loss() {
    // As `gradients.rs`: the f32 network allows no f64 differences, so a
    // step of 1e-2 on a small net (the penalty is quadratic: its central
    // difference is exact up to rounding). The tolerance is 0.2 % of the
    // largest gradient entry (≈ 0.02 here; measured errors ≤ 2e-4), tighter
    // than `gradients.rs`'s 2 % so that a missing penalty gradient (0.1 to
    // 0.3 on the weighted entries) fails.
    let (ppo, mb, theta, mut hook) = fixture(GradEngine::Fused, 1.0);
    let mut total = |p: &[f32]| ppo.loss().loss_and_grad(p, &mb, Some(&mut hook)).unwrap();
    let g = total(&theta).grad;
    let scale = g.iter().fold(0f32, |m, x| m.max(x.abs()));
    let h = 1e-2f32;
    for i in (0..theta.len()).step_by(7) {
        let mut p = theta.clone();
        p[i] += h;
        let up = total(&p).loss;
        p[i] -= 2.0 * h;
        let down = total(&p).loss;
        let fd = ((up - down) / (2.0 * h as f64)) as f32;
        assert!(
            (fd - g[i]).abs() < 2e-3 * scale,
            "param {i}: fd {fd} vs autodiff {}",
            g[i]
        );
    }
}

#[test]
fn an_update_with_the_penalty_ends_nearer_the_anchor() {
    // A strong L2 anchor 0.01 from the start in every coordinate: its
    // gradient (100 · 0.01 = 1 per entry) dominates PPO's, so each of the
    // 2 · 4 Adam steps (≈ lr = 3e-4 per entry, 2.4e-3 in all < 0.01) moves
    // towards the anchor, while the plain update wanders off it.
    let cfg = PpoConfig {
        n_steps: 256,
        batch_size: 64,
        n_epochs: 2,
        ..PpoConfig::sb3()
    };
    let (mut plain, r) = setup(cfg);
    let mut anchored = plain.clone();
    let start = plain.snapshot();
    let anchor: Vec<f32> = start
        .iter()
        .enumerate()
        .map(|(i, t)| t + if i % 2 == 0 { 0.01 } else { -0.01 })
        .collect();
    let dist = |p: &[f32]| {
        p.iter()
            .zip(&anchor)
            .map(|(x, a)| ((x - a) as f64).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let mut hook = QuadraticPenalty::l2(anchor.clone(), 100.0).unwrap();
    plain.update(&r, &mut NoHook).unwrap();
    let stats = anchored.update(&r, &mut hook).unwrap();
    assert_eq!(stats.minibatch_steps, 8);
    let (d0, d_plain, d_anchored) = (dist(&start), dist(plain.params()), dist(anchored.params()));
    assert!(d_anchored < 0.9 * d0, "{d_anchored} vs start {d0}");
    assert!(
        d_anchored < 0.9 * d_plain,
        "{d_anchored} vs plain {d_plain}"
    );
}
