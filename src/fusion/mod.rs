//! Fusion: turning per-step covariance forecasts into weights for the virtual gyro.
//!
//! - [`weights`]: the minimum-variance quadratic program (METHOD.md section 5).

pub mod weights;
