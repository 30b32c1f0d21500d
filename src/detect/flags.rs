//! One flag per row, packed in bits: which samples of a gyro the detection left out.
//!
//! A day at 10 Hz is 864,000 rows per gyro: 108 KB of bits instead of 864 KB of `bool`.

use std::ops::Range;

/// Flags of rows `0..len`, all clear when pushed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RowFlags {
    /// Bit `i % 64` of word `i / 64` is row `i`; the bits past `len` stay clear.
    words: Vec<u64>,
    len: usize,
}

impl RowFlags {
    /// Rows.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends a row, clear.
    pub fn push_clear(&mut self) {
        if self.len.is_multiple_of(64) {
            self.words.push(0);
        }
        self.len += 1;
    }

    /// Whether row `i` is flagged (rows past the end are not).
    pub fn get(&self, i: usize) -> bool {
        i < self.len && self.words[i / 64] >> (i % 64) & 1 == 1
    }

    /// Flags row `i`.
    ///
    /// # Panics
    /// If there is no row `i`.
    pub fn set(&mut self, i: usize) {
        assert!(i < self.len, "row {i} of {} flags", self.len);
        self.words[i / 64] |= 1 << (i % 64);
    }

    /// Rows flagged.
    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// The last flagged row at or after `from`.
    pub fn last_set_from(&self, from: usize) -> Option<usize> {
        (from..self.len).rev().find(|&i| self.get(i))
    }

    /// The flags of `rows`, in order (rows past the end are clear).
    pub fn range(&self, rows: Range<usize>) -> impl Iterator<Item = bool> + '_ {
        rows.map(|i| self.get(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_are_the_bools_they_stand_for() {
        let want: Vec<bool> = (0..1000).map(|i| i % 7 == 0 || (300..420).contains(&i)).collect();
        let mut f = RowFlags::default();
        for (i, &x) in want.iter().enumerate() {
            f.push_clear();
            if x {
                f.set(i);
            }
        }
        assert_eq!(f.len(), 1000);
        assert_eq!(f.range(0..1000).collect::<Vec<_>>(), want);
        assert_eq!(f.count(), want.iter().filter(|x| **x).count());
        assert_eq!(f.last_set_from(400), Some(994));
        assert_eq!(f.last_set_from(995), None);
        assert!(!f.get(1000) && !f.get(5000));
        let mut clear = RowFlags::default();
        (0..1000).for_each(|_| clear.push_clear());
        assert_ne!(clear, f);
        assert_eq!(clear.count(), 0);
    }
}
