//! Stage-2 estimation of DCC(1,1).

use nalgebra::DMatrix;

use super::likelihood::DccObjective;
use super::{DccParams, DccSpec, QbarEstimator, MAX_PERSISTENCE};
use crate::model::error::{check_finite, ModelError};
use crate::model::garch::FitStatus;
use crate::model::linalg;
use crate::model::optimize::{self, Constraints, LinearConstraint, Objective, Options};

/// Where the optimiser starts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum DccStart {
    /// Grid scan, then Newton from the best grid point with `b <= 0.5` and the best with
    /// `b > 0.5` (the two modes the likelihood is known to have).
    #[default]
    Cold,
    /// A single Newton run from these parameters.
    Warm(DccParams),
    /// The warm run and the cold scan; the better optimum wins.
    WarmAndCold(DccParams),
}

/// Options of [`fit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DccFitOptions {
    /// Starting strategy.
    pub start: DccStart,
    /// Newton iteration limit per run.
    pub max_iterations: usize,
    /// Keep the per-step scores that [`super::two_step_std_errors`] needs (one more
    /// likelihood pass with derivatives).
    pub std_errors: bool,
}

impl Default for DccFitOptions {
    fn default() -> Self {
        DccFitOptions { start: DccStart::Cold, max_iterations: 100, std_errors: true }
    }
}

/// A fitted DCC(1,1).
#[derive(Debug, Clone)]
pub struct DccFit {
    /// What was fitted.
    pub spec: DccSpec,
    /// Estimates.
    pub params: DccParams,
    /// `Qbar` used (n x n).
    pub qbar: DMatrix<f64>,
    /// Correlation log-likelihood `L_C` (METHOD.md, with the `- z'z` term).
    pub loglik: f64,
    /// `-1/2 sum (n ln 2pi + ln|R_t| + z_t'R_t^-1 z_t)`, the Gaussian log-likelihood of `z`
    /// with correlation `R_t`.
    pub loglik_full: f64,
    /// Why the winning run stopped.
    pub status: FitStatus,
    /// Newton iterations of the winning run.
    pub iterations: usize,
    /// Newton runs made.
    pub runs: usize,
    /// False when `a ~ 0`: then `Q_t = Qbar` whatever `b`, and `b` means nothing.
    pub b_identified: bool,
    /// Hessian of the negative correlation log-likelihood at the estimate (2 x 2 row-major).
    pub(crate) hessian: [f64; 4],
    /// Per-step scores (T x 2, row-major); empty unless fitted with `std_errors`.
    pub(crate) scores: Vec<f64>,
}

/// Estimates `Qbar` from `z` (T x n).
pub fn estimate_qbar(z: &DMatrix<f64>, est: QbarEstimator) -> DMatrix<f64> {
    match est {
        QbarEstimator::CovDdof1 => linalg::covariance(z, true, 1),
        QbarEstimator::CovDdof0 => linalg::covariance(z, true, 0),
        QbarEstimator::SecondMoment => linalg::covariance(z, false, 0),
    }
}

/// Row-major copy of a T x n matrix (one time step per row).
pub(crate) fn row_major(z: &DMatrix<f64>) -> Vec<f64> {
    let (t, n) = z.shape();
    let mut out = Vec::with_capacity(t * n);
    for r in 0..t {
        for c in 0..n {
            out.push(z[(r, c)]);
        }
    }
    out
}

