//! Long columns of numbers kept in a temporary file instead of memory.
//!
//! The report's accuracy figures need, per method, its output over every compared sample
//! of the recording: millions of values for a day at a high model rate. The run appends
//! them here as the fusion advances and reads one column back at a time.

use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// An append-only column of `f64` in an unnamed temporary file (removed as soon as it is
/// created: it goes with the process, even a killed one).
#[derive(Debug)]
pub struct SpilledColumn {
    path: PathBuf,
    /// Always present; taken only when dropped, to close the file before removing it.
    file: Option<BufWriter<File>>,
    len: usize,
}

impl SpilledColumn {
    /// A new, empty column in a temporary file under `dir`.
    pub fn new(dir: &Path) -> std::io::Result<Self> {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!(".spill-{}-{n}", std::process::id()));
        let file = std::fs::OpenOptions::new().read(true).write(true).create_new(true).open(&path)?;
        // the open file stays usable; where a file system cannot remove an open file, it is
        // removed when the column is dropped
        let _ = std::fs::remove_file(&path);
        Ok(SpilledColumn { path, file: Some(BufWriter::with_capacity(1 << 16, file)), len: 0 })
    }

    /// Appends `v`.
    pub fn push(&mut self, v: f64) -> std::io::Result<()> {
        self.len += 1;
        self.writer().write_all(&v.to_le_bytes())
    }

    /// Appends every value of `values`.
    pub fn push_all(&mut self, values: &[f64]) -> std::io::Result<()> {
        let w = self.writer();
        for v in values {
            w.write_all(&v.to_le_bytes())?;
        }
        self.len += values.len();
        Ok(())
    }

    fn writer(&mut self) -> &mut BufWriter<File> {
        self.file.as_mut().expect("open until dropped")
    }

    /// Values appended so far.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing was appended.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Every value appended, in order.
    pub fn read_all(&mut self) -> std::io::Result<Vec<f64>> {
        let mut out = Vec::with_capacity(self.len + 1);
        self.scan(|_, v| out.push(v))?;
        Ok(out)
    }

    /// The values at `first`, `first + stride`, ...: one field of records of `stride`
    /// values appended one after another.
    ///
    /// # Panics
    /// If `stride` is zero.
    pub fn read_strided(&mut self, first: usize, stride: usize) -> std::io::Result<Vec<f64>> {
        assert!(stride > 0, "a stride of at least one value");
        let mut out = Vec::with_capacity(self.len.saturating_sub(first).div_ceil(stride) + 1);
        self.scan(|i, v| {
            if i >= first && (i - first).is_multiple_of(stride) {
                out.push(v)
            }
        })?;
        Ok(out)
    }

    /// The values at `rows` (increasing, not overlapping), in order.
    pub fn read_rows(&mut self, rows: &[Range<usize>]) -> std::io::Result<Vec<f64>> {
        let mut out = Vec::with_capacity(rows.iter().map(|r| r.len()).sum::<usize>() + 1);
        let mut next = rows.iter().peekable();
        self.scan(|i, v| {
            while next.peek().is_some_and(|r| r.end <= i) {
                next.next();
            }
            if next.peek().is_some_and(|r| r.contains(&i)) {
                out.push(v);
            }
        })?;
        Ok(out)
    }

    /// Calls `each(index, value)` for every value, in order, reading the file in pieces
    /// (the values taken, not the file, in memory). The vectors returned by the reads have
    /// room for one value more: the Allan analysis turns `N` rates into `N + 1` angles in
    /// place ([`crate::model::allan::integrate_in_place`]).
    fn scan(&mut self, mut each: impl FnMut(usize, f64)) -> std::io::Result<()> {
        let len = self.len;
        let w = self.writer();
        w.flush()?;
        let f = w.get_mut();
        f.seek(SeekFrom::Start(0))?;
        let mut bytes = vec![0u8; 8 << 13];
        let mut at = 0;
        while at < len {
            let n = (len - at).min(bytes.len() / 8);
            f.read_exact(&mut bytes[..n * 8])?;
            for (k, b) in bytes[..n * 8].chunks_exact(8).enumerate() {
                each(at + k, f64::from_le_bytes(b.try_into().expect("8 bytes")));
            }
            at += n;
        }
        f.seek(SeekFrom::End(0))?;
        Ok(())
    }
}

impl Drop for SpilledColumn {
    fn drop(&mut self) {
        drop(self.file.take());
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_back_what_was_appended_and_leaves_nothing() {
        let dir = std::env::temp_dir().join(format!("gyrofuse-spill-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut c = SpilledColumn::new(&dir).unwrap();
        let values: Vec<f64> = (0..100_000).map(|i| (i as f64).sqrt() - 3.0).chain([f64::NAN, -0.0]).collect();
        for &v in &values {
            c.push(v).unwrap();
        }
        assert_eq!(c.len(), values.len());
        let back = c.read_all().unwrap();
        assert!(back.iter().zip(&values).all(|(a, b)| a.to_bits() == b.to_bits()));
        let odd: Vec<f64> = values.iter().skip(3).step_by(7).copied().collect();
        assert!(c.read_strided(3, 7).unwrap().iter().zip(&odd).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(c.read_strided(3, 7).unwrap().len(), odd.len());
        assert!(c.read_strided(values.len(), 1).unwrap().is_empty());
        let rows = [2..5, 9000..9003, 99_999..100_002];
        let want: Vec<f64> = rows.iter().flat_map(|r| values[r.clone()].iter().copied()).collect();
        let got = c.read_rows(&rows).unwrap();
        assert!(got.len() == want.len() && got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()));
        c.push(1.5).unwrap();
        assert_eq!(c.read_all().unwrap().last(), Some(&1.5));
        // nothing to see in the folder, even while the column is open
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        drop(c);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
