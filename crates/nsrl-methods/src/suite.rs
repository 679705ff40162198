//! The robustness suite: non-stationary schedules nobody tuned to, drawn
//! from a documented distribution, split by schedule seed into a **dev**
//! part (for choosing designs and thresholds) and a **held-out** part (only
//! ever reported), with each change's size on the states a balancing policy
//! visits (issue 18).
//!
//! # The CartPole distribution ([`cartpole_schedule`])
//!
//! From schedule seed `s` (ChaCha8):
//! * with probability 0.15 the schedule is stationary (no change, the
//!   default parameters); otherwise 1–6 changes (uniform);
//! * one or two of `gravity`, `masscart`, `masspole`, `length`,
//!   `force_mag` change (uniform), each stage setting all of them;
//! * the stage after a change returns to an earlier world (one other than
//!   the current) with probability 0.4 where there is one, else it is a new
//!   world: each changing parameter × a factor log-uniform in [1/3, 3] of
//!   its default (9.8, 1.0, 0.1, 0.5, 10);
//! * change points uniform over episodes [100, `SUITE_EPISODES` − 100],
//!   at least 60 episodes apart;
//! * velocity noise σ = 0 with probability 0.5, else uniform in [0, 0.05].
//!
//! Dev schedules are seeds 1000.., held-out 2000..; the runs of a dev
//! schedule use seeds 0..3, of a held-out one 100..103 (neither the seeds
//! darl-plus's thresholds were chosen on, 0–1 of `chapter3-cartpole`).
//!
//! # Change size ([`change_sizes`])
//!
//! How far the true dynamics moved where the agent goes: the states of
//! five episodes of a fixed balancing controller (a = 1 when
//! θ + 0.5 θ̇ + 0.05 x + 0.1 ẋ > 0, a stand-in for a trained policy's
//! states, which balance the pole) under the parameters before the change;
//! at each, the one-step change of the velocities (ẋ, θ̇) under the old and
//! the new parameters (noise-free); the size is ‖Δ_new − Δ_old‖ / ‖Δ_old‖
//! over all of them (Frobenius norms). Only the velocities: CartPole's
//! Euler step moves x and θ by τ·(old velocity), which no parameter
//! changes, so counting them would only dilute the size. 0 means the
//! change does not exist on those states; 1 means it changes the
//! accelerations by as much as they are.

use nsrl_envs::classic::CartPole;
use nsrl_envs::schedule::{Schedule, Stage};
use nsrl_envs::{Action, Env};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::ExperimentConfig;
use crate::error::{ExperimentError, Result};
use crate::presets::Preset;

/// Episodes per suite run.
pub const SUITE_EPISODES: u64 = 900;

/// The CartPole parameters that may change, with their defaults.
const PARAMS: [(&str, f64); 5] = [
    ("gravity", 9.8),
    ("masscart", 1.0),
    ("masspole", 0.1),
    ("length", 0.5),
    ("force_mag", 10.0),
];

/// A part of the suite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// For tuning.
    Dev,
    /// Only ever reported.
    HeldOut,
}

impl Part {
    /// `dev` or `held-out`.
    pub fn name(self) -> &'static str {
        match self {
            Part::Dev => "dev",
            Part::HeldOut => "held-out",
        }
    }
    /// This part's schedule seeds.
    pub fn schedule_seeds(self) -> std::ops::Range<u64> {
        match self {
            Part::Dev => 1000..1010,
            Part::HeldOut => 2000..2020,
        }
    }
    /// The first seed of the runs of this part's schedules.
    pub fn first_run_seed(self) -> u64 {
        match self {
            Part::Dev => 0,
            Part::HeldOut => 100,
        }
    }
}

/// One drawn schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct Drawn {
    /// The stages and change points (`None`: stationary).
    pub schedule: Option<Schedule>,
    /// Each stage's world (stages of one world have equal parameters).
    pub worlds: Vec<usize>,
    /// σ of the velocity noise.
    pub velocity_noise: f64,
}

