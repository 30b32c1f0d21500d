//! A three-axis IMU array as three co-axial arrays.
//!
//! A board of three-axis IMUs records, per IMU, the channels `<imu>_x`, `<imu>_y` and
//! `<imu>_z` (each calibrated from volts as its own gyro). Each IMU's sample is turned into
//! the body frame by its mounting (`body = R * sensor`, [`crate::calibrate::mounting`]);
//! then each body axis is a co-axial array of one gyro per IMU, read here as a single-axis
//! recording ([`AxisReader`]) that everything downstream fuses as it fuses any other.

use crate::calibrate::mounting::Rotation;
use crate::calibrate::{CalibrationError, CalibrationFile, Calibrator};
use crate::io::{Header, IoResult, RecordingReader};
pub use crate::io::ros2::Axis;
use crate::series::{Batch, GyroInfo, Layout, Quantity};

impl Axis {
    /// The three body axes, in order.
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];

    /// `x`, `y` or `z`.
    pub fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
        }
    }

    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// The IMUs of a three-axis recording and where their channels are in its layout.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuArray {
    /// IMU names, in the order of their first channel.
    pub imus: Vec<String>,
    /// Per IMU, the layout positions of its x, y and z channels.
    channels: Vec<[usize; 3]>,
    /// The recording's layout.
    layout: Layout,
}

impl ImuArray {
    /// The IMUs of `layout` if it is a three-axis array: its channels are named
    /// `<imu>_x`, `<imu>_y`, `<imu>_z` and some IMU has more than one of them. `Ok(None)`
    /// for a co-axial array (one channel per gyro, whatever its name); an error naming the
    /// IMU when one lacks an axis the others have.
    pub fn of(layout: &Layout) -> Result<Option<ImuArray>, String> {
        let split = |name: &str| {
            let (imu, axis) = name.rsplit_once('_')?;
            let axis = Axis::ALL.into_iter().find(|a| a.name() == axis)?;
            (!imu.is_empty()).then(|| (imu.to_string(), axis))
        };
        let mut imus: Vec<String> = Vec::new();
        let mut channels: Vec<[Option<usize>; 3]> = Vec::new();
        for (k, g) in layout.gyros.iter().enumerate() {
            let Some((imu, axis)) = split(&g.name) else {
                return Ok(None); // a channel outside the naming: a co-axial array
            };
            let i = match imus.iter().position(|n| *n == imu) {
                Some(i) => i,
                None => {
                    imus.push(imu);
                    channels.push([None; 3]);
                    imus.len() - 1
                }
            };
            channels[i][axis.index()] = Some(k);
        }
        if !channels.iter().any(|c| c.iter().flatten().count() > 1) {
            return Ok(None);
        }
        let mut complete = Vec::with_capacity(channels.len());
        for (imu, c) in imus.iter().zip(&channels) {
            match c {
                [Some(x), Some(y), Some(z)] => complete.push([*x, *y, *z]),
                _ => {
                    let missing: Vec<&str> =
                        Axis::ALL.iter().filter(|a| c[a.index()].is_none()).map(|a| a.name()).collect();
                    return Err(format!(
                        "IMU '{imu}' has no {} axis (a three-axis array needs '{imu}_x', '{imu}_y' and '{imu}_z'; \
                         IMUs: {})",
                        missing.join(" or "),
                        imus.join(", ")
                    ));
                }
            }
        }
        Ok(Some(ImuArray { imus, channels: complete, layout: layout.clone() }))
    }

    /// The layout of one body axis: a rate gyro per IMU, named after it, with the
    /// temperature of its x channel when it has one.
    pub fn axis_layout(&self) -> Layout {
        Layout {
            gyros: self
                .imus
                .iter()
                .zip(&self.channels)
                .map(|(imu, c)| GyroInfo {
                    name: imu.clone(),
                    quantity: Quantity::Rate,
                    has_temperature: self.layout.gyros[c[0]].has_temperature,
                })
                .collect(),
        }
    }

