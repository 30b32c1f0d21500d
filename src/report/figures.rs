//! The series behind Figs. 3-8, decimated for drawing.
//!
//! A 24 h recording has far more samples than a figure has pixels, so every series is cut
//! into buckets of a power-of-two number of consecutive samples, between half of
//! [`MAX_BUCKETS`] and [`MAX_BUCKETS`] of them (never across a gap, see
//! [`crate::decimate`]), and each bucket keeps its minimum, maximum and mean: the figures
//! draw the min-max band and the mean line, so a one-sample spike stays visible however
//! long the recording. A gap
//! between segments is an empty bucket, where lines break. The full-resolution series are
//! in the output tables.

use serde::{Deserialize, Serialize};

use super::digest::PrimaryTraces;
use super::faults::Fault;
use crate::decimate::Decimated;
pub use crate::decimate::MAX_BUCKETS;
use crate::fusion::method::Method;
use crate::fusion::rolling::{pairs, Conditional};
use crate::series::ModelSeries;

/// One decimated series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// What it is (gyro, method or pair name).
    pub name: String,
    /// Per bucket: minimum (null where the bucket has no value).
    pub min: Vec<Option<f64>>,
    /// Per bucket: maximum.
    pub max: Vec<Option<f64>>,
    /// Per bucket: mean.
    pub mean: Vec<Option<f64>>,
}

/// A time span to shade (a fault).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shade {
    /// Gyro (or `*`).
    pub gyro: String,
    /// Fault kind.
    pub kind: String,
    /// Start, s since the first sample.
    pub start_s: f64,
    /// End, s since the first sample.
    pub end_s: f64,
}

/// Everything Figs. 3-8 draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FigureData {
    /// Time of the first sample (RFC 3339); the time axis counts seconds from it.
    pub start_time: String,
    /// Per bucket: its mid time, s since the first sample.
    pub t_s: Vec<f64>,
    /// Model samples per bucket (at most).
    pub bucket_samples: usize,
    /// Fig. 3: the gyros' outputs, deg/s.
    pub outputs: Vec<Trace>,
    /// Fig. 4: temperatures, deg C (empty without temperature channels).
    pub temperatures: Vec<Trace>,
    /// Fig. 5: conditional standard deviations `sqrt(h_ii)`, deg/s (rolling methods).
    pub conditional_sd: Vec<Trace>,
    /// Fig. 6: conditional correlations per pair.
    pub conditional_corr: Vec<Trace>,
    /// Fig. 7: the run's weights.
    pub weights: Vec<Trace>,
    /// Fig. 8: the run's fused output (first) and the simple average, deg/s.
    pub fused: Vec<Trace>,
    /// Fault spans, drawn on Figs. 7 and 8.
    pub faults: Vec<Shade>,
    /// Which method drew Figs. 5-7.
    pub method: String,
}

/// `v` to 5 significant digits: plenty for drawing, and short in JSON.
fn short(v: f64) -> f64 {
    if v.abs() < 1e-290 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(4 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

impl Trace {
    /// The trace of accumulated buckets, rounded for drawing.
    fn of(name: &str, d: &Decimated) -> Trace {
        let mut t = Trace { name: name.to_string(), min: Vec::new(), max: Vec::new(), mean: Vec::new() };
        for b in d.summary() {
            t.min.push(b.map(|b| short(b.0)));
            t.max.push(b.map(|b| short(b.1)));
            t.mean.push(b.map(|b| short(b.2)));
        }
        t
    }
}

/// The figures of a run: `outputs` are the gyros' recorded rates, decimated; `primary` is
/// the run's method, with its traces (and the average's) digested as it was fused;
/// `rolling` the method whose conditional covariances Figs. 5-6 show (the DCC when
/// computed) and those covariances.
pub fn figure_data(
    series: &ModelSeries,
    outputs: &[Decimated],
    primary: Method,
    traces: &PrimaryTraces,
    average: &Decimated,
    rolling: Option<(Method, Option<&Conditional>)>,
    faults: &[Fault],
) -> Option<FigureData> {
    let t0 = series.timestamps.first()?;
    let buckets = &traces.buckets;
    let (bk, size) = (buckets.ranges(), buckets.size());
    let secs = |ns: i64| (ns - t0) as f64 * 1e-9;
    let half = 0.5 / series.rate_hz;
    let t_s = bk
        .iter()
        .enumerate()
        .map(|(i, b)| match b {
            Some((a, b)) => 0.5 * (secs(series.timestamps.at(*a)) + secs(series.timestamps.at(b - 1))) + half,
            // a gap: halfway between its neighbours
            None => {
                let prev = bk[i - 1].map_or(0, |r| r.1 - 1);
                let next = bk[i + 1].map_or(prev, |r| r.0);
                0.5 * (secs(series.timestamps.at(prev)) + secs(series.timestamps.at(next)))
            }
        })
        .collect();
    let names = &series.gyros;
    let outputs = names.iter().zip(outputs).map(|(g, d)| Trace::of(g, d)).collect();
    let temperatures = match &series.temperatures {
        Some(t) => {
            let (tb, traces) = t.decimated.finish();
            debug_assert_eq!(&tb, buckets, "the temperatures are bucketed as the series");
            names.iter().zip(&t.present).zip(&traces).filter(|(g, _)| *g.1).map(|((g, _), d)| Trace::of(g, d)).collect()
        }
        None => Vec::new(),
    };
    let (mut sd, mut corr) = (Vec::new(), Vec::new());
    if let Some(c) = rolling.and_then(|r| r.1) {
        sd = names.iter().zip(&c.sd).map(|(g, v)| Trace::of(g, v)).collect();
        corr = pairs(names.len())
            .into_iter()
            .zip(&c.corr)
            .map(|((i, j), v)| Trace::of(&format!("{}-{}", names[i], names[j]), v))
            .collect();
    }
    // weights only where the method's model set them (NaN elsewhere, to leave them out)
    let weights = names.iter().zip(&traces.weights).map(|(g, w)| Trace::of(g, w)).collect();
    let fused = vec![Trace::of(primary.name(), &traces.rate), Trace::of("average", average)];
    let end_s = secs(series.timestamps.last()?) + 2.0 * half;
    let shades = faults
        .iter()
        .map(|f| Shade {
            gyro: f.gyro.clone(),
            kind: f.kind.clone(),
            start_s: secs(f.start_ns).max(0.0),
            end_s: secs(f.end_ns).min(end_s),
        })
        .collect();
    Some(FigureData {
        start_time: crate::io::csv::format_timestamp(t0),
        t_s,
        bucket_samples: size,
        outputs,
        temperatures,
        conditional_sd: sd,
        conditional_corr: corr,
        weights,
        fused,
        faults: shades,
        method: rolling.map_or(primary, |r| r.0).name().to_string(),
    })
}
