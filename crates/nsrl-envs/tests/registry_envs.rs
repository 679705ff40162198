//! Every registered native id through the env checker, and the
//! `cartpole-ns` schedule against the thesis's Table 3.1.

use nsrl_envs::{checker::check_env, registry, Action, Env};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn every_native_id_passes_the_checker() {
    for (id, _) in registry::NATIVE_IDS {
        for seed in [0, 12345] {
            check_env(|| registry::make(id, seed), seed, 4).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

fn params(env: &dyn Env) -> (f64, f64, f64) {
    let p = env.hidden_params();
    let get = |n: &str| p.iter().find(|x| x.name == n).unwrap().value;
    (get("gravity"), get("masspole"), get("force_mag"))
}

/// Table 3.1: (gravity, masspole, force_mag) = (9.8, 0.1, 10) for episodes
/// 0..500, (20, 10, 10) for 500..1000, (9.8, 0.1, 30) for 1000..1500,
/// whatever the episode lengths: here episodes are cut at random lengths
/// (1 to 30 steps, or until they end), some by a reset mid-episode.
#[test]
fn cartpole_ns_changes_exactly_at_episodes_500_and_1000() {
    let mut env = registry::make("cartpole-ns", 3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    assert_eq!(env.change_points(), vec![500, 1000]);
    for e in 0..1500u64 {
        let (_, info) = env.reset(if e == 0 { Some(3) } else { None }).unwrap();
        let want_stage = match e {
            0..=499 => 0,
            500..=999 => 1,
            _ => 2,
        };
        let want = [(9.8, 0.1, 10.0), (20.0, 10.0, 10.0), (9.8, 0.1, 30.0)][want_stage];
        assert_eq!(info.stage, want_stage, "episode {e}");
        assert_eq!(env.stage(), want_stage, "episode {e}");
        assert_eq!(params(env.as_ref()), want, "episode {e}");
        assert_eq!(env.episodes_started(), Some(e + 1));
        let len = rng.random_range(1..=30);
        for _ in 0..len {
            let s = env.step(&Action::Discrete(rng.random_range(0..2))).unwrap();
            assert_eq!(s.info.stage, want_stage);
            assert_eq!(s.obs.len(), 4); // the parameters never reach the observation
            if s.terminated || s.truncated {
                break;
            }
        }
        // Parameters persist through the episode and the next reset within a stage.
        assert_eq!(params(env.as_ref()), want);
    }
}

#[test]
fn derived_quantities_are_recomputed_at_a_change() {
    // Stage 2 of Table 3.1 (masspole 10): with total_mass and polemass_length
    // recomputed, one step from rest pushing right gives (hand calculation)
    // temp = 10 / 11, thetaacc = -temp / (0.5 * (4/3 - 10/11)),
    // xacc = temp - 5 * thetaacc / 11.
    let mut env = registry::make("cartpole-ns", 0).unwrap();
    for _ in 0..501 {
        env.reset(None).unwrap();
    }
    assert_eq!(env.stage(), 1);
    env.set_state(&[0.0; 4]).unwrap();
    let s = env.step(&Action::Discrete(1)).unwrap();
    let temp = 10.0 / 11.0;
    let thetaacc = -temp / (0.5 * (4.0 / 3.0 - 10.0 / 11.0));
    let xacc = temp - 5.0 * thetaacc / 11.0;
    assert_eq!(
        s.obs,
        vec![0.0, (0.02 * xacc) as f32, 0.0, (0.02 * thetaacc) as f32]
    );
}
