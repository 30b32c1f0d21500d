//! `excess_noise`: a gyro noisier than its peers, whatever its own history.
//!
//! The burst test ([`super::burst`]) compares a gyro's noise with its own past, so a gyro
//! that is noisy from its first sample (a bad unit) sets its own reference and is never
//! flagged. This test compares each gyro's white noise with the other gyros' instead, by
//! the N-cornered hat of clock and gyro metrology: for independent noises the variance of
//! the difference of two gyros is the sum of theirs, `V_ij = s_i + s_j`, so any two others
//! `j, k` give gyro `i`'s own variance, `s_i = (V_ij + V_ik - V_jk) / 2`, free of theirs;
//! the median over the pairs `(j, k)` keeps one faulty peer from moving it. Noise common
//! to the gyros cancels in the differences, as it should (it is no one gyro's fault).
//!
//! Each `V_ij` is the variance of the first differences of `y_i - y_j` (the bias and its
//! slow wander drop out), less what the first differences of the array's other gyros'
//! mean explain: on a moving array, a scale-factor difference turns the motion into
//! apparent noise, and the regression takes it out. One value per `block` samples; the
//! pair's figure is the median of its last `blocks` values, so that a burst or a volatility
//! cluster that touches fewer than half the blocks (up to about 6 blocks long) does not
//! move it. The test speaks for a gyro once it and two peers have full spans, and answers
//! for the ratio of the gyro's noise scale to the median of its peers'
//! (`sqrt(s_i / median s_j)`): a physical limit
//! (`detect.peer_noise_ratio`, 2: twice the noise of the median gyro), not a false-alarm
//! rate: with a span of a thousand samples or more, a statistical level would flag the
//! small spread of healthy units (the six real ADIS16405 recordings: 0.90-1.09 over the
//! whole recordings, at most 1.11 in any 30 minutes at 1 Hz). On simulated fault-free
//! days, volatility clustering included, healthy gyros reach 1.43 at the default span of
//! 1800 samples (1.58 at 900; a median absolute deviation per block instead of the
//! variance did no better: 1.42 and 1.61), so the limit of 2 keeps a wide margin.

use super::pool::median;

/// Pair index of `(i, j)`, `i < j`, among `n` gyros.
fn pair(n: usize, i: usize, j: usize) -> usize {
    debug_assert!(i < j && j < n);
    i * (2 * n - i - 1) / 2 + (j - i - 1)
}

/// One pair's sums over the current block: of the first differences `d` of its
/// difference and `c` of the others' mean.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    count: usize,
    dd: f64,
    dc: f64,
    cc: f64,
}

/// The array's peer-noise statistic.
#[derive(Debug, Clone)]
pub struct PeerNoise {
    n: usize,
    block: usize,
    blocks: usize,
    /// The samples of the current block so far.
    in_block: usize,
    /// The last sample of each gyro (NaN where it was not usable).
    last: Vec<f64>,
    sums: Vec<Sums>,
    /// Per pair, its last `blocks` block variances, oldest first.
    spans: Vec<std::collections::VecDeque<f64>>,
    /// Per pair, whether the last block gave it a value (a span that stopped growing is
    /// not the pair's noise now).
    fresh: Vec<bool>,
    /// Scratch: the first differences of a row.
    diff: Vec<f64>,
}

impl PeerNoise {
    /// A test over spans of `blocks` blocks of `block` samples, for `n` gyros.
    pub fn new(n: usize, block: usize, blocks: usize) -> Self {
        let pairs = n * n.saturating_sub(1) / 2;
        PeerNoise {
            n,
            block: block.max(2),
            blocks: blocks.max(1),
            in_block: 0,
            last: vec![f64::NAN; n],
            sums: vec![Sums::default(); pairs],
            spans: vec![std::collections::VecDeque::with_capacity(blocks + 1); pairs],
            fresh: vec![false; pairs],
            diff: vec![f64::NAN; n],
        }
    }

