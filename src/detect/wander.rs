//! `bias_drift`, accumulated: the CUSUM of the parity deviation's one-minute level,
//! whitened against the gyro's own bias wander.
//!
//! A slow drift (5e-5 deg/s per s) moves the deviation's level by less than a
//! moving-window test's threshold for a long time, and a window test forgets what it has
//! seen. Its evidence grows with time, so the test accumulates it; but a CUSUM's law holds
//! only for independent steps, and a healthy gyro's level wanders (bias instability, rate
//! random walk): its one-minute levels are strongly correlated, and their excursions,
//! summed, are no Brownian motion (a CUSUM of the window test's statistic raised 8 false
//! alarms in 20 days). So the level is whitened first:
//!
//! 1. `b_k`: the mean of the deviation over block `k` (`block` samples, aligned to rows, so
//!    that every gyro's blocks end on the same row and can be pooled);
//! 2. `x_k = b_k - m_k`: against the mean `m_k` of the last `trail` blocks the gyro was
//!    healthy on (which takes out the slow random walk and the gyro's own bias);
//! 3. `u_k`: the innovation of `x` under a level-plus-noise model, `x = s + w` with `s` a
//!    first-order Gauss-Markov wander (`s_k = phi s_(k-1) + eta`) and `w` white, by its
//!    steady Kalman filter. `phi`, the wander's variance and the noise's come from the
//!    autocovariance at lag 0 and the autocorrelations at lags 1 and 2 of healthy quiet
//!    blocks (`phi = r2 / r1`), pooled over the gyros (the median of each: the same sensor
//!    model, and one faulty gyro cannot move a median); the white part is never taken below the variance the samples' own spread
//!    within a block gives a block mean (no model can predict that). An AR(4) whitening
//!    of the same levels, fitted by Yule-Walker, left their long excursions (the slowest
//!    Gauss-Markov term) correlated: 4 false alarms in 20 days, 3 with this filter (both
//!    before the clipping and the tail base below, which brought it to 1);
//! 4. Page's two-sided CUSUM of `u_k / sd`, each step clipped at [`CLIP`] (a robust
//!    CUSUM: a drift moves many blocks by one or two standard deviations, while a block in
//!    a burst of noise or a gyro's quick bias excursion moves one by many, and the clipped
//!    steps of such outliers are no longer what sets the tail). Its threshold follows the
//!    peaks of the healthy CUSUM above [`TAIL_BASE`] of the prior level (far in the tail:
//!    lower, the many short excursions set an exponential tail too light for the long
//!    ones).
//!
//! A drift `r` makes `x` grow by `r block` per block until the reference follows it,
//! `r block (trail + 1) / 2` behind: the innovations then carry a shift that does not fade
//! (`x (1 - phi) / (1 - phi (1 - gain))` once the filter has settled), which the CUSUM adds
//! up, where a window test compares each window alone with its threshold.

use super::pool::median;
use super::running::Running;
use super::Raw;
use std::collections::VecDeque;

/// Memory of the autocovariances, in blocks (about five hours of one-minute blocks).
pub const MEMORY_BLOCKS: usize = 300;

/// Blocks a gyro must have learned before its autocovariances count in the pool.
pub const MIN_BLOCKS: usize = 10;

/// The CUSUM's steps are clipped at this many standard deviations.
pub const CLIP: f64 = 2.5;

/// Base of the CUSUM's observed tail, as a share of its prior level.
pub const TAIL_BASE: f64 = 0.5;

/// One gyro's whitened level.
#[derive(Debug, Clone)]
pub struct WanderTest {
    block: usize,
    trail: usize,
    /// The current block's sum, sum of squares and samples (all of them seen, or it is
    /// void).
    sum: f64,
    sum_sq: f64,
    seen: usize,
    void: bool,
    /// The means of the last `trail` blocks the gyro was healthy on.
    levels: VecDeque<f64>,
    /// `x_(k-1)`, `x_(k-2)` (NaN: not seen).
    past: [f64; 2],
    /// `x x_(k-j)`, `j = 0, 1, 2`, of healthy quiet blocks.
    moments: [Running; 3],
    /// The variance a block mean has from the samples' spread within the block.
    white: Running,
    /// The Kalman filter's estimate of the wander `s`.
    signal: f64,
}

