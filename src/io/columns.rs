//! Which table columns are which gyro: the default naming convention, or an explicit map.
//!
//! Default (used when no pipeline maps the columns): a `timestamp` column, then per gyro
//! `<gyro>_v` (volts) or `<gyro>_rate` (deg/s), and optionally `<gyro>_temp_c` (deg C).
//! The same convention holds for Parquet and CSV, in reading and in writing.

use serde::{Deserialize, Serialize};

use super::error::{IoError, IoErrorKind, IoResult};
use crate::series::{GyroInfo, Layout, Quantity};

/// m/s^2 in one g (the CGPM's standard value).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Unit of a gyro (or accelerometer) column as stored in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChannelUnit {
    /// Volts (needs calibration).
    #[serde(rename = "V")]
    Volt,
    /// Degrees per second.
    #[serde(rename = "deg/s")]
    DegPerSec,
    /// Radians per second (converted to deg/s on reading).
    #[serde(rename = "rad/s")]
    RadPerSec,
    /// An accelerometer in m/s^2.
    #[serde(rename = "m/s^2")]
    MetersPerSec2,
    /// An accelerometer in standard gravities (converted to m/s^2 on reading).
    #[serde(rename = "g")]
    StandardGravity,
}

impl ChannelUnit {
    /// What the values become after reading.
    pub fn quantity(self) -> Quantity {
        match self {
            ChannelUnit::Volt => Quantity::Voltage,
            ChannelUnit::DegPerSec | ChannelUnit::RadPerSec => Quantity::Rate,
            ChannelUnit::MetersPerSec2 | ChannelUnit::StandardGravity => Quantity::Acceleration,
        }
    }

    /// Factor to the quantity's unit (rad/s -> deg/s).
    pub fn factor(self) -> f64 {
        match self {
            ChannelUnit::RadPerSec => 180.0 / std::f64::consts::PI,
            ChannelUnit::StandardGravity => STANDARD_GRAVITY,
            _ => 1.0,
        }
    }
}

/// One gyro's columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroColumns {
    /// Gyro name used everywhere downstream.
    pub name: String,
    /// Column with its output.
    pub column: String,
    /// Unit of that column.
    pub unit: ChannelUnit,
    /// Optional temperature column (deg C).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature: Option<String>,
}

/// The mapping from a table's columns to gyros.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnMap {
    /// Timestamp column.
    #[serde(default = "default_timestamp")]
    pub timestamp: String,
    /// Gyros in order.
    pub gyros: Vec<GyroColumns>,
}

fn default_timestamp() -> String {
    "timestamp".into()
}

impl ColumnMap {
    /// Applies the default naming convention to a table's column names.
    pub fn detect(columns: &[String]) -> Result<ColumnMap, String> {
        let has = |c: &str| columns.iter().any(|x| x == c);
        if !has("timestamp") {
            return Err(format!("no 'timestamp' column (columns: {})", columns.join(", ")));
        }
        let mut gyros: Vec<GyroColumns> = Vec::new();
        for c in columns {
            let (name, unit) = if let Some(n) = c.strip_suffix("_v") {
                (n, ChannelUnit::Volt)
            } else if let Some(n) = c.strip_suffix("_rate") {
                (n, ChannelUnit::DegPerSec)
            } else {
                continue;
            };
            if name.is_empty() {
                continue;
            }
            if let Some(prev) = gyros.iter().find(|g| g.name == name) {
                return Err(format!(
                    "gyro '{name}' has both '{}' and '{c}'; map the one to use in a pipeline's [input.columns]",
                    prev.column
                ));
            }
            // a channel's own temperature, else (a three-axis IMU's channel `<imu>_x`) its
            // IMU's one sensor, `<imu>_temp_c`
            let own = format!("{name}_temp_c");
            let imu = crate::series::imus::split_channel(name).map(|(imu, _)| format!("{imu}_temp_c"));
            let temperature = match has(&own) {
                true => Some(own),
                false => imu.filter(|t| has(t)),
            };
            gyros.push(GyroColumns { name: name.to_string(), column: c.clone(), unit, temperature });
        }
        if gyros.is_empty() {
            return Err(format!(
                "no gyro columns: expected '<gyro>_v' (volts) or '<gyro>_rate' (deg/s) next to 'timestamp' (columns: {})",
                columns.join(", ")
            ));
        }
        Ok(ColumnMap { timestamp: "timestamp".into(), gyros })
    }

