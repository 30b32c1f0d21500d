//! Shared by the reader targets: the bytes saved as a file of the given extension (the
//! readers work on paths) must be read or refused with an error: never an uncaught panic,
//! a hang or an unbounded allocation (libFuzzer's -timeout and -malloc_limit_mb catch
//! those).
//!
//! The readers turn a panic inside a decoder crate into an error about the file (the
//! parquet crate panics on some corrupt pages); libfuzzer-sys's panic hook would abort
//! before that, so the default hook is put back: a panic our code does not catch still
//! reaches libfuzzer-sys and is reported as a crash.

static HOOK: std::sync::Once = std::sync::Once::new();

pub fn read_as(ext: &str, data: &[u8]) {
    HOOK.call_once(|| std::panic::set_hook(Box::new(|_| {})));
    let path = std::env::temp_dir().join(format!("gyrofuse-fuzz-{}.{ext}", std::process::id()));
    if std::fs::write(&path, data).is_ok() {
        let _ = gyrofuse::io::read_all(&path, &gyrofuse::io::ReadOptions::default());
    }
    let _ = std::fs::remove_file(&path);
}
