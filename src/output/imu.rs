//! The virtual IMU of a three-axis recording (`imu.parquet`): the three body axes' fused
//! tables, each written by its own run, read back in step and laid side by side, into
//! `imu.parquet` and the ROS 2 bag ([`super::bag`]).

use std::fs::File;
use std::path::Path;

use arrow_array::{Array, Float64Array, RecordBatch, TimestampMicrosecondArray};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use super::bag::ImuBag;
use super::tables::{Destination, ImuWriter, BATCH_ROWS};
use crate::fusion::accelerometers::FusedAcceleration;
use crate::io::{IoError, IoErrorKind, IoResult};

/// Where the virtual IMU goes: `imu.parquet` (with its footer metadata), the bag, or both.
pub struct ImuSinks<'a> {
    /// The table's destination and footer metadata.
    pub table: Option<(&'a Destination, &'a [(String, String)])>,
    /// The ROS 2 bag.
    pub bag: Option<&'a mut ImuBag>,
}

/// Writes the virtual IMU into `sinks` from the `fused.parquet` of each axis (x, y, z in
/// order), which hold the same model samples, and the fused accelerometers if any (matched
/// to them by time).
pub fn write_imu(axes: [&Path; 3], acc: Option<&[FusedAcceleration; 3]>, sinks: ImuSinks) -> IoResult<()> {
    let ImuSinks { table, mut bag } = sinks;
    let mut readers = Vec::with_capacity(3);
    for path in axes {
        let bad = |e: String| IoError::new(path, IoErrorKind::Invalid(e));
        let file = File::open(path).map_err(|e| IoError::new(path, e))?;
        let reader = ParquetRecordBatchReaderBuilder::try_new(file)
            .and_then(|b| b.with_batch_size(BATCH_ROWS).build())
            .map_err(|e| bad(e.to_string()))?;
        readers.push((path, reader));
    }
    let mut out = match table {
        Some((dest, meta)) => Some(ImuWriter::create(dest, acc.is_some(), meta)?),
        None => None,
    };
    let mut cursors = [0usize; 3];
    loop {
        let mut batches: Vec<RecordBatch> = Vec::with_capacity(3);
        for (path, r) in readers.iter_mut() {
            if let Some(b) = r.next() {
                batches.push(b.map_err(|e| IoError::new(path, IoErrorKind::Invalid(e.to_string())))?);
            }
        }
        match batches.len() {
            0 => break,
            3 => {}
            _ => return Err(mismatch(axes[0], "one axis has more rows than another")),
        }
        let column =
            |b: &RecordBatch, name: &str| b.column_by_name(name).cloned().ok_or_else(|| mismatch(axes[0], name));
        let ts = column(&batches[0], "timestamp")?;
        for b in &batches[1..] {
            if column(b, "timestamp")?.as_ref() != ts.as_ref() {
                return Err(mismatch(axes[0], "the axes' timestamps differ"));
            }
        }
        let rates = [column(&batches[0], "rate")?, column(&batches[1], "rate")?, column(&batches[2], "rate")?];
        let variances =
            [column(&batches[0], "variance")?, column(&batches[1], "variance")?, column(&batches[2], "variance")?];
        let acc = acc.map(|acc| {
            let micros = ts.as_any().downcast_ref::<TimestampMicrosecondArray>().expect("fused.parquet's timestamps");
            std::array::from_fn(|a| at_times(&acc[a], micros.values(), &mut cursors[a]))
        });
        if let Some(bag) = bag.as_deref_mut() {
            let floats = |a: &arrow_array::ArrayRef| {
                a.as_any()
                    .downcast_ref::<Float64Array>()
                    .cloned()
                    .ok_or_else(|| mismatch(axes[0], "rate or variance type"))
            };
            let (r, v) = (
                [floats(&rates[0])?, floats(&rates[1])?, floats(&rates[2])?],
                [floats(&variances[0])?, floats(&variances[1])?, floats(&variances[2])?],
            );
            let micros = ts.as_any().downcast_ref::<TimestampMicrosecondArray>().expect("fused.parquet's timestamps");
            bag.write(micros.values(), [&r[0], &r[1], &r[2]], [&v[0], &v[1], &v[2]], acc.as_ref())?;
        }
        if let Some(out) = out.as_mut() {
            out.write(ts, rates, variances, acc)?;
        }
    }
    if let Some(out) = out {
        out.finish()?;
    }
    Ok(())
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
