//! The pipeline configuration (TOML): how to read the input and at which rate to model it.
//!
//! Every section and key is optional and has the default of `pipelines/paper.toml`;
//! unknown keys and bad values are errors that name the key.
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
//! align_tolerance_ns = 1000000
//!
//! [resample]
//! model_rate_hz = 1.0
//! gap_factor = 1.5
//! min_fill = 0.5
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::io::columns::ColumnMap;
use crate::io::{McapOptions, ReadOptions};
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

/// The whole pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Pipeline {
    /// Reading.
    pub input: InputConfig,
    /// Resampling.
    pub resample: ResampleConfig,
}

impl Pipeline {
    /// Parses pipeline text; `origin` names it in errors and anchors relative paths.
    pub fn parse(text: &str, origin: &Path) -> Result<Pipeline, PipelineError> {
        let err = |detail: String| PipelineError { path: origin.to_path_buf(), detail };
        let mut p: Pipeline = toml::from_str(text).map_err(|e| err(e.to_string().trim_end().to_string()))?;
        p.validate().map_err(err)?;
        if let (Some(c), Some(dir)) = (&p.input.calibration, origin.parent()) {
            if c.is_relative() && !dir.as_os_str().is_empty() {
                p.input.calibration = Some(dir.join(c));
            }
        }
        Ok(p)
    }

    /// Reads a pipeline file.
    pub fn load(path: &Path) -> Result<Pipeline, PipelineError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| PipelineError { path: path.to_path_buf(), detail: e.to_string() })?;
        Pipeline::parse(&text, path)
    }

    fn validate(&self) -> Result<(), String> {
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
        if self.input.mcap.align_tolerance_ns < 0 {
            return Err("input.mcap.align_tolerance_ns must not be negative".into());
        }
        if let Some(c) = &self.input.columns {
            if c.gyros.is_empty() {
                return Err("input.columns.gyros is empty".into());
            }
        }
        Ok(())
    }

    /// Reader options of this pipeline.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions { columns: self.input.columns.clone(), mcap: self.input.mcap.clone(), sort: self.input.sort }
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
    }
}
