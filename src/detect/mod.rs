//! Fault detection and isolation: find the bad gyro, keep it out, say when and why.
//!
//! Runs on the calibrated model-rate series before any estimation, one sample at a time
//! and causally (a decision at sample `t` uses samples up to `t`; a stuck run is dated
//! back to its first flat sample), so that it can run while the file is read. Per gyro:
//!
//! - `dropout`: missing samples;
//! - `stuck` / `saturation`: an output that stops moving ([`stuck`]);
//! - `bias_drift`: the parity deviation from the other healthy gyros moves away from its
//!   reference ([`drift`]), or its one-minute level, whitened against the gyro's own bias
//!   wander, keeps moving away for long enough (the CUSUM of its innovations, [`wander`]:
//!   slow drifts, whose evidence grows with time);
//! - `noise_burst`: the deviation's noise scale rises far above its own history, or stays
//!   above it for long enough (the CUSUM of a 90 s window's excess; [`burst`], [`cusum`]);
//! - `excess_noise`: the gyro's own white noise, told from the others' by the N-cornered
//!   hat, is more than `peer_noise_ratio` times the median gyro's ([`peers`]): a gyro
//!   noisy from its first sample, which its own history cannot show.
//!
//! **Isolation.** For a co-axial array the parity vector is the deviation from the mean;
//! the generalized likelihood ratio for a fault in one gyro is largest for the gyro with the
//! largest standardised deviation, so when several gyros' statistics pass the threshold at
//! once, only the largest is flagged; the others are re-tested against a consensus without
//! it from the next sample on (and a drift found far above its threshold, whose share the
//! others' levels learned, makes them learn their levels again without it). Drift and
//! burst need three healthy gyros to be isolated; with fewer, the array runs degraded on
//! what is left and those two tests pause.
//!
//! **Pooled spreads.** A statistic's healthy spread is pooled over the gyros ([`pool`]);
//! the drift's is held under the spread the others have without the gyro that moves most,
//! so that a drift already there while the spread is learned is not taken for it.
//!
//! **Thresholds from a false-alarm rate.** `false_alarms_per_day` is the rate the whole
//! array may raise on fault-free data (default 0.1: one false alarm per ten array-days, so
//! that a fleet's night stays quiet). It is split evenly over the gyros and the two
//! statistical tests ([`Thresholds::test_rate`]). An alarm is an upcrossing of the
//! threshold by a standardised moving-window statistic, or by a CUSUM (the burst test's
//! second statistic and the drift test's, each with half its test's rate);
//! [`threshold`] turns the rate into a level: the normal law by Rice's formula
//! (for the CUSUM, its Brownian run length) as the prior, Student's correction for a
//! spread estimated from few values, and the observed tail of the healthy statistic
//! (peaks over a base, [`tail`]) once the recording has shown it. The variance collapse
//! of `stuck` uses the lower chi-square quantile of `rate * window` with `window - 1`
//! degrees of freedom, times `stuck_variance_floor` (how far a healthy gyro's variance may
//! fall below its running level on its own). Exact repeats need no threshold.
//!
//! **Frozen references.** A test's reference (the drift's level and scale, the burst's
//! noise scale) learns only while the test's statistic stays below [`QUIET`] of its
//! threshold: a fault growing too slowly to trip the test yet would otherwise drag the
//! reference along and never be found (a drift of 5e-5 deg/s per s was found in 6 of 100
//! seeds before, 14 after; 1e-4 in 79 and 100). The burst test's values are learned only
//! once their windows no longer overlap the current one.
//!
//! **Measured** (`tests/detection.rs`, 1 Hz, default settings): stuck, dropout and
//! saturation found on the right gyro in 100 of 100 seeds each (delays 0-2 s); drifts of
//! 3e-4 deg/s per s and bursts of gain 5 in 200 of 200 (median delays 336 s and 92 s),
//! gains 4 and 3 in 100 of 100, drifts of 1e-4 (900 s) in 73 of 100; the weak faults of
//! issue 21 (noise x2 in 100 of 100, median 322 s; drift 1e-4 found within 1200 s in 98,
//! 5e-5 within 2000 s in 90; README); the reference's faulty gyro 4 flagged `noise_burst`
//! 277 s after its fault starts; drifts from the first minutes (before the tests speak)
//! in 160 of 160, none on another gyro; a gyro noisy (x2.5, x3) from its first sample flagged
//! `excess_noise` in 110 of 110 once the peer test speaks; bursts seen to end a median
//! 141-151 s after they do; two
//! false alarms in 40 simulated fault-free days of four kinds
//! ([`crate::simulate::FAULT_FREE_DAYS`]; the bench's 20 and the tests' 20), none in 4
//! default days, 20 fault-free 10,000 s spans or the real ADIS16405 recordings. The budget
//! is an upper bound: at `false_alarms_per_day = 1` the bench's 20 fault-free days raise
//! 0.85 per day.
//!
//! Flagged samples are excluded: the series given to the fusion has them set missing, so
//! every method leaves the gyro out there and re-weights the rest (`stuck`, `dropout`,
//! `saturation` always; `bias_drift`, `noise_burst` and `excess_noise` when their score
//! reaches `exclude_score`).
//!
//! **Onset and detection.** A `bias_drift` or `noise_burst` fault is dated from its
//! estimated onset, the row after its statistic was last below [`CALM`] of its threshold
//! (a burst half its window earlier: a median moves once half its window is in the fault),
//! and excluded from its detection on (a decision is never taken back: the rows before it
//! may already be fused); a stuck run is dated back to its first flat sample and excluded
//! from there (within the rows not yet final, [`Detector::final_rows`]). An `excess_noise`
//! fault found as soon as its gyro is tested is dated from its window's first row (the
//! noise was there as far back as the data show), one found later from the lag of the
//! blocks' median before ([`peers::PeerNoise::onset_lag`]), never across a gap; it ends
//! once the ratio is back under [`PEER_RECOVERED`] of the limit, a block or more after
//! the noise is (the median's lag again).

pub mod burst;
pub mod cusum;
pub mod drift;
pub mod flags;
pub mod peers;
pub mod pool;
pub mod running;
pub mod stuck;
pub mod tail;
pub mod threshold;
pub mod wander;

use serde::{Deserialize, Serialize};

use crate::model::pvalue::chi2_lower_quantile;
use crate::series::ModelSeries;
use burst::BurstTest;
use cusum::{Cusum, TwoSided};
use drift::DriftTest;
use flags::RowFlags;
use peers::PeerNoise;
use pool::{pooled, LeaveOneOut, LEAVE_ONE_OUT_CAP};
use stuck::{Flat, FlatTest};
use threshold::{normal_tail, upcrossing_level, AdaptiveThreshold, TailSummary};
use wander::{pooled_model, WanderTest};

