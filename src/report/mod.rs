//! The report of a run: what it found, as data (`report.json`, schema
//! `schemas/report.schema.json`), as a page (`report.html`) and as a terminal summary.
//!
//! - [`digest`] keeps what the report needs of each block of every method's fusion as the
//!   run advances them;
//! - [`build`] assembles it from the model series and that digest:
//!   ARCH-LM on every gyro (Table 1), the first window's GARCH and DCC estimates with
//!   standard errors and their distribution over all windows (Table 2), the Engle-Sheppard
//!   test, accuracy figures of every gyro and method with the verdict (Table 3), Allan
//!   curves (Fig. 9), decimated series for the other figures, and the faults;
//! - [`accuracy`] computes the Table 3 figures and says which method wins each;
//! - [`distribution`] summarises the per-window estimates;
//! - [`figures`] decimates the series for drawing;
//! - [`html`] renders the page (inline SVG from `plot`), [`summary`] the terminal text.

pub mod accuracy;
mod build;
pub mod digest;
pub mod distribution;
pub mod faults;
pub mod figures;
pub mod html;
pub mod json;
mod plot;
pub mod recorded;
pub mod summary;

pub use build::{build, rolling_source, ReportInput};

use serde::{Deserialize, Serialize};

/// Identifies the schema of the report; bumped on incompatible changes only.
pub const REPORT_SCHEMA: &str = "gyrofuse-report/1";

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Schema identifier.
    pub schema: String,
    /// gyrofuse version that wrote it.
    pub gyrofuse_version: String,
    /// The input recording.
    pub input: InputInfo,
    /// Gyro names, in column order.
    pub gyros: Vec<String>,
    /// Model rate, Hz.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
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
    /// Accuracy figures per series (`gyro1`.., then every method: `average`, `dcc`, ...)
    /// over the compared samples (absent when the true rate is unknown).
    pub accuracy: Option<accuracy::Accuracy>,
    /// Improvement factors of the run's method (METHOD.md section 7).
    pub improvement_factor: Option<accuracy::Improvement>,
    /// Faults found (this version: fit failures and excluded gyros).
    pub faults: Vec<faults::Fault>,
    /// Reader and resampler observations.
    pub notes: Vec<String>,
    /// The run's method (its output is `fused.parquet`).
    #[serde(default)]
    pub method: String,
    /// Every compared method: what it is and its Table 3 row.
    #[serde(default)]
    pub methods: Vec<accuracy::MethodEntry>,
    /// The samples Table 3 and the Allan curves cover.
    #[serde(default)]
    pub compared: Option<accuracy::ComparedRows>,
    /// Which method wins each figure, from the numbers.
    #[serde(default)]
    pub verdict: Option<accuracy::Verdict>,
    /// Allan deviation curves and noise readings of every gyro and method (Fig. 9).
    #[serde(default)]
    pub allan: Vec<accuracy::AllanEntry>,
    /// Distribution of the per-window estimates (Table 2, all windows).
    #[serde(default)]
    pub window_estimates: Option<distribution::WindowEstimates>,
    /// What the calibration-span baselines used.
    #[serde(default)]
    pub baselines: Option<crate::fusion::baseline::BaselineParameters>,
    /// The conventions the figures follow, with their units.
    #[serde(default)]
    pub conventions: Conventions,
    /// Decimated series for the figures (Figs. 3-8).
    #[serde(default)]
    pub figures: Option<figures::FigureData>,
    /// What the fault detection did (absent when disabled).
    #[serde(default)]
    pub detection: Option<DetectionSummary>,
    /// Per gyro, how close the statistical fault tests came to an alarm (absent when they
    /// did not run).
    #[serde(default)]
    pub health: Option<Vec<GyroHealth>>,
}

/// How close one gyro came to an alarm of the statistical tests (`bias_drift`,
/// `noise_burst`, `excess_noise`): each test's largest statistic over the recording relative to the
/// threshold then in force, so that a gyro at 80 % of its alarm level shows before it
/// trips.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GyroHealth {
    /// The gyro.
    pub gyro: String,
    /// `bias_drift`'s largest statistic over its threshold (1: the alarm level; 0 where the
    /// test never ran).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub bias_drift: f64,
    /// When it was reached (RFC 3339).
    pub bias_drift_at: Option<String>,
    /// `noise_burst`'s.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub noise_burst: f64,
    /// When it was reached.
    pub noise_burst_at: Option<String>,
    /// `excess_noise`'s: how far the gyro's noise scale over its peers' median has gone
    /// from 1 towards `detect.peer_noise_ratio` (`(r - 1) / (limit - 1)`; 0 where the test
    /// never ran).
    #[serde(default, deserialize_with = "crate::report::json::nan_if_null")]
    pub excess_noise: f64,
    /// When it was reached.
    #[serde(default)]
    pub excess_noise_at: Option<String>,
    /// `ok` (below 0.8 of the alarm level), `near` (0.8 to 1) or `alarm` (reached it: a
    /// fault was raised, unless the gyro had another fault open then, or another gyro's
    /// larger statistic took the alarm).
    pub status: String,
}

impl GyroHealth {
    /// The status of a largest ratio `worst`.
    pub fn status_of(worst: f64) -> &'static str {
        if worst >= 1.0 {
            "alarm"
        } else if worst >= 0.8 {
            "near"
        } else {
            "ok"
        }
    }
}

