//! The pipeline configuration (TOML): reading, resampling, the model, the rolling window,
//! the weights and the report.
//!
//! Every section and key is optional and has the default of `pipelines/paper.toml` (which
//! lists them all with comments); unknown keys and bad values are errors that name the key.
//!
//! ```toml
//! [input]
//! calibration = "calibration.toml"   # relative to the pipeline file
//! sort = false                       # sort and deduplicate timestamps instead of refusing
//! [input.columns]                    # Parquet / CSV column map (default: naming convention)
//! timestamp = "timestamp"
//! gyros = [{ name = "gyro1", column = "rate_x", unit = "rad/s" }]
//! [input.mcap]
//! topics = ["/imu_a/imu", "/imu_b/imu"]
//! axis = "z"
//! align_tolerance_ns = 1000000      # default: learned, just under the message interval
//!
//! [resample]
//! model_rate_hz = 1.0
//! gap_factor = 1.5
//! min_fill = 0.5
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::detect::DetectOptions;
use crate::fusion::baseline::BaselineOptions;
use crate::fusion::errors::ErrorModel;
use crate::fusion::method::Method;
use crate::fusion::rolling::{Correlation, RollingOptions};
use crate::io::columns::ColumnMap;
use crate::io::{McapOptions, ReadOptions};
use crate::model::dcc::{DccSpec, DccStartup, QbarEstimator};
use crate::model::garch::GarchSpec;
use crate::model::mean::MeanModel;
use crate::resample::ResampleOptions;

/// A pipeline that cannot be used.
#[derive(Debug, Error)]
#[error("{}: {detail}", path.display())]
pub struct PipelineError {
    /// The pipeline file (or `<embedded>`).
    pub path: PathBuf,
    /// What is wrong, naming the key.
    pub detail: String,
}

/// How to read recordings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct InputConfig {
    /// Calibration file (TOML), relative paths taken from the pipeline's folder.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<PathBuf>,
    /// Sort and deduplicate timestamps instead of refusing unsorted input.
    pub sort: bool,
    /// Explicit column map for Parquet and CSV.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub columns: Option<ColumnMap>,
    /// MCAP options.
    pub mcap: McapOptions,
}

/// Resampling to the model rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResampleConfig {
    /// Model rate, Hz.
    pub model_rate_hz: f64,
    /// A step longer than this many input periods is a gap.
    pub gap_factor: f64,
    /// Fraction of a block's samples needed for a valid block average.
    pub min_fill: f64,
}

impl Default for ResampleConfig {
    fn default() -> Self {
        let d = ResampleOptions::default();
        ResampleConfig { model_rate_hz: d.model_rate_hz, gap_factor: d.gap_factor, min_fill: d.min_fill }
    }
}

/// The statistical model of each window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// What the models describe: `consensus` (each gyro's error against the array's
    /// median, right whether the array moves or not) or `outputs` (the paper: static only).
    pub errors: ErrorModel,
    /// Mean model of every gyro.
    pub mean: MeanModel,
    /// GARCH order (number of betas).
    pub garch_p: usize,
    /// ARCH order (number of alphas).
    pub garch_q: usize,
    /// DCC `Qbar` estimator.
    pub qbar: QbarEstimator,
    /// DCC start-up.
    pub dcc_startup: DccStartup,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            errors: ErrorModel::default(),
            mean: MeanModel::Constant,
            garch_p: 1,
            garch_q: 1,
            qbar: QbarEstimator::CovDdof1,
            dcc_startup: DccStartup::Qbar,
        }
    }
}

impl ModelConfig {
    /// The GARCH specification.
    pub fn garch_spec(&self) -> GarchSpec {
        GarchSpec { mean: self.mean, p: self.garch_p, q: self.garch_q }
    }

    /// The DCC specification.
    pub fn dcc_spec(&self) -> DccSpec {
        DccSpec { qbar: self.qbar, startup: self.dcc_startup }
    }
}

/// The rolling window (METHOD.md section 6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RollingConfig {
    /// Estimation window, model samples.
    pub window: usize,
    /// Samples between re-estimations.
    pub step: usize,
    /// Windows per parallel shard (a fixed setting, so results do not depend on threads).
    pub shard_windows: usize,
}

impl Default for RollingConfig {
    fn default() -> Self {
        RollingConfig { window: 360, step: 30, shard_windows: 12 }
    }
}

