//! The general-bounds minimum-variance QP through Clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

use super::{check_input, WeightError};

/// Solves `min w'Hw, sum w = 1, lower <= w <= upper` for the row-major `n x n` `h`.
///
/// `H` is scaled by its largest diagonal entry before solving (the weights do not change)
/// and the tolerances are tightened to 1e-12, so that results agree with the exact active
/// set to about 1e-9. The returned weights are clamped into their bounds.
pub fn solve_clarabel(h: &[f64], lower: &[f64], upper: &[f64]) -> Result<Vec<f64>, WeightError> {
    let n = lower.len();
    check_input(h, n)?;
    if upper.len() != n {
        return Err(WeightError::Shape {
            len: upper.len(),
            n,
        });
    }
    let (lower_sum, upper_sum) = (lower.iter().sum::<f64>(), upper.iter().sum::<f64>());
    if lower_sum > 1.0 + 1e-12
        || upper_sum < 1.0 - 1e-12
        || lower.iter().zip(upper).any(|(l, u)| l > u)
    {
        return Err(WeightError::Infeasible {
            lower_sum,
            upper_sum,
        });
    }
    let scale = (0..n).map(|i| h[i * n + i]).fold(0.0f64, f64::max);
    let scale = if scale > 0.0 { scale } else { 1.0 };
    let p_rows: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    if j >= i {
                        2.0 * h[i * n + j] / scale
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();
    let p = CscMatrix::from(p_rows.iter().map(|r| r.iter()));
    let q = vec![0.0; n];
    // rows: sum w = 1 (zero cone); w - lower >= 0; upper - w >= 0
    let mut a_rows: Vec<Vec<f64>> = Vec::with_capacity(2 * n + 1);
    a_rows.push(vec![1.0; n]);
    for i in 0..n {
        let mut r = vec![0.0; n];
        r[i] = -1.0;
        a_rows.push(r);
    }
    for i in 0..n {
        let mut r = vec![0.0; n];
        r[i] = 1.0;
        a_rows.push(r);
    }
    let a = CscMatrix::from(a_rows.iter().map(|r| r.iter()));
    let mut b = vec![1.0];
    b.extend(lower.iter().map(|l| -l));
    b.extend_from_slice(upper);
    let cones = [ZeroConeT(1), NonnegativeConeT(2 * n)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-13)
        .tol_gap_rel(1e-13)
        .tol_feas(1e-13)
        .tol_ktratio(1e-10)
        .max_iter(200)
        .build()
        .map_err(|e| WeightError::Solver(e.to_string()))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| WeightError::Solver(format!("{e:?}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        other => return Err(WeightError::Solver(format!("{other:?}"))),
    }
    let w: Vec<f64> = solver
        .solution
        .x
        .iter()
        .zip(lower.iter().zip(upper))
        .map(|(x, (l, u))| x.clamp(*l, *u))
        .collect();
    if w.iter().any(|v| !v.is_finite()) {
        return Err(WeightError::Solver("non-finite solution".into()));
    }
    Ok(w)
}
