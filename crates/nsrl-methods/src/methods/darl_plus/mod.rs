//! `darl-plus`: nsrl's own detector on DARL's ideas, with DARL's adapter.
//!
//! DARL's detection reads environment change off the learner (its weight
//! updates) and the state marginal; both move when the *policy* changes, so
//! they fire while the agent is still learning and miss changes that do not
//! hurt the return (findings/darl-cartpole-study.md: F1 ≤ 0.39). An
//! environment change is a change of P(s′ | s, a); a policy change is not.
//! darl-plus therefore tests every finished episode's transitions
//! `(s, a, s′)` against a one-step dynamics model fitted on the agent's own
//! transitions since the last declared change
//! (findings/dynamics-residual-study.md), with nsrl-detect's
//! [`LinearModel`] (least squares of s′ − s on (s, a, 1), or with
//! second-order terms; discrete actions as ±1 for two actions, one-hot
//! otherwise).
//!
//! **The per-episode test** is nsrl-detect's `dynamics-residual` f-test
//! rule: q_d = (mse_d + f_d)/(σ̂²_d + f_d) per state dimension, log₁₀ q the
//! max over d; an episode is *anomalous* when its F-test p-value is below
//! α / N (Bonferroni over a run of N episodes and over dimensions), q exceeds
//! a minimum effect (`min_q`), and log₁₀ q exceeds every reference episode's
//! leave-one-episode-out log₁₀ q (an empirical null).
//!
//! **What makes it robust: confirmation.** On noise-free dynamics the
//! residual is model misfit, not noise; it drifts as the policy visits new
//! states, and a single anomalous episode is then often the policy, not the
//! world (on the Table 3.1 stream the single-episode rule raised 3 false
//! alarms in one run, at log₁₀ q ≈ 1–2 against 5.6–6.9 at the changes). An
//! environment change persists: every later episode runs under the new
//! dynamics. So an anomalous episode is held out of the reference and the
//! change is declared only when the next `confirm − 1` episodes are
//! anomalous against the same reference too; if one is not, the held-out
//! episodes were ordinary and join the reference. Under the empirical null a
//! stationary episode beats the reference's worst leave-one-out episode with
//! probability about 1/(n + 1) for n reference episodes, so `confirm`
//! consecutive ones have about 1/(n + 1)^confirm; a real change costs
//! `confirm − 1` episodes of delay (3 by default). After a declared change
//! the reference restarts from the confirming episodes, and no new change is
//! declared for `refractory_episodes` episodes (50): the agent relearns for
//! tens of episodes after a change, its states move while the fresh
//! reference is still small, and the first 3-seed run of the frozen rule
//! (refractory 25) raised its false alarms 26–60 episodes after a change
//! (and one at 1271). Two real changes less than 50 episodes apart would be
//! merged into one; the presets' closest are 150 apart.
//!
//! **And a margin over the empirical null.** An anomalous episode must beat
//! the reference's worst leave-one-out episode by `null_margin` in log₁₀ q
//! (0.9, nearly tenfold). In a study of PPO streams (`study.rs`, seeds 0–1,
//! before the 5-seed runs), episodes that passed the plain null without a
//! change beat it by at most 0.72 on the Table 3.1 stream, while true changes
//! beat it by 4.3–5.5 there and by 1.07–2.1 under velocity noise σ = 0.05;
//! 0.9 sits between the two. It was fixed before the runs reported in the
//! issue's closing note; seeds 2–4 of those are held out.
//!
//! Everything else (stored policies, the constrained gradient) is DARL's
//! adapter ([`super::darl::DarlAdapter`]), by default **without the norm
//! constraint of Eq. 3.12** (`[darl_plus] norm_constraint = false`): the
//! direction constraints hᵀg_k ≥ d_k^(m)‖g_k‖ (Eq. 3.11) stay. Right after
//! a change d_k^(c) ≈ 1, so Eq. 3.12 pins the update to the stored policy's
//! own gradient; with it, darl-plus earned 1.9 % less than PPO on
//! `chapter3-cartpole`, without it 9.5 % more (5 seeds each; this choice was
//! made after seeing those runs, so the frequency and noise presets below are
//! the check on other streams).
//!
//! **Results** (this 2-core machine, thesis budget of 1500 episodes, Table
//! 3.2 PPO, tolerance 25 episodes; `nsrl run --preset …`):
//!
//! | stream | seeds | F1 | false alarms / run | mean delay |
//! |---|---|---|---|---|
//! | `chapter3-cartpole` (Table 3.1) | 5 | 0.96 | 0.2 | 3.8 |
//! | the same, refractory 25 (the rule frozen before any 5-seed run) | 5 | 0.92 | 0.4 | 3.8 |
//! | `chapter3-frequency` 3 / 5 / 10 change points | 3 | 0.93 / 0.96 / 0.97 | 0.3 / 0.3 / 0.7 | 4.0 / 4.0 / 3.7 |
//! | `darl-plus-noise` σ = 0.01 / 0.05 | 3 | 1.00 / 1.00 | 0 / 0 | 3.8 / 4.0 |
//! | `darl-plus-stationary` σ = 0 / 0.05 | 3 | – | 0 / 0 | – |
//!
//! The detection rows above used the full DARL adapter (Eq. 3.11 + 3.12);
//! with it the cumulative reward against PPO was −1.9 % on
//! `chapter3-cartpole` (intervals overlap), +1.2 % / −9.8 % under noise
//! σ = 0.01 / 0.05 and −22 % / −30 % with 5 / 10 change points (each stored
//! policy adds constraints). With the default direction-only adapter on
//! `chapter3-cartpole` (5 seeds): F1 1.00, no false alarm, delay 3.8, and
//! cumulative reward +9.5 % over PPO (470 k ± 60 k against 429 k ± 48 k;
//! mean return after the first change 272 against 232). On the other
//! streams (3 seeds each, same seeds as PPO's): F1 1.00 and no false alarm
//! with 3, 5 and 10 change points and under noise σ = 0.01 and 0.05;
//! cumulative reward against PPO +16 % (3 change points), −14 % (5),
//! −21 % (10), +12 % (σ 0.01), −5 % (σ 0.05): with frequent changes even
//! the direction constraints of the stored policies cost more than they
//! give. On the smaller
//! changes of `darl-plus-small` (2 seeds): pole length 0.5 → 0.7 → 0.4 F1
//! 1.00 with no false alarm; gravity ±25 % F1 0 (both changes missed) at no
//! cost: the agent kept a return of 500 throughout, exactly as PPO, while
//! adapting at the true change points (`darl-plus-oracle`) lost 11.8 %.

