//! A SAC learner saved and loaded mid-run continues bit for bit as the
//! uninterrupted one (continuous state input, and discrete pixel input with
//! the conv encoders); the caller's JSON and tensors round-trip.

use nsrl_agents::policy::EncoderKind;
use nsrl_agents::sac::{Sac, SacConfig};
use nsrl_envs::classic::cartpole::CartPole;
use nsrl_envs::pixels::CartPolePixels;
use nsrl_envs::wrappers::time_limit::TimeLimit;
use nsrl_envs::{Env, SyncVectorEnv, VectorEnv};

type State = (Vec<f32>, Vec<f32>, Vec<f32>, f32, u64, u64);

fn state(s: &Sac) -> State {
    (
        s.actor_params().to_vec(),
        s.critic_params().to_vec(),
        s.target_params().to_vec(),
        s.log_alpha(),
        s.env_steps(),
        s.grad_steps(),
    )
}

/// Trains `make()` for `total` steps, straight and with a save/load after
/// `cut` steps; both must end equal.
fn check(make: impl Fn() -> (Sac, SyncVectorEnv), cut: u64, total: u64, tag: &str) {
    let (mut a, mut ea) = make();
    a.learn(&mut ea, total).unwrap();
    let (mut b, mut eb) = make();
    b.learn(&mut eb, cut).unwrap();
    let dir = std::env::temp_dir().join(format!("nsrl-sac-ck-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("state.safetensors");
    let extra = serde_json::json!({"note": tag});
    b.save(&path, &extra, &[("x".into(), vec![2], vec![1.5, -2.0])])
        .unwrap();
    drop(b);
    let (mut c, got, tensors) = Sac::load(&path).unwrap();
    assert_eq!(got, extra);
    assert_eq!(tensors, vec![("x".to_string(), vec![2], vec![1.5, -2.0])]);
    c.learn(&mut eb, total).unwrap();
    assert!(state(&a) == state(&c), "{tag}: resumed run differs");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn continuous_sac_resumes_bit_for_bit() {
    nsrl_agents::single_threaded();
    let make = || {
        let cfg = SacConfig {
            batch_size: 32,
            hidden_sizes: vec![16, 16],
            buffer_size: 250,
            ..SacConfig::pendulum()
        };
        let envs = SyncVectorEnv::make("pendulum", 1, 4).unwrap();
        let (o, a) = (
            envs.single_observation_space().clone(),
            envs.single_action_space().clone(),
        );
        (Sac::new(cfg, &o, &a, 4).unwrap(), envs)
    };
    // The buffer (250) has wrapped at the cut (300 steps).
    check(make, 300, 500, "state");
}

#[test]
fn pixel_discrete_sac_resumes_bit_for_bit() {
    nsrl_agents::single_threaded();
    let make = || {
        let cfg = SacConfig {
            batch_size: 8,
            learning_starts: 20,
            hidden_sizes: vec![16],
            encoder: EncoderKind::Thesis,
            encoder_features: 16,
            ..SacConfig::sb3()
        };
        let pixels = CartPolePixels::new(CartPole::new(2), 16, 24, 2).unwrap();
        let envs: Vec<Box<dyn Env>> = vec![Box::new(TimeLimit::new(pixels, 500))];
        let v = SyncVectorEnv::new(envs).unwrap();
        let (o, a) = (
            v.single_observation_space().clone(),
            v.single_action_space().clone(),
        );
        (Sac::new(cfg, &o, &a, 2).unwrap(), v)
    };
    check(make, 60, 120, "pixels");
}
