//! `gyrofuse allan`: the Allan analysis of every gyro of a recording, on its own, for
//! users who only want noise figures, and the Kalibr-style `imu.yaml` made from it.
//!
//! The recording is read, calibrated and block-averaged to the model rate like a run; each
//! gyro's curve is computed over the longest gap-free segment (Allan deviations assume
//! contiguous samples), with its missing samples left out.

use std::path::Path;

use serde::Serialize;

use crate::calibrate::CalibrationFile;
use crate::fusion::baseline::GyroNoise;
use crate::ingest::{ingest, IngestError};
use crate::pipeline::Pipeline;
use crate::report::accuracy::{analyse as analyse_series, AllanEntry};
use crate::report::Conventions;

/// The Allan analysis of one recording.
#[derive(Debug, Clone, Serialize)]
pub struct NoiseAnalysis {
    /// The file.
    pub file: String,
    /// Rate of the analysed samples, Hz.
    pub rate_hz: f64,
    /// Input sample rate, Hz.
    pub input_rate_hz: f64,
    /// Samples analysed (the longest segment).
    pub samples: usize,
    /// Per gyro: curve and readings.
    pub gyros: Vec<GyroAllan>,
    /// Observations.
    pub notes: Vec<String>,
    /// The conventions of the readings.
    pub conventions: Conventions,
}

/// One gyro's curve and readings.
#[derive(Debug, Clone, Serialize)]
pub struct GyroAllan {
    /// Curve, ARW (deg/sqrt(h)), noise density (deg/s/sqrt(Hz)), bias instability (deg/h),
    /// rate random walk (deg/h/sqrt(h)).
    pub allan: AllanEntry,
    /// Mean over the analysed samples, deg/s.
    pub mean_dps: f64,
    /// Rate-random-walk coefficient `K` (deg/s/sqrt(s)) as the Kalman baselines use it.
    pub noise: GyroNoise,
}

/// Analyses `path` with the reading and resampling settings of `pipeline`.
pub fn analyse(
    path: &Path,
    pipeline: &Pipeline,
    calibration: Option<&CalibrationFile>,
) -> Result<NoiseAnalysis, IngestError> {
    let got = ingest(path, &pipeline.read_options(), calibration, pipeline.resample_options())?;
    let s = &got.series;
    let mut notes = got.info.notes.clone();
    let seg = s.segments.iter().max_by_key(|g| (g.len(), std::cmp::Reverse(g.start))).copied();
    let mut gyros = Vec::new();
    let mut samples = 0;
    if let Some(seg) = seg {
        samples = seg.len();
        if s.segments.len() > 1 {
            notes.push(format!(
                "{} segments (gaps): the longest, {} samples from row {}, is analysed",
                s.segments.len(),
                seg.len(),
                seg.start
            ));
        }
        for (g, name) in s.gyros.iter().enumerate() {
            let y: Vec<f64> = s.rates[g][seg.start..seg.end].iter().copied().filter(|v| v.is_finite()).collect();
            if y.len() < seg.len() {
                notes.push(format!("{name}: {} missing samples left out", seg.len() - y.len()));
            }
            let noise = GyroNoise::of(name, &y, s.rate_hz);
            match analyse_series(name, "gyro", y, s.rate_hz) {
                Some((f, allan)) => gyros.push(GyroAllan { allan, mean_dps: f.mean, noise }),
                None => notes.push(format!("{name}: too few samples for an Allan curve")),
            }
        }
    }
    let period = got.stats.input_period_ns;
    Ok(NoiseAnalysis {
        file: path.display().to_string(),
        rate_hz: s.rate_hz,
        input_rate_hz: if period > 0 { 1e9 / period as f64 } else { f64::NAN },
        samples,
        gyros,
        notes,
        conventions: Conventions::default(),
    })
}

impl NoiseAnalysis {
    /// A Kalibr-style `imu.yaml` for gyro `name` (Kalibr's units: rad/s/sqrt(Hz) and
    /// rad/s^2/sqrt(Hz)); `None` if there is no such gyro or its figures are undefined.
    pub fn kalibr_yaml(&self, name: &str) -> Option<String> {
        let g = self.gyros.iter().find(|g| g.allan.series == name)?;
        let rad = std::f64::consts::PI / 180.0;
        let density = g.noise.noise_density_dps_sqrt_hz * rad;
        let walk = g.noise.rate_random_walk_dps_sqrt_s * rad;
        if !(density.is_finite() && walk.is_finite()) {
            return None;
        }
        let bound = if g.noise.rate_random_walk_is_bound {
            " (upper bound: the record is too short to show a +1/2 slope)"
        } else {
            ""
        };
        Some(format!(
            "# Kalibr IMU noise model of gyro {name} in {file}, from gyrofuse {ver} (overlapping Allan deviation,\n\
             # {samples} samples at {rate} Hz). Add the accelerometer_* keys and rostopic of your IMU.\n\
             gyroscope_noise_density: {density:.6e}   # rad/s/sqrt(Hz) (ARW {arw:.4} deg/sqrt(h))\n\
             gyroscope_random_walk: {walk:.6e}     # rad/s^2/sqrt(Hz){bound}\n\
             update_rate: {input:.3}               # Hz, input sample rate\n",
            file = self.file,
            ver = env!("CARGO_PKG_VERSION"),
            samples = self.samples,
            rate = self.rate_hz,
            arw = g.noise.noise_density_dps_sqrt_hz * 60.0,
            input = self.input_rate_hz,
        ))
    }
}
