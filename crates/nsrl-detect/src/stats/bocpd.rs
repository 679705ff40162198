//! Bayesian online change-point detection (Adams & MacKay 2007) with a
//! conjugate Normal–Gamma model per dimension (dimensions independent), a
//! Student-t predictive, a constant hazard H = 1/λ, the full run-length
//! posterior P(r_t | x_{1:t}), the MAP run length and the predictive
//! distribution p(x_{t+1} | x_{1:t}) (thesis Eq. 6.7–6.10).
//!
//! Per run length r the posterior parameters (μ, κ, α, β) update as
//! κ' = κ + 1, μ' = (κμ + x)/(κ + 1), α' = α + ½, β' = β + κ(x − μ)²/(2(κ + 1)),
//! and the predictive of x is Student-t with 2α degrees of freedom, location μ
//! and scale² β(κ + 1)/(ακ). Recursion (log space):
//! growth P(r_t = r + 1, x_{1:t}) = P(r_{t−1} = r, x_{1:t−1}) π_r (1 − H),
//! change P(r_t = 0, x_{1:t}) = Σ_r P(r_{t−1} = r, x_{1:t−1}) π_r H.
//! Run lengths beyond `max_run_length` (0 = keep all) are dropped and the
//! rest renormalised.
//!
//! ```
//! use nsrl_detect::stats::bocpd::{Bocpd, NormalGamma};
//! let mut b = Bocpd::new(1, NormalGamma::default(), 100.0, 0);
//! for t in 0..60 {
//!     b.update(&[if t < 30 { 0.0 } else { 5.0 }]);
//! }
//! // 30 points after the jump the MAP run length counts them.
//! assert_eq!(b.map_run_length(), 30);
//! ```

use serde::{Deserialize, Serialize};
use statrs::function::gamma::ln_gamma;

/// Normal–Gamma prior for one dimension (the same for every dimension).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormalGamma {
    /// Prior mean μ₀.
    pub mu: f64,
    /// Prior pseudo-count of the mean κ₀ > 0.
    pub kappa: f64,
    /// Prior shape α₀ > 0.
    pub alpha: f64,
    /// Prior rate β₀ > 0.
    pub beta: f64,
}

impl Default for NormalGamma {
    /// μ₀ 0, κ₀ 1, α₀ 1, β₀ 1: a weak prior for a standardised stream.
    fn default() -> Self {
        Self {
            mu: 0.0,
            kappa: 1.0,
            alpha: 1.0,
            beta: 1.0,
        }
    }
}

/// The BOCPD state.
#[derive(Debug, Clone)]
pub struct Bocpd {
    dim: usize,
    prior: NormalGamma,
    log_h: f64,
    log_1mh: f64,
    max_run: usize,
    /// log P(r_t = r | x_{1:t}), r = 0..len.
    log_r: Vec<f64>,
    /// Per run length r and dimension: μ, κ, α, β (row r·dim + d).
    mu: Vec<f64>,
    kappa: Vec<f64>,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    /// log p(x_t | x_{1:t−1}) of the last update.
    last_log_pred: f64,
    t: usize,
}

/// Log density of the Student-t with `nu` degrees of freedom, location `loc`
/// and squared scale `s2` at `x`.
fn student_t_logpdf(x: f64, nu: f64, loc: f64, s2: f64) -> f64 {
    let z = (x - loc) * (x - loc) / s2;
    ln_gamma(0.5 * (nu + 1.0))
        - ln_gamma(0.5 * nu)
        - 0.5 * (nu * std::f64::consts::PI * s2).ln()
        - 0.5 * (nu + 1.0) * (z / nu).ln_1p()
}

fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

impl Bocpd {
    /// A detector for `dim`-dimensional points with the given prior, hazard
    /// 1/`lambda` (expected run length λ > 1) and run-length cap (0 = none).
    pub fn new(dim: usize, prior: NormalGamma, lambda: f64, max_run_length: usize) -> Self {
        let h = 1.0 / lambda;
        let mut b = Self {
            dim,
            prior,
            log_h: h.ln(),
            log_1mh: (-h).ln_1p(),
            max_run: max_run_length,
            log_r: Vec::new(),
            mu: Vec::new(),
            kappa: Vec::new(),
            alpha: Vec::new(),
            beta: Vec::new(),
            last_log_pred: 0.0,
            t: 0,
        };
        b.reset();
        b
    }

    /// Back to P(r₀ = 0) = 1 with the prior.
    pub fn reset(&mut self) {
        self.log_r = vec![0.0];
        self.mu = vec![self.prior.mu; self.dim];
        self.kappa = vec![self.prior.kappa; self.dim];
        self.alpha = vec![self.prior.alpha; self.dim];
        self.beta = vec![self.prior.beta; self.dim];
        self.last_log_pred = 0.0;
        self.t = 0;
    }

    /// log π_r = log p(x | run length r), summed over dimensions. The
    /// Student-t's normalising constant depends on α only, which is the same
    /// in every dimension for a given run length, so it is computed once.
    fn log_pred(&self, r: usize, x: &[f64]) -> f64 {
        let i0 = r * self.dim;
        let a = self.alpha[i0];
        let nu = 2.0 * a;
        let same_alpha = self.alpha[i0..i0 + self.dim].iter().all(|&v| v == a);
        if !same_alpha {
            let mut s = 0.0;
            for (d, &xd) in x.iter().enumerate() {
                let i = i0 + d;
                let (mu, k, a, b) = (self.mu[i], self.kappa[i], self.alpha[i], self.beta[i]);
                s += student_t_logpdf(xd, 2.0 * a, mu, b * (k + 1.0) / (a * k));
            }
            return s;
        }
        let c = ln_gamma(0.5 * (nu + 1.0))
            - ln_gamma(0.5 * nu)
            - 0.5 * (nu * std::f64::consts::PI).ln();
        let mut s = self.dim as f64 * c;
        for (d, &xd) in x.iter().enumerate() {
            let i = i0 + d;
            let (mu, k, b) = (self.mu[i], self.kappa[i], self.beta[i]);
            let s2 = b * (k + 1.0) / (a * k);
            let z = (xd - mu) * (xd - mu) / s2;
            s += -0.5 * s2.ln() - 0.5 * (nu + 1.0) * (z / nu).ln_1p();
        }
        s
    }

