//! One Newton run as a state machine: it says which evaluation it needs next (a value or
//! a value with derivatives, at which point) and is fed the result. Driving it with one
//! objective call at a time gives [`super::minimize`]; driving several runs side by side
//! lets [`super::lanes`] evaluate all their points in one pass over the data. Either way a
//! run takes exactly the same steps.

use nalgebra::DMatrix;

use super::active_set::{dot, newton_step, snap, Rows};
use super::{make_feasible, AbandonAfter, Constraints, Options, Outcome, StopReason};

/// The evaluation a run needs next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Need {
    /// Value, gradient and Hessian at [`Run::point`].
    ValueGradHess,
    /// The value at [`Run::point`].
    Value,
    /// Nothing: the run has finished.
    Done,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Waiting for the derivatives at the starting point.
    Start,
    /// Line search: waiting for the value at `trial`.
    Search,
    /// Step accepted: waiting for the derivatives at `trial`.
    Accept,
    /// Finished.
    Done(StopReason),
}

/// The state of one run of the active-set Newton method (see the parent module).
pub(super) struct Run {
    rows: Rows,
    opts: Options,
    phase: Phase,
    x: Vec<f64>,
    f: f64,
    g: Vec<f64>,
    h: Vec<f64>,
    iterations: usize,
    decrement: f64,
    /// Newton direction of the current iteration.
    d: Vec<f64>,
    /// Line-search state: step length, longest feasible step, the constraint it hits,
    /// halvings so far.
    step: f64,
    alpha_max: f64,
    blocking: Option<usize>,
    tries: usize,
    trial: Vec<f64>,
    /// This iteration's full Newton step ends the run if accepted (see [`FINAL_STEP`]).
    last: bool,
}

/// A full Newton step from a point whose decrement is below this ends the run: Newton's
/// quadratic convergence leaves about the decrement squared (<= 1e-12, the default
/// tolerance) to gain, so the derivatives at the new point, which would only confirm it,
/// are not evaluated.
const FINAL_STEP: f64 = 1e-6;

/// Halvings of the step before the line search gives up.
const MAX_HALVINGS: usize = 60;

impl Run {
    /// A run from `x0` (made feasible first).
    pub fn new(cons: &Constraints, x0: &[f64], opts: Options) -> Run {
        let n = x0.len();
        let mut x = x0.to_vec();
        make_feasible(&mut x, cons);
        Run {
            rows: Rows::new(cons, n),
            opts,
            phase: Phase::Start,
            x,
            f: f64::NAN,
            g: vec![0.0; n],
            h: vec![0.0; n * n],
            iterations: 0,
            decrement: f64::NAN,
            d: vec![0.0; n],
            step: 0.0,
            alpha_max: 0.0,
            blocking: None,
            tries: 0,
            trial: vec![0.0; n],
            last: false,
        }
    }

    /// What the run needs next.
    pub fn need(&self) -> Need {
        match self.phase {
            Phase::Start | Phase::Accept => Need::ValueGradHess,
            Phase::Search => Need::Value,
            Phase::Done(_) => Need::Done,
        }
    }

    /// Where the next evaluation is wanted.
    pub fn point(&self) -> &[f64] {
        match self.phase {
            Phase::Search | Phase::Accept => &self.trial,
            Phase::Start | Phase::Done(_) => &self.x,
        }
    }

    /// Feeds the value, gradient and Hessian at [`Run::point`]. Also accepted when only a
    /// value was asked for: the derivatives then save the evaluation that follows an
    /// accepted step. `rival` is the best finished optimum of other runs (see
    /// [`super::multi_start`]).
    pub fn feed_value_grad_hess(&mut self, f: f64, g: &[f64], h: &[f64], rival: Option<&Outcome>) {
        match self.phase {
            Phase::Start => {
                self.f = f;
                self.g.copy_from_slice(g);
                self.h.copy_from_slice(h);
                if !f.is_finite() || g.iter().any(|v| !v.is_finite()) {
                    self.phase = Phase::Done(StopReason::NonFiniteStart);
                    return;
                }
                self.iterate(rival);
            }
            Phase::Accept => self.accept(f, g, h, rival),
            Phase::Search => {
                let evaluated = self.trial.clone();
                self.feed_value(f);
                if self.phase == Phase::Accept && self.trial == evaluated {
                    self.accept(f, g, h, rival);
                }
            }
            Phase::Done(_) => {}
        }
    }

