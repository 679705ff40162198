//! The experiment file: a TOML schema with every field checked.
//!
//! ```toml
//! name = "my-experiment"
//! env = "cartpole-ns"          # an id from `nsrl env list`
//! episodes = 1500              # budget per run
//! seeds = 5                    # seeds first_seed .. first_seed + seeds
//! methods = ["ppo", "darl", "darl-plus"]
//! tolerance = 25               # detection tolerance, episodes
//! velocity_noise = 0.0         # σ of Gaussian noise on the velocities
//!
//! [ppo]                        # learner: a preset plus overrides
//! preset = "thesis"
//! learning_rate = 1e-3
//!
//! [env_overrides]              # nsrl_envs::EnvOverrides: params, schedule, time limit
//! params = { length = 0.5 }
//!
//! [darl]                       # detector / adapter options, see each struct
//! policy_window = 250
//! ```
//!
//! Unknown fields are errors (`serde(deny_unknown_fields)`), and
//! [`ExperimentConfig::check`] names the first bad field with its allowed
//! range.

use nsrl_agents::ppo::PpoConfig;
use nsrl_detect::detectors::dynamics_residual::DynamicsResidualConfig;
use nsrl_envs::EnvOverrides;
use serde::{Deserialize, Serialize};

use super::methods::{self, MethodSpec};
use super::ExperimentError;

fn bad(field: &str, value: impl std::fmt::Display, allowed: &str) -> ExperimentError {
    ExperimentError::Config {
        field: field.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

/// One experiment: an environment, methods × seeds, a budget, options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Name (used for the output folder and the report title).
    pub name: String,
    /// Environment id (`nsrl env list`).
    pub env: String,
    /// Episodes per run (10..=1_000_000).
    pub episodes: u64,
    /// Number of seeds per method (1..=100).
    pub seeds: usize,
    /// First seed.
    #[serde(default)]
    pub first_seed: u64,
    /// Methods to run (`nsrl run --list-methods`).
    pub methods: Vec<String>,
    /// Detection tolerance in episodes (a detection in [c, c + tolerance]
    /// of an unmatched true change c is a hit). 0..=10_000.
    #[serde(default = "default_tolerance")]
    pub tolerance: u64,
    /// Standard deviation of Gaussian noise added to the velocities after
    /// each step (CartPole's `velocity_noise_std`), 0..=10.
    #[serde(default)]
    pub velocity_noise: f64,
    /// Environment overrides (parameters, schedule, time limit).
    #[serde(default)]
    pub env_overrides: EnvOverrides,
    /// The learner.
    #[serde(default)]
    pub ppo: PpoSection,
    /// DARL's detection and adaptation options.
    #[serde(default)]
    pub darl: DarlOptions,
    /// darl-plus's detector options.
    #[serde(default)]
    pub darl_plus: DarlPlusOptions,
    /// CRL-Unsup's detector and EWC options.
    #[serde(default)]
    pub crl_unsup: CrlUnsupOptions,
    /// ODCP's detector options.
    #[serde(default)]
    pub odcp: OdcpOptions,
    /// GEM's options.
    #[serde(default)]
    pub gem: GemOptions,
}

fn default_tolerance() -> u64 {
    25
}

/// The learner: a PPO preset and a few overrides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoSection {
    /// `sb3`, `cleanrl` or `thesis`.
    #[serde(default = "default_preset")]
    pub preset: String,
    /// Override: Adam learning rate.
    #[serde(default)]
    pub learning_rate: Option<f64>,
    /// Override: steps per rollout.
    #[serde(default)]
    pub n_steps: Option<usize>,
    /// Override: minibatch size.
    #[serde(default)]
    pub batch_size: Option<usize>,
    /// Override: epochs per update.
    #[serde(default)]
    pub n_epochs: Option<usize>,
    /// Override: entropy coefficient.
    #[serde(default)]
    pub ent_coef: Option<f64>,
}

fn default_preset() -> String {
    "thesis".into()
}

impl Default for PpoSection {
    fn default() -> Self {
        Self {
            preset: default_preset(),
            learning_rate: None,
            n_steps: None,
            batch_size: None,
            n_epochs: None,
            ent_coef: None,
        }
    }
}

