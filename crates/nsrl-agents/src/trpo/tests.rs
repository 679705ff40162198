//! Unit tests of TRPO's pieces: conjugate gradient against a direct solve,
//! the analytic Fisher-vector product against an explicit Fisher built from
//! candle's Jacobian and against finite differences of the KL, the
//! surrogate's gradient against candle's autodiff, the config, and
//! determinism.

// Index loops read as the matrix algebra they check.
#![allow(clippy::needless_range_loop)]

use candle_core::Tensor;
use nsrl_envs::{Space, SyncVectorEnv, VectorEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::natural::PolicyBatch;
use super::*;
use crate::hook::NoHook;
use crate::policy::{ActionKind, EncoderKind, NetConfig};
use crate::rollout::Minibatch;

/// Solves `A x = b` by Gaussian elimination with partial pivoting (f64).
fn direct_solve(a: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut m: Vec<Vec<f64>> = a
        .iter()
        .zip(b)
        .map(|(r, &bi)| {
            let mut r = r.clone();
            r.push(bi);
            r
        })
        .collect();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
            .unwrap();
        m.swap(c, p);
        for r in c + 1..n {
            let f = m[r][c] / m[c][c];
            for k in c..=n {
                m[r][k] -= f * m[c][k];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| m[r][k] * x[k]).sum();
        x[r] = (m[r][n] - s) / m[r][r];
    }
    x
}

fn matvec(a: &[Vec<f64>], v: &[f32]) -> Vec<f32> {
    a.iter()
        .map(|r| r.iter().zip(v).map(|(&x, &y)| x * y as f64).sum::<f64>() as f32)
        .collect()
}

#[test]
fn cg_solves_a_hand_checkable_spd_system() {
    // A = [[4,1,0],[1,3,1],[0,1,2]], b = [1,2,3]: det(A) = 18 and, by
    // Cramer's rule, x = (1/9)·[2, 1, 13] (check: 4·2/9 + 1/9 = 1,
    // 2/9 + 3/9 + 13/9 = 2, 1/9 + 26/9 = 3).
    let a = vec![
        vec![4.0, 1.0, 0.0],
        vec![1.0, 3.0, 1.0],
        vec![0.0, 1.0, 2.0],
    ];
    let b = [1.0f32, 2.0, 3.0];
    let hand = [2.0 / 9.0, 1.0 / 9.0, 13.0 / 9.0];
    let direct = direct_solve(&a, &[1.0, 2.0, 3.0]);
    for (d, h) in direct.iter().zip(hand) {
        assert!((d - h).abs() < 1e-12);
    }
    // From sb3-contrib's kind of start (small noise): exact in n = 3 steps
    // up to f32 rounding; the 4th iteration stops on the residual.
    let x0 = vec![1e-4, -2e-4, 5e-5];
    let s = conjugate_gradient(|v| Ok(matvec(&a, v)), &b, x0.clone(), 15, 1e-10).unwrap();
    for (x, d) in s.x.iter().zip(&direct) {
        assert!((*x as f64 - d).abs() < 1e-5, "{:?} vs {direct:?}", s.x);
    }
    assert!(s.iterations <= 4, "{} iterations", s.iterations);
    // One iteration is one steepest-descent step from x0: x0 + α r with
    // α = rᵀr / rᵀAr (the first CG step, by definition).
    let one = conjugate_gradient(|v| Ok(matvec(&a, v)), &b, x0.clone(), 1, 1e-10).unwrap();
    let ax0 = matvec(&a, &x0);
    let r: Vec<f32> = b.iter().zip(&ax0).map(|(b, a)| b - a).collect();
    let ar = matvec(&a, &r);
    let alpha = crate::layout::dot(&r, &r) / crate::layout::dot(&r, &ar);
    for i in 0..3 {
        let want = x0[i] as f64 + alpha * r[i] as f64;
        assert!((one.x[i] as f64 - want).abs() < 1e-6);
    }
    assert_eq!(one.iterations, 1);
    // A start that already solves the system returns at once.
    let exact: Vec<f32> = direct.iter().map(|&x| x as f32).collect();
    let z = conjugate_gradient(|v| Ok(matvec(&a, v)), &b, exact.clone(), 15, 1e-10).unwrap();
    assert_eq!((z.iterations, z.x), (0, exact));
}

#[test]
fn cg_matches_a_direct_solve_on_a_random_spd_system() {
    // A = MᵀM + 0.1 I (n = 12), as a damped Fisher matrix is.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 12;
    let m: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let a: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    (0..n).map(|k| m[k][i] * m[k][j]).sum::<f64>() + if i == j { 0.1 } else { 0.0 }
                })
                .collect()
        })
        .collect();
    let b: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let bd: Vec<f64> = b.iter().map(|&x| x as f64).collect();
    let direct = direct_solve(&a, &bd);
    let s = conjugate_gradient(|v| Ok(matvec(&a, v)), &b, vec![0.0; n], 200, 1e-14).unwrap();
    let scale = direct.iter().fold(0f64, |m, x| m.max(x.abs()));
    for (x, d) in s.x.iter().zip(&direct) {
        assert!((*x as f64 - d).abs() < 1e-3 * scale, "{x} vs {d}");
    }
}

