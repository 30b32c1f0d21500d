//! Table 2 over all windows: the median and 5-95 % range of every estimate.

use serde::{Deserialize, Serialize};

use std::path::Path;

use crate::fusion::rolling::{Outcome, WindowRecord};
use crate::spill::SpilledColumn;

/// Median and 5-95 % range of one estimate over the windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Median.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub median: f64,
    /// 5 % quantile.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub p05: f64,
    /// 95 % quantile.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub p95: f64,
    /// Windows that entered.
    pub windows: usize,
}

/// One gyro's GARCH estimates over the fitted windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GarchSpread {
    /// Gyro.
    pub gyro: String,
    /// Mean, deg/s.
    pub mu: Spread,
    /// Intercept, (deg/s)^2.
    pub omega: Spread,
    /// ARCH coefficient.
    pub alpha: Spread,
    /// GARCH coefficient.
    pub beta: Spread,
    /// Persistence `alpha + beta`.
    pub persistence: Spread,
}

/// All windows' estimates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WindowEstimates {
    /// Per gyro.
    pub garch: Vec<GarchSpread>,
    /// DCC `a` (absent without DCC fits).
    pub dcc_a: Option<Spread>,
    /// DCC `b`.
    pub dcc_b: Option<Spread>,
}

/// Quantile `q` of sorted `v` (linear interpolation, numpy's default).
fn quantile(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// The spread of `values` (`None` when empty).
pub fn spread(mut values: Vec<f64>) -> Option<Spread> {
    values.retain(|v| v.is_finite());
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    Some(Spread {
        median: quantile(&values, 0.5),
        p05: quantile(&values, 0.05),
        p95: quantile(&values, 0.95),
        windows: values.len(),
    })
}

/// The estimates of every fitted window, kept for their spreads in a temporary file as the
/// windows come (a day at 10 Hz has some 29,000 windows): per window, for each gyro its
/// mean, intercept, ARCH and GARCH coefficients and persistence (NaN when left out), then
/// the DCC `a` and `b` (NaN when not fitted).
#[derive(Debug)]
pub struct EstimateLog {
    values: SpilledColumn,
    /// Gyros.
    n: usize,
    fitted: usize,
}

/// Estimates per gyro in an [`EstimateLog`] record.
const PER_GYRO: usize = 5;

impl EstimateLog {
    /// An empty log for `n` gyros, in a temporary file under `dir`.
    pub fn new(n: usize, dir: &Path) -> std::io::Result<Self> {
        Ok(EstimateLog { values: SpilledColumn::new(dir)?, n, fitted: 0 })
    }

    /// Adds the next window's estimates, if it was fitted.
    pub fn push(&mut self, w: &WindowRecord) -> std::io::Result<()> {
        if w.outcome != Outcome::Fitted {
            return Ok(());
        }
        assert_eq!(w.gyros.len(), self.n, "a window of the log's gyros");
        let mut record = Vec::with_capacity(PER_GYRO * self.n + 2);
        for g in &w.gyros {
            record.extend(match &g.params {
                Some(p) => [
                    p.mu,
                    p.omega,
                    p.alpha[0],
                    p.beta.first().copied().unwrap_or(0.0),
                    p.alpha.iter().sum::<f64>() + p.beta.iter().sum::<f64>(),
                ],
                None => [f64::NAN; PER_GYRO],
            });
        }
        record.extend(w.dcc.map_or([f64::NAN; 2], |d| [d.a, d.b]));
        self.fitted += 1;
        self.values.push_all(&record)
    }

    /// The spreads over the fitted windows logged (`None` without any), reading one
    /// estimate back at a time. A gyro enters when it has estimates in some window (a
    /// window that left it out does not count towards its spreads).
    pub fn finish(mut self, gyros: &[String]) -> std::io::Result<Option<WindowEstimates>> {
        if self.fitted == 0 {
            return Ok(None);
        }
        let stride = PER_GYRO * self.n + 2;
        let mut read = |field: usize| self.values.read_strided(field, stride).map(spread);
        let mut garch = Vec::new();
        for (g, name) in gyros.iter().enumerate() {
            let f = PER_GYRO * g;
            let (Some(mu), Some(omega), Some(alpha), Some(beta), Some(persistence)) =
                (read(f)?, read(f + 1)?, read(f + 2)?, read(f + 3)?, read(f + 4)?)
            else {
                continue;
            };
            garch.push(GarchSpread { gyro: name.clone(), mu, omega, alpha, beta, persistence });
        }
        let (dcc_a, dcc_b) = (read(stride - 2)?, read(stride - 1)?);
        Ok(Some(WindowEstimates { garch, dcc_a, dcc_b }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_numpy() {
        // numpy.quantile([1..10], [.05, .5, .95]) = 1.45, 5.5, 9.55
        let s = spread((1..=10).rev().map(f64::from).collect()).unwrap();
        assert!((s.p05 - 1.45).abs() < 1e-12 && (s.median - 5.5).abs() < 1e-12 && (s.p95 - 9.55).abs() < 1e-12);
        assert!(spread(vec![f64::NAN]).is_none());
    }

    #[test]
    fn the_log_spreads_each_estimate_over_the_fitted_windows() {
        use crate::fusion::rolling::GyroWindow;
        use crate::model::dcc::DccParams;
        use crate::model::garch::GarchParams;
        let gyro = |p: Option<GarchParams>| GyroWindow {
            params: p,
            loglik: 0.0,
            converged: true,
            excluded: None,
            scale_error: 0.0,
        };
        let window = |k: usize, outcome: Outcome| WindowRecord {
            start: k,
            end: k + 10,
            cover_end: k + 11,
            gyros: vec![
                gyro(Some(GarchParams::garch11(k as f64, 0.1, 0.05, 0.9))),
                gyro(k.is_multiple_of(2).then(|| GarchParams::garch11(-(k as f64), 0.2, 0.1, 0.8))),
                gyro(None),
            ],
            dcc: (k > 2).then_some(DccParams { a: 0.01 * k as f64, b: 0.9 }),
            dcc_loglik: 0.0,
            dcc_converged: true,
            outcome,
            failure: None,
        };
        let dir = std::env::temp_dir().join(format!("gyrofuse-estimates-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let names: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        let mut log = EstimateLog::new(3, &dir).unwrap();
        assert!(EstimateLog::new(3, &dir).unwrap().finish(&names).unwrap().is_none());
        for k in 0..20 {
            let outcome = if k % 5 == 4 { Outcome::FallbackAverage } else { Outcome::Fitted };
            log.push(&window(k, outcome)).unwrap();
        }
        let e = log.finish(&names).unwrap().unwrap();
        let fitted: Vec<f64> = (0..20).filter(|k| k % 5 != 4).map(|k| k as f64).collect();
        assert_eq!(e.garch.len(), 2, "the gyro never estimated is left out");
        assert_eq!(e.garch[0].mu, spread(fitted.clone()).unwrap());
        let even: Vec<f64> = fitted.iter().filter(|k| (**k as usize).is_multiple_of(2)).map(|k| -k).collect();
        assert_eq!(e.garch[1].mu, spread(even).unwrap());
        assert!((e.garch[1].persistence.median - 0.9).abs() < 1e-15);
        assert_eq!(e.dcc_a, spread(fitted.iter().filter(|k| **k > 2.0).map(|k| 0.01 * k).collect()));
        assert_eq!(e.dcc_b.unwrap().windows, 13);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
