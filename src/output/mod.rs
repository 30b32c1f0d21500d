//! The run's result files: Parquet tables ([`tables`]) and the MCAP file for Foxglove
//! ([`mcap_out`]). The table and message schemas are files in `schemas/`.

pub mod mcap_out;
pub mod tables;
