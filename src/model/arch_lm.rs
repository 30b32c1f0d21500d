//! Engle's (1982) Lagrange-multiplier test for ARCH effects (the paper's Table 1).
//!
//! Regress `e_t^2` on a constant and `e_{t-1}^2 .. e_{t-q}^2`; `LM = T' R^2 ~ chi2(q)` with
//! `T' = T - q` regression rows. This is statsmodels' `het_arch(e, nlags=q)`: pass the
//! residuals (e.g. the demeaned series) as they should enter the test.

use crate::model::error::{check_finite, ModelError};
use crate::model::{ols, pvalue};

/// The ARCH-LM test result.
#[derive(Debug, Clone, PartialEq)]
pub struct ArchLm {
    /// Lags `q`.
    pub lags: usize,
    /// Regression rows `T - q`.
    pub nobs: usize,
    /// `T' R^2`.
    pub statistic: f64,
    /// `P(chi2(q) >= statistic)`.
    pub p_value: f64,
    /// The F form `(R^2 / q) / ((1 - R^2) / (T' - q - 1))`.
    pub f_statistic: f64,
    /// `P(F(q, T' - q - 1) >= f_statistic)`.
    pub f_p_value: f64,
    /// R^2 of the auxiliary regression.
    pub r2: f64,
}

/// Runs the test with `lags` lags on `resid`.
pub fn arch_lm(resid: &[f64], lags: usize) -> Result<ArchLm, ModelError> {
    check_finite(resid)?;
    if lags == 0 {
        return Err(ModelError::InvalidInput("ARCH-LM needs at least one lag".into()));
    }
    let needed = 2 * lags + 3;
    if resid.len() < needed {
        return Err(ModelError::TooFewSamples { what: "ARCH-LM test", needed, got: resid.len() });
    }
    // the squares are taken as the rows need them (a long series is not copied)
    let e2 = |t: usize| resid[t] * resid[t];
    let k = lags + 1;
    let reg = ols::fit(k, |f| {
        let mut x = vec![1.0; k];
        for t in lags..resid.len() {
            for l in 1..=lags {
                x[l] = e2(t - l);
            }
            f(e2(t), &x);
        }
    });
    let reg = match reg {
        Some(r) if r.sst > 0.0 => r,
        _ => return Err(ModelError::ConstantSeries { series: 0, std: 0.0 }),
    };
    let r2 = reg.r2();
    let nobs = reg.n;
    let statistic = nobs as f64 * r2;
    let df2 = nobs as f64 - k as f64;
    let f_statistic = (r2 / lags as f64) / ((1.0 - r2) / df2);
    Ok(ArchLm {
        lags,
        nobs,
        statistic,
        p_value: pvalue::chi2_sf(statistic, lags as f64),
        f_statistic,
        f_p_value: pvalue::f_sf(f_statistic, lags as f64, df2),
        r2,
    })
}
