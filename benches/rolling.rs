//! Rolling-window benchmark (`cargo bench --bench rolling`).
//!
//! 0. The reference's own 108 windows (`../shared/reference/paper_like_seed1`, the
//!    windows behind the Python figure of 2.36 windows/s), one thread: windows per second
//!    and the log-likelihood of every window against the reference's (the paper's model of
//!    the outputs), then the same windows with the default consensus errors: what modelling
//!    the errors adds (docs/errors.md).
//! 1. Windows per second of the rolling estimation (6 gyros, window 360, step 30) on a
//!    simulated 6-hour, 1-Hz recording, with 1 and 2 threads.
//! 2. The whole `gyrofuse run` on the 24-hour, 200-Hz recording of `benches/ingest.rs`
//!    (made there, under `target/bench-data/`), against `gyrofuse inspect` of the same file
//!    (reading alone), with the peak memory of each.
//!
//! 3. Every optimum kept: the log-likelihood of every GARCH and DCC fit of the reference's
//!    windows (as part 0) and of a simulated day at 1 Hz (2,868 windows, the default
//!    settings), window by window, against the baselines in `benches/optima/` (what the
//!    estimation reached when they were recorded). A fit below its baseline by more than
//!    1e-9 fails the bench; fits above it are counted (a better optimum found). With the
//!    day's windows per second on one thread (best of 3). `GYROFUSE_OPTIMA_RECORD=1`
//!    writes the baselines from this build instead: only when the estimation is meant to
//!    find other optima, with the reason in the commit.
//!
//! Set `GYROFUSE_BENCH_HOURS=1` to use the 1-hour file for part 2, and
//! `GYROFUSE_BENCH_PARTS=0` (or `1`, `2`, `3`, `0,1`) to run some parts only.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "process/mod.rs"]
mod process;

use gyrofuse::fusion::errors::ErrorModel;
use gyrofuse::fusion::rolling::{estimate_windows, fuse, RollingOptions, WindowEstimate};
use gyrofuse::series::{ModelSeries, Segment};
use gyrofuse::simulate::{SimConfig, Simulation};
use process::timed;

/// The Python reference stack (arch + a scipy DCC) on the same kind of windows, one thread
/// (`../shared/reference/README.md`).
const PYTHON_WINDOWS_PER_S: f64 = 2.36;

/// The simulated array of parts 1 and 3 (6 gyros at 1 Hz, rates, seed 21), `hours` long.
fn series(hours: f64) -> ModelSeries {
    let cfg = SimConfig {
        seed: 21,
        rate_hz: 1.0,
        duration_s: hours * 3600.0,
        voltage: false,
        temperature: false,
        ..SimConfig::default()
    };
    Simulation::new(cfg).unwrap().into_series()
}

/// The reference's hour of 6 gyros at 1 Hz (`../shared/reference/paper_like_seed1`).
fn reference_series() -> ModelSeries {
    ModelSeries {
        gyros: (1..=6).map(|i| format!("gyro{i}")).collect(),
        rate_hz: 1.0,
        timestamps: (0..3600).map(|k| k * 1_000_000_000).collect(),
        rates: common::paper_rates().into_iter().map(Into::into).collect(),
        segments: vec![Segment { start: 0, end: 3600 }],
        temperatures: None,
    }
}

