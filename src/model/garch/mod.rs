//! Univariate GARCH(p, q) with Gaussian quasi-maximum likelihood (Bollerslev 1986).
//!
//! Three steps, as in rmgarch: a [`GarchSpec`] says what to fit, [`fit`] estimates it on a
//! series and returns a [`GarchFit`], and [`GarchParams::filter`] runs the fitted model
//! forward over any span with fixed parameters (conditional variances and the one-step-ahead
//! forecast), so that a window's estimates can be carried into the next samples.
//!
//! Conventions (METHOD.md section 2, identical to Python `arch`):
//! - `h_t = omega + sum_i alpha_i eps_{t-i}^2 + sum_j beta_j h_{t-j}`;
//! - pre-sample `eps^2` and `h` are the backcast, computed once from the demeaned data
//!   ([`likelihood::backcast`]);
//! - `omega in [1e-8, 10] var(y)`, `alpha, beta >= 0`, `sum alpha + sum beta <= 1 - 1e-8`.
//!
//! The data are standardised internally (gyro variances are ~1e-3 (deg/s)^2, which leaves
//! an optimiser badly conditioned); parameters, log-likelihood and standard errors are
//! reported in the data's units.

mod filter;
mod fit;
pub mod likelihood;

pub use filter::{GarchFiltered, GarchRecursion};
pub use fit::{fit, fit_many, FitOptions, FitStatus, GarchFit, Start};

use smallvec::{smallvec, SmallVec};

use crate::model::mean::MeanModel;

/// Upper bound on `sum alpha + sum beta`: strictly inside weak stationarity.
pub const MAX_PERSISTENCE: f64 = 1.0 - 1e-8;

/// What to fit: the mean model and the orders.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GarchSpec {
    /// Mean model (default constant).
    pub mean: MeanModel,
    /// ARCH order: the number of `alpha` (lagged squared residuals). METHOD.md's `q`.
    pub q: usize,
    /// GARCH order: the number of `beta` (lagged variances). METHOD.md's `p`.
    pub p: usize,
}

impl Default for GarchSpec {
    fn default() -> Self {
        GarchSpec { mean: MeanModel::Constant, q: 1, p: 1 }
    }
}

impl GarchSpec {
    /// GARCH(1,1) with the given mean model.
    pub fn garch11(mean: MeanModel) -> Self {
        GarchSpec { mean, q: 1, p: 1 }
    }

    /// Number of estimated parameters.
    pub fn n_params(&self) -> usize {
        self.mean.has_mu() as usize + 1 + self.q + self.p
    }
}

/// Coefficients of one kind (`alpha` or `beta`): up to two inline, without an allocation
/// (every window of a long run keeps the parameters of every gyro).
pub type Coefficients = SmallVec<[f64; 2]>;

/// Parameters of a GARCH(p, q), in the data's units (`mu` in the data's unit, `omega` in its
/// square). `mu` is 0 for mean models without it.
#[derive(Debug, Clone, PartialEq)]
pub struct GarchParams {
    /// Constant mean.
    pub mu: f64,
    /// Variance intercept.
    pub omega: f64,
    /// ARCH coefficients `alpha_1..alpha_q`.
    pub alpha: Coefficients,
    /// GARCH coefficients `beta_1..beta_p`.
    pub beta: Coefficients,
}

impl GarchParams {
    /// GARCH(1,1) parameters.
    pub fn garch11(mu: f64, omega: f64, alpha: f64, beta: f64) -> Self {
        GarchParams { mu, omega, alpha: smallvec![alpha], beta: smallvec![beta] }
    }

    /// `sum alpha + sum beta`.
    pub fn persistence(&self) -> f64 {
        self.alpha.iter().sum::<f64>() + self.beta.iter().sum::<f64>()
    }

    /// Unconditional variance `omega / (1 - persistence)` (infinite when integrated).
    pub fn unconditional_variance(&self) -> f64 {
        let p = self.persistence();
        if p < 1.0 {
            self.omega / (1.0 - p)
        } else {
            f64::INFINITY
        }
    }

    /// Flat vector in the likelihood's layout: `[mu], omega, alphas, betas`.
    pub(crate) fn to_theta(&self, has_mu: bool) -> Vec<f64> {
        let mut v = Vec::with_capacity(2 + self.alpha.len() + self.beta.len());
        if has_mu {
            v.push(self.mu);
        }
        v.push(self.omega);
        v.extend_from_slice(&self.alpha);
        v.extend_from_slice(&self.beta);
        v
    }

    pub(crate) fn from_theta(theta: &[f64], spec: &GarchSpec) -> Self {
        let m0 = spec.mean.has_mu() as usize;
        GarchParams {
            mu: if m0 == 1 { theta[0] } else { 0.0 },
            omega: theta[m0],
            alpha: Coefficients::from_slice(&theta[m0 + 1..m0 + 1 + spec.q]),
            beta: Coefficients::from_slice(&theta[m0 + 1 + spec.q..m0 + 1 + spec.q + spec.p]),
        }
    }
}
