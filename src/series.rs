//! In-memory gyro-array data as it flows from the readers to the estimators.
//!
//! - [`Layout`] says what a recording holds: its gyros, in which quantity, with or without
//!   temperatures.
//! - [`Batch`] is a block of consecutive samples, column by column, as readers stream it
//!   (never a whole file).
//! - [`ModelSeries`] is the evenly sampled, calibrated series at the model rate that the
//!   estimators take, split into gap-free [`Segment`]s.
//!
//! Missing samples are NaN and stay NaN: nothing here fills them.

use crate::decimate::Decimator;

pub mod imus;
mod timestamps;
pub use timestamps::Timestamps;

/// What a gyro channel holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Raw output voltage (V); needs a calibration to become a rate.
    Voltage,
    /// Angular rate in deg/s.
    Rate,
    /// Specific force in m/s^2: a three-axis IMU's accelerometer channel, written beside
    /// its gyros (`<imu>_x_acc`) and read by the virtual IMU, never fused as a gyro.
    Acceleration,
}

impl Quantity {
    /// Unit as written in tables and reports.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Voltage => "V",
            Quantity::Rate => "deg/s",
            Quantity::Acceleration => "m/s^2",
        }
    }
}

/// One gyro of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroInfo {
    /// Name (`gyro1`, ...), used for columns, topics and reports.
    pub name: String,
    /// What its values are.
    pub quantity: Quantity,
    /// Whether a temperature channel comes with it.
    pub has_temperature: bool,
}

/// What a recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The gyros, in column order.
    pub gyros: Vec<GyroInfo>,
}

impl Layout {
    /// Gyro names in order.
    pub fn names(&self) -> Vec<String> {
        self.gyros.iter().map(|g| g.name.clone()).collect()
    }

    /// Position of a gyro by name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.gyros.iter().position(|g| g.name == name)
    }
}

/// Consecutive samples of every gyro, column by column.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Batch {
    /// Sample times, ns since the Unix epoch (start of each sample interval).
    pub timestamps: Vec<i64>,
    /// One column per gyro (the layout's quantity); NaN where a sample is missing.
    pub values: Vec<Vec<f64>>,
    /// One column per gyro; empty for gyros without temperature.
    pub temperatures: Vec<Vec<f64>>,
}

impl Batch {
    /// An empty batch for `n` gyros.
    pub fn with_gyros(n: usize) -> Self {
        Batch { timestamps: Vec::new(), values: vec![Vec::new(); n], temperatures: vec![Vec::new(); n] }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.timestamps.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.timestamps.is_empty()
    }

    /// Drops all samples, keeping the allocations.
    pub fn clear(&mut self) {
        self.timestamps.clear();
        self.values.iter_mut().for_each(Vec::clear);
        self.temperatures.iter_mut().for_each(Vec::clear);
    }
}

/// A gap-free run of model-rate samples: `[start, end)` indexes into a [`ModelSeries`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// First sample.
    pub start: usize,
    /// One past the last sample.
    pub end: usize,
}

impl Segment {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// Whether the segment is empty.
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
}

/// The temperatures of a [`ModelSeries`]: one trace per gyro, bucketed as the series'
/// figures are ([`crate::decimate::Buckets::of`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Temperatures {
    /// Which gyros have a temperature channel.
    pub present: Vec<bool>,
    /// Every row of the series, one trace per gyro (NaN where a gyro has none).
    pub decimated: Decimator,
}

/// One gyro's rates, indexed by row of the whole series. A run reading a long recording
/// keeps only the rows still to be read ([`Column::trim_before`]): indexing a dropped row
/// panics, so a reader that would need one cannot go unnoticed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Column {
    /// Row of `values[0]`.
    first: usize,
    values: Vec<f64>,
}

