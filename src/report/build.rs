//! Assembling the report from the model series and the fusion.

use nalgebra::DMatrix;

use super::accuracy::{self, AllanEntry, ComparedRows, Figures, Improvement, MethodEntry};
use super::digest::{FusionDigest, MethodDigest, Straying};
use super::{
    faults, figures, ArchLmEntry, Conventions, DccEntry, DetectionSummary, EngleSheppardEntry, FirstWindow, GarchEntry,
    GarchValues, GyroHealth, InputInfo, Reference, Report, SegmentInfo, WindowSummary, REPORT_SCHEMA,
};
use crate::decimate::Decimated;
use crate::detect::Detection;
use crate::fusion::baseline::BaselineParameters;
use crate::fusion::errors::{motion_ratio, MOTION_RATIO};
use crate::fusion::method::Method;
use crate::fusion::rolling::WindowRecord;
use crate::io::csv::format_timestamp;
use crate::model::arch_lm::arch_lm;
use crate::model::dcc::{self, DccFitOptions};
use crate::model::engle_sheppard::engle_sheppard;
use crate::model::garch::{self, FitOptions};
use crate::pipeline::{Pipeline, Truth};
use crate::series::ModelSeries;

use super::recorded::RecordedRates;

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
    /// The recorded true rate (`truth = "reference"`).
    pub reference: Option<&'a Reference>,
}