/// Settings of the detection (`[detect]` in the pipeline).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectOptions {
    /// Run the detection at all.
    pub enabled: bool,
    /// Run the statistical `bias_drift`, `noise_burst` and `excess_noise` tests (off: the
    /// exact tests only, and the GARCH-DCC weights alone deal with a drifting or noisy
    /// gyro, as in the paper).
    pub drift_and_burst: bool,
    /// False alarms the whole array may raise per 24 h of fault-free data.
    pub false_alarms_per_day: f64,
    /// Samples of the recent mean of the drift test.
    pub drift_window: usize,
    /// Samples per block of the drift test's accumulated statistic (the deviation's level
    /// whitened against the gyro's own bias wander, [`wander`]).
    pub drift_block: usize,
    /// Blocks of that statistic's reference.
    pub drift_trail: usize,
    /// Its CUSUM's allowance, in standard deviations of a block's innovation.
    pub drift_allowance: f64,
    /// Samples of the burst test's noise scale (the window test, quick on strong bursts).
    pub burst_window: usize,
    /// Samples of the noise scale whose CUSUM the burst test also follows (slow, for weak
    /// lasting rises).
    pub burst_cusum_window: usize,
    /// That CUSUM's allowance, in standard deviations of its window's noise scale: half the
    /// smallest lasting rise it is tuned to find soonest.
    pub burst_allowance: f64,
    /// Memory of the references, samples.
    pub reference_window: usize,
    /// Samples between the recent window and what the reference learns from.
    pub guard: usize,
    /// Samples of the stuck test's variance.
    pub stuck_window: usize,
    /// Equal consecutive values that make a gyro stuck.
    pub stuck_repeats: usize,
    /// How far a healthy gyro's variance may fall below its running level by itself.
    pub stuck_variance_floor: f64,
    /// Sensor range, deg/s (0: unknown; saturation is then a plateau at the largest
    /// magnitude seen, with the others reading beyond it).
    pub range_dps: f64,
    /// Score from which `bias_drift` and `noise_burst` exclude the gyro (0.5: at
    /// detection; 1: at twice the threshold).
    pub exclude_score: f64,
    /// Samples a statistic must stay below half its threshold to end a fault.
    pub recovery: usize,
    /// `excess_noise`: a gyro whose own noise scale is this many times the median gyro's
    /// ([`peers`]; 0 switches the test off). A physical limit, not a false-alarm rate.
    pub peer_noise_ratio: f64,
    /// Samples over which that noise is compared (in 15 blocks, rounded down to a multiple
    /// of 15; each pair's figure the median of its blocks'): the test speaks once they
    /// are full.
    pub peer_noise_window: usize,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            enabled: true,
            drift_and_burst: true,
            false_alarms_per_day: 0.1,
            drift_window: 120,
            drift_block: 60,
            drift_trail: 60,
            drift_allowance: 0.5,
            burst_window: 120,
            burst_cusum_window: 90,
            burst_allowance: 1.25,
            reference_window: 1800,
            guard: 120,
            stuck_window: 10,
            stuck_repeats: 3,
            stuck_variance_floor: 0.1,
            range_dps: 0.0,
            exclude_score: 0.5,
            recovery: 60,
            peer_noise_ratio: 2.0,
            peer_noise_window: 1800,
        }
    }
}

impl DetectOptions {
    /// Errors name the key.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.false_alarms_per_day > 0.0 && self.false_alarms_per_day.is_finite()) {
            return Err(format!("detect.false_alarms_per_day must be positive, got {}", self.false_alarms_per_day));
        }
        for (k, v, min) in [
            ("drift_window", self.drift_window, 5),
            ("drift_block", self.drift_block, 1),
            ("drift_trail", self.drift_trail, 2),
            ("burst_window", self.burst_window, 5),
            ("burst_cusum_window", self.burst_cusum_window, 5),
            ("reference_window", self.reference_window, 20),
            ("stuck_window", self.stuck_window, 3),
            ("stuck_repeats", self.stuck_repeats, 2),
            ("recovery", self.recovery, 1),
            ("peer_noise_window", self.peer_noise_window, PEER_BLOCKS * 10),
        ] {
            if v < min {
                return Err(format!("detect.{k} must be at least {min}, got {v}"));
            }
        }
        if !(self.stuck_variance_floor > 0.0 && self.stuck_variance_floor <= 1.0) {
            return Err(format!("detect.stuck_variance_floor must be in (0, 1], got {}", self.stuck_variance_floor));
        }
        if !(self.range_dps >= 0.0) {
            return Err(format!("detect.range_dps must not be negative, got {}", self.range_dps));
        }
        for (k, v) in [("burst_allowance", self.burst_allowance), ("drift_allowance", self.drift_allowance)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("detect.{k} must be positive, got {v}"));
            }
        }
        if !(self.peer_noise_ratio == 0.0 || (self.peer_noise_ratio > 1.0 && self.peer_noise_ratio.is_finite())) {
            return Err(format!("detect.peer_noise_ratio must be above 1 (or 0: off), got {}", self.peer_noise_ratio));
        }
        if !(self.exclude_score >= 0.0) {
            return Err(format!("detect.exclude_score must not be negative, got {}", self.exclude_score));
        }
        Ok(())
    }
}

/// The kinds of fault the detection annotates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// Output constant or nearly so.
    Stuck,
    /// Moving away from the consensus.
    BiasDrift,
    /// Noise far above the gyro's history and the others'.
    NoiseBurst,
    /// Missing samples.
    Dropout,
    /// Output at the range limit.
    Saturation,
    /// Own noise far above the other gyros' ([`peers`]).
    ExcessNoise,
}

/// Blocks in the peer-noise test's window (`detect.peer_noise_window`).
pub const PEER_BLOCKS: usize = 15;

/// An `excess_noise` fault ends once the gyro's noise ratio is back below this share of
/// `peer_noise_ratio` (hysteresis: its spans' medians wander about the limit).
pub const PEER_RECOVERED: f64 = 0.75;

impl FaultKind {
    /// The `kind` written in `faults.parquet`.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Stuck => "stuck",
            FaultKind::BiasDrift => "bias_drift",
            FaultKind::NoiseBurst => "noise_burst",
            FaultKind::Dropout => "dropout",
            FaultKind::Saturation => "saturation",
            FaultKind::ExcessNoise => "excess_noise",
        }
    }
}

/// One detected fault: rows `[start, end)` of gyro `gyro`.
#[derive(Debug, Clone, PartialEq)]
pub struct Detected {
    /// Gyro index.
    pub gyro: usize,
    /// What.
    pub kind: FaultKind,
    /// First flagged row.
    pub start: usize,
    /// One past the last.
    pub end: usize,
    /// Row at which it was detected (`start` is dated back for stuck runs).
    pub detected_at: usize,
    /// Largest score in [0, 1] over the span.
    pub score: f64,
    /// The standardised statistic at the largest score (drift, burst).
    pub peak_z: f64,
    /// The threshold it was measured against (drift, burst; NaN for the exact tests).
    pub threshold: f64,
    /// Whether `peak_z` and `threshold` are a CUSUM rather than a window statistic: the
    /// burst test's (its accumulated excess, in standard deviations of its window
    /// statistic) or the drift test's (of its whitened level, in standard deviations of a
    /// block's innovation).
    pub cumulative: bool,
    /// Whether the gyro was left out of the fusion (from `excluded_from` to the end).
    pub excluded: bool,
    /// First excluded row (later than `start` when the score reached
    /// `exclude_score` only after the detection).
    pub excluded_from: Option<usize>,
}

