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
//! [ppo]                        # the learner: a preset plus overrides of any PpoConfig field
//! preset = "thesis"
//! learning_rate = 1e-3
//! n_envs = 4
//! hidden_sizes = [64, 64]
//!
//! [env_overrides]              # nsrl_envs::EnvOverrides: params, schedule, time limit
//! params = { length = 0.5 }
//!
//! [method.darl]                # a method's own options (see its folder in `methods`)
//! policy_window = 250
//! ```
//!
//! Unknown fields are errors (`serde(deny_unknown_fields)`).
//! [`ExperimentConfig::check`] checks the experiment's own fields and names
//! the first bad one with its allowed range; each method checks its own
//! `[method.<name>]` table (the registry calls it: this module knows no
//! method).

use std::collections::BTreeMap;

use nsrl_agents::policy::{Activation, EncoderKind};
use nsrl_agents::ppo::{GradEngine, PpoConfig};
use nsrl_envs::EnvOverrides;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::error::{ExperimentError, Result};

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
    /// Methods to run (`nsrl run --list`).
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
    /// The policy-gradient learner.
    #[serde(default)]
    pub ppo: PpoSection,
    /// The budget was cut below the schedule's last change point on purpose
    /// (`nsrl run --episodes` on a preset): change points past it are not
    /// scored, and the report says so. Without it such a budget is an error.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub budget_cut: bool,
    /// Each method's own options, by the method's option key
    /// (`[method.darl]`, `[method.darl-plus]`, ...). Checked by the method.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub method: BTreeMap<String, toml::Table>,
}

fn default_tolerance() -> u64 {
    25
}

/// The learner: a PPO preset and overrides of any of its fields
/// ([`PpoConfig`]; a field left out keeps the preset's value, and the
/// resolved config is range-checked as a whole).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoSection {
    /// `sb3`, `cleanrl` or `thesis`.
    #[serde(default = "default_preset")]
    pub preset: String,
    /// Override: parallel envs per learner.
    #[serde(default)]
    pub n_envs: Option<usize>,
    /// Override: Adam learning rate.
    #[serde(default)]
    pub learning_rate: Option<f64>,
    /// Override: anneal the learning rate linearly to 0 over the budget.
    #[serde(default)]
    pub anneal_lr: Option<bool>,
    /// Override: steps per env per rollout.
    #[serde(default)]
    pub n_steps: Option<usize>,
    /// Override: minibatch size.
    #[serde(default)]
    pub batch_size: Option<usize>,
    /// Override: epochs per update.
    #[serde(default)]
    pub n_epochs: Option<usize>,
    /// Override: discount γ.
    #[serde(default)]
    pub gamma: Option<f64>,
    /// Override: GAE λ.
    #[serde(default)]
    pub gae_lambda: Option<f64>,
    /// Override: surrogate clip range.
    #[serde(default)]
    pub clip_range: Option<f64>,
    /// Override: value clip range (0: off).
    #[serde(default)]
    pub clip_range_vf: Option<f64>,
    /// Override: normalise advantages per minibatch.
    #[serde(default)]
    pub normalize_advantage: Option<bool>,
    /// Override: entropy coefficient.
    #[serde(default)]
    pub ent_coef: Option<f64>,
    /// Override: value-loss coefficient.
    #[serde(default)]
    pub vf_coef: Option<f64>,
    /// Override: global gradient-norm clip (0: off).
    #[serde(default)]
    pub max_grad_norm: Option<f64>,
    /// Override: early-stopping KL target (0: off).
    #[serde(default)]
    pub target_kl: Option<f64>,
    /// Override: Adam ε.
    #[serde(default)]
    pub adam_eps: Option<f64>,
    /// Override: gradient engine (`fused` or `candle`).
    #[serde(default)]
    pub grad_engine: Option<GradEngine>,
    /// Override: hidden layer widths of actor and critic, e.g. `[64, 64]`.
    #[serde(default)]
    pub hidden_sizes: Option<Vec<usize>>,
    /// Override: hidden activation (`tanh` or `relu`).
    #[serde(default)]
    pub activation: Option<Activation>,
    /// Override: orthogonal initialisation.
    #[serde(default)]
    pub ortho_init: Option<bool>,
    /// Override: image encoder (`none`, or `thesis`: the thesis's 4-conv
    /// 3×3×16 encoder in front of the MLPs, for pixel environments).
    #[serde(default)]
    pub encoder: Option<EncoderKind>,
    /// Override: the encoder's output features (64 by default).
    #[serde(default)]
    pub encoder_features: Option<usize>,
    /// Override: rewards × this for learning (returns reported unscaled).
    #[serde(default)]
    pub reward_scale: Option<f64>,
}

