//! `bag/`: the virtual IMU of a three-axis recording as a rosbag2 folder that `ros2 bag
//! play` replays into a ROS 2 stack: `/gyrofuse/imu` (`sensor_msgs/msg/Imu`, body frame,
//! SI units, the fused variances on the covariance diagonals) and `/diagnostics`
//! (`diagnostic_msgs/msg/DiagnosticArray`, one status per IMU, sent at the first sample
//! and whenever a status changes).

use std::path::Path;

use arrow_array::{Array, Float64Array};

use crate::io::ros2::{
    self, DiagnosticArray, DiagnosticStatus, Header, Imu, KeyValue, Time, Vector3, DIAGNOSTIC_ARRAY,
    DIAGNOSTIC_ARRAY_SCHEMA, IMU, IMU_SCHEMA,
};
use crate::io::rosbag2::{BagTopic, BagWriter};
use crate::io::{IoError, IoErrorKind, IoResult};
use crate::report::faults::Fault;

/// Topic of the virtual IMU.
pub const IMU_TOPIC: &str = "/gyrofuse/imu";
/// Topic of the IMUs' statuses (the ROS convention's name).
pub const DIAGNOSTICS_TOPIC: &str = "/diagnostics";
/// Name of the bag folder in a three-axis recording's output.
pub const BAG_DIR: &str = "bag";

/// A fault of one body axis' run.
#[derive(Debug, Clone)]
pub struct AxisFault {
    /// `x`, `y` or `z`.
    pub axis: &'static str,
    /// The fault as that axis' report gives it (`gyro` is the IMU, `*` the array model).
    pub fault: Fault,
}

/// The rosbag2 folder of the virtual IMU, written row block by row block.
pub struct ImuBag {
    /// The folder (named in errors).
    dir: std::path::PathBuf,
    bag: BagWriter,
    imu: BagTopic,
    diagnostics: BagTopic,
    frame_id: String,
    imus: Vec<String>,
    faults: Vec<AxisFault>,
    /// Times at which a status may change (fault starts and ends), increasing; the next
    /// one not yet sent is `next_change`.
    changes: Vec<i64>,
    next_change: usize,
    last_status: Option<Vec<DiagnosticStatus>>,
    /// Rows left out: an axis had no fused rate (a gap, every gyro excluded).
    pub skipped: u64,
}

impl ImuBag {
    /// Creates `dir` for the IMUs `imus` (statuses in this order), whose faults on every
    /// axis are `faults`; messages carry `frame_id`.
    pub fn create(dir: &Path, frame_id: &str, imus: &[String], faults: Vec<AxisFault>) -> IoResult<ImuBag> {
        let mut bag = BagWriter::create(dir)?;
        let dir = dir.to_path_buf();
        let imu = bag.add_topic(IMU_TOPIC, IMU, IMU_SCHEMA)?;
        let diagnostics = bag.add_topic(DIAGNOSTICS_TOPIC, DIAGNOSTIC_ARRAY, DIAGNOSTIC_ARRAY_SCHEMA)?;
        let mut changes: Vec<i64> = faults.iter().flat_map(|f| [f.fault.start_ns, f.fault.end_ns]).collect();
        changes.sort_unstable();
        changes.dedup();
        Ok(ImuBag {
            dir,
            bag,
            imu,
            diagnostics,
            frame_id: frame_id.to_string(),
            imus: imus.to_vec(),
            faults,
            changes,
            next_change: 0,
            last_status: None,
            skipped: 0,
        })
    }

    /// Each IMU's status at `ns` (faults cover `[start, end)`), then the array model's
    /// when a window fell back.
    fn statuses(&self, ns: i64) -> Vec<DiagnosticStatus> {
        let active = |who: &str| -> Vec<&AxisFault> {
            self.faults
                .iter()
                .filter(|f| f.fault.gyro == who && f.fault.start_ns <= ns && ns < f.fault.end_ns)
                .collect()
        };
        let status = |name: String, hardware_id: &str, active: Vec<&AxisFault>| {
            let level = match active
                .iter()
                .map(|f| f.fault.score)
                .fold(None, |m: Option<f64>, s| Some(m.map_or(s, |m| m.max(s))))
            {
                None => DiagnosticStatus::OK,
                Some(s) if s >= 1.0 => DiagnosticStatus::ERROR,
                Some(_) => DiagnosticStatus::WARN,
            };
            let message = match active.is_empty() {
                true => "OK".to_string(),
                false => {
                    active.iter().map(|f| format!("axis {}: {}", f.axis, f.fault.kind)).collect::<Vec<_>>().join(", ")
                }
            };
            let values = ["x", "y", "z"]
                .iter()
                .map(|a| KeyValue {
                    key: format!("axis_{a}"),
                    value: active.iter().find(|f| f.axis == *a).map_or("ok".to_string(), |f| {
                        format!("{} (score {:.2}): {}", f.fault.kind, f.fault.score, f.fault.detail)
                    }),
                })
                .collect();
            DiagnosticStatus { level, name, message, hardware_id: hardware_id.to_string(), values }
        };
        let mut out: Vec<DiagnosticStatus> =
            self.imus.iter().map(|imu| status(format!("gyrofuse: {imu}"), imu, active(imu))).collect();
        if self.faults.iter().any(|f| f.fault.gyro == "*") {
            out.push(status("gyrofuse: fusion".into(), "", active("*")));
        }
        out
    }

