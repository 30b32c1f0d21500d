//! Three-axis benchmark (`cargo bench --bench three_axis`): a board of 6 three-axis IMUs
//! (18 gyros, 18 accelerometers) at 200 Hz, made by `gyrofuse simulate --imus 6`, run at
//! a 1 Hz model rate as Parquet and as a rosbag2 folder (one `sensor_msgs/msg/Imu` topic
//! per IMU), on 1 and 2 threads, beside two single-axis arrays of 6 gyros of the same
//! length: the single-axis day of the other benches (`gyrofuse simulate`: volts and
//! temperatures, 12 channels, a third of the board's 36; the comparator), and the
//! same array recorded as rates alone (6 channels: one body axis of the board without its
//! accelerometers). Printed: the wall time (best of `GYROFUSE_BENCH_REPEATS`, default 3),
//! CPU time and peak memory of each process, and the board's wall time over each array's.
//!
//! `GYROFUSE_BENCH_HOURS` (default 24) sets the length; the recordings are made under
//! `target/bench-data/` once (a day: 4.7 GB of Parquet and 6.8 GB of bag;
//! `GYROFUSE_BENCH_BAG=0` leaves the bag out).

#[path = "process/mod.rs"]
mod process;

use std::path::{Path, PathBuf};
use std::process::Command;

use process::{best, repeats, run_command, BIN};

fn gyrofuse(args: &[&str]) {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(o.status.success(), "gyrofuse {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// The recordings of `hours`: the board (Parquet, and a bag made from it unless
/// [`with_bag`] says not), its mountings, and the single-axis arrays.
fn recordings(hours: f64) -> (PathBuf, Option<PathBuf>, PathBuf, [PathBuf; 2]) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data");
    std::fs::create_dir_all(&dir).unwrap();
    let duration = format!("{}", hours * 3600.0);
    let board = dir.join(format!("board6_200hz_{hours}h.parquet"));
    let cal = dir.join(format!("board6_200hz_{hours}h.calibration.toml"));
    let common = ["--rate", "200", "--duration", &duration, "--seed", "3", "--force"];
    if !board.exists() || !cal.exists() {
        let args = [&["simulate", "--imus", "6", "-o", board.to_str().unwrap()][..], &common].concat();
        gyrofuse(&args);
    }
    let bag = dir.join(format!("board6_200hz_{hours}h_bag"));
    if !with_bag() {
        return (board, None, cal, single_arrays(hours, &common));
    }
    if !bag.join("metadata.yaml").exists() {
        std::fs::create_dir_all(&bag).unwrap();
        // (the same board, seed and mountings, as Imu topics with their linear acceleration)
        let file = bag.join("board_0.mcap");
        let args = [&["simulate", "--imus", "6", "-o", file.to_str().unwrap()][..], &common].concat();
        gyrofuse(&args);
        let _ = std::fs::remove_file(bag.join("board_0.calibration.toml"));
        let meta = "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  relative_file_paths:\n  - board_0.mcap\n  compression_format: ''\n  compression_mode: ''\n";
        std::fs::write(bag.join("metadata.yaml"), meta).unwrap();
    }
    (board, Some(bag), cal, single_arrays(hours, &common))
}

/// Whether to make and run the bag (`GYROFUSE_BENCH_BAG=0`: not; a day's is 6.8 GB).
fn with_bag() -> bool {
    std::env::var("GYROFUSE_BENCH_BAG").map_or(true, |v| v != "0")
}

/// The single-axis arrays of 6 gyros of `hours`: volts and temperatures (with the
/// calibration file beside it), and rates alone.
fn single_arrays(hours: f64, common: &[&str]) -> [PathBuf; 2] {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data");
    let kinds: [(&str, &[&str]); 2] =
        [("volts6", &["--gyros", "6"]), ("rates6", &["--gyros", "6", "--output-rates", "--no-temperature"])];
    kinds.map(|(name, how)| {
        let single = dir.join(format!("{name}_200hz_{hours}h.parquet"));
        if !single.exists() {
            gyrofuse(&[&["simulate", "-o", single.to_str().unwrap()][..], how, common].concat());
        }
        single
    })
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let hours: f64 = std::env::var("GYROFUSE_BENCH_HOURS").ok().and_then(|h| h.parse().ok()).unwrap_or(24.0);
    let (board, bag, cal, [volts, rates]) = recordings(hours);
    let repeats = repeats();
    let out = std::env::temp_dir().join(format!("gyrofuse-bench-3axis-{}", std::process::id()));
    let run = |input: &Path, threads: usize, calibration: Option<&Path>| {
        best(repeats, || {
            let mut c = run_command(&[input], &out, threads);
            if let Some(cal) = calibration {
                c.args(["--calibration", cal.to_str().unwrap()]);
            }
            c
        })
    };
    println!("{hours} h at 200 Hz, 1 Hz model rate, best of {repeats} by wall time");
    println!(
        "{:<46} {:>7} {:>8} {:>8} {:>8} {:>13} {:>13}",
        "recording", "threads", "wall s", "cpu s", "peak MB", "x single day", "x rates only"
    );
    for threads in [1, 2] {
        // (the volts' calibration is the file beside them, found as a user's would be)
        let day = run(&volts, threads, None);
        let only = run(&rates, threads, None);
        let row = |what: &str, u: process::Usage| {
            println!(
                "{what:<46} {threads:>7} {:>8.2} {:>8.2} {:>8.0} {:>13.2} {:>13.2}",
                u.wall,
                u.user + u.sys,
                u.peak_mb,
                u.wall / day.wall,
                u.wall / only.wall
            );
        };
        row("single-axis day, 6 gyros, volts + temperatures", day);
        row("single-axis, 6 gyros, rates only", only);
        let inputs = [
            ("board, 6 IMUs + accelerometers (Parquet)", Some(&board)),
            ("the same board as a rosbag2 folder", bag.as_ref()),
        ];
        for (what, input) in inputs.into_iter().filter_map(|(w, i)| Some((w, i?))) {
            row(what, run(input, threads, Some(&cal)));
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}