impl Column {
    /// Rows, the dropped ones included.
    pub fn len(&self) -> usize {
        self.first + self.values.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The first row still held.
    pub fn first_row(&self) -> usize {
        self.first
    }

    /// Appends a row.
    pub fn push(&mut self, v: f64) {
        self.values.push(v);
    }

    /// Drops the rows before `row` (at most all of them).
    pub fn trim_before(&mut self, row: usize) {
        let k = row.saturating_sub(self.first).min(self.values.len());
        if k > 0 {
            self.values.drain(..k);
            self.first += k;
        }
    }

    fn local(&self, r: std::ops::Range<usize>) -> std::ops::Range<usize> {
        assert!(r.start >= self.first, "row {} was dropped (rows from {} are held)", r.start, self.first);
        r.start - self.first..r.end - self.first
    }
}

impl From<Vec<f64>> for Column {
    fn from(values: Vec<f64>) -> Self {
        Column { first: 0, values }
    }
}

impl std::ops::Index<usize> for Column {
    type Output = f64;
    fn index(&self, t: usize) -> &f64 {
        &self.values[self.local(t..t + 1).start]
    }
}

impl std::ops::IndexMut<usize> for Column {
    fn index_mut(&mut self, t: usize) -> &mut f64 {
        let i = self.local(t..t + 1).start;
        &mut self.values[i]
    }
}

impl std::ops::Index<std::ops::Range<usize>> for Column {
    type Output = [f64];
    fn index(&self, r: std::ops::Range<usize>) -> &[f64] {
        &self.values[self.local(r)]
    }
}

impl std::ops::IndexMut<std::ops::Range<usize>> for Column {
    fn index_mut(&mut self, r: std::ops::Range<usize>) -> &mut [f64] {
        let r = self.local(r);
        &mut self.values[r]
    }
}

impl std::ops::Index<std::ops::RangeTo<usize>> for Column {
    type Output = [f64];
    fn index(&self, r: std::ops::RangeTo<usize>) -> &[f64] {
        &self[0..r.end]
    }
}

impl std::ops::Index<std::ops::RangeFrom<usize>> for Column {
    type Output = [f64];
    fn index(&self, r: std::ops::RangeFrom<usize>) -> &[f64] {
        &self[r.start..self.len()]
    }
}

impl std::ops::IndexMut<std::ops::RangeTo<usize>> for Column {
    fn index_mut(&mut self, r: std::ops::RangeTo<usize>) -> &mut [f64] {
        &mut self[0..r.end]
    }
}

impl std::ops::IndexMut<std::ops::RangeFull> for Column {
    fn index_mut(&mut self, _: std::ops::RangeFull) -> &mut [f64] {
        let n = self.len();
        &mut self[0..n]
    }
}

/// All rows (none may have been dropped).
impl std::ops::Index<std::ops::RangeFull> for Column {
    type Output = [f64];
    fn index(&self, _: std::ops::RangeFull) -> &[f64] {
        &self[0..self.len()]
    }
}

/// The calibrated, evenly sampled series at the model rate (deg/s).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSeries {
    /// Gyro names.
    pub gyros: Vec<String>,
    /// Model sample rate, Hz.
    pub rate_hz: f64,
    /// Start time of each model sample (ns since the epoch), held as one run of evenly
    /// spaced times per segment.
    pub timestamps: Timestamps,
    /// One column per gyro, deg/s; NaN where a block had no valid input sample. A run
    /// holds only recent rows of a long recording ([`ModelSeries::trim_before`]).
    pub rates: Vec<Column>,
    /// Gap-free runs; no estimation window may cross from one to the next.
    pub segments: Vec<Segment>,
    /// Block-mean temperature per gyro, deg C, decimated for Fig. 4 (its only reader) as
    /// the series grows: a day at a high model rate does not hold it per sample. `None`
    /// without any temperature channel.
    pub temperatures: Option<Temperatures>,
}

impl ModelSeries {
    /// Where model sample `i` starts, ns since the epoch; for `i == len()`, where the last
    /// one ends (the exclusive end of a span of rows).
    pub fn boundary_ns(&self, i: usize) -> i64 {
        match self.timestamps.get(i) {
            Some(t) => t,
            None => self.timestamps.last().unwrap_or(0) + (1e9 / self.rate_hz) as i64,
        }
    }

    /// Number of model samples.
    pub fn len(&self) -> usize {
        self.timestamps.len()
    }

    /// Drops the rates before row `row` (the timestamps and segments stay whole).
    pub fn trim_before(&mut self, row: usize) {
        self.rates.iter_mut().for_each(|c| c.trim_before(row));
    }

    /// The first row whose rates are held.
    pub fn first_row(&self) -> usize {
        self.rates.first().map_or(0, Column::first_row)
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.timestamps.is_empty()
    }
}
