//! `dynamics-residual`: a model-based change detector. An environment change
//! *is* a change of P(s′ | s, a); a policy change is not. So fit a one-step
//! dynamics model (s, a) → s′ on the agent's own transitions since the last
//! alarm, and test each new episode's residuals against the reference's
//! (findings/dynamics-residual-study.md: F1 1.0 on held-out CartPole-NS seeds
//! where every behaviour, reward and weight-update rule stayed ≤ 0.6). With
//! the options of the section on confirmation below it is also the whole
//! detection rule of the `darl-plus` method.
//!
//! Per new episode e, for each output dimension d:
//! q_d = (mse_{e,d} + f_d) / (σ̂²_d + f_d), mse_{e,d} the episode's mean
//! squared residual under the reference fit, σ̂²_d = RSS_d / (n − p) the
//! reference's residual variance, f_d = `var_floor` × the target's mean
//! square (a relative floor: on noise-free, exactly linear dimensions both
//! are rounding noise). The score is log₁₀ q = max_d log₁₀ q_d.
//!
//! Rules (`rule`) deciding whether an episode is *anomalous*:
//! * `f-test` (default; the study's best general rule):
//!   p_d = P(F(n_e, n − p) > q_d); p = min_d p_d × dims (Bonferroni over
//!   dimensions); anomalous when p < α / `bonferroni_n` (Bonferroni over a
//!   run of that many episodes) **and** q > `min_q` (minimum effect) **and**,
//!   with `empirical_null`, log₁₀ q > `null_margin` + every reference
//!   episode's leave-one-episode-out log₁₀ q. The reported p-value is
//!   min(1, p × `bonferroni_n`).
//! * `threshold`: anomalous when log₁₀ q > `log10_threshold` (the study's
//!   simple rule, 4 on noise-free CartPole).
//!
//! No test until the reference holds at least `min_transitions` transitions
//! from at least `min_episodes` episodes; episodes that are not anomalous
//! join the reference. With the default `confirm = 1` an anomalous episode
//! is a declared change: the reference is cleared and the alarming episode
//! starts the new one. `max_reference_episodes` > 0 keeps a sliding
//! reference of that many episodes. Score and extent of a decision are
//! log₁₀ q.
//!
//! The model is pluggable ([`DynamicsModel`]); [`LinearModel`] is online
//! least squares of s′ − s (or s′) on (s, a, 1) from per-episode sufficient
//! statistics (so leave-one-episode-out fits are exact and cheap), solved by
//! Cholesky with a tiny relative ridge. `features = quadratic` adds all
//! second-order products; on the CartPole test (`tests/cartpole_dynamics.rs`)
//! it was worse (false alarms in the first episodes, when 300 transitions
//! barely determine 21 coefficients per output), so `linear` is the default.
//!
//! Measured on that test (Table 3.1 schedule, changes at episodes 50 and 100,
//! a noisy linear controller, 3 seeds): both rules alarm exactly at 50 and
//! 100 and never on a stationary control (stationary log₁₀ q ≤ 0.54); an
//! abrupt switch of the controller's gains (physics unchanged) makes the
//! F-test rule alarm once, 0–4 episodes later (the new states expose the
//! linear model's misfit, q > 10), while log₁₀ q > 4 stays quiet. On
//! noise-free physics the threshold rule is the safer one; on noisy
//! transitions only the F-test rule works (`tests/streams.rs`).
//!
//! # Confirmation, a margin over the null, a refractory period
//!
//! Three options, off by default, make the rule robust on a *learning*
//! agent's transitions; `darl-plus` runs `confirm = 3`, `null_margin = 0.9`,
//! `refractory_episodes = 50` (with `action_encoding = sign` on CartPole's
//! two actions).
//!
//! * **`confirm`** (1..=100): an anomalous episode is held out of the
//!   reference (*pending*), and a change is declared only when `confirm`
//!   consecutive episodes are anomalous against the same reference; the
//!   reference is then cleared and refilled with the pending episodes. If an
//!   episode that is not anomalous comes first, the pending episodes were
//!   ordinary: they and it join the reference. Why: on noise-free dynamics
//!   the residual is model misfit, not noise; it drifts as the policy visits
//!   new states, and a single anomalous episode is then often the policy,
//!   not the world (on the Table 3.1 stream the single-episode rule raised 3
//!   false alarms in one run, at log₁₀ q ≈ 1–2 against 5.6–6.9 at the
//!   changes). An environment change persists: every later episode runs
//!   under the new dynamics. Under the empirical null a stationary episode
//!   beats the worst leave-one-out episode of n reference episodes with
//!   probability about 1/(n + 1), `confirm` consecutive ones about
//!   1/(n + 1)^confirm; a real change costs `confirm − 1` episodes of delay.
//! * **`null_margin`** (0..=10; only with `rule = f-test` and
//!   `empirical_null`): the episode must beat the empirical null by this much
//!   in log₁₀ q. darl-plus's 0.9 (nearly tenfold) comes from a study of PPO
//!   streams (seeds 0–1, before its 5-seed runs): episodes that passed the
//!   plain null without a change beat it by at most 0.72 on the Table 3.1
//!   stream, true changes by 4.3–5.5 there and by 1.07–2.1 under velocity
//!   noise σ = 0.05; 0.9 sits between the two.
//! * **`refractory_episodes`** (0..=100000; 0 = off): after a change declared
//!   at episode i, a change confirmed at episode j is declared only if
//!   j − i ≥ `refractory_episodes`. One confirmed inside that window is not
//!   declared, but the reference still restarts from its confirming
//!   episodes. Why: after a change the agent relearns for tens of episodes,
//!   its states move while the fresh reference is still small; darl-plus's
//!   first 3-seed run with 25 raised its false alarms 26–60 episodes after a
//!   change, hence 50. Two real changes closer than this merge into one.
//!
//! A declared change reports the p-value (f-test rule), score and extent of
//! the *first* pending episode (the change's onset); any other decision
//! reports the current episode's. Episode numbers i, j are the `index` given
//! to [`DynamicsResidual::update_episode`] or, on rows, the episode column;
//! [`DynamicsResidual::update`] numbers episodes on from the last one
//! (0, 1, 2, … from the start). With [`DynamicsResidual::set_trace`] the
//! detector records every tested episode's [`EpisodeTest`] (for studies).
//!
//! # Past worlds
//!
//! With `remember_worlds` > 0 (off by default; darl-plus turns it on) the
//! reference of the world left at each declared change is kept (at most
//! that many), and for `match_window` episodes after the change's onset each
//! episode is also tested against every kept reference with the same rule:
//! `confirm` consecutive episodes that the rule would not call anomalous
//! against one of them recognise a return to that world (the smallest mean
//! log₁₀ q wins a tie), whose reference then becomes the detector's again,
//! with the post-change episodes added. [`DynamicsResidual::world`] numbers
//! the world in force (0 first, a new number per declared change, the old
//! number after a recognised return), [`DynamicsResidual::recognised`]
//! tells that the last episode completed a recognition and
//! [`DynamicsResidual::last_onset`] gives a declared change's first
//! anomalous episode. Detection itself is unchanged.
//!
//! # Resets
//!
//! With `reset_test` (off by default; darl-plus turns it on for frames) an
//! episode is also anomalous when the states it starts from are: a
//! t-test per state dimension of their mean against the reference
//! episodes' (the module doc of `resets` gives the statistic), p < α /
//! `bonferroni_n` under either rule, with no minimum effect or empirical
//! null, and it declares a change at once, without `confirm`: those guard
//! against a learning policy's drift, and no policy moves the reset
//! distribution, so a shift of it is the environment's. A reset is an episode's first state and any state
//! that does not continue the transition before it, so a group of
//! episodes fed as one brings one reset per episode. Recognising a past
//! world tests its resets too. Where the environment's change leaves the
//! resets alone (CartPole's physics) the test adds nothing; where it
//! changes the look of the first frame (ViZDoom's textures and light) it
//! is the strongest evidence there is.
//!
//! # Actions
//!
//! Transitions carry raw actions; `action_encoding` turns them into model
//! inputs, as darl-plus does:
//! * `raw` (default): as given, `action_dim` values (continuous actions, or
//!   actions encoded by the caller);
//! * `sign`: two discrete actions, one value, the action index: a > 0.5 →
//!   +1, otherwise −1 (`action_dim` must be 1);
//! * `one-hot`: n = `action_dim` discrete actions, one value, the action
//!   index: rounded, clamped to 0..n−1, one-hot over n inputs.
//!
//! # Rows (`nsrl detect`, [`crate::run_rows`])
//!
//! One CSV row per transition, `episode, s_1 … s_D, a_1 … a_K, s′_1 … s′_D`:
//! the episode index (an integer), the state, the raw action (K =
//! `action_dim` with `raw`, K = 1 with `sign` and `one-hot`: the action
//! index) and the next state, D = `state_dim` (0 = inferred from the row
//! width W as (W − 1 − K) / 2). Consecutive rows with the same episode index
//! form one episode, in time order; an episode's index is the episode number
//! that `refractory_episodes` counts in. An episode of T steps with states
//! x_0 … x_T has T rows (s = x_t, a = the action taken at x_t, s′ = x_{t+1}).
//! The values are parsed as f64, so rows written with Rust's `{}` (shortest
//! round-trip) format replay bit for bit.
//!
//! ```
//! use nsrl_detect::detectors::dynamics_residual::{DynamicsResidualConfig, Transition};
//! // s' = 0.9 s + 0.1 a + noise, then the gain on a flips at episode 12.
//! let mut det = DynamicsResidualConfig { state_dim: 1, ..Default::default() }.build(0).unwrap();
//! let mut alarms = Vec::new();
//! let mut u = 0.3_f64;
//! for ep in 0..20 {
//!     let gain = if ep >= 12 { -0.5 } else { 0.1 };
//!     let mut s = 0.0;
//!     let mut episode = Vec::new();
//!     for _ in 0..100 {
//!         u = (u * 3.7 + 0.1).fract();
//!         let a = if u > 0.5 { 1.0 } else { -1.0 };
//!         let noise = 0.01 * (u - 0.5);
//!         let s2 = 0.9 * s + gain * a + noise;
//!         episode.push(Transition { s: vec![s], a: vec![a], s_next: vec![s2] });
//!         s = s2;
//!     }
//!     det.update(&episode).unwrap();
//!     if det.drift_detected() {
//!         alarms.push(ep);
//!     }
//! }
//! assert_eq!(alarms, vec![12]);
//! ```
//!
//! darl-plus's rule on rows `episode, s, a, s′` (a ∈ {0, 1}), as
//! `nsrl detect --detector dynamics-residual --set confirm=3 …` runs it:
//!
//! ```
//! use nsrl_detect::{build_detector, registry::parse_options, run_rows};
//! let set = ["confirm=3", "null_margin=0.9", "refractory_episodes=50", "action_encoding=sign"];
//! let opts = parse_options(&set.map(String::from)).unwrap();
//! let mut det = build_detector("dynamics-residual", &opts, 0).unwrap();
//! // s' = s + 0.1 (2a − 1) g + a small wobble; g = 1, then 3 from episode 30.
//! let mut rows = Vec::new();
//! for ep in 0..60u64 {
//!     let g = if ep >= 30 { 3.0 } else { 1.0 };
//!     let mut s = 0.0;
//!     for t in 0..59u64 {
//!         let a = ((t * 7 + ep * 3) % 5 > 1) as u8 as f64;
//!         let wobble = 1e-3 * (((t * 13 + ep * 17) % 11) as f64 - 5.0);
//!         let s2 = s + 0.1 * (2.0 * a - 1.0) * g + wobble;
//!         rows.push(vec![ep as f64, s, a, s2]);
//!         s = s2;
//!     }
//! }
//! let alarms = run_rows(det.as_mut(), &rows).unwrap();
//! // Episodes 30, 31 and 32 are anomalous: declared when 32 ends.
//! assert_eq!(alarms.iter().map(|a| a.episode).collect::<Vec<_>>(), vec![Some(32)]);
//! ```

