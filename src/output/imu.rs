//! The virtual IMU of a three-axis recording (`imu.parquet`): the three body axes' fused
//! tables, each written by its own run, read back in step and laid side by side, into
//! `imu.parquet` and the ROS 2 bag ([`super::bag`]).

use std::path::Path;

use arrow_array::{Array, Float64Array, RecordBatch, TimestampMicrosecondArray};
use parquet::arrow::ProjectionMask;

use super::bag::ImuBag;
use super::tables::{Destination, ImuWriter, Table, BATCH_ROWS};
use crate::fusion::accelerometers::FusedAcceleration;
use crate::io::parquet::ParquetFile;
use crate::io::{IoError, IoErrorKind, IoResult};

/// Where the virtual IMU goes: `imu.parquet` (with its footer metadata), the bag, or both.
pub struct ImuSinks<'a> {
    /// The table's destination and footer metadata.
    pub table: Option<(&'a Destination, &'a [(String, String)])>,
    /// The ROS 2 bag.
    pub bag: Option<&'a mut ImuBag>,
}

/// The fused rows of one body axis, batch by batch.
pub type AxisRows<'a> = Box<dyn Iterator<Item = IoResult<RecordBatch>> + 'a>;

/// The rows of an axis' `fused.parquet`.
pub fn fused_file(path: &Path) -> IoResult<AxisRows<'_>> {
    let reader = ParquetFile::open(path)?.reader(ProjectionMask::all(), BATCH_ROWS)?;
    Ok(Box::new(reader.map(move |b| b.map_err(|e| IoError::new(path, IoErrorKind::Invalid(e.to_string()))))))
}

/// Three axes' rows cut into slices of equal length, whatever each one's batches.
struct InStep<'a> {
    axes: [AxisRows<'a>; 3],
    /// Per axis, the batch being cut and the rows of it already given.
    current: [Option<(RecordBatch, usize)>; 3],
}

impl InStep<'_> {
    /// The next slices (x, y, z) of one length; `None` at the end; an error if one axis
    /// ends before another.
    fn next(&mut self, label: &Path) -> IoResult<Option<[RecordBatch; 3]>> {
        for (rows, cur) in self.axes.iter_mut().zip(self.current.iter_mut()) {
            while cur.as_ref().is_none_or(|(b, at)| *at >= b.num_rows()) {
                match rows.next() {
                    Some(b) => *cur = Some((b?, 0)),
                    None => {
                        *cur = None;
                        break;
                    }
                }
            }
        }
        let left: Vec<usize> = self.current.iter().map(|c| c.as_ref().map_or(0, |(b, at)| b.num_rows() - at)).collect();
        match left.iter().min() {
            Some(0) if left.iter().all(|n| *n == 0) => Ok(None),
            Some(0) => Err(mismatch(label, "one axis has more rows than another")),
            _ => {
                let n = *left.iter().min().expect("three axes");
                Ok(Some(std::array::from_fn(|a| {
                    let (b, at) = self.current[a].as_mut().expect("rows left");
                    let slice = b.slice(*at, n);
                    *at += n;
                    slice
                })))
            }
        }
    }
}

/// The fused accelerometers of the virtual IMU, asked for at the times of its rows in
/// order (held whole, [`HeldAccelerations`], or computed as they are asked for).
pub trait Accelerations {
    /// Body axis `axis`' (0, 1, 2) mean and variance at the times `micros` (increasing,
    /// each at or after the last call's for that axis), NaN where it has no sample.
    fn at_times(&mut self, axis: usize, micros: &[i64]) -> IoResult<(Vec<f64>, Vec<f64>)>;
}

/// Fused accelerometers held whole, one per body axis.
pub struct HeldAccelerations<'a> {
    axes: &'a [FusedAcceleration; 3],
    /// Per axis, the first sample not yet passed.
    cursors: [usize; 3],
}

impl<'a> HeldAccelerations<'a> {
    /// `axes` (x, y, z), asked for from their first sample.
    pub fn new(axes: &'a [FusedAcceleration; 3]) -> Self {
        HeldAccelerations { axes, cursors: [0; 3] }
    }
}