use nsrl_detect::detectors::dynamics_residual::{DynamicsModel, LinearModel, Transition};
use nsrl_envs::Space;

use super::{ChangeDetector, Declared, Evidence};
use crate::experiment::config::DarlPlusOptions;
use crate::experiment::ExperimentError;

/// How actions are turned into model inputs.
#[derive(Debug, Clone, Copy)]
enum Encoding {
    /// Two discrete actions: index 0/1 → −1/+1.
    Sign,
    /// n discrete actions: one-hot.
    OneHot(usize),
    /// Continuous: as stored.
    Raw,
}

/// The test of one episode against the reference.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeTest {
    /// Whether the episode fails the test.
    pub anomalous: bool,
    /// log₁₀ q.
    pub log_q: f64,
    /// Bonferroni-adjusted p-value.
    pub p_value: f64,
    /// The empirical null: largest leave-one-out log₁₀ q of the reference.
    pub null_max: f64,
}

/// darl-plus's detector.
pub struct ResidualDetector {
    opts: DarlPlusOptions,
    model: LinearModel,
    enc: Encoding,
    pending: Vec<(Vec<Transition>, EpisodeTest)>,
    blocked_until: u64,
    /// Every episode's test, when tracing is on (studies).
    pub trace: Option<Vec<(u64, EpisodeTest)>>,
}

impl ResidualDetector {
    /// A detector for the given observation and action spaces.
    pub fn new(
        o: &DarlPlusOptions,
        obs_space: &Space,
        act_space: &Space,
        _seed: u64,
    ) -> Result<Self, ExperimentError> {
        o.detector
            .check()
            .map_err(|e| ExperimentError::Invalid(format!("darl_plus.detector: {e}")))?;
        let (enc, dim) = match act_space {
            Space::Discrete { n, .. } if *n == 2 => (Encoding::Sign, 1),
            Space::Discrete { n, .. } => (Encoding::OneHot(*n as usize), *n as usize),
            other => (Encoding::Raw, other.flat_dim()),
        };
        let sd = obs_space.flat_dim();
        let model = LinearModel::new(
            sd,
            dim,
            o.detector.features,
            o.detector.target,
            o.detector.ridge,
        );
        Ok(Self {
            opts: o.clone(),
            model,
            enc,
            pending: Vec::new(),
            blocked_until: 0,
            trace: None,
        })
    }

    fn encode(&self, a: &[f64]) -> Vec<f64> {
        match self.enc {
            Encoding::Sign => vec![if a[0] > 0.5 { 1.0 } else { -1.0 }],
            Encoding::OneHot(n) => {
                let mut v = vec![0.0; n];
                let i = (a[0].round().max(0.0) as usize).min(n - 1);
                v[i] = 1.0;
                v
            }
            Encoding::Raw => a.to_vec(),
        }
    }