/// Draws the CartPole schedule of `seed` (module doc).
pub fn cartpole_schedule(seed: u64) -> Drawn {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let stationary = rng.random_bool(0.15);
    let changes = if stationary {
        0
    } else {
        rng.random_range(1..=6usize)
    };
    let n_params = rng.random_range(1..=2usize);
    let mut names: Vec<usize> = (0..PARAMS.len()).collect();
    for i in 0..n_params {
        let j = rng.random_range(i..names.len());
        names.swap(i, j);
    }
    names.truncate(n_params);
    names.sort_unstable();
    let default_world: Vec<f64> = names.iter().map(|&k| PARAMS[k].1).collect();
    let mut worlds_params = vec![default_world];
    let mut worlds = vec![0usize];
    for _ in 0..changes {
        let now = *worlds.last().unwrap_or(&0);
        let others: Vec<usize> = (0..worlds_params.len()).filter(|&w| w != now).collect();
        let w = if !others.is_empty() && rng.random_bool(0.4) {
            others[rng.random_range(0..others.len())]
        } else {
            let p = names
                .iter()
                .map(|&k| PARAMS[k].1 * (rng.random_range(-1.0..1.0f64) * 3f64.ln()).exp())
                .collect();
            worlds_params.push(p);
            worlds_params.len() - 1
        };
        worlds.push(w);
    }
    let lo = 100;
    let hi = SUITE_EPISODES - 100;
    let points = loop {
        let mut c: Vec<u64> = (0..changes).map(|_| rng.random_range(lo..=hi)).collect();
        c.sort_unstable();
        if c.windows(2).all(|p| p[1] >= p[0] + 60) {
            break c;
        }
    };
    let velocity_noise = if rng.random_bool(0.5) {
        0.0
    } else {
        rng.random_range(0.0..0.05)
    };
    let schedule = (changes > 0).then(|| {
        let stages = worlds
            .iter()
            .map(|&w| {
                let pairs: Vec<(&str, f64)> = names
                    .iter()
                    .zip(&worlds_params[w])
                    .map(|(&k, &v)| (PARAMS[k].0, v))
                    .collect();
                Stage::new(&pairs)
            })
            .collect();
        Schedule::episodes(stages, points, Some(SUITE_EPISODES))
    });
    Drawn {
        schedule,
        worlds,
        velocity_noise,
    }
}

/// The experiments of one part of `robustness-cartpole`: one per schedule,
/// `methods` × 3 seeds, [`SUITE_EPISODES`] episodes.
pub fn robustness_cartpole(part: Part, methods: &[&str]) -> Vec<ExperimentConfig> {
    part.schedule_seeds()
        .map(|seed| {
            let d = cartpole_schedule(seed);
            let mut c = ExperimentConfig::new(
                &format!("robustness-cartpole-{}-{seed}", part.name()),
                "cartpole",
                SUITE_EPISODES,
                3,
                methods,
            );
            c.first_seed = part.first_run_seed();
            c.velocity_noise = d.velocity_noise;
            c.env_overrides.schedule = d.schedule;
            c
        })
        .collect()
}

/// The suite's presets.
pub fn presets() -> Vec<Preset> {
    let methods = ["ppo", "darl-plus", "darl-plus-oracle"];
    vec![
        Preset {
            name: "robustness-cartpole",
            description: "held-out part: 20 drawn CartPole schedules (1-6 changes, recurring worlds, noise), 3 seeds",
            experiments: robustness_cartpole(Part::HeldOut, &methods),
        },
        Preset {
            name: "robustness-cartpole-dev",
            description: "dev part (for tuning): 10 drawn CartPole schedules, 3 seeds",
            experiments: robustness_cartpole(Part::Dev, &methods),
        },
    ]
}

/// The balancing controller of the module doc.
fn balance(s: &[f64; 4]) -> i64 {
    i64::from(s[2] + 0.5 * s[3] + 0.05 * s[0] + 0.1 * s[1] > 0.0)
}

