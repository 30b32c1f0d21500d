//! Block averages to the model rate, gap segmentation, and the bookkeeping of missing data.
//!
//! Model sample `k` covers `[k B, (k + 1) B)` with `B = 1 / model_rate` on the absolute time
//! axis (so that files cut at any point resample alike) and is the mean of the valid input
//! samples in it, per gyro. A gyro with fewer than `min_fill` of the expected samples in a
//! block is NaN there: marked, not filled. A step between input samples longer than
//! `gap_factor` input periods is a gap: it ends the current segment, and blocks on the
//! edges of a gap that are less than `min_fill` full are dropped. No estimation window may
//! span two segments.
//!
//! The input-rate stream itself is not kept: to apply weights at the input rate, the
//! recording is read a second time.

use thiserror::Error;

use crate::decimate::Decimator;
use crate::series::{Batch, ModelSeries, Segment, Temperatures};

/// Settings of the resampler.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResampleOptions {
    /// Model rate, Hz (the paper: 1).
    pub model_rate_hz: f64,
    /// Input rate, Hz, when known (file metadata); otherwise the median step of the first
    /// batch.
    pub input_rate_hz: Option<f64>,
    /// A step longer than this many input periods is a gap.
    pub gap_factor: f64,
    /// Fraction of the expected samples a block needs (per gyro) to be valid.
    pub min_fill: f64,
}

impl Default for ResampleOptions {
    fn default() -> Self {
        ResampleOptions { model_rate_hz: 1.0, input_rate_hz: None, gap_factor: 1.5, min_fill: 0.5 }
    }
}

/// What the resampler saw.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ResampleStats {
    /// Input samples taken in.
    pub input_samples: u64,
    /// Input period used, ns.
    pub input_period_ns: i64,
    /// Gaps as (last sample before, first sample after), ns.
    pub gaps: Vec<(i64, i64)>,
    /// Per gyro: input samples that were NaN.
    pub nan_samples: Vec<u64>,
    /// Per gyro: model samples left NaN.
    pub nan_blocks: Vec<u64>,
    /// Blocks dropped for being too empty (at gap edges, start and end).
    pub dropped_blocks: u64,
}

/// Settings that cannot work.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ResampleError {
    /// Invalid option values.
    #[error("{0}")]
    Invalid(String),
}

/// Streaming block averager.
#[derive(Debug)]
pub struct Resampler {
    opts: ResampleOptions,
    block_ns: i64,
    period_ns: Option<i64>,
    last_t: Option<i64>,
    block: Option<i64>,
    sums: Vec<f64>,
    counts: Vec<u32>,
    temp_sums: Vec<f64>,
    temp_counts: Vec<u32>,
    has_temp: Vec<bool>,
    /// The temperatures of the row being emitted (NaN for a gyro without any so far).
    temps: Vec<f64>,
    /// Fig. 4's temperature traces, decimated as the rows come (never held per row).
    temperatures: Decimator,
    in_block: u32,
    gap_pending: bool,
    out: ModelSeries,
    last_emitted: Option<i64>,
    stats: ResampleStats,
}

impl Resampler {
    /// A resampler for the named gyros.
    pub fn new(gyros: Vec<String>, opts: ResampleOptions) -> Result<Self, ResampleError> {
        if !(opts.model_rate_hz > 0.0 && opts.model_rate_hz.is_finite()) {
            return Err(ResampleError::Invalid(format!("model rate must be positive, got {} Hz", opts.model_rate_hz)));
        }
        if let Some(r) = opts.input_rate_hz {
            if !(r > 0.0 && r.is_finite()) {
                return Err(ResampleError::Invalid(format!("input rate must be positive, got {r} Hz")));
            }
            if r < opts.model_rate_hz * 0.999 {
                return Err(ResampleError::Invalid(format!(
                    "the model rate {} Hz is above the input rate {r} Hz",
                    opts.model_rate_hz
                )));
            }
        }
        let n = gyros.len();
        let block_ns = (1e9 / opts.model_rate_hz).round() as i64;
        Ok(Resampler {
            opts,
            block_ns,
            period_ns: opts.input_rate_hz.map(|r| (1e9 / r).round() as i64),
            last_t: None,
            block: None,
            sums: vec![0.0; n],
            counts: vec![0; n],
            temp_sums: vec![0.0; n],
            temp_counts: vec![0; n],
            has_temp: vec![false; n],
            temps: vec![f64::NAN; n],
            temperatures: Decimator::new(n),
            in_block: 0,
            gap_pending: false,
            out: ModelSeries {
                gyros,
                rate_hz: opts.model_rate_hz,
                timestamps: crate::series::Timestamps::new(),
                rates: vec![Default::default(); n],
                segments: Vec::new(),
                temperatures: None,
            },
            last_emitted: None,
            stats: ResampleStats { nan_samples: vec![0; n], nan_blocks: vec![0; n], ..Default::default() },
        })
    }