/// A network, its parameters, a batch and the image shape (if any).
type Tiny = (
    ActorCritic,
    Vec<f32>,
    Minibatch,
    Option<(usize, usize, usize)>,
);

/// A tiny network (obs 2, or an 8×8×1 image through the thesis's conv
/// encoder with 4 features; one hidden layer of 3) with parameters moved
/// away from the initialisation, and a batch of 5 states on it.
fn tiny(act: Space, image: bool) -> Tiny {
    let cfg = NetConfig {
        hidden_sizes: vec![3],
        encoder: if image {
            EncoderKind::Thesis
        } else {
            EncoderKind::None
        },
        encoder_features: 4,
        ..NetConfig::default()
    };
    let obs_space = if image {
        Space::box_uniform(0.0, 1.0, vec![8, 8, 1])
    } else {
        Space::box_uniform(-1.0, 1.0, vec![2])
    };
    let net = ActorCritic::new(&cfg, &obs_space, &act).unwrap();
    let hwc = super::natural::image_shape(&net, &obs_space);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut theta = net.init_params(&mut rng);
    for e in &net.layout().entries {
        if !e.name.starts_with("encoder.") {
            for x in e.slice_mut(&mut theta) {
                *x += rng.random_range(-0.8..0.8);
            }
        }
    }
    let b = 5;
    let od = net.obs_dim();
    let obs: Vec<f32> = (0..od * b).map(|_| rng.random_range(-1.5..1.5)).collect();
    let mut actions = Vec::new();
    for _ in 0..b {
        match net.action_kind() {
            ActionKind::Categorical { n, .. } => actions.push(rng.random_range(0..*n) as f32),
            ActionKind::Gaussian { dim, .. } => {
                actions.extend((0..*dim).map(|_| rng.random_range(-1.0f32..1.0)))
            }
        }
    }
    let mut mb = Minibatch {
        indices: (0..b).collect(),
        obs,
        actions,
        old_log_probs: vec![0.0; b],
        old_values: vec![0.0; b],
        advantages: (0..b).map(|_| rng.random_range(-1.0..1.0)).collect(),
        returns: (0..b).map(|_| rng.random_range(-1.0..1.0)).collect(),
    };
    // Stored log-probabilities slightly off the current ones (ratios ≠ 1).
    let pb = PolicyBatch::new(&net, &mb, true, hwc);
    let lp = pb.log_probs(&pb.dists(&theta).unwrap());
    mb.old_log_probs = lp.iter().map(|&l| l as f32 + 0.1).collect();
    (net, theta, mb, hwc)
}