    /// The f-test rule of nsrl-detect's `dynamics-residual` on one episode;
    /// `None` while the reference is too small.
    fn test(&self, episode: &[Transition]) -> Option<EpisodeTest> {
        let c = &self.opts.detector;
        let sc = c.score_episode(&self.model, episode)?;
        if !sc.f_defined {
            return None;
        }
        let (log_q, p) = (sc.log_q, sc.p);
        let mut anomalous = p < c.alpha / c.bonferroni_n as f64 && log_q > c.min_q.log10();
        let mut null_max = f64::NEG_INFINITY;
        if c.empirical_null {
            null_max = sc.null_max(&self.model);
            anomalous = anomalous && log_q > null_max + self.opts.null_margin;
        }
        Some(EpisodeTest {
            anomalous,
            log_q,
            p_value: (p * c.bonferroni_n as f64).min(1.0),
            null_max,
        })
    }

    fn add(&mut self, episode: &[Transition]) {
        self.model.add_episode(episode);
        let max = self.opts.detector.max_reference_episodes;
        if max > 0 {
            while self.model.episodes() > max {
                self.model.remove_oldest();
            }
        }
    }

    /// Feeds one episode (index `index`); `Some` when a change is declared.
    fn feed(&mut self, index: u64, episode: Vec<Transition>) -> Option<Declared> {
        let t = self.test(&episode);
        if let (Some(tr), Some(t)) = (self.trace.as_mut(), t) {
            tr.push((index, t));
        }
        match t {
            Some(t) if t.anomalous => {
                self.pending.push((episode, t));
                if self.pending.len() >= self.opts.confirm {
                    let first = self.pending[0].1;
                    self.model.clear();
                    for (ep, _) in std::mem::take(&mut self.pending) {
                        self.add(&ep);
                    }
                    if index + 1 >= self.blocked_until {
                        self.blocked_until = index + 1 + self.opts.refractory_episodes;
                        return Some(Declared {
                            p_value: Some(first.p_value),
                            score: Some(first.log_q),
                            extent: Some(first.log_q),
                        });
                    }
                }
                None
            }
            _ => {
                for (ep, _) in std::mem::take(&mut self.pending) {
                    self.add(&ep);
                }
                self.add(&episode);
                None
            }
        }
    }
}

impl ChangeDetector for ResidualDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>, ExperimentError> {
        let mut out = None;
        for ep in ev.new_episodes {
            if ep.states.len() < 2 {
                continue;
            }
            let sd = self.model.output_dim();
            if ep.states[0].len() != sd {
                return Err(ExperimentError::Invalid(format!(
                    "darl-plus: states have {} values, the model expects {sd}",
                    ep.states[0].len()
                )));
            }
            let tr: Vec<Transition> = (0..ep.states.len() - 1)
                .map(|t| Transition {
                    s: ep.states[t].clone(),
                    a: self.encode(&ep.actions[t]),
                    s_next: ep.states[t + 1].clone(),
                })
                .collect();
            if let Some(d) = self.feed(ep.index, tr) {
                out.get_or_insert(d);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::episodes::EpisodeRecord;

    /// A 1-d linear system s' = s + 0.1·a·g, g = 1 then 3 from episode 30;
    /// the actions cycle deterministically, plus a tiny deterministic wobble.
    fn episode(i: u64) -> EpisodeRecord {
        let g = if i >= 30 { 3.0 } else { 1.0 };
        let mut s = 0.0f64;
        let (mut states, mut actions) = (Vec::new(), Vec::new());
        for t in 0..60u64 {
            let a = ((t * 7 + i * 3) % 5 > 1) as u8 as f64;
            states.push(vec![s]);
            actions.push(vec![a]);
            let wobble = 1e-3 * (((t * 13 + i * 17) % 11) as f64 - 5.0);
            s += 0.1 * (2.0 * a - 1.0) * g + wobble;
        }
        EpisodeRecord {
            index: i,
            ret: 60.0,
            length: 60,
            stage: 0,
            env_step: 0,
            states,
            actions,
        }
    }

    fn alarms(confirm: usize) -> Vec<u64> {
        let o = DarlPlusOptions {
            confirm,
            ..DarlPlusOptions::default()
        };
        let mut d = ResidualDetector::new(
            &o,
            &Space::box_uniform(-1.0, 1.0, vec![1]),
            &Space::discrete(2),
            0,
        )
        .unwrap();
        let mut out = Vec::new();
        for i in 0..60 {
            let e = [episode(i)];
            let ev = Evidence {
                update: i,
                episodes_done: i + 1,
                env_step: 0,
                d_c: 1.0,
                new_episodes: &e,
            };
            if d.observe(&ev).unwrap().is_some() {
                out.push(i + 1);
            }
        }
        out
    }

    #[test]
    fn a_persistent_change_is_declared_after_confirmation() {
        // Episode 30 is the first changed one: with confirm = 3 the change is
        // declared when episode 32 ends (33 episodes done); with confirm = 1
        // at once (31 done). Nothing else alarms.
        assert_eq!(alarms(3), vec![33]);
        assert_eq!(alarms(1), vec![31]);
    }
}
