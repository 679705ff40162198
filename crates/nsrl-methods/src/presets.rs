//! Built-in experiments. A preset is a list of experiments run one after
//! the other, each into its own folder. The presets of Chapter 3 that
//! compare several methods are here; a preset that belongs to one method
//! lives in that method's folder ([`crate::method::MethodDef::presets`]).
//!
//! | preset | experiments |
//! |---|---|
//! | `chapter3-cartpole` | Table 3.3/3.5, Fig. 3.5: cartpole-ns; ppo, gem, crl-unsup, odcp, darl, darl-plus, pc; Table 3.2 PPO; S = 250; tolerance 25; 5 seeds |
//! | `chapter3-cartpole-ablation` | Table 3.4, Fig. 3.7/3.10: ppo, darl, darl-policy-only, darl-episodic-only, darl-oracle, restart-oracle, gem, pcgrad, cagrad |
//! | `chapter3-frequency` | Fig. 3.11: 3, 5 and 10 change points (cartpole-ns-3/5/10) |
//! | `chapter3-window` (darl) | Table 3.6/3.7: darl with S = 100, 150, …, 350 |
//! | `darl-plus-noise`, `darl-plus-stationary`, `darl-plus-small` (darl-plus) | its robustness checks |
//! | `robustness-cartpole`, `robustness-cartpole-dev` ([`crate::suite`]) | drawn schedules: held-out and dev parts |
//! | `chapter3-lunarlander` | Table 3.3/3.5 LunarLander row: lunarlander-ns (wind 0 → 5 → 10 at episodes 500, 1000 of 1500); ppo, gem, crl-unsup, odcp, darl, darl-plus, pc; [`lunarlander_ppo`]; S = 300; tolerance 25; 10 seeds |
//! | `chapter3-lunarlander-quick` | the same methods at a budget that runs here in minutes: 600 episodes (only the change at 500 is reached and scored), 3 seeds |
//! | `chapter3-lunarlander-ablation` | Table 3.4, Fig. 3.7/3.10 on lunarlander-ns: ppo, darl, darl-policy-only, darl-episodic-only, darl-oracle, restart-oracle, gem, pcgrad, cagrad; 10 seeds |
//! | `chapter3-lunarlander-window` | Table 3.6/3.7 on lunarlander-ns: darl with S = 150, 200, …, 400 (the thesis's S = 300 in the middle); 10 seeds |
//! | `chapter3-minigrid` | Table 3.3 MiniGrid row: minigrid-ns (the wall's gap moves at episodes 15000, 30000 of 45000); the same methods; [`minigrid_ppo`]; S = 1000; tolerance 25; 10 seeds |
//! | `chapter3-minigrid-quick` | the same methods in minutes: the MiniGrid room with the changes at episodes 1000, 2000 of 3000, 3 seeds (DARL's S = 1000 updates never fills there) |
//! | `chapter3-minigrid-ablation`, `chapter3-minigrid-window` | Table 3.4 and Table 3.6 (S = 200 … 1000) on minigrid-ns, 10 seeds |
//! | `chapter3-vizdoom` | Table 3.3 ViZDoom row: vizdoom-ns (simpler_basic → basic → basic at light 0.5 at episodes 2500, 5000 of 7500); the same methods; [`vizdoom_ppo`]; S = 300; 10 seeds |
//! | `chapter3-vizdoom-quick` | the same methods but `odcp` (hours on frames, [`vizdoom_quick`]) on vizdoom-basic-ns (the same three looks at episodes 500, 1000 of 1500) with Chapter 4's learner (rollout 128), 3 seeds |
//! | `chapter3-vizdoom-ablation`, `chapter3-vizdoom-window` | Table 3.4 and Table 3.6 (S = 60 … 300) on vizdoom-ns, 10 seeds |
//! | `chapter3-table3.3` | Table 3.3's four rows (the experiments of `chapter3-cartpole`, `chapter3-lunarlander`, `chapter3-minigrid` and `chapter3-vizdoom`, 10 seeds each) and one table over them, `runs/chapter3-table3.3.md` |
//! | `chapter3-table3.3-quick` | the same at 3 seeds, LunarLander at 600 episodes (its thesis F1, over two changes, is then not comparable and shows as `–`), MiniGrid and ViZDoom as their `-quick` presets |
//!
//! **LunarLander's PPO** ([`lunarlander_ppo`]). Table 3.2's PPO (the
//! `thesis` preset: one env, a rollout of 128 steps, minibatches of 32,
//! lr 1e-3, γ 0.99, no entropy bonus) does not learn to land within 1500
//! episodes of lunarlander-ns: its return stays negative, so no detector or
//! adapter can be judged on it. The LunarLander presets keep Table 3.2's
//! budget (1500 episodes), its networks (2 × 64 tanh actor and critic,
//! orthogonal init) and its rollout of 128 steps (per env), clip 0.2,
//! value coefficient 0.5 and gradient clip 0.5, and change:
//!
//! - γ 0.999 and GAE λ 0.98 (SB3 rl-zoo's LunarLander values): an episode
//!   lasts up to 1000 steps and the landing bonus or crash penalty comes at
//!   its end, hundreds of steps after the actions that earn it;
//! - an entropy bonus of 0.01 (rl-zoo's), to keep exploring;
//! - 4 envs × 128 steps per update instead of 1 × 128: with one env the
//!   same settings learned far more slowly per episode on a dev seed (and
//!   with lr 1e-3 learned, then collapsed in the last stage), and
//!   the rl-zoo's 16 envs × 1024 steps leave only a few dozen updates in
//!   1500 episodes. DARL's policy detector counts its window S in updates
//!   (no alarm until S have been seen), and more envs per update mean fewer
//!   updates per episode: with 4 × 128 the S = 300 window fills at about the
//!   first change (episode 500; on some seeds a few updates after it), where
//!   Table 3.2's one env would have filled it long before; 8 envs leave it
//!   far from full. S in updates thus covers fewer episodes than with
//!   Table 3.2's rollout; the `-window` sweep (S = 150 … 400) is there to
//!   show how much that matters;
//! - minibatches of 64 (rl-zoo's; 4 epochs kept) and lr 5e-4, between
//!   rl-zoo's 3e-4 and Table 3.2's 1e-3.
//!
//! Chosen on seeds 0–2 and checked on held-out seeds 10–12; the presets
//! run seeds 0–9, so their first three are the seeds it was chosen on.
//!
//! **MiniGrid's PPO** ([`minigrid_ppo`]). Table 3.2's networks (3 × 32,
//! tanh, orthogonal init), rollout (1024 steps, one env) and lr 1e-3; the
//! thesis gives no minibatch, epochs or entropy bonus: minibatches of 64,
//! 4 epochs (Table 3.2's CartPole/LunarLander value) and an entropy bonus of
//! 0.01 (the goal is behind a wall; without exploration the first episodes
//! of 256 steps rarely find it). Set once, before any MiniGrid run, and not
//! tuned: on dev seeds 0–2 of the quick schedule it learns the room in a
//! few hundred episodes (mean return 0.9 after the first change, the best
//! possible about 0.96).