/// `F v = (1/B) Σ J_iᵀ M_i J_i v` (+ 2 v on `log σ`) with `J` from
/// candle's autodiff (one backward pass per output) and `M_i` written out
/// (categorical `diag(p) − p pᵀ`, Gaussian `diag(1/σ²)`), in f64.
fn fisher_by_jacobian(net: &ActorCritic, theta: &[f32], mb: &Minibatch, v: &[f32]) -> Vec<f32> {
    let na = net.layout().part_range(crate::layout::NetPart::Actor).end;
    let b = mb.len();
    let k = net.action_kind().output_dim();
    let vars = net.vars(theta).unwrap();
    let obs = net.obs_tensor(&mb.obs, b).unwrap();
    let out = net.actor_forward(&vars, &obs).unwrap();
    let outv = out.to_vec2::<f32>().unwrap();
    let mut fv = vec![0f64; na];
    for i in 0..b {
        let jac: Vec<Vec<f64>> = (0..k)
            .map(|j| {
                let z: Tensor = out.get(i).unwrap().get(j).unwrap();
                let g = net.flat_grad(&vars, &z.backward().unwrap()).unwrap();
                g[..na].iter().map(|&x| x as f64).collect()
            })
            .collect();
        let m: Vec<Vec<f64>> = match net.action_kind() {
            ActionKind::Categorical { .. } => {
                let row = &outv[i];
                let mx = row.iter().fold(f32::MIN, |a, &x| a.max(x)) as f64;
                let e: Vec<f64> = row.iter().map(|&z| (z as f64 - mx).exp()).collect();
                let s: f64 = e.iter().sum();
                let p: Vec<f64> = e.iter().map(|x| x / s).collect();
                (0..k)
                    .map(|a| {
                        (0..k)
                            .map(|c| if a == c { p[a] } else { 0.0 } - p[a] * p[c])
                            .collect()
                    })
                    .collect()
            }
            ActionKind::Gaussian { .. } => {
                let ls = net.layout().get("actor.log_std").unwrap().slice(theta);
                (0..k)
                    .map(|a| {
                        (0..k)
                            .map(|c| {
                                if a == c {
                                    (-2.0 * ls[a] as f64).exp()
                                } else {
                                    0.0
                                }
                            })
                            .collect()
                    })
                    .collect()
            }
        };
        let jv: Vec<f64> = jac
            .iter()
            .map(|r| r.iter().zip(v).map(|(&x, &y)| x * y as f64).sum())
            .collect();
        for a in 0..k {
            let mjv: f64 = (0..k).map(|c| m[a][c] * jv[c]).sum();
            for p in 0..na {
                fv[p] += jac[a][p] * mjv / b as f64;
            }
        }
    }
    if let Some(e) = net.layout().get("actor.log_std") {
        for j in e.offset..e.offset + e.len {
            fv[j] += 2.0 * v[j] as f64;
        }
    }
    fv.iter().map(|&x| x as f32).collect()
}

#[test]
fn fisher_vector_product_matches_the_jacobian_fisher_and_kl_curvature() {
    for (act, image) in [
        (Space::discrete(3), false),
        (Space::box_uniform(-1.0, 1.0, vec![2]), false),
        (Space::discrete(3), true),
        (Space::box_uniform(-1.0, 1.0, vec![2]), true),
    ] {
        let (net, theta, mb, hwc) = tiny(act, image);
        let pb = PolicyBatch::new(&net, &mb, true, hwc);
        let old = pb.dists(&theta).unwrap();
        let na = pb.n_actor;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..3 {
            let v: Vec<f32> = (0..na).map(|_| rng.random_range(-1.0..1.0)).collect();
            let fv = pb.fisher_vector(&theta, &old, &v).unwrap();
            let want = fisher_by_jacobian(&net, &theta, &mb, &v);
            let scale = want.iter().fold(0f32, |m, x| m.max(x.abs()));
            for (a, b) in fv.iter().zip(&want) {
                assert!(
                    (a - b).abs() < 1e-5 * scale.max(1.0),
                    "image {image}: {a} vs {b}"
                );
            }
            // vᵀFv is the KL's curvature along v: KL(θ + εv) ≈ ε²/2 · vᵀFv
            // (KL and its gradient vanish at θ_old); third-order error O(ε).
            let vfv = crate::layout::dot(&v, &fv);
            let eps = if image { 1e-3f32 } else { 1e-2 };
            let mut th = theta.clone();
            for i in 0..na {
                th[i] += eps * v[i];
            }
            let kl = pb.kl(&pb.dists(&th).unwrap(), &old);
            let fd = 2.0 * kl / (eps as f64 * eps as f64);
            assert!(
                (fd - vfv).abs() < 3e-2 * vfv,
                "image {image}: {fd} vs {vfv}"
            );
        }
    }
}