mod model;
mod resets;
mod rule;
mod worlds;

pub(crate) use model::chol_solve;
pub use model::{DynamicsModel, Features, LinearModel, Target, Transition};
pub use rule::{DynamicsResidual, EpisodeTest};

use crate::error::{bad, DetectError, Result};
use crate::limits::{at_most, Limit};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// The decision rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResidualRule {
    /// Per-episode F-test (Bonferroni) + minimum effect + empirical null.
    FTest,
    /// log₁₀ q above a fixed threshold.
    Threshold,
}

/// How raw actions become model inputs (module doc, "Actions").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActionEncoding {
    /// As given: `action_dim` values.
    Raw,
    /// Two discrete actions, given as the index: a > 0.5 → +1, otherwise −1.
    Sign,
    /// `action_dim` discrete actions, given as the index: one-hot.
    OneHot,
}

impl ActionEncoding {
    /// Values per raw action and per encoded action (the model's input), for
    /// `action_dim` as configured.
    pub fn widths(self, action_dim: usize) -> (usize, usize) {
        match self {
            ActionEncoding::Raw => (action_dim, action_dim),
            ActionEncoding::Sign => (1, 1),
            ActionEncoding::OneHot => (1, action_dim),
        }
    }

    /// The option's value: `raw`, `sign` or `one-hot`.
    pub fn name(self) -> &'static str {
        match self {
            ActionEncoding::Raw => "raw",
            ActionEncoding::Sign => "sign",
            ActionEncoding::OneHot => "one-hot",
        }
    }

    /// Encodes one raw action, checked to have the raw width, for a model
    /// taking `n` ≥ 1 action inputs.
    fn encode(self, a: &[f64], n: usize) -> Vec<f64> {
        match self {
            ActionEncoding::Raw => a.to_vec(),
            ActionEncoding::Sign => vec![if a[0] > 0.5 { 1.0 } else { -1.0 }],
            ActionEncoding::OneHot => {
                let mut v = vec![0.0; n];
                let i = (a[0].round().max(0.0) as usize).min(n - 1);
                v[i] = 1.0;
                v
            }
        }
    }
}

