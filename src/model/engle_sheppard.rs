//! Engle and Sheppard's (2001) test of constant against dynamic conditional correlation
//! (the paper's Eq. 14), in the textbook form that rmgarch's `DCCtest` implements.
//!
//! Under H0 the correlation is a constant `Rbar`. Whiten the standardised residuals with
//! the symmetric `Rbar^{-1/2}`; then every product `Y_ij,t = w_i,t w_j,t` (i < j) has mean
//! zero and is unpredictable. Pool all pairs into one regression of `Y_ij,t` on a constant
//! and `Y_ij,t-1 .. Y_ij,t-L` (coefficients common to all pairs; each pair loses its first L
//! rows) and test all L + 1 coefficients jointly zero: `stat = b'X'Xb / s2`, `s2 = e'e / N`,
//! `stat ~ chi2(L + 1)`.
//!
//! (rmgarch 1.4 reverses the regression and divides by `sqrt(s2)`; we follow the paper.)

use nalgebra::DMatrix;

use crate::model::error::{check_finite, ModelError};
use crate::model::{linalg, ols, pvalue};

/// Result of the test.
#[derive(Debug, Clone, PartialEq)]
pub struct EngleSheppard {
    /// Lags L.
    pub lags: usize,
    /// Chi-square statistic.
    pub statistic: f64,
    /// Degrees of freedom, L + 1.
    pub df: usize,
    /// `P(chi2(df) >= statistic)`.
    pub p_value: f64,
    /// Regression rows (pairs x (T - L)).
    pub n_rows: usize,
    /// Pooled regression coefficients (constant first).
    pub coefficients: Vec<f64>,
    /// Residual variance `e'e / N`.
    pub sigma2: f64,
}

/// Runs the test on standardised residuals `z` (T rows, one column per series).
pub fn engle_sheppard(z: &DMatrix<f64>, lags: usize) -> Result<EngleSheppard, ModelError> {
    let (t_len, n) = z.shape();
    check_finite(z.as_slice())?;
    if n < 2 {
        return Err(ModelError::InvalidInput("the Engle-Sheppard test needs at least two series".into()));
    }
    if lags == 0 {
        return Err(ModelError::InvalidInput("the Engle-Sheppard test needs at least one lag".into()));
    }
    let needed = lags + 10;
    if t_len < needed {
        return Err(ModelError::TooFewSamples { what: "Engle-Sheppard test", needed, got: t_len });
    }
    let rbar = linalg::correlation(z)?;
    let inv_sqrt =
        linalg::sym_inv_sqrt(&rbar).ok_or(ModelError::NotPositiveDefinite("the sample correlation matrix"))?;
    let w = z * inv_sqrt; // rows w_t' = z_t' Rbar^{-1/2} (symmetric)
    let mut products: Vec<Vec<f64>> = Vec::with_capacity(n * (n - 1) / 2);
    for i in 0..n {
        for j in i + 1..n {
            products.push((0..t_len).map(|t| w[(t, i)] * w[(t, j)]).collect());
        }
    }
    let k = lags + 1;
    let reg = ols::fit(k, |f| {
        let mut x = vec![1.0; k];
        for y in &products {
            for t in lags..t_len {
                for l in 1..=lags {
                    x[l] = y[t - l];
                }
                f(y[t], &x);
            }
        }
    })
    .ok_or(ModelError::NotPositiveDefinite("the Engle-Sheppard regression's X'X"))?;
    let sigma2 = reg.ssr / reg.n as f64;
    let b = nalgebra::DVector::from_column_slice(&reg.beta);
    let statistic = (b.transpose() * &reg.xtx * &b)[(0, 0)] / sigma2;
    Ok(EngleSheppard {
        lags,
        statistic,
        df: k,
        p_value: pvalue::chi2_sf(statistic, k as f64),
        n_rows: reg.n,
        coefficients: reg.beta,
        sigma2,
    })
}
