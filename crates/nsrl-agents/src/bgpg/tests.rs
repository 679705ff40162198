//! BGPG against its base: β = 0 is PPO's update bit for bit; β > 0 moves
//! each trajectory's advantages by its centred potential, in the sign that
//! pulls the policy towards the previous batch's behaviour.

use nsrl_envs::{SyncVectorEnv, VectorEnv};

use super::*;
use crate::hook::NoHook;

fn ppo_cfg() -> PpoConfig {
    let mut c = PpoConfig::preset("sb3").unwrap();
    c.n_envs = 2;
    c.n_steps = 128;
    c.batch_size = 64;
    c.n_epochs = 2;
    c
}

fn learners(beta: f64) -> (Ppo, Bgpg, SyncVectorEnv, SyncVectorEnv) {
    let a = SyncVectorEnv::make("cartpole", 2, 7).unwrap();
    let b = SyncVectorEnv::make("cartpole", 2, 7).unwrap();
    let (o, act) = (
        a.single_observation_space().clone(),
        a.single_action_space().clone(),
    );
    let cfg = BgpgConfig {
        beta,
        ..Default::default()
    };
    (
        Ppo::new(ppo_cfg(), &o, &act, 3).unwrap(),
        Bgpg::new(ppo_cfg(), cfg, &o, &act, 3).unwrap(),
        a,
        b,
    )
}

#[test]
fn beta_zero_is_ppo_bit_for_bit() {
    let (mut ppo, mut bgpg, mut ea, mut eb) = learners(0.0);
    for _ in 0..4 {
        let ra = ppo.collect(&mut ea).unwrap();
        let rb = Learner::collect(&mut bgpg, &mut eb).unwrap();
        assert_eq!(ra, rb);
        let sa = ppo.update(&ra, &mut NoHook).unwrap();
        let sb = Learner::update(&mut bgpg, &rb, &mut NoHook).unwrap();
        assert_eq!(sa, sb);
        let bits = |p: &[f32]| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(ppo.params()), bits(Learner::params(&bgpg)));
    }
    // It still measures W(P_t, P_{t−1}) for reporting.
    assert!(bgpg.last_distance().unwrap() > 0.0);
}

#[test]
fn beta_positive_changes_the_update_and_repeats() {
    let run = || {
        let (_, mut bgpg, _, mut eb) = learners(1.0);
        for _ in 0..3 {
            let r = Learner::collect(&mut bgpg, &mut eb).unwrap();
            Learner::update(&mut bgpg, &r, &mut NoHook).unwrap();
        }
        Learner::params(&bgpg).to_vec()
    };
    let (mut ppo, _, mut ea, _) = learners(0.0);
    for _ in 0..3 {
        let r = ppo.collect(&mut ea).unwrap();
        ppo.update(&r, &mut NoHook).unwrap();
    }
    let a = run();
    assert_ne!(a, ppo.params());
    assert_eq!(a, run());
}

/// Every step of the rollout is in exactly one segment, and segments end
/// at episode ends or at the rollout's end.
#[test]
fn segments_partition_the_rollout() {
    let (_, mut bgpg, _, mut eb) = learners(0.0);
    let r = Learner::collect(&mut bgpg, &mut eb).unwrap();
    let segs = segments(&r);
    let mut seen = vec![0u32; r.len()];
    for s in &segs {
        for &i in s {
            seen[i] += 1;
        }
        let last = *s.last().unwrap();
        assert!(r.terminated[last] || r.truncated[last] || last / r.n_envs + 1 == r.n_steps);
    }
    assert!(seen.iter().all(|&k| k == 1));
    assert!(
        segs.len() > r.n_envs,
        "cartpole episodes end inside 128 steps"
    );
}

/// By hand: potentials (1, 3) centred are (−1, +1); with β = 0.5 the
/// scores are (+0.5, −0.5): the trajectory the trust region would move
/// most (largest potential) loses advantage. Advantages (0, 2, 0, 2) have
/// population sd 1, so segment {0, 1} gains 0.5 and {2, 3} loses 0.5.
#[test]
fn shaping_by_hand() {
    let mut score = vec![0.0; 2];
    shaping::add_centred(&mut score, &[1.0, 3.0], -0.5);
    assert_eq!(score, vec![0.5, -0.5]);
    let mut adv = vec![0.0f32, 2.0, 0.0, 2.0];
    shaping::apply(&mut adv, &[vec![0, 1], vec![2, 3]], &score);
    assert_eq!(adv, vec![0.5, 2.5, -0.5, 1.5]);
}

#[test]
fn bad_settings_name_the_field() {
    let o = nsrl_envs::Space::Box {
        low: vec![-1.0; 4],
        high: vec![1.0; 4],
        shape: vec![4],
    };
    let a = nsrl_envs::Space::Discrete { n: 2, start: 0 };
    for (cfg, field) in [
        (
            BgpgConfig {
                beta: -1.0,
                ..Default::default()
            },
            "bgpg.beta",
        ),
        (
            BgpgConfig {
                order: 3,
                ..Default::default()
            },
            "bgpg.order",
        ),
    ] {
        let e = Bgpg::new(ppo_cfg(), cfg, &o, &a, 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field), "{e}");
    }
}