#[test]
fn surrogate_gradient_matches_candles_autodiff() {
    for (act, image) in [
        (Space::discrete(3), false),
        (Space::box_uniform(-1.0, 1.0, vec![2]), false),
        (Space::discrete(3), true),
    ] {
        let (net, theta, mb, hwc) = tiny(act, image);
        let pb = PolicyBatch::new(&net, &mb, true, hwc);
        let d = pb.dists(&theta).unwrap();
        let lp = pb.log_probs(&d);
        let g = pb.surrogate_loss_grad(&theta, &d, &lp).unwrap();
        let b = mb.len();
        let vars = net.vars(&theta).unwrap();
        let obs = net.obs_tensor(&mb.obs, b).unwrap();
        let acts = net.actions_tensor(&mb.actions, b).unwrap();
        let ev = net.evaluate(&vars, &obs, &acts).unwrap();
        let adv = Tensor::from_vec(pb.adv.clone(), b, net.device()).unwrap();
        let old = Tensor::from_slice(&mb.old_log_probs, b, net.device()).unwrap();
        let ratio = (&ev.log_prob - &old).unwrap().exp().unwrap();
        let loss = (ratio * adv).unwrap().mean_all().unwrap().neg().unwrap();
        let want = net.flat_grad(&vars, &loss.backward().unwrap()).unwrap();
        let scale = want.iter().fold(0f32, |m, x| m.max(x.abs()));
        for (i, (a, w)) in g.iter().zip(&want).enumerate() {
            assert!(
                (a - w).abs() < 1e-5 * scale.max(1.0),
                "entry {i}: {a} vs {w}"
            );
        }
        // The critic's entries are not the policy loss's.
        let c = net.layout().part_range(crate::layout::NetPart::Critic);
        assert!(g[c].iter().all(|&x| x == 0.0));
    }
}

#[test]
fn config_defaults_are_sb3_contribs_and_checks_name_the_field() {
    let c = TrpoConfig::default();
    assert_eq!(
        (
            c.n_steps,
            c.batch_size,
            c.cg_max_steps,
            c.line_search_max_iter,
            c.n_critic_updates
        ),
        (2048, 128, 15, 10, 10)
    );
    assert_eq!(
        (
            c.learning_rate,
            c.cg_damping,
            c.line_search_shrinking_factor,
            c.target_kl
        ),
        (1e-3, 0.1, 0.8, 0.01)
    );
    let t: TrpoConfig = toml::from_str("n_steps = 512\ncg_damping = 0.001").unwrap();
    assert_eq!((t.n_steps, t.cg_damping, t.batch_size), (512, 0.001, 128));
    assert!(toml::from_str::<TrpoConfig>("clip_range = 0.2").is_err());
    let bad = TrpoConfig {
        line_search_shrinking_factor: 1.0,
        ..TrpoConfig::sb3()
    };
    let e = bad.check().unwrap_err().to_string();
    assert!(
        e.contains("trpo.line_search_shrinking_factor") && e.contains("(0, 1)"),
        "{e}"
    );
}

fn small() -> TrpoConfig {
    TrpoConfig {
        n_steps: 64,
        batch_size: 32,
        n_critic_updates: 2,
        ..TrpoConfig::sb3()
    }
}

fn train(
    cfg: TrpoConfig,
    seed: u64,
    updates: usize,
    via_trait: bool,
) -> (Vec<f32>, Vec<PolicyStep>) {
    crate::single_threaded();
    let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, seed).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut t = Trpo::new(cfg, &o, &a, seed).unwrap();
    let mut steps = Vec::new();
    for _ in 0..updates {
        if via_trait {
            let l: &mut dyn Learner = &mut t;
            let r = l.collect(&mut envs).unwrap();
            l.update(&r, &mut NoHook).unwrap();
        } else {
            let r = t.collect(&mut envs).unwrap();
            t.update(&r, &mut NoHook).unwrap();
        }
        steps.push(t.last_policy_step().unwrap().clone());
    }
    (t.params().to_vec(), steps)
}

#[test]
fn same_seed_same_bits_and_the_trait_path_agrees() {
    let (a, sa) = train(small(), 3, 3, false);
    let (b, sb) = train(small(), 3, 3, true);
    assert_eq!(a, b);
    assert_eq!(sa, sb);
    let (c, _) = train(small(), 4, 3, false);
    assert_ne!(a, c);
    // The update moved the policy and kept the step inside the region.
    assert!(sa
        .iter()
        .all(|s| !s.accepted || (s.kl < 0.01 && s.kl > 0.0)));
    assert!(sa.iter().any(|s| s.accepted));
}

/// Records the gradient it is shown and optionally negates it.
struct Spy {
    seen: Vec<Vec<f32>>,
    negate: bool,
}

impl crate::hook::UpdateHook for Spy {
    fn on_gradient(&mut self, ctx: &mut crate::hook::GradContext<'_>) -> crate::Result<()> {
        assert_eq!((ctx.epoch, ctx.index), (0, 0));
        self.seen.push(ctx.grad.to_vec());
        // The hook's loss is the one whose gradient it was shown.
        let lg = ctx.loss.loss_and_grad(ctx.params, ctx.minibatch)?;
        assert_eq!(lg.grad.as_slice(), &*ctx.grad);
        if self.negate {
            ctx.grad.iter_mut().for_each(|g| *g = -*g);
        }
        Ok(())
    }
}

