//! What the rolling estimation models: the gyros' outputs, as the paper does on a static
//! array, or their errors against a per-sample consensus, which is what a moving array
//! needs (`docs/errors.md` has the derivation; this is its map).
//!
//! Gyro `i` reads `y_i = omega + eps_i`, with `omega` the true rate. At rest `omega` is a
//! constant that the mean model takes, so the outputs' covariance is the errors'. Under
//! motion it is the motion's, and minimum variance then picks the gyro whose scale factor
//! under-reads it. [`ErrorModel::Consensus`] fits GARCH and DCC to the residuals
//! `e_i = y_i - m` against the array's median `m = omega + delta`, and weighs the outputs.
//!
//! The residuals' covariance is `Sigma + b 1' + 1 b'` with
//! `b_i = Var(delta) / 2 - Cov(eps_i, delta)`, whatever the consensus: only the differences
//! between gyros are observed under motion, so the errors' covariance `Sigma` is known only
//! up to such a term. Weights with `1'w = 1` are blind to a multiple of `11'` (a consensus
//! error shared by all gyros), not to the spread of `b` (the consensus' correlation with
//! each gyro's own error, large for a median, which takes one gyro's noise at a time).
//! [`identifying_tilt`] removes it: it picks, among the covariances with the observed
//! differences, the one whose off-diagonal is least in squares (errors uncorrelated but
//! for a common mode, the n-cornered hat's assumption). The consensus then drops out of
//! the weights entirely; with a true `Sigma = D + c 11'` they are exact, and in general their
//! excess variance is at most twice the spread of the tilt that `Sigma` itself would need
//! (see [`identifying_tilt`]).

use serde::{Deserialize, Serialize};

/// What the GARCH and DCC models of a window describe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorModel {
    /// Each gyro's error against the array's per-sample median, with the identifying tilt
    /// and the scale-factor term in the weights: right whether the array moves or not.
    #[default]
    Consensus,
    /// The gyros' outputs, as the paper: right only for a static recording.
    Outputs,
}

impl ErrorModel {
    /// The name used in pipelines and reports.
    pub fn name(self) -> &'static str {
        match self {
            ErrorModel::Consensus => "consensus",
            ErrorModel::Outputs => "outputs",
        }
    }
}

/// A span of an array moves when its simple average varies more than this many times as
/// much as the gyros' differences explain: at rest the ratio is that of the average's own
/// noise and the errors' common mode (0.2-0.8 on the simulated and reference recordings),
/// while motion adds its whole variance (a 0.1 deg/s sine over an hour: about 8).
pub const MOTION_RATIO: f64 = 4.0;

/// [`MOTION_RATIO`]'s ratio from the variance of the simple average of `n >= 2` gyros and
/// the mean of the gyros' own variances over the same samples:
/// `mean_i Var(y_i - avg) = mean_i Var(y_i) - Var(avg)` is what motion does not change.
/// `None` when the gyros never differ (nothing to tell motion from).
pub fn motion_ratio(average_var: f64, mean_gyro_var: f64) -> Option<f64> {
    let spread = mean_gyro_var - average_var;
    (spread > 0.0).then(|| average_var / spread)
}

/// A gyro whose relative scale-factor error reaches this (0.4 %) in a window is annotated
/// `scale_factor`: above the spread a calibration leaves (0.1-0.3 %), where the error it
/// carries while the array moves starts to count against its noise (at 100 deg/s, 0.4 deg/s).
pub const SCALE_FACTOR_LIMIT: f64 = 0.004;

/// The consensus of row `t` of `series` over every gyro with a value there ([`consensus`]).
pub fn row_consensus(series: &crate::series::ModelSeries, t: usize, scratch: &mut Vec<f64>) -> f64 {
    consensus(series.rates.iter().map(|c| c[t]), scratch)
}

/// The array's consensus of one row: the median of its finite values (NaN if none).
/// `scratch` is reused between rows.
pub fn consensus(values: impl Iterator<Item = f64>, scratch: &mut Vec<f64>) -> f64 {
    scratch.clear();
    scratch.extend(values.filter(|v| v.is_finite()));
    let k = scratch.len();
    if k == 0 {
        return f64::NAN;
    }
    scratch.sort_unstable_by(f64::total_cmp);
    if k % 2 == 1 {
        scratch[k / 2]
    } else {
        0.5 * (scratch[k / 2 - 1] + scratch[k / 2])
    }
}

/// The tilt `a` that identifies the errors' covariance from a covariance `h` of residuals
/// against a common consensus (row-major, `k x k`): `h + a1' + 1a'` has the least sum of
/// squared off-diagonal entries. Written into `a`; zero for `k < 3`, where the differences
/// leave nothing to choose from (two gyros: equal weights).
///
/// Closed form of the normal equations: with `r_i = sum_{j != i} h_ij` and
/// `R = sum_i r_i`, `a_i = -(r_i - R / (2 (k - 1))) / (k - 2)`.
///
/// Bound: let `a*` be the tilt of the errors' true covariance `Sigma` (zero when it is
/// uncorrelated but for a common mode). The weights minimise `w'Sigma w + 2 a*'w` on the
/// simplex, so their excess fused variance over the best weights is at most
/// `2 (max a* - min a*)`.
pub fn identifying_tilt(h: &[f64], k: usize, a: &mut [f64]) {
    debug_assert_eq!(h.len(), k * k);
    debug_assert_eq!(a.len(), k);
    if k < 3 {
        a.iter_mut().for_each(|v| *v = 0.0);
        return;
    }
    let mut total = 0.0;
    for (i, ai) in a.iter_mut().enumerate() {
        let r: f64 = (0..k).filter(|&j| j != i).map(|j| 0.5 * (h[i * k + j] + h[j * k + i])).sum();
        *ai = r;
        total += r;
    }
    let shift = total / (2.0 * (k as f64 - 1.0));
    for ai in a.iter_mut() {
        *ai = -(*ai - shift) / (k as f64 - 2.0);
    }
}