/// The weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FusionConfig {
    /// The method whose output the run writes (`fused.parquet`, the MCAP topics).
    pub method: Method,
    /// Largest weight of any one gyro (1: only the sum-to-one and sign constraints).
    pub max_weight: f64,
    /// Also apply the weights to the input-rate stream (`fused_input_rate.parquet`).
    pub input_rate_output: bool,
    /// The rolling methods weigh each gyro's output less its relative bias (its window's
    /// mean deviation from the others'), so that moving weights do not turn the gyros'
    /// different biases into noise (false: the paper's `sum w_i y_i`; see
    /// [`crate::fusion::rolling::RollingOptions::remove_relative_biases`]).
    pub remove_relative_biases: bool,
    /// How a three-axis array's accelerometers are fused per body axis: the simple average
    /// (co-located IMUs, no model to fit), or any of the gyros' methods, fitted to the
    /// accelerometers' own errors. (Left out of the written pipeline at its default, so that
    /// the outputs of co-axial runs stay as they were.)
    #[serde(skip_serializing_if = "is_average")]
    pub accelerometers: Method,
}

fn is_average(m: &Method) -> bool {
    *m == Method::Average
}

impl Default for FusionConfig {
    fn default() -> Self {
        FusionConfig {
            method: Method::Dcc,
            max_weight: 1.0,
            input_rate_output: false,
            remove_relative_biases: true,
            accelerometers: Method::Average,
        }
    }
}

/// What is known of the true rate (accuracy figures need a known truth).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Truth {
    /// Static when the simple average's mean is under 1 deg/s and its spread under 1 deg/s,
    /// and it varies at most [`crate::fusion::errors::MOTION_RATIO`] times as much as the
    /// gyros' differences explain (a moving array is never taken for a static one).
    #[default]
    Auto,
    /// The recording is static.
    Static,
    /// The true rate is unknown: no accuracy figures.
    Unknown,
    /// The true rate is recorded: [`ReportConfig::reference`] says where (a moving
    /// recording's accuracy can only be measured so).
    Reference,
}

/// Where a recorded true rate is: a column of the recording itself (a rate table's
/// commanded rate logged beside the gyros), or of a second recording (a reference IMU's
/// log, or `gyrofuse simulate --reference`), averaged to the model rate like the gyros and
/// matched to them by time.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceRate {
    /// The column holding it, deg/s. Optional for a second recording with exactly one
    /// `<name>_rate` column (what `simulate --reference` writes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub column: Option<String>,
    /// A second recording (Parquet or CSV) holding it; a relative path is taken from the
    /// pipeline file's folder. Absent: the column is in the recording being fused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<PathBuf>,
}

impl ReferenceRate {
    /// Parses the command line's `--truth` value when it is not a keyword: `PATH#COLUMN`,
    /// a `PATH` that exists or names a recording by its extension (a second recording),
    /// else a column of the recording.
    pub fn parse_arg(value: &str) -> ReferenceRate {
        if let Some((path, column)) = value.rsplit_once('#') {
            return ReferenceRate {
                column: (!column.is_empty()).then(|| column.to_string()),
                recording: Some(PathBuf::from(path)),
            };
        }
        if Path::new(value).exists() || crate::io::Format::from_path(Path::new(value)).is_some() {
            return ReferenceRate { column: None, recording: Some(PathBuf::from(value)) };
        }
        ReferenceRate { column: Some(value.to_string()), recording: None }
    }

    /// The column of the fused recording that holds the true rate (so it is not a gyro).
    pub fn own_column(&self) -> Option<&str> {
        self.column.as_deref().filter(|_| self.recording.is_none())
    }

    /// How the report names it.
    pub fn describe(&self) -> String {
        match (&self.recording, &self.column) {
            (Some(r), Some(c)) => format!("column '{c}' of {}", r.display()),
            (Some(r), None) => format!("the rate of {}", r.display()),
            (None, Some(c)) => format!("column '{c}' of the recording"),
            (None, None) => "nothing".into(),
        }
    }
}

/// The report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportConfig {
    /// Lags of the ARCH-LM test.
    pub arch_lm_lags: usize,
    /// Lags of the Engle-Sheppard test.
    pub engle_sheppard_lags: usize,
    /// What is known of the true rate.
    pub truth: Truth,
    /// Where the true rate is recorded (`truth = "reference"`, which this implies).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceRate>,
    /// The methods the report compares (the run's method is always among them).
    pub methods: Vec<Method>,
    /// Write `report.html` next to `report.json`.
    pub html: bool,
}

