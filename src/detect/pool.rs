//! A statistic's healthy spread, pooled over the gyros of an array.
//!
//! The gyros of an array are the same model, so the spread one gyro's history estimates
//! is pooled over all of them ([`pooled`]: the median of their variances). A median
//! ignores one faulty gyro's own variance, but not what the fault puts into the others':
//! each gyro's parity deviation is taken against the mean of the others, so a drift `d` of
//! gyro `f` is also `-d / (n - 1)` in every other gyro's. While the test is learning its
//! scale (and afterwards, slowly) a fault present then inflates the pooled spread of every
//! gyro alike, and the faulty one's standardised drift stays below `n - 1`: a drift that
//! starts in the first half hour was learned as the healthy spread and never reported.
//!
//! [`LeaveOneOut`] removes it. The deviation of gyro `g` against the others without `f` is
//! a combination of the two gyros' deviations in which `f`'s fault cancels,
//! `e_g(-f) = (n - 1) / (n (n - 2)) ((n - 1) e_g + e_f)`, so the second moments of the
//! deviations (learned on the samples the scales learn from) give, for the gyro `f` that
//! moved most, what the others' spread is without it, in the scale of a deviation from all
//! `n - 1` others. The pooled spread is not let above [`LEAVE_ONE_OUT_CAP`] times that: on
//! a healthy array the two agree and the bound never holds; with one gyro drifting from
//! the start, it holds, and the drift is judged against the spread of the healthy gyros.

use super::running::Running;
use super::Raw;

/// How far the median of the gyros' variances may rise above the leave-one-out spread:
/// room for the noise of two estimates of the same spread, so that on healthy data the
/// median alone decides.
pub const LEAVE_ONE_OUT_CAP: f64 = 2.0;

/// Returns `value / sd` per gyro, with `sd` the median of the gyros' standard deviations,
/// and the samples behind it; or, when `cap` is given (a variance and its samples) and
/// lower, the cap's.
pub fn pooled(raws: &[Option<Raw>], cap: Option<(f64, usize)>) -> (Vec<Option<f64>>, usize) {
    let mut vars: Vec<f64> = raws.iter().flatten().map(|r| r.var).collect();
    if vars.is_empty() {
        return (vec![None; raws.len()], 0);
    }
    let mut var = median(&mut vars);
    let mut samples = median_samples(raws.iter().flatten().map(|r| r.samples));
    if let Some((cap, cap_samples)) = cap.filter(|c| c.0 > 0.0 && c.0.is_finite() && c.0 < var) {
        (var, samples) = (cap, cap_samples);
    }
    (raws.iter().map(|r| r.map(|r| r.value / var.sqrt())).collect(), samples)
}

/// The samples a median of estimates resting on `samples` each is worth: a median of `k`
/// estimates is about as good as a mean of `2k / pi` of them.
fn median_samples(samples: impl Iterator<Item = usize>) -> usize {
    (samples.sum::<usize>() as f64 * 2.0 / std::f64::consts::PI) as usize
}

/// The median of non-empty `v` (reordered).
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Running second moments of the gyros' statistics, and the spread they have without
/// the gyro that moves most.
#[derive(Debug, Clone)]
pub struct LeaveOneOut {
    n: usize,
    /// `n * n` running means of `x_g x_k`.
    moments: Vec<Running>,
    /// Samples needed before the spread is given.
    warmup: usize,
    memory: usize,
}

impl LeaveOneOut {
    /// For `n` gyros; learns with a memory of `memory` samples and answers after `warmup`.
    pub fn new(n: usize, memory: usize, warmup: usize) -> Self {
        LeaveOneOut { n, moments: vec![Running::new(memory); n * n], warmup, memory }
    }

    /// Takes one sample of every gyro's statistic (deviations from the mean of the others,
    /// all `n` gyros in the consensus).
    pub fn push(&mut self, x: &[f64]) {
        debug_assert_eq!(x.len(), self.n);
        for (g, xg) in x.iter().enumerate() {
            for (k, xk) in x.iter().enumerate() {
                self.moments[g * self.n + k].push(xg * xk);
            }
        }
    }

    fn m(&self, g: usize, k: usize) -> f64 {
        self.moments[g * self.n + k].mean()
    }

