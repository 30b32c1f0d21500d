//! Rolling DCC-GARCH estimation and causal minimum-variance fusion (METHOD.md sections 5-6).
//!
//! Within each gap-free segment, window `k` is estimated on model samples `[k - W, k)` and
//! its parameters filter `h` and `Q` forward over the next `step` samples, whose weights
//! come from the one-step-ahead `H_{t|t-1}`: nothing after `t - 1` enters the weight of `t`.
//! Before the first window of a segment there is no model and the output is the simple
//! average (mode `warmup`).
//!
//! Estimation runs in parallel over shards of `shard_windows` consecutive windows (a
//! setting, not the thread count). Inside a shard each window is warm-started from the
//! previous one and also cold multi-started, so that a warm start does not settle in a
//! worse local optimum; the cold runs stop early once a generous extrapolation of their
//! local Newton model (twice the decrement) cannot beat the warm optimum, or once they
//! reach its basin (a safeguard, not a proof, on a multimodal likelihood). A second,
//! sequential pass ([`RollingFuser`], block by block if the caller likes) turns the
//! estimates into weights; a window whose fit failed uses the last good window's model
//! (or, if there is none, the simple average) and is marked `fallback`. Nothing depends on the number of threads, so the output is byte-identical
//! for any of them.
//!
//! What the models describe is [`RollingOptions::errors`]: by default each gyro's error
//! against the array's per-sample consensus, with the identifying tilt in the weights
//! ([`crate::fusion::errors`]); the weights are always applied to the outputs.
//!
//! Gyros with missing samples in a window, or with a constant (stuck) output, are left out
//! of that window's model and get weight 0; a missing sample inside the filtered block is
//! handled by the recursions' expectations and that gyro is left out of that step's weights.

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::decimate::{Buckets, Decimated, Decimator};
use crate::fusion::errors::{self, row_consensus, ErrorModel};
use crate::fusion::fuser::{fuse_whole, Fuser};
use crate::fusion::level::LevelWeights;
use crate::fusion::method::Method;
use crate::fusion::weights::{objective, solve_clarabel_tilted, ActiveSetSolver};
use crate::model::dcc::{self, DccFitOptions, DccParams, DccRecursion, DccSpec, DccStart};
use crate::model::garch::{self, FitOptions, GarchParams, GarchRecursion, GarchSpec, Start};
use crate::series::{ModelSeries, Segment};

/// Settings of the rolling estimation.
#[derive(Debug, Clone, PartialEq)]
pub struct RollingOptions {
    /// Estimation window, samples.
    pub window: usize,
    /// Samples between estimations.
    pub step: usize,
    /// Windows per parallel shard.
    pub shard_windows: usize,
    /// Per-gyro model.
    pub garch: GarchSpec,
    /// Correlation model.
    pub dcc: DccSpec,
    /// Largest weight per gyro (1: the fast solver).
    pub max_weight: f64,
    /// Dynamic (DCC) or constant (CCC) correlation. Estimation fits the DCC only for
    /// `Dynamic`; estimates made for `Dynamic` can be fused with `Constant` too.
    pub correlation: Correlation,
    /// What the models describe: the gyros' errors against the array's consensus, or
    /// (the paper, static recordings only) their outputs.
    pub errors: ErrorModel,
    /// Weigh each gyro's output less its relative bias (its window's mean deviation from
    /// the included gyros' mean), so that weights moving from row to row do not carry the
    /// gyros' different biases into the fused rate as noise; the rate keeps the level of
    /// slowly moving weights instead ([`LevelWeights`]). False: `sum w_i y_i`, the paper's.
    pub remove_relative_biases: bool,
}

/// The correlation model of the rolling fusion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Correlation {
    /// DCC(1,1): correlations move with the news (the paper's method).
    #[default]
    Dynamic,
    /// CCC: one correlation matrix per window (`Qbar` normalised; DCC with `a = b = 0`).
    Constant,
}

impl Correlation {
    /// The fusion method this correlation model gives.
    pub fn method(self) -> Method {
        match self {
            Correlation::Dynamic => Method::Dcc,
            Correlation::Constant => Method::Ccc,
        }
    }
}

impl Default for RollingOptions {
    fn default() -> Self {
        RollingOptions {
            window: 360,
            step: 30,
            shard_windows: 12,
            garch: GarchSpec::default(),
            dcc: DccSpec::default(),
            max_weight: 1.0,
            correlation: Correlation::Dynamic,
            errors: ErrorModel::default(),
            remove_relative_biases: true,
        }
    }
}

/// How an output sample was produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The method's model (for the rolling methods: weights of a fitted window).
    Model,
    /// Before the method has a model (the first window of a segment, or the calibration
    /// span of a baseline): simple average.
    Warmup,
    /// The window's fit failed: the last good window's model, or the simple average.
    Fallback,
}

impl Mode {
    /// The name written in the `mode` column: the method's name for [`Mode::Model`].
    pub fn name(self, method: Method) -> &'static str {
        match self {
            Mode::Model => method.name(),
            Mode::Warmup => "warmup",
            Mode::Fallback => "fallback",
        }
    }
}

/// One gyro in one window.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroWindow {
    /// Estimates (absent when the gyro was left out).
    pub params: Option<GarchParams>,
    /// Log-likelihood (NaN when left out).
    pub loglik: f64,
    /// Whether the fit converged.
    pub converged: bool,
    /// Why the gyro was left out, if it was.
    pub excluded: Option<String>,
    /// Its relative scale-factor error against the array's median gyro, as the window's
    /// motion shows it (consensus errors; 0 when not seen, or for outputs).
    pub scale_error: f64,
}

/// What became of a window.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Fitted; its weights are used.
    Fitted,
    /// Failed; the model of window `from` (an earlier index) was carried on.
    FallbackPrevious {
        /// Index of the window whose model was used.
        from: usize,
    },
    /// Failed with no earlier model: simple average.
    FallbackAverage,
}

/// One estimation window.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowRecord {
    /// Estimation rows `[start, end)` of the model series.
    pub start: usize,
    /// End of the estimation rows.
    pub end: usize,
    /// Rows whose weights come from this window: `[end, cover_end)`.
    pub cover_end: usize,
    /// Per gyro.
    pub gyros: Vec<GyroWindow>,
    /// DCC estimates (absent if not fitted).
    pub dcc: Option<DccParams>,
    /// DCC correlation log-likelihood.
    pub dcc_loglik: f64,
    /// Whether the DCC fit converged.
    pub dcc_converged: bool,
    /// Used, or replaced by a fallback.
    pub outcome: Outcome,
    /// Why the window failed, if it did.
    pub failure: Option<String>,
}