impl Default for ReportConfig {
    fn default() -> Self {
        ReportConfig {
            arch_lm_lags: 1,
            engle_sheppard_lags: 1,
            truth: Truth::Auto,
            reference: None,
            methods: Method::ALL.to_vec(),
            html: true,
        }
    }
}

/// What the outputs say about where they come from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// `header.frame_id` of the ROS 2 messages written (the body frame the mountings
    /// rotate into).
    pub frame_id: String,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig { frame_id: "base_link".into() }
    }
}

impl OutputConfig {
    fn is_default(&self) -> bool {
        *self == OutputConfig::default()
    }
}

/// The whole pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Pipeline {
    /// Reading.
    pub input: InputConfig,
    /// Resampling.
    pub resample: ResampleConfig,
    /// Model of each window.
    pub model: ModelConfig,
    /// Rolling window.
    pub rolling: RollingConfig,
    /// Weights.
    pub fusion: FusionConfig,
    /// Fault detection and isolation.
    pub detect: DetectOptions,
    /// The baseline methods' settings.
    pub baselines: BaselineOptions,
    /// Report.
    pub report: ReportConfig,
    /// The outputs (left out of the pipeline's text when default, so that adding it kept
    /// the existing outputs' configuration hashes).
    #[serde(skip_serializing_if = "OutputConfig::is_default")]
    pub output: OutputConfig,
}

/// The paper's pipeline, the default when none is given.
pub const PAPER_PIPELINE: &str = include_str!("../pipelines/paper.toml");

impl Pipeline {
    /// Parses pipeline text; `origin` names it in errors and anchors relative paths.
    pub fn parse(text: &str, origin: &Path) -> Result<Pipeline, PipelineError> {
        let err = |detail: String| PipelineError { path: origin.to_path_buf(), detail };
        let p: Pipeline = toml::from_str(text).map_err(|e| err(e.to_string().trim_end().to_string()))?;
        p.checked(origin)
    }

    /// Parses a pipeline given as JSON with the TOML file's keys (the Python package's
    /// dict); `origin` names it in errors and anchors relative paths.
    pub fn parse_json(text: &str, origin: &Path) -> Result<Pipeline, PipelineError> {
        let p: Pipeline = serde_json::from_str(text)
            .map_err(|e| PipelineError { path: origin.to_path_buf(), detail: e.to_string() })?;
        p.checked(origin)
    }

    /// Validates a parsed pipeline and anchors its relative paths (calibration, reference
    /// recording) at `origin`'s folder.
    fn checked(mut self, origin: &Path) -> Result<Pipeline, PipelineError> {
        if self.report.reference.is_some() && self.report.truth == Truth::Auto {
            self.report.truth = Truth::Reference;
        }
        self.validate().map_err(|detail| PipelineError { path: origin.to_path_buf(), detail })?;
        let anchored = |path: &mut Option<PathBuf>| {
            if let (Some(c), Some(dir)) = (path.as_ref(), origin.parent()) {
                if c.is_relative() && !dir.as_os_str().is_empty() {
                    *path = Some(dir.join(c));
                }
            }
        };
        anchored(&mut self.input.calibration);
        if let Some(r) = self.report.reference.as_mut() {
            anchored(&mut r.recording);
        }
        Ok(self)
    }

    /// Sets what is known of the true rate (the command line's `--truth`): `auto`, `static`,
    /// `unknown`, or where it is recorded ([`ReferenceRate::parse_arg`]).
    pub fn set_truth(&mut self, value: &str) -> Result<(), PipelineError> {
        let (truth, reference) = match value {
            "auto" => (Truth::Auto, None),
            "static" => (Truth::Static, None),
            "unknown" => (Truth::Unknown, None),
            _ => (Truth::Reference, Some(ReferenceRate::parse_arg(value))),
        };
        self.report.truth = truth;
        self.report.reference = reference;
        self.validate().map_err(|detail| PipelineError { path: PathBuf::from("--truth"), detail })
    }