    /// Sends the statuses at `ns` if they differ from the last ones sent.
    fn send_status(&mut self, ns: i64) -> IoResult<()> {
        let now = self.statuses(ns);
        if self.last_status.as_ref() == Some(&now) {
            return Ok(());
        }
        let stamp = self.stamp(ns)?;
        let msg = DiagnosticArray { header: Header { stamp, frame_id: self.frame_id.clone() }, status: now.clone() };
        self.bag.write(self.diagnostics, ns, &ros2::to_cdr(&msg))?;
        self.last_status = Some(now);
        Ok(())
    }

    fn stamp(&self, ns: i64) -> IoResult<Time> {
        Time::from_ns(ns).ok_or_else(|| {
            IoError::new(&self.dir, IoErrorKind::Invalid(format!("timestamp {ns} ns does not fit a ROS time")))
        })
    }

    /// Appends the rows at `micros` (µs since the epoch): rates (deg/s) and variances
    /// ((deg/s)^2) of the three body axes as the fused tables hold them (null where there
    /// is none), and the fused accelerations (m/s^2) with theirs (NaN where none).
    pub fn write(
        &mut self,
        micros: &[i64],
        rates: [&Float64Array; 3],
        variances: [&Float64Array; 3],
        acc: Option<&[(Vec<f64>, Vec<f64>); 3]>,
    ) -> IoResult<()> {
        let value = |a: &Float64Array, i: usize| if a.is_valid(i) { a.value(i) } else { f64::NAN };
        for (i, &us) in micros.iter().enumerate() {
            let ns = us * 1000;
            if self.last_status.is_none() {
                self.send_status(ns)?;
            }
            while self.next_change < self.changes.len() && self.changes[self.next_change] <= ns {
                let at = self.changes[self.next_change].max(micros[0] * 1000);
                self.send_status(at)?;
                self.next_change += 1;
            }
            let rate: [f64; 3] = std::array::from_fn(|a| value(rates[a], i));
            // (a ROS consumer takes a NaN for a measurement: a row without all three is left out)
            if rate.iter().any(|r| !r.is_finite()) {
                self.skipped += 1;
                continue;
            }
            let variance: [f64; 3] = std::array::from_fn(|a| value(variances[a], i));
            let mut msg = Imu::rates(self.stamp(ns)?, &self.frame_id, rate.map(f64::to_radians));
            // (deg/s)^2 to (rad/s)^2; an axis without a variance leaves the matrix unknown (0)
            if variance.iter().all(|v| v.is_finite()) {
                let k = (1f64).to_radians().powi(2);
                for a in 0..3 {
                    msg.angular_velocity_covariance[4 * a] = variance[a] * k;
                }
            }
            if let Some(acc) = acc {
                let (mean, var): ([f64; 3], [f64; 3]) =
                    (std::array::from_fn(|a| acc[a].0[i]), std::array::from_fn(|a| acc[a].1[i]));
                if mean.iter().all(|m| m.is_finite()) {
                    msg.linear_acceleration = Vector3 { x: mean[0], y: mean[1], z: mean[2] };
                    msg.linear_acceleration_covariance = [0.0; 9];
                    if var.iter().all(|v| v.is_finite()) {
                        for a in 0..3 {
                            msg.linear_acceleration_covariance[4 * a] = var[a];
                        }
                    }
                }
            }
            self.bag.write(self.imu, ns, &ros2::to_cdr(&msg))?;
        }
        Ok(())
    }

    /// Sends the statuses of the changes after the last row (faults that end with the
    /// recording) and writes the bag's metadata; returns the files written (`bag/...`).
    pub fn finish(mut self) -> IoResult<Vec<String>> {
        while self.next_change < self.changes.len() {
            if self.last_status.is_some() {
                self.send_status(self.changes[self.next_change])?;
            }
            self.next_change += 1;
        }
        self.bag.finish()
    }
}