    /// The variance a gyro's statistic has without the gyro that moved most, as the
    /// median over the others, and the samples behind it (None before the warm-up or with
    /// fewer than three gyros).
    pub fn spread(&self) -> Option<(f64, usize)> {
        let n = self.n;
        if n < 3 || self.moments[0].count() < self.warmup {
            return None;
        }
        let f = (0..n).max_by(|&a, &b| self.m(a, a).total_cmp(&self.m(b, b)))?;
        let nf = n as f64;
        // Var(e_g(-f)) n (n - 2) / (n - 1)^2, the variance of a deviation from n - 1 others
        let mut v: Vec<f64> = (0..n)
            .filter(|&g| g != f)
            .map(|g| {
                ((nf - 1.0).powi(2) * self.m(g, g) + 2.0 * (nf - 1.0) * self.m(g, f) + self.m(f, f)) / (nf * (nf - 2.0))
            })
            .collect();
        let samples = self.moments[0].count().min(self.memory);
        Some((median(&mut v), median_samples(std::iter::repeat_n(samples, n - 1))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deviations from the mean of the others, of independent unit noises plus a drift
    /// `d(t)` on gyro 0.
    fn deviations(n: usize, t: usize, drift: f64, noise: &mut impl FnMut() -> f64) -> Vec<f64> {
        let y: Vec<f64> = (0..n).map(|g| noise() + if g == 0 { drift * t as f64 } else { 0.0 }).collect();
        let total: f64 = y.iter().sum();
        y.iter().map(|v| v - (total - v) / (n as f64 - 1.0)).collect()
    }

    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            // a sum of uniforms: near-normal, unit variance
            (0..12)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    (s >> 11) as f64 / (1u64 << 53) as f64
                })
                .sum::<f64>()
                - 6.0
        }
    }

    #[test]
    fn healthy_spread_is_the_deviations_variance() {
        // a deviation from n - 1 others of unit noises has variance n / (n - 1)
        for n in [3, 4, 6] {
            let mut pool = LeaveOneOut::new(n, 100_000, 10);
            let mut noise = lcg(n as u64);
            for t in 0..20_000 {
                pool.push(&deviations(n, t, 0.0, &mut noise));
            }
            let want = n as f64 / (n as f64 - 1.0);
            let got = pool.spread().unwrap().0;
            assert!((got / want - 1.0).abs() < 0.06, "n {n}: {got} vs {want}");
        }
    }

    #[test]
    fn one_drifting_gyro_does_not_reach_the_spread() {
        let n = 4;
        let mut pool = LeaveOneOut::new(n, 100_000, 10);
        let mut noise = lcg(7);
        let mut raws = Vec::new();
        for t in 0..5_000 {
            let x = deviations(n, t, 0.01, &mut noise);
            pool.push(&x);
            raws = x.iter().map(|&v| Some(Raw { value: v, var: 0.0, samples: 1 })).collect();
        }
        let got = pool.spread().unwrap().0;
        assert!((got / (4.0 / 3.0) - 1.0).abs() < 0.1, "{got}");
        // the median of the gyros' own mean squares is inflated by the drift's share
        let m: Vec<f64> = (0..n).map(|g| pool.m(g, g)).collect();
        let mut sorted = m.clone();
        assert!(median(&mut sorted) > 10.0 * got, "{m:?}");
        for r in raws.iter_mut().flatten().zip(&m) {
            r.0.var = *r.1;
        }
        let (z, _) = pooled(&raws, Some((LEAVE_ONE_OUT_CAP * got, 1000)));
        // the drift is 50 units at the end: judged against the healthy spread
        assert!(z[0].unwrap() > 25.0, "{z:?}");
        let (z, _) = pooled(&raws, None);
        assert!(z[0].unwrap() < 6.0, "{z:?}");
    }

    #[test]
    fn silent_before_its_warm_up() {
        let mut pool = LeaveOneOut::new(4, 100, 10);
        pool.push(&[1.0, -1.0, 0.5, -0.5]);
        assert_eq!(pool.spread(), None);
        assert_eq!(LeaveOneOut::new(2, 100, 0).spread(), None);
    }
}
