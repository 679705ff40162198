//! `fda` and its baselines through the runner (short CartPole runs,
//! repeatable bit for bit; the oracle's regulariser at the true change),
//! the memory's selection strategies on a hand-made rollout, and options
//! checked with the field named.

use nsrl_agents::dnn2gp::action_probabilities;
use nsrl_agents::policy::{ActorCritic, NetConfig};
use nsrl_agents::rollout::Rollout;
use nsrl_envs::Space;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::memory::{Memory, Selection};
use crate::methods::testing::{bits, short_cartpole_run};
use crate::presets::base;
use crate::registry::Registry;
use crate::run::folder::RunResult;

fn short_run(method: &str, options: &str, tag: &str) -> RunResult {
    short_cartpole_run(method, options, &format!("fda-{tag}"))
}

#[test]
fn fda_family_runs_and_repeats_bit_for_bit() {
    for m in ["fda", "fda-r", "wda", "frcl", "fromp", "fda-plus"] {
        let a = short_run(m, "", &format!("{m}-a"));
        assert_eq!(a.returns.len(), 60, "{m}");
        let b = short_run(m, "", &format!("{m}-b"));
        assert_eq!(bits(&a), bits(&b), "{m}");
    }
}

#[test]
fn the_oracle_regularises_at_the_true_change() {
    // No detector extent in oracle mode: δ = 1.
    let r = short_run("fda-oracle", "", "oracle");
    let c = &r.record.counters;
    assert_eq!(c.get("changes"), Some(&1), "{c:?}");
    assert_eq!(c["changes_without_memory"], 0, "{c:?}");
    assert_eq!(c["last_delta_micro"], 1_000_000, "{c:?}");
    // A fixed δ is used as given, and the regulariser changes the run.
    let f = short_run("fda-oracle", "delta = 0.25", "fixed");
    assert_eq!(f.record.counters["last_delta_micro"], 250_000);
    assert_ne!(bits(&r), bits(&f));
    let w = short_run("wda-oracle", "delta = 0.5", "wda");
    assert_eq!(w.record.counters["last_delta_micro"], 500_000);
}

/// A rollout of 6 steps of one env over CartPole-sized states with the
/// given returns and rewards (values 0: the TD error is the reward, the
/// next value being 0).
fn rollout(returns: &[f32], rewards: &[f32]) -> Rollout {
    let n = returns.len();
    Rollout {
        n_envs: 1,
        n_steps: n,
        obs_dim: 4,
        act_dim: 1,
        obs: (0..n * 4)
            .map(|k| ((k * 7 % 13) as f32 - 6.0) / 4.0)
            .collect(),
        actions: vec![0.0; n],
        rewards: rewards.to_vec(),
        terminated: vec![false; n],
        truncated: vec![false; n],
        values: vec![0.0; n],
        log_probs: vec![0.0; n],
        final_values: vec![0.0; n],
        last_values: vec![0.0],
        stages: vec![0; n],
        advantages: vec![0.0; n],
        returns: returns.to_vec(),
        episodes: Vec::new(),
    }
}

fn cartpole_net() -> (ActorCritic, Vec<f32>) {
    let obs = Space::Box {
        low: vec![-5.0; 4],
        high: vec![5.0; 4],
        shape: vec![4],
    };
    let act = Space::Discrete { n: 2, start: 0 };
    let net = ActorCritic::new(&NetConfig::default(), &obs, &act).unwrap();
    let mut theta = net.init_params(&mut ChaCha8Rng::seed_from_u64(1));
    for v in theta.iter_mut() {
        *v *= 40.0;
    }
    (net, theta)
}

/// Each strategy keeps the states its score ranks first (hand-ranked).
#[test]
fn selection_strategies_keep_their_top_states() {
    let (net, theta) = cartpole_net();
    let returns = [0.5, -3.0, 1.0, 2.5, -0.1, 0.2];
    let rewards = [1.0, -0.2, 0.05, 3.0, 0.5, -2.0];
    let r = rollout(&returns, &rewards);
    let kept = |sel: Selection, cap: usize| {
        let mut m = Memory::new(cap, sel, 0.9, 5);
        m.refresh(&net, &theta, &r).unwrap();
        let obs = m.obs();
        (0..m.len())
            .map(|i| {
                (0..6)
                    .find(|&j| r.obs[j * 4..j * 4 + 4] == obs[i * 4..i * 4 + 4])
                    .unwrap()
            })
            .collect::<Vec<_>>()
    };
    // |R|: 3.0 (1), 2.5 (3); kept in rollout order.
    assert_eq!(kept(Selection::Reward, 2), vec![1, 3]);
    // |TD| = |r| (values 0): smallest 0.05 (2), 0.2 (1).
    assert_eq!(kept(Selection::Td, 2), vec![1, 2]);
    // Λ = 1 − Σ p²: the two states nearest the decision boundary.
    let p = action_probabilities(&net, &theta, &r.obs, 6).unwrap();
    let lam: Vec<f64> = p
        .chunks(2)
        .map(|q| 1.0 - q[0] * q[0] - q[1] * q[1])
        .collect();
    // The indices of the k highest scores, in rollout order.
    let top = |score: &[f64], k: usize| {
        let mut order: Vec<usize> = (0..score.len()).collect();
        order.sort_by(|&a, &b| score[b].total_cmp(&score[a]));
        let mut t = order[..k].to_vec();
        t.sort_unstable();
        t
    };
    assert_eq!(kept(Selection::Boundary, 2), top(&lam, 2), "Λ {lam:?}");
    // Λ + |R|.
    let c: Vec<f64> = lam
        .iter()
        .zip(returns)
        .map(|(l, r)| l + f64::from(r).abs())
        .collect();
    assert_eq!(kept(Selection::BoundaryReward, 3), top(&c, 3));
    // Reservoir: 4 distinct states, the same ones for the same seed.
    let a = kept(Selection::Reservoir, 4);
    assert_eq!(a.len(), 4);
    assert_eq!(a, kept(Selection::Reservoir, 4));
    // A second refresh keeps the best of memory ∪ new states.
    let mut m = Memory::new(2, Selection::Reward, 0.9, 5);
    m.refresh(&net, &theta, &r).unwrap();
    let small = rollout(&[0.1; 6], &[0.0; 6]);
    m.refresh(&net, &theta, &small).unwrap();
    assert_eq!(m.obs(), [&r.obs[4..8], &r.obs[12..16]].concat());
}

