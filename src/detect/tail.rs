//! A threshold for a rare false-alarm rate from the observed tail of a statistic (peaks
//! over a base level), for statistics whose tail no moment fit describes.
//!
//! The burst statistic is the log of a noise scale. On noise whose variance clusters
//! (GARCH-like), the variance has a power-law tail, so its log has an exponential one:
//! heavier than the normal law and too heavy for a moment expansion (Cornish-Fisher)
//! estimated from a few independent windows. Extreme-value theory gives the standard
//! answer (peaks over threshold, as in Siffer et al., "Anomaly detection in streams with
//! extreme value theory", KDD 2017): above a base level `b`, the excesses of independent
//! cluster peaks follow a generalised Pareto law; in the exponential domain (shape 0, the
//! log of a power-law tail) with mean excess `s`, a level `u` is passed by clusters at
//! rate `lambda_b exp(-(u - b) / s)`, where `lambda_b` is the rate of clusters above `b`.
//!
//! The statistic is a moving-window value, so its exceedances come in clusters; an alarm
//! is the start of one. A cluster ends once the statistic stays below `b` for one
//! correlation length; its peak is recorded then. Only clusters of healthy gyros that
//! ended without being flagged are learned (a developing fault never teaches the tail).
//! With `n` peaks the mean excess is itself estimated; the predictive law of a new
//! excess is then Lomax, `P(Y > y) = (1 + y / (n s))^-n` (exponential excesses with the
//! scale's Jeffreys prior), which gives the level
//! `u = b + n s ((lambda_b / rate)^(1/n) - 1)`: higher with few peaks, tending to
//! `b + s ln(lambda_b / rate)`.

use std::collections::VecDeque;

/// Per-gyro state of the cluster in progress.
#[derive(Debug, Clone, Copy, Default)]
struct Cluster {
    active: bool,
    peak: f64,
    below: usize,
}

/// What the tail is believed to be before any peak is seen, as `peaks` pseudo-peaks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prior {
    /// Weight, in peaks.
    pub peaks: f64,
    /// Clusters above the base per gyro and sample.
    pub rate: f64,
    /// Mean excess of a peak over the base.
    pub mean_excess: f64,
}

impl Prior {
    /// The exponential tail through the two points a model of the statistic gives (the
    /// normal law, a CUSUM's Brownian approximation): its cluster rate at `base`
    /// (`rate_at_base`) and the `level` it passes at `rate`. Without data, the threshold is
    /// then the model's (widened for the few peaks it stands for).
    pub fn through(peaks: f64, base: f64, rate_at_base: f64, level: f64, rate: f64) -> Self {
        let decades = (rate_at_base / rate).max(std::f64::consts::E).ln();
        Prior { peaks, rate: rate_at_base, mean_excess: ((level - base) / decades).max(1e-6) }
    }
}

/// Peaks over a base level, pooled over the gyros of an array (same sensor model).
#[derive(Debug, Clone)]
pub struct ClusterTail {
    base: f64,
    run: usize,
    capacity: usize,
    prior: Prior,
    /// Learned peaks: excess over `base` and the healthy samples seen since the previous.
    peaks: VecDeque<(f64, u64)>,
    excess_sum: f64,
    samples_sum: u64,
    since_last: u64,
    clusters: Vec<Cluster>,
}

/// The fitted tail, for the report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TailFit {
    /// Peaks learned.
    pub peaks: usize,
    /// Peaks learned plus the prior's weight.
    pub weight: f64,
    /// Clusters above the base level per gyro and sample.
    pub rate: f64,
    /// Mean excess of a peak over the base level.
    pub mean_excess: f64,
}

impl ClusterTail {
    /// A tail above `base` for `gyros` gyros whose statistic is correlated over `run`
    /// samples, remembering the last `capacity` peaks, starting from `prior`.
    pub fn new(gyros: usize, base: f64, run: usize, capacity: usize, prior: Prior) -> Self {
        ClusterTail {
            base,
            run: run.max(1),
            capacity: capacity.max(1),
            prior,
            peaks: VecDeque::new(),
            excess_sum: 0.0,
            samples_sum: 0,
            since_last: 0,
            clusters: vec![Cluster::default(); gyros],
        }
    }

    /// Takes gyro `g`'s statistic for one sample while it is healthy.
    pub fn push(&mut self, g: usize, z: f64) {
        self.since_last += 1;
        let c = &mut self.clusters[g];
        if z > self.base {
            if !c.active {
                *c = Cluster { active: true, peak: z, below: 0 };
            }
            c.peak = c.peak.max(z);
            c.below = 0;
        } else if c.active {
            c.below += 1;
            if c.below >= self.run {
                c.active = false;
                let excess = c.peak - self.base;
                self.learn(excess);
            }
        }
    }

