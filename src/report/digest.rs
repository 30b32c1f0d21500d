//! What the report needs of the fusions, collected block by block as they advance.
//!
//! A run fuses every compared method in consecutive blocks of rows ([`crate::fusion::fuser`])
//! and hands each block here before dropping it: the compared rows (every method has a
//! value and none is in warm-up), each method's output at those rows (in a temporary
//! file: Table 3's Allan curves need all of it), mode counts, the decimated traces of the
//! figures, and what the report says of the windows of its rolling method (counts, the
//! first fitted window, the faults they found, their estimates in a temporary file).
//! Nothing here grows with the recording's length except the list of compared runs and of
//! faults.

use std::ops::Range;
use std::path::Path;

use crate::decimate::{starts_segment, Buckets, Decimated, Decimator};
use crate::fusion::errors::{motion_ratio, row_consensus, MOTION_RATIO};
use crate::fusion::method::Method;
use crate::fusion::rolling::{Conditional, Fusion, Mode, Outcome, WindowRecord};
use crate::report::distribution::EstimateLog;
use crate::report::faults::WindowFaults;
use crate::series::ModelSeries;
use crate::spill::SpilledColumn;

/// A weight above which one gyro all but decides the fused rate: the weight-stability
/// figure counts the rows where a gyro holds more.
pub const DOMINANT_WEIGHT: f64 = 0.9;

/// A running mean square.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MeanSquare {
    sum: f64,
    n: usize,
}

impl MeanSquare {
    /// Takes `x` if finite.
    pub fn push(&mut self, x: f64) {
        if x.is_finite() {
            self.sum += x * x;
            self.n += 1;
        }
    }

    /// The mean square (NaN before any value).
    pub fn value(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.sum / self.n as f64
        }
    }
}

/// A running mean and variance (Welford).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Moments {
    n: usize,
    mean: f64,
    m2: f64,
}

impl Moments {
    /// Takes `x` if finite.
    pub fn push(&mut self, x: f64) {
        if x.is_finite() {
            self.n += 1;
            let d = x - self.mean;
            self.mean += d / self.n as f64;
            self.m2 += d * (x - self.mean);
        }
    }

    /// The variance (NaN below two values).
    pub fn variance(&self) -> f64 {
        if self.n < 2 {
            f64::NAN
        } else {
            self.m2 / (self.n - 1) as f64
        }
    }
}

/// A method that strays from a moving array: over the rows of its own model, its output's
/// mean square distance to the array's consensus (the per-sample median) exceeds the
/// gyros' own, averaged over them, on a recording whose simple average varies more than
/// [`MOTION_RATIO`] times what the gyros' differences explain. A fusion that is worse than
/// a typical gyro against what the gyros agree on follows a model that this recording's
/// motion breaks (a calibration-span Kalman rate model that cannot follow the motion that
/// came later), and its figures would be nonsense. At rest a method may well stand off
/// the median: a filter that estimates the gyros' common turn-on bias does.
#[derive(Debug, Clone, PartialEq)]
pub struct Straying {
    /// The method.
    pub method: Method,
    /// Its RMS distance to the consensus, deg/s.
    pub rms: f64,
    /// The gyros' (the root of their mean square distances' mean), deg/s.
    pub gyros_rms: f64,
}

/// One method's part of the digest.
#[derive(Debug)]
pub struct MethodDigest {
    /// The method.
    pub method: Method,
    /// Its output at the compared rows, in order (absent when no accuracy figures are
    /// wanted).
    pub compared: Option<SpilledColumn>,
    /// Compared rows where it fell back.
    pub compared_fallbacks: usize,
    /// Rows per mode over the whole series: model, warm-up, fallback.
    pub modes: [usize; 3],
    /// Rows of its own model where one gyro holds more than [`DOMINANT_WEIGHT`] of the
    /// weight (counted where the weights are kept: the run's own method).
    pub dominated: usize,
    /// How many windows it had (counted for the methods that keep their windows, see
    /// [`crate::fusion::rolling::Keep`]).
    pub windows: usize,
    /// The figures' conditional covariances, when it keeps them.
    pub conditional: Option<Conditional>,
    /// Its distance to the array's consensus over the rows of its own model ([`Straying`]).
    pub from_consensus: MeanSquare,
}

/// The decimated traces of the run's own method (Figs. 3 and 7) and of the simple average.
#[derive(Debug)]
pub struct PrimaryTraces {
    /// The buckets of the series.
    pub buckets: Buckets,
    /// The fused rate.
    pub rate: Decimated,
    /// Per gyro, the weights where the method's model set them (warm-up left out).
    pub weights: Vec<Decimated>,
    /// The simple average, when the `average` method is computed (otherwise the report
    /// takes the average of the recorded rates, [`crate::report::recorded`]).
    pub average: Option<Decimated>,
}