#[test]
fn options_are_checked_with_the_field_named() {
    let reg = Registry::builtin();
    for (method, opts, field) in [
        ("fda", "memory = 0", "method.fda.memory"),
        ("fda", "delta = -0.5", "method.fda.delta"),
        ("fda", "delta = 2000.0", "method.fda.delta"),
        ("fda", "batch = 1", "method.fda.batch"),
        ("fda", "alpha = 1.0", "method.fda.alpha"),
        (
            "fda-r",
            "prior_precision = 0.0",
            "method.fda-r.prior_precision",
        ),
        ("wda", "jitter = 0.0", "method.wda.jitter"),
        ("frcl", "max_delta = 0.0", "method.frcl.max_delta"),
        ("fda-plus", "delta = -1.0", "method.fda-plus.delta"),
        ("fda-plus", "memory = 0", "method.fda-plus.memory"),
        (
            "fda-plus",
            "[image]\nconfirm = 0",
            "method.fda-plus.image.confirm",
        ),
    ] {
        let mut cfg = base("fda-opts", "cartpole-ns", &[method]);
        let t: toml::Table = toml::from_str(opts).unwrap();
        cfg.method.insert(method.into(), t);
        let e = reg.check(&cfg).unwrap_err().to_string();
        assert!(e.contains(field), "{opts}: {e}");
    }
    let mut cfg = base("fda-opts", "cartpole-ns", &["fda"]);
    let t: toml::Table = toml::from_str("selection = \"best\"").unwrap();
    cfg.method.insert("fda".into(), t);
    let e = reg.check(&cfg).unwrap_err().to_string();
    assert!(
        e.contains("[method.fda] selection") && e.contains("boundary_reward"),
        "{e}"
    );
}

/// The surprise detector on hand-made evidence: the first update sets GP₀
/// and declares nothing; a policy that stays GP₀ has zero surprise and
/// never alarms (Welch on equal constant samples: p = 1); a policy that
/// jumps to other parameters alarms at that update, with the extent
/// |1/(S̄_t − S̄_{t−1})|.
#[test]
fn surprise_detector_alarms_when_the_policy_moves_off_its_prior() {
    use super::detector::{SurpriseDetector, SurpriseSettings};
    use crate::episodes::EpisodeRecord;
    use crate::gradient::{ChangeDetector, Evidence};
    use nsrl_agents::dnn2gp::Surprise;

    let (net, big) = cartpole_net();
    // Unsaturated probabilities (the memory test's policy is scaled up).
    let theta: Vec<f32> = big.iter().map(|v| v / 20.0).collect();
    let states: Vec<Vec<f64>> = (0..40)
        .map(|k| {
            (0..4)
                .map(|j| (((k * 4 + j) * 7 % 23) as f64 - 11.0) / 10.0)
                .collect()
        })
        .collect();
    let ep = EpisodeRecord {
        index: 0,
        ret: 40.0,
        length: 40,
        stage: 0,
        env_step: 0,
        states,
        actions: vec![vec![0.0]; 40],
    };
    let s = SurpriseSettings {
        kind: Surprise::Wasserstein,
        alpha: 0.05,
        // All 40 states every update: the same batch, so an unmoved policy
        // has exactly GP₀'s marginals (with a new batch its posterior, and
        // so its variances, would differ: the faithful test's known flaw).
        batch: 40,
        prior_precision: 1e-3,
        noise: false,
        refractory_updates: 0,
    };
    let mut det = SurpriseDetector::new(&net, &s, 7).unwrap();
    let moved: Vec<f32> = theta.iter().map(|v| v * 0.5 + 0.01).collect();
    let mut alarms = Vec::new();
    for u in 1..=8u64 {
        let params = if u >= 6 { &moved } else { &theta };
        let ev = Evidence {
            update: u,
            episodes_done: u,
            env_step: 0,
            d_c: 1.0,
            new_episodes: std::slice::from_ref(&ep),
            params,
        };
        if let Some(d) = det.observe(&ev).unwrap() {
            assert!(d.p_value.unwrap() < 0.05);
            assert!(d.extent.unwrap() > 0.0 && d.extent.unwrap().is_finite());
            alarms.push(u);
        }
    }
    // Update 6 moves off GP₀ (surprise jumps from 0); update 7 sees the
    // same surprise level again, and so does update 8 (no alarm).
    assert_eq!(alarms, vec![6]);
    // A learner of another architecture is refused.
    let ev = Evidence {
        update: 9,
        episodes_done: 9,
        env_step: 0,
        d_c: 1.0,
        new_episodes: std::slice::from_ref(&ep),
        params: &theta[..10],
    };
    assert!(det.observe(&ev).is_err());
}
