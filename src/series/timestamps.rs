//! The sample times of a model series, held as runs of evenly spaced times.
//!
//! A model series is evenly sampled within each gap-free segment, so its times are a few
//! arithmetic progressions: a day at 10 Hz is 864,000 times but one run per segment, and
//! the memory of a run does not grow with the recording's length. Any sequence can be
//! held (a time off the current run's spacing starts a new run), so nothing relies on the
//! spacing being even: it only makes the runs few.

use std::ops::Range;

/// One arithmetic progression of times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Run {
    /// Row of the first time.
    row: usize,
    /// The first time, ns.
    first: i64,
    /// Spacing, ns (0 until the run has a second time).
    step: i64,
    /// Times in the run.
    len: usize,
}

impl Run {
    /// Wrapping, as [`Timestamps::push`] compares: whatever the times, a run gives back
    /// exactly the times it took.
    fn at(&self, row: usize) -> i64 {
        self.first.wrapping_add(((row - self.row) as i64).wrapping_mul(self.step))
    }
}

/// Sample times, ns since the Unix epoch, one per row; indexed like a slice.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Timestamps {
    runs: Vec<Run>,
    len: usize,
}

impl Timestamps {
    /// No times.
    pub fn new() -> Self {
        Self::default()
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends the time of the next row.
    pub fn push(&mut self, t: i64) {
        self.len += 1;
        if let Some(r) = self.runs.last_mut() {
            if r.len == 1 {
                r.step = t.wrapping_sub(r.first);
                r.len = 2;
                return;
            }
            if t == r.at(r.row + r.len) {
                r.len += 1;
                return;
            }
        }
        self.runs.push(Run { row: self.len - 1, first: t, step: 0, len: 1 });
    }

    /// The time of row `i`, if there is one.
    pub fn get(&self, i: usize) -> Option<i64> {
        if i >= self.len {
            return None;
        }
        let k = self.runs.partition_point(|r| r.row <= i) - 1;
        Some(self.runs[k].at(i))
    }

    /// The time of row `i`.
    ///
    /// # Panics
    /// If there is no row `i`.
    pub fn at(&self, i: usize) -> i64 {
        self.get(i).unwrap_or_else(|| panic!("row {i} of {} timestamps", self.len))
    }

    /// The first time.
    pub fn first(&self) -> Option<i64> {
        self.get(0)
    }

    /// The last time.
    pub fn last(&self) -> Option<i64> {
        self.len.checked_sub(1).and_then(|i| self.get(i))
    }

    /// The times of `rows`, in order.
    ///
    /// # Panics
    /// If `rows` reaches past the last row.
    pub fn range(&self, rows: Range<usize>) -> impl Iterator<Item = i64> + '_ {
        assert!(rows.start <= rows.end && rows.end <= self.len, "rows {rows:?} of {} timestamps", self.len);
        let first_run = self.runs.partition_point(|r| r.row + r.len <= rows.start);
        self.runs[first_run..]
            .iter()
            .take_while(move |r| r.row < rows.end)
            .flat_map(move |r| (r.row.max(rows.start)..(r.row + r.len).min(rows.end)).map(move |i| r.at(i)))
    }

    /// Every time, in order.
    pub fn iter(&self) -> impl Iterator<Item = i64> + '_ {
        self.range(0..self.len)
    }

    /// The times of `rows` as times of their own (row 0 is `rows.start`).
    pub fn slice(&self, rows: Range<usize>) -> Timestamps {
        self.range(rows).collect()
    }

    /// Where `t` is among the times, which must be increasing: `Ok(row)` if a row has it,
    /// else `Err` of the row where it would go (as [`slice::binary_search`]).
    pub fn binary_search(&self, t: i64) -> Result<usize, usize> {
        let (mut lo, mut hi) = (0, self.len);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            match self.at(mid).cmp(&t) {
                std::cmp::Ordering::Less => lo = mid + 1,
                std::cmp::Ordering::Greater => hi = mid,
                std::cmp::Ordering::Equal => return Ok(mid),
            }
        }
        Err(lo)
    }

    /// Runs held (one per evenly spaced stretch).
    pub fn runs(&self) -> usize {
        self.runs.len()
    }
}

impl FromIterator<i64> for Timestamps {
    fn from_iter<I: IntoIterator<Item = i64>>(iter: I) -> Self {
        let mut t = Timestamps::new();
        t.extend(iter);
        t
    }
}

impl Extend<i64> for Timestamps {
    fn extend<I: IntoIterator<Item = i64>>(&mut self, iter: I) {
        iter.into_iter().for_each(|x| self.push(x));
    }
}

impl From<Vec<i64>> for Timestamps {
    fn from(v: Vec<i64>) -> Self {
        v.into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_any_sequence_exactly_and_even_spacing_in_one_run() {
        let even: Timestamps = (0..100_000i64).map(|k| 1_700_000_000_000_000_000 + k * 100_000_000).collect();
        assert_eq!((even.len(), even.runs()), (100_000, 1));
        let mut v: Vec<i64> = (0..50).map(|k| k * 10).collect();
        v.extend((0..30).map(|k| 10_000 + k * 7)); // a gap, another spacing
        v.extend([20_000, 20_001, 20_005, 30_000]); // uneven times
        v.push(30_000); // a repeated time
        let t = Timestamps::from(v.clone());
        assert_eq!(t.len(), v.len());
        assert!(t.runs() < 10);
        assert_eq!(t.iter().collect::<Vec<_>>(), v);
        for (i, x) in v.iter().enumerate() {
            assert_eq!(t.at(i), *x);
        }
        for a in [0, 1, 49, 50, 51, 79, 80, 83, v.len()] {
            for b in a..=v.len() {
                assert_eq!(t.range(a..b).collect::<Vec<_>>(), v[a..b], "{a}..{b}");
            }
        }
        assert_eq!(t.slice(40..60).iter().collect::<Vec<_>>(), v[40..60]);
        assert_eq!((t.get(v.len()), t.first(), t.last()), (None, Some(0), Some(30_000)));
        let sorted = Timestamps::from(vec![5, 10, 15, 20, 40, 41]);
        for x in 0..45 {
            assert_eq!(sorted.binary_search(x), [5, 10, 15, 20, 40, 41].binary_search(&x), "{x}");
        }
        assert!(Timestamps::new().last().is_none() && Timestamps::new().binary_search(3) == Err(0));
    }
}