use crate::config::{ExperimentConfig, PpoSection};

/// A named list of experiments.
#[derive(Debug, Clone)]
pub struct Preset {
    /// Name.
    pub name: &'static str,
    /// One line.
    pub description: &'static str,
    /// The experiments.
    pub experiments: Vec<ExperimentConfig>,
}

/// The base experiment: thesis Table 3.1 CartPole, Table 3.2 PPO, 1500
/// episodes, 5 seeds, tolerance 25 episodes.
pub fn base(name: &str, env: &str, methods: &[&str]) -> ExperimentConfig {
    ExperimentConfig::new(name, env, 1500, 5, methods)
}

/// [`base`] on the held-out seeds 10–19 (seeds 0–2 are the dev seeds
/// designs are chosen on).
pub fn held_out(name: &str, env: &str, methods: &[&str]) -> ExperimentConfig {
    let mut c = base(name, env, methods);
    c.seeds = 10;
    c.first_seed = 10;
    c
}

/// The PPO of the LunarLander presets: the `thesis` preset (Table 3.2) with
/// SB3 rl-zoo's γ, GAE λ, entropy bonus and minibatch, 4 envs and lr 5e-4
/// (what differs from Table 3.2 and why: the module docs).
/// `scripts/sb3_lunarlander_ns.py` runs SB3's PPO with the same values.
pub fn lunarlander_ppo() -> PpoSection {
    PpoSection {
        n_envs: Some(4),
        n_steps: Some(128),
        batch_size: Some(64),
        n_epochs: Some(4),
        learning_rate: Some(5e-4),
        gamma: Some(0.999),
        gae_lambda: Some(0.98),
        ent_coef: Some(0.01),
        ..PpoSection::default()
    }
}

