//! Reading and resampling benchmark (`cargo bench --bench ingest`).
//!
//! Makes 6-gyro, 200-Hz recordings of 1 h, 6 h, 24 h (17.28 M rows) and 48 h with the
//! simulator, in Parquet and MCAP (GyroArray, CDR), under `target/bench-data/` (kept between
//! runs), then
//! measures in a fresh child process each:
//! - `scan`: decode only (open the reader and pull every batch);
//! - `ingest`: decode, calibrate and block-average to 1 Hz (what `run` does first).
//!
//! Reported: rows per second, the ingest/scan time ratio, and the peak resident memory of
//! the child (VmHWM). Set `GYROFUSE_BENCH_HOURS=1` to skip the longer files.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use gyrofuse::calibrate::CalibrationFile;
use gyrofuse::ingest::ingest;
use gyrofuse::io::{self, Format, ReadOptions, WriteOptions};
use gyrofuse::resample::ResampleOptions;
use gyrofuse::simulate::{SimConfig, Simulation};

fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|kb| kb.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn data_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn make(path: &Path, hours: f64) {
    if path.exists() {
        return;
    }
    eprintln!("generating {} ...", path.display());
    let t = Instant::now();
    let cfg = SimConfig { seed: 11, duration_s: hours * 3600.0, ..SimConfig::default() };
    let mut sim = Simulation::new(cfg).unwrap();
    let tmp = path.with_extension("partial");
    let mut w =
        io::create(&tmp, Format::from_path(path).unwrap(), sim.layout(), &sim.metadata(), &WriteOptions::default())
            .unwrap();
    while let Some(b) = sim.next_batch(io::source::BATCH_ROWS) {
        w.write(&b).unwrap();
    }
    w.finish().unwrap();
    std::fs::rename(&tmp, path).unwrap();
    let cal = path.with_extension("calibration.toml");
    std::fs::write(&cal, sim.truth().calibration().to_toml()).unwrap();
    eprintln!("  done in {:.1} s", t.elapsed().as_secs_f64());
}

/// The child: one measurement, printed as `rows seconds peak_mb`.
fn child(mode: &str, path: &Path) {
    // (the allocator as the command line sets it)
    gyrofuse::allocator::tune();
    let t = Instant::now();
    let rows = match mode {
        "scan" => {
            let mut r = io::open(path, &ReadOptions::default()).unwrap();
            let mut n = 0u64;
            while let Some(b) = r.next_batch().unwrap() {
                n += b.len() as u64;
            }
            n
        }
        _ => {
            let cal = CalibrationFile::load(&path.with_extension("calibration.toml")).unwrap();
            let got = ingest(path, &ReadOptions::default(), Some(&cal), ResampleOptions::default()).unwrap();
            got.stats.input_samples
        }
    };
    println!("{rows} {} {}", t.elapsed().as_secs_f64(), peak_rss_mb());
}

fn measure(mode: &str, path: &Path) -> (u64, f64, f64) {
    let out = Command::new(std::env::current_exe().unwrap())
        .env("GYROFUSE_BENCH_CHILD", format!("{mode}:{}", path.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<&str> = text.split_whitespace().collect();
    (v[0].parse().unwrap(), v[1].parse().unwrap(), v[2].parse().unwrap())
}

fn main() {
    if let Ok(spec) = std::env::var("GYROFUSE_BENCH_CHILD") {
        let (mode, path) = spec.split_once(':').unwrap();
        child(mode, Path::new(path));
        return;
    }
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return; // `cargo test --benches` / `cargo bench -- --list`: nothing to list
    }
    let hours: Vec<f64> = std::env::var("GYROFUSE_BENCH_HOURS")
        .unwrap_or_else(|_| "1,6,24,48".into())
        .split(',')
        .map(|h| h.trim().parse().unwrap())
        .collect();
    let dir = data_dir();
    println!(
        "{:<28} {:>10} {:>9} {:>12} {:>9} {:>12} {:>7} {:>9} {:>9}",
        "file", "rows", "scan s", "scan rows/s", "ingest s", "ingest rows/s", "ratio", "scan MB", "ingest MB"
    );
    for h in &hours {
        for ext in ["parquet", "mcap"] {
            let path = dir.join(format!("array6_200hz_{h}h.{ext}"));
            make(&path, *h);
            let (rows, ts, ms) = measure("scan", &path);
            let (rows2, ti, mi) = measure("ingest", &path);
            assert_eq!(rows, rows2);
            println!(
                "{:<28} {:>10} {:>9.2} {:>12.0} {:>9.2} {:>12.0} {:>7.2} {:>9.1} {:>9.1}",
                path.file_name().unwrap().to_string_lossy(),
                rows,
                ts,
                rows as f64 / ts,
                ti,
                rows as f64 / ti,
                ti / ts,
                ms,
                mi
            );
        }
    }
}
