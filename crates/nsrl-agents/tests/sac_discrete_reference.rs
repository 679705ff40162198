//! nsrl's discrete SAC step against a plain-torch implementation of the
//! same update (SB3 has no discrete SAC).
//!
//! `scripts/gen_sac_reference.py --discrete-out` wrote Christodoulou's
//! (2019) discrete SAC, in the order nsrl documents (SB3's), with torch's
//! autograd instead of nsrl's hand-derived gradients, and recorded two
//! steps on random CartPole-v1 transitions (`[16, 16]` ReLU networks, lr
//! 1e-3, batch 64, target entropy 0.98 · log 2): parameters before and
//! after each step, the batches and the losses
//! (`tests/data/sac/discrete_torch_update.json`). Here nsrl starts from the
//! same parameters and takes the same steps. Tolerances as in
//! `sac_sb3.rs` (1e-6 for actor and critics, 0.1 % of an Adam step of
//! 1e-3; 5e-7 for the targets; 1e-7 for `log α`).

mod reference;

use nsrl_agents::sac::{Batch, Sac, SacConfig};
use nsrl_envs::Space;
use reference::{assert_sac_step, floats};

#[test]
fn two_discrete_steps_match_the_torch_reference() {
    let r = reference::load("sac/discrete_torch_update.json");
    let hidden = r["hidden_sizes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let cfg = SacConfig {
        hidden_sizes: hidden,
        learning_rate: r["learning_rate"].as_f64().unwrap(),
        batch_size: r["batch_size"].as_u64().unwrap() as usize,
        ..SacConfig::sb3()
    };
    let obs = Space::box1(vec![-5.0; 4], vec![5.0; 4]);
    let mut sac = Sac::new(cfg, &obs, &Space::Discrete { n: 2, start: 0 }, 0).unwrap();
    let h = r["target_entropy"].as_f64().unwrap();
    assert!((sac.target_entropy() as f64 - h).abs() < 1e-7);
    let p = &r["params"][0];
    sac.set_params(
        &floats(&p["actor"]),
        &floats(&p["critic"]),
        &floats(&p["target"]),
        p["log_alpha"].as_f64().unwrap() as f32,
    )
    .unwrap();
    for k in 0..2 {
        let v = &r["batches"][k];
        let rewards = floats(&v["rewards"]);
        let b = Batch {
            len: rewards.len(),
            obs: floats(&v["obs"]),
            actions: floats(&v["actions"]),
            rewards,
            next_obs: floats(&v["next_obs"]),
            dones: floats(&v["dones"]),
        };
        let stats = sac.update_on(&b, &[], &[]).unwrap();
        assert_sac_step(&sac, &stats, &r, k, "torch");
    }
}