/// The fused output of one method over the model series, or over a block of its rows
/// (see [`Fusion::start`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Fusion {
    /// The method that produced it.
    pub method: Method,
    /// The series row of the first entry: 0 for a whole series, the block's first row for
    /// a fusion advanced block by block (see [`crate::fusion::fuser`]). The per-row
    /// methods below take series rows.
    pub start: usize,
    /// Fused rate per model sample, deg/s.
    pub rate: Vec<f64>,
    /// The method's variance of the fused rate per sample, (deg/s)^2 (NaN without a
    /// model, or where the errors' identified covariance gives none that is positive):
    /// `w'Hw` for the weighting methods, the posterior rate variance for the
    /// Kalman filters. Empty unless [`Keep::All`].
    pub variance: Vec<f64>,
    /// How each sample was produced.
    pub mode: Vec<Mode>,
    /// Weights, one column per gyro (see each method for their meaning). Empty unless
    /// [`Keep::All`].
    pub weights: Vec<Vec<f64>>,
    /// Per sample, what the weights took out of the weighted outputs for the gyros'
    /// relative biases, `sum (w_i - wbar_i) beta_i` ([`LevelWeights`]; 0 where nothing
    /// was, see [`RollingOptions::remove_relative_biases`]): the rate is `sum w_i y_i`
    /// less this. Empty unless [`Keep::All`].
    pub bias_removed: Vec<f64>,
    /// Every window in time order whose covered rows end in this fusion's rows (empty for
    /// methods without windows, and unless the fusion keeps its figures, see [`Keep`]).
    pub windows: Vec<WindowRecord>,
    /// The one-step-ahead conditional standard deviations and correlations behind the
    /// weights, decimated for the figures (rolling methods that keep their figures only).
    pub conditional: Option<Conditional>,
    /// Gyros usable per sample (present and not excluded by the fault detection); empty
    /// until [`Fusion::set_usable`].
    pub usable: Vec<u16>,
}

/// What a fusion keeps besides its rate and modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// Everything: the run's own method (weights, variances, window records, the
    /// conditional covariances of the figures).
    All,
    /// What the comparison of methods reads: the rate and modes, and with `figures` the
    /// window records and conditional covariances (the report draws and counts those of
    /// one rolling method). A 24 h run compares six methods in little memory.
    Comparison {
        /// Keep the windows and conditional covariances too.
        figures: bool,
    },
}

impl Keep {
    fn weights(self) -> bool {
        self == Keep::All
    }

    fn figures(self) -> bool {
        matches!(self, Keep::All | Keep::Comparison { figures: true })
    }
}

impl Fusion {
    /// A fusion of `rows` samples of `n` gyros with nothing filled in yet (every row in
    /// warmup, rate NaN), keeping what `keep` says (weights and variances stay empty
    /// otherwise, and writing them does nothing).
    pub fn empty(method: Method, n: usize, rows: usize, keep: Keep) -> Fusion {
        Fusion::block(method, n, 0..rows, keep)
    }

    /// [`Fusion::empty`] for the series rows `rows` only.
    ///
    /// # Panics
    /// If `rows` runs backwards (a fuser asked to go back).
    pub fn block(method: Method, n: usize, rows: std::ops::Range<usize>, keep: Keep) -> Fusion {
        assert!(rows.start <= rows.end, "rows {rows:?} run backwards");
        let len = rows.len();
        let (weights, variance, bias_removed) = if keep.weights() {
            (vec![vec![0.0; len]; n], vec![f64::NAN; len], vec![0.0; len])
        } else {
            (Vec::new(), Vec::new(), Vec::new())
        };
        Fusion {
            method,
            start: rows.start,
            rate: vec![f64::NAN; len],
            variance,
            mode: vec![Mode::Warmup; len],
            weights,
            bias_removed,
            windows: Vec::new(),
            conditional: None,
            usable: Vec::new(),
        }
    }

    /// One past the last series row held.
    pub fn end(&self) -> usize {
        self.start + self.mode.len()
    }

    /// Appends the block that follows this one (its rows, windows and usable counts).
    ///
    /// # Panics
    /// If `next` does not start where this fusion ends, or is of another method.
    pub fn append(&mut self, next: Fusion) {
        assert_eq!((next.start, next.method), (self.end(), self.method), "blocks of one method, in order");
        self.rate.extend(next.rate);
        self.variance.extend(next.variance);
        self.bias_removed.extend(next.bias_removed);
        self.mode.extend(next.mode);
        for (w, nw) in self.weights.iter_mut().zip(next.weights) {
            w.extend(nw);
        }
        self.windows.extend(next.windows);
        self.usable.extend(next.usable);
    }

    /// Sets the weight of gyro `g` at row `t` (if weights are kept).
    pub fn set_weight(&mut self, g: usize, t: usize, w: f64) {
        let i = t - self.start;
        if let Some(col) = self.weights.get_mut(g) {
            col[i] = w;
        }
    }

    /// Sets what row `t`'s weights took out as relative biases (if weights are kept).
    pub fn set_bias_removed(&mut self, t: usize, b: f64) {
        if let Some(x) = self.bias_removed.get_mut(t - self.start) {
            *x = b;
        }
    }

    /// Sets the fused variance of row `t` (if variances are kept).
    pub fn set_variance(&mut self, t: usize, v: f64) {
        if let Some(x) = self.variance.get_mut(t - self.start) {
            *x = v;
        }
    }

    /// Counts the usable gyros of every sample held, from `series` (the series the fusion
    /// saw, with excluded samples missing), for the `degraded` modes.
    pub fn set_usable(&mut self, series: &ModelSeries) {
        self.usable =
            (self.start..self.end()).map(|t| series.rates.iter().filter(|r| r[t].is_finite()).count() as u16).collect();
    }

    /// The `mode` column value of row `t`: the method's name, or `degraded_<k>_of_<n>`
    /// when only `k` of the `n` gyros were usable; `warmup`, `fallback`. For a fusion that
    /// keeps everything ([`Keep::All`]: `n` is its number of weight columns) after
    /// [`Fusion::set_usable`].
    pub fn mode_name(&self, t: usize) -> std::borrow::Cow<'static, str> {
        let n = self.weights.len();
        let i = t - self.start;
        match (self.mode[i], self.usable.get(i)) {
            (Mode::Model, Some(&k)) if (k as usize) < n => format!("degraded_{k}_of_{n}").into(),
            (m, _) => m.name(self.method).into(),
        }
    }

    /// Sets row `t`'s mode, rate and variance, and clears its weights.
    pub fn set_row(&mut self, t: usize, mode: Mode, rate: f64, variance: f64) {
        let i = t - self.start;
        self.mode[i] = mode;
        self.rate[i] = rate;
        if let Some(x) = self.variance.get_mut(i) {
            *x = variance;
        }
        for w in self.weights.iter_mut() {
            w[i] = 0.0;
        }
    }

    /// Sets every row of `rows` to the simple average (see [`Fusion::set_average`]).
    pub fn set_average_rows(&mut self, series: &ModelSeries, rows: std::ops::Range<usize>, mode: Mode) {
        for t in rows {
            self.set_average(series, t, mode);
        }
    }

    /// Sets row `t` to the simple average of the gyros that have a value.
    pub fn set_average(&mut self, series: &ModelSeries, t: usize, mode: Mode) {
        let (rate, present) = average_at(series, t);
        self.set_row(t, mode, rate, f64::NAN);
        if present > 0 {
            let wt = 1.0 / present as f64;
            for (k, r) in series.rates.iter().enumerate() {
                if r[t].is_finite() {
                    self.set_weight(k, t, wt);
                }
            }
        }
    }
}