/// Configuration of [`DynamicsResidual`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicsResidualConfig {
    /// State dimension; 0 = infer from the row width (rows only) as
    /// (width − raw action width) / 2.
    pub state_dim: usize,
    /// Action dimension (≥ 1): raw action values with `raw`, the number of
    /// actions with `one-hot`, 1 with `sign`.
    pub action_dim: usize,
    /// `raw`, `sign` (two discrete actions → ±1) or `one-hot`.
    pub action_encoding: ActionEncoding,
    /// `delta` (s′ − s) or `next` (s′).
    pub target: Target,
    /// Regressors of the built-in model: `linear` or `quadratic`.
    pub features: Features,
    /// `f-test` or `threshold`.
    pub rule: ResidualRule,
    /// `f-test`: significance level α in (0, 1).
    pub alpha: f64,
    /// `f-test`: episodes per run for the Bonferroni correction (≥ 1).
    pub bonferroni_n: usize,
    /// `f-test`: minimum effect, q > min_q (≥ 1).
    pub min_q: f64,
    /// `f-test`: also require log₁₀ q above the leave-one-episode-out null.
    pub empirical_null: bool,
    /// `f-test` with `empirical_null`: log₁₀ q must exceed the null by this
    /// much, in [0, 10].
    pub null_margin: f64,
    /// `threshold`: anomalous when log₁₀ q exceeds this.
    pub log10_threshold: f64,
    /// Consecutive anomalous episodes that declare a change, 1..=100 (1 =
    /// every anomalous episode).
    pub confirm: usize,
    /// Episodes after a declared change in which no change is declared,
    /// 0..=100000 (0 = none).
    pub refractory_episodes: u64,
    /// Reference transitions needed before testing (≥ 1).
    pub min_transitions: usize,
    /// Reference episodes needed before testing (≥ 1).
    pub min_episodes: usize,
    /// Sliding reference of at most this many episodes (0 = all since the
    /// last alarm).
    pub max_reference_episodes: usize,
    /// Relative ridge λ / mean(diag XᵀX), in [0, 1).
    pub ridge: f64,
    /// Relative variance floor (× the target's mean square), ≥ 0.
    pub var_floor: f64,
    /// Keep the references of up to this many past worlds and recognise a
    /// return to one (module doc, "Past worlds"), 0..=64 (0 = off).
    pub remember_worlds: usize,
    /// With `remember_worlds`: episodes after a change's onset in which a
    /// return is looked for, 1..=100000.
    pub match_window: u64,
    /// Also test the states episodes start from (module doc, "Resets").
    pub reset_test: bool,
}

