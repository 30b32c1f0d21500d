//! Long per-sample series cut into buckets of consecutive samples, each keeping only its
//! minimum, maximum and mean: what the report's figures draw.
//!
//! A 24 h recording has far more samples than a figure has pixels, and some series (the
//! conditional standard deviations and correlations of the rolling fusion: 21 numbers per
//! sample for six gyros) are only ever drawn. Accumulating them bucket by bucket as they are
//! computed keeps a day at a high model rate from holding them whole.

use crate::series::{ModelSeries, Segment};

/// Buckets per series without gaps (each gap adds an empty bucket and may shorten one).
pub const MAX_BUCKETS: usize = 600;

/// Row ranges of the buckets of a series: runs of at most `len / MAX_BUCKETS` (rounded up)
/// consecutive samples, never across a gap (a gap is an empty bucket, where a drawn line
/// breaks), so a little over [`MAX_BUCKETS`] buckets when there are gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct Buckets {
    /// Per bucket: rows `[a, b)`, or `None` for a gap.
    ranges: Vec<Option<(usize, usize)>>,
    /// Samples per full bucket.
    size: usize,
    /// Indices of the buckets that are not gaps.
    filled: Vec<usize>,
}

impl Buckets {
    /// The buckets of `series` (a function of its length and segments only, so a masked
    /// copy of a series has the same buckets).
    pub fn of(series: &ModelSeries) -> Buckets {
        let size = series.len().div_ceil(MAX_BUCKETS).max(1);
        let mut ranges = Vec::new();
        // very many short segments would make very many buckets: then draw across the gaps
        let segments = if series.segments.len() * 4 > MAX_BUCKETS {
            vec![Segment { start: 0, end: series.len() }]
        } else {
            series.segments.clone()
        };
        for (i, seg) in segments.iter().enumerate() {
            if i > 0 {
                ranges.push(None);
            }
            let mut a = seg.start;
            while a < seg.end {
                let b = (a + size).min(seg.end);
                ranges.push(Some((a, b)));
                a = b;
            }
        }
        let filled = (0..ranges.len()).filter(|&k| ranges[k].is_some()).collect();
        Buckets { ranges, size, filled }
    }

    /// Per bucket: its rows, or `None` for a gap.
    pub fn ranges(&self) -> &[Option<(usize, usize)>] {
        &self.ranges
    }

    /// Samples per full bucket.
    pub fn size(&self) -> usize {
        self.size
    }

    /// The bucket holding row `t` (`None` if no bucket does).
    pub fn bucket_of(&self, t: usize) -> Option<usize> {
        // the buckets that are not gaps start in increasing row order
        let i = self.filled.partition_point(|&k| self.ranges[k].is_some_and(|(a, _)| a <= t));
        let k = *self.filled.get(i.checked_sub(1)?)?;
        self.ranges[k].filter(|&(_, b)| t < b).map(|_| k)
    }
}

/// Minimum, maximum and mean per bucket, fed one value at a time (values that are not
/// finite are skipped).
#[derive(Debug, Clone, PartialEq)]
pub struct Decimated {
    min: Vec<f64>,
    max: Vec<f64>,
    sum: Vec<f64>,
    count: Vec<u32>,
}

impl Decimated {
    /// Empty accumulators for `buckets`.
    pub fn new(buckets: &Buckets) -> Decimated {
        let n = buckets.ranges.len();
        Decimated { min: vec![f64::INFINITY; n], max: vec![f64::NEG_INFINITY; n], sum: vec![0.0; n], count: vec![0; n] }
    }

    /// The buckets of a whole series at once.
    pub fn of<T: Copy + Into<f64>>(y: &[T], buckets: &Buckets) -> Decimated {
        let mut d = Decimated::new(buckets);
        for (k, r) in buckets.ranges.iter().enumerate() {
            if let Some((a, b)) = *r {
                y[a..b].iter().for_each(|&v| d.push(k, v.into()));
            }
        }
        d
    }

    /// Adds value `v` to bucket `k`.
    pub fn push(&mut self, k: usize, v: f64) {
        if v.is_finite() {
            self.min[k] = self.min[k].min(v);
            self.max[k] = self.max[k].max(v);
            self.sum[k] += v;
            self.count[k] += 1;
        }
    }

    /// Per bucket: `(min, max, mean)`, `None` where the bucket has no value.
    pub fn summary(&self) -> impl Iterator<Item = Option<(f64, f64, f64)>> + '_ {
        (0..self.count.len())
            .map(|k| (self.count[k] > 0).then(|| (self.min[k], self.max[k], self.sum[k] / self.count[k] as f64)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(len: usize, segments: Vec<Segment>) -> ModelSeries {
        ModelSeries {
            gyros: vec!["g".into()],
            rate_hz: 1.0,
            timestamps: (0..len as i64).collect(),
            rates: vec![vec![0.0; len]],
            segments,
            temperatures: Vec::new(),
        }
    }

    #[test]
    fn buckets_break_at_gaps_and_find_their_rows() {
        let s = series(2000, vec![Segment { start: 0, end: 1000 }, Segment { start: 1000, end: 2000 }]);
        let b = Buckets::of(&s);
        assert_eq!(b.size(), 4);
        assert_eq!(b.ranges().len(), 250 + 1 + 250);
        assert_eq!(b.ranges()[250], None);
        for t in [0, 3, 4, 999, 1000, 1003, 1999] {
            let k = b.bucket_of(t).unwrap();
            let (a, e) = b.ranges()[k].unwrap();
            assert!(a <= t && t < e, "row {t} in bucket {k} = [{a}, {e})");
        }
        assert_eq!(b.bucket_of(2000), None);
    }

    #[test]
    fn fed_one_at_a_time_equals_whole() {
        let s = series(1500, vec![Segment { start: 0, end: 1500 }]);
        let b = Buckets::of(&s);
        let y: Vec<f64> = (0..1500).map(|i| if i % 7 == 0 { f64::NAN } else { (i as f64 * 0.37).sin() }).collect();
        let mut fed = Decimated::new(&b);
        for (t, &v) in y.iter().enumerate() {
            fed.push(b.bucket_of(t).unwrap(), v);
        }
        assert_eq!(fed, Decimated::of(&y, &b));
        let (lo, hi, mean) = fed.summary().next().unwrap().unwrap();
        assert!(lo <= mean && mean <= hi);
    }
}
