//! The calibration span of the baselines and the noise figures of its Allan analysis.
//!
//! The span is the first `len` model samples of the first gap-free segment that long (with
//! the default settings: the rows of the DCC's first estimation window). Per gyro it gives
//! the white-noise coefficient `N` (the ARW line at tau = 1 s, METHOD.md section 7) and the
//! rate-random-walk coefficient `K` (the +1/2 line beyond the Allan minimum; when the span
//! is too short to show one, the steepest +1/2 line through the last point, an upper bound).

use serde::{Deserialize, Serialize};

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

    /// The noise figures of every gyro over the span.
    pub fn noise(&self, series: &ModelSeries) -> Vec<GyroNoise> {
        series
            .gyros
            .iter()
            .zip(&series.rates)
            .map(|(g, r)| GyroNoise::of(g, &r[self.start..self.end], series.rate_hz))
            .collect()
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
