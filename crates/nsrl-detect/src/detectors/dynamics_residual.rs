//! `dynamics-residual`: a model-based change detector. An environment change
//! *is* a change of P(s′ | s, a); a policy change is not. So fit a one-step
//! dynamics model (s, a) → s′ on the agent's own transitions since the last
//! alarm, and test each new episode's residuals against the reference's
//! (findings/dynamics-residual-study.md: F1 1.0 on held-out CartPole-NS seeds
//! where every behaviour, reward and weight-update rule stayed ≤ 0.6).
//!
//! Per new episode e, for each output dimension d:
//! q_d = (mse_{e,d} + f_d) / (σ̂²_d + f_d), mse_{e,d} the episode's mean
//! squared residual under the reference fit, σ̂²_d = RSS_d / (n − p) the
//! reference's residual variance, f_d = `var_floor` × the target's mean
//! square (a relative floor: on noise-free, exactly linear dimensions both
//! are rounding noise). The score is log₁₀ q = max_d log₁₀ q_d.
//!
//! Rules (`rule`):
//! * `f-test` (default; the study's best general rule):
//!   p_d = P(F(n_e, n − p) > q_d); p = min_d p_d × dims (Bonferroni over dimensions); alarm when
//!   p < α / `bonferroni_n` (Bonferroni over a run of that many episodes)
//!   **and** q > `min_q` (minimum effect) **and**, with `empirical_null`,
//!   log₁₀ q above every reference episode's leave-one-episode-out log₁₀ q.
//!   The reported p-value is min(1, p × `bonferroni_n`).
//! * `threshold`: alarm when log₁₀ q > `log10_threshold` (the study's simple
//!   rule, 4 on noise-free CartPole).
//!
//! No test until the reference holds at least `min_transitions` transitions
//! from at least `min_episodes` episodes; episodes that do not alarm join the
//! reference; on an alarm the reference is cleared and the alarming episode
//! starts the new one. `max_reference_episodes` > 0 keeps a sliding
//! reference of that many episodes.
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

use crate::decision::{Decision, Detector, Structure};
use crate::error::{bad, DetectError, Result};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, FisherSnedecor};
use std::collections::VecDeque;

/// One transition (s, a, s′).
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// The state.
    pub s: Vec<f64>,
    /// The action (encode discrete actions as ±1 or one-hot).
    pub a: Vec<f64>,
    /// The next state.
    pub s_next: Vec<f64>,
}

/// A one-step dynamics model fitted on a reference set of episodes.
pub trait DynamicsModel: Send + std::fmt::Debug {
    /// Output dimensions (residual components) = the state dimension.
    fn output_dim(&self) -> usize;
    /// The action dimension the model expects.
    fn action_dim(&self) -> usize;
    /// Number of fitted parameters per output (for degrees of freedom).
    fn n_params(&self) -> usize;
    /// Residuals (target − prediction) of each transition under the current
    /// fit, row per transition; `None` while the model cannot predict.
    fn residuals(&self, episode: &[Transition]) -> Option<Vec<Vec<f64>>>;
    /// Adds an episode to the reference and refits.
    fn add_episode(&mut self, episode: &[Transition]);
    /// Drops the oldest reference episode and refits.
    fn remove_oldest(&mut self);
    /// The reference's residual variance per output and its degrees of
    /// freedom; `None` while undefined.
    fn reference_variance(&self) -> Option<(Vec<f64>, f64)>;
    /// The target's mean square per output over the reference (for the
    /// relative variance floor).
    fn target_mean_square(&self) -> Vec<f64>;
    /// Leave-one-episode-out mean squared residuals per reference episode
    /// and output.
    fn loo_mse(&self) -> Vec<Vec<f64>>;
    /// Empties the reference.
    fn clear(&mut self);
    /// Transitions in the reference.
    fn transitions(&self) -> usize;
    /// Episodes in the reference.
    fn episodes(&self) -> usize;
}

/// What the linear model predicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Target {
    /// s′ − s.
    Delta,
    /// s′.
    Next,
}

