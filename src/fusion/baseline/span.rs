//! The calibration span of the baselines and the noise figures of its Allan analysis.
//!
//! The span is the first `len` model samples of the first gap-free segment that long (with
//! the default settings: the rows of the DCC's first estimation window). Per gyro it gives
//! the white-noise coefficient `N` (the ARW line at tau = 1 s, METHOD.md section 7) and the
//! rate-random-walk coefficient `K` (the +1/2 line beyond the Allan minimum; when the span
//! is too short to show one, the steepest +1/2 line through the last point, an upper bound).
//! Under consensus errors (docs/errors.md) the figures are those of the gyros' errors, from
//! the differences between gyros, which the motion does not enter.

use serde::{Deserialize, Serialize};

use crate::fusion::errors::ErrorModel;
use crate::model::allan::{allan_deviation_of_angle, allan_figures_of_angle, check_rate, integrate_in_place, TauGrid};
use crate::series::ModelSeries;

/// Rows `[start, end)` of the model series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CalibrationSpan {
    /// First row.
    pub start: usize,
    /// One past the last.
    pub end: usize,
}

/// One gyro's noise over the span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GyroNoise {
    /// Gyro name.
    pub gyro: String,
    /// Why the gyro is left out of the baselines, if it is.
    pub excluded: Option<String>,
    /// Mean over the span, deg/s.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub mean_dps: f64,
    /// White-noise coefficient `N`, deg/s/sqrt(Hz) (= deg/sqrt(s)).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub noise_density_dps_sqrt_hz: f64,
    /// Rate-random-walk coefficient `K`, deg/s/sqrt(s).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub rate_random_walk_dps_sqrt_s: f64,
    /// Whether `K` is the upper bound (no +1/2 slope visible in the span).
    pub rate_random_walk_is_bound: bool,
}

impl GyroNoise {
    /// Whether the gyro takes part.
    pub fn included(&self) -> bool {
        self.excluded.is_none()
    }

    /// White-noise variance of one model sample, (deg/s)^2: `N^2 * rate`.
    pub fn white_variance(&self, rate_hz: f64) -> f64 {
        self.noise_density_dps_sqrt_hz.powi(2) * rate_hz
    }
}

impl CalibrationSpan {
    /// The first `len` rows of the first segment at least `len` long among the first `rows`
    /// rows of `series` (those final while the series is read: the first segment that long
    /// so far is the first of the whole series).
    pub fn find_within(series: &ModelSeries, rows: usize, len: usize) -> Option<CalibrationSpan> {
        let len = len.max(8);
        series
            .segments
            .iter()
            .find(|s| s.end.min(rows).saturating_sub(s.start) >= len)
            .map(|s| CalibrationSpan { start: s.start, end: s.start + len })
    }

