use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::{SyncVectorEnv, VectorEnv};
fn main() {
    nsrl_agents::single_threaded();
    let preset = std::env::args().nth(1).unwrap();
    for seed in 0..5u64 {
        let cfg = PpoConfig::preset(&preset).unwrap();
        let mut envs = SyncVectorEnv::make("cartpole", cfg.n_envs, seed).unwrap();
        let (o, a) = (envs.single_observation_space().clone(), envs.single_action_space().clone());
        let mut ppo = Ppo::new(cfg, &o, &a, seed).unwrap();
        ppo.set_lr_horizon(nsrl_agents::ppo::LrHorizon::Steps(100_000));
        let mut rets = vec![];
        let t = std::time::Instant::now();
        let mut first475 = None;
        while ppo.env_steps() < 100_000 {
            let r = ppo.collect(&mut envs).unwrap();
            rets.extend(r.episodes.iter().map(|e| e.ret));
            ppo.update(&r, &mut NoHook).unwrap();
            if rets.len() >= 20 && first475.is_none() && rets[rets.len()-20..].iter().sum::<f64>() / 20.0 >= 475.0 { first475 = Some(ppo.env_steps()); }
        }
        let n = rets.len();
        println!("{preset} seed {seed}: last20 {:.1}, first >=475 at {:?}, {:.1}s", rets[n-20..].iter().sum::<f64>()/20.0, first475, t.elapsed().as_secs_f64());
    }
}
