//! `report.json`: what a run found, in a stable, documented shape
//! (`schemas/report.schema.json`).
//!
//! - [`build`] assembles it from the model series and the fusion: ARCH-LM on every gyro,
//!   the first window's GARCH and DCC estimates with standard errors and the Engle-Sheppard
//!   test, accuracy figures when the true rate is known, and the faults;
//! - [`accuracy`] computes the paper's Table 3 figures.

pub mod accuracy;
mod build;
pub mod faults;

pub use build::{build, ReportInput};

use serde::Serialize;

/// Identifies the schema of the report; bumped on incompatible changes only.
pub const REPORT_SCHEMA: &str = "gyrofuse-report/1";

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Schema identifier.
    pub schema: &'static str,
    /// gyrofuse version that wrote it.
    pub gyrofuse_version: &'static str,
    /// The input recording.
    pub input: InputInfo,
    /// Gyro names, in column order.
    pub gyros: Vec<String>,
    /// Model rate, Hz.
    pub model_rate_hz: f64,
    /// Model-rate samples.
    pub samples: usize,
    /// Estimation windows.
    pub windows: usize,
    /// What became of the windows.
    pub window_summary: WindowSummary,
    /// Gap-free segments (model-sample index ranges and times).
    pub segments: Vec<SegmentInfo>,
    /// ARCH-LM test of every gyro on its whole demeaned series.
    pub arch_lm: Vec<ArchLmEntry>,
    /// Estimates of the first window (absent if no window could be fitted).
    pub first_window: Option<FirstWindow>,
    /// Accuracy figures per series (`gyro1`.., `average`, `dcc`) over the samples the fusion
    /// covers (absent when the true rate is unknown).
    pub accuracy: Option<accuracy::Accuracy>,
    /// Improvement factors of the fused output (METHOD.md section 7).
    pub improvement_factor: Option<accuracy::Improvement>,
    /// Faults found (this version: fit failures and excluded gyros).
    pub faults: Vec<faults::Fault>,
    /// Reader and resampler observations.
    pub notes: Vec<String>,
}

/// The input recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InputInfo {
    /// Path as given.
    pub path: String,
    /// File name.
    pub file_name: String,
    /// Format.
    pub format: String,
    /// Size, bytes.
    pub size_bytes: u64,
    /// Content hash, `xxh3-128:<hex>`.
    pub content_hash: String,
}

/// Window counts.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct WindowSummary {
    /// Windows whose estimates were used.
    pub fitted: usize,
    /// Windows that failed and carried the previous model on.
    pub fallback_previous: usize,
    /// Windows that failed with no previous model (simple average).
    pub fallback_average: usize,
    /// Samples per mode.
    pub samples_dcc: usize,
    /// Samples before the first window of their segment.
    pub samples_warmup: usize,
    /// Samples of failed windows.
    pub samples_fallback: usize,
}

/// One gap-free segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentInfo {
    /// First model sample.
    pub start: usize,
    /// One past the last.
    pub end: usize,
    /// Its first time (RFC 3339).
    pub start_time: String,
}

/// The ARCH-LM test of one gyro.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArchLmEntry {
    /// Gyro.
    pub gyro: String,
    /// Lags.
    pub lags: usize,
    /// LM statistic `T' R^2`.
    pub statistic: f64,
    /// Chi-square p-value.
    pub p_value: f64,
    /// Regression rows.
    pub nobs: usize,
}

/// GARCH parameters with the same keys as their standard errors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GarchValues {
    /// Mean, deg/s.
    pub mu: f64,
    /// Intercept, (deg/s)^2.
    pub omega: f64,
    /// ARCH coefficient (the first, for higher orders).
    pub alpha: f64,
    /// GARCH coefficient (the first).
    pub beta: f64,
}

/// One gyro's first-window fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GarchEntry {
    /// Gyro.
    pub gyro: String,
    /// Mean, deg/s.
    pub mu: f64,
    /// Intercept, (deg/s)^2.
    pub omega: f64,
    /// ARCH coefficient.
    pub alpha: f64,
    /// GARCH coefficient.
    pub beta: f64,
    /// Log-likelihood.
    pub loglik: f64,
    /// Robust (Bollerslev-Wooldridge) standard errors.
    pub se: Option<GarchValues>,
    /// Convergence status.
    pub status: &'static str,
}

/// DCC of the first window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DccEntry {
    /// News coefficient.
    pub a: f64,
    /// Decay coefficient.
    pub b: f64,
    /// Two-step standard error of `a`.
    pub se_a: Option<f64>,
    /// Two-step standard error of `b`.
    pub se_b: Option<f64>,
    /// Correlation log-likelihood.
    pub loglik: f64,
    /// Whether `b` is identified (`a > 0`).
    pub b_identified: bool,
}

/// The Engle-Sheppard test of the first window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EngleSheppardEntry {
    /// Chi-square statistic.
    pub statistic: f64,
    /// Degrees of freedom.
    pub df: usize,
    /// Lags.
    pub lags: usize,
    /// p-value.
    pub p_value: f64,
}

/// The first window's estimates (the paper's Tables 1-2 and Eq. 14).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FirstWindow {
    /// First model sample of the window.
    pub start: usize,
    /// One past the last.
    pub end: usize,
    /// Per gyro.
    pub garch: Vec<GarchEntry>,
    /// DCC (absent with fewer than two modelled gyros).
    pub dcc: Option<DccEntry>,
    /// Constant-correlation test.
    pub engle_sheppard: Option<EngleSheppardEntry>,
}
