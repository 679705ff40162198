//! nsrl's TRPO update against sb3-contrib's, step for step (issue 12: TRPO
//! as Chapter 4's baseline).
//!
//! `scripts/gen_trpo_reference.py --updates 5 --cg-damping 0.001` ran
//! sb3-contrib 2.9's TRPO on CartPole-v1 (seed 0, 1 env, n_steps 128,
//! critic minibatch 32, damping 1e-3 as rl-baselines3-zoo's CartPole
//! config, the rest its defaults: 15 CG steps, δ = 0.01, line search
//! 0.8 × 10, 10 critic epochs, 64-64 tanh MlpPolicy) for five rollouts and
//! recorded the fifth update: its parameters before and after, the rollout
//! with its advantages and returns, the permutations
//! it drew (policy batch, then one per critic epoch), conjugate gradient's
//! right-hand side, random start and result, `sᵀ(F + λI)s`, the step size
//! and the number of line-search trials (`tests/data/trpo/trpo_update.json`,
//! float32 vectors as base64). That update's line search backtracked
//! three times (accepted at the fourth trial; the first update of a run always
//! takes the full step, so a later one is recorded). Here nsrl's learner
//! starts from SB3's parameters and replays the same rollout with the same
//! draws ([`Trpo::update_replay`]).

mod reference;

use nsrl_agents::layout::NetPart;
use nsrl_agents::learner::{Learner, OptimizerState};
use nsrl_agents::rollout::Rollout;
use nsrl_agents::trpo::{Trpo, TrpoConfig, TrpoReplay};
use nsrl_agents::NoHook;
use nsrl_envs::Space;
use reference::max_abs_diff;
use serde_json::Value;

/// Decodes standard base64 (with `=` padding).
fn b64(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a' + 26) as u32,
            b'0'..=b'9' => (c - b'0' + 52) as u32,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("not base64: {c}"),
        }
    };
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c) << (18 - 6 * i);
        }
        let n = chunk.len() * 6 / 8;
        for i in 0..n {
            out.push((acc >> (16 - 8 * i)) as u8);
        }
    }
    out
}