    fn expected(&self) -> f64 {
        (self.block_ns as f64 / self.period_ns.unwrap_or(self.block_ns) as f64).max(1.0)
    }

    /// Takes calibrated samples (deg/s), in time order.
    pub fn push(&mut self, batch: &Batch) -> Result<(), ResampleError> {
        if self.period_ns.is_none() && batch.len() >= 2 {
            let mut d: Vec<i64> = batch.timestamps.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0).collect();
            if !d.is_empty() {
                d.sort_unstable();
                let p = d[d.len() / 2];
                if (p as f64) > self.block_ns as f64 * 1.001 {
                    return Err(ResampleError::Invalid(format!(
                        "the model rate {} Hz is above the input rate {:.6} Hz",
                        self.opts.model_rate_hz,
                        1e9 / p as f64
                    )));
                }
                self.period_ns = Some(p);
            }
        }
        let period = self.period_ns.unwrap_or(self.block_ns);
        self.stats.input_period_ns = period;
        for (k, col) in batch.temperatures.iter().enumerate() {
            if k < self.has_temp.len() && !col.is_empty() {
                // a temperature channel seen for the first time: earlier samples had none
                self.has_temp[k] = true;
            }
        }
        for i in 0..batch.len() {
            let t = batch.timestamps[i];
            if let Some(prev) = self.last_t {
                if (t - prev) as f64 > self.opts.gap_factor * period as f64 {
                    self.close_block();
                    self.stats.gaps.push((prev, t));
                    self.gap_pending = true;
                }
            }
            let b = t.div_euclid(self.block_ns);
            if self.block != Some(b) {
                self.close_block();
                self.block = Some(b);
            }
            for (k, col) in batch.values.iter().enumerate() {
                let v = col[i];
                if v.is_finite() {
                    self.sums[k] += v;
                    self.counts[k] += 1;
                } else {
                    self.stats.nan_samples[k] += 1;
                }
                if let Some(&tc) = batch.temperatures.get(k).and_then(|c| c.get(i)) {
                    if tc.is_finite() {
                        self.temp_sums[k] += tc;
                        self.temp_counts[k] += 1;
                    }
                }
            }
            self.in_block += 1;
            self.last_t = Some(t);
            self.stats.input_samples += 1;
        }
        Ok(())
    }

    fn close_block(&mut self) {
        let Some(b) = self.block.take() else { return };
        let need = self.opts.min_fill * self.expected();
        if (self.in_block as f64) + 1e-9 < need {
            self.stats.dropped_blocks += 1;
            self.gap_pending = true;
        } else {
            let continues = !self.gap_pending && self.last_emitted == Some(b - 1);
            if !continues {
                self.out.segments.push(Segment { start: self.out.timestamps.len(), end: self.out.timestamps.len() });
            }
            self.gap_pending = false;
            self.out.timestamps.push(b * self.block_ns);
            for k in 0..self.sums.len() {
                let v = if (self.counts[k] as f64) + 1e-9 >= need {
                    self.sums[k] / self.counts[k] as f64
                } else {
                    f64::NAN
                };
                if v.is_nan() {
                    self.stats.nan_blocks[k] += 1;
                }
                self.out.rates[k].push(v);
                let c = self.temp_counts[k];
                self.temps[k] = if self.has_temp[k] && c > 0 { self.temp_sums[k] / c as f64 } else { f64::NAN };
            }
            self.temperatures.push(!continues, &self.temps);
            if let Some(s) = self.out.segments.last_mut() {
                s.end = self.out.timestamps.len();
            }
            self.last_emitted = Some(b);
        }
        self.sums.iter_mut().for_each(|s| *s = 0.0);
        self.counts.iter_mut().for_each(|c| *c = 0);
        self.temp_sums.iter_mut().for_each(|s| *s = 0.0);
        self.temp_counts.iter_mut().for_each(|c| *c = 0);
        self.in_block = 0;
    }

    /// The model-rate series so far: every sample in it is final (the block still being
    /// filled is not in it), and so is every segment but possibly the last.
    ///
    /// It is given mutably, for a caller that sets samples it has read missing (a run
    /// masks the faulty samples as their detection becomes final): the resampler only
    /// appends rows, it never reads them back.
    pub fn partial_mut(&mut self) -> &mut ModelSeries {
        &mut self.out
    }

    /// The model-rate series and the statistics.
    pub fn finish(mut self) -> (ModelSeries, ResampleStats) {
        self.close_block();
        if self.has_temp.iter().any(|&h| h) {
            self.out.temperatures = Some(Temperatures { present: self.has_temp, decimated: self.temperatures });
        }
        (self.out, self.stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(ts: Vec<i64>, v: Vec<f64>) -> Batch {
        Batch { values: vec![v], temperatures: vec![vec![]], timestamps: ts }
    }

    #[test]
    fn averages_blocks_and_splits_at_gaps() {
        // 10 Hz for 3 s, a 2 s gap, then 2 s more; model rate 1 Hz
        let mut ts = Vec::new();
        let mut v = Vec::new();
        for k in 0..30 {
            ts.push(k * 100_000_000);
            v.push(k as f64);
        }
        for k in 50..70 {
            ts.push(k * 100_000_000);
            v.push(if k == 55 { f64::NAN } else { 1.0 });
        }
        let mut r = Resampler::new(vec!["g".into()], ResampleOptions::default()).unwrap();
        r.push(&batch(ts[..13].to_vec(), v[..13].to_vec())).unwrap();
        r.push(&batch(ts[13..].to_vec(), v[13..].to_vec())).unwrap();
        let (s, st) = r.finish();
        assert_eq!(
            s.timestamps.iter().collect::<Vec<_>>(),
            vec![0, 1_000_000_000, 2_000_000_000, 5_000_000_000, 6_000_000_000]
        );
        assert_eq!(s.rates[0][0], 4.5);
        assert_eq!(s.rates[0][3], 1.0);
        assert_eq!(s.segments, vec![Segment { start: 0, end: 3 }, Segment { start: 3, end: 5 }]);
        assert_eq!(st.gaps.len(), 1);
        assert_eq!(st.nan_samples, vec![1]);
        assert_eq!(st.input_period_ns, 100_000_000);
    }

    #[test]
    fn same_rate_is_the_identity_and_bad_rates_are_refused() {
        let ts: Vec<i64> = (0..5).map(|k| 7 + k * 1_000_000_000).collect();
        let v = vec![0.1, 0.2, f64::NAN, 0.4, 0.5];
        let mut r = Resampler::new(vec!["g".into()], ResampleOptions::default()).unwrap();
        r.push(&batch(ts, v)).unwrap();
        let (s, st) = r.finish();
        assert_eq!(s.rates[0][1], 0.2);
        assert!(s.rates[0][2].is_nan());
        assert_eq!(st.nan_blocks, vec![1]);
        assert_eq!(s.segments.len(), 1);
        let mut r =
            Resampler::new(vec!["g".into()], ResampleOptions { model_rate_hz: 10.0, ..Default::default() }).unwrap();
        let ts: Vec<i64> = (0..5).map(|k| k * 1_000_000_000).collect();
        assert!(r.push(&batch(ts, vec![0.0; 5])).is_err());
        assert!(Resampler::new(vec![], ResampleOptions { model_rate_hz: 0.0, ..Default::default() }).is_err());
    }
}