/// The fault detection's settings and findings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionSummary {
    /// The false-alarm rate the thresholds are set for, per 24 h of the whole array.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub false_alarms_per_day: f64,
    /// The thresholds it implies.
    pub thresholds: crate::detect::Thresholds,
    /// Faults per kind.
    pub faults_by_kind: std::collections::BTreeMap<String, usize>,
    /// Per gyro: samples left out of the fusion.
    pub excluded_samples: std::collections::BTreeMap<String, usize>,
    /// Samples with fewer than three healthy gyros (drift and burst tests paused).
    pub degraded_samples: usize,
}

/// The conventions of the figures (stated in every report).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Conventions {
    /// Allan deviation.
    pub allan: String,
    /// ARW reading.
    pub arw: String,
    /// Bias instability reading.
    pub bias_instability: String,
    /// Rate random walk reading.
    pub rate_random_walk: String,
    /// Improvement factor.
    pub improvement_factor: String,
    /// Units of every figure.
    pub units: std::collections::BTreeMap<String, String>,
}

impl Default for Conventions {
    fn default() -> Self {
        let units = [
            ("mean", "deg/s"),
            ("std", "deg/s"),
            ("arw_deg_sqrt_h", "deg/sqrt(h)"),
            ("noise_density", "deg/s/sqrt(Hz)"),
            ("bias_instability_deg_h", "deg/h"),
            ("rrw_deg_h_sqrt_h", "deg/h/sqrt(h)"),
            ("adev", "deg/s"),
            ("tau", "s"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        Conventions {
            allan: "overlapping Allan deviation (IEEE Std 952-1997), octave cluster times, rate data".into(),
            arw: "-1/2-slope line fitted through tau = 1, 2, 4 s, read at tau = 1 s (x60 for deg/sqrt(h)); \
                  the same number in deg/s/sqrt(Hz) is the noise density"
                .into(),
            bias_instability: "minimum of the Allan deviation / 0.664".into(),
            rate_random_walk: "+1/2-slope line fitted beyond the minimum, read at tau = 3 s".into(),
            improvement_factor: "IF = (mean over the gyros of |figure|) / |method's figure|".into(),
            units,
        }
    }
}

/// A recorded true rate, at every model sample of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Where it comes from, as the report says it.
    pub describes: String,
    /// deg/s per model sample; NaN where the reference has none.
    pub rate: Vec<f64>,
}

/// The input recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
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
    /// The weights' stability: samples of the model where one gyro held more than 0.9 of
    /// the weight (a share of `samples_dcc` near 0 is what a healthy array gives).
    #[serde(default)]
    pub samples_dominated: usize,
}

/// One gap-free segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentInfo {
    /// First model sample.
    pub start: usize,
    /// One past the last.
    pub end: usize,
    /// Its first time (RFC 3339).
    pub start_time: String,
}

/// The ARCH-LM test of one gyro.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArchLmEntry {
    /// Gyro.
    pub gyro: String,
    /// Lags.
    pub lags: usize,
    /// LM statistic `T' R^2`.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub statistic: f64,
    /// Chi-square p-value.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub p_value: f64,
    /// Regression rows.
    pub nobs: usize,
}

/// GARCH parameters with the same keys as their standard errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GarchValues {
    /// Mean, deg/s.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub mu: f64,
    /// Intercept, (deg/s)^2.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub omega: f64,
    /// ARCH coefficient (the first, for higher orders).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub alpha: f64,
    /// GARCH coefficient (the first).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub beta: f64,
}

impl GarchValues {
    /// The first ARCH and GARCH coefficients of `p` (and its mean and intercept).
    pub fn of(p: &crate::model::garch::GarchParams) -> Self {
        GarchValues { mu: p.mu, omega: p.omega, alpha: p.alpha[0], beta: p.beta.first().copied().unwrap_or(0.0) }
    }
}

/// One gyro's first-window fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GarchEntry {
    /// Gyro.
    pub gyro: String,
    /// The estimates (`mu`, `omega`, `alpha`, `beta` at the entry's top level).
    #[serde(flatten)]
    pub params: GarchValues,
    /// Log-likelihood.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub loglik: f64,
    /// Robust (Bollerslev-Wooldridge) standard errors.
    pub se: Option<GarchValues>,
    /// Convergence status.
    pub status: String,
}

/// DCC of the first window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DccEntry {
    /// News coefficient.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub a: f64,
    /// Decay coefficient.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub b: f64,
    /// Two-step standard error of `a`.
    pub se_a: Option<f64>,
    /// Two-step standard error of `b`.
    pub se_b: Option<f64>,
    /// Correlation log-likelihood.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub loglik: f64,
    /// Whether `b` is identified (`a > 0`).
    pub b_identified: bool,
}

/// The Engle-Sheppard test of the first window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EngleSheppardEntry {
    /// Chi-square statistic.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub statistic: f64,
    /// Degrees of freedom.
    pub df: usize,
    /// Lags.
    pub lags: usize,
    /// p-value.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub p_value: f64,
}

/// The first window's estimates (the paper's Tables 1-2 and Eq. 14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
