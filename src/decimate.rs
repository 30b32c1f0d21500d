//! Long per-sample series cut into buckets of consecutive samples, each keeping only its
//! minimum, maximum and mean: what the report's figures draw.
//!
//! A 24 h recording has far more samples than a figure has pixels, and some series (the
//! conditional standard deviations and correlations of the rolling fusion: 21 numbers per
//! sample for six gyros) are only ever drawn. Accumulating them bucket by bucket as they are
//! computed keeps a day at a high model rate from holding them whole; [`Decimator`] does
//! the same for a series that is still growing (the temperatures, as the recording is
//! read), ending with the buckets the whole series would have.

use crate::series::{ModelSeries, Segment};

/// Buckets per series without gaps (each gap adds an empty bucket and may shorten one).
pub const MAX_BUCKETS: usize = 600;

/// Row ranges of the buckets of a series: rows `[k s, (k + 1) s)` for a power of two `s`,
/// the smallest that makes at most [`MAX_BUCKETS`] of them, cut where a gap starts (a gap
/// is an empty bucket, where a drawn line breaks; so a little over [`MAX_BUCKETS`]
/// buckets when there are gaps). Aligned at row 0 and a power of two so that a series
/// still growing can be bucketed as it comes ([`Decimator`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Buckets {
    /// Per bucket: rows `[a, b)`, or `None` for a gap.
    ranges: Vec<Option<(usize, usize)>>,
    /// Samples per full bucket.
    size: usize,
    /// Indices of the buckets that are not gaps.
    filled: Vec<usize>,
}

/// The bucket size for `len` rows: the smallest power of two `s` with at most
/// [`MAX_BUCKETS`] buckets of `s` rows.
fn size_for(len: usize) -> usize {
    let mut s = 1;
    while len.div_ceil(s) > MAX_BUCKETS {
        s *= 2;
    }
    s
}

/// Whether a series with `segments` segments is drawn across its gaps (very many short
/// segments would make very many buckets).
fn across_gaps(segments: usize) -> bool {
    segments * 4 > MAX_BUCKETS
}

/// Whether row `t` starts one of `segments`.
pub fn starts_segment(segments: &[Segment], t: usize) -> bool {
    segments.binary_search_by_key(&t, |s| s.start).is_ok()
}

impl Buckets {
    /// The buckets of `series` (a function of its length and segments only, so a masked
    /// copy of a series has the same buckets).
    pub fn of(series: &ModelSeries) -> Buckets {
        let size = size_for(series.len());
        let segments = if across_gaps(series.segments.len()) {
            vec![Segment { start: 0, end: series.len() }]
        } else {
            series.segments.clone()
        };
        let mut ranges = Vec::new();
        for (i, seg) in segments.iter().enumerate() {
            if i > 0 {
                ranges.push(None);
            }
            let mut a = seg.start;
            while a < seg.end {
                let b = ((a / size + 1) * size).min(seg.end);
                ranges.push(Some((a, b)));
                a = b;
            }
        }
        Buckets::from_ranges(ranges, size)
    }