    /// Gyro `g` was flagged or lost: its cluster in progress is not learned.
    pub fn discard(&mut self, g: usize) {
        self.clusters[g].active = false;
    }

    fn learn(&mut self, excess: f64) {
        self.peaks.push_back((excess, self.since_last));
        self.excess_sum += excess;
        self.samples_sum += self.since_last;
        self.since_last = 0;
        if self.peaks.len() > self.capacity {
            let (e, s) = self.peaks.pop_front().expect("non-empty");
            self.excess_sum -= e;
            self.samples_sum -= s;
        }
    }

    /// The tail: the peaks learned, with the prior's pseudo-peaks.
    pub fn fit(&self) -> TailFit {
        let p = self.prior;
        let weight = self.peaks.len() as f64 + p.peaks;
        TailFit {
            peaks: self.peaks.len(),
            weight,
            rate: weight / (self.samples_sum as f64 + p.peaks / p.rate),
            mean_excess: ((self.excess_sum + p.peaks * p.mean_excess) / weight).max(1e-12),
        }
    }

    /// The level passed by clusters with probability `rate` per gyro and sample (the
    /// predictive Lomax level).
    pub fn level(&self, rate: f64) -> f64 {
        let f = self.fit();
        let ratio = (f.rate / rate).max(1.0);
        self.base + f.weight * f.mean_excess * (ratio.powf(1.0 / f.weight) - 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    const NONE: Prior = Prior { peaks: 0.0, rate: 1.0, mean_excess: 1.0 };

    /// Independent exponential values: every sample is its own cluster (run 1), so with
    /// many peaks the level for rate `p` is the exponential quantile `b + s ln(lambda_b / p)`.
    #[test]
    fn exponential_tail_level() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut draw = |t: &mut ClusterTail| {
            // exponential with mean 0.5, and a value below the base after every draw
            let x: f64 = -0.5 * (1.0f64 - rng.random::<f64>()).ln();
            t.push(0, x);
            t.push(0, f64::NEG_INFINITY);
        };
        let mut t = ClusterTail::new(1, 1.0, 1, 100_000, NONE);
        for _ in 0..400_000 {
            draw(&mut t);
        }
        let f = t.fit();
        // P(X > 1) = exp(-2) per draw, two samples per draw
        assert!((f.rate / (0.5 * (-2.0f64).exp()) - 1.0).abs() < 0.03, "{f:?}");
        assert!((f.mean_excess - 0.5).abs() < 0.01, "{f:?}");
        let p: f64 = 1e-6;
        let want = 1.0 + 0.5 * (0.5 * (-2.0f64).exp() / p).ln();
        assert!((t.level(p) - want).abs() < 0.05, "{} vs {want}", t.level(p));
        // few peaks: a higher (more careful) level than the plug-in quantile
        let mut few = ClusterTail::new(1, 1.0, 1, 15, NONE);
        for _ in 0..10_000 {
            draw(&mut few);
        }
        let f = few.fit();
        assert_eq!(f.peaks, 15);
        assert!(few.level(p) > 1.0 + f.mean_excess * (f.rate / p).ln());
    }

    /// Without data the level is the prior's: the normal level it was built through,
    /// raised for the few peaks it stands for; with data the data take over.
    #[test]
    fn the_prior_gives_the_normal_level_and_yields_to_data() {
        let prior = Prior::through(1e6, 1.5, 1e-3, 4.5, 1e-7);
        let t = ClusterTail::new(1, 1.5, 1, 10, prior);
        assert!((t.level(1e-7) - 4.5).abs() < 1e-4, "{}", t.level(1e-7));
        let weak = ClusterTail::new(1, 1.5, 1, 10, Prior { peaks: 20.0, ..prior });
        assert!(weak.level(1e-7) > 4.6);
        let mut t = ClusterTail::new(1, 1.5, 1, 1_000_000, Prior { peaks: 20.0, ..prior });
        for _ in 0..1_000_000 {
            t.push(0, 3.5);
            t.push(0, 0.0);
        }
        let f = t.fit();
        assert!((f.mean_excess - 2.0).abs() < 1e-3 && (f.rate - 0.5).abs() < 0.01, "{f:?}");
    }

    #[test]
    fn clusters_end_after_a_run_below_and_discarded_ones_are_not_learned() {
        let mut t = ClusterTail::new(2, 0.0, 3, 10, NONE);
        for z in [1.0, 2.0, -1.0, 1.5, -1.0, -1.0] {
            t.push(0, z);
        }
        assert_eq!(t.fit().peaks, 0, "two samples below are not the end");
        t.push(0, -1.0);
        assert_eq!(t.fit().mean_excess, 2.0);
        t.push(1, 5.0);
        t.discard(1);
        for _ in 0..5 {
            t.push(1, -1.0);
        }
        assert_eq!(t.fit().peaks, 1);
    }
}
