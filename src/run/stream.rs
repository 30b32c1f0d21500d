//! The fusions of one run, advanced while the recording is still being read.
//!
//! Shards of window estimates come in as they finish ([`rolling::Assembler`] puts them in
//! time order); every compared method advances in blocks of [`BLOCK_ROWS`] rows over the
//! rows whose fault decisions and window estimates are final; each block goes to the
//! result files and the report's digest and is dropped. So neither the methods'
//! outputs nor the window estimates are held for the whole recording: each estimate is
//! dropped once its rows are fused.

use std::path::PathBuf;

use crate::detect::{DetectOptions, Detection, Detector};
use crate::fusion::baseline::{self, BaselineOptions, BaselineParameters};
use crate::fusion::fuser::Fuser;
use crate::fusion::method::Method;
use crate::fusion::rolling::{self, Assembler, Correlation, Fusion, Keep, RollingOptions, WindowEstimate};
use crate::io::IoError;
use crate::output::{mcap_out, tables};
use crate::report::digest::FusionDigest;
use crate::report::recorded::RecordedRates;
use crate::series::ModelSeries;

/// Rows per block of the fusions. The blocks are a fixed grid, not whatever the reading
/// allows at the time (which depends on the threads): the files are then the same bytes
/// for any number of threads. Small, because the windows released wait in the fusers
/// until a block is complete (at 10 Hz and a step of 30 rows, 4,096 rows are 137 windows;
/// 65,536 held 15 MB of estimates). Each block is one write of `fused.parquet` and
/// `weights.parquet`, whose pages depend on where the writes fall: another reason for the
/// fixed grid.
pub(super) const BLOCK_ROWS: usize = 4096;

/// Which methods a run fuses, and where its results go.
#[derive(Clone)]
pub(super) struct StreamOptions<'a> {
    /// Every method computed, the run's own first or not.
    pub methods: Vec<Method>,
    /// The run's own method.
    pub primary: Method,
    /// The rolling estimation.
    pub rolling: RollingOptions,
    /// The calibration-span baselines.
    pub baselines: &'a BaselineOptions,
    /// Whether the report may compute Table 3 (the compared outputs are then spilled).
    pub accuracy: bool,
    /// The folder of the report's temporary files.
    pub dir: PathBuf,
    /// Where `fused.parquet`, `weights.parquet` and `windows.parquet` go, when written.
    pub tables: Option<tables::Destination>,
    /// The MCAP file, when written.
    pub mcap: Option<PathBuf>,
    /// Keep the run's own fusion whole (for the input-rate output).
    pub keep_own: bool,
    /// Footer metadata of the tables (the input's hash is added at the end).
    pub meta: Vec<(String, String)>,
}

/// What the fusions left once every row is fused.
pub(super) struct Fused {
    /// The report's digest.
    pub digest: FusionDigest,
    /// The tables, to be closed.
    pub tables: Option<tables::FusedTables>,
    /// The MCAP file, to be completed.
    pub mcap: Option<mcap_out::McapResults>,
    /// The run's own fusion whole, when kept.
    pub own: Option<Fusion>,
    /// The methods' notes.
    pub notes: Vec<String>,
    /// The baselines' span and noise figures (when a method uses them).
    pub params: Option<BaselineParameters>,
}

/// The run's fusions in progress.
pub(super) struct FusionStream<'a> {
    opts: StreamOptions<'a>,
    /// Present when a rolling method is computed.
    assembler: Option<Assembler>,
    /// The fusers and the result files, once the baselines' span is decided.
    started: Option<Started>,
    digest: FusionDigest,
    whole_own: Option<Fusion>,
}

struct Started {
    fusers: Vec<Box<dyn Fuser + Send>>,
    params: BaselineParameters,
    tables: Option<tables::FusedTables>,
    mcap: Option<mcap_out::McapResults>,
}

impl<'a> FusionStream<'a> {
    /// The fusions of `opts.methods` for `gyros` gyros.
    pub fn new(opts: StreamOptions<'a>, gyros: usize) -> Result<Self, IoError> {
        let digest = FusionDigest::new(gyros, &opts.methods, opts.primary, opts.accuracy, &opts.dir)
            .map_err(|e| IoError::new(&opts.dir, e))?;
        let assembler = opts.methods.iter().any(|m| m.is_rolling()).then(|| Assembler::new(&opts.rolling));
        Ok(FusionStream { opts, assembler, started: None, digest, whole_own: None })
    }

    /// Takes the estimates of one shard.
    pub fn add_shard(&mut self, shard: Vec<WindowEstimate>) {
        if let Some(a) = self.assembler.as_mut() {
            a.add(shard);
        }
    }

