//! `trpo`: plain TRPO ([`nsrl_agents::trpo`], sb3-contrib's algorithm), no
//! detection, no adaptation — the second learner baseline of the thesis's
//! Chapter 4 (BADA, §4.4: "PPO and TRPO without detection and
//! adaptation").
//!
//! Its hyperparameters are its own options table, `[method.trpo]`: every
//! field of [`TrpoConfig`], each defaulting to sb3-contrib's (2048 steps,
//! 15 CG steps, damping 0.1, δ = 0.01, 10 critic epochs of minibatch 128,
//! critic lr 1e-3, a 64-64 tanh actor and critic). The experiment's
//! `[ppo]` section does not apply to it. For example, one update per 128
//! steps of one env as the thesis's Table 3.2 and rl-baselines3-zoo's
//! CartPole damping:
//!
//! ```toml
//! [method.trpo]
//! n_steps = 128
//! cg_damping = 0.001
//! ```
//!
//! The learner's hook sees the policy gradient before conjugate gradient
//! (see [`nsrl_agents::trpo`]); this method's adapter does nothing.

#[cfg(test)]
mod tests;

use nsrl_agents::learner::Learner;
use nsrl_agents::trpo::{Trpo as TrpoLearner, TrpoConfig};

use crate::config::ExperimentConfig;
use crate::error::Result;
use crate::gradient::{
    learner_err, options_err, Adapter, GradientMethodDef, MethodOptions, NoAdapter,
};
use crate::method::{OracleMode, RunContext};

/// The `trpo` method.
pub struct Trpo;

impl MethodOptions for TrpoConfig {
    fn check(&self, key: &str) -> Result<()> {
        TrpoConfig::check(self).map_err(|e| options_err(key, "trpo", e))
    }
}

impl GradientMethodDef for Trpo {
    type Options = TrpoConfig;
    fn name(&self) -> &'static str {
        "trpo"
    }
    fn summary(&self) -> &'static str {
        "plain TRPO (sb3-contrib's), no detection, no adaptation"
    }
    fn oracle_mode(&self) -> OracleMode {
        OracleMode::Never
    }
    fn learner(&self, o: &TrpoConfig, ctx: &RunContext<'_>) -> Result<Box<dyn Learner>> {
        let t = TrpoLearner::new(o.clone(), ctx.obs_space, ctx.act_space, ctx.seed)
            .map_err(learner_err)?;
        Ok(Box::new(t))
    }
    fn uses_ppo_section(&self) -> bool {
        false
    }
    fn num_envs(&self, o: &TrpoConfig, _config: &ExperimentConfig) -> Result<usize> {
        Ok(o.n_envs)
    }
    fn adapter(
        &self,
        _: &TrpoConfig,
        _: &RunContext<'_>,
        _: &dyn Learner,
    ) -> Result<Box<dyn Adapter>> {
        Ok(Box::new(NoAdapter))
    }
    fn est_run_s(&self) -> f64 {
        // Measured: 63 s for 1500 cartpole-ns episodes with n_steps 128 and
        // batch_size 32 (40 critic steps and ~17 Fisher-vector products per
        // 128 env steps; `ppo` with the thesis preset: 14 s).
        60.0
    }
}
