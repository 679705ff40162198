//! `dynamics-residual` on the non-stationary CartPole of SPEC §1 / thesis
//! Table 3.1 (Gymnasium CartPole-v1 dynamics written out here: Euler,
//! τ 0.02, termination at 12° or 2.4 m or 500 steps; derived masses
//! recomputed at each change), driven by a noisy linear controller whose
//! exploration noise decays over the run (a stand-in for a learning policy).
//! Stages (gravity, masspole, force_mag): (9.8, 0.1, 10) → (20, 10, 10) →
//! (9.8, 0.1, 30), changes at episodes 50 and 100 of 150; a stationary
//! control keeps stage 1; a policy-change control switches the controller's
//! gains at episode 75 with the physics fixed.

use nsrl_detect::detectors::dynamics_residual::{DynamicsResidualConfig, ResidualRule, Transition};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

struct Physics {
    gravity: f64,
    masspole: f64,
    force_mag: f64,
}

/// One CartPole-v1 step (Gymnasium's Euler integrator).
fn step(p: &Physics, s: [f64; 4], action: usize) -> [f64; 4] {
    let (masscart, length, tau) = (1.0, 0.5, 0.02);
    let total_mass = p.masspole + masscart;
    let polemass_length = p.masspole * length;
    let [x, x_dot, theta, theta_dot] = s;
    let force = if action == 1 {
        p.force_mag
    } else {
        -p.force_mag
    };
    let (ct, st) = (theta.cos(), theta.sin());
    let temp = (force + polemass_length * theta_dot * theta_dot * st) / total_mass;
    let thetaacc =
        (p.gravity * st - ct * temp) / (length * (4.0 / 3.0 - p.masspole * ct * ct / total_mass));
    let xacc = temp - polemass_length * thetaacc * ct / total_mass;
    [
        x + tau * x_dot,
        x_dot + tau * xacc,
        theta + tau * theta_dot,
        theta_dot + tau * thetaacc,
    ]
}

/// Episodes of transitions; `stage(ep)` gives the physics, `gains(ep)` the
/// controller's gains on (x, ẋ, θ, θ̇).
fn run(
    stage: impl Fn(usize) -> Physics,
    gains: impl Fn(usize) -> [f64; 4],
    seed: u64,
) -> Vec<Vec<Transition>> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    (0..150)
        .map(|ep| {
            let p = stage(ep);
            let g = gains(ep);
            let noise = 1.0 * (-(ep as f64) / 40.0).exp() + 0.05;
            let mut s = [0.0; 4];
            for v in s.iter_mut() {
                *v = r.random_range(-0.05..0.05);
            }
            let mut out = Vec::new();
            for _ in 0..500 {
                let z: f64 = StandardNormal.sample(&mut r);
                let u = g[0] * s[0] + g[1] * s[1] + g[2] * s[2] + g[3] * s[3] + noise * z;
                let a = usize::from(u > 0.0);
                let s2 = step(&p, s, a);
                out.push(Transition {
                    s: s.to_vec(),
                    a: vec![if a == 1 { 1.0 } else { -1.0 }],
                    s_next: s2.to_vec(),
                });
                s = s2;
                if s[0].abs() > 2.4 || s[2].abs() > 12.0 * 2.0 * std::f64::consts::PI / 360.0 {
                    break;
                }
            }
            out
        })
        .collect()
}

fn table_3_1(ep: usize) -> Physics {
    match ep {
        0..50 => Physics {
            gravity: 9.8,
            masspole: 0.1,
            force_mag: 10.0,
        },
        50..100 => Physics {
            gravity: 20.0,
            masspole: 10.0,
            force_mag: 10.0,
        },
        _ => Physics {
            gravity: 9.8,
            masspole: 0.1,
            force_mag: 30.0,
        },
    }
}

fn stage1(_: usize) -> Physics {
    table_3_1(0)
}

fn controller(_: usize) -> [f64; 4] {
    [0.05, 0.2, 1.0, 0.5]
}

fn alarms(cfg: &DynamicsResidualConfig, eps: &[Vec<Transition>]) -> (Vec<usize>, Vec<f64>) {
    let mut d = cfg.build(0).unwrap();
    let mut al = Vec::new();
    let mut scores = Vec::new();
    for (i, e) in eps.iter().enumerate() {
        let dec = d.update(e).unwrap();
        if let Some(s) = dec.score {
            scores.push(s);
        }
        if dec.changed {
            al.push(i);
        }
    }
    (al, scores)
}

#[test]
fn cartpole_changes_are_caught_at_their_first_episode() {
    let f_test = DynamicsResidualConfig {
        state_dim: 4,
        ..Default::default()
    };
    let threshold = DynamicsResidualConfig {
        state_dim: 4,
        rule: ResidualRule::Threshold,
        ..Default::default()
    };
    // Alarm episodes of the default F-test rule after the controller's gains
    // switch at episode 75 (physics unchanged): the new policy visits states
    // where the linear model's misfit is larger (q > 10), a false alarm 0-4
    // episodes after the switch. The fixed log10 q > 4 rule stays quiet.
    let policy_alarms = [[79], [76], [75]];
    for seed in 0..3u64 {
        let ns = run(table_3_1, controller, seed);
        let st = run(stage1, controller, 100 + seed);
        let pol = run(
            stage1,
            |ep| {
                if ep < 75 {
                    controller(ep)
                } else {
                    [0.0, 0.5, 2.0, 0.2]
                }
            },
            200 + seed,
        );
        for cfg in [&f_test, &threshold] {
            let (a, _) = alarms(cfg, &ns);
            assert_eq!(a, vec![50, 100], "seed {seed}, {:?}", cfg.rule);
            let (b, sb) = alarms(cfg, &st);
            assert_eq!(b, Vec::<usize>::new(), "seed {seed}, {:?}", cfg.rule);
            // Changed episodes score far above anything stationary (the study:
            // stationary <= 10^2.96, changed 10^5.6-10^6.8).
            let max_st = sb.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert!(max_st < 1.0, "stationary max log10 q {max_st}");
            let (c, _) = alarms(cfg, &pol);
            match cfg.rule {
                ResidualRule::FTest => {
                    assert_eq!(c, policy_alarms[seed as usize].to_vec(), "seed {seed}")
                }
                ResidualRule::Threshold => assert!(c.is_empty(), "seed {seed}: {c:?}"),
            }
        }
    }
}

#[test]
fn change_scores_are_large_on_cartpole() {
    let cfg = DynamicsResidualConfig {
        state_dim: 4,
        rule: ResidualRule::Threshold,
        ..Default::default()
    };
    let mut d = cfg.build(0).unwrap();
    let ns = run(table_3_1, controller, 0);
    let mut at = Vec::new();
    for (i, e) in ns.iter().enumerate() {
        let dec = d.update(e).unwrap();
        if i == 50 || i == 100 {
            at.push(dec.score.unwrap());
        }
    }
    // masspole ×100 and gravity ×2, then force ×3: every transition changes.
    println!("log10 q at the changes: {at:?}");
    assert!(
        at.iter().all(|&s| s > 4.0),
        "log10 q at the changes: {at:?}"
    );
}