    /// The map for a table with these column names: `explicit` if given, else the naming
    /// convention applied to the columns other than `not_gyros`; every mapped column must
    /// exist.
    pub fn resolve(
        explicit: Option<&ColumnMap>,
        not_gyros: &[String],
        columns: &[String],
        path: &std::path::Path,
    ) -> IoResult<ColumnMap> {
        let map = match explicit {
            Some(m) => m.clone(),
            None => {
                let candidates: Vec<String> = columns.iter().filter(|c| !not_gyros.contains(c)).cloned().collect();
                ColumnMap::detect(&candidates).map_err(|e| IoError::new(path, IoErrorKind::NoGyroData(e)))?
            }
        };
        if let Some(missing) = map.missing(columns) {
            return Err(IoError::new(
                path,
                IoErrorKind::Missing { what: "column", name: missing.to_string(), found: columns.join(", ") },
            ));
        }
        Ok(map)
    }

    /// Checks that every mapped column exists; returns the first missing one.
    pub fn missing<'a>(&'a self, columns: &[String]) -> Option<&'a str> {
        let has = |c: &str| columns.iter().any(|x| x == c);
        std::iter::once(self.timestamp.as_str())
            .chain(self.gyros.iter().flat_map(|g| std::iter::once(g.column.as_str()).chain(g.temperature.as_deref())))
            .find(|c| !has(c))
    }

    /// The layout the mapped columns give.
    pub fn layout(&self) -> Layout {
        Layout {
            gyros: self
                .gyros
                .iter()
                .map(|g| GyroInfo {
                    name: g.name.clone(),
                    quantity: g.unit.quantity(),
                    has_temperature: g.temperature.is_some(),
                })
                .collect(),
        }
    }

    /// The map without its accelerometers (entries in m/s^2 or g): the gyros.
    pub fn gyros(&self) -> ColumnMap {
        let gyros = self.gyros.iter().filter(|g| g.unit.quantity() != Quantity::Acceleration).cloned().collect();
        ColumnMap { timestamp: self.timestamp.clone(), gyros }
    }

    /// The map's accelerometers alone, if it lists any.
    pub fn accelerometers(&self) -> Option<ColumnMap> {
        let acc: Vec<GyroColumns> =
            self.gyros.iter().filter(|g| g.unit.quantity() == Quantity::Acceleration).cloned().collect();
        (!acc.is_empty()).then(|| ColumnMap { timestamp: self.timestamp.clone(), gyros: acc })
    }

    /// The default column names for writing `layout`.
    pub fn for_layout(layout: &Layout) -> ColumnMap {
        ColumnMap {
            timestamp: "timestamp".into(),
            gyros: layout
                .gyros
                .iter()
                .map(|g| GyroColumns {
                    name: g.name.clone(),
                    column: match g.quantity {
                        Quantity::Voltage => format!("{}_v", g.name),
                        Quantity::Rate => format!("{}_rate", g.name),
                        Quantity::Acceleration => format!("{}_acc", g.name),
                    },
                    unit: match g.quantity {
                        Quantity::Voltage => ChannelUnit::Volt,
                        Quantity::Rate => ChannelUnit::DegPerSec,
                        Quantity::Acceleration => ChannelUnit::MetersPerSec2,
                    },
                    temperature: g.has_temperature.then(|| format!("{}_temp_c", g.name)),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cols(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_three_axis_imu_shares_its_one_temperature() {
        let m = ColumnMap::detect(&cols(&["timestamp", "imu1_x_v", "imu1_y_v", "imu1_z_v", "imu1_temp_c"])).unwrap();
        assert!(m.gyros.iter().all(|g| g.temperature.as_deref() == Some("imu1_temp_c")), "{m:?}");
        // a channel's own temperature comes first; a co-axial gyro named like an IMU's axis
        // takes no other gyro's
        let m = ColumnMap::detect(&cols(&["timestamp", "a_x_v", "a_x_temp_c", "a_temp_c", "b_v"])).unwrap();
        assert_eq!(m.gyros[0].temperature.as_deref(), Some("a_x_temp_c"));
        assert_eq!(m.gyros[1].temperature, None);
    }

    #[test]
    fn detects_the_default_convention() {
        let m = ColumnMap::detect(&cols(&["timestamp", "gyro1_v", "gyro2_v", "gyro1_temp_c", "other"])).unwrap();
        assert_eq!(m.gyros.len(), 2);
        assert_eq!(m.gyros[0].temperature.as_deref(), Some("gyro1_temp_c"));
        assert_eq!(m.gyros[1].temperature, None);
        let m = ColumnMap::detect(&cols(&["timestamp", "a_rate"])).unwrap();
        assert_eq!(m.gyros[0].unit, ChannelUnit::DegPerSec);
        assert!(ColumnMap::detect(&cols(&["time", "a_rate"])).unwrap_err().contains("timestamp"));
        assert!(ColumnMap::detect(&cols(&["timestamp", "x"])).unwrap_err().contains("no gyro columns"));
        assert!(ColumnMap::detect(&cols(&["timestamp", "g_v", "g_rate"])).unwrap_err().contains("both"));
        let l = m.layout();
        assert_eq!(ColumnMap::for_layout(&l).gyros[0].column, "a_rate");
    }
}
