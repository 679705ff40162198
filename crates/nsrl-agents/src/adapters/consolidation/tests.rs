//! Tests of policy consolidation: the KL loss on hand-computed categorical
//! cases, the two gradient engines against each other and against finite
//! differences, and the cascade on PPO (nothing changes when `π1`'s terms
//! are off; the hidden policies move less than the visible one).

use super::*;
use crate::hook::NoHook;
use crate::policy::NetConfig;
use crate::ppo::{Ppo, PpoConfig};
use nsrl_envs::vector::{SyncVectorEnv, VectorEnv};
use nsrl_envs::Space;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A 1-d-observation, 2-action network whose logits are its last bias
/// (all actor weights 0): any state's logits are `logits`.
fn constant_policy(logits: [f32; 2]) -> (ActorCritic, Vec<f32>) {
    let cfg = NetConfig {
        hidden_sizes: vec![1],
        ..NetConfig::default()
    };
    let obs = Space::box1(vec![-1.0], vec![1.0]);
    let net = ActorCritic::new(&cfg, &obs, &Space::discrete(2)).unwrap();
    let mut theta = vec![0f32; net.layout().len()];
    let e = net.layout().get("actor.1.bias").unwrap();
    e.slice_mut(&mut theta).copy_from_slice(&logits);
    (net, theta)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn the_categorical_kl_and_its_gradient_match_the_hand_values() {
    // p = softmax(0, ln 3) = (1/4, 3/4), q = softmax(0, 0) = (1/2, 1/2):
    // KL(p‖q) = ¼ ln ½ + ¾ ln 3/2 = −0.1732868 + 0.3040988 = 0.1308120.
    // ∂KL/∂z = p (log p − log q − KL) = (¼ (ln ½ − KL), ¾ (ln 3/2 − KL))
    //        = (−0.2059898, 0.2059898), the same for every state, so the
    // mean over the batch is this; weight 2 doubles loss and gradient.
    let (net, theta) = constant_policy([0.0, 3f32.ln()]);
    let q = [0f32; 4]; // two states' logits (0, 0)
    let obs = [0.3f32, -0.7];
    let t = [KlTarget {
        weight: 2.0,
        outputs: &q,
        log_std: None,
    }];
    for lg in [
        kl_loss_grad(&net, &theta, &obs, 2, &t).unwrap(),
        kl::kl_loss_grad_candle(&net, &theta, &obs, 2, &t).unwrap(),
    ] {
        assert!(close(lg.kls[0], 0.130_812_0, 1e-5), "{:?}", lg.kls);
        assert!(close(lg.loss, 0.261_624_0, 1e-5), "{}", lg.loss);
        let g = net.layout().get("actor.1.bias").unwrap().slice(&lg.grad);
        assert!(close(g[0] as f64, -0.411_979_6, 1e-4), "{g:?}");
        assert!(close(g[1] as f64, 0.411_979_6, 1e-4), "{g:?}");
        // The critic gets nothing.
        let c = net.layout().get("critic.0.weight").unwrap().slice(&lg.grad);
        assert!(c.iter().all(|&x| x == 0.0));
    }
    // KL(q‖p) = ½ ln 2 + ½ ln ⅔ = 0.1438410 (the other direction differs).
    let p = [0.0, 3f32.ln(), 0.0, 3f32.ln()];
    let kind = net.action_kind();
    assert!(close(
        mean_kl(kind, &q, None, &p, None, 2),
        0.143_841_0,
        1e-5
    ));
    assert!(close(
        mean_kl(kind, &p, None, &q, None, 2),
        0.130_812_0,
        1e-5
    ));
}

#[test]
fn the_cascade_loss_of_two_policies_matches_the_hand_values() {
    // N = 2, β = 0.5, ω = 4, ω12 = 1. At the update's start π1 = (¼, ¾)
    // (logits (0, ln 3)) and π2 = (½, ½). Then π1 moves to (¾, ¼).
    // π1's loss: β KL(π1‖π1^old) + ω12 KL(π1‖π2^old)
    //   = 0.5 · (¾ ln 3 + ¼ ln ⅓) + (¾ ln 3/2 + ¼ ln ½)
    //   = 0.5 · 0.5493061 + 0.1308120 = 0.4054651.
    // π2's loss (at π2 = π2^old): β ω KL(π2‖π2^old) + ω KL(π2‖π1^old)
    //   = 0 + 4 · 0.1438410 = 0.5753641.
    let cfg = CascadeConfig {
        depth: 2,
        ..CascadeConfig::paper()
    };
    let (net, visible) = constant_policy([0.0, 3f32.ln()]);
    let mut c = PolicyCascade::new(&net, &visible, cfg).unwrap();
    let (_, pi2) = constant_policy([0.0, 0.0]);
    c.hidden[0] = pi2.clone();
    let obs = [0.1f32, 0.2, 0.3];
    c.begin_update(&visible, &obs, 3, 0.01).unwrap();
    // Neighbour KL at the start: KL(π1^old ‖ π2^old) = 0.1308120.
    assert!(close(c.stats().neighbour_kl[0], 0.130_812_0, 1e-5));
    let mb = Minibatch {
        indices: vec![2, 0],
        obs: vec![0.3, 0.1],
        old_log_probs: vec![0.0; 2],
        ..Minibatch::default()
    };
    let (_, moved) = constant_policy([3f32.ln(), 0.0]);
    let v = c.visible_loss_grad(&moved, &mb).unwrap().unwrap();
    assert!(close(v.loss, 0.405_465_1, 1e-5), "{}", v.loss);
    assert!(close(v.kls[0], 0.549_306_1, 1e-5) && close(v.kls[1], 0.130_812_0, 1e-5));
    let losses = c.step_hidden(&mb).unwrap();
    assert!(close(losses[0], 0.575_364_1, 1e-5), "{losses:?}");
    // Adam's first step moves each logit by lr_2 = 0.01 / 4 against the
    // gradient's sign: π2 leans towards π1^old's second action.
    let b = net
        .layout()
        .get("actor.1.bias")
        .unwrap()
        .slice(&c.hidden[0]);
    assert!(
        close(b[0] as f64, -0.0025, 1e-3) && close(b[1] as f64, 0.0025, 1e-3),
        "{b:?}"
    );
    assert_eq!(c.stats().hidden_steps, 1);
}

#[test]
fn the_terms_and_learning_rates_follow_the_paper() {
    let c = CascadeConfig::paper();
    assert_eq!(c.terms(0), vec![(0, 0.5), (1, 1.0)]);
    assert_eq!(c.terms(1), vec![(1, 2.0), (0, 4.0), (2, 1.0)]);
    // The deepest has no deeper neighbour: β ω⁷ = 8192.
    assert_eq!(c.terms(7), vec![(7, 8192.0), (6, 4.0)]);
    assert_eq!(c.lr_scale(0), 1.0);
    assert_eq!(c.lr_scale(7), 4f64.powi(-7));
    let off = CascadeConfig {
        omega12: 0.0,
        visible_kl: false,
        ..c.clone()
    };
    assert!(off.terms(0).is_empty());
    let one = CascadeConfig {
        depth: 1,
        ..c.clone()
    };
    assert_eq!(one.terms(0), vec![(0, 0.5)]);
    for bad in [
        CascadeConfig {
            depth: 0,
            ..c.clone()
        },
        CascadeConfig {
            omega: 0.0,
            ..c.clone()
        },
        CascadeConfig {
            omega12: -1.0,
            ..c.clone()
        },
        CascadeConfig {
            beta: f64::NAN,
            ..c.clone()
        },
    ] {
        assert!(bad.check().is_err(), "{bad:?}");
    }
}

/// Random parameters and observations for a network with action space `act`.
fn random_case(act: Space, seed: u64) -> (ActorCritic, Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) {
    let cfg = NetConfig {
        hidden_sizes: vec![7, 5],
        log_std_init: -0.4,
        ..NetConfig::default()
    };
    let obs_s = Space::box1(vec![-1.0; 3], vec![1.0; 3]);
    let net = ActorCritic::new(&cfg, &obs_s, &act).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut theta = net.init_params(&mut rng);
    // Larger output weights than the init's 0.01 gain, so KLs are not tiny.
    for x in theta.iter_mut() {
        *x += rng.random_range(-0.3..0.3);
    }
    let other: Vec<f32> = theta
        .iter()
        .map(|&x| x + rng.random_range(-0.5..0.5))
        .collect();
    let b = 6;
    let obs: Vec<f32> = (0..b * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
    let q = actor_outputs(&net, &other, &obs, b).unwrap();
    (net, theta, other, obs, q)
}

#[test]
fn the_plain_engine_matches_candle_and_finite_differences() {
    for act in [Space::discrete(3), Space::box1(vec![-1.0; 2], vec![1.0; 2])] {
        let (net, theta, other, obs, q) = random_case(act, 5);
        let ls = net
            .log_std_entry()
            .map(|i| net.layout().entries[i].slice(&other).to_vec());
        let t = [
            KlTarget {
                weight: 1.5,
                outputs: &q,
                log_std: ls.as_deref(),
            },
            KlTarget {
                weight: 0.25,
                outputs: &q,
                log_std: ls.as_deref(),
            },
        ];
        let a = kl_loss_grad(&net, &theta, &obs, 6, &t).unwrap();
        let c = kl::kl_loss_grad_candle(&net, &theta, &obs, 6, &t).unwrap();
        assert!(a.loss > 1e-3, "{}", a.loss);
        assert!(close(a.loss, c.loss, 1e-4), "{} {}", a.loss, c.loss);
        let scale = c.grad.iter().fold(0f32, |m, &x| m.max(x.abs()));
        for (x, y) in a.grad.iter().zip(&c.grad) {
            assert!((x - y).abs() <= 1e-4 * scale, "{x} {y}");
        }
        // The mean KL of the two policies is the unweighted term.
        let m = mean_kl(
            net.action_kind(),
            &actor_outputs(&net, &theta, &obs, 6).unwrap(),
            net.log_std_entry()
                .map(|i| net.layout().entries[i].slice(&theta)),
            &q,
            ls.as_deref(),
            6,
        );
        assert!(close(m, a.kls[0], 1e-4), "{m} {:?}", a.kls);
        // Central differences on a few actor entries (f64 loss via mean_kl).
        let loss_at = |th: &[f32]| {
            let out = actor_outputs(&net, th, &obs, 6).unwrap();
            let lsp = net
                .log_std_entry()
                .map(|i| net.layout().entries[i].slice(th).to_vec());
            1.75 * mean_kl(
                net.action_kind(),
                &out,
                lsp.as_deref(),
                &q,
                ls.as_deref(),
                6,
            )
        };
        for name in ["actor.0.weight", "actor.2.bias", "actor.log_std"] {
            let Some(e) = net.layout().get(name) else {
                continue;
            };
            let i = e.offset;
            let h = 1e-2f32;
            let (mut up, mut dn) = (theta.clone(), theta.clone());
            up[i] += h;
            dn[i] -= h;
            let fd = (loss_at(&up) - loss_at(&dn)) / (2.0 * h as f64);
            assert!(
                (fd - a.grad[i] as f64).abs() < 2e-3 * (1.0 + fd.abs()),
                "{name}: {fd} vs {}",
                a.grad[i]
            );
        }
    }
}

/// `updates` thesis-preset PPO updates on CartPole with `hook`.
fn train(hook: &mut dyn UpdateHook, updates: usize, cascade: bool) -> (Ppo, Option<Vec<f32>>) {
    let cfg = PpoConfig::thesis();
    let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, 3).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut ppo = Ppo::new(cfg, &o, &a, 3).unwrap();
    let mut pc = cascade
        .then(|| PolicyCascade::new(ppo.net(), ppo.params(), CascadeConfig::paper()).unwrap());
    let mut last_obs = None;
    for _ in 0..updates {
        let r = ppo.collect(&mut envs).unwrap();
        match pc.as_mut() {
            Some(c) => {
                c.begin_update(ppo.params(), &r.obs, r.len(), ppo.current_lr())
                    .unwrap();
                ppo.update(&r, c).unwrap();
            }
            None => {
                ppo.update(&r, hook).unwrap();
            }
        }
        last_obs = Some(r.obs);
    }
    if let Some(c) = pc {
        let s = c.stats();
        // π1 has moved; each deeper policy less than the one above it, the
        // deepest least.
        assert!(s.drift[0] > 0.0, "{:?}", s.drift);
        assert!(
            s.drift[7] < s.drift[0] && s.drift[7] <= s.drift[1],
            "{:?}",
            s.drift
        );
        assert_eq!(s.hidden_steps, (updates * 16) as u64);
        assert!(s.neighbour_kl.iter().all(|&k| k >= 0.0 && k.is_finite()));
    }
    (ppo, last_obs)
}

#[test]
fn with_pi1s_terms_off_ppo_is_unchanged_bit_for_bit_and_the_deep_policies_lag() {
    let (plain, _) = train(&mut NoHook, 6, false);
    // β_1 and ω12 off: the hidden policies train, π1 is plain PPO.
    let mut envs = SyncVectorEnv::make("cartpole", 1, 3).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut ppo = Ppo::new(PpoConfig::thesis(), &o, &a, 3).unwrap();
    let off = CascadeConfig {
        omega12: 0.0,
        visible_kl: false,
        ..CascadeConfig::paper()
    };
    let mut c = PolicyCascade::new(ppo.net(), ppo.params(), off).unwrap();
    for _ in 0..6 {
        let r = ppo.collect(&mut envs).unwrap();
        c.begin_update(ppo.params(), &r.obs, r.len(), ppo.current_lr())
            .unwrap();
        ppo.update(&r, &mut c).unwrap();
    }
    assert_eq!(ppo.params(), plain.params());
    assert!(c.stats().hidden_steps > 0 && c.stats().visible_steps == 0);
    assert_ne!(c.hidden()[0], plain.params());
    // With the paper's weights π1 differs from PPO, and the cascade lags.
    let (pc, _) = train(&mut NoHook, 6, true);
    assert_ne!(pc.params(), plain.params());
}

#[test]
fn an_encoder_network_trains_through_candle_and_its_critic_is_left_alone() {
    let cfg = NetConfig {
        encoder: crate::policy::EncoderKind::Thesis,
        hidden_sizes: vec![],
        ..NetConfig::default()
    };
    let obs_s = Space::box_uniform(0.0, 1.0, vec![16, 16, 2]);
    let net = ActorCritic::new(&cfg, &obs_s, &Space::discrete(3)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let theta = net.init_params(&mut rng);
    let n = 4;
    let obs: Vec<f32> = (0..n * 512).map(|_| rng.random_range(0.0..1.0)).collect();
    let cc = CascadeConfig {
        depth: 3,
        ..CascadeConfig::paper()
    };
    let mut c = PolicyCascade::new(&net, &theta, cc).unwrap();
    // The hidden policies differ from π1, so their KL terms pull.
    for h in c.hidden.iter_mut() {
        for x in h.iter_mut() {
            *x += rng.random_range(-0.2..0.2);
        }
    }
    let before = c.hidden[0].clone();
    c.begin_update(&theta, &obs, n, 1e-3).unwrap();
    let mb = Minibatch {
        indices: vec![1, 3],
        obs: [&obs[512..1024], &obs[1536..2048]].concat(),
        old_log_probs: vec![0.0; 2],
        ..Minibatch::default()
    };
    let v = c.visible_loss_grad(&theta, &mb).unwrap().unwrap();
    assert!(v.loss > 0.0, "{}", v.loss);
    let enc = net
        .layout()
        .entries
        .iter()
        .find(|e| e.name.starts_with("encoder"))
        .expect("an encoder entry");
    assert!(enc.slice(&v.grad).iter().any(|&g| g != 0.0));
    c.step_hidden(&mb).unwrap();
    let critic = net.layout().part_range(crate::layout::NetPart::Critic);
    assert_eq!(c.hidden[0][critic.clone()], before[critic.clone()]);
    assert_ne!(c.hidden[0][..critic.start], before[..critic.start]);
}