    /// Feeds the value at [`Run::point`] (line search).
    pub fn feed_value(&mut self, ft: f64) {
        if self.phase != Phase::Search {
            return;
        }
        if ft.is_finite() && ft <= self.f - 1e-4 * self.step * self.decrement {
            if self.step <= 0.0 {
                self.phase = Phase::Done(StopReason::Stalled);
                return;
            }
            // keep tiny rounding violations out of the iterate
            for k in 0..self.rows.a.len() {
                if self.rows.slack(k, &self.trial) < 0.0 {
                    snap(&mut self.trial, &self.rows, k);
                }
            }
            if self.last && self.step == 1.0 {
                self.x.copy_from_slice(&self.trial);
                self.f = ft;
                self.phase = Phase::Done(StopReason::Converged);
                return;
            }
            self.phase = Phase::Accept;
            return;
        }
        self.step *= 0.5;
        self.tries += 1;
        if self.tries >= MAX_HALVINGS {
            self.phase = Phase::Done(StopReason::Stalled);
            return;
        }
        self.set_trial();
    }

    /// Whether the run has finished.
    pub fn is_done(&self) -> bool {
        matches!(self.phase, Phase::Done(_))
    }

    /// The result (meaningful once [`Run::is_done`]).
    pub fn outcome(self) -> Outcome {
        let reason = match self.phase {
            Phase::Done(r) => r,
            _ => StopReason::MaxIterations,
        };
        Outcome {
            x: self.x,
            value: self.f,
            iterations: self.iterations,
            reason,
            decrement: self.decrement,
            hessian: self.h,
        }
    }

    fn accept(&mut self, f: f64, g: &[f64], h: &[f64], rival: Option<&Outcome>) {
        if !f.is_finite() {
            self.phase = Phase::Done(StopReason::Stalled);
            return;
        }
        self.x.copy_from_slice(&self.trial);
        self.f = f;
        self.g.copy_from_slice(g);
        self.h.copy_from_slice(h);
        self.iterate(rival);
    }

    fn set_trial(&mut self) {
        for i in 0..self.x.len() {
            self.trial[i] = self.x[i] + self.step * self.d[i];
        }
        if self.step == self.alpha_max {
            if let Some(k) = self.blocking {
                snap(&mut self.trial, &self.rows, k);
            }
        }
    }

    /// One Newton iteration from `x`: direction, stopping tests, start of the line search.
    fn iterate(&mut self, rival: Option<&Outcome>) {
        if self.iterations >= self.opts.max_iterations {
            self.phase = Phase::Done(StopReason::MaxIterations);
            return;
        }
        self.iterations += 1;
        let n = self.x.len();
        let rows = &self.rows;
        let x = &self.x;
        let mut working: Vec<usize> = (0..rows.a.len()).filter(|&k| rows.is_active(k, x)).collect();
        let hfull = DMatrix::from_row_slice(n, n, &self.h);
        let hfull = (&hfull + hfull.transpose()) * 0.5;
        // Newton direction on the working set; a constraint with a negative multiplier is
        // released, but only if the new direction then really leaves it (multiplier
        // estimates are approximate where the reduced Hessian had to be modified)
        let mut pinned: Vec<usize> = Vec::new();
        let d = loop {
            let (d, lambda) = match newton_step(&hfull, &self.g, rows, &working, n) {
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
            match newton_step(&hfull, &self.g, rows, &without, n) {
                Some((d2, _)) if dot(&rows.a[k], &d2) <= 1e-14 * (1.0 + rows.c[k].abs()) => working = without,
                _ => pinned.push(k),
            }
        };
        let decrement = -dot(&self.g, &d);
        self.decrement = decrement;
        if !(decrement > self.opts.decrement_tol) {
            self.phase = Phase::Done(StopReason::Converged);
            return;
        }
        if let Some(r) = rival {
            let hopeless = self.f - 2.0 * decrement - 1e-9 > r.value;
            let same_basin = x.iter().zip(&r.x).all(|(a, b)| (a - b).abs() <= 1e-2 * (1.0 + b.abs()));
            let judged = match self.opts.abandon_after {
                AbandonAfter::Steps(k) => self.iterations > k,
                AbandonAfter::RivalSteps => self.iterations > r.iterations.max(1),
            };
            if judged && (hopeless || same_basin) {
                self.phase = Phase::Done(StopReason::Abandoned);
                return;
            }
        }
        // longest feasible step along d, capped at the full Newton step
        let mut alpha_max = 1.0;
        let mut blocking = None;
        for k in 0..rows.a.len() {
            if working.contains(&k) {
                continue;
            }
            let ad = dot(&rows.a[k], &d);
            if ad > 0.0 {
                let s = rows.slack(k, x).max(0.0) / ad;
                if s < alpha_max {
                    alpha_max = s;
                    blocking = Some(k);
                }
            }
        }
        self.d = d;
        self.alpha_max = alpha_max;
        self.blocking = blocking;
        self.step = alpha_max;
        self.tries = 0;
        self.last = decrement < FINAL_STEP.max(self.opts.decrement_tol) && alpha_max == 1.0;
        self.set_trial();
        self.phase = Phase::Search;
    }
}