/// The level-plus-noise model pooled over the gyros, with its steady Kalman filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelModel {
    /// The wander's coefficient per block.
    pub phi: f64,
    /// The steady Kalman gain.
    pub gain: f64,
    /// The innovation variance.
    pub var: f64,
    /// Samples behind the model (for Student's correction).
    pub samples: usize,
}

impl WanderTest {
    /// A test over blocks of `block` samples against the mean of the last `trail` healthy
    /// blocks.
    pub fn new(block: usize, trail: usize) -> Self {
        WanderTest {
            block: block.max(1),
            trail: trail.max(1),
            sum: 0.0,
            sum_sq: 0.0,
            seen: 0,
            void: false,
            levels: VecDeque::with_capacity(trail + 1),
            past: [f64::NAN; 2],
            moments: [Running::new(MEMORY_BLOCKS); 3],
            white: Running::new(MEMORY_BLOCKS),
            signal: 0.0,
        }
    }

    /// Forgets the short-term state (after a gap or a span the statistics did not see):
    /// the current block is void and the filter restarts; the reference is kept.
    pub fn restart(&mut self) {
        self.void = true;
        self.past = [f64::NAN; 2];
        self.signal = 0.0;
    }

    /// Forgets the reference too (the deviation changed its meaning: another gyro left or
    /// joined the consensus); the learned model is kept.
    pub fn forget_reference(&mut self) {
        self.restart();
        self.levels.clear();
    }

    /// Takes the deviation `e` of row `t`; `healthy`: whether the gyro may teach the
    /// reference, `quiet`: whether the test is far enough from an alarm that it may teach
    /// the model too. At a block's last row returns `x_k`, once the reference holds half
    /// its blocks.
    pub fn push(&mut self, t: usize, e: f64, healthy: bool, quiet: bool) -> Option<f64> {
        self.sum += e;
        self.sum_sq += e * e;
        self.seen += 1;
        self.void |= !e.is_finite();
        if (t + 1) % self.block != 0 {
            return None;
        }
        let (void, seen) = (self.void || self.seen < self.block, self.seen);
        let mean = self.sum / seen.max(1) as f64;
        let within = ((self.sum_sq - self.sum * mean) / (seen.max(2) - 1) as f64).max(0.0) / seen.max(1) as f64;
        (self.sum, self.sum_sq, self.seen, self.void) = (0.0, 0.0, 0, false);
        if void {
            (self.past, self.signal) = ([f64::NAN; 2], 0.0);
            return None;
        }
        let x = match self.levels.len() >= self.trail.div_ceil(2) {
            true => mean - self.levels.iter().sum::<f64>() / self.levels.len() as f64,
            false => f64::NAN,
        };
        if healthy && quiet {
            self.white.push(within);
            let lagged = [x, self.past[0], self.past[1]];
            if lagged.iter().all(|v| v.is_finite()) {
                for (m, l) in self.moments.iter_mut().zip(lagged) {
                    m.push(x * l);
                }
            }
        }
        if healthy {
            self.levels.push_back(mean);
            if self.levels.len() > self.trail {
                self.levels.pop_front();
            }
        }
        self.past = [x, self.past[0]];
        x.is_finite().then_some(x)
    }

    /// The innovation of the level `x` (the last [`Self::push`] gave) under `model`,
    /// moving the filter on.
    pub fn innovation(&mut self, x: f64, model: &LevelModel) -> Raw {
        let u = x - model.phi * self.signal;
        self.signal = model.phi * self.signal + model.gain * u;
        Raw { value: u, var: model.var, samples: model.samples }
    }

    /// This gyro's autocovariances at lags 0-2 and its blocks' white variance, once it
    /// has learned enough blocks.
    fn learned(&self) -> Option<([f64; 3], f64)> {
        (self.moments[0].count() >= MIN_BLOCKS && self.moments[0].mean() > 0.0)
            .then(|| (self.moments.map(|m| m.mean()), self.white.mean()))
    }

    /// Blocks learned.
    fn blocks(&self) -> usize {
        self.moments[0].count().min(MEMORY_BLOCKS)
    }
}