impl Accelerations for HeldAccelerations<'_> {
    fn at_times(&mut self, axis: usize, micros: &[i64]) -> IoResult<(Vec<f64>, Vec<f64>)> {
        Ok(at_times(&self.axes[axis], micros, &mut self.cursors[axis]))
    }
}

/// Writes the virtual IMU into `sinks` from the fused rows of each axis (x, y, z in order,
/// [`fused_file`] or a table in memory), which hold the same model samples, and the fused
/// accelerometers if any (matched to them by time). `label` names the rows in errors.
/// Returns the table when it is kept in memory.
pub fn write_imu(
    label: &Path,
    axes: [AxisRows; 3],
    mut acc: Option<&mut dyn Accelerations>,
    sinks: ImuSinks,
) -> IoResult<Option<Table>> {
    let ImuSinks { table, mut bag } = sinks;
    let mut rows = InStep { axes, current: [None, None, None] };
    let mut out = match table {
        Some((dest, meta)) => Some(ImuWriter::create(dest, acc.is_some(), meta)?),
        None => None,
    };
    while let Some(batches) = rows.next(label)? {
        let column = |b: &RecordBatch, name: &str| b.column_by_name(name).cloned().ok_or_else(|| mismatch(label, name));
        let ts = column(&batches[0], "timestamp")?;
        for b in &batches[1..] {
            if column(b, "timestamp")?.as_ref() != ts.as_ref() {
                return Err(mismatch(label, "the axes' timestamps differ"));
            }
        }
        let rates = [column(&batches[0], "rate")?, column(&batches[1], "rate")?, column(&batches[2], "rate")?];
        let variances =
            [column(&batches[0], "variance")?, column(&batches[1], "variance")?, column(&batches[2], "variance")?];
        let micros = ts.as_any().downcast_ref::<TimestampMicrosecondArray>().expect("fused tables' timestamps");
        let acc = match acc.as_deref_mut() {
            Some(acc) => Some([
                acc.at_times(0, micros.values())?,
                acc.at_times(1, micros.values())?,
                acc.at_times(2, micros.values())?,
            ]),
            None => None,
        };
        if let Some(bag) = bag.as_deref_mut() {
            let floats = |a: &arrow_array::ArrayRef| {
                a.as_any()
                    .downcast_ref::<Float64Array>()
                    .cloned()
                    .ok_or_else(|| mismatch(label, "rate or variance type"))
            };
            let (r, v) = (
                [floats(&rates[0])?, floats(&rates[1])?, floats(&rates[2])?],
                [floats(&variances[0])?, floats(&variances[1])?, floats(&variances[2])?],
            );
            bag.write(micros.values(), [&r[0], &r[1], &r[2]], [&v[0], &v[1], &v[2]], acc.as_ref())?;
        }
        if let Some(out) = out.as_mut() {
            out.write(ts, rates, variances, acc)?;
        }
    }
    match out {
        Some(out) => out.finish(),
        None => Ok(None),
    }
}

/// The axes' tables do not line up: a bug, said as such.
fn mismatch(path: &Path, what: &str) -> IoError {
    IoError::new(path, IoErrorKind::Invalid(format!("the virtual IMU cannot be assembled: {what} (please report)")))
}

/// `acc`'s mean and variance at the times `micros` (increasing, each at or after the last
/// call's), NaN where it has no sample; `cursor` keeps the place between calls.
fn at_times(acc: &FusedAcceleration, micros: &[i64], cursor: &mut usize) -> (Vec<f64>, Vec<f64>) {
    let (mut mean, mut var) = (Vec::with_capacity(micros.len()), Vec::with_capacity(micros.len()));
    for &t in micros {
        while *cursor < acc.timestamps_ns.len() && acc.timestamps_ns[*cursor].div_euclid(1000) < t {
            *cursor += 1;
        }
        match acc.timestamps_ns.get(*cursor) {
            Some(&ns) if ns.div_euclid(1000) == t => {
                mean.push(acc.mean[*cursor]);
                var.push(acc.variance[*cursor]);
            }
            _ => {
                mean.push(f64::NAN);
                var.push(f64::NAN);
            }
        }
    }
    (mean, var)
}