/// The fusions of a run, digested for the report.
#[derive(Debug)]
pub struct FusionDigest {
    /// Per method, in the order the blocks come in.
    pub methods: Vec<MethodDigest>,
    /// The run's own method.
    pub primary: Method,
    /// The compared rows, as runs of consecutive rows.
    pub compared_rows: Vec<Range<usize>>,
    /// The windows of the report's rolling method ([`crate::report::rolling_source`]), when
    /// one is computed.
    pub windows: Option<WindowDigest>,
    /// The figures' traces of the run's own method, bucketed as the rows come: the fused
    /// rate, the weights per gyro, then the simple average when computed.
    traces: Decimator,
    /// Gyros.
    n: usize,
    /// Rows digested so far.
    done: usize,
    /// Per gyro, its distance to the array's consensus over every row ([`Straying`]).
    gyros_from_consensus: Vec<MeanSquare>,
    /// Per gyro, and of the simple average of each row: whether the array moves.
    gyro_moments: Vec<Moments>,
    average_moments: Moments,
    /// Reused by the consensus of each row.
    scratch: Vec<f64>,
}

impl FusionDigest {
    /// An empty digest of the fusions of `methods` for `n` gyros, spilling the compared
    /// outputs under `dir` when `accuracy` (Table 3 may be computed: the truth is not
    /// declared unknown). The series may still be growing: nothing here depends on its
    /// final length.
    pub fn new(n: usize, methods: &[Method], primary: Method, accuracy: bool, dir: &Path) -> std::io::Result<Self> {
        let average = methods.contains(&Method::Average);
        let windows = match crate::report::rolling_source(methods, primary) {
            Some(method) => Some(WindowDigest::new(method, n, dir)?),
            None => None,
        };
        let methods = methods
            .iter()
            .map(|&method| {
                Ok(MethodDigest {
                    method,
                    compared: if accuracy { Some(SpilledColumn::new(dir)?) } else { None },
                    compared_fallbacks: 0,
                    modes: [0; 3],
                    dominated: 0,
                    windows: 0,
                    conditional: None,
                    from_consensus: MeanSquare::default(),
                })
            })
            .collect::<std::io::Result<_>>()?;
        let traces = Decimator::new(1 + n + average as usize);
        Ok(FusionDigest {
            methods,
            primary,
            compared_rows: Vec::new(),
            windows,
            traces,
            n,
            done: 0,
            gyros_from_consensus: vec![MeanSquare::default(); n],
            gyro_moments: vec![Moments::default(); n],
            average_moments: Moments::default(),
            scratch: Vec::with_capacity(n),
        })
    }

    /// Digests the next block of rows of every method (in the order of [`FusionDigest::new`],
    /// all of the same rows of `series`), taking their window records.
    ///
    /// # Panics
    /// If the blocks are not the next rows of every method, in order.
    pub fn push(&mut self, series: &ModelSeries, blocks: &mut [Fusion]) -> std::io::Result<()> {
        assert_eq!(blocks.len(), self.methods.len(), "a block per method");
        let Some(first) = blocks.first() else { return Ok(()) };
        let rows = first.start..first.end();
        assert_eq!(rows.start, self.done, "blocks in order");
        for (d, b) in self.methods.iter_mut().zip(blocks.iter_mut()) {
            assert_eq!((d.method, b.start, b.end()), (b.method, rows.start, rows.end), "one block per method");
            for (i, m) in b.mode.iter().enumerate() {
                d.modes[mode_index(*m)] += 1;
                if *m == Mode::Model && b.weights.iter().any(|w| w[i] > DOMINANT_WEIGHT) {
                    d.dominated += 1;
                }
            }
            d.windows += b.windows.len();
            match self.windows.as_mut() {
                Some(w) if w.method == d.method => b.windows.drain(..).try_for_each(|r| w.push(r))?,
                _ => b.windows.clear(),
            }
        }
        for t in rows.clone() {
            let i = t - rows.start;
            let m = row_consensus(series, t, &mut self.scratch);
            let (mut sum, mut count) = (0.0, 0);
            for ((d, v), y) in self.gyros_from_consensus.iter_mut().zip(&mut self.gyro_moments).zip(&series.rates) {
                d.push(y[t] - m);
                v.push(y[t]);
                if y[t].is_finite() {
                    sum += y[t];
                    count += 1;
                }
            }
            if count > 0 {
                self.average_moments.push(sum / count as f64);
            }
            for (d, b) in self.methods.iter_mut().zip(blocks.iter()) {
                if b.mode[i] == Mode::Model {
                    d.from_consensus.push(b.rate[i] - m);
                }
            }
            if !blocks.iter().all(|b| b.mode[i] != Mode::Warmup && b.rate[i].is_finite()) {
                continue;
            }
            match self.compared_rows.last_mut() {
                Some(r) if r.end == t => r.end = t + 1,
                _ => self.compared_rows.push(t..t + 1),
            }
            for (d, b) in self.methods.iter_mut().zip(blocks.iter()) {
                if let Some(c) = d.compared.as_mut() {
                    c.push(b.rate[i])?;
                }
                d.compared_fallbacks += (b.mode[i] == Mode::Fallback) as usize;
            }
        }
        let own = self.methods.iter().position(|d| d.method == self.primary).map(|i| &blocks[i]);
        let average = self.methods.iter().position(|d| d.method == Method::Average).map(|i| &blocks[i]);
        let mut row = vec![f64::NAN; 1 + self.n + average.is_some() as usize];
        for t in rows.clone() {
            let i = t - rows.start;
            if let Some(b) = own {
                row[0] = b.rate[i];
                for (v, w) in row[1..=self.n].iter_mut().zip(&b.weights) {
                    *v = if b.mode[i] == Mode::Warmup { f64::NAN } else { w[i] };
                }
            }
            if let Some(b) = average {
                row[1 + self.n] = b.rate[i];
            }
            self.traces.push(starts_segment(&series.segments, t), &row);
        }
        self.done = rows.end;
        Ok(())
    }

