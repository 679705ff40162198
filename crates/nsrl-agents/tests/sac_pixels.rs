//! SAC from pixels (the thesis's conv encoder, `encoder = "thesis"`) runs,
//! trains its encoders and is deterministic: discrete SAC on CartPole
//! rendered to 32×48 greyscale with two stacked frames
//! (`nsrl_envs::pixels::CartPolePixels`), 200 env steps (100 gradient
//! steps, batch 32), twice with one seed. The learning run is
//! `pixel_sac_learning_run` (ignored: minutes; run it with `--ignored`).

use nsrl_agents::policy::EncoderKind;
use nsrl_agents::sac::{Sac, SacConfig};
use nsrl_envs::classic::cartpole::CartPole;
use nsrl_envs::pixels::CartPolePixels;
use nsrl_envs::wrappers::time_limit::TimeLimit;
use nsrl_envs::{Env, SyncVectorEnv, VectorEnv};

fn run(seed: u64, steps: u64) -> (Vec<f32>, f32, Vec<f64>, f64) {
    let t = std::time::Instant::now();
    let cfg = SacConfig {
        batch_size: 32,
        learning_starts: 100,
        hidden_sizes: vec![64],
        target_entropy_scale: 0.5,
        encoder: EncoderKind::Thesis,
        encoder_features: 64,
        ..SacConfig::sb3()
    };
    let pixels = CartPolePixels::new(CartPole::new(seed), 32, 48, 2).unwrap();
    let envs: Vec<Box<dyn Env>> = vec![Box::new(TimeLimit::new(pixels, 500))];
    let mut v = SyncVectorEnv::new(envs).unwrap();
    let (o, a) = (
        v.single_observation_space().clone(),
        v.single_action_space().clone(),
    );
    let mut sac = Sac::new(cfg, &o, &a, seed).unwrap();
    let mut rets = Vec::new();
    let mut last = None;
    while sac.env_steps() < steps {
        let s = sac.step(&mut v).unwrap();
        rets.extend(s.episodes.iter().map(|e| e.ret));
        last = s.train.or(last);
    }
    let stats = last.expect("it trained");
    assert!(stats.critic_loss.is_finite() && stats.actor_loss.is_finite());
    assert_eq!(sac.grad_steps(), steps - 100);
    (
        sac.actor_params().to_vec(),
        sac.log_alpha(),
        rets,
        t.elapsed().as_secs_f64(),
    )
}

#[test]
fn pixel_sac_trains_and_is_deterministic() {
    nsrl_agents::single_threaded();
    let (p1, a1, r1, s1) = run(3, 200);
    let (p2, a2, r2, _) = run(3, 200);
    let n = r1.len().min(10);
    eprintln!(
        "{} episodes, last {n} mean {:.1}, log α {a1:.4} ({s1:.1} s)",
        r1.len(),
        r1[r1.len() - n..].iter().sum::<f64>() / n as f64
    );
    assert_eq!(p1, p2);
    assert_eq!(a1, a2);
    assert_eq!(r1, r2);
}

/// A longer pixel run (ignored by default: 20–55 ms per gradient step of
/// batch 32 on this 2-core machine, depending on its load). Measured (seed
/// 3, 20 k steps, 1101 s with other builds running): 642 episodes, first 10
/// mean 22.1, last 10 mean 44.9, log α −1.45: it learns, slowly; no
/// threshold is asserted.
#[test]
#[ignore]
fn pixel_sac_learning_run() {
    nsrl_agents::single_threaded();
    let (_, a, r, s) = run(3, 20_000);
    let n = r.len().min(10);
    eprintln!(
        "{} episodes, first 10 mean {:.1}, last {n} mean {:.1}, log α {a:.4} ({s:.1} s)",
        r.len(),
        r[..10].iter().sum::<f64>() / 10.0,
        r[r.len() - n..].iter().sum::<f64>() / n as f64
    );
}
