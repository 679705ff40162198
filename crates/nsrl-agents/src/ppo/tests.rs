//! Unit tests of the PPO learner (config checks, annealing, early stop,
//! the [`Learner`] interface).

use super::*;

fn learner(cfg: PpoConfig) -> Ppo {
    let obs = Space::box1(vec![-1.0; 4], vec![1.0; 4]);
    Ppo::new(cfg, &obs, &Space::discrete(2), 0).unwrap()
}

#[test]
fn learning_rate_anneals_linearly_over_the_horizon() {
    let mut p = learner(PpoConfig::cleanrl());
    assert_eq!(p.current_lr(), 2.5e-4); // no horizon: constant
    p.set_lr_horizon(LrHorizon::Steps(1000));
    p.env_steps = 250;
    assert!((p.current_lr() - 2.5e-4 * 0.75).abs() < 1e-15); // hand value
    p.env_steps = 2000;
    assert_eq!(p.current_lr(), 0.0);
    let mut q = learner(PpoConfig::sb3()); // anneal_lr = false
    q.set_lr_horizon(LrHorizon::Steps(1000));
    q.env_steps = 500;
    assert_eq!(q.current_lr(), 3e-4);
}

#[test]
fn presets_pass_their_checks_and_bad_values_name_the_field() {
    for name in PRESETS {
        PpoConfig::preset(name).unwrap().check().unwrap();
    }
    let e = PpoConfig {
        batch_size: 4096,
        ..PpoConfig::sb3()
    }
    .check()
    .unwrap_err();
    assert!(
        e.to_string().contains("ppo.batch_size") && e.to_string().contains("1..=2048"),
        "{e}"
    );
    let e = PpoConfig {
        gae_lambda: f64::NAN,
        ..PpoConfig::sb3()
    }
    .check()
    .unwrap_err();
    assert!(e.to_string().contains("ppo.gae_lambda"), "{e}");
    assert!(PpoConfig::preset("sb4")
        .unwrap_err()
        .to_string()
        .contains("sb3, cleanrl, thesis"));
}

#[test]
fn target_kl_stops_the_update_early() {
    // A tiny target KL: the first minibatch has ratio 1 (KL 0) and steps;
    // after a large step the next minibatch's KL exceeds 1.5 · 1e-9.
    let cfg = PpoConfig {
        n_steps: 256,
        learning_rate: 0.05,
        target_kl: 1e-9,
        ..PpoConfig::sb3()
    };
    let mut p = learner(cfg);
    let n = 256;
    let mut r = Rollout {
        n_envs: 1,
        n_steps: n,
        obs_dim: 4,
        act_dim: 1,
        obs: (0..n * 4).map(|i| ((i % 7) as f32 - 3.0) / 3.0).collect(),
        actions: (0..n).map(|i| (i % 2) as f32).collect(),
        rewards: vec![1.0; n],
        terminated: vec![false; n],
        truncated: vec![false; n],
        values: vec![0.0; n],
        final_values: vec![0.0; n],
        last_values: vec![0.0],
        stages: vec![0; n],
        ..Rollout::default()
    };
    let theta = p.snapshot();
    r.log_probs = (0..n)
        .map(|i| {
            let o = &r.obs[i * 4..(i + 1) * 4];
            let z = p.net().actor_output(&theta, o);
            let lse = (z[0].exp() + z[1].exp()).ln();
            z[i % 2] - lse
        })
        .collect();
    r.advantages = (0..n)
        .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    r.returns = vec![1.0; n];
    let s = p.update(&r, &mut crate::NoHook).unwrap();
    assert!(s.early_stopped);
    assert!(
        s.minibatch_steps >= 1 && s.minibatch_steps < 40,
        "{}",
        s.minibatch_steps
    );
    assert_eq!(s.epochs, 1);
}

#[test]
fn learner_trait_drives_ppo_bit_for_bit_like_the_inherent_calls() {
    use nsrl_envs::SyncVectorEnv;
    crate::single_threaded();
    let cfg = PpoConfig {
        n_envs: 2,
        n_steps: 64,
        batch_size: 32,
        n_epochs: 2,
        anneal_lr: true,
        ..PpoConfig::sb3()
    };
    let mk = || SyncVectorEnv::make("cartpole", 2, 4).unwrap();
    let (mut env_a, mut env_b) = (mk(), mk());
    let (o, a) = (
        env_a.single_observation_space().clone(),
        env_a.single_action_space().clone(),
    );
    let mut inherent = Ppo::new(cfg.clone(), &o, &a, 4).unwrap();
    let mut boxed: Box<dyn Learner> = Box::new(Ppo::new(cfg, &o, &a, 4).unwrap());
    let dynamic: &mut dyn Learner = boxed.as_mut();
    inherent.set_lr_horizon(LrHorizon::Steps(1000));
    dynamic.set_lr_horizon(LrHorizon::Steps(1000));
    for _ in 0..3 {
        let ra = inherent.collect(&mut env_a).unwrap();
        let rb = dynamic.collect(&mut env_b).unwrap();
        assert_eq!(ra, rb);
        let sa = inherent.update(&ra, &mut crate::NoHook).unwrap();
        let sb = dynamic.update(&rb, &mut crate::NoHook).unwrap();
        assert_eq!(sa, sb);
    }
    let bits = |p: &[f32]| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(inherent.params()), bits(dynamic.params()));
    assert_eq!(dynamic.snapshot(), inherent.snapshot());
    assert_eq!(dynamic.layout(), inherent.layout());
    assert_eq!(
        (dynamic.env_steps(), dynamic.updates()),
        (inherent.env_steps(), 3)
    );
    // The loss seen through the trait is the learner's own loss.
    let r = inherent.collect(&mut env_a).unwrap();
    let mb = r.minibatch(&(0..32).collect::<Vec<_>>());
    let via_trait = dynamic
        .loss()
        .loss_and_grad(inherent.params(), &mb)
        .unwrap();
    assert_eq!(via_trait, inherent.loss_grad(&mb).unwrap());
    // restore and reinit through the trait.
    let before = dynamic.snapshot();
    dynamic.reinit();
    inherent.reinit();
    assert_eq!(bits(dynamic.params()), bits(inherent.params()));
    dynamic.restore(&before).unwrap();
    assert_eq!(dynamic.params(), before.as_slice());
    assert!(dynamic.restore(&before[1..]).is_err());
}

/// `reward_scale` scales the rewards the learner trains on (CartPole's +1
/// becomes 0.25) but not the episode returns it reports.
#[test]
fn reward_scale_scales_training_rewards_not_returns() {
    use nsrl_envs::{SyncVectorEnv, VectorEnv};
    let run = |scale: f64| {
        let cfg = PpoConfig {
            n_steps: 64,
            reward_scale: scale,
            ..PpoConfig::sb3()
        };
        let mut envs = SyncVectorEnv::make("cartpole", 1, 0).unwrap();
        let (o, a) = (
            envs.single_observation_space().clone(),
            envs.single_action_space().clone(),
        );
        Ppo::new(cfg, &o, &a, 0)
            .unwrap()
            .collect(&mut envs)
            .unwrap()
    };
    let (one, quarter) = (run(1.0), run(0.25));
    assert!(one.rewards.iter().all(|&r| r == 1.0));
    assert!(quarter.rewards.iter().all(|&r| r == 0.25));
    assert!(!one.episodes.is_empty());
    let rets = |r: &Rollout| r.episodes.iter().map(|e| e.ret).collect::<Vec<_>>();
    assert_eq!(rets(&one), rets(&quarter));
}
