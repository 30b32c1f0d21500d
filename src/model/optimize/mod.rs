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
//! Each run is a state machine (`run.rs`) fed with evaluations, so that several runs from
//! different starts can also advance side by side, their points evaluated in one pass
//! over the data ([`multi_start_lanes`]).
//!
//! The optimiser knows nothing about statistics; it minimises what it is given.

mod active_set;
mod lanes;
mod run;

pub use lanes::{multi_start_lanes, LaneObjective, LANES};

use active_set::dot;
use run::{Need, Run};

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
    /// When a run of a multi-start may be abandoned for a better optimum found before.
    pub abandon_after: AbandonAfter,
}

impl Default for Options {
    fn default() -> Self {
        Options { max_iterations: 200, decrement_tol: 1e-12, abandon_after: AbandonAfter::Steps(1) }
    }
}

/// When a run of a multi-start may be abandoned (see [`multi_start`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AbandonAfter {
    /// After more than this many Newton steps of its own.
    Steps(usize),
    /// After more Newton steps than the rival took: runs advanced side by side
    /// ([`multi_start_lanes`]) then end the same whether they started before or after the
    /// rival finished. (Judged earlier, packed GARCH runs lost optima the runs that had
    /// started beside the rival found.)
    RivalSteps,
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
    /// The Hessian (row-major) as the objective returned it at the last point where
    /// derivatives were evaluated: `x`, or the point one final Newton step before it.
    pub hessian: Vec<f64>,
}

impl Outcome {
    /// Whether this run's result replaces `best` in a multi-start: finite, not abandoned
    /// (an abandoned run was heading for the best one's optimum or a worse one), and
    /// strictly lower (ties keep the earlier start).
    pub fn improves_on(&self, best: Option<&Outcome>) -> bool {
        self.value.is_finite() && self.reason != StopReason::Abandoned && best.is_none_or(|b| self.value < b.value)
    }

    /// Whether it may cut other runs short: only a finished optimum may.
    pub fn may_cut_short(&self) -> bool {
        matches!(self.reason, StopReason::Converged) || self.decrement < 1e-8
    }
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

/// Runs [`minimize`] from every start and keeps the best optimum. After the steps that
/// [`Options::abandon_after`] allows (by default, from its second Newton step on), a run
/// is abandoned as soon as it is evidently not going to beat the best so far: when even a generous extrapolation of its local model, `f - 2 (-g'd)`, stays
/// above the best value (near a minimum the gain still to come is about half the
/// decrement), or when it has come within 1e-2 of the best point, whose basin it is then
/// in. This is a heuristic on a multimodal objective, not a bound; on the reference data,
/// and on four simulated 6-hour arrays (17,000 GARCH and 2,800 DCC fits), it changed no
/// optimum against letting every run take three steps first. Returns the best outcome and
/// the number of runs made.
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
        let rival = best.as_ref().filter(|b| b.may_cut_short());
        let out = drive(obj, Run::new(cons, s, opts), rival);
        if out.improves_on(best.as_ref()) {
            best = Some(out);
        }
    }
    best.map(|b| (b, starts.len()))
}

/// Minimises `obj` from the feasible point `x0` (made feasible first if it is not).
pub fn minimize<O: Objective>(obj: &mut O, cons: &Constraints, x0: &[f64], opts: Options) -> Outcome {
    drive(obj, Run::new(cons, x0, opts), None)
}

/// Runs `run` to its end, one objective call at a time.
fn drive<O: Objective>(obj: &mut O, mut run: Run, rival: Option<&Outcome>) -> Outcome {
    let n = obj.dim();
    let (mut g, mut h) = (vec![0.0; n], vec![0.0; n * n]);
    loop {
        match run.need() {
            Need::ValueGradHess => {
                let f = obj.value_grad_hess(run.point(), &mut g, &mut h);
                run.feed_value_grad_hess(f, &g, &h, rival);
            }
            Need::Value => {
                let f = obj.value(run.point());
                run.feed_value(f);
            }
            Need::Done => return run.outcome(),
        }
    }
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
