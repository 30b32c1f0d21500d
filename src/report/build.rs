//! Assembling the report from the model series and the fusion.

use nalgebra::DMatrix;

use super::accuracy::{self, AllanEntry, ComparedRows, Figures, Improvement, MethodEntry};
use super::{
    distribution, faults, figures, ArchLmEntry, Conventions, DccEntry, DetectionSummary, EngleSheppardEntry,
    FirstWindow, GarchEntry, GarchValues, InputInfo, Report, SegmentInfo, WindowSummary, REPORT_SCHEMA,
};
use crate::detect::Detection;
use crate::fusion::baseline::BaselineParameters;
use crate::fusion::method::Method;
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
    /// Notes from reading, resampling and the methods.
    pub notes: Vec<String>,
    /// What the calibration-span baselines used (when any ran).
    pub baselines: Option<BaselineParameters>,
    /// What the fault detection found (when it ran).
    pub detection: Option<&'a Detection>,
}

/// Builds the report from the fusions of every computed method; `primary` is the run's.
///
/// # Panics
/// If `fusions` has no fusion of `primary`.
pub fn build(series: &ModelSeries, fusions: &[Fusion], primary: Method, ctx: ReportInput) -> Report {
    let p = ctx.pipeline;
    let main = fusions.iter().find(|f| f.method == primary).expect("the run's method was computed");
    let find = |m: Method| fusions.iter().find(|f| f.method == m);
    let methods_run: Vec<Method> = fusions.iter().map(|f| f.method).collect();
    let rolling = rolling_source(&methods_run, primary).and_then(find);
    let mut summary = WindowSummary::default();
    if let Some(r) = rolling {
        for w in &r.windows {
            match w.outcome {
                Outcome::Fitted => summary.fitted += 1,
                Outcome::FallbackPrevious { .. } => summary.fallback_previous += 1,
                Outcome::FallbackAverage => summary.fallback_average += 1,
            }
        }
        for m in &r.mode {
            match m {
                Mode::Model => summary.samples_dcc += 1,
                Mode::Warmup => summary.samples_warmup += 1,
                Mode::Fallback => summary.samples_fallback += 1,
            }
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
    let mut notes = ctx.notes;
    let table = table3(series, fusions, p.report.truth);
    if let Some(t) = &table {
        if t.compared.runs > 1 {
            notes.push(format!(
                "accuracy figures concatenate {} separate runs of compared samples (gaps between them)",
                t.compared.runs
            ));
        }
    }
    let average = find(Method::Average).map(|f| f.rate.clone()).unwrap_or_else(|| simple_average(series));
    let mut faults = ctx.detection.map(|d| faults::from_detection(series, d)).unwrap_or_default();
    faults.extend(faults::from_fusion(
        series,
        if main.windows.is_empty() { rolling.unwrap_or(main) } else { main },
        ctx.detection.is_none(),
    ));
    faults.sort_by(|a, b| a.start_ns.cmp(&b.start_ns).then_with(|| a.gyro.cmp(&b.gyro)));
    let figures = figures::figure_data(series, main, rolling, &average, &faults);
    let methods = fusions
        .iter()
        .map(|f| {
            let row = table.as_ref().and_then(|t| t.methods.iter().find(|m| m.0 == f.method));
            MethodEntry {
                method: f.method.name().into(),
                description: f.method.citation().into(),
                primary: f.method == primary,
                figures: row.map(|r| r.1.clone()),
                improvement: row.map(|r| r.2.clone()),
                fallback_samples: table
                    .as_ref()
                    .map_or(0, |t| t.rows.iter().filter(|&&r| f.mode[r] == Mode::Fallback).count()),
            }
        })
        .collect();
    let (accuracy, improvement_factor, compared, verdict, allan) = match table {
        Some(t) => {
            let imp = t.methods.iter().find(|m| m.0 == primary).map(|m| m.2.clone());
            let named: Vec<(String, Figures)> =
                t.methods.iter().map(|m| (m.0.name().to_string(), m.1.clone())).collect();
            (Some(t.accuracy), imp, Some(t.compared), accuracy::verdict(&named, primary.name()), t.allan)
        }
        None => (None, None, None, None, Vec::new()),
    };
    Report {
        schema: REPORT_SCHEMA.into(),
        gyrofuse_version: env!("CARGO_PKG_VERSION").into(),
        input: ctx.input,
        gyros: series.gyros.clone(),
        model_rate_hz: series.rate_hz,
        samples: series.len(),
        windows: rolling.map_or(0, |r| r.windows.len()),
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
        first_window: rolling.and_then(|r| first_window(series, r, p)),
        accuracy,
        improvement_factor,
        faults,
        notes,
        method: primary.name().into(),
        methods,
        compared,
        verdict,
        allan,
        window_estimates: rolling.and_then(|r| distribution::window_estimates(&series.gyros, r)),
        baselines: ctx.baselines,
        conventions: Conventions::default(),
        figures,
        detection: ctx.detection.map(|d| detection_summary(series, d, p)),
    }
}

fn detection_summary(series: &ModelSeries, d: &Detection, p: &Pipeline) -> DetectionSummary {
    let mut by_kind = std::collections::BTreeMap::new();
    for f in &d.faults {
        *by_kind.entry(f.kind.name().to_string()).or_insert(0) += 1;
    }
    DetectionSummary {
        false_alarms_per_day: p.detect.false_alarms_per_day,
        thresholds: d.thresholds,
        faults_by_kind: by_kind,
        excluded_samples: series
            .gyros
            .iter()
            .zip(&d.excluded)
            .map(|(g, e)| (g.clone(), e.iter().filter(|x| **x).count()))
            .collect(),
        degraded_samples: d.degraded_rows,
    }
}

/// The rolling method behind Table 2, the window counts and Figs. 5-6: the run's own if it
/// is one, else DCC, else CCC (if computed).
pub fn rolling_source(methods: &[Method], primary: Method) -> Option<Method> {
    if primary.is_rolling() {
        return Some(primary);
    }
    [Method::Dcc, Method::Ccc].into_iter().find(|m| methods.contains(m))
}

/// The simple mean of the gyros present at each sample.
fn simple_average(series: &ModelSeries) -> Vec<f64> {
    crate::fusion::baseline::average::fuse(series, crate::fusion::rolling::Keep::Comparison { figures: false }).rate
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
            params: GarchValues::of(&f.params),
            loglik: f.loglik,
            se: f.std_err_robust.as_ref().map(GarchValues::of),
            status: f.status.name().into(),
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

/// Table 3 and the Allan curves.
struct Table3 {
    rows: Vec<usize>,
    compared: ComparedRows,
    accuracy: accuracy::Accuracy,
    /// Per method: figures and improvement factors.
    methods: Vec<(Method, Figures, Improvement)>,
    allan: Vec<AllanEntry>,
}

/// Table 3 over the compared samples (every method has a value, none in warm-up), when the
/// truth is known (static).
fn table3(series: &ModelSeries, fusions: &[Fusion], truth: Truth) -> Option<Table3> {
    let rows: Vec<usize> = (0..series.len())
        .filter(|&t| fusions.iter().all(|f| f.mode[t] != Mode::Warmup && f.rate[t].is_finite()))
        .collect();
    let n = series.gyros.len();
    // the simple average as the run computed it (over the gyros the detection kept)
    let average: Vec<f64> = {
        let computed = fusions.iter().find(|f| f.method == Method::Average).map(|f| f.rate.clone());
        let all = computed.unwrap_or_else(|| simple_average(series));
        rows.iter().map(|&t| all[t]).collect()
    };
    let is_static = match truth {
        Truth::Static => true,
        Truth::Unknown => false,
        Truth::Auto => accuracy::figures(&average, series.rate_hz).is_some_and(|f| f.mean.abs() < 1.0 && f.std < 1.0),
    };
    if !is_static || rows.len() < 8 {
        return None;
    }
    let runs = (0..rows.len())
        .filter(|&i| i == 0 || rows[i] != rows[i - 1] + 1 || series.segments.iter().any(|s| s.start == rows[i]))
        .count();
    let compared = ComparedRows {
        samples: rows.len(),
        start_time: format_timestamp(series.timestamps[rows[0]]),
        end_time: format_timestamp(series.timestamps[*rows.last().expect("rows")]),
        runs,
    };
    // Allan figures assume contiguous samples: the compared rows are usually one run per
    // segment; if there are several, they are concatenated (the notes say so)
    let mut acc = accuracy::Accuracy::new();
    let mut allan = Vec::new();
    let mut gyro_figs = Vec::new();
    for g in 0..n {
        let y: Vec<f64> = rows.iter().map(|&t| series.rates[g][t]).filter(|x| x.is_finite()).collect();
        if let Some((f, a)) = accuracy::analyse(&series.gyros[g], "gyro", &y, series.rate_hz) {
            gyro_figs.push(f.clone());
            acc.insert(series.gyros[g].clone(), f);
            allan.push(a);
        }
    }
    let avg = accuracy::figures(&average, series.rate_hz)?;
    let refs: Vec<&Figures> = gyro_figs.iter().collect();
    let mut methods = Vec::new();
    for f in fusions {
        let y: Vec<f64> = rows.iter().map(|&t| f.rate[t]).collect();
        if let Some((fig, a)) = accuracy::analyse(f.method.name(), "method", &y, series.rate_hz) {
            let imp = accuracy::improvement(&refs, &avg, &fig);
            acc.insert(f.method.name().into(), fig.clone());
            allan.push(a);
            methods.push((f.method, fig, imp));
        }
    }
    if !acc.contains_key("average") {
        acc.insert("average".into(), avg);
    }
    Some(Table3 { rows, compared, accuracy: acc, methods, allan })
}
