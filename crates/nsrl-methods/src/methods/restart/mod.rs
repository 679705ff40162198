//! `restart-oracle`: a fresh network (and optimizer) at each true change
//! point — the "forget everything" reference of Table 3.4. Only as
//! `restart-oracle`: it has no detector of its own.

use std::collections::BTreeMap;

use nsrl_agents::hook::UpdateHook;
use nsrl_agents::learner::Learner;

use crate::error::Result;
use crate::gradient::{Adapter, ChangeContext, GradientMethodDef, NoOptions};
use crate::method::{OracleMode, RunContext};

/// Restart: a fresh network at each change (also ODCP's adapter).
#[derive(Debug, Default)]
pub struct RestartAdapter {
    changes: u64,
}

impl UpdateHook for RestartAdapter {}

impl Adapter for RestartAdapter {
    fn on_change(&mut self, learner: &mut dyn Learner, _: &ChangeContext<'_>) -> Result<()> {
        learner.reinit();
        self.changes += 1;
        Ok(())
    }

    fn counters(&self) -> BTreeMap<String, u64> {
        BTreeMap::from([("changes".to_string(), self.changes)])
    }
}

/// The `restart` method (run as `restart-oracle`).
pub struct Restart;

impl GradientMethodDef for Restart {
    type Options = NoOptions;
    fn name(&self) -> &'static str {
        "restart"
    }
    fn summary(&self) -> &'static str {
        "restart at each detected change (run as restart-oracle)"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Only
    }
    fn adapter(
        &self,
        _: &NoOptions,
        _: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(RestartAdapter::default()))
    }
    fn est_run_s(&self) -> f64 {
        12.0
    }
}