/// A base64 string of little-endian f32.
fn floats(v: &Value) -> Vec<f32> {
    b64(v.as_str().expect("a base64 string"))
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// The flat vector of `learner`'s layout (the entries of `part`, or all
/// when `None`) from the JSON's named tensors.
fn flat(learner: &Trpo, named: &Value, part: Option<NetPart>) -> Vec<f32> {
    let mut out = Vec::new();
    for e in &learner.layout().entries {
        if part.is_some_and(|p| p != e.part) {
            continue;
        }
        let v = floats(&named[&e.name]);
        assert_eq!(v.len(), e.len, "{}", e.name);
        out.extend(v);
    }
    out
}

fn reference() -> Value {
    reference::load("trpo/trpo_update.json")
}

/// SB3's rollout as nsrl's.
fn rollout(r: &Value) -> Rollout {
    reference::sb3_rollout(r, floats)
}

fn max_abs(a: &[f32]) -> f32 {
    a.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn orders(d: &Value) -> Vec<Vec<usize>> {
    d["orders"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            o.as_array()
                .unwrap()
                .iter()
                .map(|i| i.as_u64().unwrap() as usize)
                .collect()
        })
        .collect()
}

/// nsrl's learner with the reference's config (its damping times
/// `damping_factor`), at SB3's parameters before the update, and the
/// replay of SB3's draws.
fn setup(d: &Value, damping_factor: f64) -> (Trpo, Rollout, TrpoReplay) {
    let c = &d["config"];
    let damping = c["cg_damping"].as_f64().unwrap() * damping_factor;
    let cfg = TrpoConfig {
        n_steps: 128,
        batch_size: 32,
        cg_damping: damping,
        ..TrpoConfig::sb3()
    };
    assert_eq!(cfg.cg_max_steps as u64, c["cg_max_steps"].as_u64().unwrap());
    assert_eq!(
        cfg.n_critic_updates as u64,
        c["n_critic_updates"].as_u64().unwrap()
    );
    assert_eq!(cfg.target_kl, c["target_kl"].as_f64().unwrap());
    let (obs, act) = (Space::box_uniform(-1.0, 1.0, vec![4]), Space::discrete(2));
    let mut learner = Trpo::new(cfg, &obs, &act, 0).unwrap();
    let before = flat(&learner, &d["before"], None);
    learner.restore(&before).unwrap();
    // The critic's Adam state after SB3's first four updates.
    let adam = &d["critic_adam_before"];
    let mut moments = flat(&learner, &adam["m"], Some(NetPart::Critic));
    moments.extend(flat(&learner, &adam["v"], Some(NetPart::Critic)));
    let state = OptimizerState {
        step: adam["step"].as_u64().unwrap(),
        moments,
    };
    learner.set_optimizer_state(&state).unwrap();
    let mut r = rollout(&d["rollout"]);
    r.advantages = floats(&d["rollout"]["advantages"]);
    r.returns = floats(&d["rollout"]["returns"]);
    let o = orders(d);
    assert_eq!(
        o.len(),
        11,
        "the policy batch's order and one per critic epoch"
    );
    let replay = TrpoReplay {
        policy_order: o[0].clone(),
        cg_init: flat(&learner, &d["cg"]["x0"], Some(NetPart::Actor)),
        critic_orders: o[1..].to_vec(),
    };
    (learner, r, replay)
}

#[test]
fn gae_gives_sb3s_advantages_and_returns() {
    let d = reference();
    let mut r = rollout(&d["rollout"]);
    r.compute_advantages(0.99, 0.95);
    let (adv, ret) = (
        floats(&d["rollout"]["advantages"]),
        floats(&d["rollout"]["returns"]),
    );
    assert!(max_abs_diff(&r.advantages, &adv) < 1e-4);
    assert!(max_abs_diff(&r.returns, &ret) < 1e-4);
}

/// How far nsrl's update (with the reference's damping times
/// `damping_factor`) lands from SB3's.
#[derive(Debug)]
struct Offsets {
    /// `max |Δ|` of the policy gradient, relative to `max |g|`.
    grad: f32,
    /// The same for `(F + λI) x0`, CG's first product.
    fvp: f32,
    /// The same for the search direction.
    direction: f32,
    /// `|sHs / sHs_sb3 − 1|`.
    shs: f64,
    /// `|β / β_sb3 − 1|`, β the full step's length.
    max_step: f64,
    /// Line-search trials, nsrl's and SB3's.
    trials: (usize, usize),
    /// `|KL / KL_sb3 − 1|` of the accepted step.
    kl: f64,
    /// `|L / L_sb3 − 1|` of the accepted surrogate.
    surrogate: f64,
    /// `max |θ − θ_sb3|` over the actor's and the critic's entries after
    /// the update, and how far SB3's update moved each.
    actor: f32,
    critic: f32,
    moved: (f32, f32),
    /// `|value loss / SB3's − 1|`.
    value_loss: f64,
    minibatch_steps: usize,
}

fn offsets(d: &Value, damping_factor: f64) -> Offsets {
    let (mut learner, r, replay) = setup(d, damping_factor);
    let before = learner.params().to_vec();
    // CG's first product, at the parameters before the update on the
    // policy batch (SB3's order; the product does not depend on it beyond
    // rounding).
    let mb = r.minibatch(&replay.policy_order);
    let fvp = learner.fisher_vector_product(&mb, &replay.cg_init).unwrap();
    let fvp_sb3 = flat(&learner, &d["cg"]["hvp_x0"], Some(NetPart::Actor));
    let stats = learner.update_replay(&r, &mut NoHook, &replay).unwrap();
    let step = learner.last_policy_step().unwrap().clone();
    // SB3's right-hand side is the surrogate's gradient; nsrl's hook sees
    // the policy loss's (its negative).
    let rhs = flat(&learner, &d["cg"]["rhs"], Some(NetPart::Actor));
    let neg: Vec<f32> = step.gradient.iter().map(|x| -x).collect();
    let dir = flat(&learner, &d["cg"]["direction"], Some(NetPart::Actor));
    let logged = &d["logged"];
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let na = step.search_direction.len();
    let after = flat(&learner, &d["after"], None);
    let p = learner.params();
    Offsets {
        grad: max_abs_diff(&neg, &rhs) / max_abs(&rhs),
        fvp: max_abs_diff(&fvp, &fvp_sb3) / max_abs(&fvp_sb3),
        direction: max_abs_diff(&step.search_direction, &dir) / max_abs(&dir),
        shs: rel(step.shs, d["shs"].as_f64().unwrap()),
        max_step: rel(step.max_step, d["max_step"].as_f64().unwrap()),
        trials: (
            step.line_search_steps,
            d["line_search_steps"].as_u64().unwrap() as usize,
        ),
        kl: rel(
            step.kl,
            logged["train/kl_divergence_loss"].as_f64().unwrap(),
        ),
        surrogate: rel(
            step.surrogate_after,
            logged["train/policy_objective"].as_f64().unwrap(),
        ),
        actor: max_abs_diff(&p[..na], &after[..na]),
        critic: max_abs_diff(&p[na..], &after[na..]),
        moved: (
            max_abs_diff(&before[..na], &after[..na]),
            max_abs_diff(&before[na..], &after[na..]),
        ),
        value_loss: rel(
            stats.value_loss,
            logged["train/value_loss"].as_f64().unwrap(),
        ),
        minibatch_steps: stats.minibatch_steps,
    }
}

// Tolerances (all measured offsets are in the report, and printed):
// both sides compute in float32 with different summation orders (torch's
// reductions and double backward vs nsrl's fused forward/backward and the
// analytic Fisher; nsrl's rational tanh, |error| < 5e-7, vs libm's).
// * The gradient and the Fisher-vector product are means of 128 terms of
//   size ~1: float32 rounding leaves relative differences of ~1e-6
//   (measured 2.5e-7 and 4e-7); 1e-5 allows 10×.
// * Conjugate gradient amplifies rounding: its 15 iterates on F + λI with
//   λ = 1e-3 (condition number up to ~1e3–1e4) drift apart as orthogonality
//   is lost (measured 4.3e-5 on the direction, 2e-4 on sᵀFs, 1.1e-4 on the
//   step length; with λ = 0.1 the same comparison gave 7e-6 / 1.6e-5).
//   The bounds below allow ~3–5× that and sit well below what a 10 %
//   change of the damping does (`a_wrong_damping_is_caught`).
// * Parameters: the step moves the actor by 0.2 at most, so a 1e-4
//   relative error in the step is 2e-5 absolute (measured 2.2e-5; bound
//   1e-4). The critic's 40 Adam steps are exact up to rounding, as PPO's
//   (`sb3_update.rs`, 1e-5; measured 1.3e-7).
fn within_tolerance(o: &Offsets) -> bool {
    o.grad < 1e-5
        && o.fvp < 1e-5
        && o.direction < 2e-4
        && o.shs < 1e-3
        && o.max_step < 5e-4
        && o.trials.0 == o.trials.1
        && o.kl < 2e-3
        && o.surrogate < 1e-3
        && o.actor < 1e-4
        && o.critic < 1e-5
        && o.value_loss < 1e-5
}

#[test]
fn one_update_from_sb3s_parameters_lands_on_sb3s_parameters() {
    let d = reference();
    let o = offsets(&d, 1.0);
    eprintln!("{o:#?}");
    // The recorded update is not trivial: the line search backtracked and
    // both networks moved.
    assert_eq!(o.trials, (4, 4), "SB3 accepted the fourth trial");
    assert!(o.moved.0 > 1e-2 && o.moved.1 > 1e-2, "{:?}", o.moved);
    assert_eq!(o.minibatch_steps, 40);
    assert!(within_tolerance(&o), "{o:#?}");
}

#[test]
fn a_wrong_damping_is_caught() {
    // The same replay with the damping 10 % off: the comparison above must
    // fail (it tells sb3-contrib's algorithm from a slightly different one).
    let d = reference();
    for factor in [1.1, 0.9] {
        let o = offsets(&d, factor);
        eprintln!("damping x {factor}: {o:#?}");
        assert!(!within_tolerance(&o), "damping x {factor} passed: {o:#?}");
    }
}
