//! Overlapping Allan deviation of a rate series (IEEE Std 952-1997) and the noise figures
//! read off it.
//!
//! The rate samples `y_k` (deg/s, spacing `tau0 = 1/rate`) are integrated to an angle
//! `x_0 = 0, x_{k+1} = x_k + y_k tau0`. For a cluster of `m` samples (`tau = m tau0`):
//!
//! ```text
//! sigma^2(tau) = sum_{i=0}^{N-2m} (x_{i+2m} - 2 x_{i+m} + x_i)^2 / (2 tau^2 (N + 1 - 2m))
//! ```
//!
//! (`N` rates give `N + 1` angles; the same arithmetic as allantools' `oadev` with
//! `data_type='freq'`). A tau is kept only if at least two terms enter the sum.
//!
//! How the figures are read off the curve ([`AllanFigures`]):
//! - **ARW** (deg/sqrt(h)): the -1/2-slope line `sigma = N / sqrt(tau)` fitted in log space
//!   through the deviations at tau = 1, 2 and 4 s (`N = exp(mean(ln sigma + ln tau / 2))`),
//!   i.e. the line read at tau = 1 s, times 60 to go from deg/sqrt(s) to deg/sqrt(h). These
//!   three taus are computed whatever the grid, when the rate makes them whole clusters.
//! - **Bias instability** (deg/h): the minimum of the curve on the chosen grid, times 3600,
//!   divided by 0.664 (IEEE 952's rounding of `sqrt(2 ln 2 / pi)`). The undivided minimum and
//!   the tau where it occurs are reported too.
//! - **Rate random walk** (deg/h/sqrt(h)): the +1/2-slope line `sigma = K sqrt(tau / 3)`
//!   fitted in log space to the grid points beyond the minimum, read at tau = 3 s
//!   (`K`, deg/s/sqrt(s), times 3600 * 60). `None` when the minimum is the last point: the
//!   record is too short to show rate random walk.

use crate::model::error::{check_finite, ModelError};

/// IEEE Std 952's factor between the flicker floor of the Allan deviation and the bias
/// instability coefficient.
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664;

/// Which cluster times to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub enum TauGrid {
    /// `m = 1, 2, 4, ...` (allantools' `taus='octave'`).
    Octave,
    /// `per_decade` log-spaced taus per decade from `tau0` up to the record length, rounded
    /// down to whole clusters and deduplicated.
    LogSpaced {
        /// Points per decade.
        per_decade: usize,
    },
    /// Explicit taus in seconds, rounded down to whole clusters.
    Explicit(Vec<f64>),
}

/// An Allan deviation curve.
#[derive(Debug, Clone, PartialEq)]
pub struct AllanCurve {
    /// Cluster times, seconds.
    pub tau: Vec<f64>,
    /// Allan deviation, in the data's unit (deg/s).
    pub adev: Vec<f64>,
    /// Number of terms in each sum.
    pub n_terms: Vec<usize>,
}

/// Figures read off the curve (see the module docs for how).
#[derive(Debug, Clone, PartialEq)]
pub struct AllanFigures {
    /// Angle random walk, deg/sqrt(h); `None` if tau = 1, 2, 4 s are not available.
    pub arw_deg_sqrt_h: Option<f64>,
    /// Bias instability, deg/h.
    pub bias_instability_deg_h: f64,
    /// Minimum of the Allan deviation, deg/h (undivided).
    pub min_adev_deg_h: f64,
    /// Tau at the minimum, s.
    pub tau_at_min_s: f64,
    /// Rate random walk at tau = 3 s, deg/h/sqrt(h).
    pub rrw_deg_h_sqrt_h: Option<f64>,
}

/// Overlapping Allan deviation of `rate` sampled at `rate_hz` on the grid `grid`.
pub fn allan_deviation(rate: &[f64], rate_hz: f64, grid: &TauGrid) -> Result<AllanCurve, ModelError> {
    check_rate(rate, rate_hz)?;
    allan_deviation_of_angle(&integrate(rate, rate_hz), rate_hz, grid)
}

