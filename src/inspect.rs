//! What a recording holds, in one streaming pass: layout, time span, sample rate, gaps,
//! missing samples and per-gyro statistics (`gyrofuse inspect`).

use std::path::Path;

use serde::Serialize;

use crate::io::{self, IoResult, ReadOptions};

/// The facts about one recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inspection {
    /// File path as given.
    pub file: String,
    /// Format name (`parquet`, `csv`, `mcap`, `rosbag2`: a bag folder of MCAP files).
    pub format: &'static str,
    /// File size, bytes.
    pub size_bytes: u64,
    /// Samples (rows).
    pub rows: u64,
    /// First timestamp, RFC 3339 (absent when empty).
    pub start: Option<String>,
    /// Last timestamp.
    pub end: Option<String>,
    /// Last minus first timestamp plus one nominal step, seconds.
    pub duration_s: f64,
    /// 1 / nominal step, Hz.
    pub sample_rate_hz: Option<f64>,
    /// Steps longer than 1.5 nominal steps (the median step of the first batch).
    pub gaps: Gaps,
    /// Per gyro.
    pub gyros: Vec<GyroStats>,
    /// File metadata (long values shortened).
    pub metadata: Vec<(String, String)>,
    /// Reader notes (ignored topics, alignment).
    pub notes: Vec<String>,
    /// An MCAP recording's or bag's topics and their types.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub topics: Vec<io::source::TopicInfo>,
}

/// Gap summary.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Gaps {
    /// Number of gaps.
    pub count: u64,
    /// Longest, seconds.
    pub longest_s: f64,
    /// Start of the longest (RFC 3339).
    pub longest_at: Option<String>,
}

/// Statistics of one gyro channel, in its stored unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GyroStats {
    /// Name.
    pub name: String,
    /// Unit of the values (V or deg/s).
    pub unit: &'static str,
    /// Whether it has a temperature channel.
    pub has_temperature: bool,
    /// Mean of the valid samples.
    pub mean: f64,
    /// Standard deviation (ddof 1).
    pub std: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// NaN / missing samples.
    pub missing: u64,
    /// Mean temperature, deg C.
    pub temperature_mean_c: Option<f64>,
}

/// Calls `f(lane, x)` for every value of `xs`, the lanes taking consecutive values in turn
/// (the remainder in lane 0): a generic, so that the compiler sees the whole loop.
fn lanes(xs: &[f64], mut f: impl FnMut(usize, f64)) {
    let chunks = xs.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        (0..4).for_each(|j| f(j, c[j]));
    }
    rest.iter().for_each(|&x| f(0, x));
}

/// Running mean and variance over batches: each batch's own moments in two passes, then
/// merged (Chan et al.), one division per batch rather than one per value as Welford's
/// update takes (which was a quarter of a scan's time).
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: u64,
    mean: f64,
    m2: f64,
    min: f64,
    max: f64,
}

