//! `ppo`: plain PPO, no detection, no adaptation — the baseline every
//! method must beat. The learner's hyperparameters are the experiment's
//! `[ppo]` section (Table 3.2 by default); it has no options of its own.

use nsrl_agents::learner::Learner;

use crate::error::Result;
use crate::gradient::{Adapter, GradientMethodDef, NoAdapter, NoOptions};
use crate::method::{OracleMode, RunContext};

/// The `ppo` method.
pub struct Ppo;

impl GradientMethodDef for Ppo {
    type Options = NoOptions;
    fn name(&self) -> &'static str {
        "ppo"
    }
    fn summary(&self) -> &'static str {
        "plain PPO, no detection, no adaptation"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Never
    }
    fn adapter(
        &self,
        _: &NoOptions,
        _: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(NoAdapter))
    }
    fn est_run_s(&self) -> f64 {
        12.0
    }
}
