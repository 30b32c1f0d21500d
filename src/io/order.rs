//! Timestamp order: refuse unsorted or duplicate timestamps (naming the position), or sort
//! and deduplicate when asked to.

use super::error::{IoError, IoErrorKind, IoResult};
use super::source::{append, Header, RecordingReader};
use crate::series::Batch;

/// Passes batches through, failing at the first timestamp that is not after the previous.
pub struct Checked {
    inner: Box<dyn RecordingReader>,
    last: Option<i64>,
    seen: u64,
}

impl Checked {
    /// Wraps a reader.
    pub fn new(inner: Box<dyn RecordingReader>) -> Self {
        Checked { inner, last: None, seen: 0 }
    }
}

impl RecordingReader for Checked {
    fn header(&self) -> &Header {
        self.inner.header()
    }
    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        let Some(b) = self.inner.next_batch()? else { return Ok(None) };
        for (k, &t) in b.timestamps.iter().enumerate() {
            if let Some(prev) = self.last {
                if t <= prev {
                    return Err(IoError::new(
                        self.inner.path(),
                        IoErrorKind::Unsorted { index: self.seen + k as u64, previous: prev, current: t },
                    ));
                }
            }
            self.last = Some(t);
        }
        self.seen += b.len() as u64;
        Ok(Some(b))
    }
}

/// Reads everything, sorts by timestamp (stable) and keeps the first of equal timestamps.
pub struct Sorted {
    header: Header,
    data: Option<Batch>,
}

impl Sorted {
    /// Reads `inner` to the end and sorts it.
    pub fn new(mut inner: Box<dyn RecordingReader>) -> IoResult<Self> {
        let n = inner.layout().gyros.len();
        let mut all = Batch::with_gyros(n);
        while let Some(b) = inner.next_batch()? {
            append(&mut all, &b);
        }
        let mut order: Vec<usize> = (0..all.len()).collect();
        order.sort_by_key(|&i| all.timestamps[i]);
        let mut keep: Vec<usize> = Vec::with_capacity(order.len());
        for i in order {
            if keep.last().is_none_or(|&j| all.timestamps[j] != all.timestamps[i]) {
                keep.push(i);
            }
        }
        let dropped = all.len() - keep.len();
        let pick = |v: &Vec<f64>| if v.is_empty() { Vec::new() } else { keep.iter().map(|&i| v[i]).collect() };
        let sorted = Batch {
            timestamps: keep.iter().map(|&i| all.timestamps[i]).collect(),
            values: all.values.iter().map(pick).collect(),
            temperatures: all.temperatures.iter().map(pick).collect(),
        };
        let mut header = inner.header().clone();
        if dropped > 0 {
            header.info.notes.push(format!("--sort dropped {dropped} samples with duplicate timestamps"));
        }
        Ok(Sorted { header, data: Some(sorted) })
    }
}

impl RecordingReader for Sorted {
    fn header(&self) -> &Header {
        &self.header
    }
    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        Ok(self.data.take().filter(|b| !b.is_empty()))
    }
}