    /// Reads a pipeline file.
    pub fn load(path: &Path) -> Result<Pipeline, PipelineError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| PipelineError { path: path.to_path_buf(), detail: e.to_string() })?;
        Pipeline::parse(&text, path)
    }

    /// The embedded default (`pipelines/paper.toml`).
    pub fn paper() -> Pipeline {
        Pipeline::parse(PAPER_PIPELINE, Path::new("<embedded pipelines/paper.toml>"))
            .expect("the embedded pipeline is valid")
    }

    fn validate(&self) -> Result<(), String> {
        let m = &self.model;
        if m.garch_q == 0 || m.garch_q > 4 || m.garch_p > 4 {
            return Err(format!(
                "model.garch_q must be 1..=4 and model.garch_p 0..=4, got {} and {}",
                m.garch_q, m.garch_p
            ));
        }
        let w = &self.rolling;
        if w.window < 30 {
            return Err(format!("rolling.window must be at least 30 samples, got {}", w.window));
        }
        if w.step == 0 || w.step > w.window {
            return Err(format!("rolling.step must be in 1..=window ({}), got {}", w.window, w.step));
        }
        if w.shard_windows == 0 {
            return Err("rolling.shard_windows must be at least 1".into());
        }
        if !(self.fusion.max_weight > 0.0 && self.fusion.max_weight <= 1.0) {
            return Err(format!("fusion.max_weight must be in (0, 1], got {}", self.fusion.max_weight));
        }
        match (&self.report.truth, &self.report.reference) {
            (Truth::Reference, None) => {
                return Err("report.truth = \"reference\" needs [report.reference] (column, recording)".into())
            }
            (Truth::Reference, Some(r)) if r.column.is_none() && r.recording.is_none() => {
                return Err("report.reference needs a column, a recording, or both".into())
            }
            (Truth::Static | Truth::Unknown, Some(_)) => {
                return Err(format!(
                    "report.truth = \"{}\" contradicts [report.reference]; keep one",
                    if self.report.truth == Truth::Static { "static" } else { "unknown" }
                ))
            }
            _ => {}
        }
        if self.output.frame_id.is_empty() || self.output.frame_id.chars().any(char::is_whitespace) {
            return Err(format!("output.frame_id must be a ROS frame name, got {:?}", self.output.frame_id));
        }
        if self.report.arch_lm_lags == 0 || self.report.engle_sheppard_lags == 0 {
            return Err("report.arch_lm_lags and report.engle_sheppard_lags must be at least 1".into());
        }
        if self.fusion.input_rate_output && matches!(self.fusion.method, Method::KalmanRw | Method::KalmanMarkov) {
            return Err(format!(
                "fusion.input_rate_output needs per-sample weights; fusion.method = \"{}\" is a filter without them",
                self.fusion.method
            ));
        }
        self.detect.validate()?;
        let b = &self.baselines;
        if b.calibration_span < 30 {
            return Err(format!("baselines.calibration_span must be at least 30 samples, got {}", b.calibration_span));
        }
        for (key, v) in [
            ("kalman_rate_noise", b.kalman_rate_noise),
            ("kalman_rate_sd", b.kalman_rate_sd),
            ("kalman_rate_correlation_s", b.kalman_rate_correlation_s),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("baselines.{key} must be a positive number, got {v}"));
            }
        }
        let r = &self.resample;
        if !(r.model_rate_hz > 0.0 && r.model_rate_hz.is_finite()) {
            return Err(format!("resample.model_rate_hz must be positive, got {}", r.model_rate_hz));
        }
        if !(r.gap_factor > 1.0) {
            return Err(format!("resample.gap_factor must be above 1, got {}", r.gap_factor));
        }
        if !(r.min_fill > 0.0 && r.min_fill <= 1.0) {
            return Err(format!("resample.min_fill must be in (0, 1], got {}", r.min_fill));
        }
        if self.input.mcap.align_tolerance_ns.is_some_and(|t| t < 0) {
            return Err("input.mcap.align_tolerance_ns must not be negative".into());
        }
        if let Some(c) = &self.input.columns {
            if c.gyros.is_empty() {
                return Err("input.columns.gyros is empty".into());
            }
        }
        Ok(())
    }

    /// The methods a run computes: the run's own and the report's, in [`Method::ALL`] order.
    pub fn methods(&self) -> Vec<Method> {
        Method::ALL.into_iter().filter(|m| *m == self.fusion.method || self.report.methods.contains(m)).collect()
    }

    /// Reader options of this pipeline.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            // (the accelerometers of [input.columns] are read by the virtual IMU alone)
            columns: self.input.columns.as_ref().map(ColumnMap::gyros),
            not_gyros: self.report.reference.iter().filter_map(|r| r.own_column()).map(str::to_string).collect(),
            mcap: self.input.mcap.clone(),
            sort: self.input.sort,
        }
    }

    /// The rolling estimation's options for `methods` (DCC estimates serve the CCC fusion
    /// too; without DCC among them, its stage 2 is skipped).
    pub fn rolling_options(&self, methods: &[Method]) -> RollingOptions {
        RollingOptions {
            window: self.rolling.window,
            step: self.rolling.step,
            shard_windows: self.rolling.shard_windows,
            garch: self.model.garch_spec(),
            dcc: self.model.dcc_spec(),
            max_weight: self.fusion.max_weight,
            correlation: if methods.contains(&Method::Dcc) { Correlation::Dynamic } else { Correlation::Constant },
            errors: self.model.errors,
            remove_relative_biases: self.fusion.remove_relative_biases,
        }
    }

    /// Resampler options (the input rate is detected).
    pub fn resample_options(&self) -> ResampleOptions {
        ResampleOptions {
            model_rate_hz: self.resample.model_rate_hz,
            input_rate_hz: None,
            gap_factor: self.resample.gap_factor,
            min_fill: self.resample.min_fill,
        }
    }

    /// The pipeline as TOML (for output metadata).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reference_implies_its_truth_and_contradictions_are_refused() {
        let p = Pipeline::parse("[report.reference]\nrecording = \"t.parquet\"\n", Path::new("dir/p.toml")).unwrap();
        assert_eq!(p.report.truth, Truth::Reference);
        assert_eq!(p.report.reference.unwrap().recording.unwrap(), Path::new("dir/t.parquet"));
        let e = Pipeline::parse("[report]\ntruth = \"reference\"\n", Path::new("p.toml")).unwrap_err().to_string();
        assert!(e.contains("[report.reference]"), "{e}");
        let e =
            Pipeline::parse("[report]\ntruth = \"static\"\n[report.reference]\ncolumn = \"r\"\n", Path::new("p.toml"))
                .unwrap_err()
                .to_string();
        assert!(e.contains("contradicts"), "{e}");
        let mut p = Pipeline::paper();
        p.set_truth("table_rate").unwrap();
        assert_eq!(p.read_options().not_gyros, vec!["table_rate".to_string()]);
        p.set_truth("ref.csv#rate").unwrap();
        let r = p.report.reference.clone().unwrap();
        assert_eq!((r.column.as_deref(), r.recording.as_deref()), (Some("rate"), Some(Path::new("ref.csv"))));
        assert!(p.read_options().not_gyros.is_empty());
        p.set_truth("static").unwrap();
        assert_eq!((p.report.truth, p.report.reference.is_none()), (Truth::Static, true));
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_key() {
        let e = Pipeline::parse("[resample]\nmodel_rate = 2\n", Path::new("p.toml")).unwrap_err().to_string();
        assert!(e.contains("model_rate") && e.contains("p.toml"), "{e}");
        let e = Pipeline::parse("[resample]\nmodel_rate_hz = -1\n", Path::new("p.toml")).unwrap_err().to_string();
        assert!(e.contains("resample.model_rate_hz"), "{e}");
        let e = Pipeline::parse("[inputs]\n", Path::new("p.toml")).unwrap_err().to_string();
        assert!(e.contains("inputs"), "{e}");
        let p =
            Pipeline::parse("[input]\ncalibration = \"c.toml\"\n[input.mcap]\naxis = \"x\"\n", Path::new("dir/p.toml"))
                .unwrap();
        assert_eq!(p.input.calibration.unwrap(), Path::new("dir/c.toml"));
        let back = Pipeline::parse(&Pipeline::default().to_toml(), Path::new("x")).unwrap();
        assert_eq!(back, Pipeline::default());
        assert_eq!(Pipeline::paper(), Pipeline::default());
        let e = Pipeline::parse("[rolling]\nstep = 0\n", Path::new("p.toml")).unwrap_err().to_string();
        assert!(e.contains("rolling.step"), "{e}");
        let e = Pipeline::parse("[model]\nmean = \"median\"\n", Path::new("p.toml")).unwrap_err().to_string();
        assert!(e.contains("median") && e.contains("mean"), "{e}");
    }
}