/// Part 0: the reference's windows, timed (best of five, one thread) and checked.
fn reference_windows() {
    if !std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference").is_dir() {
        println!("reference windows: ../shared/reference is missing, skipped");
        return;
    }
    let series = reference_series();
    let opts = RollingOptions { errors: ErrorModel::Outputs, ..RollingOptions::default() };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let timed_fusion = |opts: &RollingOptions| {
        let mut best = f64::INFINITY;
        let mut est = Vec::new();
        for _ in 0..5 {
            let t = Instant::now();
            est = pool.install(|| estimate_windows(&series, opts));
            best = best.min(t.elapsed().as_secs_f64());
        }
        let t = Instant::now();
        let f = fuse(&series, opts, &est);
        (best, t.elapsed().as_secs_f64(), f)
    };
    let (best, fuse_secs, f) = timed_fusion(&opts);
    let (best_errors, fuse_errors, _) = timed_fusion(&RollingOptions::default());
    println!(
        "consensus errors on the same windows: estimation {best_errors:.4} s ({:+.1} % of the outputs' {best:.4} s), \
         fusion {fuse_errors:.4} s ({fuse_secs:.4} s)",
        100.0 * (best_errors / best - 1.0)
    );
    let refj = common::reference();
    let rw = refj["rolling_fusion"]["windows"].as_array().unwrap();
    assert_eq!(f.windows.len(), rw.len(), "the reference's window plan");
    let (mut fits, mut reached, mut better, mut worst) = (0, 0, 0, f64::INFINITY);
    let (mut dcc_same, mut dcc_reached) = (0, 0);
    for (w, r) in f.windows.iter().zip(rw) {
        let lls = common::f64s(&r["garch_loglik"]);
        let mut window_better = false;
        for (g, ll) in w.gyros.iter().zip(&lls) {
            fits += 1;
            reached += (g.loglik >= ll - 1e-5) as usize;
            better += (g.loglik > ll + 1e-6) as usize;
            window_better |= g.loglik > ll + 1e-6;
            worst = worst.min(g.loglik - ll);
        }
        if !window_better {
            dcc_same += 1;
            dcc_reached += (w.dcc_loglik >= r["dcc_corr_loglik"].as_f64().unwrap() - 1e-6) as usize;
        }
    }
    let n = f.windows.len() as f64;
    println!(
        "reference windows (paper_like_seed1, {} windows, 1 thread, best of 5): {:.4} s = {:.0} windows/s = {:.0}x the Python reference's {PYTHON_WINDOWS_PER_S} on these windows; GARCH log-likelihood >= reference - 1e-5 in {reached} of {fits} fits ({better} better by > 1e-6, smallest difference {worst:+.2e}); DCC >= reference - 1e-6 in {dcc_reached} of the {dcc_same} windows with the reference's stage-1 optimum",
        f.windows.len(),
        best,
        n / best,
        n / best / PYTHON_WINDOWS_PER_S
    );
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let parts = std::env::var("GYROFUSE_BENCH_PARTS").unwrap_or_else(|_| "0,1,2,3".into());
    if parts.contains('0') {
        reference_windows();
    }
    if parts.contains('1') {
        simulated_windows();
    }
    if parts.contains('2') {
        whole_run();
    }
    if parts.contains('3') {
        optima();
    }
}

/// Part 1: windows per second on a simulated 6 h array, 1 and 2 threads.
fn simulated_windows() {
    let s = series(6.0);
    let opts = RollingOptions::default();
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        // best of three: the machine's other load only ever adds time
        let (mut secs, mut est) = (f64::INFINITY, Vec::new());
        for _ in 0..3 {
            let t = Instant::now();
            est = pool.install(|| estimate_windows(&s, &opts));
            secs = secs.min(t.elapsed().as_secs_f64());
        }
        let n = est.len();
        let t2 = Instant::now();
        let f = fuse(&s, &opts, &est);
        let fuse_secs = t2.elapsed().as_secs_f64();
        let fitted =
            f.windows.iter().filter(|w| matches!(w.outcome, gyrofuse::fusion::rolling::Outcome::Fitted)).count();
        println!(
            "rolling, 6 gyros, window 360, step 30, {threads} thread(s), best of 3: {n} windows in {secs:.3} s = {:.0} windows/s ({:.0} per thread, {:.0}x the Python reference's {PYTHON_WINDOWS_PER_S} per thread); weights and filtering {fuse_secs:.3} s; {fitted} fitted",
            n as f64 / secs,
            n as f64 / secs / threads as f64,
            n as f64 / secs / threads as f64 / PYTHON_WINDOWS_PER_S
        );
    }
}

