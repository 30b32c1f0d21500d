//! Running DCC forward with fixed parameters: `Q_t`, `R_t` and `H_t` over a span.

use nalgebra::DMatrix;

use super::{DccParams, DccStartup};
use crate::model::error::{check_finite, ModelError};

/// The `Q_t` recursion as a stream: holds `Q_t` (the one-step-ahead `Q` for the next
/// observation) and advances one observation at a time. This is what lets a window's
/// parameters be carried over the following samples without recomputing anything.
#[derive(Debug, Clone)]
pub struct DccRecursion {
    params: DccParams,
    n: usize,
    qbar: Vec<f64>,
    q: Vec<f64>,
}

impl DccRecursion {
    /// Starts the recursion: `Q_1` from `qbar` (n x n) by `startup`.
    pub fn new(params: DccParams, qbar: &DMatrix<f64>, startup: DccStartup) -> Self {
        let n = qbar.nrows();
        let qbar_r: Vec<f64> = (0..n * n).map(|k| qbar[(k / n, k % n)]).collect();
        let q = match startup {
            DccStartup::Qbar => qbar_r.clone(),
            DccStartup::ZeroPadded => qbar_r.iter().map(|v| (1.0 - params.a) * v).collect(),
        };
        DccRecursion { params, n, qbar: qbar_r, q }
    }

    /// Number of series.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The current `Q_t` (row-major): the one-step-ahead value for the next observation.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Writes the current correlation `R_t` (row-major) into `out`.
    pub fn correlation_into(&self, out: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            for j in 0..n {
                out[i * n + j] = self.q[i * n + j] / (self.q[i * n + i] * self.q[j * n + j]).sqrt();
            }
        }
        for i in 0..n {
            out[i * n + i] = 1.0;
        }
    }

    /// Writes `H_t = D R_t D` for conditional variances `h` into `out` (row-major).
    pub fn covariance_into(&self, h: &[f64], out: &mut [f64]) {
        self.correlation_into(out);
        let n = self.n;
        for i in 0..n {
            for j in 0..n {
                out[i * n + j] *= (h[i] * h[j]).sqrt();
            }
        }
    }

    /// Takes in an observation with missing components (NaN) and moves to `Q_{t+1}`, using
    /// the expectation `E[z_i z_j] = R_ij` for every pair that involves a missing one.
    pub fn update_partial(&mut self, z: &[f64]) {
        if z.iter().all(|v| v.is_finite()) {
            return self.update(z);
        }
        let (a, b) = (self.params.a, self.params.b);
        let c = 1.0 - a - b;
        let n = self.n;
        let q = self.q.clone();
        for i in 0..n {
            for j in 0..n {
                let k = i * n + j;
                let zz = if z[i].is_finite() && z[j].is_finite() {
                    z[i] * z[j]
                } else {
                    q[k] / (q[i * n + i] * q[j * n + j]).sqrt()
                };
                self.q[k] = c * self.qbar[k] + a * zz + b * q[k];
            }
        }
    }

    /// Takes in observation `z_t` and moves to `Q_{t+1}`.
    pub fn update(&mut self, z: &[f64]) {
        let (a, b) = (self.params.a, self.params.b);
        let c = 1.0 - a - b;
        let n = self.n;
        for i in 0..n {
            for j in 0..n {
                let k = i * n + j;
                self.q[k] = c * self.qbar[k] + a * z[i] * z[j] + b * self.q[k];
            }
        }
    }
}

/// `Q_t` over a span plus the one-step-ahead value.
#[derive(Debug, Clone)]
pub struct DccFiltered {
    /// Number of series.
    pub n: usize,
    /// `Q_1 .. Q_{T+1}`, each n x n row-major, concatenated (`T + 1` matrices: the last is
    /// the forecast for the observation after the span).
    pub q: Vec<f64>,
}

impl DccFiltered {
    /// Number of matrices (`T + 1`).
    pub fn len(&self) -> usize {
        self.q.len() / (self.n * self.n)
    }

    /// Always false: a filtered span holds at least the forecast.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }

    /// `R_t` for step `t` (0-based; `t = T` is the forecast).
    pub fn correlation(&self, t: usize) -> DMatrix<f64> {
        let n = self.n;
        let q = &self.q[t * n * n..(t + 1) * n * n];
        DMatrix::from_fn(n, n, |i, j| if i == j { 1.0 } else { q[i * n + j] / (q[i * n + i] * q[j * n + j]).sqrt() })
    }

    /// `H_t = D_t R_t D_t` for step `t` given the conditional variances `h` at that step.
    pub fn covariance(&self, t: usize, h: &[f64]) -> DMatrix<f64> {
        let r = self.correlation(t);
        DMatrix::from_fn(self.n, self.n, |i, j| r[(i, j)] * (h[i] * h[j]).sqrt())
    }
}

impl DccParams {
    /// Filters the standardised residuals `z` (T x n) with these parameters and `qbar`.
    pub fn filter(
        &self,
        z: &DMatrix<f64>,
        qbar: &DMatrix<f64>,
        startup: DccStartup,
    ) -> Result<DccFiltered, ModelError> {
        check_finite(z.as_slice())?;
        let (t_len, n) = z.shape();
        if qbar.nrows() != n || qbar.ncols() != n {
            return Err(ModelError::InvalidInput(format!(
                "Qbar is {}x{}, the panel has {n} series",
                qbar.nrows(),
                qbar.ncols()
            )));
        }
        let mut rec = DccRecursion::new(*self, qbar, startup);
        let mut q = Vec::with_capacity((t_len + 1) * n * n);
        let mut zt = vec![0.0; n];
        for t in 0..t_len {
            q.extend_from_slice(rec.q());
            for (j, v) in zt.iter_mut().enumerate() {
                *v = z[(t, j)];
            }
            rec.update(&zt);
        }
        q.extend_from_slice(rec.q());
        Ok(DccFiltered { n, q })
    }
}