/// The thresholds in use, for the report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// Tail probability of the drift window test's threshold (one side; it has half the
    /// drift test's rate, the CUSUM of the whitened level the other half).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub alpha_drift: f64,
    /// Of the burst window test's threshold (it has half the burst test's rate, its CUSUM
    /// the other half).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub alpha_burst: f64,
    /// Of one independent stuck test.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub alpha_stuck: f64,
    /// The drift level the normal law gives (two-sided; the test starts there and follows
    /// the observed tail, `drift_tail`).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub drift_z: f64,
    /// The burst level the normal law gives (`burst_tail` has the one in force).
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub burst_z: f64,
    /// Local / running variance ratio under which the output has collapsed.
    #[serde(deserialize_with = "crate::report::json::nan_if_null")]
    pub stuck_ratio: f64,
    /// The drift window test's threshold: what it was set for and where it ended.
    #[serde(default)]
    pub drift_tail: TailSummary,
    /// The level of the drift test's two-sided CUSUM of whitened levels on normal
    /// innovations (its Brownian approximation; `drift_cusum_tail` has the one in force).
    #[serde(default = "f64_nan", deserialize_with = "crate::report::json::nan_if_null")]
    pub drift_cusum_h: f64,
    /// That CUSUM's threshold.
    #[serde(default)]
    pub drift_cusum_tail: TailSummary,
    /// The burst test's window threshold.
    #[serde(default)]
    pub burst_tail: TailSummary,
    /// The level of the burst test's CUSUM on normal window statistics (its Brownian
    /// approximation; `burst_cusum_tail` has the one in force).
    #[serde(default = "f64_nan", deserialize_with = "crate::report::json::nan_if_null")]
    pub burst_cusum_h: f64,
    /// The burst CUSUM's threshold.
    #[serde(default)]
    pub burst_cusum_tail: TailSummary,
}

fn f64_nan() -> f64 {
    f64::NAN
}

impl Thresholds {
    /// False alarms per gyro and sample each test may raise: the array's daily rate split
    /// evenly over the gyros and the two statistical tests (the stuck test takes the
    /// same share).
    pub fn test_rate(o: &DetectOptions, n: usize, rate_hz: f64) -> f64 {
        o.false_alarms_per_day / (n.max(1) as f64 * 2.0) / (86_400.0 * rate_hz)
    }

    /// The thresholds for `n` gyros at `rate_hz`.
    pub fn new(o: &DetectOptions, n: usize, rate_hz: f64) -> Self {
        let rate = Self::test_rate(o, n, rate_hz);
        let df = (o.stuck_window - 1) as f64;
        let astuck = (rate * o.stuck_window as f64).min(0.5);
        // (the drift window test has half the drift rate, two-sided)
        let drift_z = upcrossing_level(rate / 4.0, o.drift_window);
        let burst_z = upcrossing_level(rate / 2.0, o.burst_window);
        Thresholds {
            alpha_drift: normal_tail(drift_z),
            alpha_burst: normal_tail(burst_z),
            alpha_stuck: astuck,
            drift_z,
            burst_z,
            stuck_ratio: o.stuck_variance_floor * chi2_lower_quantile(astuck, df) / df,
            drift_tail: TailSummary::default(),
            drift_cusum_h: cusum::level(rate / 4.0, o.drift_allowance, o.drift_block),
            drift_cusum_tail: TailSummary::default(),
            burst_tail: TailSummary::default(),
            burst_cusum_h: cusum::level(rate / 2.0, o.burst_allowance, o.burst_cusum_window),
            burst_cusum_tail: TailSummary::default(),
        }
    }
}

/// What the detection found over a series.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Every fault span, in order of start.
    pub faults: Vec<Detected>,
    /// Per gyro, the rows left out of the fusion.
    pub excluded: Vec<RowFlags>,
    /// The thresholds.
    pub thresholds: Thresholds,
    /// Rows where fewer than three gyros were healthy (the statistical tests paused).
    pub degraded_rows: usize,
    /// Per gyro, how close its statistics came to an alarm.
    pub health: Vec<Health>,
}

impl Detection {
    /// `series` with every excluded sample set missing (what the fusion sees: the rates;
    /// the temperatures stay with the original series, which the report reads).
    pub fn masked(&self, series: &ModelSeries) -> ModelSeries {
        let mut out = ModelSeries {
            gyros: series.gyros.clone(),
            rate_hz: series.rate_hz,
            timestamps: series.timestamps.clone(),
            rates: series.rates.clone(),
            segments: series.segments.clone(),
            temperatures: None,
        };
        self.mask_in_place(&mut out); // a copy: nothing to put back
        out
    }

    /// Sets every excluded sample of `series` (of the rows it holds) missing, in place:
    /// what the fusion sees. Returns the values taken out, for [`MaskedValues::restore`]
    /// ([`Detection::mask_in_place`] keeps none).
    pub fn mask(&self, series: &mut ModelSeries) -> MaskedValues {
        let mut out = MaskedValues::default();
        mask_rows(&self.excluded, series, series.first_row()..series.len(), Some(&mut out));
        out
    }

    /// [`Detection::mask`] without keeping the values (a run's report reads the rates as
    /// recorded).
    pub fn mask_in_place(&self, series: &mut ModelSeries) {
        mask_rows(&self.excluded, series, series.first_row()..series.len(), None);
    }

    /// Gyros in use at row `t` (present and not excluded).
    pub fn usable(&self, series: &ModelSeries, t: usize) -> usize {
        (0..series.gyros.len()).filter(|&g| series.rates[g][t].is_finite() && !self.excluded[g].get(t)).count()
    }
}

/// A statistic before standardisation: its value, the variance it has on healthy data as
/// one gyro's history estimates it, and how many samples that estimate rests on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Raw {
    /// The statistic.
    pub value: f64,
    /// Its variance on healthy data.
    pub var: f64,
    /// Samples behind the variance.
    pub samples: usize,
}

/// What a test saw when it raised a fault.
#[derive(Debug, Clone, Copy)]
struct Evidence {
    /// In [0, 1].
    score: f64,
    /// The standardised statistic (NaN for the exact tests).
    z: f64,
    /// The threshold it passed.
    threshold: f64,
    /// `z` is a CUSUM (the burst's, or the drift's whitened level's).
    cumulative: bool,
}