/// DARL's window S on LunarLander (Table 3.6), in updates.
pub const LUNARLANDER_WINDOW: i64 = 300;

/// A LunarLander experiment: lunarlander-ns (Table 3.1's wind schedule,
/// 1500 episodes), [`lunarlander_ppo`], 10 seeds, and DARL's S = 300 when
/// a DARL variant runs.
pub fn lunarlander(name: &str, methods: &[&str]) -> ExperimentConfig {
    let mut c = ExperimentConfig::new(name, "lunarlander-ns", 1500, 10, methods);
    c.ppo = lunarlander_ppo();
    with_darl_window(c, LUNARLANDER_WINDOW)
}

/// `c` with DARL's window S = `window` updates when a DARL variant (not
/// darl-plus) runs.
fn with_darl_window(mut c: ExperimentConfig, window: i64) -> ExperimentConfig {
    if c.methods
        .iter()
        .any(|m| m.starts_with("darl") && !m.starts_with("darl-plus"))
    {
        c.set_option("darl", "policy_window", window);
    }
    c
}

/// The PPO of the MiniGrid presets: the `thesis` preset with Table 3.2's
/// MiniGrid networks (3 × 32) and rollout (1024), lr 1e-3, minibatches of
/// 64, 4 epochs and an entropy bonus of 0.01 (the module docs say why).
pub fn minigrid_ppo() -> PpoSection {
    PpoSection {
        n_steps: Some(1024),
        batch_size: Some(64),
        n_epochs: Some(4),
        learning_rate: Some(1e-3),
        ent_coef: Some(0.01),
        hidden_sizes: Some(vec![32, 32, 32]),
        ..PpoSection::default()
    }
}

/// DARL's window S on MiniGrid (Table 3.6), in updates.
pub const MINIGRID_WINDOW: i64 = 1000;

/// A MiniGrid experiment: minigrid-ns (the wall's gap at episodes 15000
/// and 30000 of 45000), [`minigrid_ppo`], 10 seeds, DARL's S = 1000.
pub fn minigrid(name: &str, methods: &[&str]) -> ExperimentConfig {
    let mut c = ExperimentConfig::new(name, "minigrid-ns", 45_000, 10, methods);
    c.ppo = minigrid_ppo();
    with_darl_window(c, MINIGRID_WINDOW)
}

/// A MiniGrid experiment in minutes: the same room (its Gymnasium id) with
/// the layout changing at episodes 1000 and 2000 of 3000, 3 seeds.
pub fn minigrid_quick(name: &str, methods: &[&str]) -> ExperimentConfig {
    let mut c = minigrid(name, methods);
    c.env = "gym:nsrl_gym/MiniGridNS-v0".into();
    c.episodes = 3000;
    c.seeds = 3;
    c.env_overrides.schedule = Some(nsrl_envs::schedule::Schedule::episodes(
        (0..3)
            .map(|k| nsrl_envs::schedule::Stage::new(&[("layout", k as f64)]))
            .collect(),
        vec![1000, 2000],
        Some(3000),
    ));
    c
}

/// The PPO of the ViZDoom presets: the `thesis` preset with its conv
/// encoder, rewards × 0.01 for learning (Chapter 4's settings,
/// [`crate::methods::bada::presets`]) and Table 3.2's ViZDoom rollout of
/// 1024 steps.
pub fn vizdoom_ppo() -> PpoSection {
    PpoSection {
        n_steps: Some(1024),
        encoder: Some(nsrl_agents::policy::EncoderKind::Thesis),
        reward_scale: Some(0.01),
        ..PpoSection::default()
    }
}

/// DARL's window S on ViZDoom (Table 3.6), in updates.
pub const VIZDOOM_WINDOW: i64 = 300;

/// A ViZDoom experiment: vizdoom-ns (changes at episodes 2500 and 5000 of
/// 7500), [`vizdoom_ppo`], 10 seeds, DARL's S = 300.
pub fn vizdoom(name: &str, methods: &[&str]) -> ExperimentConfig {
    let mut c = ExperimentConfig::new(name, "vizdoom-ns", 7500, 10, methods);
    c.ppo = vizdoom_ppo();
    with_darl_window(c, VIZDOOM_WINDOW)
}