/// The simple average of the gyros that have a value at row `t` of `series` (NaN if none)
/// and how many they are.
pub fn average_at(series: &ModelSeries, t: usize) -> (f64, usize) {
    let vals = series.rates.iter().map(|r| r[t]).filter(|v| v.is_finite());
    let n = vals.clone().count();
    if n == 0 {
        return (f64::NAN, 0);
    }
    (vals.sum::<f64>() * (1.0 / n as f64), n)
}

/// The conditional standard deviations and correlations behind the weights, per bucket of
/// samples (min, max, mean: what Figs. 5-6 draw; held per sample they were the largest part
/// of a day's run at a high model rate). Rows without a model add nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Conditional {
    /// The buckets, those of the fused series.
    pub buckets: Buckets,
    /// Per gyro: `sqrt(h_ii,t|t-1)`, deg/s.
    pub sd: Vec<Decimated>,
    /// Per pair `(i, j)`, `i < j`, in [`pairs`] order: `R_ij,t|t-1`.
    pub corr: Vec<Decimated>,
}

/// The gyro pairs `(i, j)`, `i < j`, in the order of [`Conditional::corr`].
pub fn pairs(n: usize) -> Vec<(usize, usize)> {
    (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect()
}

fn pair_index(n: usize, i: usize, j: usize) -> usize {
    // pairs before row i: sum_{r<i} (n - 1 - r)
    i * (2 * n - i - 1) / 2 + (j - i - 1)
}

/// A window's stage-1 model: what the forward filter needs.
#[derive(Debug, Clone)]
struct WindowModel {
    /// Index of the window it came from.
    window: usize,
    /// Estimation start row.
    start: usize,
    /// Gyros in the model.
    included: Vec<usize>,
    /// Relative scale-factor error of each included gyro (consensus errors; zeros else).
    scale: Vec<f64>,
    /// Relative bias of each included gyro over the window ([`relative_biases`]).
    bias: Vec<f64>,
    /// GARCH parameters and backcasts of the included gyros.
    garch: Vec<(GarchParams, f64)>,
    /// `Qbar` of the standardised residuals (absent with a single gyro).
    qbar: Option<DMatrix<f64>>,
    /// DCC parameters (absent when not fitted, or with a single gyro).
    dcc: Option<DccParams>,
}

impl WindowModel {
    /// The model restricted to the gyros `keep` (a subset of `included`, in order): their
    /// GARCH parameters and the matching block of `Qbar`. `None` if nothing is left.
    fn restricted(&self, keep: &[usize]) -> Option<WindowModel> {
        if keep.is_empty() {
            return None;
        }
        if keep == self.included.as_slice() {
            return Some(self.clone());
        }
        let pos: Vec<usize> = keep.iter().map(|g| self.included.iter().position(|i| i == g).expect("subset")).collect();
        let qbar = if pos.len() >= 2 {
            self.qbar.as_ref().map(|q| DMatrix::from_fn(pos.len(), pos.len(), |r, c| q[(pos[r], pos[c])]))
        } else {
            None
        };
        Some(WindowModel {
            window: self.window,
            start: self.start,
            included: keep.to_vec(),
            scale: pos.iter().map(|&i| self.scale[i]).collect(),
            // (not centred again: the fused rate keeps its level when a gyro leaves)
            bias: pos.iter().map(|&i| self.bias[i]).collect(),
            garch: pos.iter().map(|&i| self.garch[i].clone()).collect(),
            dcc: if qbar.is_some() { self.dcc } else { None },
            qbar,
        })
    }

    /// The model the fusion uses under `correlation`: `None` if this window has no usable
    /// model for it (the DCC fit failed, for `Dynamic`).
    fn for_correlation(&self, correlation: Correlation) -> Option<WindowModel> {
        if self.qbar.is_none() {
            return Some(self.clone()); // a single gyro: no correlation to model
        }
        match correlation {
            Correlation::Dynamic => self.dcc.is_some().then(|| self.clone()),
            // one correlation matrix for the window: it must be positive definite
            Correlation::Constant => {
                let q = self.qbar.as_ref().expect("checked above");
                let d = DMatrix::from_fn(q.nrows(), q.ncols(), |i, j| q[(i, j)] / (q[(i, i)] * q[(j, j)]).sqrt());
                d.cholesky().map(|_| WindowModel { dcc: Some(DccParams { a: 0.0, b: 0.0 }), ..self.clone() })
            }
        }
    }
}

/// The windows of one segment: `(estimation start, end, cover end)`.
fn plan(seg: &Segment, window: usize, step: usize) -> Vec<(usize, usize, usize)> {
    let mut out = Vec::new();
    let mut k = seg.start + window;
    while k < seg.end {
        out.push((k - window, k, (k + step).min(seg.end)));
        k += step;
    }
    out
}

/// A window's estimates, ready for [`fuse`].
#[derive(Debug, Clone)]
pub struct WindowEstimate {
    /// What was estimated (outcome still open).
    pub record: WindowRecord,
    /// The stage-1 model (absent if a GARCH fit failed or no gyro was usable).
    model: Option<WindowModel>,
    /// Why the DCC stage failed, if it did (the window still serves `Constant`).
    dcc_failure: Option<String>,
}

impl WindowEstimate {
    /// A window with given parameters instead of estimates (for replaying another
    /// implementation's estimates through our filter and weights): backcasts, standardised
    /// residuals and `Qbar` are computed from the window's data exactly as in a fit.
    #[allow(clippy::too_many_arguments)]
    pub fn with_parameters(
        series: &ModelSeries,
        opts: &RollingOptions,
        window: usize,
        start: usize,
        end: usize,
        cover_end: usize,
        garch: Vec<GarchParams>,
        dcc: DccParams,
    ) -> Result<Self, crate::model::ModelError> {
        let mut pairs = Vec::new();
        let mut zs = Vec::new();
        let inputs = model_inputs(series, opts.errors, start, end).columns;
        for (g, p) in garch.iter().enumerate() {
            let y: &[f64] = &inputs[g];
            let mut base = opts.garch.mean.innovations_base(y);
            if opts.garch.mean.has_mu() {
                let m = base.iter().sum::<f64>() / base.len() as f64;
                base.iter_mut().for_each(|v| *v -= m);
            }
            let bc = crate::model::garch::likelihood::backcast(&base);
            zs.push(p.filter(&opts.garch, y, bc)?.standardized());
            pairs.push((p.clone(), bc));
        }
        let z = DMatrix::from_fn(zs[0].len(), zs.len(), |r, k| zs[k][r]);
        let qbar = dcc::estimate_qbar(&z, opts.dcc.qbar);
        let record = WindowRecord {
            start,
            end,
            cover_end,
            gyros: garch
                .iter()
                .map(|p| GyroWindow {
                    params: Some(p.clone()),
                    loglik: f64::NAN,
                    converged: true,
                    excluded: None,
                    scale_error: 0.0,
                })
                .collect(),
            dcc: Some(dcc),
            dcc_loglik: f64::NAN,
            dcc_converged: true,
            outcome: Outcome::Fitted,
            failure: None,
        };
        let model = WindowModel {
            window,
            start,
            included: (0..garch.len()).collect(),
            scale: vec![0.0; garch.len()],
            bias: relative_biases(series, &(0..garch.len()).collect::<Vec<_>>(), start, end),
            garch: pairs,
            qbar: Some(qbar),
            dcc: Some(dcc),
        };
        Ok(WindowEstimate { record, model: Some(model), dcc_failure: None })
    }
}

/// Each gyro of `included` (all with every sample of rows `[s, e)`): its mean deviation
/// over those rows from the mean of the included gyros. Only the differences of the
/// gyros' biases can be seen in their outputs; these sum to zero.
fn relative_biases(series: &ModelSeries, included: &[usize], s: usize, e: usize) -> Vec<f64> {
    let mut sums = vec![0.0; included.len()];
    for t in s..e {
        let mean = included.iter().map(|&g| series.rates[g][t]).sum::<f64>() / included.len() as f64;
        for (sum, &g) in sums.iter_mut().zip(included) {
            *sum += series.rates[g][t] - mean;
        }
    }
    sums.iter().map(|v| v / (e - s).max(1) as f64).collect()
}

/// What the models of rows `[s, e)` describe, per gyro: the outputs themselves, or their
/// residuals against each row's consensus (NaN where the output is missing); with the
/// consensus itself.
fn model_inputs(series: &ModelSeries, errors: ErrorModel, s: usize, e: usize) -> WindowInputs<'_> {
    let n = series.gyros.len();
    if errors == ErrorModel::Outputs {
        return WindowInputs {
            columns: (0..n).map(|g| std::borrow::Cow::Borrowed(&series.rates[g][s..e])).collect(),
            consensus: None,
        };
    }
    let mut out = vec![Vec::with_capacity(e - s); n];
    let mut consensus = Vec::with_capacity(e - s);
    let mut scratch = Vec::with_capacity(n);
    for t in s..e {
        let m = row_consensus(series, t, &mut scratch);
        for (g, col) in out.iter_mut().enumerate() {
            col.push(series.rates[g][t] - m);
        }
        consensus.push(m);
    }
    WindowInputs { columns: out.into_iter().map(std::borrow::Cow::Owned).collect(), consensus: Some(consensus) }
}