    fn from_ranges(ranges: Vec<Option<(usize, usize)>>, size: usize) -> Buckets {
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
    pub fn of(y: &[f64], buckets: &Buckets) -> Decimated {
        let mut d = Decimated::new(buckets);
        for (k, r) in buckets.ranges.iter().enumerate() {
            if let Some((a, b)) = *r {
                y[a..b].iter().for_each(|&v| d.push(k, v));
            }
        }
        d
    }

    fn push_bucket(&mut self, (min, max, sum, count): (f64, f64, f64, u32)) {
        self.min.push(min);
        self.max.push(max);
        self.sum.push(sum);
        self.count.push(count);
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

/// One bucket of a [`Decimator`]: its rows, its segment, one accumulator per trace.
#[derive(Debug, Clone, PartialEq)]
struct Piece {
    start: usize,
    end: usize,
    segment: usize,
    /// Per trace: min, max, sum, count.
    stats: Vec<(f64, f64, f64, u32)>,
}

/// [`Buckets`] and [`Decimated`] traces of a series that is still growing: rows come in
/// order, and whenever the series outgrows [`MAX_BUCKETS`] buckets of the current size,
/// the size doubles and neighbouring buckets merge (minimum, maximum, sum and count merge
/// exactly; the means differ from a sum in row order only in rounding). At the end the
/// buckets are those of [`Buckets::of`] on the final series.
#[derive(Debug, Clone, PartialEq)]
pub struct Decimator {
    traces: usize,
    size: usize,
    pieces: Vec<Piece>,
    /// Rows pushed.
    rows: usize,
    /// Segments seen; past [`MAX_BUCKETS`] / 4 the buckets run across gaps.
    segments: usize,
}

impl Decimator {
    /// An empty decimator of `traces` series sharing one bucketing.
    pub fn new(traces: usize) -> Self {
        Decimator { traces, size: 1, pieces: Vec::new(), rows: 0, segments: 0 }
    }

    /// Adds the next row (`values`, one per trace; values that are not finite are
    /// skipped), the first of a new segment when `new_segment` (the first row always is).
    pub fn push(&mut self, new_segment: bool, values: &[f64]) {
        debug_assert_eq!(values.len(), self.traces);
        let t = self.rows;
        if new_segment || t == 0 {
            self.segments += 1;
            if across_gaps(self.segments) && !across_gaps(self.segments - 1) {
                self.merge(self.size); // from now on one segment
            }
        }
        let segment = if across_gaps(self.segments) { 0 } else { self.segments };
        let g = t / self.size;
        let fresh = match self.pieces.last() {
            Some(p) => p.segment != segment || p.start / self.size != g,
            None => true,
        };
        if fresh {
            let empty = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0);
            self.pieces.push(Piece { start: t, end: t, segment, stats: vec![empty; self.traces] });
        }
        let p = self.pieces.last_mut().expect("pushed above");
        p.end = t + 1;
        for (s, &v) in p.stats.iter_mut().zip(values) {
            if v.is_finite() {
                s.0 = s.0.min(v);
                s.1 = s.1.max(v);
                s.2 += v;
                s.3 += 1;
            }
        }
        self.rows += 1;
        if self.rows.div_ceil(self.size) > MAX_BUCKETS {
            self.merge(self.size * 2);
        }
    }

    /// Pushes row `t` of a series with `segments`, after rows without values up to it (for
    /// traces that have values at some rows only; see [`Decimator::skip_to`]).
    pub fn push_row(&mut self, segments: &[Segment], t: usize, values: &[f64]) {
        self.skip_to(segments, t);
        self.push(starts_segment(segments, t), values);
    }

    /// Pushes rows without values up to row `t` (exclusive) of a series with `segments`.
    pub fn skip_to(&mut self, segments: &[Segment], t: usize) {
        if self.rows >= t {
            return;
        }
        let blank = vec![f64::NAN; self.traces];
        while self.rows < t {
            self.push(starts_segment(segments, self.rows), &blank);
        }
    }

    /// Merges the pieces into buckets of `size` rows.
    fn merge(&mut self, size: usize) {
        let across = across_gaps(self.segments);
        let mut out: Vec<Piece> = Vec::with_capacity(self.pieces.len() / 2 + 1);
        for mut p in std::mem::take(&mut self.pieces) {
            if across {
                p.segment = 0;
            }
            match out.last_mut() {
                Some(q) if q.segment == p.segment && q.start / size == p.start / size => {
                    q.end = p.end;
                    for (a, b) in q.stats.iter_mut().zip(&p.stats) {
                        *a = (a.0.min(b.0), a.1.max(b.1), a.2 + b.2, a.3 + b.3);
                    }
                }
                _ => out.push(p),
            }
        }
        self.pieces = out;
        self.size = size;
    }

    /// The buckets and one decimated trace per series, of the rows pushed so far.
    pub fn finish(&self) -> (Buckets, Vec<Decimated>) {
        let mut ranges = Vec::new();
        let mut traces: Vec<Decimated> = (0..self.traces)
            .map(|_| Decimated { min: Vec::new(), max: Vec::new(), sum: Vec::new(), count: Vec::new() })
            .collect();
        let mut last_segment = None;
        for p in &self.pieces {
            if last_segment.is_some_and(|s| s != p.segment) {
                ranges.push(None);
                for d in &mut traces {
                    d.push_bucket((f64::INFINITY, f64::NEG_INFINITY, 0.0, 0));
                }
            }
            last_segment = Some(p.segment);
            ranges.push(Some((p.start, p.end)));
            for (d, &s) in traces.iter_mut().zip(&p.stats) {
                d.push_bucket(s);
            }
        }
        (Buckets::from_ranges(ranges, self.size), traces)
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
            rates: vec![vec![0.0; len].into()],
            segments,
            temperatures: None,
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
    fn a_growing_series_ends_with_the_buckets_of_the_whole() {
        for (len, segments) in [
            (1500, vec![Segment { start: 0, end: 1500 }]),
            (2000, vec![Segment { start: 0, end: 1000 }, Segment { start: 1000, end: 2000 }]),
            (
                100_003,
                vec![
                    Segment { start: 0, end: 777 },
                    Segment { start: 777, end: 60_001 },
                    Segment { start: 60_001, end: 100_003 },
                ],
            ),
            // many short segments: drawn across the gaps
            (20_000, (0..200).map(|k| Segment { start: k * 100, end: (k + 1) * 100 }).collect()),
        ] {
            let s = series(len, segments.clone());
            let y: Vec<f64> = (0..len).map(|i| if i % 7 == 0 { f64::NAN } else { (i as f64 * 0.37).sin() }).collect();
            let mut d = Decimator::new(2);
            for t in 0..len {
                let new_segment = segments.iter().any(|g| g.start == t);
                d.push(new_segment, &[y[t], -y[t]]);
            }
            let (buckets, traces) = d.finish();
            let whole = Buckets::of(&s);
            assert_eq!(buckets, whole, "{len} rows");
            let batch = Decimated::of(&y, &whole);
            assert_eq!((&traces[0].min, &traces[0].max, &traces[0].count), (&batch.min, &batch.max, &batch.count));
            for (a, b) in traces[0].summary().zip(batch.summary()) {
                match (a, b) {
                    (Some(a), Some(b)) => assert!((a.2 - b.2).abs() < 1e-12, "mean {} vs {}", a.2, b.2),
                    (a, b) => assert_eq!(a.is_some(), b.is_some()),
                }
            }
            assert!(buckets.ranges().iter().flatten().count() <= MAX_BUCKETS + segments.len());
        }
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