/// A ViZDoom experiment in minutes: vizdoom-basic-ns (the same three
/// looks, changes at episodes 500 and 1000 of 1500) with Chapter 4's
/// learner (rollout 128, which learns `basic` in 1500 episodes), 3 seeds.
/// `odcp` is left out of `methods`: on 64 × 80 frames its Dirichlet test
/// fits 5 120 dimensions per permutation and ran 310 of 1500 episodes in
/// 14 minutes here, hours for a row meant to run in minutes (the full
/// `chapter3-vizdoom` keeps it).
pub fn vizdoom_quick(name: &str, methods: &[&str]) -> ExperimentConfig {
    let methods: Vec<&str> = methods.iter().copied().filter(|m| *m != "odcp").collect();
    let c = crate::methods::bada::presets::vizdoom(name, "vizdoom-basic-ns", 3, &methods);
    with_darl_window(c, VIZDOOM_WINDOW)
}

/// Table 3.6's sweep: `darl` alone in `make`'s experiment, one per window
/// S (updates), named `<prefix>-<S>`.
pub(crate) fn window_sweep(
    prefix: &str,
    windows: &[i64],
    make: fn(&str, &[&str]) -> ExperimentConfig,
) -> Vec<ExperimentConfig> {
    windows
        .iter()
        .map(|&w| {
            let mut c = make(&format!("{prefix}-{w}"), &["darl"]);
            c.set_option("darl", "policy_window", w);
            c
        })
        .collect()
}

