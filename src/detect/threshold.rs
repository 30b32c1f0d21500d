//! Thresholds from a false-alarm rate for the statistical tests (`bias_drift`,
//! `noise_burst`).
//!
//! An alarm is an upcrossing of the threshold by a standardised moving-window statistic.
//! Three steps turn a rate of alarms per gyro and sample into a level:
//!
//! 1. **The normal law** (the prior): a moving-window statistic over `w` samples changes
//!    by about `sqrt(2 / w)` standard deviations per sample, so by Rice's formula in
//!    discrete time it crosses `c` upwards with probability
//!    `exp(-c^2 / 2) sqrt(2 / w) / (2 pi)` per sample ([`upcrossing_rate`],
//!    [`upcrossing_level`]).
//! 2. **An estimated spread**: the statistic is standardised by a spread estimated from
//!    the healthy history, few independent values early in a recording; it is scaled by
//!    `z_alpha / t_alpha(df)` (Student) so that the normal law holds again
//!    ([`EstimatedSpread`]).
//! 3. **The observed tail**: on real noise (bias instability, variance clusters) the tail
//!    is heavier or lighter than the normal; the level follows the peaks of the healthy
//!    statistic above a base, starting from the normal law's tail as a prior worth
//!    [`PRIOR_PEAKS`] peaks ([`super::tail`]).
//!
//! A CUSUM of such a statistic ([`super::cusum`]) takes the same three steps with the
//! Brownian run length of the CUSUM in place of Rice's formula
//! ([`AdaptiveThreshold::cusum`]): its healthy excursions have an exponential tail, the form
//! the peaks over a base assume; their observed mean excess replaces the Brownian one
//! (measured on GARCH-like noise with 30 s windows: 1.3 to 2.5 times the Brownian one).

use serde::{Deserialize, Serialize};

use super::cusum;
use super::tail::{ClusterTail, Prior};
use crate::model::pvalue::{normal_upper_quantile, student_upper_quantile};

/// Base of the observed tail, in standard deviations of the statistic: low enough for
/// many clusters above it (several per gyro and hour), high enough to be in the tail.
pub const TAIL_BASE: f64 = 1.5;
/// Peaks remembered (the tail follows slow changes of the noise, in bounded memory).
pub const TAIL_PEAKS: usize = 2000;
/// Weight of the normal law as the tail's prior, in peaks (about an hour of a six-gyro
/// array's healthy clusters).
pub const PRIOR_PEAKS: f64 = 20.0;

/// The probability per sample that a standardised normal moving-window statistic
/// (window `w`) crosses `c` upwards (Rice): `exp(-c^2 / 2) sqrt(2 / w) / (2 pi)`.
pub fn upcrossing_rate(c: f64, w: usize) -> f64 {
    (-0.5 * c * c).exp() / (2.0 * std::f64::consts::PI) * (2.0 / w.max(1) as f64).sqrt()
}

