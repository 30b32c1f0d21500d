//! Engle and Sheppard's (2001) two-step standard errors for the DCC parameters.
//!
//! Stages 1 and 2 together solve the moment conditions `sum_t g_t = 0` with
//! `g_t = (s1_t(theta), s2_t(theta, phi))`: the GARCH scores of every series and the DCC
//! score. The sandwich `A^-1 B A^-T` with
//!
//! ```text
//! A = [ A11   0  ]    A11 = d2 nll_V / dtheta2 (block diagonal, one block per series)
//!     [ A21  A22 ]    A21 = d2 nll_C / dphi dtheta,  A22 = d2 nll_C / dphi2
//! B = sum_t g_t g_t'
//! ```
//!
//! carries the estimation error of the GARCH parameters into the DCC ones; its `phi` block
//! is the reported covariance.
//!
//! Approximations made: `A11`, `A22` and all scores are analytic; `A21` is a central finite
//! difference of the analytic DCC gradient in each stage-1 parameter (re-filtering that
//! series' `z`); `Qbar` is treated as a function of the stage-1 parameters (re-estimated from
//! `z(theta)` at each perturbation), and its own sampling error, a third estimation step, is
//! not added. The stage-2-only sandwich is returned too, for comparison.

use nalgebra::DMatrix;

use super::fit::{estimate_qbar, row_major, DccFit};
use super::likelihood::DccObjective;
use crate::model::error::ModelError;
use crate::model::garch::likelihood::GarchObjective;
use crate::model::garch::GarchFit;
use crate::model::optimize::Objective;

/// Standard errors of `a` and `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DccStdErrors {
    /// Two-step (Engle-Sheppard) standard error of `a`.
    pub a: f64,
    /// Two-step standard error of `b`.
    pub b: f64,
    /// Two-step covariance of (a, b), row-major.
    pub cov: [f64; 4],
    /// Stage-2-only sandwich standard error of `a` (ignores stage-1 estimation error).
    pub a_stage2_only: f64,
    /// Stage-2-only sandwich standard error of `b`.
    pub b_stage2_only: f64,
}

/// Two-step standard errors for `dcc`, fitted on the standardised residuals of `garch`
/// (one fit per series, same sample).
pub fn two_step_std_errors(garch: &[GarchFit], dcc: &DccFit) -> Result<DccStdErrors, ModelError> {
    let n = garch.len();
    if n < 2 || dcc.qbar.nrows() != n {
        return Err(ModelError::InvalidInput(format!("{n} GARCH fits for a DCC of {} series", dcc.qbar.nrows())));
    }
    let t_len = garch[0].internal.x.len();
    if dcc.scores.is_empty() {
        return Err(ModelError::InvalidInput("the DCC fit kept no scores: fit it with `std_errors: true`".into()));
    }
    if garch.iter().any(|g| g.internal.scores.len() != g.internal.x.len() * g.internal.theta.len()) {
        return Err(ModelError::InvalidInput("a GARCH fit kept no scores: fit it with `std_errors: true`".into()));
    }
    if garch.iter().any(|g| g.internal.x.len() != t_len) || dcc.scores.len() != 2 * t_len {
        return Err(ModelError::InvalidInput("GARCH and DCC fits cover different samples".into()));
    }
    let ks: Vec<usize> = garch.iter().map(|g| g.internal.theta.len()).collect();
    let k1: usize = ks.iter().sum();
    let dim = k1 + 2;
    let phi = [dcc.params.a, dcc.params.b];

    let z_of = |i: usize, theta: &[f64]| -> Vec<f64> {
        let g = &garch[i];
        let s = &g.internal;
        let obj = GarchObjective {
            x: &s.x,
            backcast: s.backcast,
            has_mu: g.spec.mean.has_mu(),
            q: g.spec.q,
            p: g.spec.p,
            scores: None,
        };
        let h = obj.variances(theta);
        let mu = if g.spec.mean.has_mu() { theta[0] } else { 0.0 };
        s.x.iter().zip(&h).map(|(x, h)| (x - mu) / h.sqrt()).collect()
    };
    let base_z: Vec<Vec<f64>> = (0..n).map(|i| z_of(i, &garch[i].internal.theta)).collect();
    let dcc_grad = |cols: &[Vec<f64>]| -> [f64; 2] {
        let z = DMatrix::from_fn(t_len, n, |t, j| cols[j][t]);
        let qbar = estimate_qbar(&z, dcc.spec.qbar);
        let (zr, qr) = (row_major(&z), row_major(&qbar));
        let Ok(mut obj) = DccObjective::new(&zr, n, &qr, dcc.spec.startup) else { return [f64::NAN; 2] };
        let (mut g, mut h) = ([0.0; 2], [0.0; 4]);
        obj.value_grad_hess(&phi, &mut g, &mut h);
        g
    };

    let mut a = DMatrix::<f64>::zeros(dim, dim);
    let mut off = 0;
    for (i, g) in garch.iter().enumerate() {
        let k = ks[i];
        for r in 0..k {
            for c in 0..k {
                a[(off + r, off + c)] = g.internal.hessian[r * k + c];
            }
        }
        // A21 by central differences of the DCC gradient in each stage-1 parameter
        for r in 0..k {
            let theta = &g.internal.theta;
            let step = 1e-5 * theta[r].abs().max(1e-2);
            let mut cols = base_z.clone();
            let mut tp = theta.clone();
            tp[r] += step;
            cols[i] = z_of(i, &tp);
            let gp = dcc_grad(&cols);
            let mut tm = theta.clone();
            tm[r] -= step;
            cols[i] = z_of(i, &tm);
            let gm = dcc_grad(&cols);
            for c in 0..2 {
                a[(k1 + c, off + r)] = (gp[c] - gm[c]) / (2.0 * step);
            }
        }
        off += k;
    }
    for r in 0..2 {
        for c in 0..2 {
            a[(k1 + r, k1 + c)] = dcc.hessian[r * 2 + c];
        }
    }
    let mut scores = DMatrix::<f64>::zeros(t_len, dim);
    let mut off = 0;
    for (i, g) in garch.iter().enumerate() {
        let k = ks[i];
        for t in 0..t_len {
            for c in 0..k {
                scores[(t, off + c)] = g.internal.scores[t * k + c];
            }
        }
        off += k;
    }
    for t in 0..t_len {
        scores[(t, k1)] = dcc.scores[2 * t];
        scores[(t, k1 + 1)] = dcc.scores[2 * t + 1];
    }
    let b = scores.transpose() * &scores;
    let a_inv = a.try_inverse().ok_or(ModelError::NotPositiveDefinite("the two-step Jacobian"))?;
    let v = &a_inv * &b * a_inv.transpose();
    let cov = [v[(k1, k1)], v[(k1, k1 + 1)], v[(k1 + 1, k1)], v[(k1 + 1, k1 + 1)]];

    let a22 = DMatrix::from_row_slice(2, 2, &dcc.hessian);
    let b22 = b.view((k1, k1), (2, 2)).into_owned();
    let (sa, sb) = match a22.try_inverse() {
        Some(inv) => {
            let v2 = &inv * b22 * &inv;
            (v2[(0, 0)].max(0.0).sqrt(), v2[(1, 1)].max(0.0).sqrt())
        }
        None => (f64::NAN, f64::NAN),
    };
    Ok(DccStdErrors { a: cov[0].max(0.0).sqrt(), b: cov[3].max(0.0).sqrt(), cov, a_stage2_only: sa, b_stage2_only: sb })
}
