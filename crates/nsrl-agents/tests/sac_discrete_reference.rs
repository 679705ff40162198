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

use nsrl_agents::sac::{Batch, Sac, SacConfig};
use nsrl_envs::Space;
use serde_json::Value;

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number") as f32)
        .collect()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn two_discrete_steps_match_the_torch_reference() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/sac/discrete_torch_update.json"
    );
    let r: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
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
        let want = &r["params"][k + 1];
        let s = &r["stats"][k];
        let d_actor = max_diff(sac.actor_params(), &floats(&want["actor"]));
        let d_critic = max_diff(sac.critic_params(), &floats(&want["critic"]));
        let d_target = max_diff(sac.target_params(), &floats(&want["target"]));
        let d_alpha = (sac.log_alpha() - want["log_alpha"].as_f64().unwrap() as f32).abs();
        eprintln!(
            "step {}: max |Δ| actor {d_actor:.3e}, critic {d_critic:.3e}, target \
             {d_target:.3e}, log α {d_alpha:.3e}; losses critic {:.6} (torch {:.6}), actor \
             {:.6} (torch {:.6})",
            k + 1,
            stats.critic_loss,
            s["critic_loss"].as_f64().unwrap(),
            stats.actor_loss,
            s["actor_loss"].as_f64().unwrap(),
        );
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (1.0 + b.abs());
        assert!(close(stats.critic_loss, s["critic_loss"].as_f64().unwrap()));
        assert!(close(stats.actor_loss, s["actor_loss"].as_f64().unwrap()));
        assert!(close(stats.ent_coef, s["ent_coef"].as_f64().unwrap()));
        assert!(close(
            stats.ent_coef_loss.unwrap(),
            s["ent_coef_loss"].as_f64().unwrap()
        ));
        assert!(
            d_actor <= 1e-6,
            "step {}: actor differs by {d_actor}",
            k + 1
        );
        assert!(
            d_critic <= 1e-6,
            "step {}: critic differs by {d_critic}",
            k + 1
        );
        assert!(
            d_target <= 5e-7,
            "step {}: target differs by {d_target}",
            k + 1
        );
        assert!(
            d_alpha <= 1e-7,
            "step {}: log α differs by {d_alpha}",
            k + 1
        );
    }
}
