//! Running a GARCH model forward with fixed parameters.

use super::likelihood::GarchObjective;
use super::{GarchParams, GarchSpec};
use crate::model::error::{check_finite, ModelError};

/// Residuals and conditional variances of a series under fixed parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct GarchFiltered {
    /// `eps_t`, one per observation the variance model sees (for the random-walk mean the
    /// first sample has no residual, so `residuals[t]` belongs to `y[t + 1]`).
    pub residuals: Vec<f64>,
    /// `h_t` for every residual plus one more: `variance[T]` is the one-step-ahead forecast
    /// `h_{T+1|T}`. Each `h_t` uses data up to `t - 1` only.
    pub variance: Vec<f64>,
}

impl GarchFiltered {
    /// Standardised residuals `eps_t / sqrt(h_t)`.
    pub fn standardized(&self) -> Vec<f64> {
        self.residuals.iter().zip(&self.variance).map(|(e, h)| e / h.sqrt()).collect()
    }

    /// The one-step-ahead variance forecast `h_{T+1|T}`.
    pub fn one_step_forecast(&self) -> f64 {
        *self.variance.last().expect("variance has T + 1 entries")
    }
}

impl GarchParams {
    /// Filters `y` (data units) with these parameters, starting from `backcast` (the
    /// estimation window's, so that a window's model can run on into later samples).
    pub fn filter(&self, spec: &GarchSpec, y: &[f64], backcast: f64) -> Result<GarchFiltered, ModelError> {
        check_finite(y)?;
        if self.alpha.len() != spec.q || self.beta.len() != spec.p {
            return Err(ModelError::InvalidInput(format!(
                "parameters have {} alpha / {} beta, the spec wants {} / {}",
                self.alpha.len(),
                self.beta.len(),
                spec.q,
                spec.p
            )));
        }
        let base = spec.mean.innovations_base(y);
        let obj = GarchObjective { x: &base, backcast, has_mu: spec.mean.has_mu(), q: spec.q, p: spec.p, scores: None };
        let variance = obj.variances(&self.to_theta(spec.mean.has_mu()));
        Ok(GarchFiltered { residuals: spec.mean.residuals(y, self.mu), variance })
    }

    /// Variance forecasts `h_{T+1..T+steps | T}` after a filtered span (`E[eps^2] = h` for
    /// the steps beyond the first).
    pub fn forecast(&self, filtered: &GarchFiltered, steps: usize) -> Vec<f64> {
        let (q, p) = (self.alpha.len(), self.beta.len());
        let mut eps2: Vec<f64> = filtered.residuals.iter().map(|e| e * e).collect();
        let mut h = filtered.variance.clone();
        let t0 = filtered.residuals.len();
        let mut out = Vec::with_capacity(steps);
        for s in 0..steps {
            let t = t0 + s;
            if s > 0 {
                let mut ht = self.omega;
                for i in 0..q {
                    ht += self.alpha[i] * eps2.get(t.wrapping_sub(i + 1)).copied().unwrap_or(h[0]);
                }
                for j in 0..p {
                    ht += self.beta[j] * h.get(t.wrapping_sub(j + 1)).copied().unwrap_or(h[0]);
                }
                h.push(ht);
            }
            out.push(h[t]);
            eps2.push(h[t]);
        }
        out
    }
}
