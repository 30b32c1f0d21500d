//! The statistics core: estimators and tests on in-memory series, no I/O, no threads.
//!
//! - [`mean`], [`garch`]: univariate GARCH(p, q) by Gaussian QML (spec, fit, filter);
//! - [`dcc`]: DCC(1,1) correlation, stage 2 of the two-step estimator, its filter and
//!   the Engle-Sheppard two-step standard errors;
//! - [`arch_lm`], [`engle_sheppard`]: the ARCH-LM and constant-correlation tests;
//! - [`allan`]: overlapping Allan deviation and the figures read off it;
//! - [`optimize`]: the constrained Newton optimiser behind the estimators.
//!
//! Everything here is deterministic and single-threaded: parallelism lives in the callers.

pub mod allan;
pub mod arch_lm;
pub mod dcc;
pub mod engle_sheppard;
pub mod error;
pub mod garch;
mod lanes;
pub(crate) mod linalg;
pub mod mean;
mod ols;
pub mod optimize;
pub mod pvalue;

pub use error::ModelError;
