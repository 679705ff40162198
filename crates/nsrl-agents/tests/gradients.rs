//! Flat-gradient plumbing (issue 3): the gradient a hook sees is exactly the
//! loss gradient, writing it back unchanged leaves the update bit-identical,
//! a projected gradient changes the update exactly as Adam's formula says,
//! `loss_grad_with` evaluates another parameter set, and the candle gradient
//! agrees with central finite differences.

mod common;

use common::cartpole_rollout as setup;
use nsrl_agents::hook::{GradContext, UpdateHook};
use nsrl_agents::layout::{dot, NetPart};
use nsrl_agents::{NoHook, Ppo, PpoConfig, Result};
use nsrl_envs::{SyncVectorEnv, VectorEnv};

fn small() -> PpoConfig {
    PpoConfig {
        n_steps: 256,
        batch_size: 64,
        n_epochs: 2,
        ..PpoConfig::sb3()
    }
}

/// Records every gradient and writes it back unchanged.
#[derive(Default)]
struct Recorder {
    grads: Vec<Vec<f32>>,
    with_own_params: Vec<Vec<f32>>,
}

impl UpdateHook for Recorder {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> Result<()> {
        self.grads.push(ctx.grad.to_vec());
        self.with_own_params
            .push(ctx.loss_grad_with(ctx.params)?.grad);
        let copy = ctx.grad.to_vec();
        ctx.grad.copy_from_slice(&copy);
        Ok(())
    }
}

