//! Where each IMU of a three-axis array points: its rotation from the sensor frame to the
//! body frame, `body = R * sensor`, given in the calibration file as
//!
//! ```toml
//! [imus.imu2]
//! rotation = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
//! # or: quaternion = [0.7071068, 0.0, 0.0, 0.7071068]   # w, x, y, z (Hamilton)
//! ```
//!
//! The mounting belongs with the calibration: a sensor's volts become its rates, then its
//! rates are turned into the body frame, before anything is estimated.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::CalibrationError;

/// How far from orthonormal (each entry of `R'R - I`, and `det R - 1`) a given rotation
/// may be: the digits people copy from a CAD model or a `tf2` echo.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// One IMU's mounting as the calibration file gives it: a rotation matrix or a unit
/// quaternion, one of them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ImuMounting {
    /// Rows of `R` (sensor to body: `body = R * sensor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[[f64; 3]; 3]>,
    /// The same rotation as `[w, x, y, z]` (Hamilton convention, as ROS and Eigen).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<[f64; 4]>,
}

/// A checked rotation from an IMU's sensor frame to the body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation(Matrix3<f64>);

impl Rotation {
    /// No rotation: the IMU is aligned with the body.
    pub fn identity() -> Self {
        Rotation(Matrix3::identity())
    }

    /// `R * v`.
    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        let b = self.0 * Vector3::from(v);
        [b.x, b.y, b.z]
    }

    /// The inverse (body to sensor frame).
    pub fn inverse(&self) -> Self {
        Rotation(self.0.transpose())
    }

    /// Body axis `axis` (0, 1, 2) of the sensor-frame sample `v`: row `axis` of `R` times
    /// `v`, a channel with no part in the axis (a zero coefficient) left out, so that a
    /// missing y sample does not blank x under an identity mounting. The one arithmetic of
    /// the readers and the simulator, so that a simulated body frame is the one read back.
    pub fn body_axis(&self, axis: usize, v: [f64; 3]) -> f64 {
        let r = &self.0;
        let term = |c: f64, v: f64| if c == 0.0 { 0.0 } else { c * v };
        term(r[(axis, 0)], v[0]) + term(r[(axis, 1)], v[1]) + term(r[(axis, 2)], v[2])
    }

    /// The rows of the matrix.
    pub fn rows(&self) -> [[f64; 3]; 3] {
        let m = &self.0;
        [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]]
    }

    /// A rotation from its rows, checked ([`ROTATION_TOLERANCE`]); `imu` names it in errors.
    pub fn from_rows(rows: [[f64; 3]; 3], imu: &str) -> Result<Self, CalibrationError> {
        let m = Matrix3::from_row_slice(&rows.concat());
        let bad = |detail: String| CalibrationError::Mounting { imu: imu.to_string(), detail };
        if m.iter().any(|v| !v.is_finite()) {
            return Err(bad("the rotation has a value that is not a number".into()));
        }
        let off = (m.transpose() * m - Matrix3::identity()).abs().max();
        if off > ROTATION_TOLERANCE {
            return Err(bad(format!(
                "rotation is not a rotation: its rows are not orthonormal (R'R differs from the identity by {off:.3e}, \
                 more than {ROTATION_TOLERANCE:e}); give the sensor-to-body matrix (body = R * sensor) with enough digits"
            )));
        }
        let det = m.determinant();
        if (det - 1.0).abs() > ROTATION_TOLERANCE {
            return Err(bad(format!(
                "rotation has determinant {det:.6}, not 1: a reflection (an axis flipped) is not a mounting; check the \
                 signs"
            )));
        }
        Ok(Rotation(m))
    }

    /// A rotation from a unit quaternion `[w, x, y, z]`, checked.
    pub fn from_quaternion(q: [f64; 4], imu: &str) -> Result<Self, CalibrationError> {
        let bad = |detail: String| CalibrationError::Mounting { imu: imu.to_string(), detail };
        let [w, x, y, z] = q;
        let norm = (w * w + x * x + y * y + z * z).sqrt();
        if !((norm - 1.0).abs() <= ROTATION_TOLERANCE) {
            return Err(bad(format!(
                "quaternion [w, x, y, z] has norm {norm:.9}, not 1 (within {ROTATION_TOLERANCE:e})"
            )));
        }
        let r = UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)).to_rotation_matrix();
        Ok(Rotation(*r.matrix()))
    }
}

impl ImuMounting {
    /// The rotation it gives, checked; `imu` names it in errors.
    pub fn rotation(&self, imu: &str) -> Result<Rotation, CalibrationError> {
        match (&self.rotation, &self.quaternion) {
            (Some(r), None) => Rotation::from_rows(*r, imu),
            (None, Some(q)) => Rotation::from_quaternion(*q, imu),
            (Some(_), Some(_)) => Err(CalibrationError::Mounting {
                imu: imu.to_string(),
                detail: "both rotation and quaternion are given; keep one".into(),
            }),
            (None, None) => Err(CalibrationError::Mounting {
                imu: imu.to_string(),
                detail: "give its rotation = [[..], [..], [..]] or quaternion = [w, x, y, z]".into(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrices_and_quaternions_agree_and_non_rotations_are_refused() {
        // 90 degrees about z: body x is sensor -y
        let r = Rotation::from_rows([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], "a").unwrap();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let q = Rotation::from_quaternion([h, 0.0, 0.0, h], "a").unwrap();
        let (a, b) = (r.apply([1.0, 2.0, 3.0]), q.apply([1.0, 2.0, 3.0]));
        assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-12), "{a:?} {b:?}");
        assert_eq!(a, [-2.0, 1.0, 3.0]);
        let back = r.inverse().apply(a);
        assert!(back.iter().zip([1.0, 2.0, 3.0]).all(|(x, y)| (x - y).abs() < 1e-12));
        let e = Rotation::from_rows([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.001]], "imu3").unwrap_err();
        assert!(e.to_string().contains("imus.imu3") && e.to_string().contains("orthonormal"), "{e}");
        let e = Rotation::from_rows([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]], "imu3").unwrap_err();
        assert!(e.to_string().contains("reflection"), "{e}");
        assert!(Rotation::from_quaternion([1.0, 0.1, 0.0, 0.0], "q").is_err());
        let both = ImuMounting { rotation: Some(r.rows()), quaternion: Some([1.0, 0.0, 0.0, 0.0]) };
        assert!(both.rotation("b").unwrap_err().to_string().contains("keep one"));
    }
}
