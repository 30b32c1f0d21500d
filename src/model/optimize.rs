//! A small Newton optimiser for smooth objectives under linear inequality constraints.
//!
//! Every estimator in [`crate::model`] has a handful of parameters (GARCH(1,1): four, DCC:
//! two), box bounds and one linear constraint (`alpha + beta < 1`). Optima on the boundary
//! are common (`alpha = 0`, `beta = 0`), so a transform to an unconstrained space (which can
//! only approach the boundary) is not good enough, and a general NLP crate would cost more
//! per call than the whole likelihood. This is the textbook primal active-set Newton method:
//! the Newton step is solved on the working set of active constraints, a constraint whose
//! Lagrange multiplier has the wrong sign is released, a step that hits an inactive
//! constraint stops there and adds it, and an Armijo backtracking line search keeps each
//! step a descent. The Hessian is shifted towards positive definiteness when it is not.
//!
//! The optimiser knows nothing about statistics; it minimises what it is given.

use nalgebra::{DMatrix, DVector};

/// What the optimiser needs from a problem: the value, and value with gradient and Hessian.
pub trait Objective {
    /// Number of parameters.
    fn dim(&self) -> usize;
    /// The objective at `x`; `f64::INFINITY` (or NaN) if `x` is not admissible.
    fn value(&mut self, x: &[f64]) -> f64;
    /// The objective with its gradient and (row-major, `dim x dim`) Hessian at `x`.
    fn value_grad_hess(&mut self, x: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64;
}

/// One linear inequality `coeffs . x <= upper`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearConstraint {
    /// Coefficients, one per parameter.
    pub coeffs: Vec<f64>,
    /// Right-hand side.
    pub upper: f64,
}

/// The feasible region: box bounds (use infinities for none) and linear inequalities.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraints {
    /// Lower bound per parameter.
    pub lower: Vec<f64>,
    /// Upper bound per parameter.
    pub upper: Vec<f64>,
    /// Further linear inequalities.
    pub linear: Vec<LinearConstraint>,
}

/// Stopping rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Iteration limit (each iteration evaluates one Hessian).
    pub max_iterations: usize,
    /// Stop when the Newton decrement `-g'd` on the working set is below this.
    pub decrement_tol: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options { max_iterations: 200, decrement_tol: 1e-12 }
    }
}

/// Why the optimiser stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The Newton decrement fell below the tolerance with all multipliers of the right sign:
    /// a (local) constrained optimum.
    Converged,
    /// The line search could not decrease the objective any more although the decrement was
    /// not yet small: the best point found is returned. Usually a flat optimum at the limit
    /// of floating-point resolution.
    Stalled,
    /// The iteration limit was reached.
    MaxIterations,
    /// The objective was not finite at the starting point.
    NonFiniteStart,
    /// Stopped early because this start cannot beat the optimum another start found
    /// (see [`multi_start`]).
    Abandoned,
}

/// Result of [`minimize`].
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Best point found.
    pub x: Vec<f64>,
    /// Objective at `x`.
    pub value: f64,
    /// Newton iterations used.
    pub iterations: usize,
    /// Why it stopped.
    pub reason: StopReason,
    /// The last Newton decrement `-g'd` (how much a further step was expected to gain).
    pub decrement: f64,
    /// The Hessian at `x` (row-major), as the objective returned it.
    pub hessian: Vec<f64>,
}

/// Constraint rows `a . x <= c` gathered from bounds and linear constraints.
struct Rows {
    a: Vec<Vec<f64>>,
    c: Vec<f64>,
    /// `Some(i)` for a bound on parameter `i` (so that it can be snapped exactly).
    bound_of: Vec<Option<usize>>,
}

