//! The IMUs of a three-axis recording: its channels named `<imu>_x`, `<imu>_y`, `<imu>_z`
//! grouped per IMU (the readers name them so, and writers lay them out so).

use super::{GyroInfo, Layout, Quantity};
use crate::io::ros2::Axis;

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

    /// Per IMU, the layout positions of its x, y and z channels.
    pub fn channels(&self) -> &[[usize; 3]] {
        &self.channels
    }

    /// The recording's layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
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