/// A fault being followed.
#[derive(Debug, Clone)]
struct Open {
    kind: FaultKind,
    start: usize,
    detected_at: usize,
    score: f64,
    peak_z: f64,
    threshold: f64,
    cumulative: bool,
    excluded: bool,
    excluded_from: Option<usize>,
    quiet: usize,
}

/// One gyro's detectors and state.
#[derive(Debug, Clone)]
struct GyroState {
    flat: FlatTest,
    drift: DriftTest,
    burst: BurstTest,
    /// The noise scale over the CUSUM's window.
    burst_slow: BurstTest,
    /// Its accumulated excess.
    burst_cusum: Cusum,
    /// The deviation's level, whitened against the gyro's bias wander.
    wander: WanderTest,
    /// Its CUSUMs, up and down, moved at the end of each block.
    drift_cusum: TwoSided,
    open: Option<Open>,
    /// Relative bias against the array mean.
    bias: running::Running,
    /// The largest statistics reached so far.
    health: Health,
    /// The last drift and burst statistics, in thresholds.
    last: (f64, f64),
    /// The first and the last rows at which the drift and the burst statistics were calm
    /// (below [`CALM`] of their thresholds) since the gyro's statistics last lost sight
    /// of it: a fault they raise is dated from the row after the last (for the burst,
    /// half its window earlier: its median moves once half the window is in the fault),
    /// never before the first.
    calm: [Option<(usize, usize)>; 2],
    /// The first row from which the peer test may flag it: a full window after its last
    /// burst or excess noise ended (the window would still hold that noise).
    peer_from: usize,
    /// Its excess noise is in force (its ratio above the recovery level since it was
    /// flagged): a fault that cut it short (a dropout, a stuck run) hands back to it, with
    /// its peak ratio (and so its exclusion).
    peer_noisy: Option<f64>,
    /// The peer test has seen it below the limit (an excess found later began at most
    /// [`PeerNoise::onset_lag`] before; found at once, it was there from the window's
    /// start).
    peer_calm: bool,
}

impl GyroState {
    /// Forgets the last calm rows: a fault raised next is dated from its detection until
    /// its statistic has been calm again ([`CALM`]); and the CUSUMs' evidence (the burst's,
    /// and the drift's with its whitening), which must not carry across a span the
    /// statistics did not see, nor past a fault's end.
    fn forget_onset(&mut self) {
        self.calm = [None; 2];
        self.burst_cusum.reset();
        self.wander.restart();
        self.drift_cusum.reset();
    }
}

/// A statistic below this share of its threshold shows no fault: the row after the last
/// such row before an alarm is the fault's estimated onset (its change point), the alarm
/// itself its detection. An onset is never dated back across a gap, a span the gyro's
/// statistics did not see (missing, stuck, fewer than three healthy gyros) or a fault of
/// its own: after one, a fault is dated from its detection until its statistic has been
/// calm again.
pub const CALM: f64 = 0.35;

/// The burst CUSUM is held at most this many times its threshold, so that it drains
/// soon after a fault (scores reach 0.625 at most from the CUSUM alone, so an
/// `exclude_score` above that leaves such a fault in the fusion).
pub const CUSUM_CAP: f64 = 1.25;

/// A test's statistic below this share of its threshold lets its reference learn: above
/// it, a fault may be growing, and the reference is frozen. (At 0.5 a healthy excursion
/// of the bias wander, its reference frozen, went on to a false alarm in a fault-free
/// span of `tests/detection.rs`.)
pub const QUIET: f64 = 0.7;

/// How close a gyro came to an alarm: the largest value of each statistical test's
/// statistic relative to the threshold in force (1 = the alarm level), over every sample
/// the test ran on, and where it was reached. A gyro at 0.8 has not tripped, but is worth
/// a look before it does; a gyro with a drift, burst or excess-noise fault has reached 1
/// or more.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Health {
    /// `bias_drift`'s largest ratio (0 until the test has run).
    pub drift: f64,
    /// Its row.
    pub drift_row: Option<usize>,
    /// `noise_burst`'s.
    pub burst: f64,
    /// Its row.
    pub burst_row: Option<usize>,
    /// `excess_noise`'s: how far the gyro's noise ratio to its peers' has gone from 1 (its
    /// peers' level) towards `peer_noise_ratio` (1).
    pub peer: f64,
    /// Its row.
    pub peer_row: Option<usize>,
}

impl Health {
    fn see(&mut self, t: usize, drift: Option<f64>, burst: Option<f64>) {
        if let Some(d) = drift.filter(|d| *d > self.drift) {
            (self.drift, self.drift_row) = (d, Some(t));
        }
        if let Some(b) = burst.filter(|b| *b > self.burst) {
            (self.burst, self.burst_row) = (b, Some(t));
        }
    }

    /// The test closer to its alarm, and its ratio.
    pub fn worst(&self) -> (FaultKind, f64) {
        let tests = [
            (FaultKind::BiasDrift, self.drift),
            (FaultKind::NoiseBurst, self.burst),
            (FaultKind::ExcessNoise, self.peer),
        ];
        tests.into_iter().fold(tests[0], |w, x| if x.1 > w.1 { x } else { w })
    }
}

/// Sets the samples `excluded[g]` flags of `rows` missing in `series`, keeping their
/// values in `out`.
fn mask_rows(
    excluded: &[RowFlags],
    series: &mut ModelSeries,
    rows: std::ops::Range<usize>,
    mut out: Option<&mut MaskedValues>,
) {
    for (g, col) in series.rates.iter_mut().enumerate() {
        for t in rows.clone() {
            let v = &mut col[t];
            if excluded[g].get(t) && !v.is_nan() {
                if let Some(out) = out.as_deref_mut() {
                    out.values.push((g, t, *v));
                }
                *v = f64::NAN;
            }
        }
    }
}

/// The samples [`Detection::mask`] set missing, with their values.
#[derive(Debug, Clone, Default, PartialEq)]
#[must_use = "the series stays masked until restored"]
pub struct MaskedValues {
    /// `(gyro, row, value)`.
    values: Vec<(usize, usize, f64)>,
}

impl MaskedValues {
    /// Puts the original values back into `series` (the one masked).
    pub fn restore(self, series: &mut ModelSeries) {
        for (g, t, v) in self.values {
            series.rates[g][t] = v;
        }
    }
}

/// The streaming detector.
#[derive(Debug, Clone)]
pub struct Detector {
    opts: DetectOptions,
    th: Thresholds,
    gyros: Vec<GyroState>,
    done: usize,
    next_segment: usize,
    faults: Vec<Detected>,
    excluded: Vec<RowFlags>,
    degraded_rows: usize,
    drift_threshold: AdaptiveThreshold,
    drift_cusum_threshold: AdaptiveThreshold,
    burst_threshold: AdaptiveThreshold,
    burst_cusum_threshold: AdaptiveThreshold,
    /// The drift statistics' spread without the gyro that moves most.
    drift_pool: LeaveOneOut,
    /// Each gyro's noise against its peers' (`None`: the test is off).
    peers: Option<PeerNoise>,
    /// The rows of the gyros' input to the peer test (reused: the test runs every row).
    peer_input: Vec<f64>,
    /// The first row of the segment being read (no onset is dated before it).
    segment_start: usize,
}