fn default_preset() -> String {
    "thesis".into()
}

impl Default for PpoSection {
    fn default() -> Self {
        Self {
            preset: default_preset(),
            n_envs: None,
            learning_rate: None,
            anneal_lr: None,
            n_steps: None,
            batch_size: None,
            n_epochs: None,
            gamma: None,
            gae_lambda: None,
            clip_range: None,
            clip_range_vf: None,
            normalize_advantage: None,
            ent_coef: None,
            vf_coef: None,
            max_grad_norm: None,
            target_kl: None,
            adam_eps: None,
            grad_engine: None,
            hidden_sizes: None,
            activation: None,
            ortho_init: None,
            encoder: None,
            encoder_features: None,
            reward_scale: None,
        }
    }
}

impl PpoSection {
    /// The resolved PPO config (checked).
    pub fn resolve(&self) -> Result<PpoConfig> {
        let mut c = PpoConfig::preset(&self.preset)
            .map_err(|e| ExperimentError::field("ppo.preset", &self.preset, &e.to_string()))?;
        // Each override replaces the preset's field of the same name.
        macro_rules! set {
            ($($f:ident),*) => {$(
                if let Some(v) = &self.$f {
                    c.$f = v.clone();
                }
            )*};
        }
        set!(
            n_envs,
            learning_rate,
            anneal_lr,
            n_steps,
            batch_size,
            n_epochs,
            gamma,
            gae_lambda,
            clip_range,
            clip_range_vf,
            normalize_advantage,
            ent_coef,
            vf_coef,
            max_grad_norm,
            target_kl,
            adam_eps,
            grad_engine,
            reward_scale
        );
        if let Some(v) = &self.hidden_sizes {
            c.net.hidden_sizes = v.clone();
        }
        if let Some(v) = self.activation {
            c.net.activation = v;
        }
        if let Some(v) = self.ortho_init {
            c.net.ortho_init = v;
        }
        if let Some(v) = self.encoder {
            c.net.encoder = v;
        }
        if let Some(v) = self.encoder_features {
            c.net.encoder_features = v;
        }
        c.check()
            .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
        Ok(c)
    }
}

/// Turns a TOML error into one line, with the line number when `text` is
/// the parsed document.
pub fn toml_error(e: &toml::de::Error, text: Option<&str>) -> String {
    let line = match (e.span(), text) {
        (Some(s), Some(t)) => {
            let start = s.start.min(t.len());
            let n = t[..start].matches('\n').count();
            // The offending line itself, so the field is named.
            let src = t.lines().nth(n).unwrap_or("").trim();
            let src: String = src.chars().take(60).collect();
            if src.is_empty() {
                format!("line {}: ", n + 1)
            } else {
                format!("line {} (`{src}`): ", n + 1)
            }
        }
        _ => String::new(),
    };
    format!("{line}{}", e.message().replace('\n', " "))
}

/// Reads a method's options from its `[method.<key>]` table (absent fields
/// take `T`'s defaults; unknown fields and bad values are errors naming the
/// table and the field).
pub fn parse_options<T: DeserializeOwned>(key: &str, table: &toml::Table) -> Result<T> {
    toml::Value::Table(table.clone())
        .try_into()
        .map_err(|e: toml::de::Error| {
            let field = first_bad_leaf(table, |one| {
                toml::Value::Table(one.clone()).try_into::<T>().is_ok()
            })
            .map(|f| format!(" {f}"))
            .unwrap_or_default();
            ExperimentError::Parse(format!("[method.{key}]{field}: {}", toml_error(&e, None)))
        })
}

