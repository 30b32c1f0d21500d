//! The general-bounds minimum-variance QP through Clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};

use nalgebra::{DMatrix, DVector};

use super::{check_input, check_tilt, objective, WeightError};

/// Solves `min w'Hw, sum w = 1, lower <= w <= upper` for the row-major `n x n` `h`.
///
/// `H` is scaled by its largest diagonal entry before solving (the weights do not change)
/// and the tolerances are tightened to 1e-13. An interior-point solution stays a little
/// inside its bounds (about 1e-7 on degenerate problems such as a zero-variance gyro), so it
/// is then *polished*, as OSQP does: the bounds it nearly touches are taken as active, the
/// equality-constrained problem on the rest is solved exactly, and the polished point is
/// kept if it is feasible and no worse. See [`BoundedSolution::polished`].
pub fn solve_clarabel(h: &[f64], lower: &[f64], upper: &[f64]) -> Result<BoundedSolution, WeightError> {
    solve_clarabel_tilted(h, None, lower, upper)
}

/// Solves `min w'Hw + 2 tilt'w` on the constraints of [`solve_clarabel`] (`None`: no tilt).
pub fn solve_clarabel_tilted(
    h: &[f64],
    tilt: Option<&[f64]>,
    lower: &[f64],
    upper: &[f64],
) -> Result<BoundedSolution, WeightError> {
    let n = lower.len();
    check_input(h, n)?;
    if let Some(a) = tilt {
        check_tilt(a, n)?;
    }
    if upper.len() != n {
        return Err(WeightError::Shape { len: upper.len(), n });
    }
    let (lower_sum, upper_sum) = (lower.iter().sum::<f64>(), upper.iter().sum::<f64>());
    if lower_sum > 1.0 + 1e-12 || upper_sum < 1.0 - 1e-12 || lower.iter().zip(upper).any(|(l, u)| l > u) {
        return Err(WeightError::Infeasible { lower_sum, upper_sum });
    }
    let scale = (0..n).map(|i| h[i * n + i]).fold(0.0f64, f64::max);
    let scale = if scale > 0.0 { scale } else { 1.0 };
    let p_rows: Vec<Vec<f64>> =
        (0..n).map(|i| (0..n).map(|j| if j >= i { 2.0 * h[i * n + j] / scale } else { 0.0 }).collect()).collect();
    let p = CscMatrix::from(p_rows.iter().map(|r| r.iter()));
    let q: Vec<f64> = match tilt {
        None => vec![0.0; n],
        Some(a) => a.iter().map(|v| 2.0 * v / scale).collect(),
    };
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
    let mut solver =
        DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| WeightError::Solver(format!("{e:?}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        other => return Err(WeightError::Solver(format!("{other:?}"))),
    }
    let w: Vec<f64> =
        solver.solution.x.iter().zip(lower.iter().zip(upper)).map(|(x, (l, u))| x.clamp(*l, *u)).collect();
    if w.iter().any(|v| !v.is_finite()) {
        return Err(WeightError::Solver("non-finite solution".into()));
    }
    let raw_variance = objective(h, tilt, &w);
    if let Some(p) = polish(h, tilt, &w, lower, upper) {
        let v = objective(h, tilt, &p);
        if v <= raw_variance + 1e-12 * scale {
            return Ok(BoundedSolution { weights: p, variance: v, polished: true });
        }
    }
    Ok(BoundedSolution { weights: w, variance: raw_variance, polished: false })
}

/// Weights from [`solve_clarabel`].
#[derive(Debug, Clone, PartialEq)]
pub struct BoundedSolution {
    /// The weights, within their bounds, summing to one.
    pub weights: Vec<f64>,
    /// The objective at the solution, `w'Hw + 2 a'w` (`w'Hw` without a tilt).
    pub variance: f64,
    /// Whether the active-set polish replaced the interior-point solution.
    pub polished: bool,
}

/// Exact solution on the active set guessed from `w`: bounds within 1e-6 are fixed, the
/// free weights solve `[2 H_FF 1; 1' 0] [w_F; nu] = [-2 H_FB w_B - 2 a_F; 1 - sum w_B]`.
fn polish(h: &[f64], tilt: Option<&[f64]>, w: &[f64], lower: &[f64], upper: &[f64]) -> Option<Vec<f64>> {
    let n = w.len();
    let mut out = w.to_vec();
    let mut is_free = vec![false; n];
    for i in 0..n {
        if w[i] - lower[i] < 1e-6 {
            out[i] = lower[i];
        } else if upper[i] - w[i] < 1e-6 {
            out[i] = upper[i];
        } else {
            is_free[i] = true;
        }
    }
    let free: Vec<usize> = (0..n).filter(|&i| is_free[i]).collect();
    let fixed_sum: f64 = (0..n).filter(|&i| !is_free[i]).map(|i| out[i]).sum();
    if free.is_empty() {
        return ((fixed_sum - 1.0).abs() < 1e-12).then_some(out);
    }
    let m = free.len();
    let mut k = DMatrix::<f64>::zeros(m + 1, m + 1);
    let mut rhs = DVector::<f64>::zeros(m + 1);
    for (a, &i) in free.iter().enumerate() {
        for (b, &j) in free.iter().enumerate() {
            k[(a, b)] = 2.0 * h[i * n + j];
        }
        k[(a, m)] = 1.0;
        k[(m, a)] = 1.0;
        rhs[a] = -2.0 * (0..n).filter(|&j| !is_free[j]).map(|j| h[i * n + j] * out[j]).sum::<f64>()
            - 2.0 * tilt.map_or(0.0, |t| t[i]);
    }
    rhs[m] = 1.0 - fixed_sum;
    let sol = k.lu().solve(&rhs)?;
    for (a, &i) in free.iter().enumerate() {
        if !sol[a].is_finite() || sol[a] < lower[i] - 1e-12 || sol[a] > upper[i] + 1e-12 {
            return None;
        }
        out[i] = sol[a].clamp(lower[i], upper[i]);
    }
    Some(out)
}