/// Reads ARW, bias instability and rate random walk off `curve` (`rate` is needed for the
/// ARW taus when the grid lacks them).
pub fn allan_figures(rate: &[f64], rate_hz: f64, curve: &AllanCurve) -> Result<AllanFigures, ModelError> {
    if curve.adev.is_empty() {
        return Err(ModelError::TooFewSamples { what: "Allan figures", needed: 3, got: rate.len() });
    }
    allan_figures_of_angle(&integrate(rate, rate_hz), rate_hz, curve)
}

/// The checks of [`allan_deviation`] on its rates.
pub fn check_rate(rate: &[f64], rate_hz: f64) -> Result<(), ModelError> {
    check_finite(rate)?;
    if !(rate_hz > 0.0) {
        return Err(ModelError::InvalidInput(format!("sample rate must be positive, got {rate_hz}")));
    }
    if rate.len() < 3 {
        return Err(ModelError::TooFewSamples { what: "Allan deviation", needed: 3, got: rate.len() });
    }
    Ok(())
}

/// [`allan_deviation`] of the angles `integrate_in_place` made of checked rates
/// ([`check_rate`]): the same curve, bit for bit.
pub fn allan_deviation_of_angle(angle: &[f64], rate_hz: f64, grid: &TauGrid) -> Result<AllanCurve, ModelError> {
    let n = angle.len().saturating_sub(1);
    let ms = cluster_sizes(n, rate_hz, grid);
    let mut curve = AllanCurve { tau: Vec::new(), adev: Vec::new(), n_terms: Vec::new() };
    for m in ms {
        if let Some((dev, terms)) = adev_at(angle, m, rate_hz) {
            curve.tau.push(m as f64 / rate_hz);
            curve.adev.push(dev);
            curve.n_terms.push(terms);
        }
    }
    Ok(curve)
}

/// [`allan_figures`] from the angles of the rates.
pub fn allan_figures_of_angle(angle: &[f64], rate_hz: f64, curve: &AllanCurve) -> Result<AllanFigures, ModelError> {
    if curve.adev.is_empty() {
        let got = angle.len().saturating_sub(1);
        return Err(ModelError::TooFewSamples { what: "Allan figures", needed: 3, got });
    }
    let phase = angle;
    let mut arw_terms = Vec::new();
    for tau in [1.0, 2.0, 4.0] {
        let m = tau * rate_hz;
        if (m - m.round()).abs() > 1e-9 || m < 0.5 {
            continue;
        }
        let dev = match curve.tau.iter().position(|t| (t - tau).abs() < 1e-12) {
            Some(i) => Some(curve.adev[i]),
            None => adev_at(phase, m.round() as usize, rate_hz).map(|d| d.0),
        };
        if let Some(d) = dev {
            arw_terms.push(d.ln() + 0.5 * tau.ln());
        }
    }
    let arw = (arw_terms.len() == 3).then(|| 60.0 * (arw_terms.iter().sum::<f64>() / 3.0).exp());
    let (imin, min) =
        curve.adev.iter().copied().enumerate().min_by(|a, b| a.1.total_cmp(&b.1)).expect("curve is not empty");
    let tail: Vec<f64> =
        (imin + 1..curve.tau.len()).map(|i| curve.adev[i].ln() - 0.5 * (curve.tau[i] / 3.0).ln()).collect();
    let rrw = (!tail.is_empty()).then(|| (tail.iter().sum::<f64>() / tail.len() as f64).exp() * 3600.0 * 60.0);
    Ok(AllanFigures {
        arw_deg_sqrt_h: arw,
        bias_instability_deg_h: min * 3600.0 / BIAS_INSTABILITY_FACTOR,
        min_adev_deg_h: min * 3600.0,
        tau_at_min_s: curve.tau[imin],
        rrw_deg_h_sqrt_h: rrw,
    })
}