/// Part 2: the whole run against reading alone.
fn whole_run() {
    let hours = std::env::var("GYROFUSE_BENCH_HOURS").unwrap_or_else(|_| "24".into());
    let hours = hours.split(',').next_back().unwrap().trim().to_string();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("target/bench-data/array6_200hz_{hours}h.parquet"));
    if !data.exists() {
        println!("{} is missing: run `cargo bench --bench ingest` first to make it", data.display());
        return;
    }
    let bin = env!("CARGO_BIN_EXE_gyrofuse");
    let out = std::env::temp_dir().join(format!("gyrofuse-bench-run-{}", std::process::id()));
    let (read_s, read_mb) = timed(Command::new(bin).args(["inspect", data.to_str().unwrap()]));
    let (run_s, run_mb) = timed(Command::new(bin).args([
        "run",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--force",
        "--quiet",
    ]));
    println!(
        "whole run on {}: {run_s:.2} s (peak {run_mb:.0} MB); reading alone (inspect): {read_s:.2} s (peak {read_mb:.0} MB); ratio {:.2}",
        data.file_name().unwrap().to_string_lossy(),
        run_s / read_s
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Part 3: every fit's log-likelihood against the baselines.
fn optima() {
    let record = std::env::var("GYROFUSE_OPTIMA_RECORD").is_ok_and(|v| v == "1");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let mut failed = Vec::new();
    let mut cases = vec![("day", series(24.0), RollingOptions::default())];
    if Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference").is_dir() {
        let outputs = RollingOptions { errors: ErrorModel::Outputs, ..RollingOptions::default() };
        cases.insert(0, ("reference", reference_series(), outputs));
    } else {
        println!("optima: ../shared/reference is missing, its windows skipped");
    }
    for (name, series, opts) in cases {
        let (mut secs, mut est) = (f64::INFINITY, Vec::new());
        for _ in 0..3 {
            let t = Instant::now();
            est = pool.install(|| estimate_windows(&series, &opts));
            secs = secs.min(t.elapsed().as_secs_f64());
        }
        let got = logliks(&est);
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("benches/optima/{name}.csv"));
        let rate = format!("{} windows, {:.0} windows/s on one thread (best of 3)", est.len(), est.len() as f64 / secs);
        if record {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, to_csv(&got)).unwrap();
            println!("optima, {name}: {rate}; baseline written to {}", path.display());
            continue;
        }
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (GYROFUSE_OPTIMA_RECORD=1 writes it)", path.display()));
        let want = from_csv(&text);
        assert_eq!(want.len(), got.len(), "{name}: the baseline's windows are not this plan's");
        let (mut fits, mut worse, mut better, mut worst) = (0, Vec::new(), 0, f64::INFINITY);
        for (w, (g, b)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g.0, b.0, "{name}: window {w} starts elsewhere than in the baseline");
            for (k, (x, y)) in g.1.iter().zip(&b.1).enumerate() {
                // (a fit that was absent, NaN, must stay so or become a fit)
                if y.is_nan() {
                    continue;
                }
                fits += 1;
                let d = if x.is_nan() { f64::NEG_INFINITY } else { x - y };
                worst = worst.min(d);
                if d < -1e-9 {
                    let what = if k + 1 == g.1.len() { "DCC".to_string() } else { format!("GARCH of gyro {}", k + 1) };
                    worse.push(format!("window {w} (row {}): {what} {x} < {y}", g.0));
                }
                better += (d > 1e-9) as usize;
            }
        }
        println!(
            "optima, {name}: {rate}; of {fits} fits, {} below the baseline by > 1e-9, {better} above it (better \
             optima), smallest difference {worst:+.2e}",
            worse.len()
        );
        for w in worse.iter().take(10) {
            println!("  {w}");
        }
        failed.extend(worse.into_iter().map(|w| format!("{name}: {w}")));
    }
    assert!(failed.is_empty(), "{} fits lost their optimum (above)", failed.len());
}

/// Per window: its first row, and the log-likelihood of each gyro's GARCH fit (NaN when
/// left out) then of the DCC fit (NaN when not fitted).
fn logliks(est: &[WindowEstimate]) -> Vec<(usize, Vec<f64>)> {
    est.iter()
        .map(|e| {
            let r = &e.record;
            let dcc = if r.dcc.is_some() { r.dcc_loglik } else { f64::NAN };
            (r.start, r.gyros.iter().map(|g| g.loglik).chain([dcc]).collect())
        })
        .collect()
}

/// One line per window: its first row, then the log-likelihoods (shortest round-trip text).
fn to_csv(rows: &[(usize, Vec<f64>)]) -> String {
    let mut out = String::from(
        "# start, GARCH log-likelihood per gyro, DCC log-likelihood (cargo bench --bench rolling, part 3)\n",
    );
    for (start, ll) in rows {
        out.push_str(&start.to_string());
        for v in ll {
            out.push_str(&format!(",{v:?}"));
        }
        out.push('\n');
    }
    out
}

fn from_csv(text: &str) -> Vec<(usize, Vec<f64>)> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
        .map(|l| {
            let mut f = l.split(',');
            let start = f.next().unwrap().parse().unwrap();
            (start, f.map(|v| v.parse().unwrap()).collect())
        })
        .collect()
}
