//! The one-step dynamics model of `dynamics-residual`: the [`Transition`]
//! type, the pluggable [`DynamicsModel`] trait and the built-in
//! [`LinearModel`] (online least squares from per-episode sufficient
//! statistics, so leave-one-episode-out fits are exact and cheap).

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// One transition (s, a, s′).
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// The state.
    pub s: Vec<f64>,
    /// The action. [`super::DynamicsResidual`] takes it raw (a discrete
    /// action as its index) and encodes it per `action_encoding`; a
    /// [`DynamicsModel`] fed directly takes it encoded (±1 or one-hot for
    /// discrete actions).
    pub a: Vec<f64>,
    /// The next state.
    pub s_next: Vec<f64>,
}

impl Transition {
    /// The transitions of rows `s…, a…, s′…` (`sd` state values, `ad`
    /// action values; every row 2·`sd` + `ad` long, as the caller checked).
    pub fn split_rows(rows: &[Vec<f64>], sd: usize, ad: usize) -> Vec<Transition> {
        rows.iter()
            .map(|r| Transition {
                s: r[..sd].to_vec(),
                a: r[sd..sd + ad].to_vec(),
                s_next: r[sd + ad..].to_vec(),
            })
            .collect()
    }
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
    /// An empty model of the same kind and shape (a new world's reference,
    /// while this one is kept as a past world's).
    fn fresh(&self) -> Box<dyn DynamicsModel>;
    /// The p-value of `episode`'s reset states against the reference's
    /// (`reset_test`, the module doc of `resets`); `None` for a model that
    /// keeps no resets, or while the test is undefined.
    fn reset_p(&self, _episode: &[Transition], _var_floor: f64) -> Option<f64> {
        None
    }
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
pub(crate) fn chol_solve(a: &[f64], c: &[f64], p: usize, d: usize, ridge: f64) -> Option<Vec<f64>> {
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
    fn fresh(&self) -> Box<dyn DynamicsModel> {
        Box::new(LinearModel::new(
            self.state_dim,
            self.action_dim,
            self.features,
            self.target,
            self.ridge,
        ))
    }
}
