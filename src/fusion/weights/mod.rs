//! Minimum-variance fusion weights: `min w'Hw  s.t.  sum w = 1, lower <= w <= upper`,
//! optionally with a linear term, `min w'Hw + 2 a'w`: on the plane `sum w = 1` that is the
//! variance under `H + a1' + 1a'`, the form in which the error model of a moving array
//! identifies the gyros' error covariance ([`crate::fusion::errors`]).
//!
//! Two solvers for one problem:
//! - [`ActiveSetSolver`], for the hot path (one solve per output sample): the closed form
//!   `w_S = H_S^-1 1 / (1' H_S^-1 1)` on the free set S inside a primal active-set loop,
//!   for the bounds `0 <= w <= 1` (the upper bound is implied by the others). Allocation-free
//!   after construction, exact to rounding.
//! - [`solve_clarabel`], for general per-gyro bounds (e.g. a maximum weight), by the
//!   interior-point solver Clarabel.
//!
//! Both refuse non-finite input with a typed error, never return NaN, and never return a
//! weight outside its bounds.

mod active_set;
mod clarabel_qp;

pub use active_set::{ActiveSetSolver, Solution};
pub use clarabel_qp::{solve_clarabel, solve_clarabel_tilted, BoundedSolution};

use thiserror::Error;

/// Why no weights could be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WeightError {
    /// The covariance matrix has a NaN or infinite entry.
    #[error("covariance entry {index} is not finite")]
    NonFinite {
        /// Row-major index of the first bad entry.
        index: usize,
    },
    /// Dimensions do not fit.
    #[error("covariance is {len} values, expected {n}x{n}")]
    Shape {
        /// Values given.
        len: usize,
        /// Expected dimension.
        n: usize,
    },
    /// No weights satisfy the bounds and the sum-to-one constraint.
    #[error("the bounds admit no weights summing to one (sum of lower {lower_sum}, sum of upper {upper_sum})")]
    Infeasible {
        /// Sum of lower bounds.
        lower_sum: f64,
        /// Sum of upper bounds.
        upper_sum: f64,
    },
    /// The solver gave up.
    #[error("the QP solver stopped with status {0}")]
    Solver(String),
}

/// Fused variance `w'Hw` for a row-major `H`.
pub fn fused_variance(h: &[f64], w: &[f64]) -> f64 {
    let n = w.len();
    let mut v = 0.0;
    for i in 0..n {
        let row: f64 = (0..n).map(|j| h[i * n + j] * w[j]).sum();
        v += w[i] * row;
    }
    v
}

/// The objective `w'Hw + 2 a'w` (`w'Hw` without a tilt): on `sum w = 1`, the fused variance
/// under `H + a1' + 1a'`.
pub fn objective(h: &[f64], tilt: Option<&[f64]>, w: &[f64]) -> f64 {
    let v = fused_variance(h, w);
    match tilt {
        None => v,
        Some(a) => v + 2.0 * a.iter().zip(w).map(|(a, w)| a * w).sum::<f64>(),
    }
}

pub(crate) fn check_tilt(a: &[f64], n: usize) -> Result<(), WeightError> {
    if a.len() != n {
        return Err(WeightError::Shape { len: a.len(), n });
    }
    match a.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(WeightError::NonFinite { index }),
        None => Ok(()),
    }
}

pub(crate) fn check_input(h: &[f64], n: usize) -> Result<(), WeightError> {
    if h.len() != n * n || n == 0 {
        return Err(WeightError::Shape { len: h.len(), n });
    }
    match h.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(WeightError::NonFinite { index }),
        None => Ok(()),
    }
}
