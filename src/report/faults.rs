//! Fault annotations: intervals in which a gyro (or the whole array model) was not usable.
//!
//! Two sources: the fault detection ([`crate::detect`]: `stuck`, `bias_drift`,
//! `noise_burst`, `dropout`, `saturation`), and the estimation itself (`fit_failure`: a
//! gyro's GARCH fit that did not converge; `window_fallback`: a window whose model was not
//! used). Without the detection, the estimation's own exclusions (a constant window, missing
//! samples) are reported as `stuck` and `missing_data`. Consecutive windows with the same
//! gyro and kind are merged into one interval.

use serde::{Deserialize, Serialize};

use crate::detect::{Detection, FaultKind};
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
                FaultKind::BiasDrift => format!(
                    "deviation from the other gyros {:.1} sigma from its reference (threshold {:.1})",
                    f.peak_z, f.threshold
                ),
                FaultKind::NoiseBurst => {
                    format!("noise scale {:.1} sigma above its history (threshold {:.1})", f.peak_z, f.threshold)
                }
            };
            let action = match f.excluded_from {
                Some(r) if r > f.start => {
                    format!("excluded from {}", crate::io::csv::format_timestamp(ts(r)))
                }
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
                    "{what}; detected at {}; {action}",
                    crate::io::csv::format_timestamp(ts(f.detected_at))
                ),
            }
        })
        .collect()
}

/// Faults found by the rolling estimation in its `windows`; `data_faults`: also the gyros
/// it left out for their data (constant or missing), when no detection ran.
pub fn from_fusion(series: &ModelSeries, windows: &[WindowRecord], data_faults: bool) -> Vec<Fault> {
    let ts = |i: usize| series.boundary_ns(i);
    let mut out: Vec<Fault> = Vec::new();
    let mut push = |gyro: String, kind: &str, s: usize, e: usize, detail: String| {
        let (start_ns, end_ns) = (ts(s), ts(e));
        if let Some(last) = out.iter_mut().rev().find(|f| f.gyro == gyro && f.kind == kind) {
            if start_ns <= last.end_ns {
                last.end_ns = last.end_ns.max(end_ns);
                last.end = crate::io::csv::format_timestamp(last.end_ns);
                return;
            }
        }
        out.push(Fault {
            gyro,
            start: crate::io::csv::format_timestamp(start_ns),
            end: crate::io::csv::format_timestamp(end_ns),
            start_ns,
            end_ns,
            kind: kind.to_string(),
            score: 1.0,
            detail,
        });
    };
    for w in windows {
        for (g, gw) in w.gyros.iter().enumerate() {
            if let Some(why) = &gw.excluded {
                let kind = kind_of(why);
                if data_faults || kind == "fit_failure" {
                    push(series.gyros[g].clone(), kind, w.start, w.end, why.clone());
                }
            }
            if gw.params.is_some() && !gw.converged {
                push(series.gyros[g].clone(), "fit_failure", w.start, w.end, "GARCH fit did not converge".into());
            }
        }
        if !matches!(w.outcome, Outcome::Fitted) {
            let how = match w.outcome {
                Outcome::FallbackPrevious { from } => format!("previous window {from}'s model used"),
                _ => "simple average used".into(),
            };
            push(
                "*".into(),
                "window_fallback",
                w.end,
                w.cover_end,
                format!("{}; {how}", w.failure.clone().unwrap_or_default()),
            );
        }
    }
    out
}
