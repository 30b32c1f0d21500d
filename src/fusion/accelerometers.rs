//! The accelerometers of a three-axis array, fused per body axis. By default the simple
//! average of the IMUs' body-frame specific force at each model sample, with the variance
//! of that mean from the IMUs' spread; or any of the gyros' methods ([`fuse`]), which
//! model the accelerometers' errors against their consensus exactly as they model the
//! gyros'. Every method assumes co-located sensors: on a rotating body, IMUs apart feel
//! different centripetal and tangential accelerations (no lever-arm correction is made),
//! which the average's spread then shows as variance and a model takes for error.

use crate::fusion::baseline::{self, BaselineOptions};
use crate::fusion::method::Method;
use crate::fusion::rolling::{self, Correlation, Fusion, Mode, RollingOptions};
use crate::series::ModelSeries;

/// One body axis' fused acceleration at the model rate.
#[derive(Debug, Clone, PartialEq)]
pub struct FusedAcceleration {
    /// Sample times, ns (those of the model series).
    pub timestamps_ns: Vec<i64>,
    /// The average of the IMUs with a value, m/s^2 (NaN where none has).
    pub mean: Vec<f64>,
    /// The variance of that average, (m/s^2)^2: the IMUs' sample variance over their number
    /// (NaN with fewer than two).
    pub variance: Vec<f64>,
}

/// Fuses `series` (one body axis: a column per IMU, in m/s^2) with `method`: [`average`]
/// for [`Method::Average`], else the method as the gyros run it over a whole series, its
/// variance that of its weights (or, for the Kalman filters, the posterior variance).
/// Returns the notes the method makes (fallbacks, IMUs left out) beside the fusion.
pub fn fuse(
    series: &ModelSeries,
    method: Method,
    rolling: &RollingOptions,
    baselines: &BaselineOptions,
) -> (FusedAcceleration, Vec<String>) {
    let fusion = match method {
        Method::Average => return (average(series), Vec::new()),
        Method::Ccc | Method::Dcc => {
            let opts = RollingOptions {
                correlation: if method == Method::Ccc { Correlation::Constant } else { Correlation::Dynamic },
                ..rolling.clone()
            };
            let fusion = rolling::run_rolling(series, &opts);
            let notes = fallback_notes(&fusion);
            (fusion, notes)
        }
        _ => {
            let params = baseline::parameters(series, baselines, rolling.errors);
            let run = baseline::run(method, series, &params);
            (run.fusion, run.notes)
        }
    };
    let (Fusion { rate, variance, .. }, notes) = fusion;
    (FusedAcceleration { timestamps_ns: series.timestamps.iter().collect(), mean: rate, variance }, notes)
}

/// What a rolling fusion of the accelerometers says about its samples: how many fell back
/// to a simpler weighting.
fn fallback_notes(fusion: &Fusion) -> Vec<String> {
    let fallbacks = fusion.mode.iter().filter(|m| **m == Mode::Fallback).count();
    if fallbacks == 0 {
        return Vec::new();
    }
    vec![format!("{fallbacks} of {} samples fell back from the {} weights", fusion.rate.len(), fusion.method)]
}

/// Fuses `series` (one body axis: a column per IMU, in m/s^2) by the simple average.
pub fn average(series: &ModelSeries) -> FusedAcceleration {
    let n = series.len();
    let (mut mean, mut variance) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut row = Vec::with_capacity(series.rates.len());
    for t in 0..n {
        let (m, v) = average_row(series.rates.iter().map(|c| c[t]), &mut row);
        mean.push(m);
        variance.push(v);
    }
    FusedAcceleration { timestamps_ns: series.timestamps.iter().collect(), mean, variance }
}

/// [`average`] of one sample, its IMUs' `values`: the mean of those with a value (NaN if
/// none has) and the variance of that mean (NaN with fewer than two). `row` is work space.
pub fn average_row(values: impl Iterator<Item = f64>, row: &mut Vec<f64>) -> (f64, f64) {
    row.clear();
    row.extend(values.filter(|v| v.is_finite()));
    let k = row.len() as f64;
    let m = row.iter().sum::<f64>() / k;
    let mean = if row.is_empty() { f64::NAN } else { m };
    let variance =
        if row.len() < 2 { f64::NAN } else { row.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (k - 1.0) / k };
    (mean, variance)
}