    /// Starts again after a gap: no first difference spans it, and the block in progress
    /// is dropped (the spans keep the gyros' noise from before: it is the units').
    pub fn restart(&mut self) {
        self.last.fill(f64::NAN);
        self.sums.fill(Sums::default());
        self.in_block = 0;
    }

    /// How far back a noise that has just passed the limit began, at most: the median of
    /// the blocks moves once more than half of them hold it.
    pub fn onset_lag(&self) -> usize {
        (self.blocks / 2 + 1) * self.block
    }

    /// Samples each gyro's figure covers once its pairs' spans are full.
    pub fn span(&self) -> usize {
        self.block * self.blocks
    }

    /// Pushes one row: `y[g]` where gyro `g` is usable (finite and not flat), NaN
    /// elsewhere. At the end of a block returns, per gyro, its noise scale over the median
    /// of its peers' (`None` unless some two peers and it have full spans that this block
    /// added to, and two peers have figures of their own).
    pub fn push(&mut self, y: &[f64]) -> Option<Vec<Option<f64>>> {
        let n = self.n;
        let mut total = 0.0;
        let mut present = 0usize;
        for g in 0..n {
            self.diff[g] = y[g] - self.last[g];
            self.last[g] = y[g];
            if self.diff[g].is_finite() {
                total += self.diff[g];
                present += 1;
            }
        }
        if present >= 3 {
            for i in 0..n {
                let di = self.diff[i];
                if !di.is_finite() {
                    continue;
                }
                for j in i + 1..n {
                    let dj = self.diff[j];
                    if !dj.is_finite() {
                        continue;
                    }
                    // (the motion, as the other gyros see it)
                    let c = (total - di - dj) / (present - 2) as f64;
                    let d = di - dj;
                    let s = &mut self.sums[pair(n, i, j)];
                    s.count += 1;
                    s.dd += d * d;
                    s.dc += d * c;
                    s.cc += c * c;
                }
            }
        }
        self.in_block += 1;
        if self.in_block < self.block {
            return None;
        }
        self.in_block = 0;
        for ((s, span), fresh) in self.sums.iter_mut().zip(&mut self.spans).zip(&mut self.fresh) {
            // a block mostly missing says little: it is skipped, not counted
            *fresh = 2 * s.count >= self.block;
            if *fresh {
                // (the variance of d less what the regression on c explains)
                let explained = if s.cc > 0.0 { s.dc * s.dc / s.cc } else { 0.0 };
                span.push_back(((s.dd - explained) / s.count as f64).max(0.0));
                if span.len() > self.blocks {
                    span.pop_front();
                }
            }
            *s = Sums::default();
        }
        Some(self.ratios())
    }