    /// Each IMU's rotation into the body frame from `calibration` (identity where it gives
    /// none), and the IMUs that had none. A mounting for an IMU the recording lacks is an
    /// error (a misspelt name would leave the IMU it meant unrotated).
    pub fn rotations(&self, calibration: Option<&CalibrationFile>) -> Result<(Vec<Rotation>, Vec<String>), CalibrationError> {
        let given = calibration.map(|c| &c.imus);
        if let Some((name, _)) = given.into_iter().flatten().find(|(name, _)| !self.imus.contains(name)) {
            return Err(CalibrationError::Mounting {
                imu: name.clone(),
                detail: format!("the recording has no such IMU (IMUs: {})", self.imus.join(", ")),
            });
        }
        let mut rotations = Vec::with_capacity(self.imus.len());
        let mut aligned = Vec::new();
        for imu in &self.imus {
            match given.and_then(|g| g.get(imu)) {
                Some(m) => rotations.push(m.rotation(imu)?),
                None => {
                    rotations.push(Rotation::identity());
                    aligned.push(imu.clone());
                }
            }
        }
        Ok((rotations, aligned))
    }
}

/// One body axis of a three-axis recording, read as a co-axial array in deg/s: every
/// batch of the recording calibrated channel by channel, each IMU's sample rotated into
/// the body frame, and the axis' component kept.
pub struct AxisReader {
    inner: Box<dyn RecordingReader>,
    header: Header,
    calibrator: Calibrator,
    /// Per IMU, the row of its rotation that gives this axis, and its channels.
    rows: Vec<([f64; 3], [usize; 3])>,
}

impl AxisReader {
    /// Reads `axis` of `array` from `inner` (the recording `array` was made from), with
    /// its channels' calibration and its IMUs' mountings from `calibration`.
    pub fn new(
        inner: Box<dyn RecordingReader>,
        array: &ImuArray,
        axis: Axis,
        calibration: Option<&CalibrationFile>,
    ) -> Result<Self, CalibrationError> {
        let calibrator = Calibrator::new(&array.layout, calibration)?;
        let (rotations, aligned) = array.rotations(calibration)?;
        let rows = rotations.iter().zip(&array.channels).map(|(r, c)| (r.rows()[axis.index()], *c)).collect();
        let mut header = inner.header().clone();
        header.layout = array.axis_layout();
        header.info.notes.push(format!(
            "body axis {} of {} three-axis IMUs ({})",
            axis.name(),
            array.imus.len(),
            array.imus.join(", ")
        ));
        if !aligned.is_empty() {
            header.info.notes.push(format!(
                "{}: no mounting in the calibration ([imus.<imu>] rotation or quaternion): taken as aligned with the body",
                aligned.join(", ")
            ));
        }
        Ok(AxisReader { inner, header, calibrator, rows })
    }
}

impl RecordingReader for AxisReader {
    fn header(&self) -> &Header {
        &self.header
    }

    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        let Some(mut b) = self.inner.next_batch()? else { return Ok(None) };
        self.calibrator.apply(&mut b);
        let n = b.len();
        let mut values = Vec::with_capacity(self.rows.len());
        let mut temperatures = Vec::with_capacity(self.rows.len());
        for (r, c) in &self.rows {
            let [x, y, z] = c.map(|k| &b.values[k]);
            values.push((0..n).map(|i| r[0] * x[i] + r[1] * y[i] + r[2] * z[i]).collect());
            temperatures.push(std::mem::take(&mut b.temperatures[c[0]]));
        }
        Ok(Some(Batch { timestamps: b.timestamps, values, temperatures }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(names: &[&str]) -> Layout {
        Layout {
            gyros: names
                .iter()
                .map(|n| GyroInfo { name: n.to_string(), quantity: Quantity::Rate, has_temperature: false })
                .collect(),
        }
    }

    #[test]
    fn three_axis_arrays_are_told_from_co_axial_ones() {
        let a = ImuArray::of(&layout(&["a_x", "a_y", "a_z", "b_z", "b_x", "b_y"])).unwrap().unwrap();
        assert_eq!(a.imus, ["a", "b"]);
        assert_eq!(a.channels, [[0, 1, 2], [4, 5, 3]]);
        assert_eq!(a.axis_layout().names(), ["a", "b"]);
        // one axis per gyro, or names outside the convention: co-axial
        assert!(ImuArray::of(&layout(&["g1_z", "g2_z"])).unwrap().is_none());
        assert!(ImuArray::of(&layout(&["gyro1", "gyro2"])).unwrap().is_none());
        assert!(ImuArray::of(&layout(&["a_x", "a_y", "a_z", "other"])).unwrap().is_none());
        let e = ImuArray::of(&layout(&["a_x", "a_y", "a_z", "b_x", "b_y"])).unwrap_err();
        assert!(e.contains("IMU 'b' has no z axis"), "{e}");
    }
}
