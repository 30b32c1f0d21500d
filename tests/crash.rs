//! Crash safety and concurrency of `gyrofuse run`: killed with SIGKILL at random moments,
//! two runs on one output folder, a read-only or full output disk, read-only inputs.
//!
//! The disk cases mount a small tmpfs in a private mount namespace (`unshare -rm`, no
//! root needed), so the test sees exactly what a user with such a disk would.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_gyrofuse");

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gyrofuse-crash-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn gyrofuse(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("binary runs")
}

/// Four half-hour recordings (1 Hz rates, one with a noise burst) in `dir/in`.
fn inputs(dir: &Path) -> PathBuf {
    let d = dir.join("in");
    std::fs::create_dir_all(&d).unwrap();
    for seed in 1..=4 {
        let p = d.join(format!("night{seed}.parquet"));
        let seed = seed.to_string();
        common::simulate_rates(&p, 1800, &["--seed", &seed, "--fault", "2:noise_burst:5@1200"]);
    }
    d
}

/// Every file under `dir`, by relative path, with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// The outputs that look complete (visible folders); each must have its manifest.
fn complete_outputs(out: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(out) else { return Vec::new() };
    let mut names = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if e.path().is_dir() && !name.starts_with('.') {
            assert!(e.path().join("manifest.json").is_file(), "{name} is visible without a manifest");
            names.push(name);
        }
    }
    names.sort();
    names
}

