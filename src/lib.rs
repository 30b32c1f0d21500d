//! gyrofuse: fuse an array of co-axial MEMS gyroscopes into one "virtual gyroscope".
//!
//! Data flow one way: source -> calibrate -> resample -> estimate -> fuse -> detect ->
//! sinks and report. This crate currently holds the estimation and fusion core:
//!
//! - [`model`]: GARCH, DCC, the ARCH-LM and Engle-Sheppard tests, Allan deviation;
//! - [`fusion`]: minimum-variance weights.
//!
//! See `METHOD.md` in the project's shared documents for the equations.

pub mod fusion;
pub mod model;
