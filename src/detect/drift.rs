//! `bias_drift`: a gyro moving away from the consensus of the others.
//!
//! The statistic is the gyro's parity deviation `e_t = y_t - mean of the other healthy
//! gyros` (the true rate cancels). Its recent mean (the last `window` samples) is compared
//! with a reference level: a long running mean of the same deviation, fed with samples
//! that left the recent window more than `guard` samples ago while the gyro was healthy
//! (so a slow fault does not drag the reference along at once). The difference
//! `D = recent - reference` is standardised by its root-mean-square over the warm-up
//! samples (the first `reference / 2` samples once the reference holds as many, assumed
//! healthy), which
//! takes in whatever a healthy gyro does against the others (white noise, bias
//! instability, rate random walk): `z = D / rms(D)`, an alarm when `|z|` passes the
//! threshold. Afterwards the scale keeps learning from healthy samples, slowly (memory of
//! ten references), so that a developing fault does not teach the test at once that it is
//! normal; it never falls below the white-noise spread of `D`. The threshold is set as for
//! the burst test ([`super::threshold`]), on `|z|`.

use super::running::{Delay, Running, Window};
use super::Raw;

/// One gyro's drift statistic.
#[derive(Debug, Clone)]
pub struct DriftTest {
    recent: Window,
    delay: Delay,
    reference: Running,
    scale: Running,
    white: Running,
    window: usize,
    reference_len: usize,
    warmup: usize,
    /// The `D` the scale learned from at the last sample, if it did.
    taught: Option<f64>,
}

impl DriftTest {
    /// A test with a recent window of `window`, a reference memory of `reference` samples
    /// behind a gap of `guard`.
    pub fn new(window: usize, reference: usize, guard: usize) -> Self {
        DriftTest {
            recent: Window::new(window),
            delay: Delay::new(guard),
            reference: Running::new(reference),
            scale: Running::new(10 * reference),
            white: Running::new(reference),
            window,
            reference_len: reference,
            warmup: reference / 2,
            taught: None,
        }
    }

    /// Forgets the short-term state (after a gap); the reference is kept.
    pub fn restart(&mut self) {
        self.recent.clear();
        self.delay.clear();
    }

    /// Forgets the level and the short-term state (the scale is kept): the deviations
    /// change their meaning, and the test answers again once its reference is half full.
    pub fn relearn_level(&mut self) {
        self.restart();
        self.reference = Running::new(self.reference_len);
    }

    /// Takes the deviation of one sample; `healthy` says whether it may teach the
    /// reference, `quiet` whether the test is far enough from an alarm that what leaves
    /// the guard now may (so that a fault growing too slowly to trip the test yet does not
    /// drag its own reference along). Returns `D` with its healthy variance, once warmed
    /// up.
    pub fn push(&mut self, e: f64, healthy: bool, quiet: bool) -> Option<Raw> {
        self.taught = None;
        if let Some(old) = self.recent.push(e) {
            if let Some(v) = self.delay.push(old, healthy) {
                if quiet {
                    self.reference.push(v);
                }
            }
        }
        if healthy && self.recent.is_full() {
            self.white.push(self.recent.var());
        }
        if !self.recent.is_full() || self.reference.count() < self.reference_len / 2 {
            return None;
        }
        let d = self.recent.mean() - self.reference.mean();
        if self.scale.count() < self.warmup {
            if healthy {
                self.scale.push(d * d);
                self.taught = Some(d);
            }
            return None;
        }
        // white noise alone: var(D) = s^2 (1/window + 1/(2 reference)) for the running mean
        let floor = self.white.mean() * (1.0 / self.window as f64 + 0.5 / self.reference_len as f64);
        let raw = Raw {
            value: d,
            var: self.scale.mean().max(floor),
            samples: self.scale.count().min(10 * self.reference_len),
        };
        if healthy && quiet {
            self.scale.push(d * d);
            self.taught = Some(d);
        }
        (d.is_finite() && raw.var > 0.0).then_some(raw)
    }

    /// The `D` the scale learned from at the last sample, if it did (what the array's
    /// [`super::pool::LeaveOneOut`] learns from too).
    pub fn taught(&self) -> Option<f64> {
        self.taught
    }
}
