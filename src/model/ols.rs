//! Ordinary least squares for the tests' auxiliary regressions.
//!
//! The regressions here have a handful of columns and thousands of rows, so the design
//! matrix is streamed row by row into `X'X` and `X'y` (no T x k matrix), solved by
//! Cholesky, and the residuals are recomputed in a second pass for an accurate `e'e`.

use nalgebra::{DMatrix, DVector};

/// OLS estimates and fit statistics.
#[derive(Debug, Clone)]
pub(crate) struct Ols {
    /// Coefficients.
    pub beta: Vec<f64>,
    /// `X'X`.
    pub xtx: DMatrix<f64>,
    /// Sum of squared residuals.
    pub ssr: f64,
    /// Total sum of squares about the mean of the regressand.
    pub sst: f64,
    /// Rows used.
    pub n: usize,
}

impl Ols {
    /// Centred R^2.
    pub fn r2(&self) -> f64 {
        1.0 - self.ssr / self.sst
    }
}

/// Fits `y ~ X` where `rows(f)` calls `f(y, x_row)` for every observation, twice (the
/// second pass computes residuals). Returns `None` if `X'X` is singular.
pub(crate) fn fit<R>(k: usize, rows: R) -> Option<Ols>
where
    R: Fn(&mut dyn FnMut(f64, &[f64])),
{
    let mut xtx = DMatrix::<f64>::zeros(k, k);
    let mut xty = DVector::<f64>::zeros(k);
    let mut n = 0usize;
    let mut ysum = 0.0;
    rows(&mut |y, x| {
        for i in 0..k {
            xty[i] += x[i] * y;
            for j in 0..=i {
                xtx[(i, j)] += x[i] * x[j];
            }
        }
        n += 1;
        ysum += y;
    });
    for i in 0..k {
        for j in 0..i {
            xtx[(j, i)] = xtx[(i, j)];
        }
    }
    let beta = xtx.clone().cholesky()?.solve(&xty);
    let ymean = ysum / n as f64;
    let (mut ssr, mut sst) = (0.0, 0.0);
    rows(&mut |y, x| {
        let fitted: f64 = (0..k).map(|i| beta[i] * x[i]).sum();
        ssr += (y - fitted) * (y - fitted);
        sst += (y - ymean) * (y - ymean);
    });
    Some(Ols { beta: beta.iter().copied().collect(), xtx, ssr, sst, n })
}
