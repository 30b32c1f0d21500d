//! Assembling the report from the model series and the fusion.

use nalgebra::DMatrix;

use super::accuracy::{self, Accuracy, Improvement};
use super::{
    faults, ArchLmEntry, DccEntry, EngleSheppardEntry, FirstWindow, GarchEntry, GarchValues, InputInfo, Report,
    SegmentInfo, WindowSummary, REPORT_SCHEMA,
};
use crate::fusion::rolling::{Fusion, Mode, Outcome};
use crate::io::csv::format_timestamp;
use crate::model::arch_lm::arch_lm;
use crate::model::dcc::{self, DccFitOptions};
use crate::model::engle_sheppard::engle_sheppard;
use crate::model::garch::{self, FitOptions};
use crate::pipeline::{Pipeline, Truth};
use crate::series::ModelSeries;

/// Everything the report needs besides the data.
pub struct ReportInput<'a> {
    /// The input file.
    pub input: InputInfo,
    /// The pipeline used.
    pub pipeline: &'a Pipeline,
    /// Notes from reading and resampling.
    pub notes: Vec<String>,
}

/// Builds the report.
pub fn build(series: &ModelSeries, fusion: &Fusion, ctx: ReportInput) -> Report {
    let p = ctx.pipeline;
    let mut summary = WindowSummary::default();
    for w in &fusion.windows {
        match w.outcome {
            Outcome::Fitted => summary.fitted += 1,
            Outcome::FallbackPrevious { .. } => summary.fallback_previous += 1,
            Outcome::FallbackAverage => summary.fallback_average += 1,
        }
    }
    for m in &fusion.mode {
        match m {
            Mode::Dcc => summary.samples_dcc += 1,
            Mode::Warmup => summary.samples_warmup += 1,
            Mode::Fallback => summary.samples_fallback += 1,
        }
    }
    let arch = series
        .gyros
        .iter()
        .zip(&series.rates)
        .filter_map(|(g, r)| {
            let v: Vec<f64> = r.iter().copied().filter(|x| x.is_finite()).collect();
            let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
            let e: Vec<f64> = v.iter().map(|x| x - m).collect();
            arch_lm(&e, p.report.arch_lm_lags).ok().map(|t| ArchLmEntry {
                gyro: g.clone(),
                lags: t.lags,
                statistic: t.statistic,
                p_value: t.p_value,
                nobs: t.nobs,
            })
        })
        .collect();
    let (acc, imp) = accuracy_of(series, fusion, p.report.truth);
    let mut notes = ctx.notes;
    let seg_starts: Vec<usize> = series.segments.iter().map(|s| s.start).collect();
    let runs = (0..series.len())
        .filter(|&t| {
            fusion.mode[t] == Mode::Dcc && (t == 0 || fusion.mode[t - 1] != Mode::Dcc || seg_starts.contains(&t))
        })
        .count();
    if acc.is_some() && runs > 1 {
        notes.push(format!(
            "accuracy figures concatenate {runs} separate runs of dcc samples (gaps or fallbacks between them)"
        ));
    }
    Report {
        schema: REPORT_SCHEMA,
        gyrofuse_version: env!("CARGO_PKG_VERSION"),
        input: ctx.input,
        gyros: series.gyros.clone(),
        model_rate_hz: series.rate_hz,
        samples: series.len(),
        windows: fusion.windows.len(),
        window_summary: summary,
        segments: series
            .segments
            .iter()
            .map(|s| SegmentInfo {
                start: s.start,
                end: s.end,
                start_time: format_timestamp(series.timestamps[s.start]),
            })
            .collect(),
        arch_lm: arch,
        first_window: first_window(series, fusion, p),
        accuracy: acc,
        improvement_factor: imp,
        faults: faults::from_fusion(series, fusion),
        notes,
    }
}

