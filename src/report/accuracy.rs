//! The paper's Table 3: mean, 1-sigma, ARW and bias instability of every gyro, the simple
//! average and the fused output, over the samples the fusion covers, and the improvement
//! factor (METHOD.md section 7).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::model::allan::{allan_deviation, allan_figures, TauGrid};

/// Figures of one series (deg/s, deg/sqrt(h), deg/h).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figures {
    /// Mean, deg/s.
    pub mean: f64,
    /// Standard deviation (ddof 1), deg/s.
    pub std: f64,
    /// Angle random walk, deg/sqrt(h).
    pub arw_deg_sqrt_h: Option<f64>,
    /// Bias instability, deg/h.
    pub bias_instability_deg_h: f64,
}

/// Per series: `gyro1`.., `average`, `dcc`.
pub type Accuracy = BTreeMap<String, Figures>;

/// Improvement factors: `mean over the gyros of |figure| / |fused figure|`, and the same
/// against the simple average.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Improvement {
    /// Against the mean of the gyros.
    pub vs_gyros: Figures,
    /// Against the simple average.
    pub vs_average: Figures,
}

/// Figures of `y` sampled at `rate_hz`; `None` if too short for an Allan curve.
pub fn figures(y: &[f64], rate_hz: f64) -> Option<Figures> {
    let n = y.len();
    if n < 8 {
        return None;
    }
    let mean = y.iter().sum::<f64>() / n as f64;
    let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let curve = allan_deviation(y, rate_hz, &TauGrid::Octave).ok()?;
    let f = allan_figures(y, rate_hz, &curve).ok()?;
    Some(Figures { mean, std, arw_deg_sqrt_h: f.arw_deg_sqrt_h, bias_instability_deg_h: f.bias_instability_deg_h })
}

/// Improvement factors of `fused` over `gyros` and `average`.
pub fn improvement(gyros: &[&Figures], average: &Figures, fused: &Figures) -> Improvement {
    let ratio = |a: f64, b: f64| a.abs() / b.abs();
    let mean_of = |f: &dyn Fn(&Figures) -> f64| gyros.iter().map(|g| f(g).abs()).sum::<f64>() / gyros.len() as f64;
    let arw = |f: &Figures| f.arw_deg_sqrt_h.unwrap_or(f64::NAN);
    let fused_arw = arw(fused);
    Improvement {
        vs_gyros: Figures {
            mean: mean_of(&|f| f.mean) / fused.mean.abs(),
            std: mean_of(&|f| f.std) / fused.std,
            arw_deg_sqrt_h: Some(mean_of(&arw) / fused_arw),
            bias_instability_deg_h: mean_of(&|f| f.bias_instability_deg_h) / fused.bias_instability_deg_h,
        },
        vs_average: Figures {
            mean: ratio(average.mean, fused.mean),
            std: ratio(average.std, fused.std),
            arw_deg_sqrt_h: Some(ratio(arw(average), fused_arw)),
            bias_instability_deg_h: ratio(average.bias_instability_deg_h, fused.bias_instability_deg_h),
        },
    }
}
