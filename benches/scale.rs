//! Scale benchmark (`cargo bench --bench scale`): the whole `gyrofuse run` as a user runs it.
//!
//! 1. 24 h of 6 gyros at 200 Hz (17.28 M rows), Parquet and MCAP, at a 1 Hz and a 10 Hz
//!    model rate, on 1 and 2 threads: wall time and the peak memory of the process; the
//!    same on the 1 h, 6 h and 48 h files, to show the memory is flat in the recording's length.
//! 2. A fleet night: 50 recordings of 1 h in one `run`, on 1 and 2 threads.
//!
//! The recordings are those of `benches/ingest.rs` under `target/bench-data/` (run that
//! first). `GYROFUSE_BENCH_PARTS=1` or `2` runs one part only.

#[path = "process/mod.rs"]
mod process;

use process::{run_command, ten_hz_pipeline, timed};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data").join(name)
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let parts = std::env::var("GYROFUSE_BENCH_PARTS").unwrap_or_else(|_| "1,2".into());
    let tmp = std::env::temp_dir().join(format!("gyrofuse-bench-scale-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let ten_hz = ten_hz_pipeline(&tmp);
    let out = tmp.join("out");
    if parts.contains('1') {
        println!("{:<30} {:>6} {:>8} {:>9} {:>9}", "recording", "model", "threads", "wall s", "peak MB");
        // 1, 6, 24 and 48 h: the peak memory is flat in the length once every result table
        // has cut its first page and row group (2^17 rows: 3.6 h at 10 Hz, 36 h at 1 Hz)
        for file in [
            "array6_200hz_1h.parquet",
            "array6_200hz_6h.parquet",
            "array6_200hz_24h.parquet",
            "array6_200hz_48h.parquet",
            "array6_200hz_1h.mcap",
            "array6_200hz_24h.mcap",
        ] {
            let path = data(file);
            if !path.exists() {
                println!("{} is missing: run `cargo bench --bench ingest` first", path.display());
                return;
            }
            let input = vec![path.to_str().unwrap().to_string()];
            for (rate, pipeline) in [("1 Hz", None), ("10 Hz", Some(ten_hz.as_path()))] {
                for threads in [1, 2] {
                    let mut c = run_command(&input, &out, threads);
                    if let Some(p) = pipeline {
                        c.arg("--pipeline").arg(p);
                    }
                    let (s, mb) = timed(&mut c);
                    println!("{file:<30} {rate:>6} {threads:>8} {s:>9.2} {mb:>9.0}");
                }
            }
        }
    }
    if parts.contains('2') {
        // a fleet night: 50 one-hour recordings (links to one file under 50 names)
        let night = tmp.join("night");
        std::fs::create_dir_all(&night).unwrap();
        let src = data("array6_200hz_1h.parquet");
        let cal = data("array6_200hz_1h.calibration.toml");
        for i in 0..50 {
            let p = night.join(format!("unit{i:02}.parquet"));
            std::fs::hard_link(&src, &p).or_else(|_| std::fs::copy(&src, &p).map(|_| ())).unwrap();
            std::fs::copy(&cal, night.join(format!("unit{i:02}.calibration.toml"))).unwrap();
        }
        let input = vec![night.to_str().unwrap().to_string()];
        let mut one = 0.0;
        for threads in [1, 2] {
            let (s, mb) = timed(&mut run_command(&input, &out, threads));
            if threads == 1 {
                one = s;
            }
            println!(
                "fleet night, 50 x 1 h at 200 Hz, {threads} thread(s): {s:.1} s ({:.2} s per recording, speed-up {:.2}), peak {mb:.0} MB",
                s / 50.0,
                one / s
            );
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