impl PpoSection {
    /// The resolved PPO config (checked).
    pub fn resolve(&self) -> Result<PpoConfig, ExperimentError> {
        let mut c = PpoConfig::preset(&self.preset)
            .map_err(|e| bad("ppo.preset", &self.preset, &e.to_string()))?;
        if let Some(v) = self.learning_rate {
            c.learning_rate = v;
        }
        if let Some(v) = self.n_steps {
            c.n_steps = v;
        }
        if let Some(v) = self.batch_size {
            c.batch_size = v;
        }
        if let Some(v) = self.n_epochs {
            c.n_epochs = v;
        }
        if let Some(v) = self.ent_coef {
            c.ent_coef = v;
        }
        c.check()
            .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
        Ok(c)
    }
}

/// DARL (thesis §3.3): policy detection (Eq. 3.5, kσ window of S updates)
/// joined with episodic detection (MMD on states) within a few updates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DarlOptions {
    /// S, the d_c window in updates (Table 3.6: CartPole 250). 2..=100_000.
    pub policy_window: usize,
    /// The band's half-width in σ (3). (0, 100].
    pub policy_k: f64,
    /// w, episodes per side of the episodic MMD test. 1..=1000.
    pub mmd_episodes: usize,
    /// Significance level of the MMD test. (0, 1).
    pub mmd_alpha: f64,
    /// Permutations of the MMD test. 10..=100_000.
    pub mmd_permutations: usize,
    /// States per side the MMD test subsamples to. 10..=10_000.
    pub mmd_max_states: usize,
    /// Both alarms must fire within this many updates (Fig. 3.8: 3). 0..=1000.
    pub joint_within_updates: u64,
    /// Episodes after a declared change in which no new change is declared
    /// (SPEC: w). 0..=100_000.
    pub refractory_episodes: u64,
    /// States stored per old policy (M_k). 1..=100_000.
    pub memory_states: usize,
    /// At most this many stored policies (the oldest is dropped). 1..=64.
    pub max_memories: usize,
    /// Use the norm constraint of Eq. 3.12 (true: DARL as written).
    pub norm_constraint: bool,
}

impl Default for DarlOptions {
    fn default() -> Self {
        Self {
            policy_window: 250,
            policy_k: 3.0,
            mmd_episodes: 5,
            mmd_alpha: 0.05,
            mmd_permutations: 200,
            mmd_max_states: 200,
            joint_within_updates: 3,
            refractory_episodes: 5,
            memory_states: 256,
            max_memories: 8,
            norm_constraint: true,
        }
    }
}

/// darl-plus: the dynamics-residual detector (nsrl's own), with DARL's adapter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DarlPlusOptions {
    /// Episodes after an alarm before a new alarm may be raised. 0..=100_000.
    pub refractory_episodes: u64,
    /// Consecutive anomalous episodes needed to declare a change (1 = the
    /// single-episode rule of the study). 1..=100.
    pub confirm: usize,
    /// DARL's adapter with (true) or without (false, the default) the norm
    /// constraint of Eq. 3.12; the other adapter options are `[darl]`'s.
    pub norm_constraint: bool,
    /// An anomalous episode's log₁₀ q must exceed the empirical null (the
    /// reference episodes' largest leave-one-out log₁₀ q) by this much.
    /// 0..=10.
    pub null_margin: f64,
    /// The per-episode test's options (nsrl-detect's `dynamics-residual`
    /// config and defaults; `state_dim`, `action_dim` and `rule` are not
    /// used: dimensions come from the environment, the rule is the f-test).
    pub detector: DynamicsResidualConfig,
}

impl Default for DarlPlusOptions {
    fn default() -> Self {
        Self {
            refractory_episodes: 50,
            confirm: 3,
            null_margin: 0.9,
            norm_constraint: false,
            detector: DynamicsResidualConfig::default(),
        }
    }
}

/// CRL-Unsup (SOURCES.md): reward moving averages, short minus long below a
/// threshold; EWC on a trigger.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrlUnsupOptions {
    /// Short moving-average window, updates (6).
    pub short: usize,
    /// Long moving-average window, updates (50).
    pub long: usize,
    /// Trigger when short − long < threshold (negative).
    pub threshold: f64,
    /// EWC penalty weight λ (≥ 0).
    pub ewc_lambda: f64,
    /// Fisher entries are clamped to [0, fisher_clamp].
    pub fisher_clamp: f64,
    /// Episodes after a trigger with no new trigger.
    pub refractory_episodes: u64,
}

impl Default for CrlUnsupOptions {
    fn default() -> Self {
        Self {
            short: 6,
            long: 50,
            threshold: -100.0,
            ewc_lambda: 1e6,
            fisher_clamp: 1e-6,
            refractory_episodes: 25,
        }
    }
}