impl Default for DynamicsResidualConfig {
    fn default() -> Self {
        Self {
            state_dim: 0,
            action_dim: 1,
            action_encoding: ActionEncoding::Raw,
            target: Target::Delta,
            features: Features::Linear,
            rule: ResidualRule::FTest,
            alpha: 0.05,
            bonferroni_n: 1000,
            min_q: 10.0,
            empirical_null: true,
            null_margin: 0.0,
            log10_threshold: 4.0,
            confirm: 1,
            refractory_episodes: 0,
            min_transitions: 300,
            min_episodes: 5,
            max_reference_episodes: 0,
            ridge: 1e-9,
            var_floor: 1e-10,
            remember_worlds: 0,
            match_window: 30,
            reset_test: false,
        }
    }
}

/// Checks the episode rule's options shared by `dynamics-residual` and
/// `transition-table`: `confirm` 1..=100, `refractory_episodes`
/// 0..=100000, `remember_worlds` 0..=64, `match_window` 1..=100000.
pub(crate) fn check_episode_rule(
    confirm: usize,
    refractory_episodes: u64,
    remember_worlds: usize,
    match_window: u64,
) -> Result<()> {
    if !(1..=100).contains(&confirm) {
        return Err(bad("confirm", confirm, "an integer in 1..=100"));
    }
    if refractory_episodes > 100_000 {
        return Err(bad(
            "refractory_episodes",
            refractory_episodes,
            "an integer in 0..=100000",
        ));
    }
    if remember_worlds > 64 {
        return Err(bad(
            "remember_worlds",
            remember_worlds,
            "an integer in 0..=64",
        ));
    }
    if !(1..=100_000).contains(&match_window) {
        return Err(bad(
            "match_window",
            match_window,
            "an integer in 1..=100000",
        ));
    }
    Ok(())
}