impl Moments {
    /// Adds the finite values of a batch's column; returns how many were not.
    fn add_column(&mut self, xs: &[f64]) -> u64 {
        // four lanes of accumulators (the compiler keeps them in one vector register), the
        // values that are not finite counted out by selects rather than branches
        let (mut n, mut sum) = ([0u64; 4], [0.0f64; 4]);
        let (mut min, mut max) = ([f64::INFINITY; 4], [f64::NEG_INFINITY; 4]);
        lanes(xs, |j, x| {
            let ok = x.is_finite();
            n[j] += u64::from(ok);
            sum[j] += if ok { x } else { 0.0 };
            min[j] = if ok && x < min[j] { x } else { min[j] };
            max[j] = if ok && x > max[j] { x } else { max[j] };
        });
        let n_all: u64 = n.iter().sum();
        if n_all == 0 {
            return xs.len() as u64;
        }
        let mean = match sum.iter().sum::<f64>() {
            s if s.is_finite() => s / n_all as f64,
            // (values near f64::MAX: the sum overflows, the mean of the scaled values not)
            _ => xs.iter().filter(|x| x.is_finite()).map(|&x| x / n_all as f64).sum(),
        };
        let mut m2 = [0.0f64; 4];
        lanes(xs, |j, x| {
            let d = if x.is_finite() { x - mean } else { 0.0 };
            m2[j] += d * d;
        });
        let (n, m2) = (n_all, m2.iter().sum::<f64>());
        let (min, max) =
            (min.iter().copied().fold(f64::INFINITY, f64::min), max.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        if self.n == 0 {
            *self = Moments { n, mean, m2, min, max };
        } else {
            let total = self.n + n;
            let delta = mean - self.mean;
            self.mean += delta * n as f64 / total as f64;
            self.m2 += m2 + delta * delta * (self.n as f64 * n as f64 / total as f64);
            self.n = total;
            self.min = self.min.min(min);
            self.max = self.max.max(max);
        }
        xs.len() as u64 - n
    }
    fn std(&self) -> f64 {
        if self.n > 1 {
            (self.m2 / (self.n - 1) as f64).sqrt()
        } else {
            f64::NAN
        }
    }
}

/// Reads `path` once and summarises it.
pub fn inspect(path: &Path, opts: &ReadOptions) -> IoResult<Inspection> {
    // (a bag folder's size is that of its files)
    let size_bytes = io::rosbag2::recording_files(path)
        .map(|files| files.iter().filter_map(|f| std::fs::metadata(f).ok()).map(|m| m.len()).sum())
        .unwrap_or(0);
    let mut r = io::open(path, opts)?;
    let layout = r.layout().clone();
    let n = layout.gyros.len();
    let mut vals = vec![Moments::default(); n];
    let mut temps = vec![Moments::default(); n];
    let mut missing = vec![0u64; n];
    let (mut first, mut last): (Option<i64>, Option<i64>) = (None, None);
    // the nominal step is the median step of the first batch; gaps are steps > 1.5 of it
    let mut nominal: Option<i64> = None;
    let mut gaps = Gaps::default();
    let mut rows = 0u64;
    while let Some(b) = r.next_batch()? {
        if nominal.is_none() {
            let mut d: Vec<i64> = b.timestamps.windows(2).map(|w| w[1] - w[0]).collect();
            d.sort_unstable();
            nominal = d.get(d.len() / 2).copied().filter(|m| *m > 0);
        }
        for &t in &b.timestamps {
            if let (Some(p), Some(m)) = (last, nominal) {
                let d = t - p;
                if d as f64 > 1.5 * m as f64 {
                    gaps.count += 1;
                    if d as f64 * 1e-9 > gaps.longest_s {
                        gaps.longest_s = d as f64 * 1e-9;
                        gaps.longest_at = Some(io::csv::format_timestamp(p));
                    }
                }
            }
            first.get_or_insert(t);
            last = Some(t);
        }
        for k in 0..n {
            missing[k] += vals[k].add_column(&b.values[k]);
            // (empty without a temperature channel)
            temps[k].add_column(&b.temperatures[k]);
        }
        rows += b.len() as u64;
    }
    let median = nominal;
    let info = r.info().clone();
    Ok(Inspection {
        file: path.display().to_string(),
        format: if io::rosbag2::is_bag(path) { "rosbag2" } else { r.format().name() },
        size_bytes,
        rows,
        start: first.map(io::csv::format_timestamp),
        end: last.map(io::csv::format_timestamp),
        duration_s: match (first, last, median) {
            (Some(a), Some(b), m) => (b - a + m.unwrap_or(0)) as f64 * 1e-9,
            _ => 0.0,
        },
        sample_rate_hz: median.filter(|m| *m > 0).map(|m| 1e9 / m as f64),
        gaps,
        gyros: layout
            .gyros
            .iter()
            .enumerate()
            .map(|(k, g)| GyroStats {
                name: g.name.clone(),
                unit: g.quantity.unit(),
                has_temperature: g.has_temperature,
                mean: if vals[k].n > 0 { vals[k].mean } else { f64::NAN },
                std: vals[k].std(),
                min: vals[k].min,
                max: vals[k].max,
                missing: missing[k],
                temperature_mean_c: (temps[k].n > 0).then_some(temps[k].mean),
            })
            .collect(),
        metadata: info
            .metadata
            .iter()
            .map(|(k, v)| {
                let v = if v.chars().count() > 200 {
                    format!("{}... ({} chars)", v.chars().take(120).collect::<String>(), v.len())
                } else {
                    v.clone()
                };
                (k.clone(), v)
            })
            .collect(),
        notes: info.notes,
        topics: info.topics,
    })
}

#[cfg(test)]
mod tests {
    use super::Moments;

    /// Batches merged give the moments of the whole, the values that are not finite left out.
    #[test]
    fn moments_over_batches_equal_the_whole() {
        let xs: Vec<f64> = (0..1003)
            .map(|i| match i % 97 {
                3 => f64::NAN,
                50 => f64::INFINITY,
                51 => f64::NEG_INFINITY,
                _ => 2.5 + ((i * 7919) % 1000) as f64 * 1e-4,
            })
            .collect();
        let ok: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        let mean = ok.iter().sum::<f64>() / ok.len() as f64;
        let var = ok.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (ok.len() - 1) as f64;
        let mut m = Moments::default();
        let mut missing = 0;
        for batch in [&xs[..0], &xs[..1], &xs[1..7], &xs[7..500], &xs[500..]] {
            missing += m.add_column(batch);
        }
        assert_eq!((m.n as usize, missing as usize), (ok.len(), xs.len() - ok.len()));
        assert!((m.mean - mean).abs() < 1e-14, "{} {mean}", m.mean);
        assert!((m.std() - var.sqrt()).abs() < 1e-14 * var.sqrt().max(1.0));
        assert_eq!(m.min, ok.iter().copied().fold(f64::INFINITY, f64::min));
        assert_eq!(m.max, ok.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        assert_eq!(Moments::default().add_column(&[f64::NAN, 1.0 / 0.0]), 2);
        let mut big = Moments::default();
        big.add_column(&[f64::MAX, f64::MAX / 2.0]);
        assert!((big.mean / f64::MAX - 0.75).abs() < 1e-15, "{}", big.mean);
    }
}
