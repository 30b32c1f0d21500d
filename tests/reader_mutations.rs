//! The readers' fuzz property on stable Rust: thousands of deterministic mutations of real
//! recordings (truncations, byte flips, spliced garbage) are each read or refused with an
//! error naming the file, never a panic. `fuzz/` holds the same property for cargo-fuzz.

use std::path::Path;

use gyrofuse::io::{self, ReadOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn mutate(rng: &mut ChaCha8Rng, src: &[u8]) -> Vec<u8> {
    let mut b = src.to_vec();
    match rng.random_range(0..4) {
        0 => b.truncate(rng.random_range(0..b.len())),
        1 => {
            for _ in 0..rng.random_range(1..16) {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
        }
        2 => {
            let i = rng.random_range(0..b.len());
            let n = rng.random_range(1..64).min(b.len() - i);
            for x in &mut b[i..i + n] {
                *x = rng.random();
            }
        }
        _ => {
            let i = rng.random_range(0..b.len());
            let junk: Vec<u8> = (0..rng.random_range(1..200)).map(|_| rng.random()).collect();
            b.splice(i..i, junk);
        }
    }
    b
}

#[test]
fn mutated_recordings_never_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("gyrofuse-mut-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut read, mut refused) = (0, 0);
    for (src, per_file) in [
        ("testdata/array6_1h.parquet", 150),
        ("testdata/formats/array6_1h.mcap", 150),
        ("testdata/ros2/imu6_10hz_10min.mcap", 100),
        ("testdata/formats/array6_1h.csv", 100),
    ] {
        let bytes = std::fs::read(root.join(src)).unwrap();
        let ext = Path::new(src).extension().unwrap().to_string_lossy().to_string();
        for k in 0..per_file {
            let path = dir.join(format!("m{k}.{ext}"));
            std::fs::write(&path, mutate(&mut rng, &bytes)).unwrap();
            match io::read_all(&path, &ReadOptions::default()) {
                Ok(_) => read += 1,
                Err(e) => {
                    assert!(e.to_string().contains(&format!("m{k}.{ext}")), "{e}");
                    refused += 1;
                }
            }
        }
    }
    eprintln!("{read} mutants read, {refused} refused");
    assert!(refused > 100);
    std::fs::remove_dir_all(&dir).ok();
}
