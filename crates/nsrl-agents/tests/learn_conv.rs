//! A PPO policy with the thesis's conv encoder (`net.encoder = "thesis"`)
//! learns from pixels (issue 3): on the 16×16 "which half is bright" task of `common::SideEnv` a random policy averages 5 per
//! 10-step episode (hand value: reward 1 with probability ½ per step); the
//! last 20 episodes must average at least 8 (measured: first 20 episodes
//! 4.80, last 20 9.95 after 12 k steps). Also: checkpoint round trip of
//! a conv learner.

mod common;

use common::SideEnv;
use nsrl_agents::policy::EncoderKind;
use nsrl_agents::{NoHook, Ppo, PpoConfig};
use nsrl_envs::SyncVectorEnv;

#[test]
fn conv_policy_learns_from_pixels_and_checkpoints() {
    nsrl_agents::single_threaded();
    let mut cfg = PpoConfig {
        n_envs: 2,
        n_steps: 128,
        batch_size: 64,
        n_epochs: 4,
        learning_rate: 1e-3,
        gamma: 0.9,
        ..PpoConfig::sb3()
    };
    cfg.net.encoder = EncoderKind::Thesis;
    cfg.net.encoder_features = 32;
    cfg.net.hidden_sizes = vec![];
    cfg.net.activation = nsrl_agents::policy::Activation::Relu;
    let envs = || {
        SyncVectorEnv::new(vec![
            Box::new(SideEnv::new(16, 1)),
            Box::new(SideEnv::new(16, 2)),
        ])
        .unwrap()
    };
    let mut v = envs();
    let obs = nsrl_envs::Space::box_uniform(0.0, 1.0, vec![16, 16, 1]);
    let mut ppo = Ppo::new(cfg, &obs, &nsrl_envs::Space::discrete(2), 0).unwrap();
    assert!(ppo.layout().entries[0].name.starts_with("encoder."));
    let mut rets = Vec::new();
    while ppo.env_steps() < 12_000 {
        let r = ppo.collect(&mut v).unwrap();
        rets.extend(r.episodes.iter().map(|e| e.ret));
        ppo.update(&r, &mut NoHook).unwrap();
    }
    let first = rets[..20].iter().sum::<f64>() / 20.0;
    let last = rets[rets.len() - 20..].iter().sum::<f64>() / 20.0;
    eprintln!("conv: first 20 {first:.2}, last 20 {last:.2}");
    assert!(
        last >= 8.0,
        "mean of the last 20 episodes {last} < 8 (first 20: {first})"
    );

    let path =
        std::env::temp_dir().join(format!("nsrl-conv-ck-{}.safetensors", std::process::id()));
    ppo.save(&path, &serde_json::Value::Null, &[]).unwrap();
    let (back, _, _) = Ppo::load(&path).unwrap();
    assert_eq!(back.params(), ppo.params());
    let _ = std::fs::remove_file(path);

    // With `critic_trains_encoder = false` the value loss leaves the
    // encoder alone: a pure value-loss gradient is zero on encoder entries.
    let mut cfg2 = back.config().clone();
    cfg2.net.critic_trains_encoder = false;
    cfg2.vf_coef = 1.0;
    let p2 = Ppo::new(cfg2, &obs, &nsrl_envs::Space::discrete(2), 0).unwrap();
    let r = {
        let mut v = envs();
        let mut q = p2.clone();
        q.collect(&mut v).unwrap()
    };
    let mut mb = r.minibatch(&(0..64).collect::<Vec<_>>());
    mb.advantages.iter_mut().for_each(|a| *a = 0.0); // no policy-loss gradient
    let g = p2.loss_grad(&mb).unwrap().grad;
    for e in p2
        .layout()
        .entries
        .iter()
        .filter(|e| e.name.starts_with("encoder."))
    {
        assert!(
            e.slice(&g).iter().all(|&x| x == 0.0),
            "{} has a gradient",
            e.name
        );
    }
    let critic = p2.layout().part_range(nsrl_agents::layout::NetPart::Critic);
    assert!(g[critic].iter().any(|&x| x != 0.0));
}