/// The series a window's models are fitted to ([`model_inputs`]).
struct WindowInputs<'a> {
    /// Per gyro: outputs, or residuals against the consensus.
    columns: Vec<std::borrow::Cow<'a, [f64]>>,
    /// The consensus per row (consensus errors only).
    consensus: Option<Vec<f64>>,
}

impl WindowInputs<'_> {
    /// Takes each gyro's relative scale-factor error out of its residuals (consensus
    /// errors only): returns it per gyro of `gyros`, in order (zeros for outputs).
    fn take_out_scale(&mut self, gyros: &[usize]) -> Vec<f64> {
        let Some(m) = &self.consensus else { return vec![0.0; gyros.len()] };
        let cols: Vec<&[f64]> = gyros.iter().map(|&g| &*self.columns[g]).collect();
        let kappa = errors::relative_scale(&cols, m);
        for (&g, &k) in gyros.iter().zip(&kappa) {
            if k != 0.0 {
                self.columns[g].to_mut().iter_mut().zip(m).for_each(|(v, m)| *v -= k * m);
            }
        }
        kappa
    }
}

/// Whether a window of outputs is constant (a stuck gyro), by the test the GARCH fit
/// applies to its own input.
fn is_constant(y: &[f64]) -> bool {
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let sd = (y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    let max_abs = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    !(sd > 1e-12 * max_abs) || !(sd > 1e-280)
}

/// The windows of every segment, `(estimation start, end, cover end)` in time order.
pub fn window_plan(series: &ModelSeries, opts: &RollingOptions) -> Vec<(usize, usize, usize)> {
    series.segments.iter().flat_map(|seg| plan(seg, opts.window, opts.step)).collect()
}

/// Runs the rolling estimation and fusion over `series`.
pub fn run_rolling(series: &ModelSeries, opts: &RollingOptions) -> Fusion {
    fuse(series, opts, &estimate_windows(series, opts))
}

/// Estimates every window, in parallel over shards (see the module docs).
pub fn estimate_windows(series: &ModelSeries, opts: &RollingOptions) -> Vec<WindowEstimate> {
    let jobs = ShardPlanner::new(opts).ready(series, true);
    let parts = jobs.par_iter().map(|j| (j.key, j.run(opts, &|| {}))).collect();
    assemble(series, opts, parts)
}

/// Estimates consecutive windows of one segment in order, each warm-started from the last
/// good one (window indices are local until an [`Assembler`] releases them; `series` holds the rows from
/// `offset` of the whole series, which the messages name).
fn estimate_shard(
    series: &ModelSeries,
    offset: usize,
    windows: &[(usize, usize, usize)],
    opts: &RollingOptions,
    on_window: &(dyn Fn() + Sync),
) -> Vec<WindowEstimate> {
    let mut prev: Option<WindowModel> = None;
    let mut out = Vec::with_capacity(windows.len());
    for (i, &(s, e, c)) in windows.iter().enumerate() {
        let est = estimate(series, offset, i, s, e, c, prev.as_ref(), opts);
        on_window();
        if let Some(m) = est.model.as_ref().and_then(|m| m.for_correlation(opts.correlation)) {
            prev = Some(m);
        }
        out.push(est);
    }
    out
}

/// Plans shards while a series is still growing (being read), so that estimation can start
/// before the end of the file. The shards and their windows are exactly those of
/// [`estimate_windows`] on the final series, so results are identical.
#[derive(Debug)]
pub struct ShardPlanner {
    opts: RollingOptions,
    /// Per segment start: shards handed out so far.
    done: std::collections::BTreeMap<usize, usize>,
    /// The first row a shard handed out later can need.
    needed_from: usize,
}

/// One shard to estimate: its windows, with the rows they need copied out.
#[derive(Debug)]
pub struct ShardJob {
    /// Orders the shards in time: (segment start, shard number in the segment).
    pub key: (usize, usize),
    windows: Vec<(usize, usize, usize)>,
    offset: usize,
    rows: ModelSeries,
}

impl ShardPlanner {
    /// A planner for `opts`.
    pub fn new(opts: &RollingOptions) -> Self {
        ShardPlanner { opts: opts.clone(), done: Default::default(), needed_from: 0 }
    }

    /// The shards that can be estimated from `series` now and were not handed out yet.
    /// With `complete`, the series is final and every remaining shard is ready.
    pub fn ready(&mut self, series: &ModelSeries, complete: bool) -> Vec<ShardJob> {
        self.cut(series, series.len(), complete)
    }

    /// [`ShardPlanner::ready`] when only the first `rows` rows of `series` are final (the
    /// rest may still change: the fault detection has not decided them yet).
    pub fn ready_within(&mut self, series: &ModelSeries, rows: usize) -> Vec<ShardJob> {
        self.cut(series, rows.min(series.len()), false)
    }

    /// The first row of the series a shard handed out later can copy: the rows before it
    /// can be dropped as far as the estimation is concerned.
    pub fn needed_from(&self) -> usize {
        self.needed_from
    }

    fn cut(&mut self, series: &ModelSeries, rows: usize, complete: bool) -> Vec<ShardJob> {
        let mut jobs = Vec::new();
        let mut needed_from = None;
        let segments: Vec<Segment> = series
            .segments
            .iter()
            .filter(|s| s.start < rows)
            .map(|s| Segment { start: s.start, end: s.end.min(rows) })
            .collect();
        let last = segments.len().saturating_sub(1);
        for (si, seg) in segments.iter().enumerate() {
            let closed = complete || si < last;
            let windows = plan(seg, self.opts.window, self.opts.step);
            let per = self.opts.shard_windows;
            let done = self.done.entry(seg.start).or_insert(0);
            loop {
                let a = *done * per;
                if a >= windows.len() {
                    break;
                }
                let b = (a + per).min(windows.len());
                if b - a < per && !closed {
                    break; // the segment may still grow into this shard
                }
                let ws = &windows[a..b];
                let (lo, hi) = (ws[0].0, ws[ws.len() - 1].1);
                let column = |g: usize| series.rates[g][lo..hi].to_vec().into();
                let rows = ModelSeries {
                    gyros: series.gyros.clone(),
                    rate_hz: series.rate_hz,
                    timestamps: series.timestamps.slice(lo..hi),
                    rates: (0..series.gyros.len()).map(column).collect(),
                    segments: vec![Segment { start: 0, end: hi - lo }],
                    temperatures: None,
                };
                let local = ws.iter().map(|&(s, e, c)| (s - lo, e - lo, c.min(hi) - lo)).collect();
                jobs.push(ShardJob { key: (seg.start, *done), windows: local, offset: lo, rows });
                *done += 1;
            }
            if !closed && needed_from.is_none() {
                // the next shard starts with the window after those handed out
                needed_from = Some(seg.start + *done * per * self.opts.step);
            }
        }
        self.needed_from = self.needed_from.max(needed_from.unwrap_or(rows));
        jobs
    }
}

impl ShardJob {
    /// Estimates the shard's windows (window indices and covered rows are fixed up by an
    /// [`Assembler`]).
    pub fn run(&self, opts: &RollingOptions, on_window: &(dyn Fn() + Sync)) -> Vec<WindowEstimate> {
        estimate_shard(&self.rows, self.offset, &self.windows, opts, on_window)
    }
}

/// Puts streamed shard results in time order and restores the window indices and the
/// covered rows of the final series (an [`Assembler`] given everything at once).
pub fn assemble(
    series: &ModelSeries,
    opts: &RollingOptions,
    shards: Vec<((usize, usize), Vec<WindowEstimate>)>,
) -> Vec<WindowEstimate> {
    let mut a = Assembler::new(opts);
    for (_, shard) in shards {
        a.add(shard);
    }
    let out = a.release(series, series.len(), true);
    debug_assert!(a.pending.is_empty(), "every shard is of the plan");
    out
}

/// Releases the estimates of shards, which finish in any order, in time order and as
/// soon as the rolling fusion can use them, while the series is still being read: each
/// with its index among all windows and its covered rows in the final series (a shard cut
/// while its segment was growing does not know where its last window's cover ends).
#[derive(Debug)]
pub struct Assembler {
    window: usize,
    step: usize,
    /// Shards estimated and not released yet, by the end of their first window.
    pending: std::collections::BTreeMap<usize, std::collections::VecDeque<WindowEstimate>>,
    /// The next window to release: its segment (index in the series) and its end.
    next: Option<(usize, usize)>,
    /// Windows released so far.
    released: usize,
}

impl Assembler {
    /// An assembler for the windows of `opts`.
    pub fn new(opts: &RollingOptions) -> Self {
        Assembler { window: opts.window, step: opts.step, pending: Default::default(), next: None, released: 0 }
    }

    /// Takes the estimates of one shard ([`ShardJob::run`]).
    pub fn add(&mut self, shard: Vec<WindowEstimate>) {
        if let Some(first) = shard.first() {
            self.pending.insert(first.record.end, shard.into());
        }
    }

    /// The end of the next window to release, and its segment, if the first `rows` rows of
    /// `series` (all of it when `complete`) show that it exists.
    fn next_window(&mut self, series: &ModelSeries, rows: usize, complete: bool) -> Option<(usize, usize, usize)> {
        let segs = &series.segments;
        let (mut si, mut k) = self.next.unwrap_or((0, segs.first()?.start + self.window));
        loop {
            let seg = segs.get(si)?;
            if seg.start >= rows {
                return None;
            }
            let end = seg.end.min(rows);
            // no row of the segment is to come (a later one has final rows)
            let closed = complete || (si + 1 < segs.len() && segs[si + 1].start < rows);
            if k < end {
                self.next = Some((si, k));
                // its cover ends `step` rows on, or where its segment does
                let cover = (k + self.step <= end || closed).then(|| (k + self.step).min(seg.end));
                return Some((si, k, cover.unwrap_or(usize::MAX)));
            }
            if !closed {
                return None; // the segment may still grow into a window
            }
            si += 1;
            k = segs.get(si)?.start + self.window;
            self.next = Some((si, k));
        }
    }

    /// The windows that can be released now, in time order: their estimates are in and
    /// their covered rows are final, given that the first `rows` rows of `series` are
    /// final (all of them when `complete`, when every shard must have been added).
    pub fn release(&mut self, series: &ModelSeries, rows: usize, complete: bool) -> Vec<WindowEstimate> {
        let mut out = Vec::new();
        while let Some((si, k, cover)) = self.next_window(series, rows, complete) {
            if cover == usize::MAX {
                break;
            }
            let Some(mut entry) = self.pending.first_entry() else { break };
            if *entry.key() != k {
                break; // the shard holding window `k` is not estimated yet
            }
            let mut est = entry.get_mut().pop_front().expect("shards are not empty");
            if entry.get().is_empty() {
                entry.remove();
            } else {
                let rest = entry.remove();
                self.pending.insert(rest[0].record.end, rest);
            }
            debug_assert_eq!(est.record.end, k, "windows in plan order");
            est.record.cover_end = cover;
            if let Some(m) = est.model.as_mut() {
                m.window = self.released;
            }
            self.released += 1;
            self.next = Some((si, k + self.step));
            out.push(est);
        }
        out
    }

    /// The first row of the series that windows not released yet can need (their
    /// estimation rows, which the fusion filters again).
    pub fn needed_from(&self) -> usize {
        self.next.map_or(0, |(_, k)| k - self.window)
    }

    /// Rows of `series` the released windows cover to the end: the rolling fusion can
    /// advance to here (the first `rows` rows final, all when `complete`).
    pub fn fusable(&mut self, series: &ModelSeries, rows: usize, complete: bool) -> usize {
        match self.next_window(series, rows, complete) {
            Some((_, k, _)) => k.min(rows),
            None => rows,
        }
    }
}

/// Turns window estimates (in time order) into weights and the fused series, with the
/// correlation model of `opts` (estimates made for `Dynamic` serve `Constant` too).
pub fn fuse(series: &ModelSeries, opts: &RollingOptions, estimates: &[WindowEstimate]) -> Fusion {
    fuse_keeping(series, opts, estimates, Keep::All)
}

/// [`fuse`], keeping what `keep` says.
pub fn fuse_keeping(series: &ModelSeries, opts: &RollingOptions, estimates: &[WindowEstimate], keep: Keep) -> Fusion {
    fuse_whole(Box::new(RollingFuser::new(series, opts, estimates, keep)), series).0
}

/// The rolling fusion advanced block by block over a series (see
/// [`crate::fusion::fuser`]): each call fuses the next rows, whatever window boundaries
/// they cut, with exactly the result of fusing the series at once. The window estimates
/// come in time order, all at once or as the series is read ([`Fuser::feed`]); each is
/// dropped once its rows are fused.
pub struct RollingFuser {
    opts: RollingOptions,
    keep: Keep,
    /// Windows fed and not begun yet, in time order.
    estimates: std::collections::VecDeque<WindowEstimate>,
    /// The window being applied, whose covered rows are not all fused yet.
    current: Option<(WindowRecord, Option<WindowFilter>)>,
    /// The last window with a model of its own.
    last_good: Option<WindowModel>,
    /// Rows fused so far.
    done: usize,
    /// Gyros.
    n: usize,
    /// The figures' conditional standard deviations (one trace per gyro), then
    /// correlations (per pair), bucketed as the rows are fused.
    conditional: Option<Decimator>,
    /// The level the fused rate keeps while its weights move ([`LevelWeights`]).
    level: LevelWeights,
}

impl RollingFuser {
    /// A fuser of the gyros of `series` from `estimates`, the first windows of
    /// [`window_plan`] in time order (more may be fed later).
    pub fn new(series: &ModelSeries, opts: &RollingOptions, estimates: &[WindowEstimate], keep: Keep) -> Self {
        let n = series.gyros.len();
        RollingFuser {
            opts: opts.clone(),
            keep,
            estimates: estimates.iter().cloned().collect(),
            current: None,
            last_good: None,
            done: 0,
            n,
            conditional: keep.figures().then(|| Decimator::new(n + n * n.saturating_sub(1) / 2)),
            level: LevelWeights::new(n, opts.window),
        }
    }

    /// What window `est` does: its own model, the last good one's, or the simple average.
    fn begin(&mut self, series: &ModelSeries, est: &WindowEstimate) -> (WindowRecord, Option<WindowFilter>) {
        let opts = &self.opts;
        let mut rec = est.record.clone();
        let model = est.model.as_ref().and_then(|m| m.for_correlation(opts.correlation));
        if opts.correlation == Correlation::Dynamic && rec.failure.is_none() {
            rec.failure.clone_from(&est.dcc_failure);
        }
        if opts.correlation == Correlation::Constant {
            rec.dcc = None; // not part of this model
        }
        let use_model = match (&model, &self.last_good) {
            (Some(m), _) => {
                rec.outcome = Outcome::Fitted;
                Some((m.clone(), Mode::Model))
            }
            // carry the last good model on only within its segment, and never for a gyro
            // this window found unusable (a stuck gyro would otherwise take all the weight)
            (None, Some(g)) if same_segment(series, g.start, rec.start) => {
                let usable: Vec<usize> =
                    g.included.iter().copied().filter(|&k| rec.gyros[k].excluded.is_none()).collect();
                match g.restricted(&usable) {
                    Some(m) => {
                        rec.outcome = Outcome::FallbackPrevious { from: g.window };
                        Some((m, Mode::Fallback))
                    }
                    None => {
                        rec.outcome = Outcome::FallbackAverage;
                        None
                    }
                }
            }
            _ => {
                rec.outcome = Outcome::FallbackAverage;
                None
            }
        };
        if model.is_some() {
            self.last_good = model;
        }
        (rec, use_model.map(|(m, mode)| WindowFilter::new(m, mode, opts)))
    }
}

impl Fuser for RollingFuser {
    fn method(&self) -> Method {
        self.opts.correlation.method()
    }

    fn done(&self) -> usize {
        self.done
    }

    fn feed(&mut self, estimates: &[WindowEstimate]) {
        self.estimates.extend(estimates.iter().cloned());
    }

    fn needed_from(&self) -> usize {
        // a window's filter runs from its estimation start, and a window that falls back on
        // the last good model runs that model's filter from the last good window's start
        let current = match &self.current {
            Some((_, Some(w))) => w.t,
            _ => self.done,
        };
        let next = self.estimates.front().map_or(usize::MAX, |e| e.record.start);
        let last_good = self.last_good.as_ref().map_or(usize::MAX, |m| m.start);
        current.min(next).min(last_good).min(self.done)
    }

    fn advance(&mut self, series: &ModelSeries, to: usize) -> Fusion {
        let from = self.done;
        let mut f = Fusion::block(self.opts.correlation.method(), series.gyros.len(), from..to, self.keep);
        for seg in &series.segments {
            f.set_average_rows(
                series,
                seg.start.max(from)..(seg.start + self.opts.window).min(seg.end).min(to),
                Mode::Warmup,
            );
        }
        loop {
            if self.current.is_none() {
                match self.estimates.front() {
                    Some(est) if est.record.end <= to => {
                        let est = self.estimates.pop_front().expect("checked above");
                        self.current = Some(self.begin(series, &est));
                        self.level.hold();
                    }
                    _ => break,
                }
            }
            let (rec, filter) = self.current.as_mut().expect("set above");
            let rows = rec.end.max(from)..rec.cover_end.min(to);
            match filter {
                Some(w) => w.run(series, rows, &self.opts, self.conditional.as_mut(), &mut self.level, &mut f),
                None => f.set_average_rows(series, rows, Mode::Fallback),
            }
            if rec.cover_end > to {
                break;
            }
            let (rec, _) = self.current.take().expect("set above");
            if self.keep.figures() {
                f.windows.push(rec);
            }
        }
        if let Some(c) = self.conditional.as_mut() {
            c.skip_to(&series.segments, to);
        }
        self.done = to;
        f
    }

    fn finish(self: Box<Self>) -> Option<Conditional> {
        let n = self.n;
        let (buckets, mut traces) = self.conditional?.finish();
        let corr = traces.split_off(n);
        Some(Conditional { buckets, sd: traces, corr })
    }
}

fn same_segment(series: &ModelSeries, a: usize, b: usize) -> bool {
    series.segments.iter().any(|s| (s.start..s.end).contains(&a) && (s.start..s.end).contains(&b))
}

/// Estimates window `w` on rows `[s, e)` of `series`, which starts at row `offset` of the
/// whole series: the record, the model and the messages name whole-series rows.
#[allow(clippy::too_many_arguments)]
fn estimate(
    series: &ModelSeries,
    offset: usize,
    w: usize,
    s: usize,
    e: usize,
    c: usize,
    prev: Option<&WindowModel>,
    opts: &RollingOptions,
) -> WindowEstimate {
    let n = series.gyros.len();
    let mut rec = WindowRecord {
        start: offset + s,
        end: offset + e,
        cover_end: offset + c,
        gyros: Vec::with_capacity(n),
        dcc: None,
        dcc_loglik: f64::NAN,
        dcc_converged: false,
        outcome: Outcome::FallbackAverage,
        failure: None,
    };
    let mut included = Vec::new();
    let mut garch = Vec::new();
    let mut zs: Vec<Vec<f64>> = Vec::new();
    let mut failed: Vec<String> = Vec::new();
    // gyros with every sample of the window, fitted side by side
    let mut usable = Vec::new();
    let mut fit_opts = Vec::new();
    // first missing sample of each gyro in the window, if any
    let missing: Vec<Option<usize>> =
        (0..n).map(|g| series.rates[g][s..e].iter().position(|v| !v.is_finite())).collect();
    let mut inputs = model_inputs(series, opts.errors, s, e);
    // a stuck gyro's residuals move with the consensus: its outputs say it is stuck
    let stuck: Vec<bool> = (0..n)
        .map(|g| opts.errors == ErrorModel::Consensus && missing[g].is_none() && is_constant(&series.rates[g][s..e]))
        .collect();
    let modelled: Vec<usize> = (0..n).filter(|&g| missing[g].is_none() && !stuck[g]).collect();
    let kappa = inputs.take_out_scale(&modelled);
    let inputs = inputs.columns;
    let mut scale = Vec::new();
    for g in 0..n {
        let y: &[f64] = &inputs[g];
        if missing[g].is_none() && !stuck[g] {
            let warm = prev.and_then(|p| p.included.iter().position(|&k| k == g).map(|i| p.garch[i].0.clone()));
            let start = match warm {
                Some(p) => Start::WarmAndCold(p),
                None => Start::Cold,
            };
            usable.push(y);
            fit_opts.push(FitOptions { start, std_errors: false, ..FitOptions::default() });
        }
    }
    let mut fitted = garch::fit_many(&usable, &opts.garch, &fit_opts).into_iter();
    for g in 0..n {
        let y: &[f64] = &inputs[g];
        if let Some(i) = missing[g] {
            rec.gyros.push(GyroWindow {
                params: None,
                loglik: f64::NAN,
                converged: false,
                excluded: Some(format!("missing sample at row {}", offset + s + i)),
                scale_error: 0.0,
            });
            continue;
        }
        if stuck[g] {
            rec.gyros.push(GyroWindow {
                params: None,
                loglik: f64::NAN,
                converged: false,
                excluded: Some("constant output (stuck)".into()),
                scale_error: 0.0,
            });
            continue;
        }
        match fitted.next().expect("one fit per usable gyro") {
            Ok(fit) => {
                let converged = fit.status.is_converged();
                if !converged {
                    failed.push(format!("{}: GARCH {}", series.gyros[g], fit.status.name()));
                }
                let z = fit.params.filter(&fit.spec, y, fit.backcast).map(|f| f.standardized()).unwrap_or_default();
                let scale_error = kappa[modelled.iter().position(|&k| k == g).expect("fitted gyros are modelled")];
                rec.gyros.push(GyroWindow {
                    params: Some(fit.params.clone()),
                    loglik: fit.loglik,
                    converged,
                    excluded: None,
                    scale_error,
                });
                included.push(g);
                scale.push(scale_error);
                garch.push((fit.params, fit.backcast));
                zs.push(z);
            }
            Err(err) => {
                let why = match err {
                    crate::model::ModelError::ConstantSeries { .. } => "constant output (stuck)".to_string(),
                    other => other.to_string(),
                };
                rec.gyros.push(GyroWindow {
                    params: None,
                    loglik: f64::NAN,
                    converged: false,
                    excluded: Some(why),
                    scale_error: 0.0,
                });
            }
        }
    }
    if included.is_empty() {
        rec.failure = Some("no gyro could be modelled in this window".into());
        return WindowEstimate { record: rec, model: None, dcc_failure: None };
    }
    if !failed.is_empty() {
        rec.failure = Some(failed.join("; "));
        return WindowEstimate { record: rec, model: None, dcc_failure: None };
    }
    let (mut qbar, mut dcc_params, mut dcc_failure) = (None, None, None);
    if included.len() >= 2 {
        let t = zs[0].len();
        let z = DMatrix::from_fn(t, included.len(), |r, k| zs[k][r]);
        qbar = Some(dcc::estimate_qbar(&z, opts.dcc.qbar));
        if opts.correlation == Correlation::Dynamic {
            let warm = prev.filter(|p| p.included == included).and_then(|p| p.dcc);
            let start = warm.map_or(DccStart::Cold, DccStart::WarmAndCold);
            match dcc::fit(&z, &opts.dcc, &DccFitOptions { start, std_errors: false, ..DccFitOptions::default() }) {
                Ok(fit) => {
                    rec.dcc = Some(fit.params);
                    rec.dcc_loglik = fit.loglik;
                    rec.dcc_converged = fit.status.is_converged();
                    if rec.dcc_converged {
                        dcc_params = Some(fit.params);
                    } else {
                        dcc_failure = Some(format!("DCC {}", fit.status.name()));
                    }
                }
                Err(err) => dcc_failure = Some(format!("DCC: {err}")),
            }
        } else {
            dcc_failure = Some("DCC not fitted (constant-correlation estimation)".into());
        }
    }
    let bias = relative_biases(series, &included, s, e);
    let model = WindowModel { window: w, start: offset + s, included, scale, bias, garch, qbar, dcc: dcc_params };
    WindowEstimate { record: rec, model: Some(model), dcc_failure }
}

/// A window's model filtered forward from its estimation start: the recursions' state at
/// row `t`, so that its covered rows can be weighted in more than one block.
struct WindowFilter {
    model: WindowModel,
    mode: Mode,
    solver: ActiveSetSolver,
    garch: Vec<GarchRecursion>,
    dcc: Option<DccRecursion>,
    /// The next row to filter.
    t: usize,
    h: Vec<f64>,
    z: Vec<f64>,
    cov: Vec<f64>,
    /// The identifying tilt of the row being weighed (consensus errors only).
    tilt: Vec<f64>,
    /// The consensus of the row before `t` (NaN before the first): the rate that the
    /// scale-factor errors multiply in the weights of `t`.
    last_centre: f64,
    scratch: Vec<f64>,
}

impl WindowFilter {
    fn new(model: WindowModel, mode: Mode, opts: &RollingOptions) -> Self {
        let k = model.included.len();
        let garch = model.garch.iter().map(|(p, bc)| GarchRecursion::new(p.clone(), opts.garch.mean, *bc)).collect();
        let dcc = match (&model.dcc, &model.qbar) {
            (Some(p), Some(qbar)) => Some(DccRecursion::new(*p, qbar, opts.dcc.startup)),
            _ => None,
        };
        let t = model.start;
        WindowFilter {
            model,
            mode,
            solver: ActiveSetSolver::new(k),
            garch,
            dcc,
            t,
            h: vec![0.0; k],
            z: vec![0.0; k],
            cov: vec![0.0; k * k],
            tilt: vec![0.0; k],
            last_centre: f64::NAN,
            scratch: Vec::new(),
        }
    }

    /// Filters up to `rows.end` and writes the weights of `rows` (rows filtered already
    /// are not weighted again).
    fn run(
        &mut self,
        series: &ModelSeries,
        rows: std::ops::Range<usize>,
        opts: &RollingOptions,
        mut conditional: Option<&mut Decimator>,
        level: &mut LevelWeights,
        f: &mut Fusion,
    ) {
        let m = &self.model;
        while self.t < rows.end {
            let t = self.t;
            for (hj, r) in self.h.iter_mut().zip(&self.garch) {
                *hj = r.variance();
            }
            if t >= rows.start {
                let row = Row { t, h: &self.h, dcc: self.dcc.as_ref(), mode: self.mode, rate: self.last_centre };
                let work =
                    Work { cov: &mut self.cov, tilt: &mut self.tilt, solver: &mut self.solver, level: &mut *level };
                weigh_row(series, m, row, work, opts, conditional.as_deref_mut(), f);
            }
            let centre = match opts.errors {
                ErrorModel::Consensus => row_consensus(series, t, &mut self.scratch),
                ErrorModel::Outputs => 0.0,
            };
            self.last_centre = centre;
            for (j, &g) in m.included.iter().enumerate() {
                let y = series.rates[g][t] - (1.0 + m.scale[j]) * centre;
                let e = self.garch[j].update(y.is_finite().then_some(y));
                self.z[j] = e.map_or(f64::NAN, |e| e / self.h[j].sqrt());
            }
            // the random walk's first sample has no residual: the recursion starts after it
            let no_residual_yet = t == m.start && self.z.iter().all(|v| !v.is_finite());
            if let (Some(d), false) = (self.dcc.as_mut(), no_residual_yet) {
                d.update_partial(&self.z);
            }
            self.t += 1;
        }
    }
}

/// The row being weighted and its one-step-ahead forecasts.
struct Row<'a> {
    t: usize,
    h: &'a [f64],
    dcc: Option<&'a DccRecursion>,
    mode: Mode,
    /// The last known rate (the previous row's consensus; consensus errors only).
    rate: f64,
}