    /// Feeds one point (length `dim`).
    ///
    /// # Panics
    ///
    /// If `x.len() != dim` (the [`crate::detectors::bocpd::BocpdDetector`]
    /// wrapper checks and returns an error instead).
    #[allow(clippy::needless_range_loop)] // r indexes several parallel arrays
    pub fn update(&mut self, x: &[f64]) {
        assert_eq!(x.len(), self.dim, "BOCPD point has the wrong dimension");
        let n = self.log_r.len();
        let lp: Vec<f64> = (0..n).map(|r| self.log_pred(r, x)).collect();
        let mut new = Vec::with_capacity(n + 1);
        let cp: Vec<f64> = (0..n).map(|r| self.log_r[r] + lp[r] + self.log_h).collect();
        new.push(log_sum_exp(&cp));
        for r in 0..n {
            new.push(self.log_r[r] + lp[r] + self.log_1mh);
        }
        let evidence = log_sum_exp(&new);
        self.last_log_pred = evidence;
        for v in new.iter_mut() {
            *v -= evidence;
        }
        // Posterior parameters: run length 0 gets the prior, r + 1 the update
        // of r by x.
        let d = self.dim;
        let mut mu = Vec::with_capacity((n + 1) * d);
        let mut ka = Vec::with_capacity((n + 1) * d);
        let mut al = Vec::with_capacity((n + 1) * d);
        let mut be = Vec::with_capacity((n + 1) * d);
        for _ in 0..d {
            mu.push(self.prior.mu);
            ka.push(self.prior.kappa);
            al.push(self.prior.alpha);
            be.push(self.prior.beta);
        }
        for r in 0..n {
            for (j, &xj) in x.iter().enumerate() {
                let i = r * d + j;
                let (m, k, a, b) = (self.mu[i], self.kappa[i], self.alpha[i], self.beta[i]);
                mu.push((k * m + xj) / (k + 1.0));
                ka.push(k + 1.0);
                al.push(a + 0.5);
                be.push(b + k * (xj - m) * (xj - m) / (2.0 * (k + 1.0)));
            }
        }
        if self.max_run > 0 && new.len() > self.max_run + 1 {
            new.truncate(self.max_run + 1);
            let z = log_sum_exp(&new);
            for v in new.iter_mut() {
                *v -= z;
            }
            let keep = (self.max_run + 1) * d;
            mu.truncate(keep);
            ka.truncate(keep);
            al.truncate(keep);
            be.truncate(keep);
        }
        self.log_r = new;
        self.mu = mu;
        self.kappa = ka;
        self.alpha = al;
        self.beta = be;
        self.t += 1;
    }

    /// The run-length posterior P(r_t = r | x_{1:t}), r = 0, 1, ….
    pub fn run_length_posterior(&self) -> Vec<f64> {
        self.log_r.iter().map(|v| v.exp()).collect()
    }

    /// The MAP run length (the smallest r on ties).
    pub fn map_run_length(&self) -> usize {
        let mut best = 0;
        for (r, v) in self.log_r.iter().enumerate() {
            if *v > self.log_r[best] {
                best = r;
            }
        }
        best
    }

    /// log p(x_t | x_{1:t−1}) of the last point (the one-step evidence).
    pub fn last_log_predictive(&self) -> f64 {
        self.last_log_pred
    }

    /// log p(x | x_{1:t}) of a candidate next point: the mixture over run
    /// lengths of Student-t predictives (Eq. 6.10).
    pub fn predictive_logpdf(&self, x: &[f64]) -> f64 {
        let v: Vec<f64> = (0..self.log_r.len())
            .map(|r| self.log_r[r] + self.log_pred(r, x))
            .collect();
        log_sum_exp(&v)
    }

    /// Moment-matched Gaussian of the predictive p(x_{t+1} | x_{1:t}): mean
    /// and variance per dimension. A run length with 2α ≤ 2 (infinite
    /// variance) contributes the variance of its scale, β(κ + 1)/(ακ).
    pub fn predictive_moments(&self) -> (Vec<f64>, Vec<f64>) {
        let d = self.dim;
        let mut m = vec![0.0; d];
        let mut s2 = vec![0.0; d];
        for (r, lw) in self.log_r.iter().enumerate() {
            let w = lw.exp();
            for j in 0..d {
                let i = r * d + j;
                let (mu, k, a, b) = (self.mu[i], self.kappa[i], self.alpha[i], self.beta[i]);
                let scale2 = b * (k + 1.0) / (a * k);
                let nu = 2.0 * a;
                let var = if nu > 2.0 {
                    scale2 * nu / (nu - 2.0)
                } else {
                    scale2
                };
                m[j] += w * mu;
                s2[j] += w * (var + mu * mu);
            }
        }
        for j in 0..d {
            s2[j] -= m[j] * m[j];
        }
        (m, s2)
    }

    /// Number of points seen since the last reset.
    pub fn len(&self) -> usize {
        self.t
    }

    /// Whether no point was seen since the last reset.
    pub fn is_empty(&self) -> bool {
        self.t == 0
    }

    /// The dimension of the points.
    pub fn dim(&self) -> usize {
        self.dim
    }
}
