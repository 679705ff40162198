//! TRPO with the thesis's conv encoder (`net.encoder = "thesis"`, the
//! network of Chapter 4's experiments) on pixel CartPole: the natural-
//! gradient step runs through the encoder (forward-mode convolutions for
//! `J v`, candle's backward for `Jᵀ u`), stays inside the trust region, and
//! is deterministic. A smoke test of the wiring, not a learning test (the
//! Fisher-vector product itself is checked against candle's Jacobian in the
//! crate's unit tests).

use nsrl_agents::policy::{Activation, EncoderKind};
use nsrl_agents::trpo::{Trpo, TrpoConfig};
use nsrl_agents::NoHook;
use nsrl_envs::classic::cartpole::CartPole;
use nsrl_envs::pixels::CartPolePixels;
use nsrl_envs::wrappers::time_limit::TimeLimit;
use nsrl_envs::{Env, SyncVectorEnv, VectorEnv};

fn run(seed: u64) -> (Vec<f32>, Vec<(bool, f64, usize)>) {
    nsrl_agents::single_threaded();
    let mut cfg = TrpoConfig {
        n_envs: 2,
        n_steps: 64,
        batch_size: 64,
        n_critic_updates: 2,
        ..TrpoConfig::sb3()
    };
    cfg.net.encoder = EncoderKind::Thesis;
    cfg.net.encoder_features = 32;
    cfg.net.hidden_sizes = vec![];
    cfg.net.activation = Activation::Relu;
    let envs: Vec<Box<dyn Env>> = (0..cfg.n_envs)
        .map(|i| {
            let pixels = CartPolePixels::new(CartPole::new(i as u64), 32, 48, 2).unwrap();
            Box::new(TimeLimit::new(pixels, 500)) as Box<dyn Env>
        })
        .collect();
    let mut v = SyncVectorEnv::new(envs).unwrap();
    let (o, a) = (
        v.single_observation_space().clone(),
        v.single_action_space().clone(),
    );
    let mut trpo = Trpo::new(cfg, &o, &a, seed).unwrap();
    let enc = trpo.layout().get("encoder.conv1.weight").unwrap().clone();
    let w0 = enc.slice(trpo.params()).to_vec();
    let mut steps = Vec::new();
    for _ in 0..3 {
        let r = trpo.collect(&mut v).unwrap();
        let stats = trpo.update(&r, &mut NoHook).unwrap();
        let s = trpo.last_policy_step().unwrap();
        assert!(stats.value_loss.is_finite() && s.shs > 0.0, "{s:?}");
        if s.accepted {
            assert!(s.kl > 0.0 && s.kl < 0.01 && s.surrogate_after > s.surrogate_before);
        }
        steps.push((s.accepted, s.kl, s.line_search_steps));
    }
    assert!(steps.iter().any(|s| s.0), "no step accepted: {steps:?}");
    // The step moves the encoder (it is part of the policy).
    assert_ne!(enc.slice(trpo.params()), w0.as_slice());
    (trpo.params().to_vec(), steps)
}

#[test]
fn trpo_steps_through_the_conv_encoder_deterministically() {
    let t0 = std::time::Instant::now();
    let (a, sa) = run(1);
    let (b, sb) = run(1);
    eprintln!(
        "steps (accepted, kl, trials): {sa:?} ({:.1} s)",
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(a, b);
    assert_eq!(sa, sb);
}