/// The model pooled over the gyros' `tests` (those that have learned enough): from the
/// medians of `c0`, of the autocorrelations at lags 1 and 2, and of the blocks' white
/// variance. `None` until one gyro has learned enough.
pub fn pooled_model<'a>(tests: impl Iterator<Item = &'a WanderTest>, block: usize) -> Option<LevelModel> {
    let (mut c0, mut r1, mut r2, mut white, mut blocks) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), 0);
    for t in tests {
        if let Some((c, w)) = t.learned() {
            c0.push(c[0]);
            r1.push(c[1] / c[0]);
            r2.push(c[2] / c[0]);
            white.push(w);
            blocks += t.blocks();
        }
    }
    if c0.is_empty() {
        return None;
    }
    let (c0, r1, r2, white) = (median(&mut c0), median(&mut r1), median(&mut r2), median(&mut white));
    // c1 = phi vs, c2 = phi^2 vs; the rest of c0 is white
    let phi = if r1 > 0.0 { (r2 / r1).clamp(0.0, 0.99) } else { 0.0 };
    let vs = if phi > 0.0 { (c0 * r1 / phi).min(c0) } else { 0.0 };
    let vw = (c0 - vs).max(white).max(1e-300);
    // the steady prediction variance of s (Riccati, by iteration: it contracts)
    let q = vs * (1.0 - phi * phi);
    let mut p = vs;
    for _ in 0..200 {
        p = phi * phi * p * vw / (p + vw) + q;
    }
    // a median of k estimates is about as good as a mean of 2k/pi of them
    let samples = (blocks as f64 * block as f64 * 2.0 / std::f64::consts::PI) as usize;
    Some(LevelModel { phi, gain: p / (p + vw), var: p + vw, samples })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// A Gauss-Markov wander plus white noise, one value per block, against a long
    /// reference: the pooled model's innovations have the variance it predicts and are
    /// nearly uncorrelated, where `x` itself is strongly correlated.
    #[test]
    fn a_wandering_level_is_whitened() {
        let (phi, block) = (0.9, 10);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let mut tests: Vec<WanderTest> = (0..4).map(|_| WanderTest::new(block, 2000)).collect();
        let (mut s, mut level) = ([0.0f64; 4], [0.0f64; 4]);
        let mut xs: Vec<Vec<f64>> = vec![Vec::new(); 4];
        for t in 0..400_000usize {
            for (g, test) in tests.iter_mut().enumerate() {
                if t % block == 0 {
                    s[g] = phi * s[g] + normal();
                    level[g] = s[g] + 2.0 * normal();
                }
                if let Some(x) = test.push(t, level[g], true, true) {
                    xs[g].push(x);
                }
            }
        }
        let model = pooled_model(tests.iter(), block).unwrap();
        let mut u = Vec::new();
        for (g, xs) in xs.iter().enumerate() {
            tests[g].restart();
            u.extend(xs.iter().map(|&x| tests[g].innovation(x, &model).value));
        }
        let var = u.iter().map(|v| v * v).sum::<f64>() / u.len() as f64;
        assert!((var / model.var - 1.0).abs() < 0.15, "{var} vs {}", model.var);
        let lag = |v: &[f64], k: usize| {
            let m2 = v.iter().map(|a| a * a).sum::<f64>();
            v.windows(k + 1).map(|p| p[0] * p[k]).sum::<f64>() / m2
        };
        let x: Vec<f64> = xs.concat();
        assert!(lag(&x, 1).abs() > 0.3, "x is correlated: {}", lag(&x, 1));
        for k in 1..=3 {
            assert!(lag(&u, k).abs() < 0.1, "lag-{k} correlation of the innovations {}", lag(&u, k));
        }
    }

    /// A block with a missing sample is void: it teaches nothing and restarts the filter.
    #[test]
    fn a_gap_voids_its_block() {
        // blocks of 2 rows whose mean is k + 1 for block k, block 3 void
        let mut t = WanderTest::new(2, 1);
        let mut found = Vec::new();
        for row in 0..12 {
            let k = row / 2;
            let e = if row == 6 { f64::NAN } else { (k + 1) as f64 };
            if let Some(x) = t.push(row, e, true, true) {
                found.push((k, x));
            }
        }
        // x_k = 1 from block 1 (the reference is the block before); block 4 is measured
        // against block 2, the last one seen (x = 2)
        assert_eq!(found, vec![(1, 1.0), (2, 1.0), (4, 2.0), (5, 1.0)]);
    }
}