impl Rows {
    fn new(cons: &Constraints, n: usize) -> Rows {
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

    fn slack(&self, k: usize, x: &[f64]) -> f64 {
        self.c[k] - dot(&self.a[k], x)
    }

    fn is_active(&self, k: usize, x: &[f64]) -> bool {
        self.slack(k, x) <= 1e-12 * (1.0 + self.c[k].abs())
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Moves `x` into the feasible region: clamps to the box, then scales back along each
/// violated linear constraint towards the box's lower corner. Good enough for the
/// simple regions used here (a simplex-like cap on non-negative parameters).
pub fn make_feasible(x: &mut [f64], cons: &Constraints) {
    for i in 0..x.len() {
        x[i] = x[i].clamp(cons.lower[i], cons.upper[i]);
    }
    for lc in &cons.linear {
        let v = dot(&lc.coeffs, x);
        if v > lc.upper {
            // shrink the positive-coefficient part proportionally
            let pos: f64 = lc.coeffs.iter().zip(x.iter()).filter(|(c, _)| **c > 0.0).map(|(c, xi)| c * xi).sum();
            if pos > 0.0 {
                let excess = v - lc.upper;
                let f = ((pos - excess) / pos).max(0.0);
                for (c, xi) in lc.coeffs.iter().zip(x.iter_mut()) {
                    if *c > 0.0 {
                        *xi *= f;
                    }
                }
            }
        }
    }
}

/// Runs [`minimize`] from every start and keeps the best optimum. A run is abandoned as
/// soon as it is evidently not going to beat the best so far: when even a generous
/// extrapolation of its local model, `f - 2 (-g'd)`, stays above the best value (near a
/// minimum the gain still to come is about half the decrement), or when it has come within
/// 1e-2 of the best point, whose basin it is then in. This is a heuristic on a multimodal
/// objective, not a bound; on the reference data it never changed an optimum. Returns the
/// best outcome and the number of runs made.
pub fn multi_start<O: Objective>(
    obj: &mut O,
    cons: &Constraints,
    starts: &[Vec<f64>],
    opts: Options,
) -> Option<(Outcome, usize)> {
    multi_start_from(obj, cons, None, starts, opts)
}

/// [`multi_start`] with an optimum already found (e.g. a warm start's) as the best so far.
pub fn multi_start_from<O: Objective>(
    obj: &mut O,
    cons: &Constraints,
    first: Option<Outcome>,
    starts: &[Vec<f64>],
    opts: Options,
) -> Option<(Outcome, usize)> {
    let mut best: Option<Outcome> = first.filter(|f| f.value.is_finite());
    for s in starts {
        // only a finished optimum may cut other runs short
        let rival = best.as_ref().filter(|b| matches!(b.reason, StopReason::Converged) || b.decrement < 1e-8);
        let out = run(obj, cons, s, opts, rival);
        // an abandoned run was heading for the best one's optimum or a worse one
        if out.value.is_finite()
            && out.reason != StopReason::Abandoned
            && best.as_ref().is_none_or(|b| out.value < b.value)
        {
            best = Some(out);
        }
    }
    best.map(|b| (b, starts.len()))
}

/// Minimises `obj` from the feasible point `x0` (made feasible first if it is not).
pub fn minimize<O: Objective>(obj: &mut O, cons: &Constraints, x0: &[f64], opts: Options) -> Outcome {
    run(obj, cons, x0, opts, None)
}

fn run<O: Objective>(obj: &mut O, cons: &Constraints, x0: &[f64], opts: Options, rival: Option<&Outcome>) -> Outcome {
    let n = obj.dim();
    let rows = Rows::new(cons, n);
    let mut x = x0.to_vec();
    make_feasible(&mut x, cons);
    let mut g = vec![0.0; n];
    let mut h = vec![0.0; n * n];
    let mut f = obj.value_grad_hess(&x, &mut g, &mut h);
    if !f.is_finite() || g.iter().any(|v| !v.is_finite()) {
        return Outcome {
            x,
            value: f,
            iterations: 0,
            reason: StopReason::NonFiniteStart,
            decrement: f64::NAN,
            hessian: h,
        };
    }
    let mut reason = StopReason::MaxIterations;
    let mut iterations = 0;
    let mut trial = vec![0.0; n];
    let mut last_decrement = f64::NAN;
    while iterations < opts.max_iterations {
        iterations += 1;
        let mut working: Vec<usize> = (0..rows.a.len()).filter(|&k| rows.is_active(k, &x)).collect();
        let hfull = DMatrix::from_row_slice(n, n, &h);
        let hfull = (&hfull + hfull.transpose()) * 0.5;
        // Solve the equality-constrained Newton step, releasing wrong-signed multipliers.
        // Newton direction on the working set; a constraint with a negative multiplier is
        // released, but only if the new direction then really leaves it (multiplier
        // estimates are approximate where the reduced Hessian had to be modified)
        let mut pinned: Vec<usize> = Vec::new();
        let d = loop {
            let (d, lambda) = match newton_step(&hfull, &g, &rows, &working, n) {
                Some(s) => s,
                None => {
                    // dependent working set: drop the last constraint and retry
                    working.pop();
                    continue;
                }
            };
            let worst = lambda
                .iter()
                .enumerate()
                .filter(|(i, l)| **l < -1e-12 && !pinned.contains(&working[*i]))
                .min_by(|a, b| a.1.partial_cmp(b.1).unwrap());
            let Some((i, _)) = worst else { break d };
            let k = working[i];
            let mut without = working.clone();
            without.remove(i);
            match newton_step(&hfull, &g, &rows, &without, n) {
                Some((d2, _)) if dot(&rows.a[k], &d2) <= 1e-14 * (1.0 + rows.c[k].abs()) => working = without,
                _ => pinned.push(k),
            }
        };
        let decrement = -dot(&g, &d);
        last_decrement = decrement;
        if !(decrement > opts.decrement_tol) {
            reason = StopReason::Converged;
            break;
        }
        if let Some(r) = rival {
            let hopeless = f - 2.0 * decrement - 1e-9 > r.value;
            let same_basin = x.iter().zip(&r.x).all(|(a, b)| (a - b).abs() <= 1e-2 * (1.0 + b.abs()));
            if iterations > 2 && (hopeless || same_basin) {
                reason = StopReason::Abandoned;
                break;
            }
        }
        // Longest feasible step along d, capped at the full Newton step.
        let mut alpha_max = 1.0;
        let mut blocking = None;
        for k in 0..rows.a.len() {
            if working.contains(&k) {
                continue;
            }
            let ad = dot(&rows.a[k], &d);
            if ad > 0.0 {
                let s = rows.slack(k, &x).max(0.0) / ad;
                if s < alpha_max {
                    alpha_max = s;
                    blocking = Some(k);
                }
            }
        }
        let mut step = alpha_max;
        let mut accepted = false;
        for _ in 0..60 {
            for i in 0..n {
                trial[i] = x[i] + step * d[i];
            }
            if step == alpha_max {
                if let Some(k) = blocking {
                    snap(&mut trial, &rows, k);
                }
            }
            let ft = obj.value(&trial);
            if ft.is_finite() && ft <= f - 1e-4 * step * decrement {
                accepted = true;
                break;
            }
            step *= 0.5;
        }
        if !accepted || step <= 0.0 {
            reason = StopReason::Stalled;
            break;
        }
        // keep tiny rounding violations out of the iterate
        for k in 0..rows.a.len() {
            if rows.slack(k, &trial) < 0.0 {
                snap(&mut trial, &rows, k);
            }
        }
        let f_new = obj.value_grad_hess(&trial, &mut g, &mut h);
        if !f_new.is_finite() {
            reason = StopReason::Stalled;
            break;
        }
        x.copy_from_slice(&trial);
        f = f_new;
    }
    // the final Hessian/gradient belong to x already
    Outcome { x, value: f, iterations, reason, decrement: last_decrement, hessian: h }
}

/// Places `x` exactly on constraint `k`.
fn snap(x: &mut [f64], rows: &Rows, k: usize) {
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
fn newton_step(h: &DMatrix<f64>, g: &[f64], rows: &Rows, working: &[usize], n: usize) -> Option<(Vec<f64>, Vec<f64>)> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A convex quadratic `1/2 x'Px + q'x`.
    struct Quad {
        p: Vec<f64>,
        q: Vec<f64>,
    }

    impl Objective for Quad {
        fn dim(&self) -> usize {
            self.q.len()
        }
        fn value(&mut self, x: &[f64]) -> f64 {
            let n = self.dim();
            let mut v = dot(&self.q, x);
            for i in 0..n {
                for j in 0..n {
                    v += 0.5 * x[i] * self.p[i * n + j] * x[j];
                }
            }
            v
        }
        fn value_grad_hess(&mut self, x: &[f64], g: &mut [f64], h: &mut [f64]) -> f64 {
            let n = self.dim();
            for i in 0..n {
                g[i] = self.q[i] + (0..n).map(|j| self.p[i * n + j] * x[j]).sum::<f64>();
            }
            h.copy_from_slice(&self.p);
            self.value(x)
        }
    }

    #[test]
    fn unconstrained_minimum_is_found() {
        let mut q = Quad { p: vec![2.0, 0.5, 0.5, 1.0], q: vec![-1.0, -1.0] };
        let cons = Constraints { lower: vec![-10.0; 2], upper: vec![10.0; 2], linear: vec![] };
        let out = minimize(&mut q, &cons, &[0.0, 0.0], Options::default());
        // P x = -q  =>  x = (1/7)(1, 6)*... solve exactly
        let det = 2.0 * 1.0 - 0.25;
        let x = [(1.0 * 1.0 - 0.5 * 1.0) / det, (2.0 * 1.0 - 0.5 * 1.0) / det];
        assert_eq!(out.reason, StopReason::Converged);
        assert!((out.x[0] - x[0]).abs() < 1e-12 && (out.x[1] - x[1]).abs() < 1e-12);
    }

    #[test]
    fn optimum_on_a_bound_and_on_a_linear_constraint() {
        // minimise (x-2)^2 + (y-2)^2 s.t. x, y >= 0, x + y <= 1  ->  (0.5, 0.5)
        let mut q = Quad { p: vec![2.0, 0.0, 0.0, 2.0], q: vec![-4.0, -4.0] };
        let cons = Constraints {
            lower: vec![0.0; 2],
            upper: vec![f64::INFINITY; 2],
            linear: vec![LinearConstraint { coeffs: vec![1.0, 1.0], upper: 1.0 }],
        };
        let out = minimize(&mut q, &cons, &[0.1, 0.0], Options::default());
        assert!((out.x[0] - 0.5).abs() < 1e-12 && (out.x[1] - 0.5).abs() < 1e-12, "{:?}", out);
        // minimise (x+1)^2 + (y-0.5)^2  ->  (0, 0.5): x on its lower bound
        let mut q = Quad { p: vec![2.0, 0.0, 0.0, 2.0], q: vec![2.0, -1.0] };
        let out = minimize(&mut q, &cons, &[0.5, 0.4], Options::default());
        assert_eq!(out.x[0], 0.0);
        assert!((out.x[1] - 0.5).abs() < 1e-12);
        // starting on a bound that must be released: from (0, 0) to (0.3, 0.2)
        let mut q = Quad { p: vec![2.0, 0.0, 0.0, 2.0], q: vec![-0.6, -0.4] };
        let out = minimize(&mut q, &cons, &[0.0, 0.0], Options::default());
        assert!((out.x[0] - 0.3).abs() < 1e-12 && (out.x[1] - 0.2).abs() < 1e-12, "{:?}", out);
    }

    #[test]
    fn indefinite_hessian_still_descends() {
        // saddle: x^2 - y^2 on the box [-1, 1]^2 -> minimum at y = +-1, x = 0
        let mut q = Quad { p: vec![2.0, 0.0, 0.0, -2.0], q: vec![0.0, 0.0] };
        let cons = Constraints { lower: vec![-1.0; 2], upper: vec![1.0; 2], linear: vec![] };
        let out = minimize(&mut q, &cons, &[0.5, 0.1], Options::default());
        assert!((out.value + 1.0).abs() < 1e-12, "{:?}", out);
    }

    #[test]
    fn newton_on_a_bound_is_exact_even_if_the_full_hessian_is_indefinite() {
        // the problem wants x0 < 0; on the bound x0 = 0 the reduced problem is a parabola in x1
        let mut q = Quad { p: vec![-1.0, 0.5, 0.5, 2.0], q: vec![6.0, -2.0] };
        let cons = Constraints { lower: vec![0.0, -10.0], upper: vec![10.0, 10.0], linear: vec![] };
        let out = minimize(&mut q, &cons, &[0.0, 5.0], Options::default());
        assert_eq!(out.reason, StopReason::Converged);
        assert!(out.iterations <= 3, "{out:?}");
        assert_eq!(out.x[0], 0.0);
        assert!((out.x[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn make_feasible_respects_the_cap() {
        let cons = Constraints {
            lower: vec![0.0; 2],
            upper: vec![1.0; 2],
            linear: vec![LinearConstraint { coeffs: vec![1.0, 1.0], upper: 0.9 }],
        };
        let mut x = [0.8, 0.4];
        make_feasible(&mut x, &cons);
        assert!(x[0] + x[1] <= 0.9 + 1e-15 && x[0] >= 0.0 && x[1] >= 0.0);
    }
}