/// ODCP (SOURCES.md): Dirichlet likelihood-ratio test on compositional
/// per-episode mean states; restart on a detection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdcpOptions {
    /// Significance level (0.05).
    pub alpha: f64,
    /// Permutations (the authors use 1000; fewer keep a run affordable).
    pub permutations: usize,
    /// Episodes after a detection with no new detection.
    pub refractory_episodes: u64,
}

impl Default for OdcpOptions {
    fn default() -> Self {
        Self {
            alpha: 0.05,
            permutations: 200,
            refractory_episodes: 25,
        }
    }
}

/// GEM's options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GemOptions {
    /// The margin (GEM's `memory_strength`, 0.5 in the authors' code). ≥ 0.
    pub margin: f64,
    /// Transitions stored per stage as GEM's episodic memory.
    pub memory_size: usize,
}

impl Default for GemOptions {
    fn default() -> Self {
        Self {
            margin: 0.5,
            memory_size: 256,
        }
    }
}

impl ExperimentConfig {
    /// Parses a TOML experiment file's text and checks it.
    pub fn from_toml(text: &str) -> Result<Self, ExperimentError> {
        let c: ExperimentConfig = toml::from_str(text).map_err(|e| {
            // One line: toml's own message spans several with a code excerpt.
            let line = e
                .span()
                .map(|s| {
                    format!(
                        "line {}: ",
                        text[..s.start.min(text.len())].matches('\n').count() + 1
                    )
                })
                .unwrap_or_default();
            ExperimentError::Parse(format!("{line}{}", e.message().replace('\n', " ")))
        })?;
        c.check()?;
        Ok(c)
    }

    /// The parsed method specs, in order.
    pub fn method_specs(&self) -> Result<Vec<MethodSpec>, ExperimentError> {
        self.methods.iter().map(|m| methods::parse(m)).collect()
    }

    /// The seeds of the runs.
    pub fn seed_list(&self) -> Vec<u64> {
        (0..self.seeds as u64)
            .map(|i| self.first_seed + i)
            .collect()
    }

