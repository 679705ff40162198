//! `darl-plus`: nsrl's own detector on DARL's ideas, with DARL's adapter.
//!
//! DARL's detection reads environment change off the learner (its weight
//! updates) and the state marginal; both move when the *policy* changes, so
//! they fire while the agent is still learning and miss changes that do not
//! hurt the return (findings/darl-cartpole-study.md: F1 ≤ 0.39). An
//! environment change is a change of P(s′ | s, a); a policy change is not.
//! darl-plus therefore feeds every finished episode's transitions
//! `(s, a, s′)` to nsrl-detect's `dynamics-residual` detector: a one-step
//! linear dynamics model fitted on the agent's own transitions since the
//! last alarm, and a per-episode F-test of the new episode's residual
//! variance against the reference's, Bonferroni-corrected over the run, with
//! a minimum effect (q > 10) and an empirical null from leave-one-episode-out
//! residuals (the rule findings/dynamics-residual-study.md froze before its
//! held-out runs: F1 1.0 on the Table 3.1 stream and on noisy transitions,
//! no alarm on stationary controls). Discrete actions are encoded as ±1 for
//! two actions and one-hot otherwise. After an alarm no new change is
//! declared for `refractory_episodes` episodes (the detector itself needs
//! `min_transitions` from `min_episodes` new episodes before it tests again).
//!
//! Everything else (stored policies, the constrained gradient) is DARL's
//! adapter ([`super::darl::DarlAdapter`]).

use nsrl_detect::detectors::dynamics_residual::{DynamicsResidual, Transition};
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

/// darl-plus's detector.
pub struct ResidualDetector {
    det: DynamicsResidual,
    enc: Encoding,
    refractory: u64,
    blocked_until: u64,
}

impl ResidualDetector {
    /// A detector for the given observation and action spaces.
    pub fn new(
        o: &DarlPlusOptions,
        obs_space: &Space,
        act_space: &Space,
        seed: u64,
    ) -> Result<Self, ExperimentError> {
        let (enc, dim) = match act_space {
            Space::Discrete { n, .. } if *n == 2 => (Encoding::Sign, 1),
            Space::Discrete { n, .. } => (Encoding::OneHot(*n as usize), *n as usize),
            other => (Encoding::Raw, other.flat_dim()),
        };
        let mut cfg = o.detector.clone();
        cfg.action_dim = dim;
        cfg.state_dim = obs_space.flat_dim();
        let det = cfg
            .build(seed)
            .map_err(|e| ExperimentError::Invalid(format!("darl_plus.detector: {e}")))?;
        Ok(Self {
            det,
            enc,
            refractory: o.refractory_episodes,
            blocked_until: 0,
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
}

impl ChangeDetector for ResidualDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>, ExperimentError> {
        let mut out = None;
        for ep in ev.new_episodes {
            if ep.states.len() < 2 {
                continue;
            }
            let tr: Vec<Transition> = (0..ep.states.len() - 1)
                .map(|t| Transition {
                    s: ep.states[t].clone(),
                    a: self.encode(&ep.actions[t]),
                    s_next: ep.states[t + 1].clone(),
                })
                .collect();
            let d = self
                .det
                .update(&tr)
                .map_err(|e| ExperimentError::Invalid(format!("dynamics-residual: {e}")))?;
            if d.changed && ep.index + 1 >= self.blocked_until && out.is_none() {
                self.blocked_until = ep.index + 1 + self.refractory;
                out = Some(Declared {
                    p_value: d.p_value,
                    score: d.score,
                    extent: d.extent,
                });
            }
        }
        Ok(out)
    }
}