/// The presets that compare several methods (the registry adds those of
/// single methods: [`crate::registry::Registry::presets`]).
pub fn shared() -> Vec<Preset> {
    // Table 3.3's methods (its rows: ODCP, CRL-Unsup, DARL, PC) with ppo,
    // gem and nsrl's darl-plus.
    let main = ["ppo", "gem", "crl-unsup", "odcp", "darl", "darl-plus", "pc"];
    let ablation = [
        "ppo",
        "darl",
        "darl-policy-only",
        "darl-episodic-only",
        "darl-oracle",
        "restart-oracle",
        "gem",
        "pcgrad",
        "cagrad",
    ];
    vec![
        Preset {
            name: "chapter3-cartpole",
            description: "Table 3.3/3.5: ppo, gem, crl-unsup, odcp, darl, darl-plus, pc on cartpole-ns",
            experiments: vec![base("chapter3-cartpole", "cartpole-ns", &main)],
        },
        Preset {
            name: "chapter3-cartpole-ablation",
            description:
                "Table 3.4, Fig. 3.7/3.10: joint vs policy-only vs episodic-only detection, oracles, gem/pcgrad/cagrad, ppo",
            experiments: vec![base("chapter3-cartpole-ablation", "cartpole-ns", &ablation)],
        },
        Preset {
            name: "chapter3-frequency",
            description: "Fig. 3.11: 3, 5 and 10 change points",
            experiments: [3, 5, 10]
                .iter()
                .map(|&k| {
                    base(
                        &format!("chapter3-frequency-{k}"),
                        &format!("cartpole-ns-{k}"),
                        &["ppo", "crl-unsup", "darl", "darl-plus"],
                    )
                })
                .collect(),
        },
        Preset {
            name: "chapter3-lunarlander",
            description: "Table 3.3/3.5: ppo, gem, crl-unsup, odcp, darl, darl-plus, pc on lunarlander-ns (10 seeds)",
            experiments: vec![lunarlander("chapter3-lunarlander", &main)],
        },
        Preset {
            name: "chapter3-lunarlander-quick",
            description:
                "chapter3-lunarlander in minutes: 600 episodes (the change at 500 only), 3 seeds",
            experiments: vec![lunarlander_quick("chapter3-lunarlander-quick", &main)],
        },
        Preset {
            name: "chapter3-lunarlander-ablation",
            description:
                "Table 3.4, Fig. 3.7/3.10 on lunarlander-ns: detection ablations, oracles, gem/pcgrad/cagrad, ppo",
            experiments: vec![lunarlander("chapter3-lunarlander-ablation", &ablation)],
        },
        Preset {
            name: "chapter3-lunarlander-window",
            description: "Table 3.6/3.7 on lunarlander-ns: DARL with windows S = 150..400",
            experiments: window_sweep("chapter3-lunarlander-window", &[150, 200, 250, 300, 350, 400], lunarlander),
        },
        Preset {
            name: "chapter3-minigrid",
            description: "Table 3.3: ppo, gem, crl-unsup, odcp, darl, darl-plus, pc on minigrid-ns (45000 episodes, 10 seeds)",
            experiments: vec![minigrid("chapter3-minigrid", &main)],
        },
        Preset {
            name: "chapter3-minigrid-quick",
            description:
                "chapter3-minigrid in minutes: the room's layout changing at episodes 1000, 2000 of 3000, 3 seeds",
            experiments: vec![minigrid_quick("chapter3-minigrid-quick", &main)],
        },
        Preset {
            name: "chapter3-minigrid-ablation",
            description:
                "Table 3.4, Fig. 3.7/3.10 on minigrid-ns: detection ablations, oracles, gem/pcgrad/cagrad, ppo",
            experiments: vec![minigrid("chapter3-minigrid-ablation", &ablation)],
        },
        Preset {
            name: "chapter3-minigrid-window",
            description: "Table 3.6 on minigrid-ns: DARL with windows S = 200..1000",
            experiments: window_sweep("chapter3-minigrid-window", &[200, 400, 600, 800, 1000], minigrid),
        },
        Preset {
            name: "chapter3-vizdoom",
            description: "Table 3.3: ppo, gem, crl-unsup, odcp, darl, darl-plus, pc on vizdoom-ns (7500 episodes, 10 seeds)",
            experiments: vec![vizdoom("chapter3-vizdoom", &main)],
        },
        Preset {
            name: "chapter3-vizdoom-quick",
            description:
                "chapter3-vizdoom in less time: vizdoom-basic-ns (the same looks at episodes 500, 1000 of 1500), Chapter 4's learner, 3 seeds",
            experiments: vec![vizdoom_quick("chapter3-vizdoom-quick", &main)],
        },
        Preset {
            name: "chapter3-vizdoom-ablation",
            description:
                "Table 3.4, Fig. 3.7/3.10 on vizdoom-ns: detection ablations, oracles, gem/pcgrad/cagrad, ppo",
            experiments: vec![vizdoom("chapter3-vizdoom-ablation", &ablation)],
        },
        Preset {
            name: "chapter3-vizdoom-window",
            description: "Table 3.6 on vizdoom-ns: DARL with windows S = 60..300",
            experiments: window_sweep("chapter3-vizdoom-window", &[60, 120, 180, 240, 300], vizdoom),
        },
        Preset {
            name: "chapter3-table3.3",
            description:
                "Table 3.3's four rows in one table (runs/chapter3-table3.3.md), 10 seeds each",
            experiments: vec![
                {
                    let mut c = base("chapter3-table3.3-cartpole", "cartpole-ns", &main);
                    c.seeds = 10;
                    c
                },
                lunarlander("chapter3-table3.3-lunarlander", &main),
                minigrid("chapter3-table3.3-minigrid", &main),
                vizdoom("chapter3-table3.3-vizdoom", &main),
            ],
        },
        Preset {
            name: "chapter3-table3.3-quick",
            description:
                "chapter3-table3.3 at quick budgets: cartpole-ns (1500 episodes), lunarlander-ns (600), the MiniGrid room (3000), vizdoom-basic-ns (1500), 3 seeds each",
            experiments: vec![
                {
                    let mut c = base("chapter3-table3.3-quick-cartpole", "cartpole-ns", &main);
                    c.seeds = 3;
                    c
                },
                lunarlander_quick("chapter3-table3.3-quick-lunarlander", &main),
                minigrid_quick("chapter3-table3.3-quick-minigrid", &main),
                vizdoom_quick("chapter3-table3.3-quick-vizdoom", &main),
            ],
        },
    ]
}

