//! Fusion: turning per-step covariance forecasts into weights for the virtual gyro.
//!
//! - [`weights`]: the minimum-variance quadratic program (METHOD.md section 5);
//! - [`errors`]: what the models describe, outputs or errors against the array's consensus;
//! - [`rolling`]: the rolling-window estimation and the causal fusion (section 6);
//! - [`baseline`]: the methods the report compares it with;
//! - [`fuser`]: every method advanced over a series block by block;
//! - [`accelerometers`]: a three-axis array's accelerometers, averaged per body axis.

pub mod accelerometers;
pub mod baseline;
pub mod errors;
pub mod fuser;
pub mod level;
pub mod method;
pub mod rolling;
pub mod weights;
