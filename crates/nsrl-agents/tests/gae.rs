//! GAE(λ) against hand-computed advantages on a toy env with known rewards,
//! with termination versus truncation bootstrapping (issue 3).

mod common;

use common::CountEnv;
use nsrl_agents::layout::NetPart;
use nsrl_agents::{Ppo, PpoConfig};
use nsrl_envs::{Space, SyncVectorEnv};

/// A learner whose critic outputs the constant 0.5 (all critic weights 0,
/// last bias 0.5), so every value in the hand calculation is 0.5.
fn learner(n_steps: usize) -> Ppo {
    let cfg = PpoConfig {
        n_steps,
        batch_size: n_steps,
        gamma: 0.9,
        gae_lambda: 0.8,
        ..PpoConfig::sb3()
    };
    let obs = Space::box1(vec![-10.0], vec![10.0]);
    let mut ppo = Ppo::new(cfg, &obs, &Space::discrete(2), 0).unwrap();
    let mut theta = ppo.snapshot();
    let layout = ppo.layout().clone();
    for e in layout.part(NetPart::Critic) {
        e.slice_mut(&mut theta).fill(0.0);
    }
    let last_bias = layout.part(NetPart::Critic).last().unwrap();
    last_bias.slice_mut(&mut theta).fill(0.5);
    ppo.restore(&theta).unwrap();
    ppo
}

fn advantages(truncate: bool) -> (Vec<f32>, Vec<f32>, Vec<bool>, Vec<bool>) {
    let mut ppo = learner(4);
    let env = CountEnv::new(3, truncate, Space::discrete(2));
    let mut v = SyncVectorEnv::new(vec![Box::new(env)]).unwrap();
    let r = ppo.collect(&mut v).unwrap();
    assert_eq!(r.rewards, vec![1.0, 2.0, 3.0, 1.0]);
    assert!(r.values.iter().all(|&x| x == 0.5));
    assert_eq!(r.episodes.len(), 1);
    assert_eq!((r.episodes[0].ret, r.episodes[0].length), (6.0, 3));
    (r.advantages, r.returns, r.terminated, r.truncated)
}

fn close(a: &[f32], b: &[f64]) {
    for (x, y) in a.iter().zip(b) {
        assert!((*x as f64 - y).abs() < 1e-5, "{a:?} vs {b:?}");
    }
}

#[test]
fn terminated_episode_is_not_bootstrapped() {
    // Hand calculation, γ = 0.9, λ = 0.8 (γλ = 0.72), V ≡ 0.5, rewards
    // 1, 2, 3 | 1 with the episode terminating at step 2:
    //   δ3 = 1 + 0.9·0.5 − 0.5 = 0.95          A3 = 0.95 (bootstraps on the last obs)
    //   δ2 = 3 + 0       − 0.5 = 2.5           A2 = 2.5  (terminal: no bootstrap, no carry)
    //   δ1 = 2 + 0.45    − 0.5 = 1.95          A1 = 1.95 + 0.72·2.5  = 3.75
    //   δ0 = 1 + 0.45    − 0.5 = 0.95          A0 = 0.95 + 0.72·3.75 = 3.65
    let (adv, ret, term, trunc) = advantages(false);
    assert_eq!(term, vec![false, false, true, false]);
    assert!(trunc.iter().all(|&t| !t));
    close(&adv, &[3.65, 3.75, 2.5, 0.95]);
    close(&ret, &[4.15, 4.25, 3.0, 1.45]);
}

#[test]
fn truncated_episode_bootstraps_on_the_final_observation() {
    // As above, but step 2 is a time-limit truncation: δ2 uses
    // γ·V(final_obs) = 0.45 and the recursion still stops there:
    //   δ2 = 3 + 0.45 − 0.5 = 2.95             A2 = 2.95
    //   A1 = 1.95 + 0.72·2.95  = 4.074
    //   A0 = 0.95 + 0.72·4.074 = 3.88328
    let (adv, _, term, trunc) = advantages(true);
    assert_eq!(trunc, vec![false, false, true, false]);
    assert!(term.iter().all(|&t| !t));
    close(&adv, &[3.88328, 4.074, 2.95, 0.95]);
}

#[test]
fn gae_of_two_envs_keeps_them_apart() {
    // compute_gae on step-major arrays of 2 envs with λ = 1, γ = 1 and zero
    // values is the plain return-to-go within each env (hand values).
    let rewards = [1.0, 10.0, 2.0, 20.0, 3.0, 30.0];
    let zeros = [0.0f32; 6];
    let f = [false; 6];
    let (adv, _) = nsrl_agents::rollout::compute_gae(
        &rewards,
        &zeros,
        &f,
        &f,
        &zeros,
        &[0.0, 0.0],
        2,
        1.0,
        1.0,
    );
    assert_eq!(adv, vec![6.0, 60.0, 5.0, 50.0, 3.0, 30.0]);
}

#[test]
fn recorded_episode_states_are_the_episode_observations() {
    // CountEnv observes t / 10 at step t: an episode of 3 steps shows
    // 0.0, 0.1, 0.2 (the last observation, 0.3, is final_obs, not a state
    // an action was taken in).
    let mut ppo = learner(7);
    ppo.set_record_states(true);
    let env = CountEnv::new(3, false, Space::discrete(2));
    let mut v = SyncVectorEnv::new(vec![Box::new(env)]).unwrap();
    let r = ppo.collect(&mut v).unwrap();
    assert_eq!(r.episodes.len(), 2);
    for ep in &r.episodes {
        assert_eq!(ep.states, vec![0.0, 0.1, 0.2]);
    }
    assert_eq!((r.episodes[0].env_step, r.episodes[1].env_step), (3, 6));
}