/// Relative scale-factor errors of the gyros in one window, `kappa_i ~ s_i - median(s)`: the
/// slope of each residual on the consensus, zero where the window does not move (its
/// consensus varies at most [`MOTION_RATIO`] times the residuals' variance: at rest, or a
/// rate table holding one rate) and shrunk to zero where the motion does not show it.
///
/// The residual `e_i = y_i - m` of a gyro whose scale factor reads `1 + s_i` carries
/// `(s_i - s_m) omega`, which is the motion, not noise. Its covariance with the consensus
/// `m` also holds the consensus' own noise, `Cov(eps_i - delta, delta)`, which is the
/// identifying tilt `a_i` of the residuals' covariance up to a constant: so
/// `kappa_i = ((c_i - a_i) - median(c - a)) / Var(m)` with `c_i = Cov(e_i, m)`, relative
/// to the median gyro so that one badly calibrated gyro is the one found off. Each is kept
/// in proportion `max(0, 1 - 4 se^2 / kappa^2)` to its evidence (zero below two standard
/// errors).
pub fn relative_scale(e: &[&[f64]], m: &[f64]) -> Vec<f64> {
    let k = e.len();
    let t = m.len();
    if k < 3 || t < 3 {
        return vec![0.0; k];
    }
    let tf = t as f64;
    let mean = |x: &[f64]| x.iter().sum::<f64>() / tf;
    let mm = mean(m);
    let vm = m.iter().map(|v| (v - mm) * (v - mm)).sum::<f64>() / tf;
    if !(vm > 0.0) {
        return vec![0.0; k];
    }
    let means: Vec<f64> = e.iter().map(|x| mean(x)).collect();
    let mut cov = vec![0.0; k * k];
    let mut c = vec![0.0; k];
    for r in 0..t {
        let dm = m[r] - mm;
        for i in 0..k {
            let di = e[i][r] - means[i];
            c[i] += di * dm;
            for j in i..k {
                cov[i * k + j] += di * (e[j][r] - means[j]);
            }
        }
    }
    for i in 0..k {
        c[i] /= tf;
        for j in i..k {
            cov[i * k + j] /= tf;
            cov[j * k + i] = cov[i * k + j];
        }
    }
    // only motion shows a scale factor: where the consensus moves no more than the
    // residuals' noise ([`MOTION_RATIO`]), the slopes are the consensus' noise
    let residual_var = (0..k).map(|i| cov[i * k + i]).sum::<f64>() / k as f64;
    if !(vm > MOTION_RATIO * residual_var) {
        return vec![0.0; k];
    }
    let mut a = vec![0.0; k];
    identifying_tilt(&cov, k, &mut a);
    let raw: Vec<f64> = (0..k).map(|i| c[i] - a[i]).collect();
    // against the median gyro: one badly calibrated gyro is the one that is off
    let centre = consensus(raw.iter().copied(), &mut Vec::with_capacity(k));
    (0..k)
        .map(|i| {
            let kappa = (raw[i] - centre) / vm;
            // the residual's variance left once the slope is taken out, over the evidence
            let resid = (cov[i * k + i] - 2.0 * kappa * c[i] + kappa * kappa * vm).max(0.0);
            let se2 = resid / (tf * vm);
            if kappa == 0.0 {
                0.0
            } else {
                kappa * (1.0 - 4.0 * se2 / (kappa * kappa)).max(0.0)
            }
        })
        .collect()
}

/// `h + a1' + 1a'`: the errors' covariance that a tilt identifies (for figures and tests;
/// the weights use the tilt directly, since `h` is positive definite and this may not be).
pub fn identified(h: &[f64], a: &[f64]) -> Vec<f64> {
    let k = a.len();
    (0..k * k).map(|x| h[x] + a[x / k] + a[x % k]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_the_finite_values() {
        let mut s = Vec::new();
        assert_eq!(consensus([3.0, 1.0, 2.0].into_iter(), &mut s), 2.0);
        assert_eq!(consensus([4.0, f64::NAN, 1.0, 2.0, 3.0].into_iter(), &mut s), 2.5);
        assert!(consensus([f64::NAN].into_iter(), &mut s).is_nan());
    }

    #[test]
    fn the_tilt_recovers_a_diagonal_plus_common_mode_from_any_residual_covariance() {
        // Sigma = D + c 11', residuals against any common consensus: Sigma + b1' + 1b'
        let d = [1.0, 2.0, 0.5, 4.0, 1.5];
        let k = d.len();
        let b = [0.3, -0.7, 0.2, 1.1, -0.05];
        let h: Vec<f64> =
            (0..k * k).map(|x| if x / k == x % k { d[x / k] } else { 0.0 } + 0.4 + b[x / k] + b[x % k]).collect();
        let mut a = vec![0.0; k];
        identifying_tilt(&h, k, &mut a);
        let s = identified(&h, &a);
        for i in 0..k {
            for j in 0..k {
                let want = if i == j { d[i] } else { 0.0 };
                assert!((s[i * k + j] - want).abs() < 1e-12, "{i},{j}: {}", s[i * k + j]);
            }
        }
    }
}
