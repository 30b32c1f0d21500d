//! The terminal summary of a report: Table 3, the verdict, and what went wrong.

use std::fmt::Write;

use super::accuracy::{sig, Figures};
use super::Report;

fn cell(v: Option<f64>) -> String {
    v.map_or("-".into(), sig)
}

fn row(out: &mut String, name: &str, f: &Figures) {
    let _ = writeln!(
        out,
        "  {name:<16} {:>12} {:>12} {:>12} {:>12}",
        sig(f.mean),
        sig(f.std),
        cell(f.arw_deg_sqrt_h),
        sig(f.bias_instability_deg_h)
    );
}

/// The summary printed at the end of `run` and by `gyrofuse report`.
pub fn summary(r: &Report) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: {} gyros, {} samples at {} Hz, method {}; {} windows ({} fitted, {} fell back)",
        r.input.file_name,
        r.gyros.len(),
        r.samples,
        r.model_rate_hz,
        r.method,
        r.windows,
        r.window_summary.fitted,
        r.window_summary.fallback_previous + r.window_summary.fallback_average
    );
    let ws = &r.window_summary;
    if ws.samples_dcc > 0 {
        let share = ws.samples_dominated as f64 / ws.samples_dcc as f64;
        let _ = writeln!(
            out,
            "weights: one gyro held more than 0.9 on {:.1} % of the modelled samples{}",
            100.0 * share,
            if share > 0.1 { " (unstable weights: is the array moving with errors = \"outputs\"?)" } else { "" }
        );
    }
    match (&r.accuracy, &r.compared) {
        (Some(acc), Some(c)) => {
            let _ = writeln!(
                out,
                "Table 3 over {} samples ({} .. {}), errors against {}:",
                c.samples,
                c.start_time,
                c.end_time,
                truth_words(c)
            );
            let _ = writeln!(
                out,
                "  {:<16} {:>12} {:>12} {:>12} {:>12}",
                "series", "mean deg/s", "1σ deg/s", "ARW °/√h", "BI deg/h"
            );
            for g in &r.gyros {
                if let Some(f) = acc.get(g) {
                    row(&mut out, g, f);
                }
            }
            for m in &r.methods {
                if let Some(f) = &m.figures {
                    let name = if m.primary { format!("{} *", m.method) } else { m.method.clone() };
                    row(&mut out, &name, f);
                }
            }
            if let Some(imp) = &r.improvement_factor {
                let f = &imp.vs_gyros;
                let _ = writeln!(
                    out,
                    "  {:<16} {:>12} {:>12} {:>12} {:>12}",
                    format!("IF of {}", r.method),
                    format!("{:.2}", f.mean),
                    format!("{:.2}", f.std),
                    f.arw_deg_sqrt_h.map_or("-".into(), |v| format!("{v:.2}")),
                    format!("{:.2}", f.bias_instability_deg_h)
                );
            }
        }
        _ => {
            let why = r.notes.iter().find(|n| n.starts_with("no accuracy figures"));
            let _ = writeln!(
                out,
                "{}",
                why.map_or("no accuracy figures (the true rate is unknown; see report.truth)", |n| n.as_str())
            );
        }
    }
    if let Some(v) = &r.verdict {
        let _ = writeln!(out, "Verdict:");
        for s in &v.sentences {
            let _ = writeln!(out, "  {s}");
        }
    }
    if let Some(h) = &r.health {
        let cells: Vec<String> = h
            .iter()
            .map(|g| {
                let worst = g.bias_drift.max(g.noise_burst).max(g.excess_noise);
                let flag = if g.status == "ok" { String::new() } else { format!(" ({})", g.status) };
                match g.bias_drift_at.is_none() && g.noise_burst_at.is_none() && g.excess_noise_at.is_none() {
                    // (a recording shorter than the tests' warm-up: nothing was tested)
                    true => format!("{} not tested", g.gyro),
                    false => format!("{} {:.0} %{flag}", g.gyro, 100.0 * worst),
                }
            })
            .collect();
        let _ = writeln!(
            out,
            "Health (largest drift/burst/peer-noise statistic, % of the alarm level): {}",
            cells.join(", ")
        );
    }
    if !r.faults.is_empty() {
        let _ = writeln!(out, "{} fault intervals:", r.faults.len());
        for f in r.faults.iter().take(10) {
            let _ = writeln!(out, "  {} {} {} .. {}: {}", f.gyro, f.kind, f.start, f.end, f.detail);
        }
        if r.faults.len() > 10 {
            let _ = writeln!(out, "  ... ({} more in faults.parquet)", r.faults.len() - 10);
        }
    }
    out
}

/// What the errors of Table 3 are taken against, in words.
pub(super) fn truth_words(c: &super::accuracy::ComparedRows) -> String {
    match c.truth.strip_prefix("recorded: ") {
        Some(r) => format!("the recorded true rate ({r})"),
        None => "a static truth (rate 0)".into(),
    }
}