    /// The noise figures of every gyro over the span: of its outputs, or (consensus errors)
    /// of its errors, which only the differences between gyros show under motion: the
    /// figures of every pair's difference, `N_ij^2 = N_i^2 + N_j^2` (and so for `K`), split
    /// by the n-cornered hat ([`hat`]). Which gyros take part is decided on the outputs.
    pub fn noise(&self, series: &ModelSeries, errors: ErrorModel) -> Vec<GyroNoise> {
        let mut out: Vec<GyroNoise> = series
            .gyros
            .iter()
            .zip(&series.rates)
            .map(|(g, r)| GyroNoise::of(g, &r[self.start..self.end], series.rate_hz))
            .collect();
        let included: Vec<usize> = (0..out.len()).filter(|&g| out[g].included()).collect();
        if errors == ErrorModel::Outputs || included.len() < 2 {
            return out;
        }
        let k = included.len();
        let (mut n2, mut k2) = (vec![0.0; k * k], vec![0.0; k * k]);
        let mut bound = vec![false; k];
        for a in 0..k {
            for b in a + 1..k {
                let (ga, gb) = (included[a], included[b]);
                let d: Vec<f64> = (self.start..self.end).map(|t| series.rates[ga][t] - series.rates[gb][t]).collect();
                let f = GyroNoise::of("difference", &d, series.rate_hz);
                for (m, v) in [(&mut n2, f.noise_density_dps_sqrt_hz), (&mut k2, f.rate_random_walk_dps_sqrt_s)] {
                    m[a * k + b] = v * v;
                    m[b * k + a] = v * v;
                }
                if f.rate_random_walk_is_bound {
                    bound[a] = true;
                    bound[b] = true;
                }
            }
        }
        for (i, (n, kk)) in hat(&n2, k).into_iter().zip(hat(&k2, k)).enumerate() {
            let g = &mut out[included[i]];
            // a share the differences cannot separate from the others' (a hat below zero):
            // the smallest positive share of the array
            g.noise_density_dps_sqrt_hz = n.sqrt();
            g.rate_random_walk_dps_sqrt_s = kk.sqrt();
            g.rate_random_walk_is_bound = bound[i];
        }
        floor_at_smallest_positive(&mut out, &included, |g| &mut g.noise_density_dps_sqrt_hz);
        floor_at_smallest_positive(&mut out, &included, |g| &mut g.rate_random_walk_dps_sqrt_s);
        for &g in &included {
            if !(out[g].noise_density_dps_sqrt_hz > 0.0) {
                out[g].excluded = Some("no white noise in the calibration span's differences".into());
            }
        }
        out
    }

    /// Whether the array moves over the span ([`crate::fusion::errors::MOTION_RATIO`], on
    /// the rows where every gyro of `gyros` has a value).
    pub fn moves(&self, series: &ModelSeries, gyros: &[usize]) -> bool {
        if gyros.len() < 2 {
            return false;
        }
        let rows: Vec<usize> =
            (self.start..self.end).filter(|&t| gyros.iter().all(|&g| series.rates[g][t].is_finite())).collect();
        let var = |x: &mut dyn Iterator<Item = f64>| {
            let v: Vec<f64> = x.collect();
            let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
            v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len().max(1) as f64
        };
        let k = gyros.len() as f64;
        let average = var(&mut rows.iter().map(|&t| gyros.iter().map(|&g| series.rates[g][t]).sum::<f64>() / k));
        let mean_gyro = gyros.iter().map(|&g| var(&mut rows.iter().map(|&t| series.rates[g][t]))).sum::<f64>() / k;
        crate::fusion::errors::motion_ratio(average, mean_gyro).is_some_and(|r| r > crate::fusion::errors::MOTION_RATIO)
    }

    /// Raises the Kalman filters' rate model to what the span's consensus (the array's
    /// median) shows of the motion: the random walk's intensity to the RMS change of the
    /// consensus per sqrt(s), the Gauss-Markov spread to its standard deviation. The
    /// settings stay as floors, so a static span (whose consensus moves by its noise only)
    /// leaves them as they are.
    pub fn raise_rate_model(&self, series: &ModelSeries, options: &mut super::BaselineOptions) {
        let mut scratch = Vec::new();
        let m: Vec<f64> = (self.start..self.end)
            .map(|t| crate::fusion::errors::row_consensus(series, t, &mut scratch))
            .filter(|v| v.is_finite())
            .collect();
        if m.len() < 3 {
            return;
        }
        let steps = m.len() - 1;
        let change = (m.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / steps as f64 * series.rate_hz).sqrt();
        let mean = m.iter().sum::<f64>() / m.len() as f64;
        let sd = (m.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (m.len() - 1) as f64).sqrt();
        if change.is_finite() {
            options.kalman_rate_noise = options.kalman_rate_noise.max(change);
        }
        if sd.is_finite() {
            options.kalman_rate_sd = options.kalman_rate_sd.max(sd);
        }
    }
}

