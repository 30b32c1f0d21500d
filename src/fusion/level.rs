//! The level of a fused rate whose weights move from row to row.
//!
//! The gyros' biases differ (a few hundredths of a deg/s between cheap MEMS gyros), and
//! only their differences can be seen in the outputs. Weights `w_t` that move with the
//! conditional covariance turn those differences into noise: `sum w_i(t) b_i` moves with
//! them. The rolling methods therefore weigh the outputs less each gyro's relative bias
//! `beta_i` (its window's mean deviation from the others), and give the fused rate the
//! level of slowly moving weights `wbar` instead:
//!
//! `rate_t = sum_i w_i(t) y_i(t) - sum_i (w_i(t) - wbar_i) beta_i`,
//!
//! whose bias is `sum_i wbar_i b_i` whatever `w_t` does. `wbar` is the running mean of the
//! weights with a memory of one estimation window, held over each window's covered rows,
//! so that a gyro the model has turned down (a noisy or drifting one) does not set the
//! level either. Measured (`rate` against the true rate, 1 sigma): the user trial's five
//! gyros 0.02414 -> 0.02118 deg/s (simple average 0.02149), the reference recording
//! without detection 0.01863 -> 0.01839; centring on the equal-weight mean instead made the
//! reference's 0.02224, its faulty gyro's bias setting the level.

/// The level weights of a rolling fusion.
#[derive(Debug, Clone)]
pub struct LevelWeights {
    memory: usize,
    count: usize,
    /// Running mean of the weights, one per gyro of the series.
    mean: Vec<f64>,
    /// One row's weights (reused).
    row: Vec<f64>,
    /// The level weights in force over the current window's rows (None before the first
    /// weighed row: those rows are not corrected).
    held: Option<Vec<f64>>,
}

impl LevelWeights {
    /// For `n` gyros, following the weights with a memory of `memory` rows.
    pub fn new(n: usize, memory: usize) -> Self {
        LevelWeights { memory: memory.max(1), count: 0, mean: vec![0.0; n], row: vec![0.0; n], held: None }
    }

    /// A new window begins: its rows take the level of the weights so far.
    pub fn hold(&mut self) {
        if self.count > 0 {
            self.held = Some(self.mean.clone());
        }
    }

    /// The level weights in force, one per gyro of the series.
    pub fn held(&self) -> Option<&[f64]> {
        self.held.as_deref()
    }

    /// Learns one row's weights, `(gyro, weight)` (the gyros not given weigh 0).
    pub fn learn(&mut self, weights: impl Iterator<Item = (usize, f64)>) {
        self.count += 1;
        let a = 1.0 / self.count.min(self.memory) as f64;
        self.row.fill(0.0);
        for (g, w) in weights {
            self.row[g] = w;
        }
        for (m, w) in self.mean.iter_mut().zip(&self.row) {
            *m += a * (w - *m);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_the_weights_and_holds_them_per_window() {
        let mut l = LevelWeights::new(2, 4);
        l.hold();
        assert_eq!(l.held(), None);
        for _ in 0..4 {
            l.learn([(0, 1.0)].into_iter());
        }
        l.hold();
        assert_eq!(l.held(), Some(&[1.0, 0.0][..]));
        // a memory of 4 rows: after 4 rows of the other gyro, 1 - (3/4)^4 of the way
        for _ in 0..4 {
            l.learn([(1, 1.0)].into_iter());
        }
        assert_eq!(l.held(), Some(&[1.0, 0.0][..]), "held until the next window");
        l.hold();
        let w = l.held().unwrap();
        assert!((w[1] - (1.0 - 0.75f64.powi(4))).abs() < 1e-12 && (w[0] + w[1] - 1.0).abs() < 1e-12, "{w:?}");
    }
}