    /// Checks every field; the error names the field and its allowed range.
    pub fn check(&self) -> Result<(), ExperimentError> {
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            return Err(bad(
                "name",
                format!("{:?}", self.name),
                "a non-empty name of ASCII letters, digits, '-', '_', '.'",
            ));
        }
        if !(10..=1_000_000).contains(&self.episodes) {
            return Err(bad("episodes", self.episodes, "10..=1000000"));
        }
        if !(1..=100).contains(&self.seeds) {
            return Err(bad("seeds", self.seeds, "1..=100"));
        }
        if self.methods.is_empty() {
            return Err(bad(
                "methods",
                "[]",
                &format!("a non-empty list of {}", methods::known_list()),
            ));
        }
        let specs = self.method_specs()?;
        for (i, s) in specs.iter().enumerate() {
            if specs[..i].iter().any(|o| o.label() == s.label()) {
                return Err(bad("methods", &self.methods[i], "each method at most once"));
            }
        }
        if self.tolerance > 10_000 {
            return Err(bad("tolerance", self.tolerance, "0..=10000"));
        }
        if !(0.0..=10.0).contains(&self.velocity_noise) {
            return Err(bad("velocity_noise", self.velocity_noise, "0..=10"));
        }
        self.env_overrides
            .check()
            .map_err(|e| ExperimentError::Invalid(format!("env_overrides: {e}")))?;
        self.ppo.resolve()?;
        let d = &self.darl;
        if !(2..=100_000).contains(&d.policy_window) {
            return Err(bad("darl.policy_window", d.policy_window, "2..=100000"));
        }
        if !(d.policy_k > 0.0 && d.policy_k <= 100.0) {
            return Err(bad("darl.policy_k", d.policy_k, "(0, 100]"));
        }
        if !(1..=1000).contains(&d.mmd_episodes) {
            return Err(bad("darl.mmd_episodes", d.mmd_episodes, "1..=1000"));
        }
        if !(d.mmd_alpha > 0.0 && d.mmd_alpha < 1.0) {
            return Err(bad("darl.mmd_alpha", d.mmd_alpha, "(0, 1)"));
        }
        if !(10..=100_000).contains(&d.mmd_permutations) {
            return Err(bad(
                "darl.mmd_permutations",
                d.mmd_permutations,
                "10..=100000",
            ));
        }
        if !(10..=10_000).contains(&d.mmd_max_states) {
            return Err(bad("darl.mmd_max_states", d.mmd_max_states, "10..=10000"));
        }
        if d.joint_within_updates > 1000 {
            return Err(bad(
                "darl.joint_within_updates",
                d.joint_within_updates,
                "0..=1000",
            ));
        }
        if d.refractory_episodes > 100_000 {
            return Err(bad(
                "darl.refractory_episodes",
                d.refractory_episodes,
                "0..=100000",
            ));
        }
        if !(1..=100_000).contains(&d.memory_states) {
            return Err(bad("darl.memory_states", d.memory_states, "1..=100000"));
        }
        if !(1..=64).contains(&d.max_memories) {
            return Err(bad("darl.max_memories", d.max_memories, "1..=64"));
        }
        if self.darl_plus.refractory_episodes > 100_000 {
            return Err(bad(
                "darl_plus.refractory_episodes",
                self.darl_plus.refractory_episodes,
                "0..=100000",
            ));
        }
        if !(0.0..=10.0).contains(&self.darl_plus.null_margin) {
            return Err(bad(
                "darl_plus.null_margin",
                self.darl_plus.null_margin,
                "0..=10",
            ));
        }
        if !(1..=100).contains(&self.darl_plus.confirm) {
            return Err(bad("darl_plus.confirm", self.darl_plus.confirm, "1..=100"));
        }
        self.darl_plus
            .detector
            .check()
            .map_err(|e| ExperimentError::Invalid(format!("darl_plus.detector: {e}")))?;
        let c = &self.crl_unsup;
        if !(1..=10_000).contains(&c.short) {
            return Err(bad("crl_unsup.short", c.short, "1..=10000"));
        }
        if !(c.short + 1..=100_000).contains(&c.long) {
            return Err(bad("crl_unsup.long", c.long, "short+1..=100000"));
        }
        if !(c.threshold < 0.0 && c.threshold.is_finite()) {
            return Err(bad(
                "crl_unsup.threshold",
                c.threshold,
                "a finite number < 0",
            ));
        }
        if !(c.ewc_lambda >= 0.0 && c.ewc_lambda.is_finite()) {
            return Err(bad(
                "crl_unsup.ewc_lambda",
                c.ewc_lambda,
                "a finite number >= 0",
            ));
        }
        if !(c.fisher_clamp > 0.0 && c.fisher_clamp.is_finite()) {
            return Err(bad(
                "crl_unsup.fisher_clamp",
                c.fisher_clamp,
                "a finite number > 0",
            ));
        }
        let o = &self.odcp;
        if !(o.alpha > 0.0 && o.alpha < 1.0) {
            return Err(bad("odcp.alpha", o.alpha, "(0, 1)"));
        }
        if !(10..=100_000).contains(&o.permutations) {
            return Err(bad("odcp.permutations", o.permutations, "10..=100000"));
        }
        if !(self.gem.margin >= 0.0 && self.gem.margin.is_finite()) {
            return Err(bad("gem.margin", self.gem.margin, "a finite number >= 0"));
        }
        if !(1..=100_000).contains(&self.gem.memory_size) {
            return Err(bad("gem.memory_size", self.gem.memory_size, "1..=100000"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::presets;

    #[test]
    fn resolved_configs_round_trip_through_toml() {
        for (n, _) in presets::PRESETS {
            for e in presets::preset(n).unwrap().experiments {
                let text = toml::to_string(&e).unwrap();
                assert_eq!(ExperimentConfig::from_toml(&text).unwrap(), e, "{n}");
            }
        }
    }

    #[test]
    fn misspelt_and_out_of_range_fields_are_named() {
        let good =
            "name = \"x\"\nenv = \"cartpole-ns\"\nepisodes = 100\nseeds = 2\nmethods = [\"ppo\"]\n";
        ExperimentConfig::from_toml(good).unwrap();
        let e = ExperimentConfig::from_toml(&good.replace("seeds", "sedes")).unwrap_err();
        assert!(
            e.to_string().contains("line 4: unknown field `sedes`"),
            "{e}"
        );
        let e =
            ExperimentConfig::from_toml(&format!("{good}[darl]\nmmd_alpha = 2.0\n")).unwrap_err();
        assert!(
            e.to_string().contains("darl.mmd_alpha") && e.to_string().contains("(0, 1)"),
            "{e}"
        );
        let e =
            ExperimentConfig::from_toml(&format!("{good}[ppo]\npreset = \"sb4\"\n")).unwrap_err();
        assert!(
            e.to_string().contains("ppo.preset") && e.to_string().contains("thesis"),
            "{e}"
        );
        let e = ExperimentConfig::from_toml(&good.replace("[\"ppo\"]", "[\"ppo\", \"ppo\"]"))
            .unwrap_err();
        assert!(e.to_string().contains("at most once"), "{e}");
    }
}
