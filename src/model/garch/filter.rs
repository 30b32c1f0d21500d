//! Running a GARCH model forward with fixed parameters.

use std::collections::VecDeque;

use super::{GarchParams, GarchSpec};
use crate::model::error::{check_finite, ModelError};
use crate::model::mean::MeanModel;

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
        let mut rec = GarchRecursion::new(self.clone(), spec.mean, backcast);
        let mut residuals = Vec::with_capacity(y.len());
        let mut variance = Vec::with_capacity(y.len() + 1);
        for &v in y {
            let h = rec.variance();
            if let Some(e) = rec.update(Some(v)) {
                residuals.push(e);
                variance.push(h);
            }
        }
        variance.push(rec.variance());
        Ok(GarchFiltered { residuals, variance })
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

/// The variance recursion as a stream: holds `h` for the next observation and takes the
/// observations one by one, so that a window's model can run on through later samples.
/// A missing observation (`None`) advances the recursion with its expectation
/// (`E[eps^2] = h`), so that one lost sample does not end the model.
#[derive(Debug, Clone)]
pub struct GarchRecursion {
    params: GarchParams,
    mean: MeanModel,
    e2: VecDeque<f64>,
    h: VecDeque<f64>,
    next: f64,
    prev_y: Option<f64>,
}

impl GarchRecursion {
    /// Starts from the pre-sample value `backcast` for every lagged `eps^2` and `h`.
    pub fn new(params: GarchParams, mean: MeanModel, backcast: f64) -> Self {
        let e2: VecDeque<f64> = std::iter::repeat_n(backcast, params.alpha.len()).collect();
        let h: VecDeque<f64> = std::iter::repeat_n(backcast, params.beta.len()).collect();
        let mut r = GarchRecursion { params, mean, e2, h, next: 0.0, prev_y: None };
        r.next = r.step_value();
        r
    }

    fn step_value(&self) -> f64 {
        let p = &self.params;
        p.omega
            + p.alpha.iter().zip(&self.e2).map(|(a, e)| a * e).sum::<f64>()
            + p.beta.iter().zip(&self.h).map(|(b, h)| b * h).sum::<f64>()
    }

    /// `h` of the next observation (the one-step-ahead variance).
    pub fn variance(&self) -> f64 {
        self.next
    }

    /// Takes observation `y` (or a missing one) and returns its residual, if it has one
    /// (the random walk's first sample has none, and missing samples have none).
    pub fn update(&mut self, y: Option<f64>) -> Option<f64> {
        let e = match (self.mean, y) {
            (MeanModel::Constant, Some(v)) => Some(v - self.params.mu),
            (MeanModel::Zero, Some(v)) => Some(v),
            (MeanModel::RandomWalk, Some(v)) => {
                let prev = self.prev_y.replace(v);
                match prev {
                    Some(p) => Some(v - p),
                    None => return None,
                }
            }
            (MeanModel::RandomWalk, None) => {
                self.prev_y = None;
                None
            }
            (_, None) => None,
        };
        let h = self.next;
        if !self.e2.is_empty() {
            self.e2.pop_back();
            self.e2.push_front(e.map_or(h, |e| e * e));
        }
        if !self.h.is_empty() {
            self.h.pop_back();
            self.h.push_front(h);
        }
        self.next = self.step_value();
        e
    }
}
