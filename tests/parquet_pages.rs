//! The guard against Parquet page headers that declare more than their page holds
//! (apache/arrow-rs#10734): the probe of issue 22, built here from a valid file for each of
//! Snappy, LZ4_RAW and ZSTD, is refused by `gyrofuse inspect` with an error naming the
//! file, the column and the row group, at a small peak RSS, and the other inputs of the
//! command are still read.
//!
//! Set `GYROFUSE_PROBE_DIR` to keep the fixtures there (to measure another build on them).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use arrow_array::{Float64Array, RecordBatch, TimestampNanosecondArray};
use arrow_schema::{DataType, Field, Schema, TimeUnit};
use common::shared_dir;
use gyrofuse::io::{self, parquet_pages, IoErrorKind, ReadOptions};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::ParquetMetaDataReader;
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, SerializedFileReader};

/// Rows of the probe: one page of 1.28 MB per gyro column, as in the pyarrow file.
const ROWS: usize = 160_000;

/// What the patched header declares: 128 MiB less one byte, the largest size whose varint
/// has the 4 bytes of the real one (so nothing else in the file moves).
const DECLARED: u32 = (128 << 20) - 1;

fn dir(name: &str) -> (PathBuf, bool) {
    match std::env::var_os("GYROFUSE_PROBE_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            std::fs::create_dir_all(&d).unwrap();
            (d, true)
        }
        None => {
            let d = std::env::temp_dir().join(format!("gyrofuse-pages-{name}-{}", std::process::id()));
            std::fs::create_dir_all(&d).unwrap();
            (d, false)
        }
    }
}

/// A valid recording like pyarrow's: a timestamp column and three gyros, one row group,
/// one page per column (no dictionary), page statistics in the headers.
fn write_valid(path: &Path, codec: Compression) {
    let schema = Arc::new(Schema::new(vec![
        Field::new("timestamp", DataType::Timestamp(TimeUnit::Nanosecond, Some("UTC".into())), false),
        Field::new("gyro1_rate", DataType::Float64, false),
        Field::new("gyro2_rate", DataType::Float64, false),
        Field::new("gyro3_rate", DataType::Float64, false),
    ]));
    let t: Vec<i64> = (0..ROWS as i64).map(|i| 1_700_000_000_000_000_000 + i * 10_000_000).collect();
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut noise = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let gyro =
        |noise: &mut dyn FnMut() -> f64| Arc::new(Float64Array::from_iter_values((0..ROWS).map(|_| 0.01 * noise())));
    let batch = RecordBatch::try_new(
        schema.clone(),
        vec![
            Arc::new(TimestampNanosecondArray::from(t).with_timezone("UTC")),
            gyro(&mut noise),
            gyro(&mut noise),
            gyro(&mut noise),
        ],
    )
    .unwrap();
    let props = WriterProperties::builder()
        .set_compression(codec)
        .set_dictionary_enabled(false)
        .set_data_page_size_limit(8 << 20)
        .set_data_page_row_count_limit(usize::MAX)
        .build();
    let mut w = ArrowWriter::try_new(std::fs::File::create(path).unwrap(), schema, Some(props)).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
}

/// The position and value of the `uncompressed_page_size` varint of the first data page of
/// `column` (the header starts with field 1, the page type, then field 2).
fn size_varint(path: &Path, column: &str) -> (usize, u32) {
    let reader = SerializedFileReader::new(std::fs::File::open(path).unwrap()).unwrap();
    let rg = reader.metadata().row_group(0);
    let chunk = rg.columns().iter().find(|c| c.column_path().string() == column).unwrap();
    assert_eq!(chunk.dictionary_page_offset(), None);
    let at = chunk.data_page_offset() as usize;
    let bytes = std::fs::read(path).unwrap();
    // 0x15: delta 1, i32 (type); 0x00: DATA_PAGE; 0x15: delta 1, i32 (uncompressed size)
    assert_eq!(&bytes[at..at + 3], &[0x15, 0x00, 0x15], "a data page header");
    let v = &bytes[at + 3..at + 7];
    assert!(v[..3].iter().all(|b| b & 0x80 != 0) && v[3] & 0x80 == 0, "a 4-byte varint");
    let zigzag = v.iter().enumerate().fold(0u32, |acc, (i, b)| acc | (u32::from(b & 0x7f) << (7 * i)));
    (at + 3, zigzag >> 1)
}

