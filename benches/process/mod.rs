//! Timing a whole `gyrofuse` process, as a user runs it: its wall time, its CPU time and
//! its own peak memory (`wait4`'s rusage of that child alone; `RUSAGE_CHILDREN` would give
//! the largest of every child so far).

#![allow(dead_code)] // (each bench uses its part)

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The command line the benches measure.
pub const BIN: &str = env!("CARGO_BIN_EXE_gyrofuse");

/// `gyrofuse run INPUT... --out OUT --force --quiet --threads N`, as the benches run it
/// (add options to it).
pub fn run_command(inputs: &[impl AsRef<OsStr>], out: &Path, threads: usize) -> Command {
    let mut c = Command::new(BIN);
    c.arg("run").args(inputs).arg("--out").arg(out).args(["--force", "--quiet"]);
    c.args(["--threads", &threads.to_string()]);
    c
}

/// A pipeline at the 10 Hz model rate, written into `dir`.
pub fn ten_hz_pipeline(dir: &Path) -> PathBuf {
    let p = dir.join("10hz.toml");
    std::fs::write(&p, "[resample]\nmodel_rate_hz = 10.0\n").unwrap();
    p
}

/// What one process cost.
#[derive(Debug, Clone, Copy)]
pub struct Usage {
    /// Wall time, seconds.
    pub wall: f64,
    /// User CPU time, seconds.
    pub user: f64,
    /// System CPU time, seconds.
    pub sys: f64,
    /// Peak resident memory, MB (2^20 bytes).
    pub peak_mb: f64,
}

/// Runs `cmd` (it must succeed) and measures it.
pub fn usage(cmd: &mut Command) -> Usage {
    let t = Instant::now();
    let child = cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waits for our own child and fills structs we own; the Child is not waited on
    // again (it is forgotten below)
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let wall = t.elapsed().as_secs_f64();
    assert_eq!(r, pid, "wait4");
    assert!(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0, "{cmd:?} failed");
    std::mem::forget(child);
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Usage { wall, user: secs(usage.ru_utime), sys: secs(usage.ru_stime), peak_mb: usage.ru_maxrss as f64 / 1024.0 }
}

/// How many times each process is run (`GYROFUSE_BENCH_REPEATS`, default 3): the machine
/// is shared, and the best of a few is what the code costs.
pub fn repeats() -> usize {
    std::env::var("GYROFUSE_BENCH_REPEATS").ok().and_then(|v| v.parse().ok()).unwrap_or(3)
}

/// The best of `repeats` runs of the command `make` gives, by wall time.
pub fn best(repeats: usize, mut make: impl FnMut() -> Command) -> Usage {
    (0..repeats.max(1)).map(|_| usage(&mut make())).min_by(|a, b| a.wall.total_cmp(&b.wall)).unwrap()
}

/// Runs `cmd` (it must succeed); returns (seconds, peak RSS of that process in MB).
pub fn timed(cmd: &mut Command) -> (f64, f64) {
    let u = usage(cmd);
    (u.wall, u.peak_mb)
}
