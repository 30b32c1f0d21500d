//! Table 2 over all windows: the median and 5-95 % range of every estimate.

use serde::{Deserialize, Serialize};

use crate::fusion::rolling::{Outcome, WindowRecord};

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

/// The spread of the estimates of the fitted windows among `windows`.
pub fn window_estimates(gyros: &[String], windows: &[WindowRecord]) -> Option<WindowEstimates> {
    let fitted: Vec<_> = windows.iter().filter(|w| w.outcome == Outcome::Fitted).collect();
    if fitted.is_empty() {
        return None;
    }
    let garch = gyros
        .iter()
        .enumerate()
        .filter_map(|(g, name)| {
            let ps: Vec<_> = fitted.iter().filter_map(|w| w.gyros[g].params.as_ref()).collect();
            let pick = |f: &dyn Fn(&crate::model::garch::GarchParams) -> f64| spread(ps.iter().map(|p| f(p)).collect());
            Some(GarchSpread {
                gyro: name.clone(),
                mu: pick(&|p| p.mu)?,
                omega: pick(&|p| p.omega)?,
                alpha: pick(&|p| p.alpha[0])?,
                beta: pick(&|p| p.beta.first().copied().unwrap_or(0.0))?,
                persistence: pick(&|p| p.alpha.iter().sum::<f64>() + p.beta.iter().sum::<f64>())?,
            })
        })
        .collect();
    Some(WindowEstimates {
        garch,
        dcc_a: spread(fitted.iter().filter_map(|w| w.dcc.map(|d| d.a)).collect()),
        dcc_b: spread(fitted.iter().filter_map(|w| w.dcc.map(|d| d.b)).collect()),
    })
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
}