/// The level `c` that a standardised normal moving-window statistic (window `w`) crosses
/// upwards with probability `rate` per sample (the inverse of [`upcrossing_rate`], by
/// bisection).
pub fn upcrossing_level(rate: f64, w: usize) -> f64 {
    let (mut lo, mut hi) = (0.0, 40.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if upcrossing_rate(mid, w) > rate {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// `P(Z > z)` for a standard normal `Z`.
pub fn normal_tail(z: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(z / std::f64::consts::SQRT_2)
}

/// Accounts for a spread estimated from few independent values: a statistic standardised
/// by such an estimate follows Student's t with (independent values - 1) degrees of
/// freedom, not the normal law, so `z` is scaled by `z_alpha / t_alpha(df)` before it meets
/// the normal threshold `z_alpha`.
#[derive(Debug, Clone)]
pub struct EstimatedSpread {
    alpha: f64,
    z: f64,
    factors: Vec<f64>,
}

impl EstimatedSpread {
    /// For a one-sided tail probability `alpha`.
    pub fn new(alpha: f64) -> Self {
        EstimatedSpread { alpha, z: normal_upper_quantile(alpha), factors: Vec::new() }
    }

    /// `z` of a spread estimated from `samples` values, one independent per `window`.
    pub fn deflate(&mut self, z: f64, samples: usize, window: usize) -> f64 {
        let df = (samples / window.max(1)).saturating_sub(1).clamp(1, 1000);
        while self.factors.len() <= df {
            let k = self.factors.len().max(1) as f64;
            self.factors.push(self.z / student_upper_quantile(self.alpha, k));
        }
        z * self.factors[df]
    }
}

/// Base of a CUSUM's observed tail, as a share of its prior level: many healthy
/// excursions pass it (one per few windows), all of them in the exponential tail.
pub const CUSUM_TAIL_BASE: f64 = 0.25;

/// The threshold of one statistical test, pooled over the gyros of the array.
#[derive(Debug, Clone)]
pub struct AdaptiveThreshold {
    rate: f64,
    window: usize,
    two_sided: bool,
    normal_level: f64,
    spread: EstimatedSpread,
    tail: ClusterTail,
}

/// What a threshold was set for and where it ended, for the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailSummary {
    /// Alarms per gyro and sample the test may raise.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub rate: f64,
    /// The level the normal law gives for that rate (the prior; for a CUSUM, the level of
    /// its Brownian approximation).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub normal_level: f64,
    /// The level in force at the end of the run.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub level: f64,
    /// Healthy cluster peaks above the base it learned from.
    pub peaks: usize,
    /// Their mean excess over the base (prior included).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub mean_excess: f64,
}

impl Default for TailSummary {
    fn default() -> Self {
        TailSummary { rate: f64::NAN, normal_level: f64::NAN, level: f64::NAN, peaks: 0, mean_excess: f64::NAN }
    }
}

impl AdaptiveThreshold {
    /// A threshold for `rate` alarms per gyro and sample of a statistic over `window`
    /// samples, for `gyros` gyros; `two_sided`: alarms on `|z|`.
    pub fn new(rate: f64, window: usize, gyros: usize, two_sided: bool) -> Self {
        let sides = if two_sided { 2.0 } else { 1.0 };
        let normal_level = upcrossing_level(rate / sides, window);
        let prior =
            Prior::through(PRIOR_PEAKS, TAIL_BASE, sides * upcrossing_rate(TAIL_BASE, window), normal_level, rate);
        AdaptiveThreshold {
            rate,
            window,
            two_sided,
            normal_level,
            spread: EstimatedSpread::new(normal_tail(normal_level)),
            tail: ClusterTail::new(gyros, TAIL_BASE, window, TAIL_PEAKS, prior),
        }
    }

    /// A threshold for `rate` alarms per gyro and sample of the CUSUM, with allowance `k`,
    /// of a standardised statistic over `window` samples, for `gyros` gyros; `two_sided`:
    /// of the larger of an upper and a lower CUSUM (each side has half the rate). Its tail
    /// is learned above `tail_base` of the prior level ([`CUSUM_TAIL_BASE`] unless the
    /// statistic's far tail is known to be heavier than its near one).
    pub fn cusum(rate: f64, window: usize, gyros: usize, k: f64, two_sided: bool, tail_base: f64) -> Self {
        let sides = if two_sided { 2.0 } else { 1.0 };
        let normal_level = cusum::level(rate / sides, k, window);
        let base = tail_base * normal_level;
        let at_base = sides / cusum::run_length(base, k, window);
        let prior = Prior::through(PRIOR_PEAKS, base, at_base, normal_level, rate);
        AdaptiveThreshold {
            rate,
            window,
            two_sided: false,
            normal_level,
            // (the window values that matter are those a little above the allowance)
            spread: EstimatedSpread::new(normal_tail(2.0 * k)),
            tail: ClusterTail::new(gyros, base, window, TAIL_PEAKS, prior),
        }
    }

    /// `z` (standardised by a spread from `samples` values) deflated for the estimated
    /// spread: what meets the level.
    pub fn standardise(&mut self, z: f64, samples: usize) -> f64 {
        self.spread.deflate(z, samples, self.window)
    }

    /// The level now.
    pub fn level(&self) -> f64 {
        self.tail.level(self.rate)
    }

    /// A standardised `z` in units of `level` (an alarm from 1 on).
    pub fn ratio(&self, z: f64, level: f64) -> f64 {
        self.folded(z) / level
    }

    fn folded(&self, z: f64) -> f64 {
        if self.two_sided {
            z.abs()
        } else {
            z
        }
    }

    /// A healthy gyro's standardised statistic teaches the tail.
    pub fn learn(&mut self, g: usize, z: f64) {
        self.tail.push(g, self.folded(z));
    }

    /// Gyro `g` was flagged or lost (or its consensus held a faulty gyro): its cluster in
    /// progress is not learned.
    pub fn discard(&mut self, g: usize) {
        self.tail.discard(g);
    }

    /// For the report.
    pub fn summary(&self) -> TailSummary {
        let f = self.tail.fit();
        TailSummary {
            rate: self.rate,
            normal_level: self.normal_level,
            level: self.level(),
            peaks: f.peaks,
            mean_excess: f.mean_excess,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upcrossing_level_inverts_the_rate() {
        for (rate, w) in [(1e-6, 120), (1e-8, 30), (1e-3, 10)] {
            let c = upcrossing_level(rate, w);
            assert!((upcrossing_rate(c, w) / rate - 1.0).abs() < 1e-9, "{rate} {w}");
        }
    }

    /// Without data the threshold is the normal level, raised for the few peaks the prior
    /// stands for.
    #[test]
    fn a_fresh_threshold_is_near_the_normal_level() {
        let t = AdaptiveThreshold::new(1e-7, 120, 6, false);
        let s = t.summary();
        assert!(s.level > s.normal_level && s.level < 1.5 * s.normal_level, "{s:?}");
    }
}
