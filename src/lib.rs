//! gyrofuse: fuse an array of co-axial MEMS gyroscopes into one "virtual gyroscope".
//!
//! Data flow one way: source -> calibrate -> resample -> estimate -> fuse -> detect ->
//! sinks and report. This crate currently holds the estimation and fusion core:
//!
//! - [`model`]: GARCH, DCC, the ARCH-LM and Engle-Sheppard tests, Allan deviation;
//! - [`fusion`]: minimum-variance weights.
//!
//! See `METHOD.md` in the project's shared documents for the equations.

// Numerical code: `!(x > 0.0)` is the NaN-safe test we mean, and index loops over small
// matrices read like the formulas they implement.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod calibrate;
pub mod fusion;
pub mod ingest;
pub mod inspect;
pub mod io;
pub mod model;
pub mod output;
pub mod pipeline;
pub mod report;
pub mod resample;
pub mod run;
pub mod series;
pub mod simulate;
