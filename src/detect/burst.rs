//! `noise_burst`: a gyro's noise far above its own history, relative to the others.
//!
//! The statistic is the log of the median absolute first difference of the gyro's parity
//! deviation over the last `window` samples: a noise scale that ignores the slow bias
//! wander, in which common-mode vibration cancels (a burst the whole array feels is not
//! one gyro's fault), and which the short volatility spikes of healthy heteroskedastic
//! noise hardly move (a mean would follow them: measured, its tail was several times
//! heavier). It rises once a burst fills half the window. Its reference is the running
//! mean and spread of the same statistic over healthy samples, `guard` samples behind:
//! `z = (L - mean) / sd`, an alarm when `z` passes the threshold (one-sided). The spread
//! never falls below that of the log of a median of `window` absolute normal
//! differences, `sqrt(1.36 / window)`. The test starts once the reference holds
//! `reference / 4` values (Student's correction covers so few). The threshold follows the statistic's observed tail
//! ([`super::threshold`]).

use super::running::{Delay, MedianWindow, Running};
use super::Raw;

/// One gyro's burst statistic.
#[derive(Debug, Clone)]
pub struct BurstTest {
    recent: MedianWindow,
    delay: Delay,
    reference: Running,
    warmup: usize,
    floor: f64,
    memory: usize,
    last: Option<f64>,
}

impl BurstTest {
    /// A test over `window` samples with a reference memory of `reference` samples behind a
    /// gap of `guard` (at least `window`).
    pub fn new(window: usize, reference: usize, guard: usize) -> Self {
        BurstTest {
            recent: MedianWindow::new(window),
            // (each value covers its window: those learned never overlap the current one)
            delay: Delay::new(guard.max(window)),
            reference: Running::new(reference),
            warmup: reference / 4,
            // the spread of the log of a median of `window` absolute normal differences
            floor: (1.3604 / window.max(2) as f64).sqrt(),
            memory: reference,
            last: None,
        }
    }

    /// Forgets the short-term state (after a gap).
    pub fn restart(&mut self) {
        self.recent.clear();
        self.delay.clear();
        self.last = None;
    }

    /// Takes the deviation of one sample; returns `L - mean` with its healthy variance once
    /// warmed up.
    /// (`quiet`: whether the test is far enough from an alarm that the value leaving the
    /// guard now may teach the reference, see [`super::drift::DriftTest::push`].)
    pub fn push(&mut self, e: f64, healthy: bool, quiet: bool) -> Option<Raw> {
        // the median absolute first difference: a scale that ignores the slow bias wander
        // and the short volatility spikes of healthy heteroskedastic noise, and follows a
        // sustained rise
        let diff = self.last.map(|p| (e - p).abs());
        self.last = Some(e);
        let diff = diff?;
        self.recent.push(diff);
        if !self.recent.is_full() {
            return None;
        }
        let l = self.recent.median().max(1e-300).ln();
        let raw = (self.reference.count() >= self.warmup).then(|| Raw {
            value: l - self.reference.mean(),
            var: self.reference.var().max(self.floor * self.floor),
            samples: self.reference.count().min(self.memory),
        });
        if let Some(v) = self.delay.push(l, healthy) {
            if quiet {
                self.reference.push(v);
            }
        }
        raw.filter(|r| r.value.is_finite())
    }
}
