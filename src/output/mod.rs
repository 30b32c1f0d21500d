//! The run's result files: Parquet tables ([`tables`]), the virtual IMU of a three-axis
//! recording ([`imu`]) and the MCAP file for Foxglove ([`mcap_out`]). The table and
//! message schemas are files in `schemas/`.

pub mod imu;
pub mod mcap_out;
pub mod tables;