/// Builds the report from the digest of every computed method's fusion (the run's own
/// among them) and the rates as recorded (`recorded`, no exclusions applied; read one gyro
/// at a time). `series` gives the timestamps, segments and gyros (its rates are not read).
/// Fails only if the temporary files cannot be read back.
///
/// # Panics
/// If the digest has no part for its primary method.
pub fn build(
    series: &ModelSeries,
    recorded: &mut RecordedRates,
    digest: &mut FusionDigest,
    ctx: ReportInput,
) -> std::io::Result<Report> {
    let p = ctx.pipeline;
    let primary = digest.primary;
    let methods_run: Vec<Method> = digest.methods.iter().map(|d| d.method).collect();
    assert!(methods_run.contains(&primary), "the run's method was computed");
    let rolling_method = rolling_source(&methods_run, primary);
    let mut summary = WindowSummary::default();
    // (the digest keeps the windows of `rolling_method`)
    let windows = digest.windows.take();
    if let Some(w) = &windows {
        summary.fitted = w.fitted;
        summary.fallback_previous = w.fallback_previous;
        summary.fallback_average = w.fallback_average;
    }
    if let Some(r) = rolling_method.and_then(|m| digest.method(m)) {
        summary.samples_dcc = r.modes[0];
        summary.samples_warmup = r.modes[1];
        summary.samples_fallback = r.modes[2];
        summary.samples_dominated = r.dominated;
    }
    let traces = digest.traces();
    // the simple average of the recording, when the `average` method did not compute it:
    // its trace, and its values at the compared rows for Table 3
    let (simple_trace, simple) = match traces.average.is_none() {
        true => (
            recorded.average()?.map(|s| Decimated::of(&s, &traces.buckets)),
            match p.report.truth {
                Truth::Unknown => None, // no Table 3
                _ => recorded.average_at(&digest.compared_rows)?,
            },
        ),
        false => (None, None),
    };
    let first = windows.as_ref().and_then(|w| w.first_fitted.clone());
    let mut notes = ctx.notes;
    let mut table = match Table3Builder::new(series, digest, simple, p.report.truth, ctx.reference)? {
        Ok(t) => Some(t),
        Err(note) => {
            notes.extend(note);
            None
        }
    };
    // what the report reads of each gyro, one column of the series in memory at a time
    let (mut arch, mut gyro_traces, mut first_rows) = (Vec::new(), Vec::new(), Vec::new());
    for (g, name) in series.gyros.iter().enumerate() {
        if let Some(t) = table.as_mut() {
            let y = recorded.gyro_at(g, &digest.compared_rows)?;
            t.add_gyro(name, y);
        }
        let y = recorded.gyro(g)?;
        gyro_traces.push(Decimated::of(&y, &traces.buckets));
        first_rows.push(first.as_ref().filter(|w| w.gyros[g].excluded.is_none()).map(|w| y[w.start..w.end].to_vec()));
        arch.extend(arch_lm_entry(name, y, p.report.arch_lm_lags));
    }
    // a method that strays from the array is left out of the comparison, loudly if it is
    // the run's own
    let straying = digest.straying();
    let left_out = |m: Method| straying.iter().find(|s| s.method == m).map(left_out_reason);
    for s in &straying {
        let what =
            if s.method == primary { "the run's method, whose output this is" } else { "left out of the comparison" };
        notes.push(format!("{} ({what}): {}", s.method, left_out_reason(s)));
    }
    let table = match table {
        Some(t) => match t.finish(digest, &straying)? {
            Finished::Table(t) => Some(t),
            Finished::None => None,
            Finished::Moving { ratio } => {
                notes.push(format!(
                    "no accuracy figures: the array moves (the simple average varies {ratio:.3e} times as much as \
                     the gyros' differences explain, more than {MOTION_RATIO}); give the true rate to compare the \
                     methods (--truth COLUMN or FILE, report.reference)"
                ));
                None
            }
        },
        None => None,
    };
    if let Some(t) = &table {
        if t.compared.runs > 1 {
            notes.push(format!(
                "accuracy figures concatenate {} separate runs of compared samples (gaps between them)",
                t.compared.runs
            ));
        }
    }
    let rolling = rolling_method.and_then(|m| digest.method(m));
    let mut faults = ctx.detection.map(|d| faults::from_detection(series, d)).unwrap_or_default();
    let (window_count, window_estimates) = match windows {
        Some(w) => {
            let count = w.len();
            faults.extend(w.faults.finish(series, ctx.detection.is_none()));
            (count, w.estimates.finish(&series.gyros)?)
        }
        None => (0, None),
    };
    faults.sort_by(|a, b| a.start_ns.cmp(&b.start_ns).then_with(|| a.gyro.cmp(&b.gyro)));
    let average = match (&traces.average, simple_trace) {
        (Some(a), _) => a.clone(),
        (None, Some(s)) => s,
        (None, None) => unreachable!("computed above without the average method"),
    };
    let figures = figures::figure_data(
        series,
        &gyro_traces,
        primary,
        &traces,
        &average,
        rolling.map(|r| (r.method, r.conditional.as_ref())),
        &faults,
    );
    let methods = digest
        .methods
        .iter()
        .map(|d| {
            let row = table.as_ref().and_then(|t| t.methods.iter().find(|m| m.0 == d.method));
            MethodEntry {
                method: d.method.name().into(),
                description: d.method.citation().into(),
                primary: d.method == primary,
                figures: row.map(|r| r.1.clone()),
                improvement: row.map(|r| r.2.clone()),
                fallback_samples: if table.is_some() { d.compared_fallbacks } else { 0 },
                left_out: left_out(d.method),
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
    Ok(Report {
        schema: REPORT_SCHEMA.into(),
        gyrofuse_version: env!("CARGO_PKG_VERSION").into(),
        input: ctx.input,
        gyros: series.gyros.clone(),
        model_rate_hz: series.rate_hz,
        samples: series.len(),
        windows: window_count,
        window_summary: summary,
        segments: series
            .segments
            .iter()
            .map(|s| SegmentInfo {
                start: s.start,
                end: s.end,
                start_time: format_timestamp(series.timestamps.at(s.start)),
            })
            .collect(),
        arch_lm: arch,
        first_window: first.as_ref().and_then(|w| first_window(series, w, &first_rows, p)),
        accuracy,
        improvement_factor,
        faults,
        notes,
        method: primary.name().into(),
        methods,
        compared,
        verdict,
        allan,
        window_estimates,
        baselines: ctx.baselines,
        conventions: Conventions::default(),
        figures,
        detection: ctx.detection.map(|d| detection_summary(series, d, p)),
        health: ctx.detection.filter(|_| p.detect.drift_and_burst).map(|d| health(series, d)),
    })
}

/// Each gyro's [`GyroHealth`] from the detection's largest statistics.
fn health(series: &ModelSeries, d: &Detection) -> Vec<GyroHealth> {
    let at = |row: Option<usize>| row.and_then(|t| series.timestamps.get(t)).map(format_timestamp);
    series
        .gyros
        .iter()
        .zip(&d.health)
        .map(|(g, h)| GyroHealth {
            gyro: g.clone(),
            bias_drift: h.drift,
            bias_drift_at: at(h.drift_row),
            noise_burst: h.burst,
            noise_burst_at: at(h.burst_row),
            excess_noise: h.peer,
            excess_noise_at: at(h.peer_row),
            status: GyroHealth::status_of(h.worst().1).into(),
        })
        .collect()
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
        excluded_samples: series.gyros.iter().zip(&d.excluded).map(|(g, e)| (g.clone(), e.count())).collect(),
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

/// Engle's ARCH-LM test on a gyro's recorded rates (missing samples left out), demeaned
/// (in place: a day's column is not copied).
fn arch_lm_entry(gyro: &str, mut y: Vec<f64>, lags: usize) -> Option<ArchLmEntry> {
    y.retain(|x| x.is_finite());
    let m = y.iter().sum::<f64>() / y.len().max(1) as f64;
    y.iter_mut().for_each(|x| *x -= m);
    arch_lm(&y, lags).ok().map(|t| ArchLmEntry {
        gyro: gyro.to_string(),
        lags: t.lags,
        statistic: t.statistic,
        p_value: t.p_value,
        nobs: t.nobs,
    })
}

/// Re-estimates the first fitted window `w` with standard errors and runs the
/// Engle-Sheppard test on its standardised residuals; `rows` holds each gyro's rates over
/// the window (`None` for the gyros the window left out).
fn first_window(
    series: &ModelSeries,
    w: &WindowRecord,
    rows: &[Option<Vec<f64>>],
    p: &Pipeline,
) -> Option<FirstWindow> {
    let spec = p.model.garch_spec();
    let mut fits = Vec::new();
    let mut names = Vec::new();
    for (g, gw) in w.gyros.iter().enumerate() {
        let Some(y) = rows[g].as_deref() else { continue };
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
                    .filter(&f.spec, rows[*g].as_deref().expect("fitted"), f.backcast)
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

/// What [`Table3Builder::finish`] gives.
enum Finished {
    /// Table 3.
    Table(Table3),
    /// No figures could be computed.
    None,
    /// `truth = "auto"` found the array moving: the ratio of [`MOTION_RATIO`]
    /// (`truth = "auto"` takes a recording for one at rest only below it).
    Moving { ratio: f64 },
}

/// Table 3 and the Allan curves.
struct Table3 {
    compared: ComparedRows,
    accuracy: accuracy::Accuracy,
    /// Per method: figures and improvement factors.
    methods: Vec<(Method, Figures, Improvement)>,
    allan: Vec<AllanEntry>,
}

/// Table 3 over the compared samples (every method has a value, none in warm-up), built
/// when the truth is known (static, or recorded): the average and the compared rows
/// first, then each gyro's figures as its rates are read back, then every method's.
struct Table3Builder {
    compared: ComparedRows,
    /// Against a recorded truth: where it has a value among the compared samples, and its
    /// value there (the figures are of the errors, output minus truth).
    truth: Option<(Vec<bool>, Vec<f64>)>,
    /// The simple average's figures at the compared rows.
    average: Option<Figures>,
    rate_hz: f64,
    accuracy: accuracy::Accuracy,
    allan: Vec<AllanEntry>,
    gyro_figures: Vec<Figures>,
    /// Whether the truth is `auto` (the motion check of [`MOTION_RATIO`] applies).
    auto: bool,
}

impl Table3Builder {
    /// `Err` unless Table 3 is computed, with a note saying why when the report should;
    /// `simple` is the recording's simple average at the compared rows when the `average`
    /// method was not computed.
    fn new(
        series: &ModelSeries,
        digest: &mut FusionDigest,
        simple: Option<Vec<f64>>,
        truth: Truth,
        reference: Option<&Reference>,
    ) -> std::io::Result<Result<Self, Option<String>>> {
        if truth == Truth::Unknown || (truth == Truth::Reference && reference.is_none()) {
            return Ok(Err(None));
        }
        let rows = &digest.compared_rows;
        // the recorded truth at the compared rows, and which of them it covers
        let recorded_truth = reference.map(|r| {
            let at: Vec<f64> = rows.iter().flat_map(|rg| r.rate[rg.clone()].iter().copied()).collect();
            (at.iter().map(|v| v.is_finite()).collect::<Vec<bool>>(), at)
        });
        // the simple average as the run computed it (over the gyros the detection kept)
        let average: Vec<f64> = match (digest.methods.iter_mut().find(|d| d.method == Method::Average), simple) {
            (Some(d), _) => spilled(d)?,
            (None, Some(at_rows)) => at_rows,
            (None, None) => unreachable!("the simple average is given without the average method"),
        };
        let average = errors(&recorded_truth, average);
        let samples = average.len();
        let figures = accuracy::figures(average, series.rate_hz);
        if truth == Truth::Auto {
            if let Some(f) = figures.as_ref().filter(|f| !(f.mean.abs() < 1.0 && f.std < 1.0)) {
                return Ok(Err(Some(format!(
                    "no accuracy figures: the array is not at rest (the simple average's mean is {:.3} deg/s and its \
                     1-sigma {:.3} deg/s), so its errors cannot be told from the motion; give the true rate to compare \
                     the methods (--truth COLUMN or FILE, report.reference)",
                    f.mean, f.std
                ))));
            }
        }
        if samples < 8 {
            return Ok(Err(None));
        }
        // the compared rows the truth covers: a run of them that crosses a segment start, or
        // that the truth interrupts, counts as two
        let mut kept = Vec::new();
        let mut k = 0;
        for r in rows {
            let mut run_start = None;
            for row in r.clone() {
                let has = recorded_truth.as_ref().is_none_or(|(mask, _)| mask[k]);
                k += 1;
                match (has, run_start) {
                    (true, None) => run_start = Some(row),
                    (false, Some(s)) => {
                        kept.push(s..row);
                        run_start = None;
                    }
                    _ => {}
                }
            }
            if let Some(s) = run_start {
                kept.push(s..r.end);
            }
        }
        let runs = kept
            .iter()
            .map(|r| 1 + series.segments.iter().filter(|s| r.start < s.start && s.start < r.end).count())
            .sum();
        let (Some(first), Some(last)) = (kept.first().map(|r| r.start), kept.last().map(|r| r.end - 1)) else {
            return Ok(Err(None));
        };
        let compared = ComparedRows {
            samples,
            start_time: format_timestamp(series.timestamps.at(first)),
            end_time: format_timestamp(series.timestamps.at(last)),
            runs,
            truth: match reference {
                Some(r) => format!("recorded: {}", r.describes),
                None => "static: the true rate is 0".into(),
            },
        };
        Ok(Ok(Table3Builder {
            compared,
            truth: recorded_truth,
            average: figures,
            rate_hz: series.rate_hz,
            accuracy: accuracy::Accuracy::new(),
            allan: Vec::new(),
            gyro_figures: Vec::new(),
            auto: truth == Truth::Auto,
        }))
    }

    /// Adds gyro `name`'s figures from its rates at the compared rows, `y` (in gyro order).
    fn add_gyro(&mut self, name: &str, y: Vec<f64>) {
        // Allan figures assume contiguous samples: the compared rows are usually one run per
        // segment; if there are several, they are concatenated (the notes say so)
        let mut y = errors(&self.truth, y);
        y.retain(|x| x.is_finite());
        if let Some((f, a)) = accuracy::analyse(name, "gyro", y, self.rate_hz) {
            self.gyro_figures.push(f.clone());
            self.accuracy.insert(name.to_string(), f);
            self.allan.push(a);
        }
    }

    /// Adds every method's figures (but those `straying`) and the improvement factors,
    /// unless `truth = "auto"` finds the array moving ([`motion_ratio`]).
    fn finish(self, digest: &mut FusionDigest, straying: &[Straying]) -> std::io::Result<Finished> {
        let Table3Builder { compared, truth, average, rate_hz, mut accuracy, mut allan, gyro_figures, auto } = self;
        let Some(avg) = average else { return Ok(Finished::None) };
        // (one gyro, or gyros that never differ, cannot tell)
        let mean_var = gyro_figures.iter().map(|f| f.std * f.std).sum::<f64>() / gyro_figures.len().max(1) as f64;
        if let (true, Some(ratio)) = (auto && gyro_figures.len() >= 2, motion_ratio(avg.std * avg.std, mean_var)) {
            if !(ratio <= MOTION_RATIO) {
                return Ok(Finished::Moving { ratio });
            }
        }
        let refs: Vec<&Figures> = gyro_figures.iter().collect();
        let mut methods = Vec::new();
        for d in digest.methods.iter_mut().filter(|d| straying.iter().all(|s| s.method != d.method)) {
            let y = errors(&truth, spilled(d)?);
            if let Some((fig, a)) = accuracy::analyse(d.method.name(), "method", y, rate_hz) {
                let imp = accuracy::improvement(&refs, &avg, &fig);
                accuracy.insert(d.method.name().into(), fig.clone());
                allan.push(a);
                methods.push((d.method, fig, imp));
            }
        }
        if !accuracy.contains_key("average") {
            accuracy.insert("average".into(), avg);
        }
        Ok(Finished::Table(Table3 { compared, accuracy, methods, allan }))
    }
}

/// Why a method is left out ([`Straying`]), for the notes and its `left_out`.
fn left_out_reason(s: &Straying) -> String {
    format!(
        "its output strays from what the gyros agree on (RMS {:.3e} deg/s from their per-sample median, against \
         {:.3e} for a typical gyro): its model cannot follow this recording{}; no accuracy figures",
        s.rms,
        s.gyros_rms,
        match s.method {
            Method::KalmanRw | Method::KalmanMarkov => {
                " (its rate model is the calibration span's, and the motion after the span breaks it)"
            }
            Method::StaticOlc => " (its weights are the calibration span's)",
            _ => "",
        }
    )
}

/// The errors of an output `y` at the compared rows: `y` itself against a static truth,
/// else `y` minus the recorded truth where it has a value (the other rows left out, the
/// same for every series).
fn errors(truth: &Option<(Vec<bool>, Vec<f64>)>, y: Vec<f64>) -> Vec<f64> {
    match truth {
        None => y,
        Some((has, at)) => y.iter().zip(at).zip(has).filter(|(_, &h)| h).map(|((y, t), _)| y - t).collect(),
    }
}

/// A method's output at the compared rows.
fn spilled(d: &mut MethodDigest) -> std::io::Result<Vec<f64>> {
    d.compared.as_mut().expect("spilled unless the truth is unknown").read_all()
}