/// Adds the policy loss `−mean(Â · r)` once more, built by candle from
/// the loss context (so the gradient the hook then sees is doubled).
struct Doubler;

impl crate::hook::UpdateHook for Doubler {
    fn adds_loss(&self) -> bool {
        true
    }

    fn extra_loss(&mut self, ctx: &crate::hook::LossContext<'_>) -> crate::Result<Option<Tensor>> {
        let mb = ctx.minibatch;
        let b = mb.len();
        let acts = ctx.net.actions_tensor(&mb.actions, b)?;
        let ev = ctx.net.evaluate(ctx.vars, ctx.obs, &acts)?;
        let adv = super::natural::normalised(&mb.advantages, true);
        let adv = Tensor::from_vec(adv, b, ctx.net.device())?;
        let old = Tensor::from_slice(&mb.old_log_probs, b, ctx.net.device())?;
        let ratio = (&ev.log_prob - &old)?.exp()?;
        Ok(Some((ratio * adv)?.mean_all()?.neg()?))
    }

    fn on_gradient(&mut self, ctx: &mut crate::hook::GradContext<'_>) -> crate::Result<()> {
        let plain = ctx.loss.loss_and_grad(ctx.params, ctx.minibatch)?.grad;
        let scale = plain.iter().fold(0f32, |m, x| m.max(x.abs()));
        for (g, p) in ctx.grad.iter().zip(&plain) {
            assert!((g - 2.0 * p).abs() < 1e-5 * scale, "{g} vs 2 x {p}");
        }
        Ok(())
    }
}

#[test]
fn the_hook_sees_the_policy_gradient_and_its_rewrite_is_used() {
    crate::single_threaded();
    let cfg = small();
    let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, 9).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut t = Trpo::new(cfg, &o, &a, 9).unwrap();
    let r = t.collect(&mut envs).unwrap();
    let start = t.params().to_vec();
    let mut spy = Spy {
        seen: Vec::new(),
        negate: false,
    };
    t.update(&r, &mut spy).unwrap();
    let step = t.last_policy_step().unwrap().clone();
    assert_eq!(spy.seen.len(), 1, "once per update");
    let na = step.search_direction.len();
    assert_eq!(&spy.seen[0][..na], step.gradient.as_slice());
    assert!(
        spy.seen[0][na..].iter().all(|&g| g == 0.0),
        "critic entries 0"
    );
    assert!(step.accepted && step.surrogate_after > step.surrogate_before);

    // The negated gradient points downhill on the surrogate: no trial
    // improves it, so the line search rejects every one and the policy
    // stays where it was.
    t.restore(&start).unwrap();
    let mut neg = Spy {
        seen: Vec::new(),
        negate: true,
    };
    t.update(&r, &mut neg).unwrap();
    let s = t.last_policy_step().unwrap();
    assert!(!s.accepted, "{s:?}");
    assert_eq!(s.line_search_steps, 10);
    assert_eq!(&t.params()[..na], &start[..na]);

    // An extra loss term is differentiated with the policy loss.
    t.restore(&start).unwrap();
    t.update(&r, &mut Doubler).unwrap();
}

#[test]
fn a_gaussian_policy_takes_trust_region_steps_on_pendulum() {
    crate::single_threaded();
    let cfg = TrpoConfig {
        n_steps: 256,
        batch_size: 64,
        n_critic_updates: 2,
        ..TrpoConfig::sb3()
    };
    let mut envs = SyncVectorEnv::make("pendulum", cfg.n_envs, 2).unwrap();
    let (o, a) = (
        envs.single_observation_space().clone(),
        envs.single_action_space().clone(),
    );
    let mut t = Trpo::new(cfg, &o, &a, 2).unwrap();
    let ls = t.layout().get("actor.log_std").unwrap().clone();
    let mut accepted = 0;
    for _ in 0..4 {
        let r = t.collect(&mut envs).unwrap();
        let stats = t.update(&r, &mut NoHook).unwrap();
        let s = t.last_policy_step().unwrap();
        assert!(stats.value_loss.is_finite() && s.shs > 0.0, "{s:?}");
        if s.accepted {
            accepted += 1;
            assert!(s.kl > 0.0 && s.kl < 0.01 && s.surrogate_after > s.surrogate_before);
        }
    }
    assert!(accepted >= 2, "{accepted} of 4 steps accepted");
    // log σ is a policy parameter the step moves.
    assert!(ls.slice(t.params()).iter().any(|&x| x != 0.0));
}