/// Re-estimates the first fitted window with standard errors and runs the Engle-Sheppard
/// test on its standardised residuals.
fn first_window(series: &ModelSeries, fusion: &Fusion, p: &Pipeline) -> Option<FirstWindow> {
    let w = fusion.windows.iter().find(|w| matches!(w.outcome, Outcome::Fitted))?;
    let spec = p.model.garch_spec();
    let mut fits = Vec::new();
    let mut names = Vec::new();
    for (g, gw) in w.gyros.iter().enumerate() {
        if gw.excluded.is_some() {
            continue;
        }
        let y = &series.rates[g][w.start..w.end];
        let start = gw.params.clone().map_or(garch::Start::Cold, garch::Start::WarmAndCold);
        // a gyro whose refit fails is left out of the section, not the whole section
        let Ok(fit) = garch::fit(y, &spec, &FitOptions { start, ..FitOptions::default() }) else { continue };
        names.push(series.gyros[g].clone());
        fits.push((g, fit));
    }
    let garch_entries = fits
        .iter()
        .zip(&names)
        .map(|((_, f), name)| GarchEntry {
            gyro: name.clone(),
            mu: f.params.mu,
            omega: f.params.omega,
            alpha: f.params.alpha[0],
            beta: f.params.beta.first().copied().unwrap_or(0.0),
            loglik: f.loglik,
            se: f.std_err_robust.as_ref().map(|s| GarchValues {
                mu: s.mu,
                omega: s.omega,
                alpha: s.alpha[0],
                beta: s.beta.first().copied().unwrap_or(0.0),
            }),
            status: f.status.name(),
        })
        .collect();
    let (mut dcc_entry, mut es) = (None, None);
    if fits.len() >= 2 {
        let zs: Vec<Vec<f64>> = fits
            .iter()
            .map(|(g, f)| {
                f.params
                    .filter(&f.spec, &series.rates[*g][w.start..w.end], f.backcast)
                    .map(|x| x.standardized())
                    .unwrap_or_default()
            })
            .collect();
        let z = DMatrix::from_fn(zs[0].len(), zs.len(), |r, c| zs[c][r]);
        let start = w.dcc.map_or(dcc::DccStart::Cold, dcc::DccStart::WarmAndCold);
        if let Ok(d) = dcc::fit(&z, &p.model.dcc_spec(), &DccFitOptions { start, ..DccFitOptions::default() }) {
            let gf: Vec<_> = fits.iter().map(|(_, f)| f.clone()).collect();
            let se = dcc::two_step_std_errors(&gf, &d).ok();
            dcc_entry = Some(DccEntry {
                a: d.params.a,
                b: d.params.b,
                se_a: se.map(|s| s.a),
                se_b: se.map(|s| s.b),
                loglik: d.loglik,
                b_identified: d.b_identified,
            });
        }
        if let Ok(t) = engle_sheppard(&z, p.report.engle_sheppard_lags) {
            es = Some(EngleSheppardEntry { statistic: t.statistic, df: t.df, lags: t.lags, p_value: t.p_value });
        }
    }
    if fits.is_empty() {
        return None;
    }
    Some(FirstWindow { start: w.start, end: w.end, garch: garch_entries, dcc: dcc_entry, engle_sheppard: es })
}

/// Table 3 over the samples in `dcc` mode, when the truth is known (static).
fn accuracy_of(series: &ModelSeries, fusion: &Fusion, truth: Truth) -> (Option<Accuracy>, Option<Improvement>) {
    let rows: Vec<usize> =
        (0..series.len()).filter(|&t| fusion.mode[t] == Mode::Dcc && fusion.rate[t].is_finite()).collect();
    let n = series.gyros.len();
    let average: Vec<f64> = rows
        .iter()
        .map(|&t| {
            let v: Vec<f64> = (0..n).map(|g| series.rates[g][t]).filter(|x| x.is_finite()).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        })
        .collect();
    let is_static = match truth {
        Truth::Static => true,
        Truth::Unknown => false,
        Truth::Auto => {
            let f = accuracy::figures(&average, series.rate_hz);
            f.is_some_and(|f| f.mean.abs() < 1.0 && f.std < 1.0)
        }
    };
    if !is_static || rows.len() < 8 {
        return (None, None);
    }
    // Allan figures assume contiguous samples: the dcc rows are usually one run per
    // segment; if there are several, they are concatenated (say so in the notes)
    let mut acc = Accuracy::new();
    let mut gyro_figs = Vec::new();
    for g in 0..n {
        let y: Vec<f64> = rows.iter().map(|&t| series.rates[g][t]).filter(|x| x.is_finite()).collect();
        if let Some(f) = accuracy::figures(&y, series.rate_hz) {
            gyro_figs.push(f.clone());
            acc.insert(series.gyros[g].clone(), f);
        }
    }
    let fused: Vec<f64> = rows.iter().map(|&t| fusion.rate[t]).collect();
    let (Some(avg), Some(dcc)) =
        (accuracy::figures(&average, series.rate_hz), accuracy::figures(&fused, series.rate_hz))
    else {
        return (None, None);
    };
    let refs: Vec<&accuracy::Figures> = gyro_figs.iter().collect();
    let imp = accuracy::improvement(&refs, &avg, &dcc);
    acc.insert("average".into(), avg);
    acc.insert("dcc".into(), dcc);
    (Some(acc), Some(imp))
}
