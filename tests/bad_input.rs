//! Bad input to `gyrofuse run`, one test per case: a clear message naming the file and the
//! cause, the right exit code (1: an input failed, 2: the configuration is wrong), no panic,
//! no output that looks complete for the failed input, and the other inputs of the same run
//! still processed. Inputs the tool can use despite a problem (a gap, a missing gyro, a
//! short recording, a gyro at the rail) are processed, with a warning that says what it did.

mod common;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, TimestampNanosecondType};
use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, StringArray, TimestampNanosecondArray};
use arrow_schema::{DataType, Field, Schema, TimeUnit};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;

const BIN: &str = env!("CARGO_BIN_EXE_gyrofuse");

/// A test's own temporary folder, removed with everything in it when the test ends.
struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = PathBuf;
    fn deref(&self) -> &PathBuf {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn tmpdir(tag: &str) -> TempDir {
    let d = std::env::temp_dir().join(format!("gyrofuse-bad-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    TempDir(d)
}

fn gyrofuse(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A good 1 Hz six-gyro recording of `seconds` (rates, deg/s).
fn good(dir: &Path, name: &str, seconds: u32) -> PathBuf {
    let p = dir.join(name);
    common::simulate_rates(&p, seconds, &[]);
    p
}

fn read_batch(path: &Path) -> RecordBatch {
    let r = ParquetRecordBatchReaderBuilder::try_new(File::open(path).unwrap()).unwrap().build().unwrap();
    let batches: Vec<RecordBatch> = r.map(|b| b.unwrap()).collect();
    arrow_select_concat(&batches)
}

fn arrow_select_concat(batches: &[RecordBatch]) -> RecordBatch {
    // small files: one batch is enough, else rebuild column by column
    if batches.len() == 1 {
        return batches[0].clone();
    }
    let schema = batches[0].schema();
    let cols: Vec<ArrayRef> = (0..schema.fields().len())
        .map(|c| {
            let parts: Vec<&dyn Array> = batches.iter().map(|b| b.column(c).as_ref()).collect();
            concat(&parts)
        })
        .collect();
    RecordBatch::try_new(schema, cols).unwrap()
}

fn concat(parts: &[&dyn Array]) -> ArrayRef {
    match parts[0].data_type() {
        DataType::Float64 => Arc::new(Float64Array::from_iter(
            parts.iter().flat_map(|a| a.as_primitive::<Float64Type>().iter().collect::<Vec<_>>()),
        )),
        DataType::Timestamp(TimeUnit::Nanosecond, tz) => Arc::new(
            TimestampNanosecondArray::from_iter(
                parts.iter().flat_map(|a| a.as_primitive::<TimestampNanosecondType>().iter().collect::<Vec<_>>()),
            )
            .with_timezone_opt(tz.clone()),
        ),
        t => panic!("unexpected column type {t}"),
    }
}

fn write_batch(path: &Path, b: &RecordBatch) {
    let mut w = ArrowWriter::try_new(File::create(path).unwrap(), b.schema(), None).unwrap();
    w.write(b).unwrap();
    w.close().unwrap();
}

/// `b` with column `name` replaced.
fn with_column(b: &RecordBatch, name: &str, col: ArrayRef) -> RecordBatch {
    let schema = b.schema();
    let fields: Vec<Field> = schema
        .fields()
        .iter()
        .map(|f| if f.name() == name { Field::new(name, col.data_type().clone(), true) } else { f.as_ref().clone() })
        .collect();
    let cols: Vec<ArrayRef> = schema
        .fields()
        .iter()
        .enumerate()
        .map(|(i, f)| if f.name() == name { col.clone() } else { b.column(i).clone() })
        .collect();
    RecordBatch::try_new(Arc::new(Schema::new(fields)), cols).unwrap()
}

fn timestamps(b: &RecordBatch) -> Vec<i64> {
    b.column_by_name("timestamp").unwrap().as_primitive::<TimestampNanosecondType>().values().to_vec()
}

fn with_timestamps(b: &RecordBatch, ts: Vec<i64>) -> RecordBatch {
    with_column(b, "timestamp", Arc::new(TimestampNanosecondArray::from(ts).with_timezone("UTC")))
}

/// Runs `gyrofuse run` on `bad` beside a good recording; checks a refusal naming the file
/// and every word of `cause`, exit code `code`, no output for `bad` that looks complete,
/// and the good recording processed.
fn refused(dir: &Path, bad: &Path, extra: &[&str], cause: &[&str]) -> String {
    let ok = good(dir, "fine.parquet", 900);
    let out = dir.join("out");
    let mut args = vec!["run", s(bad), s(&ok), "--out", s(&out), "--quiet"];
    args.extend_from_slice(extra);
    let o = gyrofuse(&args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    let file = bad.file_name().unwrap().to_str().unwrap();
    assert!(e.contains(file), "the message names the file: {e}");
    for w in cause {
        assert!(e.contains(w), "the message says '{w}': {e}");
    }
    let stem = bad.file_stem().unwrap().to_str().unwrap();
    assert!(!out.join(stem).exists(), "no output for {file}");
    assert_no_complete_partials(&out);
    assert!(out.join("fine/manifest.json").is_file(), "the other input is processed: {e}");
    e
}

/// Nothing in `out` looks complete but the finished folders (hidden leftovers are allowed).
fn assert_no_complete_partials(out: &Path) {
    for e in std::fs::read_dir(out).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if e.path().is_dir() && !name.starts_with('.') {
            assert!(e.path().join("manifest.json").is_file(), "{name} looks like an output but has no manifest");
        }
    }
}

/// Runs `gyrofuse run` on `input` alone; it must succeed, with warnings holding `warn`.
fn accepted(dir: &Path, input: &Path, extra: &[&str], warn: &[&str]) -> PathBuf {
    let out = dir.join("out");
    let mut args = vec!["run", s(input), "--out", s(&out), "--quiet"];
    args.extend_from_slice(extra);
    let o = gyrofuse(&args);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    for w in warn {
        assert!(e.lines().any(|l| l.starts_with("warning: ") && l.contains(w)), "a warning says '{w}': {e}");
    }
    let d = out.join(input.file_stem().unwrap());
    assert!(d.join("manifest.json").is_file());
    d
}

fn report(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

/// A small xorshift for reproducible offsets.
fn offsets(seed: u64, n: usize, below: usize) -> Vec<usize> {
    let mut x = seed;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            8 + (x as usize) % (below - 8)
        })
        .collect()
}

#[test]
fn mcap_truncated_at_ten_random_offsets() {
    let d = tmpdir("mcap-cut");
    let src = good(&d, "src.parquet", 900);
    let mcap = d.join("src.mcap");
    assert!(gyrofuse(&["convert", s(&src), s(&mcap)]).status.success());
    let bytes = std::fs::read(&mcap).unwrap();
    for (i, off) in offsets(7, 10, bytes.len()).into_iter().enumerate() {
        let cut = d.join(format!("cut{i}.mcap"));
        std::fs::write(&cut, &bytes[..off]).unwrap();
        refused(&d, &cut, &[], &["MCAP"]);
        std::fs::remove_file(&cut).unwrap();
    }
}

#[test]
fn mcap_with_a_bad_crc() {
    let d = tmpdir("mcap-crc");
    let src = good(&d, "src.parquet", 900);
    let mcap = d.join("src.mcap");
    assert!(gyrofuse(&["convert", s(&src), s(&mcap)]).status.success());
    let mut bytes = std::fs::read(&mcap).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    let bad = d.join("crc.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    refused(&d, &bad, &[], &["CRC"]);
}

#[test]
fn mcap_with_an_unknown_schema() {
    let d = tmpdir("mcap-schema");
    let bad = d.join("chatter.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(File::create(&bad).unwrap())).unwrap();
    let schema = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data").unwrap();
    let ch = w.add_channel(schema, "/chatter", "cdr", &Default::default()).unwrap();
    for i in 0..10u64 {
        let header = mcap::records::MessageHeader { channel_id: ch, sequence: i as u32, log_time: i, publish_time: i };
        w.write_to_known_channel(&header, &[0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    refused(&d, &bad, &[], &["no gyro data", "/chatter", "std_msgs/msg/String"]);
}

#[test]
fn mcap_with_a_topic_missing() {
    let d = tmpdir("mcap-topic");
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/ros2/imu6_10hz_10min.mcap");
    let bad = d.join("imu.mcap");
    std::fs::copy(&sample, &bad).unwrap();
    let pipe = d.join("p.toml");
    std::fs::write(&pipe, "[input.mcap]\ntopics = [\"/gyro1/imu\", \"/gyro9/imu\"]\n").unwrap();
    refused(&d, &bad, &["--pipeline", s(&pipe)], &["missing topic '/gyro9/imu'", "/gyro2/imu"]);
}

#[test]
fn parquet_truncated() {
    let d = tmpdir("pq-cut");
    let src = good(&d, "src.parquet", 900);
    let bytes = std::fs::read(&src).unwrap();
    let bad = d.join("cut.parquet");
    std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
    refused(&d, &bad, &[], &["not a readable Parquet file"]);
}

#[test]
fn parquet_with_a_wrong_column_type() {
    let d = tmpdir("pq-type");
    let b = read_batch(&good(&d, "src.parquet", 900));
    let text: Vec<String> = b
        .column_by_name("gyro2_rate")
        .unwrap()
        .as_primitive::<Float64Type>()
        .iter()
        .map(|v| format!("{v:?}"))
        .collect();
    let bad = d.join("typed.parquet");
    write_batch(&bad, &with_column(&b, "gyro2_rate", Arc::new(StringArray::from(text))));
    refused(&d, &bad, &[], &["column 'gyro2_rate'", "Utf8"]);
}

#[test]
fn parquet_with_zero_rows() {
    let d = tmpdir("pq-zero");
    let b = read_batch(&good(&d, "src.parquet", 900));
    let bad = d.join("zero.parquet");
    write_batch(&bad, &b.slice(0, 0));
    refused(&d, &bad, &[], &["no complete sample"]);
}

#[test]
fn parquet_with_an_all_nan_gyro() {
    let d = tmpdir("pq-nan");
    let b = read_batch(&good(&d, "src.parquet", 900));
    let input = d.join("nan.parquet");
    write_batch(&input, &with_column(&b, "gyro3_rate", Arc::new(Float64Array::from(vec![f64::NAN; b.num_rows()]))));
    let out = accepted(&d, &input, &[], &["gyro3: every input sample is missing"]);
    // fused on the other five, the gyro annotated as missing throughout
    let r = report(&out);
    let faults = r["faults"].as_array().unwrap();
    assert!(faults.iter().any(|f| f["gyro"] == "gyro3" && f["kind"] == "dropout"), "{faults:?}");
    assert_eq!(r["detection"]["excluded_samples"]["gyro3"], 900);
}

#[test]
fn csv_with_a_stray_text_cell() {
    let d = tmpdir("csv");
    let src = good(&d, "src.parquet", 900);
    let csv = d.join("src.csv");
    assert!(gyrofuse(&["convert", s(&src), s(&csv)]).status.success());
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[41].split(',').map(String::from).collect();
    cells[2] = "n/a".into();
    lines[41] = cells.join(",");
    let bad = d.join("stray.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    refused(&d, &bad, &[], &["line 42", "gyro2_rate", "'n/a' is not a number"]);
}

#[test]
fn timestamps_unsorted_duplicated_or_jumping_back() {
    let d = tmpdir("ts");
    let b = read_batch(&good(&d, "src.parquet", 900));
    let ts = timestamps(&b);
    let mut unsorted = ts.clone();
    unsorted.swap(100, 101);
    let mut duplicated = ts.clone();
    duplicated[201] = duplicated[200];
    let mut back = ts.clone();
    for t in &mut back[500..] {
        *t -= 300_000_000_000;
    }
    for (name, t, at) in [("unsorted", unsorted, 101), ("duplicated", duplicated, 201), ("back", back, 500)] {
        let bad = d.join(format!("{name}.parquet"));
        write_batch(&bad, &with_timestamps(&b, t));
        refused(&d, &bad, &[], &["timestamps are not increasing", &format!("sample {at}"), "--sort"]);
        std::fs::remove_dir_all(d.join("out")).unwrap();
    }
}

#[test]
fn a_one_hour_gap_splits_the_recording() {
    let d = tmpdir("gap");
    let b = read_batch(&good(&d, "src.parquet", 1800));
    let mut ts = timestamps(&b);
    for t in &mut ts[900..] {
        *t += 3_600_000_000_000;
    }
    let input = d.join("gap.parquet");
    write_batch(&input, &with_timestamps(&b, ts.clone()));
    let out = accepted(&d, &input, &[], &["1 gaps split the recording into 2 segments", "3601.0 s"]);
    // no window crosses the gap
    let r = ParquetRecordBatchReaderBuilder::try_new(File::open(out.join("windows.parquet")).unwrap()).unwrap();
    let gap_start = ts[899];
    for batch in r.build().unwrap() {
        let batch = batch.unwrap();
        let start = batch
            .column_by_name("window_start")
            .unwrap()
            .as_primitive::<arrow_array::types::TimestampMicrosecondType>();
        let end =
            batch.column_by_name("window_end").unwrap().as_primitive::<arrow_array::types::TimestampMicrosecondType>();
        for i in 0..batch.num_rows() {
            let (a, z) = (start.value(i) * 1000, end.value(i) * 1000);
            assert!(z <= gap_start + 1_000_000_000 || a > gap_start, "window {a}..{z} crosses the gap at {gap_start}");
        }
    }
}

#[test]
fn a_recording_shorter_than_one_window() {
    let d = tmpdir("short");
    let input = good(&d, "short.parquet", 200);
    let out = accepted(&d, &input, &[], &["no segment is longer than the window (360 samples)"]);
    assert_eq!(report(&out)["windows"], 0);
}

#[test]
fn one_two_and_thirty_two_gyros() {
    let d = tmpdir("gyros");
    let b = read_batch(&good(&d, "src.parquet", 900));
    let ts = b.column_by_name("timestamp").unwrap().clone();
    let rate = |g: usize| b.column_by_name(&format!("gyro{}_rate", g % 6 + 1)).unwrap().clone();
    let table = |n: usize| {
        let mut fields = vec![Field::new("timestamp", ts.data_type().clone(), false)];
        let mut cols = vec![ts.clone()];
        for g in 0..n {
            fields.push(Field::new(format!("gyro{}_rate", g + 1), DataType::Float64, true));
            // the same six noise series, shifted in time so that no two gyros are equal
            let r = rate(g);
            let v = r.as_primitive::<Float64Type>().values();
            let k = g / 6 * 37;
            cols.push(Arc::new(Float64Array::from_iter_values((0..v.len()).map(|i| v[(i + k) % v.len()]))) as ArrayRef);
        }
        RecordBatch::try_new(Arc::new(Schema::new(fields)), cols).unwrap()
    };
    let one = d.join("one.parquet");
    write_batch(&one, &table(1));
    refused(&d, &one, &[], &["only 1 gyro (gyro1); fusing needs at least two"]);
    let two = d.join("two.parquet");
    write_batch(&two, &table(2));
    accepted(&d, &two, &[], &["only 2 gyros: the bias_drift and noise_burst tests need three"]);
    let many = d.join("many.parquet");
    write_batch(&many, &table(32));
    let out = accepted(&d, &many, &[], &[]);
    let w = ParquetRecordBatchReaderBuilder::try_new(File::open(out.join("weights.parquet")).unwrap())
        .unwrap()
        .build()
        .unwrap()
        .map(|b| b.unwrap())
        .last()
        .unwrap();
    let names: Vec<String> = (1..=32).map(|g| format!("gyro{g}")).collect();
    let last = w.num_rows() - 1;
    let sum: f64 = names
        .iter()
        .map(|n| w.column_by_name(n).expect("a weight per gyro").as_primitive::<Float64Type>().value(last))
        .sum();
    assert!((sum - 1.0).abs() < 1e-9, "the 32 weights sum to {sum}");
    assert_eq!(report(&out)["gyros"].as_array().unwrap().len(), 32);
}

#[test]
fn voltages_at_the_rail_are_flagged_and_left_out() {
    let d = tmpdir("rail");
    let v = d.join("volts.parquet");
    let o = gyrofuse(&["simulate", "-o", s(&v), "--rate", "10", "--average", "1", "--duration", "900"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b = read_batch(&v);
    let col = b.column_by_name("gyro2_v").expect("a voltage column").as_primitive::<Float64Type>();
    // the amplifier pinned at its 5 V rail from 400 s to 700 s
    let railed: Vec<f64> = (0..col.len()).map(|i| if (400..700).contains(&i) { 5.0 } else { col.value(i) }).collect();
    let input = d.join("rail.parquet");
    write_batch(&input, &with_column(&b, "gyro2_v", Arc::new(Float64Array::from(railed))));
    std::fs::copy(d.join("volts.calibration.toml"), d.join("rail.calibration.toml")).unwrap();
    // range unknown: a flat output, flagged stuck; range known (the rail is 500 deg/s): saturation
    for (pipeline, kind) in [(None, "stuck"), (Some("[detect]\nrange_dps = 450\n"), "saturation")] {
        let mut extra = vec![];
        let pipe = d.join("p.toml");
        if let Some(text) = pipeline {
            std::fs::write(&pipe, text).unwrap();
            extra = vec!["--pipeline", s(&pipe)];
        }
        let out = accepted(&d, &input, &extra, &[]);
        let r = report(&out);
        let f = r["faults"].as_array().unwrap().iter().find(|f| f["gyro"] == "gyro2").cloned();
        let f = f.unwrap_or_else(|| panic!("gyro2 not annotated: {}", r["faults"]));
        assert_eq!(f["kind"], kind, "{f}");
        assert!(r["detection"]["excluded_samples"]["gyro2"].as_u64().unwrap() >= 295, "{}", r["detection"]);
        std::fs::remove_dir_all(d.join("out")).unwrap();
    }
}

#[test]
fn pipeline_errors_name_the_file_and_the_key() {
    let d = tmpdir("pipe");
    let input = good(&d, "fine.parquet", 900);
    for (text, words) in [
        ("[rolling]\nwindoww = 360\n", vec!["unknown field `windoww`", "window"]),
        ("[rolling]\nwindow = -5\n", vec!["window", "-5"]),
        ("[rolling]\nwindow = 100\nstep = 200\n", vec!["rolling.step", "200"]),
    ] {
        let pipe = d.join("bad.toml");
        std::fs::write(&pipe, text).unwrap();
        let out = d.join("out");
        let o = gyrofuse(&["run", s(&input), "--out", s(&out), "--pipeline", s(&pipe)]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(e.contains("bad.toml"), "{e}");
        for w in words {
            assert!(e.contains(w), "'{w}': {e}");
        }
        assert!(!out.exists(), "nothing is written for a bad configuration");
    }
}

/// A length inside a record that claims more than the record holds (found by the fuzz
/// target `mcap`: the parser allocated 1.5 GB for a Metadata string) is refused at once.
#[test]
fn mcap_with_a_length_past_its_record() {
    let d = tmpdir("mcap-len");
    let src = good(&d, "src.parquet", 900);
    let mcap = d.join("src.mcap");
    assert!(gyrofuse(&["convert", s(&src), s(&mcap)]).status.success());
    let mut bytes = std::fs::read(&mcap).unwrap();
    // the converter's metadata record holds "converted_from": "<file name>"
    let key = b"converted_from";
    let at = bytes.windows(key.len()).position(|w| w == key).expect("a metadata record") + key.len();
    bytes[at..at + 4].copy_from_slice(&1_568_487_477u32.to_le_bytes());
    let bad = d.join("length.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    refused(&d, &bad, &[], &["runs past the record's end"]);
}
