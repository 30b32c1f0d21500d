//! The run against its floor (`cargo bench --bench floor`): what reading the input costs
//! pyarrow, beside what gyrofuse's own scan and whole run cost, on the same file.
//!
//! The file is the one of issue 23, a simulated day of 6 gyros at 200 Hz
//! (`gyrofuse simulate --duration 86400 --rate 200`: volts and temperatures, 17.28 M rows,
//! 1.42 GB, 2^17-row groups), made once under `target/bench-data/`. Measured, whole
//! processes, best of `GYROFUSE_BENCH_REPEATS` (default 3) by wall time:
//! - pyarrow's single-threaded scan (`iter_batches(use_threads=False)` with one CPU and
//!   one I/O thread), by the Python of `GYROFUSE_BENCH_PYTHON` (default the test
//!   environment's, `target/python-venv/bin/python`, which `bash .ci/test` makes);
//! - `gyrofuse inspect` (our streaming scan: every column decoded, and summarised);
//! - `gyrofuse run` at the 1 Hz and the 10 Hz model rate on 1 and 2 threads
//!   (`GYROFUSE_BENCH_10HZ=0` leaves 10 Hz out).
//!
//! Printed: wall, user and system time, peak memory, and each wall time's ratio to
//! pyarrow's scan. The machine is shared: alternate runs, and read the ratios.

#[path = "process/mod.rs"]
mod process;

use std::path::{Path, PathBuf};
use std::process::Command;

use process::{best, repeats, run_command, ten_hz_pipeline, usage, Usage, BIN};

const PYARROW_SCAN: &str = r#"
import sys
import pyarrow as pa, pyarrow.parquet as pq
pa.set_cpu_count(1)
pa.set_io_thread_count(1)
rows = 0
for batch in pq.ParquetFile(sys.argv[1]).iter_batches(batch_size=65536, use_threads=False):
    rows += batch.num_rows
assert rows == int(sys.argv[2]), rows
"#;

fn day() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("day6_200hz.parquet");
    if !file.exists() {
        eprintln!("making {} (gyrofuse simulate --duration 86400 --rate 200) ...", file.display());
        let tmp = dir.join("day6_200hz.partial.parquet");
        let args = ["simulate", "--duration", "86400", "--rate", "200", "--force", "-o", tmp.to_str().unwrap()];
        usage(Command::new(BIN).args(args));
        std::fs::rename(&tmp, &file).unwrap();
        std::fs::rename(dir.join("day6_200hz.partial.calibration.toml"), dir.join("day6_200hz.calibration.toml"))
            .unwrap();
    }
    file
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let repeats = repeats();
    let python = std::env::var("GYROFUSE_BENCH_PYTHON")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/target/python-venv/bin/python").into());
    let file = day();
    let path = file.to_str().unwrap();
    let tmp = std::env::temp_dir().join(format!("gyrofuse-bench-floor-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let ten_hz = ten_hz_pipeline(&tmp);
    let out = tmp.join("out");

    let has_pyarrow = Command::new(&python).args(["-c", "import pyarrow"]).output().is_ok_and(|o| o.status.success());
    let pyarrow = has_pyarrow.then(|| {
        best(repeats, || {
            let mut c = Command::new(&python);
            c.args(["-c", PYARROW_SCAN, path, "17280000"]);
            c
        })
    });
    if pyarrow.is_none() {
        println!("no pyarrow in {python} (set GYROFUSE_BENCH_PYTHON, or run `bash .ci/test` first): no ratios");
    }
    println!("{} (best of {repeats} by wall time)", file.display());
    println!("{:<34} {:>8} {:>8} {:>8} {:>9} {:>11}", "process", "wall s", "user s", "sys s", "peak MB", "x pyarrow");
    let row = |what: &str, u: Usage| {
        let ratio = pyarrow.map_or(String::from("-"), |p| format!("{:.2}", u.wall / p.wall));
        println!("{what:<34} {:>8.2} {:>8.2} {:>8.2} {:>9.1} {ratio:>11}", u.wall, u.user, u.sys, u.peak_mb);
    };
    if let Some(p) = pyarrow {
        row("pyarrow scan, 1 thread", p);
    }
    row(
        "gyrofuse inspect",
        best(repeats, || {
            let mut c = Command::new(BIN);
            c.args(["inspect", path]);
            c
        }),
    );
    let with_10hz = std::env::var("GYROFUSE_BENCH_10HZ").map_or(true, |v| v != "0");
    for (model, pipeline) in [("1 Hz", None), ("10 Hz", Some(&ten_hz))] {
        if pipeline.is_some() && !with_10hz {
            continue;
        }
        for threads in [1, 2] {
            let u = best(repeats, || {
                let mut c = run_command(&[path], &out, threads);
                if let Some(p) = pipeline {
                    c.arg("--pipeline").arg(p);
                }
                c
            });
            row(&format!("gyrofuse run, {model}, {threads} thread(s)"), u);
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