impl DynamicsResidualConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        at_most(&[
            ("state_dim", self.state_dim, Limit::Dim),
            ("action_dim", self.action_dim, Limit::Dim),
            (
                "confirm",
                self.confirm,
                Limit::Custom(100, "an integer in 1..=100"),
            ),
            ("min_transitions", self.min_transitions, Limit::Window),
            ("min_episodes", self.min_episodes, Limit::Window),
            (
                "max_reference_episodes",
                self.max_reference_episodes,
                Limit::Window,
            ),
        ])?;
        if self.action_dim < 1 {
            return Err(bad("action_dim", self.action_dim, "an integer >= 1"));
        }
        if self.action_encoding == ActionEncoding::Sign && self.action_dim != 1 {
            return Err(bad(
                "action_dim",
                self.action_dim,
                "1 with action_encoding = sign",
            ));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(bad("alpha", self.alpha, "a number in (0, 1)"));
        }
        if self.bonferroni_n < 1 {
            return Err(bad("bonferroni_n", self.bonferroni_n, "an integer >= 1"));
        }
        if !(self.min_q >= 1.0 && self.min_q.is_finite()) {
            return Err(bad("min_q", self.min_q, "a finite number >= 1"));
        }
        if !(0.0..=10.0).contains(&self.null_margin) {
            return Err(bad("null_margin", self.null_margin, "a number in [0, 10]"));
        }
        if self.null_margin > 0.0 && !(self.rule == ResidualRule::FTest && self.empirical_null) {
            return Err(bad(
                "null_margin",
                self.null_margin,
                "0 unless rule = f-test and empirical_null = true",
            ));
        }
        if !self.log10_threshold.is_finite() {
            return Err(bad(
                "log10_threshold",
                self.log10_threshold,
                "a finite number",
            ));
        }
        if self.min_transitions < 1 {
            return Err(bad(
                "min_transitions",
                self.min_transitions,
                "an integer >= 1",
            ));
        }
        if self.min_episodes < 1 {
            return Err(bad("min_episodes", self.min_episodes, "an integer >= 1"));
        }
        if !(self.ridge >= 0.0 && self.ridge < 1.0) {
            return Err(bad("ridge", self.ridge, "a number in [0, 1)"));
        }
        if !(self.var_floor >= 0.0 && self.var_floor.is_finite()) {
            return Err(bad("var_floor", self.var_floor, "a finite number >= 0"));
        }
        check_episode_rule(
            self.confirm,
            self.refractory_episodes,
            self.remember_worlds,
            self.match_window,
        )
    }

    /// The statistics of the per-episode test of `episode` (actions encoded
    /// as the model takes them) against the reference `model` has been
    /// fitted on, without changing anything: log₁₀ q (the `score` of
    /// [`DynamicsResidual::update`]), the F-test p-value and the empirical
    /// null. `None` while the reference has fewer than `min_transitions`
    /// transitions or `min_episodes` episodes, or when the model gives no
    /// residuals or reference variance. Only `min_transitions`,
    /// `min_episodes` and `var_floor` are used; [`DynamicsResidual`] applies
    /// the rest of the rule.
    pub fn score_episode(
        &self,
        model: &dyn DynamicsModel,
        episode: &[Transition],
    ) -> Option<EpisodeScore> {
        if model.transitions() < self.min_transitions || model.episodes() < self.min_episodes {
            return None;
        }
        let (res, (var, df)) = (model.residuals(episode)?, model.reference_variance()?);
        let d = model.output_dim();
        let ne = episode.len() as f64;
        let floor: Vec<f64> = model
            .target_mean_square()
            .iter()
            .map(|m| self.var_floor * m + 1e-300)
            .collect();
        let mut log_q = f64::NEG_INFINITY;
        let mut p_min: f64 = 1.0;
        let fdist = FisherSnedecor::new(ne, df).ok();
        for k in 0..d {
            let mse = res.iter().map(|r| r[k] * r[k]).sum::<f64>() / ne;
            let q = (mse + floor[k]) / (var[k] + floor[k]);
            log_q = log_q.max(q.log10());
            if let Some(f) = &fdist {
                p_min = p_min.min(f.sf(q));
            }
        }
        Some(EpisodeScore {
            log_q,
            p: (p_min * d as f64).min(1.0),
            f_defined: fdist.is_some(),
            d,
            floor,
            var,
        })
    }

    /// The model the config describes: [`LinearModel`] with `state_dim`
    /// outputs and the encoded action width as inputs.
    fn linear_model(&self, state_dim: usize) -> Box<dyn DynamicsModel> {
        let (_, encoded) = self.action_encoding.widths(self.action_dim);
        Box::new(LinearModel::new(
            state_dim,
            encoded,
            self.features,
            self.target,
            self.ridge,
        ))
    }

    /// Builds the detector with the linear model (no randomness). With
    /// `state_dim` 0 the model is made at the first episode of rows.
    pub fn build(&self, _seed: u64) -> Result<DynamicsResidual> {
        self.check()?;
        let model = (self.state_dim > 0).then(|| self.linear_model(self.state_dim));
        Ok(DynamicsResidual::new(self.clone(), model))
    }

    /// Builds the detector around a given model (the dimension fields are
    /// then unused: the model's action dimension is the raw action width
    /// with `raw`, the number of actions with `one-hot`, and must be 1 with
    /// `sign`).
    pub fn build_with_model(&self, model: Box<dyn DynamicsModel>) -> Result<DynamicsResidual> {
        self.check()?;
        let ad = model.action_dim();
        let fits = match self.action_encoding {
            ActionEncoding::Raw => true,
            ActionEncoding::Sign => ad == 1,
            ActionEncoding::OneHot => ad >= 1,
        };
        if !fits {
            return Err(DetectError::Input(format!(
                "dynamics-residual: a model with {ad} action inputs cannot take action_encoding = {}",
                self.action_encoding.name()
            )));
        }
        Ok(DynamicsResidual::new(self.clone(), Some(model)))
    }
}

