//! Estimation of a [`GarchSpec`] on one series: starts, Newton runs, standard errors.

use nalgebra::DMatrix;

use super::likelihood::{backcast, GarchObjective, GarchPanel};
use super::{GarchParams, GarchSpec, MAX_PERSISTENCE};
use crate::model::error::{check_finite, ModelError};
use crate::model::optimize::{
    self, AbandonAfter, Constraints, LaneObjective, LinearConstraint, Objective, Options, StopReason, LANES,
};

/// Where the optimiser starts.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Start {
    /// Robust multi-start: Python `arch`'s 16-point grid of (alpha, persistence) plus
    /// low-persistence points, ranked by log-likelihood; Newton runs from the best few and the
    /// best optimum wins. About 4x the cost of a warm start.
    #[default]
    Cold,
    /// A single Newton run from these parameters (data units), e.g. the previous window's.
    Warm(GarchParams),
    /// Both: the warm run and the cold multi-start, keeping the better optimum. The cold runs
    /// stop early when they are evidently heading nowhere better (see
    /// [`crate::model::optimize::multi_start`]).
    WarmAndCold(GarchParams),
}

/// Options of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Starting strategy.
    pub start: Start,
    /// Newton iteration limit per run.
    pub max_iterations: usize,
    /// Compute standard errors (costs one extra likelihood pass with scores).
    pub std_errors: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { start: Start::Cold, max_iterations: 200, std_errors: true }
    }
}

/// How the estimation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitStatus {
    /// Newton decrement below tolerance with the constraint multipliers of the right sign.
    Converged,
    /// The line search could not improve further, with the decrement already below 1e-8
    /// log-likelihood units: converged to the resolution of floating point.
    ConvergedAtResolution,
    /// The line search stalled with a larger decrement: the estimate is usable with care.
    Stalled,
    /// The iteration limit was hit.
    MaxIterations,
}

impl FitStatus {
    /// Whether the estimate can be trusted as an optimum.
    pub fn is_converged(self) -> bool {
        matches!(self, FitStatus::Converged | FitStatus::ConvergedAtResolution)
    }

    /// Stable name for reports.
    pub fn name(self) -> &'static str {
        match self {
            FitStatus::Converged => "converged",
            FitStatus::ConvergedAtResolution => "converged_at_resolution",
            FitStatus::Stalled => "stalled",
            FitStatus::MaxIterations => "max_iterations",
        }
    }

    pub(crate) fn from_outcome(reason: StopReason, decrement: f64) -> Self {
        match reason {
            StopReason::Converged => FitStatus::Converged,
            StopReason::Stalled if decrement < 1e-8 => FitStatus::ConvergedAtResolution,
            StopReason::Stalled | StopReason::NonFiniteStart | StopReason::Abandoned => FitStatus::Stalled,
            StopReason::MaxIterations => FitStatus::MaxIterations,
        }
    }
}

/// A fitted GARCH model.
#[derive(Debug, Clone)]
pub struct GarchFit {
    /// What was fitted.
    pub spec: GarchSpec,
    /// Estimates, data units.
    pub params: GarchParams,
    /// Gaussian log-likelihood at the estimates, data units.
    pub loglik: f64,
    /// Robust (Bollerslev-Wooldridge sandwich) standard errors, same layout as `params`;
    /// `None` if the Hessian is singular or they were not requested.
    pub std_err_robust: Option<GarchParams>,
    /// Classic standard errors (inverse Hessian).
    pub std_err_classic: Option<GarchParams>,
    /// Newton iterations of the winning run.
    pub iterations: usize,
    /// Newton runs made (starting points tried).
    pub runs: usize,
    /// Why the winning run stopped.
    pub status: FitStatus,
    /// Number of observations in the likelihood.
    pub n_obs: usize,
    /// The backcast (pre-sample `eps^2` and `h`), data units.
    pub backcast: f64,
    pub(crate) internal: Standardised,
}

/// The estimation problem in standardised units, kept for the DCC two-step standard errors.
#[derive(Debug, Clone)]
pub(crate) struct Standardised {
    /// Standardised series `(base - centre) / scale`.
    pub x: Vec<f64>,
    /// Backcast of `x`.
    pub backcast: f64,
    /// Estimates in standardised units.
    pub theta: Vec<f64>,
    /// Hessian of the negative log-likelihood at `theta` (row-major).
    pub hessian: Vec<f64>,
    /// Per-observation scores of the log-likelihood (T x k, row-major).
    pub scores: Vec<f64>,
}