/// Angle `x_0 = 0, x_{k+1} = x_k + y_k / rate_hz`.
fn integrate(rate: &[f64], rate_hz: f64) -> Vec<f64> {
    let mut v = Vec::with_capacity(rate.len() + 1);
    v.extend_from_slice(rate);
    integrate_in_place(v, rate_hz)
}

/// The angles of `rate` in its own memory: `N` rates become the `N + 1` angles (give it
/// room for one more value, or it grows once). A day's column at a high model rate is
/// then held once, not twice.
pub fn integrate_in_place(mut rate: Vec<f64>, rate_hz: f64) -> Vec<f64> {
    let dt = 1.0 / rate_hz;
    let mut acc = 0.0;
    for v in rate.iter_mut() {
        let y = *v;
        *v = acc;
        acc += y * dt;
    }
    rate.push(acc);
    rate
}

/// Deviation and term count for cluster size `m`, or `None` if fewer than two terms.
fn adev_at(phase: &[f64], m: usize, rate_hz: f64) -> Option<(f64, usize)> {
    if m == 0 || phase.len() < 2 * m + 2 {
        return None;
    }
    let terms = phase.len() - 2 * m;
    let mut s = 0.0;
    for i in 0..terms {
        let v = phase[i + 2 * m] - 2.0 * phase[i + m] + phase[i];
        s += v * v;
    }
    let tau = m as f64 / rate_hz;
    Some(((s / (2.0 * terms as f64)).sqrt() / tau, terms))
}

/// Cluster sizes of a grid for `n` rate samples, ascending and unique.
fn cluster_sizes(n: usize, rate_hz: f64, grid: &TauGrid) -> Vec<usize> {
    let n_phase = n + 1;
    let mut ms: Vec<usize> = match grid {
        TauGrid::Octave => {
            let maxk = (n_phase as f64).log2().floor() as u32;
            (0..=maxk).map(|k| 1usize << k).collect()
        }
        TauGrid::LogSpaced { per_decade } => {
            let decades = (n_phase as f64).log10();
            let count = ((*per_decade as f64) * decades).floor().max(1.0) as usize;
            (0..count).map(|i| 10f64.powf(decades * i as f64 / (count.max(2) - 1) as f64).floor() as usize).collect()
        }
        TauGrid::Explicit(taus) => {
            taus.iter().filter(|t| **t > 0.0).map(|t| (t * rate_hz + 1e-9).floor() as usize).collect()
        }
    };
    ms.retain(|&m| m >= 1 && m < n_phase);
    ms.sort_unstable();
    ms.dedup();
    ms
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_noise_slope_is_minus_one_half() {
        // a deterministic pseudo-random white sequence (LCG), unit variance-ish
        let mut s: u64 = 12345;
        let y: Vec<f64> = (0..200_000)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 12f64.sqrt()
            })
            .collect();
        let c = allan_deviation(&y, 1.0, &TauGrid::Octave).unwrap();
        // white noise with unit variance: sigma(tau) = 1/sqrt(tau)
        for (t, d) in c.tau.iter().zip(&c.adev).take(8) {
            assert!((d * t.sqrt() - 1.0).abs() < 0.05, "tau {t}: {d}");
        }
        let f = allan_figures(&y, 1.0, &c).unwrap();
        assert!((f.arw_deg_sqrt_h.unwrap() / 60.0 - 1.0).abs() < 0.02);
    }

    #[test]
    fn grids_are_whole_clusters_within_the_record() {
        assert_eq!(cluster_sizes(3240, 1.0, &TauGrid::Octave), vec![1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048]);
        assert_eq!(cluster_sizes(100, 10.0, &TauGrid::Explicit(vec![0.1, 0.25, 1.0, 1.0])), vec![1, 2, 10]);
        let log = cluster_sizes(10_000, 1.0, &TauGrid::LogSpaced { per_decade: 5 });
        assert!(log.windows(2).all(|w| w[0] < w[1]) && log[0] == 1 && *log.last().unwrap() <= 10_000);
    }
}
