//! The exact primal active-set solver for `min w'Hw + 2 a'w, sum w = 1, 0 <= w <= 1`
//! (the linear term `a`, the *tilt*, is zero unless the caller gives one: see
//! [`crate::fusion::errors`] for where it comes from).
//!
//! Start from equal weights (feasible) with every gyro free. Each iteration solves the
//! equality-constrained problem on the free set in closed form; if that point has negative
//! weights, step from the current point towards it until the first weight reaches zero and
//! fix that gyro at zero; otherwise move there and check the multipliers of the fixed gyros,
//! `mu_i = 2 ((Hw + a)_i - (w'Hw + a'w))`, freeing the most negative one. Every step lowers the
//! objective, so the loop ends in at most a few passes over the gyros.
//!
//! A singular `H_S` (a gyro with zero variance, two identical gyros) is handled by loading
//! its diagonal with `1e-13 max(diag H)` for that solve and reporting it.

use super::{check_input, check_tilt, fused_variance, objective, WeightError};
use crate::model::linalg::{backward_solve, cholesky_in_place, forward_solve};

/// Result details of one solve (the weights are written to the caller's buffer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// The objective at the solution, `w'Hw + 2 a'w` (`w'Hw` without a tilt).
    pub variance: f64,
    /// Active-set iterations.
    pub iterations: usize,
    /// Whether a singular free block needed diagonal loading.
    pub regularized: bool,
}

/// Reusable solver for one array size; holds its workspace.
#[derive(Debug, Clone)]
pub struct ActiveSetSolver {
    n: usize,
    free: Vec<bool>,
    idx: Vec<usize>,
    chol: Vec<f64>,
    target: Vec<f64>,
    hw: Vec<f64>,
    y: Vec<f64>,
    y_tilt: Vec<f64>,
}

impl ActiveSetSolver {
    /// A solver for `n` gyros.
    pub fn new(n: usize) -> Self {
        ActiveSetSolver {
            n,
            free: vec![true; n],
            idx: Vec::with_capacity(n),
            chol: vec![0.0; n * n],
            target: vec![0.0; n],
            hw: vec![0.0; n],
            y: vec![0.0; n],
            y_tilt: vec![0.0; n],
        }
    }

    /// Solves for the row-major `n x n` covariance `h`, writing the weights into `w`.
    pub fn solve(&mut self, h: &[f64], w: &mut [f64]) -> Result<Solution, WeightError> {
        self.solve_tilted(h, None, w)
    }

    /// Solves `min w'Hw + 2 tilt'w` on the same constraints, writing the weights into `w`.
    /// `None` is a zero tilt, with exactly the arithmetic of [`ActiveSetSolver::solve`].
    pub fn solve_tilted(&mut self, h: &[f64], tilt: Option<&[f64]>, w: &mut [f64]) -> Result<Solution, WeightError> {
        let n = self.n;
        check_input(h, n)?;
        if w.len() != n {
            return Err(WeightError::Shape { len: w.len(), n });
        }
        if let Some(a) = tilt {
            check_tilt(a, n)?;
        }
        let max_diag = (0..n).map(|i| h[i * n + i]).fold(0.0f64, f64::max);
        if !(max_diag > 0.0) {
            // all-zero covariance: every combination has zero variance
            w.iter_mut().for_each(|v| *v = 1.0 / n as f64);
            return Ok(Solution { variance: objective(h, tilt, w), iterations: 0, regularized: true });
        }
        w.iter_mut().for_each(|v| *v = 1.0 / n as f64);
        self.free.iter_mut().for_each(|f| *f = true);
        let mut regularized = false;
        let mut iterations = 0;
        let limit = 10 * n + 10;
        while iterations < limit {
            iterations += 1;
            regularized |= self.free_block_optimum(h, tilt, max_diag);
            // step towards the free-set optimum
            let mut alpha = 1.0;
            let mut blocking = None;
            for i in 0..n {
                if self.free[i] && self.target[i] < 0.0 {
                    let a = w[i] / (w[i] - self.target[i]);
                    if a < alpha {
                        alpha = a;
                        blocking = Some(i);
                    }
                }
            }
            for i in 0..n {
                w[i] += alpha * (self.target[i] - w[i]);
            }
            if let Some(i) = blocking {
                w[i] = 0.0;
                self.free[i] = false;
                continue;
            }
            // at the free-set optimum: release the fixed gyro with the most negative multiplier
            for i in 0..n {
                self.hw[i] = (0..n).map(|j| h[i * n + j] * w[j]).sum();
                if let Some(a) = tilt {
                    self.hw[i] += a[i];
                }
            }
            let nu = match tilt {
                None => fused_variance(h, w),
                Some(a) => fused_variance(h, w) + (0..n).map(|i| a[i] * w[i]).sum::<f64>(),
            };
            let tol = 1e-12 * max_diag;
            let mut release = None;
            let mut worst = -tol;
            for i in 0..n {
                if !self.free[i] && self.hw[i] - nu < worst {
                    worst = self.hw[i] - nu;
                    release = Some(i);
                }
            }
            match release {
                Some(i) => self.free[i] = true,
                None => break,
            }
        }
        // guard the contract against rounding: in [0, 1] and summing to one
        let mut sum = 0.0;
        for v in w.iter_mut() {
            *v = v.clamp(0.0, 1.0);
            sum += *v;
        }
        for v in w.iter_mut() {
            *v /= sum;
        }
        Ok(Solution { variance: objective(h, tilt, w), iterations, regularized })
    }

    /// Writes the equality-constrained optimum on the free set into `target` (zeros
    /// elsewhere): `w_S = H_S^-1 (nu 1 - a_S)` with `nu` such that the weights sum to one.
    /// Returns whether diagonal loading was needed.
    fn free_block_optimum(&mut self, h: &[f64], tilt: Option<&[f64]>, max_diag: f64) -> bool {
        let n = self.n;
        self.idx.clear();
        self.idx.extend((0..n).filter(|&i| self.free[i]));
        let m = self.idx.len();
        let mut loading = 0.0;
        let mut regularized = false;
        loop {
            for (a, &i) in self.idx.iter().enumerate() {
                for (b, &j) in self.idx.iter().enumerate() {
                    self.chol[a * m + b] = h[i * n + j] + if a == b { loading } else { 0.0 };
                }
            }
            if cholesky_in_place(&mut self.chol[..m * m], m, 1e-14 * max_diag) {
                break;
            }
            regularized = true;
            loading = if loading == 0.0 { 1e-13 * max_diag } else { loading * 100.0 };
        }
        // H_S^-1 1 by two triangular solves
        let l = &self.chol[..m * m];
        let y = &mut self.y[..m];
        y.iter_mut().for_each(|v| *v = 1.0);
        forward_solve(l, m, y);
        backward_solve(l, m, y);
        let total: f64 = y.iter().sum();
        self.target.iter_mut().for_each(|v| *v = 0.0);
        match tilt {
            None => {
                for (a, &i) in self.idx.iter().enumerate() {
                    self.target[i] = y[a] / total;
                }
            }
            Some(tilt) => {
                let yt = &mut self.y_tilt[..m];
                for (a, &i) in self.idx.iter().enumerate() {
                    yt[a] = tilt[i];
                }
                forward_solve(l, m, yt);
                backward_solve(l, m, yt);
                let nu = (1.0 + yt.iter().sum::<f64>()) / total;
                for (a, &i) in self.idx.iter().enumerate() {
                    self.target[i] = nu * y[a] - yt[a];
                }
            }
        }
        regularized
    }
}