/// The regressors of the least-squares model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Features {
    /// (s, a, 1).
    Linear,
    /// (s, a, all products u_i u_j for i ≤ j of u = (s, a), 1): second-order
    /// terms absorb much of a smooth system's misfit.
    Quadratic,
}

/// Sufficient statistics of least squares: XᵀX (p × p), XᵀY (p × d), Σy²
/// per output, n.
#[derive(Debug, Clone)]
struct Suff {
    xtx: Vec<f64>,
    xty: Vec<f64>,
    yy: Vec<f64>,
    n: usize,
}

impl Suff {
    fn zeros(p: usize, d: usize) -> Self {
        Self {
            xtx: vec![0.0; p * p],
            xty: vec![0.0; p * d],
            yy: vec![0.0; d],
            n: 0,
        }
    }
    fn add(&mut self, o: &Suff, sign: f64) {
        for (a, b) in self.xtx.iter_mut().zip(&o.xtx) {
            *a += sign * b;
        }
        for (a, b) in self.xty.iter_mut().zip(&o.xty) {
            *a += sign * b;
        }
        for (a, b) in self.yy.iter_mut().zip(&o.yy) {
            *a += sign * b;
        }
        if sign > 0.0 {
            self.n += o.n;
        } else {
            self.n -= o.n;
        }
    }
}

/// Solves (A + λ I) B = C for symmetric positive definite A (p × p) and
/// C (p × d) by Cholesky; `None` if not positive definite.
fn chol_solve(a: &[f64], c: &[f64], p: usize, d: usize, ridge: f64) -> Option<Vec<f64>> {
    let tr: f64 = (0..p).map(|i| a[i * p + i]).sum::<f64>() / p as f64;
    let lam = ridge * tr.max(1e-300);
    let mut l = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..=i {
            let mut s = a[i * p + j] + if i == j { lam } else { 0.0 };
            for k in 0..j {
                s -= l[i * p + k] * l[j * p + k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * p + i] = s.sqrt();
            } else {
                l[i * p + j] = s / l[j * p + j];
            }
        }
    }
    let mut b = c.to_vec();
    for col in 0..d {
        // forward: L z = c
        for i in 0..p {
            let mut s = b[i * d + col];
            for k in 0..i {
                s -= l[i * p + k] * b[k * d + col];
            }
            b[i * d + col] = s / l[i * p + i];
        }
        // backward: Lᵀ x = z
        for i in (0..p).rev() {
            let mut s = b[i * d + col];
            for k in i + 1..p {
                s -= l[k * p + i] * b[k * d + col];
            }
            b[i * d + col] = s / l[i * p + i];
        }
    }
    Some(b)
}

/// Online least squares of the target on (s, a, 1).
#[derive(Debug, Clone)]
pub struct LinearModel {
    state_dim: usize,
    action_dim: usize,
    features: Features,
    target: Target,
    ridge: f64,
    episodes: VecDeque<Suff>,
    total: Suff,
    coef: Option<Vec<f64>>,
}

impl LinearModel {
    /// A model for the given dimensions, regressors, target and relative
    /// ridge.
    pub fn new(
        state_dim: usize,
        action_dim: usize,
        features: Features,
        target: Target,
        ridge: f64,
    ) -> Self {
        let u = state_dim + action_dim;
        let p = match features {
            Features::Linear => u + 1,
            Features::Quadratic => u + u * (u + 1) / 2 + 1,
        };
        Self {
            state_dim,
            action_dim,
            features,
            target,
            ridge,
            episodes: VecDeque::new(),
            total: Suff::zeros(p, state_dim),
            coef: None,
        }
    }

    fn p(&self) -> usize {
        let u = self.state_dim + self.action_dim;
        match self.features {
            Features::Linear => u + 1,
            Features::Quadratic => u + u * (u + 1) / 2 + 1,
        }
    }

    fn features(&self, t: &Transition, x: &mut Vec<f64>, y: &mut Vec<f64>) {
        x.clear();
        x.extend_from_slice(&t.s);
        x.extend_from_slice(&t.a);
        if self.features == Features::Quadratic {
            let u = self.state_dim + self.action_dim;
            for i in 0..u {
                for j in i..u {
                    x.push(x[i] * x[j]);
                }
            }
        }
        x.push(1.0);
        y.clear();
        match self.target {
            Target::Delta => y.extend(t.s_next.iter().zip(&t.s).map(|(b, a)| b - a)),
            Target::Next => y.extend_from_slice(&t.s_next),
        }
    }