/// The dotted path of the first leaf of `table` that `accepts` rejects on its
/// own (a table holding only that leaf): how a type error from serde, which
/// names the type but not the field, is turned into one that names it.
pub fn first_bad_leaf(
    table: &toml::Table,
    mut accepts: impl FnMut(&toml::Table) -> bool,
) -> Option<String> {
    fn leaves(t: &toml::Table, prefix: &[String], out: &mut Vec<(Vec<String>, toml::Value)>) {
        for (k, v) in t {
            let mut path = prefix.to_vec();
            path.push(k.clone());
            match v {
                toml::Value::Table(inner) if !inner.is_empty() => leaves(inner, &path, out),
                _ => out.push((path, v.clone())),
            }
        }
    }
    let mut all = Vec::new();
    leaves(table, &[], &mut all);
    all.into_iter().find_map(|(path, v)| {
        let mut one = toml::Table::new();
        let mut cur = &mut one;
        for k in &path[..path.len() - 1] {
            cur = cur
                .entry(k.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()?;
        }
        cur.insert(path[path.len() - 1].clone(), v);
        (!accepts(&one)).then(|| path.join("."))
    })
}

/// `field` must lie in `lo..=hi`.
pub fn int_in<T: PartialOrd + std::fmt::Display + Copy>(
    field: &str,
    v: T,
    lo: T,
    hi: T,
) -> Result<()> {
    if v < lo || v > hi {
        return Err(ExperimentError::field(field, v, &format!("{lo}..={hi}")));
    }
    Ok(())
}

/// `field` must satisfy `ok`; `allowed` says what is allowed.
pub fn real(field: &str, v: f64, ok: bool, allowed: &str) -> Result<()> {
    if !ok {
        return Err(ExperimentError::field(field, v, allowed));
    }
    Ok(())
}

/// A permutation test's options in `[method.<key>]`: `alpha` in (0, 1),
/// `permutations` in 10..=100 000.
pub fn check_test(key: &str, alpha: f64, permutations: usize) -> Result<()> {
    real(
        &format!("method.{key}.alpha"),
        alpha,
        alpha > 0.0 && alpha < 1.0,
        "(0, 1)",
    )?;
    int_in(
        &format!("method.{key}.permutations"),
        permutations,
        10,
        100_000,
    )
}

impl ExperimentConfig {
    /// A new experiment with the defaults: no overrides, the `thesis` PPO
    /// preset, tolerance 25 episodes, seeds from 0.
    pub fn new(name: &str, env: &str, episodes: u64, seeds: usize, methods: &[&str]) -> Self {
        ExperimentConfig {
            name: name.into(),
            env: env.into(),
            episodes,
            seeds,
            first_seed: 0,
            methods: methods.iter().map(|m| m.to_string()).collect(),
            tolerance: default_tolerance(),
            velocity_noise: 0.0,
            env_overrides: Default::default(),
            ppo: Default::default(),
            budget_cut: false,
            method: BTreeMap::new(),
        }
    }

    /// Parses a TOML experiment file's text and checks the experiment's own
    /// fields (the methods and their tables are checked by the registry,
    /// [`crate::registry::Registry::check`]).
    pub fn from_toml(text: &str) -> Result<Self> {
        let c: ExperimentConfig =
            toml::from_str(text).map_err(|e| ExperimentError::Parse(toml_error(&e, Some(text))))?;
        c.check()?;
        Ok(c)
    }

    /// The experiment as TOML text.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| ExperimentError::Invalid(e.to_string()))
    }

    /// The `[method.<key>]` table (empty when absent).
    pub fn options(&self, key: &str) -> toml::Table {
        self.method.get(key).cloned().unwrap_or_default()
    }

    /// Sets one option of a method's table (presets use it).
    pub fn set_option(&mut self, key: &str, field: &str, value: impl Into<toml::Value>) {
        self.method
            .entry(key.to_string())
            .or_default()
            .insert(field.to_string(), value.into());
    }

    /// The seeds of the runs.
    pub fn seed_list(&self) -> Vec<u64> {
        (0..self.seeds as u64)
            .map(|i| self.first_seed + i)
            .collect()
    }

    /// Checks the experiment's own fields; the error names the field and
    /// its allowed range.
    pub fn check(&self) -> Result<()> {
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            return Err(ExperimentError::field(
                "name",
                format!("{:?}", self.name),
                "a non-empty name of ASCII letters, digits, '-', '_', '.'",
            ));
        }
        int_in("episodes", self.episodes, 10, 1_000_000)?;
        int_in("seeds", self.seeds, 1, 100)?;
        // Seeds stay exact as f64 and first_seed + seeds cannot overflow.
        int_in("first_seed", self.first_seed, 0, 1u64 << 48)?;
        if self.methods.is_empty() {
            return Err(ExperimentError::field(
                "methods",
                "[]",
                "a non-empty list of method names (nsrl run --list)",
            ));
        }
        for (i, m) in self.methods.iter().enumerate() {
            if self.methods[..i].contains(m) {
                return Err(ExperimentError::field(
                    "methods",
                    m,
                    "each method at most once",
                ));
            }
        }
        int_in("tolerance", self.tolerance, 0, 10_000)?;
        real(
            "velocity_noise",
            self.velocity_noise,
            (0.0..=10.0).contains(&self.velocity_noise),
            "0..=10",
        )?;
        self.env_overrides
            .check()
            .map_err(|e| ExperimentError::Invalid(format!("env_overrides: {e}")))?;
        self.ppo.resolve()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn misspelt_and_out_of_range_fields_are_named() {
        let good =
            "name = \"x\"\nenv = \"cartpole-ns\"\nepisodes = 100\nseeds = 2\nmethods = [\"ppo\"]\n";
        ExperimentConfig::from_toml(good).unwrap();
        let e = ExperimentConfig::from_toml(&good.replace("seeds", "sedes")).unwrap_err();
        assert!(
            e.to_string()
                .contains("line 4 (`sedes = 2`): unknown field `sedes`"),
            "{e}"
        );
        let e = ExperimentConfig::from_toml(&good.replace("100", "5")).unwrap_err();
        assert!(
            e.to_string().contains("episodes") && e.to_string().contains("10..=1000000"),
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

    #[test]
    fn ppo_overrides_replace_the_presets_fields_and_are_checked() {
        let good =
            "name = \"x\"\nenv = \"cartpole-ns\"\nepisodes = 100\nseeds = 2\nmethods = [\"ppo\"]\n";
        let t = format!(
            "{good}[ppo]\npreset = \"thesis\"\nn_envs = 4\ngamma = 0.999\ngae_lambda = 0.98\nhidden_sizes = [32, 32, 32]\nactivation = \"relu\"\ngrad_engine = \"candle\"\nanneal_lr = true\n"
        );
        let c = ExperimentConfig::from_toml(&t).unwrap();
        let p = c.ppo.resolve().unwrap();
        // The thesis preset (PpoConfig::thesis) with these seven fields changed.
        let mut want = PpoConfig::thesis();
        want.n_envs = 4;
        want.gamma = 0.999;
        want.gae_lambda = 0.98;
        want.net.hidden_sizes = vec![32, 32, 32];
        want.net.activation = Activation::Relu;
        want.grad_engine = GradEngine::Candle;
        want.anneal_lr = true;
        assert_eq!(p, want);
        let back = ExperimentConfig::from_toml(&c.to_toml().unwrap()).unwrap();
        assert_eq!(back, c);
        // The resolved config is range-checked: the error names the field.
        let e = ExperimentConfig::from_toml(&format!("{good}[ppo]\ngamma = 1.5\n")).unwrap_err();
        assert!(e.to_string().contains("ppo.gamma"), "{e}");
        let e = ExperimentConfig::from_toml(&format!("{good}[ppo]\ngama = 0.9\n")).unwrap_err();
        assert!(e.to_string().contains("unknown field `gama`"), "{e}");
        // The pixel settings: the thesis encoder, its width, a reward scale.
        let t = format!(
            "{good}[ppo]\nencoder = \"thesis\"\nencoder_features = 32\nreward_scale = 0.01\n"
        );
        let p = ExperimentConfig::from_toml(&t)
            .unwrap()
            .ppo
            .resolve()
            .unwrap();
        assert_eq!(p.net.encoder, EncoderKind::Thesis);
        assert_eq!((p.net.encoder_features, p.reward_scale), (32, 0.01));
        let e =
            ExperimentConfig::from_toml(&format!("{good}[ppo]\nreward_scale = 0.0\n")).unwrap_err();
        assert!(e.to_string().contains("ppo.reward_scale"), "{e}");
    }

    #[test]
    fn method_tables_round_trip() {
        let mut c = ExperimentConfig::new("x", "cartpole-ns", 100, 1, &["darl"]);
        c.set_option("darl", "policy_window", 100);
        let back = ExperimentConfig::from_toml(&c.to_toml().unwrap()).unwrap();
        assert_eq!(back, c);
        assert_eq!(
            back.options("darl").get("policy_window"),
            Some(&toml::Value::Integer(100))
        );
        assert!(back.options("gem").is_empty());
    }
}
