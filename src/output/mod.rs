//! The run's result files: Parquet tables ([`tables`]), the virtual IMU of a three-axis
//! recording ([`imu`]) and its ROS 2 bag ([`bag`]), and the MCAP file for Foxglove
//! ([`mcap_out`]). The table and
//! message schemas are files in `schemas/`.

pub mod bag;
pub mod imu;
pub mod mcap_out;
pub mod tables;
