use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};
fn main() {
    nsrl_agents::single_threaded();
    let args: Vec<String> = std::env::args().collect();
    let env_id = args[1].clone();
    let steps: u64 = args[2].parse().unwrap();
    let seed: u64 = args[3].parse().unwrap();
    let cfg = PpoConfig { n_envs: 4, n_steps: 256, batch_size: 64, n_epochs: 10, learning_rate: 1e-3, gamma: 0.9, gae_lambda: 0.95, ..PpoConfig::sb3() };
    let mut envs = SyncVectorEnv::make(&env_id, cfg.n_envs, seed).unwrap();
    let (o, a) = (envs.single_observation_space().clone(), envs.single_action_space().clone());
    let mut ppo = Ppo::new(cfg, &o, &a, seed).unwrap();
    let mut rets = vec![];
    let t = std::time::Instant::now();
    while ppo.env_steps() < steps {
        let r = ppo.collect(&mut envs).unwrap();
        rets.extend(r.episodes.iter().map(|e| e.ret));
        ppo.update(&r, &mut NoHook).unwrap();
    }
    let m = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let n = rets.len();
    println!("{env_id} seed {seed}: first 20 {:.1}, last 20 {:.1}, {} eps, {:.1}s", m(&rets[..20]), m(&rets[n-20..]), n, t.elapsed().as_secs_f64());
}
