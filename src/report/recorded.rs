//! The gyros' rates as recorded, for the report.
//!
//! The fusions see the samples the fault detection excluded as missing, and the series is
//! masked in place as their decisions become final; the report describes the recording as
//! it was (ARCH-LM tests, the gyros' own accuracy figures and traces, the first window's
//! refit). So the run copies every row here before masking it, into temporary files, and
//! the report reads one gyro back at a time: the whole array is never held twice, and not
//! at all once fused.

use std::ops::Range;
use std::path::Path;

use crate::fusion::rolling::average_at;
use crate::series::ModelSeries;
use crate::spill::SpilledColumn;

/// Every row of every gyro, unmasked, in temporary files.
#[derive(Debug)]
pub struct RecordedRates {
    gyros: Vec<SpilledColumn>,
    /// The simple average of the gyros present at each row (for Table 3, when the
    /// `average` method is not computed).
    average: Option<SpilledColumn>,
    rows: usize,
}

impl RecordedRates {
    /// Empty columns for `n` gyros (and their simple average, with `average`) under `dir`.
    pub fn new(n: usize, average: bool, dir: &Path) -> std::io::Result<Self> {
        let gyros = (0..n).map(|_| SpilledColumn::new(dir)).collect::<std::io::Result<_>>()?;
        let average = if average { Some(SpilledColumn::new(dir)?) } else { None };
        Ok(RecordedRates { gyros, average, rows: 0 })
    }

    /// Copies the rows of `series` added since the last call (before any of them is
    /// masked).
    pub fn push(&mut self, series: &ModelSeries) -> std::io::Result<()> {
        let rows = self.rows..series.len();
        for (col, r) in self.gyros.iter_mut().zip(&series.rates) {
            col.push_all(&r[rows.clone()])?;
        }
        if let Some(a) = self.average.as_mut() {
            for t in rows.clone() {
                a.push(average_at(series, t).0)?;
            }
        }
        self.rows = rows.end;
        Ok(())
    }

    /// Rows copied.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Gyro `g`'s rates, every row.
    pub fn gyro(&mut self, g: usize) -> std::io::Result<Vec<f64>> {
        self.gyros[g].read_all()
    }

    /// The simple average of the recorded rates at every row, if kept.
    pub fn average(&mut self) -> std::io::Result<Option<Vec<f64>>> {
        self.average.as_mut().map(SpilledColumn::read_all).transpose()
    }

    /// Gyro `g`'s rates at `rows` (increasing), in order.
    pub fn gyro_at(&mut self, g: usize, rows: &[Range<usize>]) -> std::io::Result<Vec<f64>> {
        self.gyros[g].read_rows(rows)
    }

    /// The simple average at `rows` (increasing), if kept.
    pub fn average_at(&mut self, rows: &[Range<usize>]) -> std::io::Result<Option<Vec<f64>>> {
        self.average.as_mut().map(|a| a.read_rows(rows)).transpose()
    }
}
