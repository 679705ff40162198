//! The fused gradient engine equals candle's autodiff (issue 3 speed work):
//! same loss terms and the same flat gradient up to float rounding, on a
//! categorical (CartPole) and a Gaussian (Pendulum) policy, with every loss
//! term on (entropy bonus, value clipping) and ratios away from 1 (after an
//! update, so clipping is active on some samples).

use nsrl_agents::ppo::GradEngine;
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};

fn check(env: &str, relu: bool) {
    nsrl_agents::single_threaded();
    let mut cfg = PpoConfig {
        n_envs: 2,
        n_steps: 128,
        batch_size: 64,
        n_epochs: 3,
        ent_coef: 0.05,
        clip_range_vf: 0.2,
        learning_rate: 3e-3,
        grad_engine: GradEngine::Candle,
        ..PpoConfig::sb3()
    };
    if relu {
        cfg.net.activation = nsrl_agents::policy::Activation::Relu;
    }
    let mut envs = SyncVectorEnv::make(env, 2, 5).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut cand = Ppo::new(cfg.clone(), &o, &a, 5).unwrap();
    let fused = Ppo::new(
        PpoConfig {
            grad_engine: GradEngine::Fused,
            ..cfg
        },
        &o,
        &a,
        5,
    )
    .unwrap();
    assert_eq!(cand.params(), fused.params());
    let r = cand.collect(&mut envs).unwrap();
    cand.update(&r, &mut NoHook).unwrap();
    let theta = cand.snapshot();
    let mut clipped_seen = false;
    for start in [0usize, 64, 128, 192] {
        let mb = r.minibatch(&(start..start + 64).collect::<Vec<_>>());
        let gc = cand.loss_grad_with(&theta, &mb).unwrap();
        let gf = fused.loss_grad_with(&theta, &mb).unwrap();
        clipped_seen |= gc.clip_fraction > 0.0;
        for (x, y) in [
            (gc.loss, gf.loss),
            (gc.policy_loss, gf.policy_loss),
            (gc.value_loss, gf.value_loss),
            (gc.entropy, gf.entropy),
            (gc.approx_kl, gf.approx_kl),
            (gc.clip_fraction, gf.clip_fraction),
        ] {
            assert!((x - y).abs() <= 1e-4 * (1.0 + x.abs()), "{env}: {x} vs {y}");
        }
        let scale = gc.grad.iter().fold(0f32, |m, v| m.max(v.abs()));
        for (i, (x, y)) in gc.grad.iter().zip(&gf.grad).enumerate() {
            assert!(
                (x - y).abs() <= 1e-4 * scale,
                "{env}: grad[{i}] candle {x} vs fused {y} (scale {scale})"
            );
        }
    }
    assert!(
        clipped_seen,
        "{env}: the check should cover clipped samples"
    );
}

#[test]
fn fused_matches_candle_on_a_categorical_policy() {
    check("cartpole", false);
}

#[test]
fn fused_matches_candle_on_a_gaussian_policy_with_relu() {
    check("pendulum", true);
}
