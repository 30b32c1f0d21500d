//! Shared by the reader targets: the bytes saved as a file of the given extension (the
//! readers work on paths) must be read or refused with an error: never a panic, a hang
//! or an unbounded allocation (libFuzzer's -timeout and -malloc_limit_mb catch those).

pub fn read_as(ext: &str, data: &[u8]) {
    let path = std::env::temp_dir().join(format!("gyrofuse-fuzz-{}.{ext}", std::process::id()));
    if std::fs::write(&path, data).is_ok() {
        let _ = gyrofuse::io::read_all(&path, &gyrofuse::io::ReadOptions::default());
    }
}