#[test]
fn round_trip_is_exact_and_matches_loss_grad() {
    let (mut a, r) = setup(small());
    let mut b = a.clone();
    let mut rec = Recorder::default();
    a.update(&r, &mut rec).unwrap();
    b.update(&r, &mut NoHook).unwrap();
    // Bit-identical parameters after the update.
    assert!(a
        .params()
        .iter()
        .zip(b.params())
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(rec.grads.len(), 2 * 256 / 64);
    assert_eq!(rec.grads[0].len(), a.layout().len());
    // loss_grad_with(current params) reproduces the gradient the hook got.
    for (g, h) in rec.grads.iter().zip(&rec.with_own_params) {
        assert!(g.iter().zip(h).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}

/// Replaces the gradient by its projection orthogonal to `dir` and keeps it.
struct Project {
    dir: Vec<f32>,
    projected: Vec<Vec<f32>>,
}

impl UpdateHook for Project {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> Result<()> {
        let k = dot(ctx.grad, &self.dir) / dot(&self.dir, &self.dir);
        for (g, d) in ctx.grad.iter_mut().zip(&self.dir) {
            *g -= (k * *d as f64) as f32;
        }
        self.projected.push(ctx.grad.to_vec());
        Ok(())
    }
}

#[test]
fn projected_gradient_drives_the_step() {
    // One epoch, one minibatch = one Adam step from a fresh state, where
    // Adam's update is Δθ_i = −lr · g_i / (|g_i| + eps) (bias corrections
    // cancel at t = 1), with g the vector the hook wrote back; and clipping
    // (max_grad_norm) off so g is used as is.
    let cfg = PpoConfig {
        n_steps: 128,
        batch_size: 128,
        n_epochs: 1,
        max_grad_norm: 0.0,
        ..PpoConfig::sb3()
    };
    let (mut ppo, r) = setup(cfg);
    let before = ppo.snapshot();
    let n = before.len();

    let dir: Vec<f32> = (0..n)
        .map(|i| if i % 3 == 0 { 1.0 } else { -0.5 })
        .collect();
    let mut hook = Project {
        dir: dir.clone(),
        projected: Vec::new(),
    };
    ppo.update(&r, &mut hook).unwrap();
    let g = &hook.projected[0];
    assert!(dot(g, &dir).abs() < 1e-3 * nsrl_agents::layout::l2(g) * nsrl_agents::layout::l2(&dir));
    let lr = 3e-4f32;
    let eps = 1e-5f32;
    for i in 0..n {
        let want = before[i] - lr * g[i] / (g[i].abs() + eps);
        assert!(
            (ppo.params()[i] - want).abs() < 1e-6,
            "param {i}: {} vs {want}",
            ppo.params()[i]
        );
    }
}

/// Zeroes the critic's part of the gradient.
struct FreezeCritic;

impl UpdateHook for FreezeCritic {
    fn on_gradient(&mut self, ctx: &mut GradContext<'_>) -> Result<()> {
        let range = ctx.layout.part_range(NetPart::Critic);
        ctx.grad[range].fill(0.0);
        Ok(())
    }
}

#[test]
fn zeroed_part_of_the_gradient_leaves_those_parameters_unchanged() {
    let (mut ppo, r) = setup(small());
    let before = ppo.snapshot();
    let stats = ppo.update(&r, &mut FreezeCritic).unwrap();
    let critic = ppo.layout().part_range(NetPart::Critic);
    let actor = ppo.layout().part_range(NetPart::Actor);
    assert_eq!(&ppo.params()[critic.clone()], &before[critic]);
    assert_ne!(&ppo.params()[actor.clone()], &before[actor]);
    assert!(stats.policy_change() > 1.0);
    assert!(stats
        .layer_deltas
        .iter()
        .filter(|d| d.part == NetPart::Critic)
        .all(|d| d.delta_norm == 0.0));
}

#[test]
fn loss_grad_with_uses_the_other_parameters_and_snapshot_restore_round_trips() {
    let (mut ppo, r) = setup(small());
    let mb = r.minibatch(&(0..64).collect::<Vec<_>>());
    let old = ppo.snapshot();
    let g_old = ppo.loss_grad(&mb).unwrap();
    ppo.update(&r, &mut NoHook).unwrap();
    let g_new = ppo.loss_grad(&mb).unwrap();
    let g_k = ppo.loss_grad_with(&old, &mb).unwrap();
    assert_eq!(g_k, g_old);
    assert_ne!(g_new.grad, g_old.grad);
    let new = ppo.snapshot();
    ppo.restore(&old).unwrap();
    assert_eq!(ppo.params(), old.as_slice());
    ppo.restore(&new).unwrap();
    assert!(ppo.restore(&new[1..]).is_err());
}

#[test]
fn gradient_matches_finite_differences() {
    // Central differences in f64 arithmetic are not available through the
    // f32 network, so use a step of 1e-2 on parameters of a small net and a
    // tolerance of 2 % of the largest gradient entry checked.
    let cfg = PpoConfig {
        n_steps: 64,
        batch_size: 64,
        ent_coef: 0.01,
        net: nsrl_agents::policy::NetConfig {
            hidden_sizes: vec![8],
            ..Default::default()
        },
        ..PpoConfig::sb3()
    };
    let (ppo, r) = setup(cfg);
    let mb = r.minibatch(&(0..64).collect::<Vec<_>>());
    let theta = ppo.snapshot();
    let g = ppo.loss_grad_with(&theta, &mb).unwrap().grad;
    let scale = g.iter().fold(0f32, |m, x| m.max(x.abs()));
    let h = 1e-2f32;
    for i in (0..theta.len()).step_by(7) {
        let mut p = theta.clone();
        p[i] += h;
        let up = ppo.loss_grad_with(&p, &mb).unwrap().loss;
        p[i] -= 2.0 * h;
        let down = ppo.loss_grad_with(&p, &mb).unwrap().loss;
        let fd = ((up - down) / (2.0 * h as f64)) as f32;
        assert!(
            (fd - g[i]).abs() < 0.02 * scale,
            "param {i}: fd {fd} vs autodiff {}",
            g[i]
        );
    }
}

#[test]
fn reinit_draws_a_fresh_network_deterministically() {
    let (mut a, r) = setup(small());
    let init = a.snapshot();
    a.update(&r, &mut NoHook).unwrap();
    let mut b = a.clone();
    a.reinit();
    b.reinit();
    assert_eq!(a.params(), b.params()); // same seed, same restart count
    assert_ne!(a.params(), init.as_slice()); // a new draw, not the first init
                                             // Fresh Adam: the first step after a restart moves each parameter by
                                             // about lr (Adam's first step is lr · g / (|g| + eps)).
    let before = a.snapshot();
    let mb = r.minibatch(&(0..64).collect::<Vec<_>>());
    let mut g = a.loss_grad(&mb).unwrap().grad;
    a.apply_gradient(&mut g, 1e-3).unwrap();
    let moved = a
        .params()
        .iter()
        .zip(&before)
        .map(|(x, y)| (x - y).abs())
        .fold(0f32, f32::max);
    assert!((moved - 1e-3).abs() < 1e-4, "largest step {moved}");
}

#[test]
fn checkpoint_round_trip_continues_bit_for_bit() {
    // Learner A collects, updates, is saved; B is loaded from the file and
    // given an env replayed to the same state. Their next rollouts (actions,
    // values, recorded episode states) and updates must be identical.
    nsrl_agents::single_threaded();
    let cfg = PpoConfig {
        n_envs: 2,
        n_steps: 300,
        ..small()
    };
    let mk = || SyncVectorEnv::make("cartpole", 2, 9).unwrap();
    let mut env_a = mk();
    let (o, a_s) = (
        env_a.single_observation_space().clone(),
        env_a.single_action_space().clone(),
    );
    let mut a = Ppo::new(cfg, &o, &a_s, 9).unwrap();
    a.set_record_states(true);
    let r1 = a.collect(&mut env_a).unwrap();
    a.update(&r1, &mut NoHook).unwrap();
    let path = std::env::temp_dir().join(format!("nsrl-ck-{}.safetensors", std::process::id()));
    let extra = serde_json::json!({"note": "hi"});
    a.save(&path, &extra, &[("t".into(), vec![2], vec![1.5, -2.0])])
        .unwrap();
    let (mut b, extra_b, tensors) = Ppo::load(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    assert_eq!(extra_b, extra);
    assert_eq!(tensors, vec![("t".to_string(), vec![2], vec![1.5, -2.0])]);
    let mut env_b = mk();
    env_b.reset(Some(b.env_seed())).unwrap();
    let kind = b.net().action_kind().clone();
    for step in r1.actions.chunks(2) {
        let acts: Vec<_> = step.chunks(1).map(|x| kind.to_env_action(x)).collect();
        env_b.step(&acts).unwrap();
    }
    let ra = a.collect(&mut env_a).unwrap();
    let rb = b.collect(&mut env_b).unwrap();
    assert_eq!(ra, rb);
    assert!(ra.episodes.iter().any(|e| !e.states.is_empty()));
    let sa = a.update(&ra, &mut NoHook).unwrap();
    let sb = b.update(&rb, &mut NoHook).unwrap();
    assert_eq!(sa, sb);
    assert_eq!(a.params(), b.params());
}