/// A copy of `valid` whose first `gyro1_rate` data page declares `declared` bytes.
fn patched(valid: &Path, out: &Path, declared: u32) -> u32 {
    let (at, real) = size_varint(valid, "gyro1_rate");
    let zigzag = declared << 1;
    let varint: Vec<u8> = (0..4).map(|i| ((zigzag >> (7 * i)) & 0x7f) as u8 | if i < 3 { 0x80 } else { 0 }).collect();
    assert_eq!(zigzag >> 28, 0, "{declared} fits in 4 varint bytes");
    let mut bytes = std::fs::read(valid).unwrap();
    bytes[at..at + 4].copy_from_slice(&varint);
    std::fs::write(out, bytes).unwrap();
    assert_eq!(size_varint(out, "gyro1_rate").1, declared);
    real
}

/// Runs `gyrofuse inspect files` (its outputs kept in `dir`); (exit code, stdout, stderr,
/// peak RSS of the gyrofuse process in MB).
///
/// The peak comes from GNU time (`/usr/bin/time`), which forks and waits for gyrofuse: the
/// rusage of a process spawned from this test directly counts this test's own memory
/// (hundreds of MB of fixtures, other tests' threads) as its floor, since the kernel
/// carries the spawning address space's high-water mark across `exec`. Without GNU time
/// that bound is used (an upper bound of the peak).
fn run(dir: &Path, files: &[&Path]) -> (i32, String, String, f64) {
    let (out, err, rss) = (dir.join("stdout.txt"), dir.join("stderr.txt"), dir.join("rss.txt"));
    let time = Path::new("/usr/bin/time");
    let mut cmd = if time.exists() {
        let mut c = Command::new(time);
        c.arg("-f").arg("%M").arg("-o").arg(&rss).arg(env!("CARGO_BIN_EXE_gyrofuse"));
        c
    } else {
        Command::new(env!("CARGO_BIN_EXE_gyrofuse"))
    };
    let child = cmd
        .arg("inspect")
        .args(files)
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waits for our own child and fills structs we own; the Child is not waited on
    // again (it is forgotten below)
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4");
    std::mem::forget(child);
    assert!(libc::WIFEXITED(status), "gyrofuse was killed");
    let read = |p: &Path| std::fs::read_to_string(p).unwrap();
    let kb = match time.exists() {
        // GNU time's last line (a line before it says when the command exited non-zero)
        true => read(&rss).lines().last().and_then(|l| l.trim().parse::<f64>().ok()).expect("a peak RSS from time"),
        false => usage.ru_maxrss as f64,
    };
    (libc::WEXITSTATUS(status), read(&out), read(&err), kb / 1024.0)
}