/// A window filter's buffers for weighing one row.
struct Work<'a> {
    cov: &'a mut [f64],
    tilt: &'a mut [f64],
    solver: &'a mut ActiveSetSolver,
    level: &'a mut LevelWeights,
}

/// Weights of row `t` from the one-step-ahead covariance.
fn weigh_row(
    series: &ModelSeries,
    m: &WindowModel,
    row: Row,
    work: Work,
    opts: &RollingOptions,
    conditional: Option<&mut Decimator>,
    f: &mut Fusion,
) {
    let Row { t, h, dcc, mode, rate: last_rate } = row;
    let Work { cov, tilt, solver, level } = work;
    let k = m.included.len();
    match dcc {
        Some(d) => d.covariance_into(h, cov),
        None => cov[0] = h[0],
    }
    // residuals' covariance to errors' covariance: the tilt of `errors`, and the scale
    // factors' errors at the last known rate
    let tilted = opts.errors == ErrorModel::Consensus && k >= 3;
    if tilted {
        errors::identifying_tilt(cov, k, tilt);
        if last_rate.is_finite() {
            let r2 = last_rate * last_rate;
            for i in 0..k {
                for j in 0..k {
                    cov[i * k + j] += r2 * m.scale[i] * m.scale[j];
                }
            }
        }
    }
    if let Some(c) = conditional {
        // per gyro sd, then per pair correlation of the errors' covariance; gyros not in
        // the model have none
        let n = series.gyros.len();
        let mut values = vec![f64::NAN; n + n * n.saturating_sub(1) / 2];
        let at = |i: usize, j: usize| cov[i * k + j] + if tilted { tilt[i] + tilt[j] } else { 0.0 };
        for (i, &gi) in m.included.iter().enumerate() {
            let si = at(i, i).sqrt();
            values[gi] = si;
            for (j, &gj) in m.included.iter().enumerate().skip(i + 1) {
                values[n + pair_index(n, gi, gj)] = at(i, j) / (si * at(j, j).sqrt());
            }
        }
        c.push_row(&series.segments, t, &values);
    }
    // gyros of the model that have a value at t
    let present: Vec<usize> = (0..k).filter(|&j| series.rates[m.included[j]][t].is_finite()).collect();
    if present.is_empty() {
        f.set_row(t, mode, f64::NAN, f64::NAN);
        return;
    }
    let p = present.len();
    let sub: Vec<f64> = (0..p * p).map(|i| cov[present[i / p] * k + present[i % p]]).collect();
    let sub_tilt: Option<Vec<f64>> = tilted.then(|| present.iter().map(|&j| tilt[j]).collect());
    let sub_tilt = sub_tilt.as_deref();
    let mut w = vec![0.0; p];
    let solved = if opts.max_weight >= 1.0 {
        let mut s = if p == k { None } else { Some(ActiveSetSolver::new(p)) };
        let s = s.as_mut().unwrap_or(solver);
        s.solve_tilted(&sub, sub_tilt, &mut w).is_ok()
    } else {
        let hi = vec![opts.max_weight.max(1.0 / p as f64); p];
        match solve_clarabel_tilted(&sub, sub_tilt, &vec![0.0; p], &hi) {
            Ok(sol) => {
                w = sol.weights;
                true
            }
            Err(_) => false,
        }
    };
    if !solved {
        // no weights from the model: the row is an equal-weight fallback, and says so
        w = vec![1.0 / p as f64; p];
    }
    let mut rate = 0.0;
    for (i, &j) in present.iter().enumerate() {
        rate += w[i] * series.rates[m.included[j]][t];
    }
    // the level of the slowly moving weights, not of these (`level`)
    let mut bias = 0.0;
    if let (true, Some(wbar)) = (opts.remove_relative_biases, level.held()) {
        // (`present` is in order: a gyro of the model without a value weighs 0)
        let mut next = present.iter().zip(&w).peekable();
        for j in 0..k {
            let wj = next.next_if(|(&p, _)| p == j).map_or(0.0, |(_, &wi)| wi);
            bias += (wj - wbar[m.included[j]]) * m.bias[j];
        }
    }
    rate -= bias;
    f.set_bias_removed(t, bias);
    level.learn(present.iter().enumerate().map(|(i, &j)| (m.included[j], w[i])));
    // (the identified covariance of very unequal gyros, consensus errors, can give a
    // fused variance that is not positive: that variance is unknown, not zero)
    let variance = Some(objective(&sub, sub_tilt, &w)).filter(|v| *v > 0.0).unwrap_or(f64::NAN);
    f.set_row(t, if solved { mode } else { Mode::Fallback }, rate, variance);
    for (i, &j) in present.iter().enumerate() {
        f.set_weight(m.included[j], t, w[i]);
    }
}
