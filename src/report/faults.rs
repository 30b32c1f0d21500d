//! Fault annotations: intervals in which a gyro (or the whole array model) was not usable.
//!
//! Two sources: the fault detection ([`crate::detect`]: `stuck`, `bias_drift`,
//! `noise_burst`, `excess_noise`, `dropout`, `saturation`), and the estimation itself (`fit_failure`: a
//! gyro's GARCH fit that did not converge; `window_fallback`: a window whose model was not
//! used; `scale_factor`: under consensus errors, a gyro whose scale factor the window's
//! motion shows off by [`SCALE_FACTOR_LIMIT`] or more against the array's median gyro; the
//! weights already turn it down, so it stays in the fusion). Without the detection, the estimation's own exclusions (a constant window, missing
//! samples) are reported as `stuck` and `missing_data`. Consecutive windows with the same
//! gyro and kind are merged into one interval.

use serde::{Deserialize, Serialize};

use crate::detect::{Detection, FaultKind};
use crate::fusion::errors::SCALE_FACTOR_LIMIT;
use crate::fusion::rolling::{Outcome, WindowRecord};
use crate::series::ModelSeries;

/// One fault interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// Gyro name, or `*` for the array model.
    pub gyro: String,
    /// Start (RFC 3339, inclusive).
    pub start: String,
    /// End (RFC 3339, exclusive).
    pub end: String,
    /// Start, ns since the epoch.
    #[serde(skip)]
    pub start_ns: i64,
    /// End, ns since the epoch.
    #[serde(skip)]
    pub end_ns: i64,
    /// `stuck`, `missing_data`, `fit_failure` or `window_fallback`.
    pub kind: String,
    /// Severity in [0, 1] (1: the gyro or window was not used at all).
    pub score: f64,
    /// Human-readable detail.
    pub detail: String,
}

fn kind_of(why: &str) -> &'static str {
    if why.contains("stuck") {
        "stuck"
    } else if why.contains("missing") {
        "missing_data"
    } else {
        "fit_failure"
    }
}

/// What the detection found, as annotations.
pub fn from_detection(series: &ModelSeries, d: &Detection) -> Vec<Fault> {
    let ts = |i: usize| series.boundary_ns(i);
    d.faults
        .iter()
        .map(|f| {
            let what = match f.kind {
                FaultKind::Stuck => "output constant (repeated values or collapsed variance)".to_string(),
                FaultKind::Saturation => "output pinned at the range limit".to_string(),
                FaultKind::Dropout => format!("{} missing samples", f.end - f.start),
                FaultKind::BiasDrift if f.cumulative => format!(
                    "deviation from the other gyros moving away from its reference for long: the CUSUM of its level \
                     whitened against the gyro's own bias wander reached {:.1} (threshold {:.1}; block innovation \
                     standard deviations)",
                    f.peak_z, f.threshold
                ),
                FaultKind::BiasDrift => format!(
                    "deviation from the other gyros {:.1} sigma from its reference (threshold {:.1})",
                    f.peak_z, f.threshold
                ),
                FaultKind::NoiseBurst if f.cumulative => format!(
                    "noise scale above its history for long: its CUSUM reached {:.1} (threshold {:.1}; window standard \
                     deviations)",
                    f.peak_z, f.threshold
                ),
                FaultKind::NoiseBurst => {
                    format!("noise scale {:.1} sigma above its history (threshold {:.1})", f.peak_z, f.threshold)
                }
                FaultKind::ExcessNoise => format!(
                    "own noise scale {:.2} times the median gyro's (limit {:.2}; the N-cornered hat of the gyros' \
                     differences)",
                    f.peak_z, f.threshold
                ),
            };
            let action = match f.excluded_from {
                Some(r) if r > f.start => format!(
                    "excluded from {} (its first {} samples were not)",
                    crate::io::csv::format_timestamp(ts(r)),
                    r - f.start
                ),
                Some(_) => "excluded".to_string(),
                None => "kept (score below detect.exclude_score)".to_string(),
            };
            let (start_ns, end_ns) = (ts(f.start), ts(f.end));
            Fault {
                gyro: series.gyros[f.gyro].clone(),
                start: crate::io::csv::format_timestamp(start_ns),
                end: crate::io::csv::format_timestamp(end_ns),
                start_ns,
                end_ns,
                kind: f.kind.name().into(),
                score: f.score,
                detail: format!(
                    "{what}; detected at {}{}; {action}",
                    crate::io::csv::format_timestamp(ts(f.detected_at)),
                    match f.detected_at > f.start {
                        false => String::new(),
                        true =>
                            format!(", {:.0} s after its estimated onset", (ts(f.detected_at) - start_ns) as f64 / 1e9),
                    }
                ),
            }
        })
        .collect()
}