    /// Fuses what the first `rows` rows of `series` allow (its samples excluded by the
    /// fault detection set missing): whole blocks while reading, everything once
    /// `complete` (the series whole, every shard added).
    pub fn advance(&mut self, series: &ModelSeries, rows: usize, complete: bool) -> Result<(), IoError> {
        if self.started.is_none() {
            let needs_span = self.opts.methods.iter().any(|m| m.uses_span());
            let params = match needs_span {
                true => {
                    baseline::parameters_within(series, rows, complete, self.opts.baselines, self.opts.rolling.errors)
                }
                false => Some(BaselineParameters::without_span(self.opts.baselines)),
            };
            let Some(params) = params else { return Ok(()) };
            self.started = Some(self.start(series, params)?);
        }
        let started = self.started.as_mut().expect("started above");
        let mut to = rows;
        if let Some(a) = self.assembler.as_mut() {
            let released = a.release(series, rows, complete);
            for f in &mut started.fusers {
                f.feed(&released);
            }
            to = a.fusable(series, rows, complete);
        }
        loop {
            let done = self.started.as_ref().and_then(|s| s.fusers.first()).map_or(to, |f| f.done());
            let end = done + BLOCK_ROWS;
            if done >= to || (end > to && !complete) {
                return Ok(());
            }
            self.block(series, end.min(to))?;
        }
    }

    /// The first row of the series the fusions can still read: the rows before it may be
    /// dropped.
    pub fn needed_from(&self) -> usize {
        let Some(started) = &self.started else { return 0 }; // the baselines' span is still open
        let fusers = started.fusers.iter().map(|f| f.needed_from()).min().unwrap_or(usize::MAX);
        fusers.min(self.assembler.as_ref().map_or(usize::MAX, Assembler::needed_from))
    }

    /// Creates the fusers and the result files.
    fn start(&self, series: &ModelSeries, params: BaselineParameters) -> Result<Started, IoError> {
        let o = &self.opts;
        let figures_from = crate::report::rolling_source(&o.methods, o.primary);
        let keep = |m: Method| {
            if m == o.primary {
                Keep::All
            } else {
                Keep::Comparison { figures: Some(m) == figures_from }
            }
        };
        let fusers = o
            .methods
            .iter()
            .map(|&m| -> Box<dyn Fuser + Send> {
                if m.is_rolling() {
                    let correlation = if m == Method::Dcc { Correlation::Dynamic } else { Correlation::Constant };
                    let opts = RollingOptions { correlation, ..o.rolling.clone() };
                    Box::new(rolling::RollingFuser::new(series, &opts, &[], keep(m)))
                } else {
                    baseline::fuser(m, series, &params, keep(m))
                }
            })
            .collect();
        let tables = match &o.tables {
            Some(dest) => Some(tables::FusedTables::create(dest, series, &o.meta)?),
            None => None,
        };
        let mcap = match &o.mcap {
            Some(path) => Some(mcap_out::McapResults::create(path)?),
            None => None,
        };
        Ok(Started { fusers, params, tables, mcap })
    }

    /// Fuses the next rows up to `end` with every method and hands the block on.
    fn block(&mut self, series: &ModelSeries, end: usize) -> Result<(), IoError> {
        let started = self.started.as_mut().expect("started");
        let own = self.opts.methods.iter().position(|&m| m == self.opts.primary).expect("the run's method is computed");
        let mut blocks: Vec<Fusion> = started.fusers.iter_mut().map(|f| f.advance(series, end)).collect();
        blocks[own].set_usable(series);
        if let Some(t) = started.tables.as_mut() {
            t.write(series, &blocks[own])?;
        }
        if let Some(m) = started.mcap.as_mut() {
            m.write(series, &blocks[own])?;
        }
        if self.opts.keep_own {
            let windows = std::mem::take(&mut blocks[own].windows);
            let block = blocks[own].clone();
            blocks[own].windows = windows;
            match self.whole_own.as_mut() {
                Some(w) => w.append(block),
                None => self.whole_own = Some(block),
            }
        }
        self.digest.push(series, &mut blocks).map_err(|e| IoError::new(&self.opts.dir, e))
    }

    /// The digest and the files once every row is fused (after [`FusionStream::advance`]
    /// with `complete`).
    pub fn finish(self) -> Fused {
        let Started { fusers, params, tables, mcap } = self.started.expect("a complete series starts the fusions");
        let mut digest = self.digest;
        let mut notes = Vec::new();
        for f in fusers {
            notes.extend(f.notes().iter().cloned());
            let method = f.method();
            digest.set_conditional(method, f.finish());
        }
        let params = self.opts.methods.iter().any(|m| m.uses_span()).then_some(params);
        Fused { digest, tables, mcap, own: self.whole_own, notes, params }
    }
}

/// The run's work on the series while it is read, besides the estimation: the rows as
/// recorded are copied for the report, the fault detection decides them and masks each
/// row once its decision is final (what the fusions and the estimation see), and the
/// fusions advance as far as those decisions and the estimates allow.
pub(super) struct Reader<'a> {
    opts: StreamOptions<'a>,
    /// The detection's settings, when it runs.
    detect: Option<&'a DetectOptions>,
    recorded: Option<RecordedRates>,
    detector: Option<Detector>,
    /// Rows masked so far.
    masked_to: usize,
    stream: Option<FusionStream<'a>>,
    /// The first failure to write: the reading goes on to its end, then the job fails.
    failed: Option<IoError>,
}