impl GarchFit {
    /// Whether a parameter sits on a constraint (alpha or beta ~ 0, or persistence ~ 1).
    pub fn at_boundary(&self) -> bool {
        let p = &self.params;
        p.alpha.iter().chain(&p.beta).any(|v| *v <= 1e-6) || p.persistence() >= 1.0 - 1e-6
    }

    /// Conditional variances over the estimation sample plus the one-step-ahead forecast,
    /// data units (length `n_obs + 1`).
    pub fn conditional_variance(&self, y: &[f64]) -> Result<Vec<f64>, ModelError> {
        Ok(self.params.filter(&self.spec, y, self.backcast)?.variance)
    }
}

/// Smallest sample a fit accepts.
pub fn min_samples(spec: &GarchSpec) -> usize {
    (5 * spec.n_params()).max(20)
}

/// Fits `spec` to the series `y` (its original units).
pub fn fit(y: &[f64], spec: &GarchSpec, opts: &FitOptions) -> Result<GarchFit, ModelError> {
    fit_many(&[y], spec, std::slice::from_ref(opts)).pop().expect("one fit per series")
}

/// Fits `spec` to each of `ys` with the options of the same index, as [`fit`] would one
/// after the other; series of one length and iteration limit (the gyros of a window)
/// share the likelihood passes of their multi-starts (see [`crate::model::optimize::multi_start_lanes`]).
pub fn fit_many(ys: &[&[f64]], spec: &GarchSpec, opts: &[FitOptions]) -> Vec<Result<GarchFit, ModelError>> {
    let prepared: Vec<Result<Problem, ModelError>> = ys.iter().map(|y| Problem::new(y, spec)).collect();
    let mut results: Vec<Option<Result<GarchFit, ModelError>>> = (0..ys.len()).map(|_| None).collect();
    // problems of one length and iteration limit run together
    let key = |i: usize| prepared[i].as_ref().ok().map(|p| (p.x.len(), opts[i].max_iterations));
    let mut groups: Vec<(usize, usize)> = (0..ys.len()).filter_map(key).collect();
    groups.sort_unstable();
    groups.dedup();
    for group in groups {
        let members: Vec<usize> = (0..ys.len()).filter(|&i| key(i) == Some(group)).collect();
        let problems: Vec<&Problem> = members.iter().map(|&i| prepared[i].as_ref().expect("filtered")).collect();
        let mut panel = GarchPanel { objs: problems.iter().map(|p| p.objective(spec)).collect() };
        let mut starts: Vec<(usize, Vec<f64>)> = Vec::new();
        for (k, (p, &i)) in problems.iter().zip(&members).enumerate() {
            let mut own = match &opts[i].start {
                Start::Cold => Vec::new(),
                Start::Warm(w) | Start::WarmAndCold(w) => vec![p.to_std(w)],
            };
            if !matches!(opts[i].start, Start::Warm(_)) {
                own.extend(cold_starts(&mut panel, k, spec));
            }
            starts.extend(own.into_iter().map(|s| (k, s)));
        }
        // the gyros' runs share lanes in an order that depends on when others finish
        let opt = Options { max_iterations: group.1, abandon_after: AbandonAfter::RivalSteps, ..Options::default() };
        let bests = optimize::multi_start_lanes(&mut panel, &constraints(spec), problems.len(), &starts, opt);
        for ((k, best), &i) in bests.into_iter().enumerate().zip(&members) {
            let fit = best
                .ok_or(ModelError::InvalidInput("no starting point gave a finite likelihood".into()))
                .map(|(best, runs)| problems[k].finish(&mut panel.objs[k], spec, &opts[i], best, runs));
            results[i] = Some(fit);
        }
    }
    prepared
        .into_iter()
        .zip(results)
        .map(|(p, r)| match (p, r) {
            (Err(e), _) => Err(e),
            (Ok(_), Some(r)) => r,
            (Ok(_), None) => unreachable!("every prepared series is fitted"),
        })
        .collect()
}