#[test]
fn sigkill_at_random_moments_never_leaves_a_false_output_and_a_rerun_finishes_identically() {
    let d = tmpdir("kill");
    let input = inputs(&d);
    let reference = d.join("reference");
    let t0 = Instant::now();
    let o = gyrofuse(&["run", s(&input), "--out", s(&reference), "--quiet", "--threads", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let full = t0.elapsed();
    let want: BTreeMap<String, BTreeMap<String, Vec<u8>>> =
        complete_outputs(&reference).into_iter().map(|n| (n.clone(), files(&reference.join(&n)))).collect();
    assert_eq!(want.len(), 4);
    // kill at moments spread over the whole run, until 20 runs were killed while running:
    // on a fresh folder, or (every other time) while --force replaces complete outputs
    let out = d.join("out");
    let mut x: u64 = 0x9e3779b97f4a7c15;
    let (mut killed, mut tries) = (0, 0);
    while killed < 20 && tries < 60 {
        let k = tries;
        tries += 1;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let at = full.mul_f64((x % 1000) as f64 / 1000.0);
        let force = k % 2 == 1;
        if !force {
            let _ = std::fs::remove_dir_all(&out);
        }
        let mut args = vec!["run", s(&input), "--out", s(&out), "--quiet", "--threads", "1"];
        if force {
            args.push("--force");
        }
        let mut child = Command::new(BIN).args(&args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        std::thread::sleep(at);
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            killed += 1;
        }
        child.wait().unwrap();
        // whatever is visible is complete and right
        for name in complete_outputs(&out) {
            assert!(files(&out.join(&name)) == want[&name], "{name} after a kill at {at:?}");
        }
        // a rerun without --force finishes the job: the same bytes as the uninterrupted run
        let o = gyrofuse(&["run", s(&input), "--out", s(&out), "--quiet"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let got = complete_outputs(&out);
        assert_eq!(got.len(), 4, "{got:?}");
        for name in got {
            assert!(
                files(&out.join(&name)) == want[&name],
                "{name} differs from the uninterrupted run (kill at {at:?})"
            );
        }
        // and the leftovers of the killed run are gone
        let hidden: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".partial-") || n.contains(".old-"))
            .collect();
        assert!(hidden.is_empty(), "{hidden:?}");
    }
    eprintln!("killed {killed} of {tries} runs (uninterrupted: {full:?})");
    assert!(killed >= 20, "only {killed} runs were still running when killed");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn two_runs_on_one_output_folder_do_not_corrupt_each_other() {
    let d = tmpdir("two");
    let input = inputs(&d);
    let reference = d.join("reference");
    assert!(gyrofuse(&["run", s(&input), "--out", s(&reference), "--quiet"]).status.success());
    let out = d.join("out");
    let spawn = || {
        Command::new(BIN)
            .args(["run", s(&input), "--out", s(&out), "--quiet", "--threads", "2"])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(
        a.status.success() && b.status.success(),
        "{}{}",
        String::from_utf8_lossy(&a.stderr),
        String::from_utf8_lossy(&b.stderr)
    );
    for name in complete_outputs(&reference) {
        assert!(files(&out.join(&name)) == files(&reference.join(&name)), "{name}");
    }
    assert_eq!(complete_outputs(&out).len(), 4);
    std::fs::remove_dir_all(&d).ok();
}

/// Runs `script` (sh) in a private mount namespace; returns its output.
fn in_namespace(script: &str) -> Output {
    let o = Command::new("unshare").args(["-rm", "sh", "-c", script]).output();
    let o = o.expect("unshare (util-linux) runs");
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("unshare failed"),
        "private mount namespaces are needed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

#[test]
fn a_read_only_or_full_output_disk_gives_a_clear_error() {
    let d = tmpdir("disk");
    let input = inputs(&d);
    let mnt = d.join("mnt");
    std::fs::create_dir_all(&mnt).unwrap();
    for (opts, cause) in [("ro,size=1m", "Read-only file system"), ("size=64k", "No space left on device")] {
        let script = format!(
            "mount -t tmpfs -o {opts} tmpfs {m} || exit 99; {bin} run {i} --out {m}/out --quiet; echo \"exit=$?\"; \
             ls -A {m}/out 2>/dev/null",
            m = s(&mnt),
            bin = BIN,
            i = s(&input)
        );
        let o = in_namespace(&script);
        let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert_ne!(o.status.code(), Some(99), "tmpfs mount failed: {err}");
        assert!(out.contains("exit=1"), "{out}{err}");
        assert!(err.contains(cause) && err.contains("out"), "names the path and the cause: {err}");
        assert!(err.contains("FAILED") && err.contains("night1.parquet"), "names the input too: {err}");
        assert!(!err.contains("panicked"), "{err}");
        // nothing that looks complete: only hidden claims (and no partial folders)
        let left: Vec<&str> = out.lines().filter(|l| !l.starts_with("exit=")).collect();
        assert!(left.iter().all(|n| n.ends_with(".lock")), "{opts}: left {left:?}");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn inputs_are_never_written_to() {
    let d = tmpdir("ro-in");
    let input = inputs(&d);
    let before: Vec<(PathBuf, Vec<u8>, std::time::SystemTime)> = std::fs::read_dir(&input)
        .unwrap()
        .flatten()
        .map(|e| (e.path(), std::fs::read(e.path()).unwrap(), e.metadata().unwrap().modified().unwrap()))
        .collect();
    for (p, _, _) in &before {
        let mut perm = std::fs::metadata(p).unwrap().permissions();
        perm.set_readonly(true);
        std::fs::set_permissions(p, perm).unwrap();
    }
    // the input folder mounted read-only too: root ignores file permissions
    let out = d.join("out");
    let script = format!(
        "mount --bind {i} {i} && mount -o remount,bind,ro {i} || exit 99; {bin} run {i} --out {o} --quiet; echo \"exit=$?\"",
        i = s(&input),
        o = s(&out),
        bin = BIN
    );
    let o = in_namespace(&script);
    let (stdout, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_ne!(o.status.code(), Some(99), "bind mount failed: {err}");
    assert!(stdout.contains("exit=0"), "{stdout}{err}");
    assert_eq!(complete_outputs(&out).len(), 4);
    std::thread::sleep(Duration::from_millis(10));
    for (p, bytes, mtime) in &before {
        assert_eq!(&std::fs::read(p).unwrap(), bytes, "{}", p.display());
        assert_eq!(&std::fs::metadata(p).unwrap().modified().unwrap(), mtime, "{}", p.display());
    }
    std::fs::remove_dir_all(&d).ok();
}