fn codecs() -> [(&'static str, Compression); 3] {
    [
        ("snappy", Compression::SNAPPY),
        ("lz4_raw", Compression::LZ4_RAW),
        ("zstd", Compression::ZSTD(ZstdLevel::try_new(3).unwrap())),
    ]
}

#[test]
fn a_page_declaring_128_mib_is_refused_before_it_is_allocated() {
    let (d, keep) = dir("probe");
    for (name, codec) in codecs() {
        let valid = d.join(format!("intact-{name}.parquet"));
        write_valid(&valid, codec);
        let probe = d.join(format!("probe-{name}.parquet"));
        let real = patched(&valid, &probe, DECLARED);
        assert!((1_280_000..1_290_000).contains(&real), "{name}: a page of {real} bytes");

        let (code, out, _, intact_rss) = run(&d, &[&valid]);
        assert_eq!(code, 0, "{name}: the intact file is read");
        assert!(out.contains("gyro1_rate") || out.contains("gyro1"), "{out}");

        let (code, _, err, rss) = run(&d, &[&probe]);
        eprintln!("{name}: intact {intact_rss:.1} MB, probe {rss:.1} MB: {}", err.trim());
        assert_eq!(code, 1, "{name}: refused");
        for part in [&*probe.to_string_lossy(), "column 'gyro1_rate'", "row group 0", &DECLARED.to_string()] {
            assert!(err.contains(part), "{name}: {part} in {err}");
        }
        assert!(err.contains("total_uncompressed_size"), "{err}");
        assert!(rss < 100.0, "{name}: peak RSS {rss:.1} MB");

        // the library's error, typed
        let e = io::read_all(&probe, &ReadOptions::default()).unwrap_err();
        match &e.kind {
            IoErrorKind::ParquetPage(p) => {
                assert_eq!((p.column.as_str(), p.row_group), ("gyro1_rate", 0), "{e}");
            }
            other => panic!("{name}: {other}"),
        }
    }
    if !keep {
        std::fs::remove_dir_all(&d).ok();
    }
}

#[test]
fn a_snappy_page_declaring_a_few_bytes_more_than_its_data_is_refused() {
    // within the chunk's total_uncompressed_size (which counts the header too), so only the
    // Snappy preamble tells: without the guard the crate accepts it, zeros appended
    let (d, keep) = dir("snappy");
    let valid = d.join("intact-snappy-small.parquet");
    write_valid(&valid, Compression::SNAPPY);
    let (_, real) = size_varint(&valid, "gyro1_rate");
    let probe = d.join("probe-snappy-plus8.parquet");
    patched(&valid, &probe, real + 8);
    let (code, _, err, _) = run(&d, &[&probe]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(&format!("its Snappy data states {real} bytes")), "{err}");
    assert!(err.contains("column 'gyro1_rate', row group 0"), "{err}");
    // a page declaring fewer bytes than it holds
    patched(&valid, &probe, real - 8);
    let (code, _, err, _) = run(&d, &[&probe]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains(&format!("its Snappy data states {real} bytes")), "{err}");
    if !keep {
        std::fs::remove_dir_all(&d).ok();
    }
}

#[test]
fn the_other_inputs_are_still_read() {
    let (d, keep) = dir("others");
    let valid = d.join("intact-zstd.parquet");
    write_valid(&valid, Compression::ZSTD(ZstdLevel::try_new(3).unwrap()));
    let probe = d.join("probe-zstd.parquet");
    patched(&valid, &probe, DECLARED);
    let (code, out, err, _) = run(&d, &[&probe, &valid]);
    assert_eq!(code, 1, "one input failed");
    assert!(err.contains(&*probe.to_string_lossy()), "{err}");
    assert!(out.contains(&*valid.to_string_lossy()), "the intact file is inspected: {out}");
    assert!(!out.contains(&*probe.to_string_lossy()), "{out}");
    if !keep {
        std::fs::remove_dir_all(&d).ok();
    }
}

/// Whether the parquet crate reads every column of `path` to the end without the guard.
fn crate_reads(path: &Path) -> bool {
    let read = || -> Result<(), Box<dyn std::error::Error>> {
        let builder = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(path)?)?;
        for batch in builder.build()? {
            batch?;
        }
        Ok(())
    };
    std::panic::catch_unwind(read).is_ok_and(|r| r.is_ok())
}

#[test]
fn the_guard_accepts_every_file_of_the_parquet_testing_corpus_the_crate_reads() {
    let (mut read, mut refused_by_both, mut n) = (0, Vec::new(), 0);
    for sub in ["data", "bad_data"] {
        let dir = shared_dir().join("parquet-testing").join(sub);
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|f| f.unwrap().path()).collect();
        files.sort();
        for f in files.iter().filter(|f| f.extension().is_some_and(|e| e == "parquet")) {
            n += 1;
            let Ok(meta) = ParquetMetaDataReader::new().parse_and_finish(&std::fs::File::open(f).unwrap()) else {
                continue;
            };
            // every column, every row group (the readers check the columns they read)
            let guard = parquet_pages::check(&std::fs::File::open(f).unwrap(), &meta, |_| true);
            if crate_reads(f) {
                read += 1;
                assert_eq!(guard, Ok(()), "{}: read by the crate, refused by the guard", f.display());
            } else if let Err(e) = guard {
                refused_by_both.push(format!("{}: {e}", f.file_name().unwrap().to_string_lossy()));
            }
        }
    }
    eprintln!(
        "{n} files, {read} read whole by the crate and accepted by the guard; refused by both:\n  {}",
        refused_by_both.join("\n  ")
    );
    assert!(n > 50 && read > 40, "{n} files, {read} read");
}