/// One series made ready for estimation: checked, and standardised (the optimiser works
/// on unit-variance data whatever the units).
struct Problem {
    has_mu: bool,
    centre: f64,
    scale: f64,
    /// `(base - centre) / scale`.
    x: Vec<f64>,
    /// Backcast of `x`.
    backcast: f64,
}

impl Problem {
    fn new(y: &[f64], spec: &GarchSpec) -> Result<Problem, ModelError> {
        check_finite(y)?;
        if spec.q == 0 && spec.p > 0 {
            return Err(ModelError::InvalidInput("a GARCH with beta terms needs at least one alpha (q >= 1)".into()));
        }
        let base = spec.mean.innovations_base(y);
        let needed = min_samples(spec);
        if base.len() < needed {
            return Err(ModelError::TooFewSamples { what: "GARCH fit", needed, got: base.len() });
        }
        let has_mu = spec.mean.has_mu();
        let n = base.len() as f64;
        let centre = if has_mu { base.iter().sum::<f64>() / n } else { 0.0 };
        let scale = (base.iter().map(|v| (v - centre) * (v - centre)).sum::<f64>() / n).sqrt();
        let max_abs = base.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if !(scale > 1e-12 * max_abs) || !(scale > 1e-280) {
            return Err(ModelError::ConstantSeries { series: 0, std: scale });
        }
        let x: Vec<f64> = base.iter().map(|v| (v - centre) / scale).collect();
        let backcast = backcast(&x);
        Ok(Problem { has_mu, centre, scale, x, backcast })
    }

    fn objective(&self, spec: &GarchSpec) -> GarchObjective<'_> {
        GarchObjective { x: &self.x, backcast: self.backcast, has_mu: self.has_mu, q: spec.q, p: spec.p, scores: None }
    }

    /// Data-unit parameters in standardised units.
    fn to_std(&self, w: &GarchParams) -> Vec<f64> {
        let mut t = w.to_theta(self.has_mu);
        let m0 = self.has_mu as usize;
        if self.has_mu {
            t[0] = (t[0] - self.centre) / self.scale;
        }
        t[m0] /= self.scale * self.scale;
        t
    }

    /// The fit from the winning run: back to data units, standard errors if asked.
    fn finish(
        &self,
        obj: &mut GarchObjective,
        spec: &GarchSpec,
        opts: &FitOptions,
        best: optimize::Outcome,
        runs: usize,
    ) -> GarchFit {
        let (has_mu, centre, scale) = (self.has_mu, self.centre, self.scale);
        let n = self.x.len() as f64;
        let theta = best.x.clone();
        let k = spec.n_params();
        // the per-observation scores cost one more pass: only for standard errors
        let (nll, hess, scores) = if opts.std_errors {
            let (mut grad, mut hess) = (vec![0.0; k], vec![0.0; k * k]);
            obj.scores = Some(Vec::new());
            let nll = obj.value_grad_hess(&theta, &mut grad, &mut hess);
            (nll, hess, obj.scores.take().unwrap_or_default())
        } else {
            (best.value, best.hessian.clone(), Vec::new())
        };
        // data units: mu = centre + s mu_s, omega = s^2 omega_s, loglik shifts by -T ln s
        let jac: Vec<f64> = (0..k)
            .map(|i| {
                if has_mu && i == 0 {
                    scale
                } else if i == has_mu as usize {
                    scale * scale
                } else {
                    1.0
                }
            })
            .collect();
        let mut theta_data: Vec<f64> = theta.iter().zip(&jac).map(|(t, j)| t * j).collect();
        if has_mu {
            theta_data[0] += centre;
        }
        let (se_robust, se_classic) = if opts.std_errors {
            match std_errors(&hess, &scores, k) {
                Some((r, c)) => {
                    let r: Vec<f64> = r.iter().zip(&jac).map(|(v, j)| v * j).collect();
                    let c: Vec<f64> = c.iter().zip(&jac).map(|(v, j)| v * j).collect();
                    (Some(GarchParams::from_theta(&r, spec)), Some(GarchParams::from_theta(&c, spec)))
                }
                None => (None, None),
            }
        } else {
            (None, None)
        };
        GarchFit {
            spec: *spec,
            params: GarchParams::from_theta(&theta_data, spec),
            loglik: -nll - n * scale.ln(),
            std_err_robust: se_robust,
            std_err_classic: se_classic,
            iterations: best.iterations,
            runs,
            status: FitStatus::from_outcome(best.reason, best.decrement),
            n_obs: self.x.len(),
            backcast: self.backcast * scale * scale,
            internal: Standardised { x: self.x.clone(), backcast: self.backcast, theta, hessian: hess, scores },
        }
    }
}