impl Detector {
    /// A detector for `n` gyros at `rate_hz`.
    pub fn new(opts: &DetectOptions, n: usize, rate_hz: f64) -> Self {
        let th = Thresholds::new(opts, n, rate_hz);
        let rate = Thresholds::test_rate(opts, n, rate_hz);
        let state = || GyroState {
            flat: FlatTest::new(opts.stuck_window, opts.stuck_repeats, th.stuck_ratio, opts.reference_window),
            drift: DriftTest::new(opts.drift_window, opts.reference_window, opts.guard),
            burst: BurstTest::new(opts.burst_window, opts.reference_window, opts.guard),
            burst_slow: BurstTest::new(opts.burst_cusum_window, opts.reference_window, opts.guard),
            burst_cusum: Cusum::new(opts.burst_allowance, opts.burst_cusum_window),
            wander: WanderTest::new(opts.drift_block, opts.drift_trail),
            drift_cusum: TwoSided::new(opts.drift_allowance, 1),
            open: None,
            bias: running::Running::new(opts.reference_window),
            health: Health::default(),
            last: (0.0, 0.0),
            calm: [None; 2],
            peer_from: 0,
            peer_noisy: None,
            peer_calm: false,
        };
        Detector {
            opts: opts.clone(),
            th,
            gyros: (0..n).map(|_| state()).collect(),
            done: 0,
            next_segment: 0,
            faults: Vec::new(),
            excluded: vec![RowFlags::default(); n],
            degraded_rows: 0,
            drift_threshold: AdaptiveThreshold::new(rate / 2.0, opts.drift_window, n, true),
            drift_cusum_threshold: AdaptiveThreshold::cusum(
                rate / 2.0,
                opts.drift_block,
                n,
                opts.drift_allowance,
                true,
                wander::TAIL_BASE,
            ),
            // (the burst test's rate split between its window test and its CUSUM)
            burst_threshold: AdaptiveThreshold::new(rate / 2.0, opts.burst_window, n, false),
            burst_cusum_threshold: AdaptiveThreshold::cusum(
                rate / 2.0,
                opts.burst_cusum_window,
                n,
                opts.burst_allowance,
                false,
                threshold::CUSUM_TAIL_BASE,
            ),
            drift_pool: LeaveOneOut::new(n, 10 * opts.reference_window, opts.reference_window / 2),
            peers: (opts.drift_and_burst && opts.peer_noise_ratio > 1.0)
                .then(|| PeerNoise::new(n, opts.peer_noise_window / PEER_BLOCKS, PEER_BLOCKS)),
            peer_input: vec![f64::NAN; n],
            segment_start: 0,
        }
    }

    /// Per gyro and row pushed so far: left out of the fusion (final for the first
    /// [`Detector::final_rows`] rows).
    pub fn excluded(&self) -> &[RowFlags] {
        &self.excluded
    }

    /// Rows whose decisions are final: a stuck run found later is dated back at most
    /// `stuck_window` rows.
    pub fn final_rows(&self) -> usize {
        self.done.saturating_sub(self.opts.stuck_window.max(self.opts.stuck_repeats))
    }

    /// Sets the excluded samples of `rows` missing in `series`, in place (the one pushed,
    /// while it is still read; the rows must be final, see [`Detector::final_rows`], and
    /// are not read again).
    pub fn mask(&self, series: &mut ModelSeries, rows: std::ops::Range<usize>) {
        debug_assert!(rows.end <= self.final_rows(), "only final rows are masked");
        mask_rows(&self.excluded, series, rows, None);
    }

    /// Processes the rows of `series` not seen yet (the series may keep growing).
    pub fn push(&mut self, series: &ModelSeries) {
        let n = self.gyros.len();
        while self.done < series.len() {
            let t = self.done;
            if series.segments.get(self.next_segment).is_some_and(|s| s.start == t) {
                self.next_segment += 1;
                self.segment_start = t;
                if let Some(p) = self.peers.as_mut() {
                    p.restart();
                }
                for g in 0..self.gyros.len() {
                    let st = &mut self.gyros[g];
                    st.flat.restart();
                    st.drift.restart();
                    st.burst.restart();
                    st.burst_slow.restart();
                    // (an onset is never dated back across a gap; the whitening restarts)
                    self.forget_onset(g);
                }
            }
            self.excluded.iter_mut().for_each(RowFlags::push_clear);
            let y: Vec<f64> = (0..n).map(|g| series.rates[g][t]).collect();
            self.row(t, &y);
            self.done += 1;
        }
    }

    /// Ends the open faults and returns everything found.
    pub fn finish(mut self) -> Detection {
        let end = self.done;
        for g in 0..self.gyros.len() {
            self.close(g, end);
        }
        self.faults.sort_by_key(|f| (f.start, f.gyro));
        let mut th = self.th;
        th.drift_tail = self.drift_threshold.summary();
        th.drift_cusum_tail = self.drift_cusum_threshold.summary();
        th.burst_tail = self.burst_threshold.summary();
        th.burst_cusum_tail = self.burst_cusum_threshold.summary();
        let health = self.gyros.iter().map(|g| g.health).collect();
        Detection {
            faults: self.faults,
            excluded: self.excluded,
            thresholds: th,
            degraded_rows: self.degraded_rows,
            health,
        }
    }

    /// Runs the detection over a whole series.
    pub fn run(opts: &DetectOptions, series: &ModelSeries) -> Detection {
        let mut d = Detector::new(opts, series.gyros.len(), series.rate_hz);
        d.push(series);
        d.finish()
    }

    fn is_excluding(&self, g: usize) -> bool {
        self.gyros[g].open.as_ref().is_some_and(|o| o.excluded)
    }

