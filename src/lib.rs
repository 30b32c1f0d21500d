//! gyrofuse: fuse an array of co-axial MEMS gyroscopes into one "virtual gyroscope".
//!
//! Data flow one way, one module per stage:
//!
//! ```text
//! io (source) -> calibrate -> resample -> detect (faults, exclusions)
//!             -> model (estimate) -> fusion (weights, rolling, baselines)
//!             -> report (tests, accuracy, figures, faults) -> output (tables, MCAP)
//! ```
//!
//! - [`io`]: Parquet, MCAP and CSV recordings, streamed; [`series`]: the in-memory types;
//!   [`decimate`]: long series cut into buckets (min, max, mean) for the figures;
//! - [`calibrate`], [`resample`], [`ingest`]: volts to rates, block averages, gap segments;
//! - [`detect`]: fault detection and isolation, the samples the fusion must leave out;
//! - [`model`]: GARCH, DCC, ARCH-LM, Engle-Sheppard, Allan deviation (no I/O, no threads);
//! - [`fusion`]: minimum-variance weights, the rolling estimation across cores, and the
//!   baseline methods (average, Kalman filters, static OLC, CCC) the report compares;
//! - [`report`], [`output`], [`run`]: the report (JSON, HTML, terminal), the result files,
//!   one whole job (its methods advanced block by block, see [`fusion::fuser`]; the
//!   report's long columns kept on disk by [`spill`]); [`noise`]: the Allan analysis on
//!   its own (`gyrofuse allan`);
//! - [`pipeline`]: the TOML configuration; [`simulate`]: the recording generator;
//!   [`archive`]: an archive's recordings as units of work (`gyrofuse plan`);
//!   [`allocator`]: the process's allocator settings.
//!
//! See `METHOD.md` in the project's shared documents for the equations.

// Numerical code: `!(x > 0.0)` is the NaN-safe test we mean, and index loops over small
// matrices read like the formulas they implement.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

/// The version of gyrofuse, as its outputs and manifests record it.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

pub mod allocator;
pub mod archive;
pub mod calibrate;
pub mod decimate;
pub mod detect;
pub mod fusion;
pub mod ingest;
pub mod inspect;
pub mod io;
pub mod model;
pub mod noise;
pub mod output;
pub mod pipeline;
pub mod report;
pub mod resample;
pub mod run;
pub mod series;
pub mod simulate;
pub mod spill;