    #[allow(clippy::needless_range_loop)] // index loops mirror the matrix algebra
    fn suff(&self, ep: &[Transition]) -> Suff {
        let (p, d) = (self.p(), self.state_dim);
        let mut s = Suff::zeros(p, d);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for t in ep {
            self.features(t, &mut x, &mut y);
            for i in 0..p {
                for j in 0..p {
                    s.xtx[i * p + j] += x[i] * x[j];
                }
                for k in 0..d {
                    s.xty[i * d + k] += x[i] * y[k];
                }
            }
            for k in 0..d {
                s.yy[k] += y[k] * y[k];
            }
            s.n += 1;
        }
        s
    }

    fn refit(&mut self) {
        self.coef = if self.total.n > 0 {
            chol_solve(
                &self.total.xtx,
                &self.total.xty,
                self.p(),
                self.state_dim,
                self.ridge,
            )
        } else {
            None
        };
    }

    /// RSS per output of statistics `s` under coefficients `b`.
    fn rss(&self, s: &Suff, b: &[f64]) -> Vec<f64> {
        let (p, d) = (self.p(), self.state_dim);
        (0..d)
            .map(|k| {
                let mut v = s.yy[k];
                for i in 0..p {
                    v -= 2.0 * b[i * d + k] * s.xty[i * d + k];
                    let mut row = 0.0;
                    for j in 0..p {
                        row += s.xtx[i * p + j] * b[j * d + k];
                    }
                    v += b[i * d + k] * row;
                }
                v.max(0.0)
            })
            .collect()
    }
}

impl DynamicsModel for LinearModel {
    fn output_dim(&self) -> usize {
        self.state_dim
    }
    fn action_dim(&self) -> usize {
        self.action_dim
    }
    fn n_params(&self) -> usize {
        self.p()
    }
    fn residuals(&self, episode: &[Transition]) -> Option<Vec<Vec<f64>>> {
        let b = self.coef.as_ref()?;
        let (p, d) = (self.p(), self.state_dim);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        Some(
            episode
                .iter()
                .map(|t| {
                    self.features(t, &mut x, &mut y);
                    (0..d)
                        .map(|k| y[k] - (0..p).map(|i| x[i] * b[i * d + k]).sum::<f64>())
                        .collect()
                })
                .collect(),
        )
    }
    fn add_episode(&mut self, episode: &[Transition]) {
        let s = self.suff(episode);
        self.total.add(&s, 1.0);
        self.episodes.push_back(s);
        self.refit();
    }
    fn remove_oldest(&mut self) {
        if let Some(s) = self.episodes.pop_front() {
            self.total.add(&s, -1.0);
            self.refit();
        }
    }
    fn reference_variance(&self) -> Option<(Vec<f64>, f64)> {
        let b = self.coef.as_ref()?;
        let df = self.total.n as f64 - self.p() as f64;
        if df < 1.0 {
            return None;
        }
        Some((
            self.rss(&self.total, b).iter().map(|r| r / df).collect(),
            df,
        ))
    }
    fn target_mean_square(&self) -> Vec<f64> {
        self.total
            .yy
            .iter()
            .map(|v| v / self.total.n.max(1) as f64)
            .collect()
    }
    fn loo_mse(&self) -> Vec<Vec<f64>> {
        let (p, d) = (self.p(), self.state_dim);
        let mut out = Vec::with_capacity(self.episodes.len());
        for e in &self.episodes {
            if e.n == 0 {
                continue;
            }
            let mut rest = self.total.clone();
            rest.add(e, -1.0);
            if let Some(b) = chol_solve(&rest.xtx, &rest.xty, p, d, self.ridge) {
                out.push(self.rss(e, &b).iter().map(|r| r / e.n as f64).collect());
            }
        }
        out
    }
    fn clear(&mut self) {
        self.episodes.clear();
        self.total = Suff::zeros(self.p(), self.state_dim);
        self.coef = None;
    }
    fn transitions(&self) -> usize {
        self.total.n
    }
    fn episodes(&self) -> usize {
        self.episodes.len()
    }
}