    fn row(&mut self, t: usize, y: &[f64]) {
        let n = y.len();
        // missing samples
        for g in 0..n {
            if !y[g].is_finite() {
                // a flat run never spans a gap in the samples
                self.gyros[g].flat.restart();
                self.raise(g, t, t, FaultKind::Dropout);
            } else if self.gyros[g].open.as_ref().is_some_and(|o| o.kind == FaultKind::Dropout) {
                self.close(g, t);
            }
        }
        // consensus of the gyros in use, for the saturation test
        let in_use: Vec<usize> = (0..n).filter(|&g| y[g].is_finite() && !self.is_excluding(g)).collect();
        let others = |g: usize, set: &[usize]| -> f64 {
            let v: Vec<f64> = set.iter().filter(|&&k| k != g).map(|&k| y[k]).collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        // flat outputs
        for g in 0..n {
            if !y[g].is_finite() {
                continue;
            }
            let c = others(g, &in_use);
            match self.gyros[g].flat.push(t, y[g], c, self.opts.range_dps) {
                Flat::Stuck { since } => self.raise(g, since, t, FaultKind::Stuck),
                Flat::Saturated { since } => self.raise(g, since, t, FaultKind::Saturation),
                Flat::No => {
                    let flat_open = self.gyros[g]
                        .open
                        .as_ref()
                        .is_some_and(|o| matches!(o.kind, FaultKind::Stuck | FaultKind::Saturation));
                    if flat_open {
                        self.close(g, t);
                    }
                }
            }
        }
        self.peer_noise(t, y);
        let healthy: Vec<usize> = (0..n).filter(|&g| y[g].is_finite() && self.gyros[g].open.is_none()).collect();
        if healthy.len() < 3 {
            self.degraded_rows += 1;
        }
        if !self.opts.drift_and_burst {
            for g in 0..n {
                self.mark(g, t);
            }
            return;
        }
        // drift and burst on the parity deviations, against the healthy others
        if healthy.len() < 3 {
            // keep the statistics' windows honest: nothing to compare with
            for g in 0..n {
                self.forget_onset(g);
                self.mark(g, t);
            }
            return;
        }
        // each gyro's relative bias, learned while the whole array is present and healthy,
        // so that leaving a gyro out of the consensus does not shift the others' deviations,
        // and while every drift test is quiet (a drift too slow to trip one yet would
        // otherwise be learned as a bias and hidden from both)
        if healthy.len() == n && self.gyros.iter().all(|g| g.last.0 < QUIET) {
            let mean = y.iter().sum::<f64>() / n as f64;
            for g in 0..n {
                self.gyros[g].bias.push(y[g] - mean);
            }
        }
        let centred: Vec<f64> = (0..n).map(|g| y[g] - self.gyros[g].bias.mean()).collect();
        let consensus = |g: usize| -> f64 {
            let v: Vec<f64> = healthy.iter().filter(|&&k| k != g).map(|&k| centred[k]).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let mut raw_drift = vec![None; n];
        let mut raw_burst = vec![None; n];
        let mut raw_slow = vec![None; n];
        let mut levels: Vec<Option<f64>> = vec![None; n];
        for g in 0..n {
            let flat = self.gyros[g]
                .open
                .as_ref()
                .is_some_and(|o| matches!(o.kind, FaultKind::Stuck | FaultKind::Saturation | FaultKind::Dropout));
            if !y[g].is_finite() || flat {
                // (nor into a span its statistics did not see)
                self.forget_onset(g);
                continue;
            }
            let e = centred[g] - consensus(g);
            let ok = self.gyros[g].open.is_none();
            let st = &mut self.gyros[g];
            let (quiet_drift, quiet_burst) = (st.last.0 < QUIET, st.last.1 < QUIET);
            raw_drift[g] = st.drift.push(e, ok, quiet_drift);
            raw_burst[g] = st.burst.push(e, ok, quiet_burst);
            raw_slow[g] = st.burst_slow.push(e, ok, quiet_burst);
            levels[g] = st.wander.push(t, e, ok, quiet_drift);
        }
        // at a block's end, the whitened levels move the drift CUSUMs (held until the next)
        if levels.iter().any(Option::is_some) {
            let model = pooled_model(self.gyros.iter().map(|g| &g.wander), self.opts.drift_block);
            let cap = CUSUM_CAP * self.drift_cusum_threshold.level();
            for g in 0..n {
                let (Some(x), Some(model)) = (levels[g], model) else { continue };
                let u = self.gyros[g].wander.innovation(x, &model);
                let z = self.drift_cusum_threshold.standardise(u.value / u.var.sqrt(), u.samples);
                let c = &mut self.gyros[g].drift_cusum;
                c.push(t, z.clamp(-wander::CLIP, wander::CLIP));
                c.cap(cap);
            }
        }
        // the drift scales' moments, on the samples every gyro's scale learned from
        if healthy.len() == n {
            if let Some(x) = self.gyros.iter().map(|g| g.drift.taught()).collect::<Option<Vec<f64>>>() {
                self.drift_pool.push(&x);
            }
        }
        let drift_cap = self.drift_pool.spread().map(|(v, samples)| (LEAVE_ONE_OUT_CAP * v, samples));
        let (zd_all, nd) = pooled(&raw_drift, drift_cap);
        let (zb_all, nb) = pooled(&raw_burst, None);
        let (zs_all, ns) = pooled(&raw_slow, None);
        // the levels from the healthy tails so far
        let (drift_level, burst_level) = (self.drift_threshold.level(), self.burst_threshold.level());
        let cusum_level = self.burst_cusum_threshold.level();
        let wander_level = self.drift_cusum_threshold.level();
        let mut alarms: Vec<(usize, FaultKind, f64, f64, f64, bool)> = Vec::new();
        let mut seen: Vec<(Option<f64>, Option<f64>)> = vec![(None, None); n];
        for g in 0..n {
            let wander = self.gyros[g].drift_cusum.value();
            if raw_drift[g].is_none() && raw_burst[g].is_none() && raw_slow[g].is_none() && wander.is_none() {
                continue;
            }
            let zd = zd_all[g].map(|z| self.drift_threshold.standardise(z, nd));
            let zw = zb_all[g].map(|z| self.burst_threshold.standardise(z, nb));
            let zs = zs_all[g].map(|z| self.burst_cusum_threshold.standardise(z, ns));
            let cusum = zs.map(|z| {
                let c = &mut self.gyros[g].burst_cusum;
                let s = c.push(z);
                c.cap(CUSUM_CAP * cusum_level);
                s
            });
            // the drift test: its window statistic or the CUSUM of its whitened level
            let sdw = zd.map_or(0.0, |z| self.drift_threshold.ratio(z, drift_level));
            let sdc = wander.map_or(0.0, |s| self.drift_cusum_threshold.ratio(s, wander_level));
            let drift_cumulative = sdc > sdw || zd.is_none();
            let (sd, zd_ev, d_level) = match drift_cumulative {
                true => (sdc, wander, wander_level),
                false => (sdw, zd, drift_level),
            };
            // the burst test: its window statistic or its CUSUM, whichever is nearer its alarm
            let sw = zw.map_or(0.0, |z| self.burst_threshold.ratio(z, burst_level));
            let sc = cusum.map_or(0.0, |s| self.burst_cusum_threshold.ratio(s, cusum_level));
            let cumulative = sc > sw || zw.is_none();
            let (sb, zb, b_level) = match cumulative {
                true => (sc, cusum, cusum_level),
                false => (sw, zw, burst_level),
            };
            seen[g] = (zd_ev.map(|_| sd), zb.map(|_| sb));
            self.gyros[g].last = (sd, sb);
            for (k, ratio, z) in [(0, sd, zd_ev), (1, sb, zb)] {
                if z.is_some() && ratio < CALM {
                    let c = &mut self.gyros[g].calm[k];
                    *c = Some((c.map_or(t, |c| c.0), t));
                }
            }
            match self.gyros[g].open.as_ref().map(|o| o.kind) {
                Some(k @ (FaultKind::BiasDrift | FaultKind::NoiseBurst)) => {
                    let (ratio, ev) = match k {
                        FaultKind::BiasDrift => (sd, (zd_ev, d_level, drift_cumulative)),
                        // a burst lasts while its window is far above its history, or its
                        // CUSUM is high and its window still above half the allowance (half
                        // the threshold there), so that its end is seen soon after the noise
                        // is back rather than once the CUSUM has drained (with the allowance
                        // itself, a weak lasting fault on four gyros ended and was found again)
                        _ => {
                            let gaining = zs.map_or(0.0, |z| z / self.opts.burst_allowance);
                            (sw.max(sc.min(gaining)), (zb, b_level, cumulative))
                        }
                    };
                    let ev = Evidence {
                        score: (ratio / 2.0).min(1.0),
                        z: ev.0.unwrap_or(0.0),
                        threshold: ev.1,
                        cumulative: ev.2,
                    };
                    self.follow(g, t, ratio, ev);
                }
                Some(_) => {}
                None => {
                    let (drift_alarm, burst_alarm) = (sd >= 1.0, sb >= 1.0);
                    if drift_alarm && (sd >= sb || !burst_alarm) {
                        let z = zd_ev.unwrap_or(0.0);
                        alarms.push((g, FaultKind::BiasDrift, sd, z, d_level, drift_cumulative));
                    } else if burst_alarm {
                        alarms.push((g, FaultKind::NoiseBurst, sb, zb.unwrap_or(0.0), b_level, cumulative));
                    }
                    // a healthy gyro's statistics teach the tails
                    if let Some(z) = zd {
                        self.drift_threshold.learn(g, z);
                    }
                    if let Some(s) = wander {
                        self.drift_cusum_threshold.learn(g, s);
                    }
                    if let Some(z) = zw {
                        self.burst_threshold.learn(g, z);
                    }
                    if let Some(s) = cusum {
                        self.burst_cusum_threshold.learn(g, s);
                    }
                }
            }
        }
        // isolation: the largest standardised statistic is the faulty gyro
        let flagged = alarms.iter().max_by(|a, b| a.2.total_cmp(&b.2)).copied();
        for (g, (drift, burst)) in seen.into_iter().enumerate() {
            // (the others that passed with it did by its share in their consensus)
            if flagged.is_none_or(|f| f.0 == g) || !alarms.iter().any(|a| a.0 == g) {
                self.gyros[g].health.see(t, drift, burst);
            }
        }
        if let Some((g, kind, ratio, z, threshold, cumulative)) = flagged {
            let score = (ratio / 2.0).min(1.0);
            let exclude = score >= self.opts.exclude_score;
            // dated from its estimated onset, excluded from its detection (causally)
            let burst = kind == FaultKind::NoiseBurst;
            let lag = match (burst, cumulative) {
                (false, _) => 0,
                (true, true) => self.opts.burst_cusum_window / 2,
                (true, false) => self.opts.burst_window / 2,
            };
            let calm = self.gyros[g].calm[usize::from(burst)];
            let onset = match (burst, cumulative) {
                // (Page's change point: the row after the CUSUM's last zero)
                (false, true) => calm.map_or(t, |(first, _)| self.gyros[g].drift_cusum.onset().max(first).min(t)),
                _ => calm.map_or(t, |(first, last)| (last + 1).saturating_sub(lag).max(first).min(t)),
            };
            self.open_fault(g, onset, t, kind, Evidence { score, z, threshold, cumulative }, exclude.then_some(t));
            // a drift found far above its threshold (one the test was not yet answering
            // for, [`pool`]) left a share of `-z / (n - 1)` in the others' levels, near an
            // alarm itself: they learn their levels again against the consensus without it
            if kind == FaultKind::BiasDrift && !cumulative && z.abs() / (n as f64 - 1.0) >= QUIET * threshold {
                for k in (0..n).filter(|&k| k != g) {
                    self.gyros[k].drift.relearn_level();
                    self.gyros[k].forget_onset();
                }
            }
            // the others' statistics saw the faulty gyro in their consensus: their clusters
            // in progress are not healthy behaviour
            for k in 0..n {
                self.drift_threshold.discard(k);
                self.drift_cusum_threshold.discard(k);
                self.burst_threshold.discard(k);
                self.burst_cusum_threshold.discard(k);
            }
        }
        for g in 0..n {
            self.mark(g, t);
        }
    }

    /// The peer-noise test on row `t`: at a block's end, opens an `excess_noise` fault for
    /// a healthy gyro whose noise passes `peer_noise_ratio` times its peers' (any number at
    /// once: the N-cornered hat isolates each), and ends one whose noise is back; on any
    /// row, resumes one that another fault cut short.
    fn peer_noise(&mut self, t: usize, y: &[f64]) {
        let Some(peers) = self.peers.as_mut() else { return };
        let flat = |o: &Option<Open>| {
            o.as_ref().is_some_and(|o| matches!(o.kind, FaultKind::Stuck | FaultKind::Saturation | FaultKind::Dropout))
        };
        for ((u, &v), st) in self.peer_input.iter_mut().zip(y).zip(&self.gyros) {
            *u = if flat(&st.open) { f64::NAN } else { v };
        }
        let ratios = peers.push(&self.peer_input);
        let (span, lag) = (peers.span(), peers.onset_lag());
        let limit = self.opts.peer_noise_ratio;
        let evidence = |r: f64| {
            let ratio = r / limit;
            Evidence { score: (ratio / 2.0).min(1.0), z: r, threshold: limit, cumulative: false }
        };
        for g in 0..y.len() {
            if let (None, Some(r)) = (&self.gyros[g].open, self.gyros[g].peer_noisy) {
                let ev = evidence(r);
                let exclude = ev.score >= self.opts.exclude_score;
                self.open_fault(g, t, t, FaultKind::ExcessNoise, ev, exclude.then_some(t));
            }
        }
        let Some(ratios) = ratios else { return };
        let healthy = (0..y.len()).filter(|&g| y[g].is_finite() && self.gyros[g].open.is_none()).count();
        for (g, r) in ratios.into_iter().enumerate() {
            let Some(r) = r else { continue };
            let ev = evidence(r);
            let ratio = r / limit;
            match self.gyros[g].open.as_ref().map(|o| o.kind) {
                Some(FaultKind::ExcessNoise) if ratio < PEER_RECOVERED => {
                    self.gyros[g].peer_noisy = None;
                    self.close(g, t);
                }
                Some(FaultKind::ExcessNoise) => {
                    let o = self.gyros[g].open.as_mut().expect("open");
                    if ev.score > o.score {
                        (o.score, o.peak_z) = (ev.score, ev.z);
                    }
                    if !o.excluded && o.score >= self.opts.exclude_score {
                        (o.excluded, o.excluded_from) = (true, Some(t));
                    }
                    // (resumed with its peak: excluded as it was)
                    self.gyros[g].peer_noisy = Some(o.peak_z);
                }
                Some(_) => {
                    if ratio < PEER_RECOVERED {
                        self.gyros[g].peer_noisy = None;
                    }
                }
                // (only where it could raise an alarm: a gyro of its own, three healthy)
                None if t >= self.gyros[g].peer_from && healthy >= 3 => {
                    // its health: the way from its peers' noise (ratio 1) to the alarm
                    let near = ((r - 1.0) / (limit - 1.0)).max(0.0);
                    let h = &mut self.gyros[g].health;
                    if near > h.peer || h.peer_row.is_none() {
                        (h.peer, h.peer_row) = (near, Some(t));
                    }
                    if ratio < 1.0 {
                        self.gyros[g].peer_calm = true;
                        continue;
                    }
                    // found at once, as far back as the window shows; found later, at most
                    // the lag of the blocks' median
                    let back = if self.gyros[g].peer_calm { lag } else { span };
                    let onset = (t + 1).saturating_sub(back).max(self.segment_start).max(self.gyros[g].peer_from);
                    let exclude = ev.score >= self.opts.exclude_score;
                    self.open_fault(g, onset, t, FaultKind::ExcessNoise, ev, exclude.then_some(t));
                    self.gyros[g].peer_noisy = Some(r);
                }
                None => {}
            }
        }
    }

    /// Updates an open drift or burst fault with its statistic `ratio` (in thresholds) and
    /// what it is (`ev`).
    fn follow(&mut self, g: usize, t: usize, ratio: f64, ev: Evidence) {
        let recovery = self.opts.recovery;
        let exclude_score = self.opts.exclude_score;
        let Some(o) = self.gyros[g].open.as_mut() else { return };
        if ratio >= 1.0 {
            o.quiet = 0;
            if ev.score > o.score {
                (o.score, o.peak_z, o.threshold, o.cumulative) = (ev.score, ev.z, ev.threshold, ev.cumulative);
            }
            if !o.excluded && o.score >= exclude_score {
                o.excluded = true;
                o.excluded_from = Some(t);
            }
        } else if ratio < 0.5 {
            // hysteresis: a fault ends only once its statistic is back below half the
            // threshold for `recovery` samples, not when it merely dips under it
            o.quiet += 1;
            if o.quiet >= recovery {
                let end = t + 1 - o.quiet;
                self.close(g, end);
            }
        } else {
            o.quiet = 0;
        }
    }

    /// Opens (or extends) a fault found by an exact test: always excluded, full score.
    fn raise(&mut self, g: usize, since: usize, t: usize, kind: FaultKind) {
        let exact = Evidence { score: 1.0, z: f64::NAN, threshold: f64::NAN, cumulative: false };
        self.open_fault(g, since, t, kind, exact, Some(since));
    }

    /// Opens (or extends) a fault of gyro `g` from row `since`, detected at row `t`,
    /// excluding the gyro from row `exclude` if given (`since` or later).
    fn open_fault(&mut self, g: usize, since: usize, t: usize, kind: FaultKind, ev: Evidence, exclude: Option<usize>) {
        self.drift_threshold.discard(g);
        self.drift_cusum_threshold.discard(g);
        self.burst_threshold.discard(g);
        self.burst_cusum_threshold.discard(g);
        if let Some(o) = &self.gyros[g].open {
            if o.kind == kind {
                if let Some(o) = self.gyros[g].open.as_mut() {
                    o.quiet = 0;
                }
                return;
            }
            // a harder fault replaces a softer one (a drifting gyro that then sticks)
            self.close(g, since.max(o.start));
        }
        self.consensus_changed(g);
        self.gyros[g].open = Some(Open {
            kind,
            start: since,
            detected_at: t,
            score: ev.score,
            peak_z: ev.z,
            cumulative: ev.cumulative,
            threshold: ev.threshold,
            excluded: exclude.is_some(),
            excluded_from: exclude,
            quiet: 0,
        });
        if let Some(from) = exclude {
            for r in from..(t + 1).min(self.excluded[g].len()) {
                self.excluded[g].set(r);
            }
        }
    }

    /// Gyro `g`'s onset and CUSUMs are forgotten ([`GyroState::forget_onset`]): the
    /// clusters the resets cut short are not healthy peaks to learn the tails from.
    fn forget_onset(&mut self, g: usize) {
        self.gyros[g].forget_onset();
        self.drift_cusum_threshold.discard(g);
        self.burst_cusum_threshold.discard(g);
    }

    /// Gyro `g` leaves or rejoins the consensus of the others (any fault opening or
    /// closing): their deviations' levels step by its share of it (a drift it had gathered
    /// before its detection, a fifth of it in the others' consensus, would otherwise appear
    /// in theirs as a step and be accumulated as a drift), so their whitened levels start
    /// again, their reference too (the CUSUM is blind for `drift_trail / 2` blocks), even
    /// for a dropout's or for a gyro with a fault of its own open, whose drift CUSUM then
    /// falls silent until its reference is rebuilt (a known limit: sparing those raised
    /// the false alarms of healthy gyros' own excursions in the campaigns).
    fn consensus_changed(&mut self, g: usize) {
        for (k, st) in self.gyros.iter_mut().enumerate() {
            if k != g {
                st.wander.forget_reference();
                st.drift_cusum.reset();
                // (the cluster the reset cut short is not a healthy peak)
                self.drift_cusum_threshold.discard(k);
            }
        }
    }

    /// Marks row `t` excluded for a gyro whose open fault excludes it.
    fn mark(&mut self, g: usize, t: usize) {
        if self.is_excluding(g) {
            self.excluded[g].set(t);
        }
    }

    /// Ends gyro `g`'s open fault at row `end` (exclusive). Rows already marked stay
    /// excluded (a gyro comes back only once its recovery is confirmed), so decisions on
    /// rows before [`Detector::final_rows`] never change.
    fn close(&mut self, g: usize, end: usize) {
        let Some(o) = self.gyros[g].open.take() else { return };
        if let (Some(p), FaultKind::NoiseBurst | FaultKind::ExcessNoise) = (&self.peers, o.kind) {
            self.gyros[g].peer_from = end + p.span();
        }
        // (a later fault's onset is not dated into this one)
        self.forget_onset(g);
        self.consensus_changed(g);
        let end = if o.excluded {
            // the span covers every row it excluded
            let last = self.excluded[g].last_set_from(o.start);
            last.map_or(end, |r| (r + 1).max(end))
        } else {
            end
        };
        self.faults.push(Detected {
            gyro: g,
            kind: o.kind,
            start: o.start,
            end: end.max(o.start + 1),
            detected_at: o.detected_at,
            score: o.score,
            peak_z: o.peak_z,
            cumulative: o.cumulative,
            threshold: o.threshold,
            excluded: o.excluded,
            excluded_from: o.excluded_from,
        });
    }
}