impl<'a> Reader<'a> {
    /// A reader for a run with `opts`, detecting faults with `detect` if given.
    pub fn new(opts: StreamOptions<'a>, detect: Option<&'a DetectOptions>) -> Self {
        Reader { opts, detect, recorded: None, detector: None, masked_to: 0, stream: None, failed: None }
    }

    /// Whether writing failed: the job will fail once the file is read, so nothing more is
    /// estimated or fused.
    pub fn failed(&self) -> bool {
        self.failed.is_some()
    }

    /// Records, decides and masks the rows of `series` added since the last call, and
    /// returns how many rows are final (from the start of the series).
    pub fn decide(&mut self, series: &mut ModelSeries) -> usize {
        if let Err(e) = self.record(series) {
            self.failed.get_or_insert(e);
        }
        let Some(opts) = self.detect else { return series.len() };
        let d = self.detector.get_or_insert_with(|| Detector::new(opts, series.gyros.len(), series.rate_hz));
        d.push(series);
        let to = d.final_rows().max(self.masked_to);
        d.mask(series, self.masked_to..to); // the report reads the recorded rates
        self.masked_to = to;
        to
    }

    fn record(&mut self, series: &ModelSeries) -> Result<(), IoError> {
        let dir = &self.opts.dir;
        let r = match self.recorded.as_mut() {
            Some(r) => r,
            None => {
                let average = !self.opts.methods.contains(&Method::Average);
                let r = RecordedRates::new(series.gyros.len(), average, dir).map_err(|e| IoError::new(dir, e))?;
                self.recorded.insert(r)
            }
        };
        r.push(series).map_err(|e| IoError::new(dir, e))
    }

    /// Takes the shards estimated so far and fuses what the first `rows` rows of `series`
    /// allow.
    pub fn fuse(&mut self, series: &ModelSeries, rows: usize, shards: impl Iterator<Item = Vec<WindowEstimate>>) {
        if let Err(e) = self.try_fuse(series, rows, false, shards) {
            self.failed.get_or_insert(e);
        }
    }

    fn try_fuse(
        &mut self,
        series: &ModelSeries,
        rows: usize,
        complete: bool,
        shards: impl Iterator<Item = Vec<WindowEstimate>>,
    ) -> Result<(), IoError> {
        if self.failed.is_some() {
            return Ok(());
        }
        let s = match self.stream.as_mut() {
            Some(s) => s,
            None => self.stream.insert(FusionStream::new(self.opts.clone(), series.gyros.len())?),
        };
        for shard in shards {
            s.add_shard(shard);
        }
        s.advance(series, rows, complete)
    }

    /// Drops the rates of `series` that neither the fusions nor the masking will read
    /// again, nor the estimation (`estimation_from`, the first row a shard still to be cut
    /// can need): while it is read, the series is held as its recent rows.
    pub fn trim(&mut self, series: &mut ModelSeries, estimation_from: usize) {
        let fusions = self.stream.as_ref().map_or(0, FusionStream::needed_from);
        let recorded = self.recorded.as_ref().map_or(0, RecordedRates::rows);
        let masking = if self.detect.is_some() { self.masked_to } else { series.len() };
        series.trim_before(fusions.min(estimation_from).min(recorded).min(masking));
    }

    /// Once the series is read to the end: records and decides its last rows and masks
    /// every excluded sample; returns what the detection found.
    pub fn end_reading(&mut self, series: &mut ModelSeries) -> Option<Detection> {
        if let Err(e) = self.record(series) {
            self.failed.get_or_insert(e);
        }
        let opts = self.detect?;
        let mut d = self.detector.take().unwrap_or_else(|| Detector::new(opts, series.gyros.len(), series.rate_hz));
        d.push(series);
        let found = d.finish();
        found.mask_in_place(series);
        Some(found)
    }

    /// Fuses the rest of `series` (read and decided to the end) with the remaining
    /// `shards`, and returns the fusions' results and the recorded rates.
    pub fn finish(
        mut self,
        series: &ModelSeries,
        shards: impl Iterator<Item = Vec<WindowEstimate>>,
    ) -> Result<(Fused, RecordedRates), IoError> {
        self.try_fuse(series, series.len(), true, shards)?;
        if let Some(e) = self.failed {
            return Err(e);
        }
        let stream = self.stream.expect("fused above");
        let done = stream.started.as_ref().and_then(|s| s.fusers.first()).map_or(0, |f| f.done());
        assert_eq!(done, series.len(), "every row fused: every shard of the plan came back");
        let fused = stream.finish();
        Ok((fused, self.recorded.expect("recorded above")))
    }
}
