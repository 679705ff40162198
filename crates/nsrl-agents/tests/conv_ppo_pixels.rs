//! The library's PPO learner ([`nsrl_agents::Ppo`]) with the thesis's conv
//! encoder (`net.encoder = thesis`: 4 conv 3×3, 16 maps, stride 2, ReLU,
//! linear head) learns CartPole from pixels (issue 7).
//!
//! The environment is `nsrl_envs::pixels::CartPolePixels` (CartPole rendered
//! to 32×48 greyscale, two stacked frames, H × W × C as the encoder expects),
//! with a 500-step time limit. The network is the encoder as a shared trunk
//! with a linear policy head and a linear value head (`hidden_sizes = []`);
//! the value loss does not train the trunk (`critic_trains_encoder = false`:
//! with a value-trained trunk the policy collapsed to one action in this
//! setting, return 12 after 3 updates, in the conv engineer's study).
//!
//! Settings: CleanRL's CartPole settings where they apply (γ 0.99, λ 0.95,
//! 4 epochs, entropy 0.01, per-minibatch advantage normalisation), value
//! coefficient 0.5 (of the mean squared error), 8 envs × 128 steps per
//! update, minibatches of 256, 48 updates (49 152 env steps), seed 1. Tuned
//! here (seed 1): lr 3e-3 annealed linearly to 0 over the run, and no
//! gradient-norm clipping — with SB3's clip at 0.5 and a constant lr 1e-3 the
//! last 3 of 32 updates averaged 47.5, without the clip 98.3 (lr 1e-3) and
//! 93.2 (lr 2e-3); a constant 2e-3 plateaus near 90–100 by update 48.
//! With `critic_trains_encoder = true` (lr 2e-3, no clip) it did not learn
//! at all (21.1 after 32 updates).

use nsrl_agents::policy::{Activation, EncoderKind};
use nsrl_agents::ppo::LrHorizon;
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::classic::cartpole::CartPole;
use nsrl_envs::pixels::CartPolePixels;
use nsrl_envs::wrappers::time_limit::TimeLimit;
use nsrl_envs::{Env, SyncVectorEnv, VectorEnv};

const H: usize = 32;
const W: usize = 48;
const FRAMES: usize = 2;
const N_ENVS: usize = 8;
const N_STEPS: usize = 128;
const UPDATES: usize = 48;

/// Returns the mean return of the episodes finished in each update's rollout.
fn train(seed: u64) -> Vec<f64> {
    nsrl_agents::single_threaded();
    let mut cfg = PpoConfig {
        n_envs: N_ENVS,
        n_steps: N_STEPS,
        batch_size: 256,
        n_epochs: 4,
        learning_rate: 3e-3,
        anneal_lr: true,
        ent_coef: 0.01,
        vf_coef: 0.5,
        max_grad_norm: 0.0,
        ..PpoConfig::sb3()
    };
    cfg.net.encoder = EncoderKind::Thesis;
    cfg.net.encoder_features = 64;
    cfg.net.hidden_sizes = vec![];
    cfg.net.activation = Activation::Relu;
    cfg.net.critic_trains_encoder = false;
    let envs: Vec<Box<dyn Env>> = (0..N_ENVS)
        .map(|i| {
            let pixels = CartPolePixels::new(CartPole::new(i as u64), H, W, FRAMES).unwrap();
            Box::new(TimeLimit::new(pixels, 500)) as Box<dyn Env>
        })
        .collect();
    let mut v = SyncVectorEnv::new(envs).unwrap();
    let obs_space = v.single_observation_space().clone();
    assert_eq!(obs_space.shape(), vec![H, W, FRAMES]);
    let act_space = v.single_action_space().clone();
    let mut ppo = Ppo::new(cfg, &obs_space, &act_space, seed).unwrap();
    ppo.set_lr_horizon(LrHorizon::Steps((UPDATES * N_ENVS * N_STEPS) as u64));
    let mut curve = Vec::with_capacity(UPDATES);
    for _ in 0..UPDATES {
        let r = ppo.collect(&mut v).unwrap();
        let rets: Vec<f64> = r.episodes.iter().map(|e| e.ret).collect();
        curve.push(if rets.is_empty() {
            f64::NAN
        } else {
            rets.iter().sum::<f64>() / rets.len() as f64
        });
        ppo.update(&r, &mut NoHook).unwrap();
    }
    curve
}

#[test]
fn ppo_with_the_conv_encoder_learns_pixel_cartpole() {
    let t0 = std::time::Instant::now();
    let curve = train(1);
    eprintln!(
        "mean episode return per update: {curve:.1?} ({:.1} s)",
        t0.elapsed().as_secs_f64()
    );
    let first = curve[0];
    let last: f64 = curve[UPDATES - 3..].iter().sum::<f64>() / 3.0;
    // Reference: a uniformly random CartPole policy averages about 22 steps
    // per episode, and the untrained policy is near uniform (its output
    // layer is initialised with gain 0.01): the first update's rollout
    // measured 19.0. Require the mean return over the last 3 updates to
    // exceed 100, over 4× the random policy's 22 and 5× the measured first
    // update (measured, seed 1: 144.4; curve 19.0, 22.2, 24.4, ... 63.2
    // at update 15, 87.9 at 31, ... 143.2, 108.2, 181.8; 34 s on the
    // 2-core dev machine, 48–52 s with another job running).
    assert!(
        first < 40.0,
        "the untrained policy should be near random, got {first:.1}"
    );
    assert!(
        last > 100.0,
        "no learning: first update {first:.1}, last 3 updates {last:.1} (want > 100)"
    );
}
