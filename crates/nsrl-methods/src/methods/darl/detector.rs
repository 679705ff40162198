//! DARL's detector (thesis §3.3, Fig. 3.8): policy detection (d_c of each
//! update in a kσ window) joined with episodic detection (MMD on the
//! states of the last w episodes against the w before) within a few
//! updates, then a refractory period.

use nsrl_detect::detectors::mmd::{EpisodicMmd, EpisodicMmdConfig};
use nsrl_detect::detectors::policy_distance::{PolicyDistance, PolicyDistanceConfig};

use super::DarlOptions;
use crate::error::Result;
use crate::gradient::{det_err, ChangeDetector, Evidence};
use crate::method::Declared;

/// Which of DARL's detection rules is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Policy and episodic alarms within `joint_within_updates` (DARL).
    Joint,
    /// Policy alarms alone (Table 3.4 ablation).
    PolicyOnly,
    /// Episodic alarms alone (Table 3.4 ablation).
    EpisodicOnly,
}

/// DARL's decision rule on the two detectors' alarms (Fig. 3.8), apart
/// from the detectors so it can be tested on hand-made alarm sequences.
///
/// An alarm is remembered for `within` updates. In [`Mode::Joint`] a change
/// is declared when a policy alarm and an episodic alarm are both
/// remembered; in the ablations, at any alarm of the one detector used. A
/// declaration consumes the alarms, and none is made while fewer than
/// `refractory` episodes have finished since the last one (the alarms are
/// still consumed then).
#[derive(Debug, Clone)]
pub struct JointRule {
    mode: Mode,
    within: u64,
    refractory: u64,
    last_policy: Option<(u64, f64)>,
    last_mmd: Option<(u64, Option<f64>, Option<f64>)>,
    blocked_until: u64,
}

impl JointRule {
    /// A rule with the given window (updates) and refractory period (episodes).
    pub fn new(mode: Mode, within: u64, refractory: u64) -> Self {
        Self {
            mode,
            within,
            refractory,
            last_policy: None,
            last_mmd: None,
            blocked_until: 0,
        }
    }

    /// Records a policy alarm at `update` with its d_c.
    pub fn policy_alarm(&mut self, update: u64, d_c: f64) {
        self.last_policy = Some((update, d_c));
    }

    /// Records an episodic alarm at `update` with its p-value and statistic.
    pub fn episodic_alarm(&mut self, update: u64, p_value: Option<f64>, score: Option<f64>) {
        self.last_mmd = Some((update, p_value, score));
    }

    /// The decision at the end of `update`, with `episodes_done` episodes
    /// finished.
    pub fn decide(&mut self, update: u64, episodes_done: u64) -> Option<Declared> {
        // Forget alarms too old to be joined.
        let fresh = |u: u64| update.saturating_sub(u) <= self.within;
        if self.last_policy.is_some_and(|(u, _)| !fresh(u)) {
            self.last_policy = None;
        }
        if self.last_mmd.is_some_and(|(u, _, _)| !fresh(u)) {
            self.last_mmd = None;
        }
        let decl = match self.mode {
            Mode::Joint => match (self.last_policy, self.last_mmd) {
                (Some((_, dc)), Some((_, p, s))) => Some(Declared {
                    p_value: p,
                    score: s,
                    extent: Some(dc),
                }),
                _ => None,
            },
            Mode::PolicyOnly => self.last_policy.map(|(_, dc)| Declared {
                p_value: None,
                score: Some(dc),
                extent: Some(dc),
            }),
            Mode::EpisodicOnly => self.last_mmd.map(|(_, p, s)| Declared {
                p_value: p,
                score: s,
                extent: s,
            }),
        };
        decl?;
        self.last_policy = None;
        self.last_mmd = None;
        if episodes_done < self.blocked_until {
            return None;
        }
        self.blocked_until = episodes_done + self.refractory;
        decl
    }
}

/// DARL's detector: the `policy-distance` and episodic `mmd` detectors of
/// nsrl-detect and the [`JointRule`].
pub struct DarlDetector {
    mode: Mode,
    policy: PolicyDistance,
    mmd: EpisodicMmd,
    rule: JointRule,
}

impl DarlDetector {
    /// A detector with the experiment's DARL options.
    pub fn new(o: &DarlOptions, mode: Mode, seed: u64) -> Result<Self> {
        let policy = PolicyDistanceConfig {
            window: o.policy_window,
            k: o.policy_k,
        }
        .build(seed)
        .map_err(det_err)?;
        let mmd = EpisodicMmdConfig {
            window: o.mmd_episodes,
            max_per_side: o.mmd_max_states,
            permutations: o.mmd_permutations,
            alpha: o.mmd_alpha,
            ..EpisodicMmdConfig::default()
        }
        .build(seed)
        .map_err(det_err)?;
        Ok(Self {
            mode,
            policy,
            mmd,
            rule: JointRule::new(mode, o.joint_within_updates, o.refractory_episodes),
        })
    }
}

impl ChangeDetector for DarlDetector {
    fn observe(&mut self, ev: &Evidence<'_>) -> Result<Option<Declared>> {
        if self.mode != Mode::EpisodicOnly && self.policy.update(ev.d_c).changed {
            self.rule.policy_alarm(ev.update, ev.d_c);
        }
        if self.mode != Mode::PolicyOnly {
            for ep in ev.new_episodes {
                if ep.states.is_empty() {
                    continue;
                }
                let d = self.mmd.update(&ep.states).map_err(det_err)?;
                if d.changed {
                    self.rule.episodic_alarm(ev.update, d.p_value, d.score);
                }
            }
        }
        Ok(self.rule.decide(ev.update, ev.episodes_done))
    }
}
