use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};
use std::time::Instant;
fn main() {
    nsrl_agents::single_threaded();
    let cfg = PpoConfig::sb3();
    let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, 0).unwrap();
    let (o, a) = (envs.single_observation_space().clone(), envs.single_action_space().clone());
    let mut ppo = Ppo::new(cfg, &o, &a, 0).unwrap();
    let (mut c, mut u) = (0.0, 0.0);
    for _ in 0..5 {
        let t = Instant::now();
        let r = ppo.collect(&mut envs).unwrap();
        c += t.elapsed().as_secs_f64();
        let t = Instant::now();
        ppo.update(&r, &mut NoHook).unwrap();
        u += t.elapsed().as_secs_f64();
    }
    let r = ppo.collect(&mut envs).unwrap();
    let mb = r.minibatch(&(0..64).collect::<Vec<_>>());
    let t = Instant::now();
    for _ in 0..1000 { std::hint::black_box(ppo.loss_grad(&mb).unwrap()); }
    let lg = t.elapsed().as_secs_f64() / 1000.0;
    println!("collect {:.3}s ({:.2} us/step) update {:.3}s ({:.1} us/mb) loss_grad {:.1} us; steps/s {:.0}", c, c*1e6/10240.0, u, u*1e6/1600.0, lg*1e6, 10240.0/(c+u));
}