/// Fits DCC(1,1) to the standardised residuals `z` (T rows, one column per series).
pub fn fit(z: &DMatrix<f64>, spec: &DccSpec, opts: &DccFitOptions) -> Result<DccFit, ModelError> {
    let (t_len, n) = z.shape();
    check_finite(z.as_slice())?;
    if n < 2 {
        return Err(ModelError::InvalidInput("DCC needs at least two series".into()));
    }
    let needed = 20.max(2 * n);
    if t_len < needed {
        return Err(ModelError::TooFewSamples { what: "DCC fit", needed, got: t_len });
    }
    linalg::check_no_constant_column(z)?;
    let qbar = estimate_qbar(z, spec.qbar);
    if qbar.clone().cholesky().is_none() {
        return Err(ModelError::NotPositiveDefinite("Qbar (two series are perfectly correlated)"));
    }
    let zr = row_major(z);
    let qbar_r = row_major(&qbar);
    let mut obj = DccObjective::new(&zr, n, &qbar_r, spec.startup)?;
    let cons = Constraints {
        lower: vec![0.0, 0.0],
        upper: vec![1.0, 1.0],
        linear: vec![LinearConstraint { coeffs: vec![1.0, 1.0], upper: MAX_PERSISTENCE }],
    };
    let opt = Options { max_iterations: opts.max_iterations, ..Options::default() };
    let (best, runs) = match opts.start {
        DccStart::Cold => {
            let starts: Vec<Vec<f64>> = cold_starts(&mut obj, None).iter().map(|s| s.to_vec()).collect();
            optimize::multi_start(&mut obj, &cons, &starts, opt)
                .ok_or(ModelError::NotPositiveDefinite("Q_t at every starting point"))?
        }
        DccStart::Warm(p) => (optimize::minimize(&mut obj, &cons, &[p.a, p.b], opt), 1),
        DccStart::WarmAndCold(p) => {
            // the warm optimum stands for its mode (b <= 0.5 or b > 0.5); the cold scan
            // looks at the other mode only
            let warm = optimize::minimize(&mut obj, &cons, &[p.a, p.b], opt);
            let other = if warm.value.is_finite() { Some(warm.x[1] > 0.5) } else { None };
            let starts: Vec<Vec<f64>> =
                cold_starts(&mut obj, other.map(|high| !high)).iter().map(|s| s.to_vec()).collect();
            let n = starts.len() + 1;
            let best = optimize::multi_start_from(&mut obj, &cons, Some(warm), &starts, opt)
                .ok_or(ModelError::NotPositiveDefinite("Q_t at every starting point"))?;
            (best.0, n)
        }
    };
    if !best.value.is_finite() {
        return Err(ModelError::NotPositiveDefinite("Q_t at the starting point"));
    }
    let (nll, hess, scores) = if opts.std_errors {
        let (mut grad, mut hess) = ([0.0; 2], [0.0; 4]);
        obj.scores = Some(Vec::new());
        let nll = obj.value_grad_hess(&best.x, &mut grad, &mut hess);
        (nll, hess, obj.scores.take().unwrap_or_default())
    } else {
        let h = &best.hessian;
        (best.value, [h[0], h[1], h[2], h[3]], Vec::new())
    };
    let loglik = -nll;
    let ln_2pi = (2.0 * std::f64::consts::PI).ln();
    let loglik_full = loglik - 0.5 * (t_len as f64 * n as f64 * ln_2pi + obj.zz);
    Ok(DccFit {
        spec: *spec,
        params: DccParams { a: best.x[0], b: best.x[1] },
        qbar,
        loglik,
        loglik_full,
        status: FitStatus::from_outcome(best.reason, best.decrement),
        iterations: best.iterations,
        runs,
        b_identified: best.x[0] > 1e-6,
        hessian: hess,
        scores,
    })
}

/// Grid scan; the best point with `b <= 0.5` and the best with `b > 0.5`, best first
/// (`only_high`: scan only the mode with `b > 0.5` (`Some(true)`) or `b <= 0.5`).
fn cold_starts(obj: &mut DccObjective, only_high: Option<bool>) -> Vec<[f64; 2]> {
    let mut low: Option<(f64, [f64; 2])> = None;
    let mut high: Option<(f64, [f64; 2])> = None;
    for &a in &[0.01, 0.04, 0.1] {
        for &b in &[0.0, 0.5, 0.8, 0.93, 0.98] {
            if a + b >= 0.999 || only_high.is_some_and(|h| h != (b > 0.5)) {
                continue;
            }
            let f = obj.value(&[a, b]);
            if !f.is_finite() {
                continue;
            }
            let slot = if b <= 0.5 { &mut low } else { &mut high };
            if slot.is_none_or(|s| f < s.0) {
                *slot = Some((f, [a, b]));
            }
        }
    }
    let mut v: Vec<(f64, [f64; 2])> = low.into_iter().chain(high).collect();
    v.sort_by(|x, y| x.0.total_cmp(&y.0));
    v.into_iter().map(|s| s.1).collect()
}