/// Feasible region in standardised units (the data have unit variance there).
pub(crate) fn constraints(spec: &GarchSpec) -> Constraints {
    let k = spec.n_params();
    let m0 = spec.mean.has_mu() as usize;
    let mut lower = vec![0.0; k];
    let mut upper = vec![f64::INFINITY; k];
    if m0 == 1 {
        lower[0] = f64::NEG_INFINITY;
    }
    lower[m0] = 1e-8;
    upper[m0] = 10.0;
    let mut coeffs = vec![1.0; k];
    coeffs[..=m0].iter_mut().for_each(|c| *c = 0.0);
    Constraints { lower, upper, linear: vec![LinearConstraint { coeffs, upper: MAX_PERSISTENCE }] }
}

/// Standardised starting vectors, best first: `arch`'s grid (alpha in {0.01, 0.05, 0.1,
/// 0.2} x persistence in {0.5, 0.7, 0.9, 0.98}) plus low-persistence and near-integrated
/// points, ranked by likelihood; the best three and the best low-persistence one are kept
/// (the likelihood can have a second mode with beta ~ 0).
fn cold_starts(panel: &mut GarchPanel, problem: usize, spec: &GarchSpec) -> Vec<Vec<f64>> {
    let mut grid: Vec<(f64, f64)> = Vec::new();
    for &a in &[0.01, 0.05, 0.1, 0.2] {
        for &pers in &[0.5, 0.7, 0.9, 0.98] {
            grid.push((a, pers));
        }
    }
    grid.extend_from_slice(&[(0.1, 0.1), (0.3, 0.3), (0.05, 0.05), (0.02, 0.995)]);
    let m0 = spec.mean.has_mu() as usize;
    let points: Vec<Vec<f64>> = grid
        .iter()
        .map(|&(a, pers)| {
            let mut t = vec![0.0; spec.n_params()];
            t[m0] = 1.0 - pers; // unit variance target
            for i in 0..spec.q {
                t[m0 + 1 + i] = a / spec.q as f64;
            }
            for j in 0..spec.p {
                t[m0 + 1 + spec.q + j] = (pers - a) / spec.p as f64;
            }
            t
        })
        .collect();
    let mut values = vec![0.0; points.len()];
    for (chunk, out) in points.chunks(LANES).zip(values.chunks_mut(LANES)) {
        let xs: Vec<(usize, &[f64])> = chunk.iter().map(|p| (problem, p.as_slice())).collect();
        panel.values(&xs, out);
    }
    let mut scored: Vec<(f64, bool, Vec<f64>)> =
        grid.iter().zip(values).zip(points).map(|((&(_, pers), v), t)| (v, pers <= 0.3, t)).collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut chosen: Vec<Vec<f64>> = scored.iter().take(3).map(|s| s.2.clone()).collect();
    if let Some(low) = scored.iter().find(|s| s.1) {
        if !chosen.contains(&low.2) {
            chosen.push(low.2.clone());
        }
    }
    chosen
}

/// Robust and classic standard errors from the Hessian of the negative log-likelihood and
/// the per-observation scores: `A^-1 B A^-1` and `A^-1`.
pub(crate) fn std_errors(hess: &[f64], scores: &[f64], k: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    let (robust, classic) = sandwich(hess, scores, k)?;
    let se = |m: &DMatrix<f64>| (0..k).map(|i| m[(i, i)].max(0.0).sqrt()).collect::<Vec<f64>>();
    Some((se(&robust), se(&classic)))
}

/// Sandwich and inverse-Hessian covariance matrices.
pub(crate) fn sandwich(hess: &[f64], scores: &[f64], k: usize) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let a = DMatrix::from_row_slice(k, k, hess);
    let a_inv = a.clone().cholesky()?.inverse();
    let t = scores.len() / k;
    let s = DMatrix::from_row_slice(t, k, scores);
    let b = s.transpose() * &s;
    let robust = &a_inv * b * &a_inv;
    if robust.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some((robust, a_inv))
}
