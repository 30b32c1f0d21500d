//! `noise_burst`: a gyro's noise far above its own history, relative to the others, or
//! above it for long enough.
//!
//! The window statistic is the log of the median absolute first difference of the gyro's
//! parity deviation over the last `window` samples: a noise scale that ignores the slow
//! bias wander, in which common-mode vibration cancels (a burst the whole array feels is
//! not one gyro's fault), and which the short volatility spikes of healthy heteroskedastic
//! noise hardly move (a mean would follow them: measured, its tail was several times
//! heavier, and a CUSUM of the mean raised false alarms on days the median's did not).
//! Its reference is the running mean and spread of the same statistic over healthy
//! samples, `guard` samples behind: `z = (L - mean) / sd`. The spread never falls below
//! that of the log of a median of `window` absolute normal differences,
//! `sqrt(1.36 / window)`. The test starts once the reference holds `reference / 4` values
//! (Student's correction covers so few).
//!
//! Two statistics meet the alarm level, as in Lucas's combined Shewhart-CUSUM scheme:
//! `z` itself over `burst_window` (120 s: quick on strong bursts), and the CUSUM of the
//! same statistic over `burst_cusum_window` ([`super::cusum`]), for the weak lasting rise a
//! single window cannot show: a gyro whose noise doubles moves `z` by two or three only,
//! below any level a rare false-alarm rate allows one window, but on every window from
//! then on, and the CUSUM adds that up (with the window test alone such a gyro was found
//! in 8 of 100 seeds; with both, in all). The CUSUM's window is long enough (90 s) that the
//! volatility clusters of healthy GARCH-like noise, seconds to a minute long, are averaged
//! within it: with 30 s windows its healthy excursions had a tail much heavier than its
//! Brownian law and raised false alarms at several times the budget, at 75 s still over
//! it. Each threshold follows its own observed tail ([`super::threshold`]); the two share
//! the burst test's false-alarm rate.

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