/// Faults found by the rolling estimation in its `windows`; `data_faults`: also the gyros
/// it left out for their data (constant or missing), when no detection ran.
pub fn from_fusion(series: &ModelSeries, windows: &[WindowRecord], data_faults: bool) -> Vec<Fault> {
    let mut f = WindowFaults::default();
    windows.iter().for_each(|w| f.push(w));
    f.finish(series, data_faults)
}

/// The faults of [`from_fusion`], collected window by window as the estimation's records
/// come (a run does not keep its windows), in rows until [`WindowFaults::finish`].
#[derive(Debug, Default)]
pub struct WindowFaults {
    found: Vec<RowFault>,
}

/// A fault interval in rows `[start, end)`, of gyro `gyro` (`None`: the array model).
#[derive(Debug)]
struct RowFault {
    gyro: Option<usize>,
    kind: &'static str,
    start: usize,
    end: usize,
    detail: String,
    /// The largest relative scale-factor error over the interval (`scale_factor`).
    peak: f64,
}

impl WindowFaults {
    /// Adds what the next window (in time order) found.
    pub fn push(&mut self, w: &WindowRecord) {
        for (g, gw) in w.gyros.iter().enumerate() {
            if let Some(why) = &gw.excluded {
                self.add(Some(g), kind_of(why), w.start, w.end, why);
            }
            if gw.params.is_some() && !gw.converged {
                self.add(Some(g), "fit_failure", w.start, w.end, "GARCH fit did not converge");
            }
            if gw.scale_error.abs() >= SCALE_FACTOR_LIMIT {
                let f = self.add(Some(g), "scale_factor", w.start, w.end, "");
                if gw.scale_error.abs() > self.found[f].peak.abs() {
                    self.found[f].peak = gw.scale_error;
                }
            }
        }
        if !matches!(w.outcome, Outcome::Fitted) {
            let how = match w.outcome {
                Outcome::FallbackPrevious { from } => format!("previous window {from}'s model used"),
                _ => "simple average used".into(),
            };
            let detail = format!("{}; {how}", w.failure.as_deref().unwrap_or_default());
            self.add(None, "window_fallback", w.end, w.cover_end, &detail);
        }
    }

    /// Extends the last fault of the gyro and kind if the rows meet or overlap it, else
    /// opens one; returns its index.
    fn add(&mut self, gyro: Option<usize>, kind: &'static str, start: usize, end: usize, detail: &str) -> usize {
        if let Some(i) = self.found.iter().rposition(|f| f.gyro == gyro && f.kind == kind) {
            if start <= self.found[i].end {
                self.found[i].end = self.found[i].end.max(end);
                return i;
            }
        }
        self.found.push(RowFault { gyro, kind, start, end, detail: detail.to_string(), peak: 0.0 });
        self.found.len() - 1
    }

    /// The faults found, with the times of `series`; `data_faults`: with the gyros left
    /// out for their data (they merge only with their own kind, so leaving them out here
    /// is leaving them out as they come).
    pub fn finish(self, series: &ModelSeries, data_faults: bool) -> Vec<Fault> {
        let ts = |i: usize| series.boundary_ns(i);
        self.found
            .into_iter()
            .filter(|f| data_faults || f.gyro.is_none() || f.kind == "fit_failure" || f.kind == "scale_factor")
            .map(|f| {
                let (start_ns, end_ns) = (ts(f.start), ts(f.end));
                let (score, detail) = match f.kind {
                    "scale_factor" => (
                        0.5,
                        format!(
                            "scale factor {:+.2} % against the array's median gyro (largest over the interval), \
                             seen while the array moved; kept, its weight turned down",
                            100.0 * f.peak
                        ),
                    ),
                    _ => (1.0, f.detail),
                };
                Fault {
                    gyro: f.gyro.map_or_else(|| "*".to_string(), |g| series.gyros[g].clone()),
                    start: crate::io::csv::format_timestamp(start_ns),
                    end: crate::io::csv::format_timestamp(end_ns),
                    start_ns,
                    end_ns,
                    kind: f.kind.to_string(),
                    score,
                    detail,
                }
            })
            .collect()
    }
}
