//! The working-set algebra of the active-set Newton method: constraint rows, the Newton
//! step on the working set, and the positive-definite modification of the Hessian.

use nalgebra::{DMatrix, DVector};

use super::Constraints;

/// Constraint rows `a . x <= c` gathered from bounds and linear constraints.
pub(super) struct Rows {
    pub a: Vec<Vec<f64>>,
    pub c: Vec<f64>,
    /// `Some(i)` for a bound on parameter `i` (so that it can be snapped exactly).
    pub bound_of: Vec<Option<usize>>,
}

impl Rows {
    pub fn new(cons: &Constraints, n: usize) -> Rows {
        let mut rows = Rows { a: Vec::new(), c: Vec::new(), bound_of: Vec::new() };
        for i in 0..n {
            if cons.lower[i].is_finite() {
                let mut a = vec![0.0; n];
                a[i] = -1.0;
                rows.a.push(a);
                rows.c.push(-cons.lower[i]);
                rows.bound_of.push(Some(i));
            }
            if cons.upper[i].is_finite() {
                let mut a = vec![0.0; n];
                a[i] = 1.0;
                rows.a.push(a);
                rows.c.push(cons.upper[i]);
                rows.bound_of.push(Some(i));
            }
        }
        for lc in &cons.linear {
            rows.a.push(lc.coeffs.clone());
            rows.c.push(lc.upper);
            rows.bound_of.push(None);
        }
        rows
    }

    pub fn slack(&self, k: usize, x: &[f64]) -> f64 {
        self.c[k] - dot(&self.a[k], x)
    }

    pub fn is_active(&self, k: usize, x: &[f64]) -> bool {
        self.slack(k, x) <= 1e-12 * (1.0 + self.c[k].abs())
    }
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Places `x` exactly on constraint `k`.
pub(super) fn snap(x: &mut [f64], rows: &Rows, k: usize) {
    match rows.bound_of[k] {
        Some(i) => {
            x[i] = if rows.a[k][i] < 0.0 { -rows.c[k] } else { rows.c[k] };
        }
        None => {
            let a = &rows.a[k];
            let excess = dot(a, x) - rows.c[k];
            let aa = dot(a, a);
            for (xi, ai) in x.iter_mut().zip(a) {
                *xi -= excess * ai / aa;
            }
        }
    }
}

/// The Hessian itself when it is safely positive definite; otherwise the modified Newton
/// matrix `V max(|lambda|, eps) V'` (eigenvalues reflected and floored), which keeps the
/// curvature information along every direction instead of drowning it in a uniform shift.
fn positive_definite_shift(h: &[f64], n: usize) -> DMatrix<f64> {
    let base = DMatrix::from_row_slice(n, n, h);
    let base = (&base + base.transpose()) * 0.5;
    if base.iter().any(|v| !v.is_finite()) {
        return DMatrix::identity(n, n);
    }
    let scale = (0..n).map(|i| base[(i, i)].abs()).fold(0.0, f64::max).max(1e-12);
    if let Some(ch) = base.clone().cholesky() {
        let l = ch.l();
        let min_pivot = (0..n).map(|i| l[(i, i)]).fold(f64::INFINITY, f64::min);
        if min_pivot * min_pivot > 1e-12 * scale {
            return base;
        }
    }
    let eig = base.symmetric_eigen();
    let top = eig.eigenvalues.iter().fold(0.0f64, |m, l| m.max(l.abs())).max(1e-12);
    let floored = eig.eigenvalues.map(|l| l.abs().max(1e-8 * top));
    &eig.eigenvectors * DMatrix::from_diagonal(&floored) * eig.eigenvectors.transpose()
}

/// Newton step on the working set by the null-space method: with `Z` an orthonormal basis
/// of the directions that keep the active constraints, `d = -Z Hr^-1 Z'g` with the reduced
/// Hessian `Hr = Z'HZ` (made positive definite only if it is not: the curvature across the
/// active constraints does not matter), and multipliers from `A'lambda = -(g + H d)`.
/// Modifying the full Hessian instead distorts the free directions whenever the problem
/// would like to cross a bound, and Newton's method then crawls.
pub(super) fn newton_step(
    h: &DMatrix<f64>,
    g: &[f64],
    rows: &Rows,
    working: &[usize],
    n: usize,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let m = working.len();
    let gv = DVector::from_column_slice(g);
    if m == 0 {
        let hm = positive_definite_shift(h.as_slice(), n);
        let d = hm.cholesky()?.solve(&(-&gv));
        return d.iter().all(|v| v.is_finite()).then(|| (d.iter().copied().collect(), Vec::new()));
    }
    let a = DMatrix::from_fn(m, n, |r, c| rows.a[working[r]][c]);
    // projector onto the null space of A, and its eigenvectors with eigenvalue 1
    let aat = &a * a.transpose();
    let aat_inv = aat.clone().try_inverse()?;
    let proj = DMatrix::identity(n, n) - a.transpose() * &aat_inv * &a;
    let eig = proj.symmetric_eigen();
    let keep: Vec<usize> = (0..n).filter(|&i| eig.eigenvalues[i] > 0.5).collect();
    let d = if keep.is_empty() {
        DVector::zeros(n)
    } else {
        let z = DMatrix::from_fn(n, keep.len(), |r, c| eig.eigenvectors[(r, keep[c])]);
        let hr = z.transpose() * h * &z;
        let k = keep.len();
        let hr = (&hr + hr.transpose()) * 0.5;
        let hrm = positive_definite_shift(hr.transpose().as_slice(), k);
        let step = hrm.cholesky()?.solve(&(-(z.transpose() * &gv)));
        z * step
    };
    // A' lambda = -(g + H d)
    let resid = -(&gv + h * &d);
    let lambda = aat_inv * (&a * resid);
    if d.iter().chain(lambda.iter()).any(|v| !v.is_finite()) {
        return None;
    }
    Some((d.iter().copied().collect(), lambda.iter().copied().collect()))
}
