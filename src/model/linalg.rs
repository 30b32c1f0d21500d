//! Small dense kernels shared by the estimators.
//!
//! The per-time-step loops of DCC work on n x n matrices with n ~ 6, thousands of times per
//! window; these in-place routines on row-major slices avoid the allocations that
//! nalgebra's dynamic matrices would make inside those loops. Everything else uses nalgebra.

use nalgebra::DMatrix;

use crate::model::error::ModelError;

/// In-place Cholesky `A = L L'` of a row-major n x n matrix; the lower triangle becomes L.
/// Returns `false` if a pivot (before its square root) is not above `min_pivot`.
pub(crate) fn cholesky_in_place(a: &mut [f64], n: usize, min_pivot: f64) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !(d > min_pivot) {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        let inv = 1.0 / d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s * inv;
        }
    }
    true
}

/// Solves `L y = b` in place (L from [`cholesky_in_place`]).
pub(crate) fn forward_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Solves `L' x = y` in place.
pub(crate) fn backward_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Sample covariance of the columns of `z` with the given divisor offset (`ddof`), or the
/// raw second moment `Z'Z / T` when `centre` is false.
pub(crate) fn covariance(z: &DMatrix<f64>, centre: bool, ddof: usize) -> DMatrix<f64> {
    let (t, n) = z.shape();
    let means: Vec<f64> = (0..n).map(|j| if centre { z.column(j).mean() } else { 0.0 }).collect();
    let mut c = DMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..t).map(|r| (z[(r, i)] - means[i]) * (z[(r, j)] - means[j])).sum();
            c[(i, j)] = s / (t - ddof) as f64;
            c[(j, i)] = c[(i, j)];
        }
    }
    c
}

/// The first column of `z` that does not vary (a stuck sensor): its standard deviation is
/// at rounding level relative to its mean and to the spread of the other columns.
pub(crate) fn check_no_constant_column(z: &DMatrix<f64>) -> Result<(), ModelError> {
    let (t, n) = z.shape();
    let stats: Vec<(f64, f64)> = (0..n)
        .map(|j| {
            let col = z.column(j);
            let m = col.mean();
            (m, (col.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / t as f64).sqrt())
        })
        .collect();
    let sd_max = stats.iter().fold(0.0f64, |a, s| a.max(s.1));
    for (j, (m, sd)) in stats.into_iter().enumerate() {
        if !(sd > 1e-12 * (m.abs() + sd_max)) || !(sd > 1e-280) {
            return Err(ModelError::ConstantSeries { series: j, std: sd });
        }
    }
    Ok(())
}

/// Sample correlation matrix of the columns of `z` (numpy's `corrcoef`).
pub(crate) fn correlation(z: &DMatrix<f64>) -> Result<DMatrix<f64>, ModelError> {
    check_no_constant_column(z)?;
    let c = covariance(z, true, 1);
    let n = c.nrows();
    Ok(DMatrix::from_fn(n, n, |i, j| c[(i, j)] / (c[(i, i)] * c[(j, j)]).sqrt()))
}

/// Symmetric inverse square root `V diag(1/sqrt(l)) V'`; `None` unless positive definite.
pub(crate) fn sym_inv_sqrt(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let eig = a.clone().symmetric_eigen();
    if eig.eigenvalues.iter().any(|l| !(*l > 0.0)) {
        return None;
    }
    let d = DMatrix::from_diagonal(&eig.eigenvalues.map(|l| 1.0 / l.sqrt()));
    Some(&eig.eigenvectors * d * eig.eigenvectors.transpose())
}