    /// Per gyro, its noise scale over the median of its peers'.
    fn ratios(&self) -> Vec<Option<f64>> {
        let n = self.n;
        let medians: Vec<Option<f64>> = self
            .spans
            .iter()
            .zip(&self.fresh)
            .map(|(s, &fresh)| {
                (fresh && s.len() == self.blocks).then(|| median(&mut s.iter().copied().collect::<Vec<f64>>()))
            })
            .collect();
        let v = |i: usize, j: usize| medians[pair(n, i.min(j), i.max(j))];
        let own: Vec<Option<f64>> = (0..n)
            .map(|i| {
                let mut est = Vec::new();
                for j in (0..n).filter(|&j| j != i) {
                    for k in (j + 1..n).filter(|&k| k != i) {
                        if let (Some(a), Some(b), Some(c)) = (v(i, j), v(i, k), v(j, k)) {
                            est.push(0.5 * (a + b - c));
                        }
                    }
                }
                (!est.is_empty()).then(|| median(&mut est).max(0.0))
            })
            .collect();
        (0..n)
            .map(|i| {
                let si = own[i]?;
                let mut peers: Vec<f64> = (0..n).filter(|&j| j != i).filter_map(|j| own[j]).collect();
                if peers.len() < 2 {
                    return None;
                }
                let m = median(&mut peers);
                (m > 0.0).then(|| (si / m).sqrt())
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic normal sequence (Box-Muller on a small LCG).
    fn normals(seed: u64, len: usize) -> Vec<f64> {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let mut u = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..len).map(|_| (-2.0 * u().ln()).sqrt() * (std::f64::consts::TAU * u()).cos()).collect()
    }

    fn last_ratios(scales: &[f64], motion: f64, scale_errors: &[f64]) -> Vec<Option<f64>> {
        let len = 3000;
        let noise: Vec<Vec<f64>> = (0..scales.len()).map(|g| normals(g as u64 + 1, len)).collect();
        let mut p = PeerNoise::new(scales.len(), 60, 15);
        let mut out = None;
        for t in 0..len {
            let rate = motion * (t as f64 * 0.05).sin();
            let y: Vec<f64> = (0..scales.len())
                .map(|g| (1.0 + scale_errors[g]) * rate + 0.3 * g as f64 + scales[g] * noise[g][t])
                .collect();
            if let Some(r) = p.push(&y) {
                out = Some(r);
            }
        }
        out.unwrap()
    }

    #[test]
    fn pair_indices_cover_the_triangle() {
        let n = 5;
        let mut seen: Vec<usize> = (0..n).flat_map(|i| (i + 1..n).map(move |j| pair(n, i, j))).collect();
        seen.sort();
        assert_eq!(seen, (0..n * (n - 1) / 2).collect::<Vec<_>>());
    }

    #[test]
    fn a_noisy_gyro_is_told_from_its_peers() {
        let r = last_ratios(&[1.0, 1.0, 3.0, 1.0, 1.0, 1.0], 0.0, &[0.0; 6]);
        let r: Vec<f64> = r.into_iter().map(Option::unwrap).collect();
        assert!((r[2] - 3.0).abs() < 0.3, "{r:?}");
        for (g, v) in r.iter().enumerate().filter(|(g, _)| *g != 2) {
            assert!((v - 1.0).abs() < 0.15, "gyro {g}: {r:?}");
        }
    }

    #[test]
    fn motion_through_a_scale_factor_is_not_noise() {
        // a 2 % scale-factor difference on a rate of 50 deg/s: far more than the noise
        let r = last_ratios(&[1.0; 4], 50.0, &[0.0, 0.02, 0.0, -0.01]);
        for v in r.into_iter().map(Option::unwrap) {
            assert!((v - 1.0).abs() < 0.15, "{v}");
        }
    }

    #[test]
    fn silent_until_the_spans_are_full_and_with_too_few_gyros() {
        let mut p = PeerNoise::new(3, 10, 4);
        let noise: Vec<Vec<f64>> = (0..3).map(|g| normals(g + 7, 200)).collect();
        let mut answers = Vec::new();
        for t in 0..200 {
            let y = [noise[0][t], noise[1][t], if t < 100 { f64::NAN } else { noise[2][t] }];
            if let Some(r) = p.push(&y) {
                answers.push((t, r));
            }
        }
        // gyro 2 joins at 100 (the array of three with it): the spans are full four blocks later
        for (t, r) in &answers {
            assert_eq!(r.iter().all(Option::is_some), *t >= 139, "row {t}: {r:?}");
        }
        // two gyros never speak
        let mut p = PeerNoise::new(2, 10, 4);
        for t in 0..200 {
            if let Some(r) = p.push(&[noise[0][t], noise[1][t]]) {
                assert!(r.iter().all(Option::is_none), "{r:?}");
            }
        }
    }

    #[test]
    fn a_span_that_stopped_growing_does_not_answer() {
        let noise: Vec<Vec<f64>> = (0..3).map(|g| normals(g + 11, 300)).collect();
        let mut p = PeerNoise::new(3, 10, 4);
        for t in 0..300 {
            // gyro 1 missing from 150 on: of three, none can be told from the others
            let y = [noise[0][t], if t < 150 { noise[1][t] } else { f64::NAN }, noise[2][t]];
            if let Some(r) = p.push(&y) {
                assert_eq!(r.iter().all(Option::is_some), (39..150).contains(&t), "row {t}: {r:?}");
            }
        }
    }
}
