//! Timing a whole `gyrofuse` process, as a user runs it: its wall time and its own peak
//! memory (`wait4`'s rusage of that child alone; `RUSAGE_CHILDREN` would give the largest
//! of every child so far).

use std::process::Command;
use std::time::Instant;

/// Runs `cmd` (it must succeed); returns (seconds, peak RSS of that process in MB).
pub fn timed(cmd: &mut Command) -> (f64, f64) {
    let t = Instant::now();
    let child = cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waits for our own child and fills structs we own; the Child is not waited on
    // again (it is forgotten below)
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let secs = t.elapsed().as_secs_f64();
    assert_eq!(r, pid, "wait4");
    assert!(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0, "{cmd:?} failed");
    std::mem::forget(child);
    (secs, usage.ru_maxrss as f64 / 1024.0)
}