/// A LunarLander experiment at a budget that runs here in minutes: 600
/// episodes (only the change at 500 is reached and scored), 3 seeds.
fn lunarlander_quick(name: &str, methods: &[&str]) -> ExperimentConfig {
    let mut c = lunarlander(name, methods);
    c.episodes = 600;
    c.budget_cut = true;
    c.seeds = 3;
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::Registry;

    #[test]
    fn every_preset_checks_round_trips_and_unknown_lists_known() {
        let reg = Registry::builtin();
        let all = reg.presets();
        assert_eq!(all.len(), 50);
        for p in &all {
            assert!(!p.experiments.is_empty());
            for e in &p.experiments {
                reg.check(e)
                    .unwrap_or_else(|err| panic!("{}: {err}", p.name));
                let back = ExperimentConfig::from_toml(&e.to_toml().unwrap()).unwrap();
                assert_eq!(&back, e, "{}", p.name);
            }
        }
        let e = reg.preset("chapter3").unwrap_err().to_string();
        assert!(
            e.contains("chapter3-cartpole-ablation") && e.contains("darl-plus-small"),
            "{e}"
        );
    }

    #[test]
    fn lunarlander_ppo_is_table_32s_networks_with_the_sb3_scripts_values() {
        // scripts/sb3_lunarlander_ns.py runs SB3 with these values.
        let c = lunarlander_ppo().resolve().unwrap();
        assert_eq!(
            (c.n_envs, c.n_steps, c.batch_size, c.n_epochs),
            (4, 128, 64, 4)
        );
        assert_eq!(
            (c.learning_rate, c.gamma, c.gae_lambda, c.ent_coef),
            (5e-4, 0.999, 0.98, 0.01)
        );
        assert_eq!(
            (c.clip_range, c.clip_range_vf, c.vf_coef, c.max_grad_norm),
            (0.2, 0.0, 0.5, 0.5)
        );
        let thesis = nsrl_agents::ppo::PpoConfig::thesis();
        assert_eq!(c.net, thesis.net);
        assert!(!c.anneal_lr && c.target_kl == 0.0);
        let reg = Registry::builtin();
        for name in ["chapter3-lunarlander", "chapter3-lunarlander-ablation"] {
            let e = &reg.preset(name).unwrap().experiments[0];
            assert_eq!((e.episodes, e.seeds), (1500, 10), "{name}");
            assert_eq!(e.options("darl")["policy_window"].as_integer(), Some(300));
        }
    }

    #[test]
    fn minigrid_ppo_is_table_32s_networks_and_rollout() {
        let c = minigrid_ppo().resolve().unwrap();
        assert_eq!(c.net.hidden_sizes, vec![32, 32, 32]);
        assert_eq!((c.n_envs, c.n_steps, c.learning_rate), (1, 1024, 1e-3));
        let reg = Registry::builtin();
        for name in ["chapter3-minigrid", "chapter3-minigrid-ablation"] {
            let e = &reg.preset(name).unwrap().experiments[0];
            assert_eq!(
                (e.env.as_str(), e.episodes, e.seeds),
                ("minigrid-ns", 45_000, 10)
            );
            assert_eq!(e.options("darl")["policy_window"].as_integer(), Some(1000));
            assert_eq!(
                crate::thesis::table3_row(e),
                Some(crate::thesis::Table3Row::MiniGrid)
            );
        }
        let q = &reg.preset("chapter3-minigrid-quick").unwrap().experiments[0];
        assert_eq!((q.episodes, q.seeds), (3000, 3));
        assert_eq!(crate::thesis::table3_row(q), None);
    }

    #[test]
    fn vizdoom_ppo_is_table_32s_rollout_with_chapter_4s_pixel_settings() {
        let c = vizdoom_ppo().resolve().unwrap();
        assert_eq!((c.n_steps, c.reward_scale), (1024, 0.01));
        assert_eq!(c.net.encoder, nsrl_agents::policy::EncoderKind::Thesis);
        let reg = Registry::builtin();
        let e = &reg.preset("chapter3-vizdoom").unwrap().experiments[0];
        assert_eq!(
            (e.env.as_str(), e.episodes, e.seeds),
            ("vizdoom-ns", 7500, 10)
        );
        assert_eq!(e.options("darl")["policy_window"].as_integer(), Some(300));
        assert_eq!(
            crate::thesis::table3_row(e),
            Some(crate::thesis::Table3Row::ViZDoom)
        );
        let q = &reg.preset("chapter3-vizdoom-quick").unwrap().experiments[0];
        assert_eq!(
            (q.env.as_str(), q.episodes, q.seeds),
            ("vizdoom-basic-ns", 1500, 3)
        );
        assert!(!q.methods.iter().any(|m| m == "odcp"), "{:?}", q.methods);
        assert!(q.methods.iter().any(|m| m == "darl-plus"));
        assert_eq!(crate::thesis::table3_row(q), None);
    }
}