/// The n-cornered hat: per-gyro shares `d_i` of an additive figure known for every pair,
/// `g_ij = d_i + d_j` (row-major `k x k`, diagonal unused), by least squares:
/// `d_i = (S_i - T / (k - 1)) / (k - 2)` with `S_i = sum_j g_ij`, `T = sum_{i<j} g_ij`; two
/// gyros share their one figure equally.
pub fn hat(g: &[f64], k: usize) -> Vec<f64> {
    if k == 2 {
        return vec![0.5 * g[1]; 2];
    }
    let s: Vec<f64> = (0..k).map(|i| (0..k).filter(|&j| j != i).map(|j| g[i * k + j]).sum()).collect();
    let total = s.iter().sum::<f64>() / 2.0;
    s.iter().map(|si| (si - total / (k as f64 - 1.0)) / (k as f64 - 2.0)).collect()
}

/// Shares at or below zero (or not finite) take the smallest positive share among `gyros`.
fn floor_at_smallest_positive(out: &mut [GyroNoise], gyros: &[usize], field: impl Fn(&mut GyroNoise) -> &mut f64) {
    let smallest = gyros.iter().map(|&g| *field(&mut out[g])).filter(|v| *v > 0.0).fold(f64::INFINITY, f64::min);
    if smallest.is_finite() {
        for &g in gyros {
            let v = field(&mut out[g]);
            if !(*v > 0.0) {
                *v = smallest;
            }
        }
    }
}

impl GyroNoise {
    /// The noise figures of the samples `y` of gyro `name` (a few missing ones are left
    /// out; many leave the gyro out).
    pub fn of(name: &str, y: &[f64], rate_hz: f64) -> GyroNoise {
        let mut out = GyroNoise {
            gyro: name.to_string(),
            excluded: None,
            mean_dps: f64::NAN,
            noise_density_dps_sqrt_hz: f64::NAN,
            rate_random_walk_dps_sqrt_s: f64::NAN,
            rate_random_walk_is_bound: false,
        };
        // a few missing samples are left out (the Allan analysis then concatenates); many
        // leave the gyro out of the baselines
        let missing = y.iter().filter(|v| !v.is_finite()).count();
        if missing * 10 > y.len() {
            out.excluded = Some(format!("{missing} of {} samples missing in the calibration span", y.len()));
            return out;
        }
        let finite: Vec<f64> = y.iter().copied().filter(|v| v.is_finite()).collect();
        let y = finite.as_slice();
        out.mean_dps = y.iter().sum::<f64>() / y.len() as f64;
        if y.iter().all(|&v| v == y[0]) {
            out.excluded = Some("constant output (stuck) in the calibration span".into());
            return out;
        }
        // the angles once, for the curve and the figures
        let figures = check_rate(y, rate_hz).and_then(|()| {
            let angle = integrate_in_place(y.to_vec(), rate_hz);
            let c = allan_deviation_of_angle(&angle, rate_hz, &TauGrid::Octave)?;
            allan_figures_of_angle(&angle, rate_hz, &c).map(|f| (c, f))
        });
        let Ok((curve, f)) = figures else {
            out.excluded = Some("calibration span too short for an Allan analysis".into());
            return out;
        };
        out.noise_density_dps_sqrt_hz = match f.arw_deg_sqrt_h {
            Some(arw) => arw / 60.0,
            None => curve.adev[0] * curve.tau[0].sqrt(),
        };
        match f.rrw_deg_h_sqrt_h {
            Some(k) => out.rate_random_walk_dps_sqrt_s = k / (3600.0 * 60.0),
            None => {
                let last = curve.tau.len() - 1;
                out.rate_random_walk_dps_sqrt_s = curve.adev[last] * (3.0 / curve.tau[last]).sqrt();
                out.rate_random_walk_is_bound = true;
            }
        }
        if !(out.noise_density_dps_sqrt_hz > 0.0) {
            out.excluded = Some("no white noise in the calibration span".into());
        }
        out
    }
}
