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
    /// Per IMU, those of its accelerometers ([`Quantity::Acceleration`] channels) if any.
    accelerometers: Vec<Option<[usize; 3]>>,
    /// The recording's layout.
    layout: Layout,
}

impl ImuArray {
    /// The IMUs of `layout` if it is a three-axis array: its gyro channels are named
    /// `<imu>_x`, `<imu>_y`, `<imu>_z` and some IMU has more than one of them. `Ok(None)`
    /// for a co-axial array (one channel per gyro, whatever its name); an error naming the
    /// IMU when one lacks an axis the others have. Accelerometer channels
    /// ([`Quantity::Acceleration`], named the same way) are attached to their IMUs.
    pub fn of(layout: &Layout) -> Result<Option<ImuArray>, String> {
        let Some((imus, channels)) = group(layout, |q| q != Quantity::Acceleration, "axis")? else {
            return Ok(None);
        };
        let mut accelerometers = vec![None; imus.len()];
        if let Some((acc_imus, acc)) = group(layout, |q| q == Quantity::Acceleration, "accelerometer")? {
            for (imu, c) in acc_imus.iter().zip(acc) {
                let i = imus
                    .iter()
                    .position(|n| n == imu)
                    .ok_or_else(|| format!("accelerometers of '{imu}', which has no gyros"))?;
                accelerometers[i] = Some(c);
            }
        }
        Ok(Some(ImuArray { imus, channels, accelerometers, layout: layout.clone() }))
    }

    /// The accelerometers of `layout` as an array of their own (its channels those of
    /// [`Quantity::Acceleration`]), to be turned into the body frame like gyros.
    pub fn of_accelerometers(layout: &Layout) -> Result<Option<ImuArray>, String> {
        let Some((imus, channels)) = group(layout, |q| q == Quantity::Acceleration, "accelerometer")? else {
            return Ok(None);
        };
        let accelerometers = vec![None; imus.len()];
        Ok(Some(ImuArray { imus, channels, accelerometers, layout: layout.clone() }))
    }

    /// The layout of one body axis: a rate gyro per IMU, named after it, with the
    /// temperature of its x channel when it has one (for an array of accelerometers,
    /// [`ImuArray::of_accelerometers`], the "rates" are its m/s^2, resampled alike).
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

    /// Per IMU, the layout positions of its x, y and z accelerometers, if it has them
    /// (channels of [`Quantity::Acceleration`]).
    pub fn accelerometers(&self) -> Vec<Option<[usize; 3]>> {
        self.accelerometers.clone()
    }

    /// The recording's layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
}

/// The IMU and axis of a three-axis channel's name `<imu>_x`, `<imu>_y`, `<imu>_z`.
pub fn split_channel(name: &str) -> Option<(&str, Axis)> {
    let (imu, axis) = name.rsplit_once('_')?;
    let axis = Axis::ALL.into_iter().find(|a| a.name() == axis)?;
    (!imu.is_empty()).then_some((imu, axis))
}

/// The channels of `layout` whose quantity `wanted` takes, grouped per IMU by their names
/// `<imu>_x`, `<imu>_y`, `<imu>_z`: the IMUs in the order of their first channel and the
/// positions of each one's three; `None` when a channel is outside the naming or no IMU
/// has more than one (a co-axial array); an error when an IMU lacks one (`what`: "axis").
#[allow(clippy::type_complexity)]
fn group(
    layout: &Layout,
    wanted: impl Fn(Quantity) -> bool,
    what: &str,
) -> Result<Option<(Vec<String>, Vec<[usize; 3]>)>, String> {
    let split = |name: &str| split_channel(name).map(|(imu, axis)| (imu.to_string(), axis));
    let mut imus: Vec<String> = Vec::new();
    let mut channels: Vec<[Option<usize>; 3]> = Vec::new();
    for (k, g) in layout.gyros.iter().enumerate().filter(|(_, g)| wanted(g.quantity)) {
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
                    "IMU '{imu}' has no {} {what} (a three-axis array needs '{imu}_x', '{imu}_y' and '{imu}_z'; \
                     IMUs: {})",
                    missing.join(" or "),
                    imus.join(", ")
                ));
            }
        }
    }
    Ok(Some((imus, complete)))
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
