//! The accelerometers of a three-axis array, fused per body axis: the simple average of
//! the IMUs' body-frame specific force at each model sample, with the variance of that mean
//! from the IMUs' spread. The average assumes co-located sensors: on a rotating body, IMUs
//! apart feel different centripetal and tangential accelerations (no lever-arm correction
//! is made), which the spread then shows as variance.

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

/// Fuses `series` (one body axis: a column per IMU, in m/s^2).
pub fn average(series: &ModelSeries) -> FusedAcceleration {
    let n = series.len();
    let (mut mean, mut variance) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut row = Vec::with_capacity(series.rates.len());
    for t in 0..n {
        row.clear();
        row.extend(series.rates.iter().map(|c| c[t]).filter(|v| v.is_finite()));
        let k = row.len() as f64;
        let m = row.iter().sum::<f64>() / k;
        mean.push(if row.is_empty() { f64::NAN } else { m });
        variance.push(if row.len() < 2 {
            f64::NAN
        } else {
            row.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (k - 1.0) / k
        });
    }
    FusedAcceleration { timestamps_ns: series.timestamps.iter().collect(), mean, variance }
}
