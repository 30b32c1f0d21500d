//! Any byte string, saved as a Parquet, MCAP or CSV file (the first byte picks which), must
//! be read or refused with an error: never a panic, never a hang.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, body)) = data.split_first() else { return };
    let ext = ["parquet", "mcap", "csv"][pick as usize % 3];
    let path = std::env::temp_dir().join(format!("gyrofuse-fuzz-{}.{ext}", std::process::id()));
    if std::fs::write(&path, body).is_ok() {
        let _ = gyrofuse::io::read_all(&path, &gyrofuse::io::ReadOptions::default());
    }
});