/// Each change's size (module doc) for `schedule` on CartPole.
pub fn change_sizes(schedule: &Schedule) -> Result<Vec<f64>> {
    let env_err = ExperimentError::Env;
    let set = |env: &mut CartPole, st: &Stage| -> Result<()> {
        for (n, v) in &st.params {
            env.set_param(n, *v).map_err(env_err)?;
        }
        Ok(())
    };
    let mut sizes = Vec::new();
    for k in 1..schedule.stages.len() {
        let (old, new) = (&schedule.stages[k - 1], &schedule.stages[k]);
        let mut env = CartPole::new(0);
        set(&mut env, old)?;
        let mut states = Vec::new();
        for ep in 0..5 {
            env.reset(Some(ep)).map_err(env_err)?;
            for _ in 0..500 {
                let s = env.state();
                let a = balance(&s);
                states.push((s, a));
                let st = env.step(&Action::Discrete(a)).map_err(env_err)?;
                if st.terminated {
                    break;
                }
            }
        }
        let (mut num, mut den) = (0.0, 0.0);
        for (s, a) in &states {
            let mut delta = |st: &Stage| -> Result<[f64; 2]> {
                set(&mut env, st)?;
                env.set_state(s).map_err(env_err)?;
                env.step(&Action::Discrete(*a)).map_err(env_err)?;
                let n = env.state();
                Ok([1, 3].map(|i| n[i] - s[i]))
            };
            let (d_old, d_new) = (delta(old)?, delta(new)?);
            num += (0..2).map(|i| (d_new[i] - d_old[i]).powi(2)).sum::<f64>();
            den += d_old.iter().map(|o| o * o).sum::<f64>();
        }
        sizes.push(if den > 0.0 { (num / den).sqrt() } else { 0.0 });
    }
    Ok(sizes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_draws_follow_the_documented_distribution() {
        let draws: Vec<Drawn> = (0..400).map(cartpole_schedule).collect();
        let stationary = draws.iter().filter(|d| d.schedule.is_none()).count();
        // 15 % stationary: 60 of 400 expected, binomial sd 7.1.
        assert!((35..=85).contains(&stationary), "{stationary}");
        let mut recurring = 0;
        for d in &draws {
            if let Some(s) = &d.schedule {
                s.check().unwrap();
                let n = s.change_points.len();
                assert!((1..=6).contains(&n));
                assert!(s.change_points[0] >= 100 && *s.change_points.last().unwrap() <= 800);
                assert!(s.change_points.windows(2).all(|w| w[1] >= w[0] + 60));
                for (k, st) in s.stages.iter().enumerate() {
                    assert!((1..=2).contains(&st.params.len()));
                    // A stage equals an earlier one exactly when it is the same world.
                    for j in 0..k {
                        assert_eq!(st == &s.stages[j], d.worlds[j] == d.worlds[k]);
                    }
                    if k > 0 {
                        assert_ne!(d.worlds[k], d.worlds[k - 1]);
                    }
                }
                recurring +=
                    usize::from((1..d.worlds.len()).any(|k| d.worlds[..k].contains(&d.worlds[k])));
            }
            assert!((0.0..0.05).contains(&d.velocity_noise));
        }
        assert!(recurring > 50, "{recurring}");
        // The parts do not share a schedule.
        let dev = robustness_cartpole(Part::Dev, &["ppo"]);
        let held = robustness_cartpole(Part::HeldOut, &["ppo"]);
        assert_eq!((dev.len(), held.len()), (10, 20));
        assert!(dev.iter().all(|d| held
            .iter()
            .all(|h| h.env_overrides != d.env_overrides || h.env_overrides.schedule.is_none())));
        assert_eq!(held[0].first_seed, 100);
    }

    #[test]
    fn change_sizes_are_zero_for_no_change_and_match_table_3_1() {
        let same = Schedule::episodes(
            vec![
                Stage::new(&[("gravity", 9.8)]),
                Stage::new(&[("gravity", 9.8)]),
            ],
            vec![100],
            None,
        );
        assert_eq!(change_sizes(&same).unwrap(), vec![0.0]);
        // Hand calculation: near upright the accelerations are dominated by
        // the push, ẍ ≈ F/M and θ̈ ≈ −F/(M l (4/3 − m/M)), both ∝ F, so
        // force 10 → 11 moves them by about 10 %; a larger push is a larger
        // change, and a factor up or down is of the same order.
        let force = |f: f64| {
            let s = Schedule::episodes(
                vec![
                    Stage::new(&[("force_mag", 10.0)]),
                    Stage::new(&[("force_mag", f)]),
                ],
                vec![100],
                None,
            );
            change_sizes(&s).unwrap()[0]
        };
        let (small, large, down) = (force(11.0), force(30.0), force(10.0 / 3.0));
        assert!((0.08..0.12).contains(&small), "{small}");
        assert!(small < large, "{small} {large}");
        assert!(large / down < 10.0 && down / large < 10.0, "{large} {down}");
        // Table 3.1: its second change leaves a world whose heavy pole
        // barely moves the cart (pole mass 10) for a light pole pushed
        // three times as hard, far larger than its first.
        let t31 = nsrl_envs::registry::preset_schedule("cartpole-ns").unwrap();
        let s = change_sizes(&t31).unwrap();
        assert!(s.len() == 2 && s[0] > 0.3 && s[1] > 3.0 * s[0], "{s:?}");
    }
}