/// One episode's test statistics against a reference, from
/// [`DynamicsResidualConfig::score_episode`].
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeScore {
    /// log₁₀ q: the largest over state dimensions d of
    /// log₁₀ (mse_d + f_d)/(σ̂²_d + f_d), f_d the variance floor.
    pub log_q: f64,
    /// The smallest per-dimension F-test p-value × the number of dimensions,
    /// at most 1 (not corrected over episodes); 1 when the F distribution is
    /// not defined.
    pub p: f64,
    /// Whether the F distribution (episode length, reference degrees of
    /// freedom) is defined.
    pub f_defined: bool,
    d: usize,
    floor: Vec<f64>,
    var: Vec<f64>,
}

impl EpisodeScore {
    /// The empirical null: the largest leave-one-episode-out log₁₀ q of the
    /// reference episodes of `model` (the model that was scored against).
    pub fn null_max(&self, model: &dyn DynamicsModel) -> f64 {
        let (floor, var) = (&self.floor, &self.var);
        model
            .loo_mse()
            .iter()
            .map(|m| {
                (0..self.d)
                    .map(|k| ((m[k] + floor[k]) / (var[k] + floor[k])).log10())
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{build_detector, registry::parse_options};

    #[test]
    fn check_names_each_new_field_and_its_range() {
        let ok = DynamicsResidualConfig::default();
        let cases = [
            (
                DynamicsResidualConfig {
                    confirm: 0,
                    ..ok.clone()
                },
                "`confirm`: 0 (allowed: an integer in 1..=100)",
            ),
            (
                DynamicsResidualConfig {
                    confirm: 101,
                    ..ok.clone()
                },
                "`confirm`: 101",
            ),
            (
                DynamicsResidualConfig {
                    null_margin: 10.5,
                    ..ok.clone()
                },
                "`null_margin`: 10.5 (allowed: a number in [0, 10])",
            ),
            (
                DynamicsResidualConfig {
                    null_margin: f64::NAN,
                    ..ok.clone()
                },
                "`null_margin`: NaN",
            ),
            (
                DynamicsResidualConfig {
                    null_margin: 0.9,
                    empirical_null: false,
                    ..ok.clone()
                },
                "(allowed: 0 unless rule = f-test and empirical_null = true)",
            ),
            (
                DynamicsResidualConfig {
                    refractory_episodes: 100_001,
                    ..ok.clone()
                },
                "`refractory_episodes`: 100001 (allowed: an integer in 0..=100000)",
            ),
            (
                DynamicsResidualConfig {
                    action_encoding: ActionEncoding::Sign,
                    action_dim: 2,
                    ..ok.clone()
                },
                "`action_dim`: 2 (allowed: 1 with action_encoding = sign)",
            ),
        ];
        for (cfg, want) in cases {
            let e = cfg.check().unwrap_err().to_string();
            assert!(e.contains(want), "{e}");
        }
        let e = build_detector(
            "dynamics-residual",
            &parse_options(&["action_encoding=signed".into()]).unwrap(),
            0,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("`raw`") && e.contains("`sign`") && e.contains("`one-hot`"),
            "{e}"
        );
    }

    #[test]
    fn actions_are_encoded_as_darl_plus_did() {
        use ActionEncoding::*;
        assert_eq!(Sign.encode(&[1.0], 1), vec![1.0]);
        assert_eq!(Sign.encode(&[0.5], 1), vec![-1.0]);
        assert_eq!(OneHot.encode(&[1.4], 3), vec![0.0, 1.0, 0.0]);
        // Out of range: clamped.
        assert_eq!(OneHot.encode(&[7.0], 3), vec![0.0, 0.0, 1.0]);
        assert_eq!(OneHot.encode(&[-2.0], 3), vec![1.0, 0.0, 0.0]);
        assert_eq!(Raw.encode(&[0.3, -2.0], 2), vec![0.3, -2.0]);
        assert_eq!(OneHot.widths(4), (1, 4));
    }
}
