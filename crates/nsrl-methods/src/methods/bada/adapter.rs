//! BADA's adaptation (Eq. 4.9): on a change, repel the BGPG learner from
//! the behaviour before it.

use std::collections::BTreeMap;

use nsrl_agents::bgpg::Repulsion;
use nsrl_agents::hook::UpdateHook;
use nsrl_agents::learner::Learner;

use crate::error::{ExperimentError, Result};
use crate::gradient::{learner_err, Adapter, ChangeContext};

/// Sets P_pre = P_{c−1} and δ on the learner at each change.
#[derive(Debug, Default)]
pub struct BadaAdapter {
    delta: Option<f64>,
    changes: u64,
    /// δ of the latest change, in millionths (for `run.json`'s counters).
    last_delta_micro: u64,
    no_previous: u64,
}

impl BadaAdapter {
    /// An adapter with a fixed δ, or `None` for the measured W(P_{c−1}, P_c).
    pub fn new(delta: Option<f64>) -> Self {
        Self {
            delta,
            ..Self::default()
        }
    }
}

impl UpdateHook for BadaAdapter {}

impl Adapter for BadaAdapter {
    fn on_change(&mut self, learner: &mut dyn Learner, _: &ChangeContext<'_>) -> Result<()> {
        let fixed = self.delta;
        let bg = learner.behaviour_guided().ok_or_else(|| {
            ExperimentError::Invalid("bada needs a behaviour-guided learner (bgpg)".into())
        })?;
        self.changes += 1;
        let (Some(pre), Some(cur)) = (bg.previous_batch(), bg.current_batch()) else {
            // A change declared after the first update: no P_{c−1} yet.
            self.no_previous += 1;
            return Ok(());
        };
        let pre = pre.to_vec();
        let delta = match fixed {
            Some(d) => d,
            None => bg.distance(&pre, cur).map_err(learner_err)?,
        };
        self.last_delta_micro = (delta * 1e6).round().max(0.0) as u64;
        bg.set_repulsion(Some(Repulsion {
            features: pre,
            delta,
        }));
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::from([
            ("changes".to_string(), self.changes),
            ("last_delta_micro".to_string(), self.last_delta_micro),
            (
                "changes_without_previous_batch".to_string(),
                self.no_previous,
            ),
        ])
    }
}
