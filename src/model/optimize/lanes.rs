//! Several Newton runs side by side, their points evaluated together.
//!
//! A likelihood pass over a window costs the same for one parameter point as for four
//! when its arithmetic runs in SIMD lanes ([`crate::model::lanes`]). The multi-start of a
//! fit therefore advances up to [`LANES`] runs in lock step: each round, every active run
//! says what it needs at its point, one pass evaluates them all, and each run takes its
//! own next step. A finished run's lane goes to the next start, which may belong to
//! another problem with the same parameters (the next gyro of a window). The runs are the same
//! state machines as in [`super::minimize`], and as in [`super::multi_start`] only the
//! optima of earlier starts may cut a run short (the first start always runs to its end);
//! the interleaving is fixed by the starts, so the result depends on nothing else.

use super::run::{Need, Run};
use super::{Constraints, Options, Outcome};

/// Points evaluated together.
pub const LANES: usize = crate::model::lanes::LANES;

/// Objectives that evaluate up to [`LANES`] points in one pass, each point of one of
/// several problems (e.g. the GARCH likelihoods of the gyros of a window), all of
/// dimension [`LaneObjective::dim`].
pub trait LaneObjective {
    /// Number of parameters.
    fn dim(&self) -> usize;
    /// The objective at each `(problem, point)` of `xs` (1 to [`LANES`]) into
    /// `out[..xs.len()]`.
    fn values(&mut self, xs: &[(usize, &[f64])], out: &mut [f64]);
    /// Value, gradient and (row-major) Hessian at each `(problem, point)` of `xs`.
    fn values_grads_hessians(&mut self, xs: &[(usize, &[f64])], f: &mut [f64], g: &mut [Vec<f64>], h: &mut [Vec<f64>]);
}

/// The best finished run of `problem` among `runs` (start order, ties keep the earlier,
/// abandoned runs left out); with `finished_only`, `None` unless that best is a finished
/// optimum (the only kind that may cut other runs short).
fn best(runs: &[(usize, Option<Outcome>)], problem: usize, finished_only: bool) -> Option<&Outcome> {
    let mut best: Option<&Outcome> = None;
    for out in runs.iter().filter(|r| r.0 == problem).filter_map(|r| r.1.as_ref()) {
        if out.improves_on(best) {
            best = Some(out);
        }
    }
    best.filter(|b| !finished_only || b.may_cut_short())
}

/// [`super::multi_start`] for `problems` problems at once, up to [`LANES`] runs at a
/// time: `starts` are `(problem, start)`, each problem's in its own order. Returns, per
/// problem, the best outcome and the number of runs made (`None` if no start gave a
/// finite value).
pub fn multi_start_lanes<O: LaneObjective>(
    obj: &mut O,
    cons: &Constraints,
    problems: usize,
    starts: &[(usize, Vec<f64>)],
    opts: Options,
) -> Vec<Option<(Outcome, usize)>> {
    let n = obj.dim();
    let mut done: Vec<(usize, Option<Outcome>)> = starts.iter().map(|s| (s.0, None)).collect();
    let mut active: Vec<(usize, Run)> = Vec::with_capacity(LANES);
    let mut next = 0;
    let mut f = [0.0; LANES];
    let mut g = vec![vec![0.0; n]; LANES];
    let mut h = vec![vec![0.0; n * n]; LANES];
    loop {
        while active.len() < LANES && next < starts.len() {
            active.push((next, Run::new(cons, &starts[next].1, opts)));
            next += 1;
        }
        if active.is_empty() {
            break;
        }
        let k = active.len();
        let derivatives = active.iter().any(|(_, r)| r.need() == Need::ValueGradHess);
        {
            let points: Vec<(usize, &[f64])> = active.iter().map(|(i, r)| (starts[*i].0, r.point())).collect();
            if derivatives {
                obj.values_grads_hessians(&points, &mut f[..k], &mut g[..k], &mut h[..k]);
            } else {
                obj.values(&points, &mut f[..k]);
            }
        }
        for (i, (start, run)) in active.iter_mut().enumerate() {
            if derivatives {
                // as in the sequential multi-start, only earlier starts of the same
                // problem may cut a run short
                let rival = best(&done[..*start], starts[*start].0, true);
                run.feed_value_grad_hess(f[i], &g[i], &h[i], rival);
            } else {
                run.feed_value(f[i]);
            }
        }
        let mut i = 0;
        while i < active.len() {
            if active[i].1.is_done() {
                let (start, run) = active.remove(i);
                done[start].1 = Some(run.outcome());
            } else {
                i += 1;
            }
        }
    }
    (0..problems)
        .map(|p| {
            let runs = starts.iter().filter(|s| s.0 == p).count();
            best(&done, p, false).map(|b| (b.clone(), runs))
        })
        .collect()
}