/// The decision rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResidualRule {
    /// Per-episode F-test (Bonferroni) + minimum effect + empirical null.
    FTest,
    /// log₁₀ q above a fixed threshold.
    Threshold,
}

/// Configuration of [`DynamicsResidual`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicsResidualConfig {
    /// State dimension; 0 = infer from the row width (rows only) as
    /// (width − action_dim) / 2.
    pub state_dim: usize,
    /// Action dimension (≥ 1).
    pub action_dim: usize,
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
    /// `threshold`: alarm when log₁₀ q exceeds this.
    pub log10_threshold: f64,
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
}

impl Default for DynamicsResidualConfig {
    fn default() -> Self {
        Self {
            state_dim: 0,
            action_dim: 1,
            target: Target::Delta,
            features: Features::Linear,
            rule: ResidualRule::FTest,
            alpha: 0.05,
            bonferroni_n: 1000,
            min_q: 10.0,
            empirical_null: true,
            log10_threshold: 4.0,
            min_transitions: 300,
            min_episodes: 5,
            max_reference_episodes: 0,
            ridge: 1e-9,
            var_floor: 1e-10,
        }
    }
}

impl DynamicsResidualConfig {
    /// Checks every field's range.
    pub fn check(&self) -> Result<()> {
        if self.action_dim < 1 {
            return Err(bad("action_dim", self.action_dim, "an integer >= 1"));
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
        Ok(())
    }

    /// The statistics of the per-episode test of `episode` against the
    /// reference `model` has been fitted on, without changing anything:
    /// log₁₀ q (the `score` of [`DynamicsResidual::update`]), the F-test
    /// p-value and the empirical null. `None` while the reference has fewer
    /// than `min_transitions` transitions or `min_episodes` episodes, or when
    /// the model gives no residuals or reference variance. The `rule`,
    /// `alpha`, `bonferroni_n`, `min_q` and `empirical_null` fields are not
    /// used: the caller applies the rule (darl-plus applies its own).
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

    /// Builds the detector with the linear model (no randomness). With
    /// `state_dim` 0 the model is made at the first episode.
    pub fn build(&self, _seed: u64) -> Result<DynamicsResidual> {
        self.check()?;
        let model: Option<Box<dyn DynamicsModel>> = (self.state_dim > 0).then(|| {
            Box::new(LinearModel::new(
                self.state_dim,
                self.action_dim,
                self.features,
                self.target,
                self.ridge,
            )) as Box<dyn DynamicsModel>
        });
        Ok(DynamicsResidual {
            cfg: self.clone(),
            model,
            last: Decision::NONE,
        })
    }

    /// Builds the detector around a given model (the dimension fields are
    /// then unused).
    pub fn build_with_model(&self, model: Box<dyn DynamicsModel>) -> Result<DynamicsResidual> {
        self.check()?;
        Ok(DynamicsResidual {
            cfg: self.clone(),
            model: Some(model),
            last: Decision::NONE,
        })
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

/// The dynamics-residual detector.
#[derive(Debug)]
pub struct DynamicsResidual {
    cfg: DynamicsResidualConfig,
    model: Option<Box<dyn DynamicsModel>>,
    last: Decision,
}

impl DynamicsResidual {
    /// Feeds one episode's transitions. Score and extent = log₁₀ q.
    pub fn update(&mut self, episode: &[Transition]) -> Result<Decision> {
        if episode.is_empty() {
            self.last = Decision::NONE;
            return Ok(self.last);
        }
        let model = self.model.as_mut().ok_or_else(|| {
            DetectError::Input("dynamics-residual: state_dim is 0 and no model was given".into())
        })?;
        let d = model.output_dim();
        let ad = model.action_dim();
        for (i, t) in episode.iter().enumerate() {
            if t.a.len() != ad
                || t.a
                    .iter()
                    .chain(&t.s)
                    .chain(&t.s_next)
                    .any(|v| !v.is_finite())
            {
                return Err(DetectError::Input(format!(
                    "dynamics-residual: transition {i} has an action of {} values (expected {ad}) or a non-finite value",
                    t.a.len()
                )));
            }
            if t.s.len() != d || t.s_next.len() != d {
                return Err(DetectError::Input(format!(
                    "dynamics-residual: transition {i} has states of {} and {} values, expected {d}",
                    t.s.len(),
                    t.s_next.len()
                )));
            }
        }
        let cfg = &self.cfg;
        let mut dec = Decision::NONE;
        if let Some(sc) = cfg.score_episode(&**model, episode) {
            let log_q = sc.log_q;
            dec.score = Some(log_q);
            dec.extent = Some(log_q);
            dec.changed = match cfg.rule {
                ResidualRule::Threshold => log_q > cfg.log10_threshold,
                ResidualRule::FTest => {
                    let p = sc.p;
                    let p_adj = (p * cfg.bonferroni_n as f64).min(1.0);
                    dec.p_value = Some(p_adj);
                    let mut alarm =
                        p < cfg.alpha / cfg.bonferroni_n as f64 && log_q > cfg.min_q.log10();
                    if alarm && cfg.empirical_null {
                        alarm = log_q > sc.null_max(&**model);
                    }
                    alarm
                }
            };
        }
        if dec.changed {
            model.clear();
        }
        model.add_episode(episode);
        if cfg.max_reference_episodes > 0 {
            while model.episodes() > cfg.max_reference_episodes {
                model.remove_oldest();
            }
        }
        self.last = dec;
        Ok(dec)
    }

    /// Feeds one episode as rows `s…, a…, s′…`.
    pub fn update_flat(&mut self, rows: &[Vec<f64>]) -> Result<Decision> {
        let w = rows.first().map_or(0, |r| r.len());
        if self.model.is_none() {
            let ad = self.cfg.action_dim;
            if w <= ad || !(w - ad).is_multiple_of(2) {
                return Err(DetectError::Input(format!(
                    "dynamics-residual: rows of {w} data columns cannot be s…, a…, s′… with action_dim {ad}; set state_dim and action_dim"
                )));
            }
            let sd = (w - ad) / 2;
            self.model = Some(Box::new(LinearModel::new(
                sd,
                ad,
                self.cfg.features,
                self.cfg.target,
                self.cfg.ridge,
            )));
        }
        let sd = self.model.as_ref().map_or(0, |m| m.output_dim());
        let ad = self.cfg.action_dim;
        if w != 2 * sd + ad {
            return Err(DetectError::Input(format!(
                "dynamics-residual: rows have {w} data columns, expected 2·state_dim + action_dim = {}",
                2 * sd + ad
            )));
        }
        let ep: Vec<Transition> = rows
            .iter()
            .map(|r| Transition {
                s: r[..sd].to_vec(),
                a: r[sd..sd + ad].to_vec(),
                s_next: r[sd + ad..].to_vec(),
            })
            .collect();
        self.update(&ep)
    }

    /// The model, once made.
    pub fn model(&self) -> Option<&dyn DynamicsModel> {
        self.model.as_deref()
    }

    /// Forgets everything seen.
    pub fn reset(&mut self) {
        if let Some(m) = self.model.as_mut() {
            m.clear();
        }
        self.last = Decision::NONE;
    }
}

decision_accessors!(DynamicsResidual);

impl Detector for DynamicsResidual {
    fn id(&self) -> &'static str {
        "dynamics-residual"
    }
    fn structure(&self) -> Structure {
        Structure::PerEpisode
    }
    fn width(&self) -> Option<usize> {
        (self.cfg.state_dim > 0).then(|| 2 * self.cfg.state_dim + self.cfg.action_dim)
    }
    fn update_rows(&mut self, rows: &[Vec<f64>]) -> Result<Decision> {
        self.update_flat(rows)
    }
    fn last_decision(&self) -> Decision {
        self.last
    }
    fn reset(&mut self) {
        DynamicsResidual::reset(self)
    }
}