    /// The figures' traces of the rows digested (at the end: of the whole series, with its
    /// [`Buckets::of`]).
    pub fn traces(&self) -> PrimaryTraces {
        let (buckets, mut traces) = self.traces.finish();
        let average = self.method(Method::Average).is_some().then(|| traces.pop().expect("the average's trace"));
        let weights = traces.split_off(1);
        let rate = traces.pop().expect("the rate's trace");
        PrimaryTraces { buckets, rate, weights, average }
    }

    /// Records the conditional covariances a method's fuser kept for the figures.
    pub fn set_conditional(&mut self, method: Method, conditional: Option<Conditional>) {
        if let Some(d) = self.methods.iter_mut().find(|d| d.method == method) {
            d.conditional = conditional;
        }
    }

    /// The methods that stray from the array ([`Straying`]), in the order computed.
    pub fn straying(&self) -> Vec<Straying> {
        let gyros: Vec<f64> =
            self.gyros_from_consensus.iter().map(MeanSquare::value).filter(|v| v.is_finite()).collect();
        if gyros.len() < 2 {
            return Vec::new(); // (no consensus to speak of)
        }
        let typical = gyros.iter().sum::<f64>() / gyros.len() as f64;
        let variances: Vec<f64> = self.gyro_moments.iter().map(Moments::variance).filter(|v| v.is_finite()).collect();
        let mean_var = variances.iter().sum::<f64>() / variances.len().max(1) as f64;
        let moving = motion_ratio(self.average_moments.variance(), mean_var).is_some_and(|r| r > MOTION_RATIO);
        if !moving {
            return Vec::new();
        }
        self.methods
            .iter()
            .filter(|d| d.from_consensus.value() > typical)
            .map(|d| Straying { method: d.method, rms: d.from_consensus.value().sqrt(), gyros_rms: typical.sqrt() })
            .collect()
    }

    /// The part of `method`, if computed.
    pub fn method(&self, method: Method) -> Option<&MethodDigest> {
        self.methods.iter().find(|d| d.method == method)
    }
}

/// What the report takes of the windows of one rolling method, window by window.
#[derive(Debug)]
pub struct WindowDigest {
    /// The method.
    pub method: Method,
    /// Fitted windows.
    pub fitted: usize,
    /// Windows that failed and carried an earlier model on.
    pub fallback_previous: usize,
    /// Windows that failed with no earlier model.
    pub fallback_average: usize,
    /// The first fitted window (the report's worked example).
    pub first_fitted: Option<WindowRecord>,
    /// The faults the estimation found.
    pub faults: WindowFaults,
    /// The fitted windows' estimates (Table 2's spreads).
    pub estimates: EstimateLog,
}

impl WindowDigest {
    fn new(method: Method, n: usize, dir: &Path) -> std::io::Result<Self> {
        Ok(WindowDigest {
            method,
            fitted: 0,
            fallback_previous: 0,
            fallback_average: 0,
            first_fitted: None,
            faults: WindowFaults::default(),
            estimates: EstimateLog::new(n, dir)?,
        })
    }

    /// Takes the next window, in time order.
    fn push(&mut self, w: WindowRecord) -> std::io::Result<()> {
        match w.outcome {
            Outcome::Fitted => self.fitted += 1,
            Outcome::FallbackPrevious { .. } => self.fallback_previous += 1,
            Outcome::FallbackAverage => self.fallback_average += 1,
        }
        self.faults.push(&w);
        self.estimates.push(&w)?;
        if self.first_fitted.is_none() && w.outcome == Outcome::Fitted {
            self.first_fitted = Some(w);
        }
        Ok(())
    }

    /// Windows taken.
    pub fn len(&self) -> usize {
        self.fitted + self.fallback_previous + self.fallback_average
    }

    /// Whether no window came.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Index of `m` in [`MethodDigest::modes`].
fn mode_index(m: Mode) -> usize {
    match m {
        Mode::Model => 0,
        Mode::Warmup => 1,
        Mode::Fallback => 2,
    }
}
