//! The baseline fusion methods the report compares the DCC fusion with (see
//! [`crate::fusion::method`] for what each assumes).
//!
//! - [`average`]: the simple mean;
//! - [`span`]: the calibration span and the noise figures the other baselines take from
//!   its Allan analysis;
//! - [`kalman`]: the Kalman filters with a random-walk or Gauss-Markov true rate;
//! - [`static_olc`]: the fixed optimal linear combination.
//!
//! The calibration-span baselines output the simple average (mode `warmup`) until the span
//! has ended, like the rolling methods before their first window: no sample is fused with
//! parameters estimated from later samples.

pub mod average;
pub mod kalman;
pub mod span;
pub mod static_olc;

use serde::{Deserialize, Serialize};

use crate::fusion::errors::ErrorModel;
use crate::fusion::fuser::{fuse_whole, Fuser};
use crate::fusion::method::Method;
use crate::fusion::rolling::{Fusion, Keep};
use crate::series::ModelSeries;
pub use span::{CalibrationSpan, GyroNoise};

/// Settings of the baselines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineOptions {
    /// Length of the calibration span, model samples (the first samples of the first
    /// segment at least this long).
    pub calibration_span: usize,
    /// `kalman_rw`: random-walk intensity of the true rate, deg/s/sqrt(s) (how fast the
    /// rate the filter must follow may change).
    pub kalman_rate_noise: f64,
    /// `kalman_markov`: standard deviation of the Gauss-Markov true rate, deg/s.
    pub kalman_rate_sd: f64,
    /// `kalman_markov`: its correlation time, s.
    pub kalman_rate_correlation_s: f64,
}

impl Default for BaselineOptions {
    fn default() -> Self {
        BaselineOptions {
            calibration_span: 360,
            kalman_rate_noise: 0.1,
            kalman_rate_sd: 1.0,
            kalman_rate_correlation_s: 10.0,
        }
    }
}

/// What a baseline used, for the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineParameters {
    /// The calibration span (absent: no segment was long enough).
    pub span: Option<CalibrationSpan>,
    /// Noise figures of every gyro over the span.
    pub gyros: Vec<GyroNoise>,
    /// The fixed weights of `static_olc`, one per gyro (0 for gyros left out).
    pub olc_weights: Option<Vec<f64>>,
    /// The settings, with the Kalman rate model raised to the span's motion under
    /// consensus errors.
    pub options: BaselineOptions,
    /// What the span's figures describe: the outputs (the span at rest, or outputs asked
    /// for), or the errors against the array's consensus (consensus errors and a moving span).
    #[serde(default = "outputs_model")]
    pub errors: ErrorModel,
}

/// Reports written before the error model was recorded described the outputs.
fn outputs_model() -> ErrorModel {
    ErrorModel::Outputs
}

/// A baseline's output and what to tell the reader about it.
#[derive(Debug, Clone)]
pub struct BaselineRun {
    /// The fused series.
    pub fusion: Fusion,
    /// Observations (fallbacks, gyros left out).
    pub notes: Vec<String>,
}

/// Runs one of the non-rolling methods (`average`, `kalman_rw`, `kalman_markov`,
/// `static_olc`) over `series`, with the span and noise figures of `params`.
///
/// # Panics
/// If `method` is a rolling method (those run through [`crate::fusion::rolling`]).
pub fn run(method: Method, series: &ModelSeries, params: &BaselineParameters) -> BaselineRun {
    run_keeping(method, series, params, Keep::All)
}

/// [`run`], keeping what `keep` says.
///
/// # Panics
/// If `method` is a rolling method.
pub fn run_keeping(method: Method, series: &ModelSeries, params: &BaselineParameters, keep: Keep) -> BaselineRun {
    let (fusion, notes) = fuse_whole(fuser(method, series, params, keep), series);
    BaselineRun { fusion, notes }
}

/// The [`Fuser`] of a non-rolling method over `series` (block by block; [`run_keeping`]
/// runs it over the whole series).
///
/// # Panics
/// If `method` is a rolling method.
pub fn fuser(method: Method, series: &ModelSeries, params: &BaselineParameters, keep: Keep) -> Box<dyn Fuser + Send> {
    match method {
        Method::Average => Box::new(average::AverageFuser::new(series.gyros.len(), keep)),
        Method::KalmanRw | Method::KalmanMarkov => Box::new(kalman::KalmanFuser::new(method, series, params, keep)),
        Method::StaticOlc => Box::new(static_olc::StaticOlcFuser::new(series, params, keep)),
        Method::Ccc | Method::Dcc => panic!("{method} is a rolling method"),
    }
}

impl BaselineParameters {
    /// No span: for a run that computes no method using one ([`Method::uses_span`]).
    pub fn without_span(options: &BaselineOptions) -> Self {
        BaselineParameters {
            span: None,
            gyros: Vec::new(),
            olc_weights: None,
            options: options.clone(),
            errors: ErrorModel::default(),
        }
    }
}

/// The span and noise figures every calibration-span baseline uses: of the outputs, as
/// published (right at rest), or under consensus `errors` and a span that moves, of the
/// gyros' errors against the array's consensus (docs/errors.md: the noise figures from the
/// differences between gyros, the covariance identified by the tilt, the Kalman rate model
/// no slower than the span's consensus moves).
pub fn parameters(series: &ModelSeries, options: &BaselineOptions, errors: ErrorModel) -> BaselineParameters {
    parameters_within(series, series.len(), true, options, errors).expect("a whole series decides")
}

/// [`parameters`] of a series still being read, of which only the first `rows` rows are
/// final (all, and the series is whole, when `complete`): `None` while those rows cannot
/// decide the calibration span yet (no segment is long enough so far, and the series may
/// still grow one).
pub fn parameters_within(
    series: &ModelSeries,
    rows: usize,
    complete: bool,
    options: &BaselineOptions,
    errors: ErrorModel,
) -> Option<BaselineParameters> {
    let span = CalibrationSpan::find_within(series, rows, options.calibration_span);
    if span.is_none() && !complete {
        return None;
    }
    // the published figures of the outputs where the span is at rest (they are the errors'
    // there, common mode included); the errors' where it moves
    let errors = match (&span, errors) {
        (Some(s), ErrorModel::Consensus) => {
            let present: Vec<usize> = (0..series.gyros.len()).collect();
            if s.moves(series, &present) {
                ErrorModel::Consensus
            } else {
                ErrorModel::Outputs
            }
        }
        _ => ErrorModel::Outputs,
    };
    let gyros = span.as_ref().map(|s| s.noise(series, errors)).unwrap_or_default();
    let olc_weights = span.as_ref().and_then(|s| static_olc::weights(series, s, &gyros, errors).ok());
    let mut options = options.clone();
    if let (Some(s), ErrorModel::Consensus) = (&span, errors) {
        s.raise_rate_model(series, &mut options);
    }
    Some(BaselineParameters { span, gyros, olc_weights, options, errors })
}
