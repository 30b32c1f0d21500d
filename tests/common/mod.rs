//! Shared loaders for the integration tests: the reference case in `../shared/reference/`.
#![allow(dead_code)]

pub mod simulate;

use std::path::PathBuf;

use serde_json::Value;

/// Writes a simulated recording of 1 Hz rates (10 Hz block-averaged) with `gyrofuse
/// simulate`, `seconds` long, with `extra` arguments (seed, faults).
pub fn simulate_rates(path: &std::path::Path, seconds: u32, extra: &[&str]) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gyrofuse"))
        .args(["simulate", "-o", path.to_str().unwrap(), "--force", "--output-rates", "--rate", "10"])
        .args(["--average", "1", "--duration", &seconds.to_string()])
        .args(extra)
        .output()
        .expect("binary runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `../shared` beside the repository (CI keeps a copy there too).
pub fn shared_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared");
    assert!(dir.is_dir(), "the shared reference data are expected at {}", dir.display());
    dir
}

pub fn read_json(name: &str) -> Value {
    let path = shared_dir().join("reference").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

pub fn reference() -> Value {
    read_json("paper_like_seed1.reference.json")
}

/// Calibrated rates (deg/s) of the paper-like case, one Vec per gyro, from the CSV's volts
/// and the truth's null and scale factor.
pub fn paper_rates() -> Vec<Vec<f64>> {
    let truth = read_json("paper_like_seed1.truth.json");
    let gyros = truth["gyros"].as_array().unwrap();
    let path = shared_dir().join("reference/paper_like_seed1.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut out = vec![Vec::new(); gyros.len()];
    let cols: Vec<usize> =
        (1..=gyros.len()).map(|g| header.iter().position(|h| *h == format!("gyro{g}_v")).unwrap()).collect();
    for line in lines {
        let fields: Vec<&str> = line.split(',').collect();
        for (g, &c) in cols.iter().enumerate() {
            let v: f64 = fields[c].parse().unwrap();
            let null = gyros[g]["null_v"].as_f64().unwrap();
            let sf = gyros[g]["scale_factor_v_per_dps"].as_f64().unwrap();
            out[g].push((v - null) / sf);
        }
    }
    out
}

pub fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

pub fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(f64s).collect()
}

pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// The first `len` rows of `s`, as a run sees the series while it is still being read.
pub fn first_rows(s: &gyrofuse::series::ModelSeries, len: usize) -> gyrofuse::series::ModelSeries {
    gyrofuse::series::ModelSeries {
        gyros: s.gyros.clone(),
        rate_hz: s.rate_hz,
        timestamps: s.timestamps.slice(0..len),
        rates: s.rates.iter().map(|r| r[..len].to_vec().into()).collect(),
        segments: clipped(&s.segments, len),
        temperatures: None,
    }
}

/// The segments of the first `len` rows.
pub fn clipped(segments: &[gyrofuse::series::Segment], len: usize) -> Vec<gyrofuse::series::Segment> {
    segments
        .iter()
        .filter(|g| g.start < len)
        .map(|g| gyrofuse::series::Segment { start: g.start, end: g.end.min(len) })
        .collect()
}

/// A Parquet file's batches, footer metadata and schema.
pub fn read_parquet_schema(
    path: &std::path::Path,
) -> (Vec<arrow_array::RecordBatch>, std::collections::HashMap<String, String>, arrow_schema::SchemaRef) {
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let b = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(path).unwrap()).unwrap();
    let schema = b.schema().clone();
    let meta = b
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| kv.iter().map(|k| (k.key.clone(), k.value.clone().unwrap_or_default())).collect())
        .unwrap_or_default();
    (b.build().unwrap().map(|r| r.unwrap()).collect(), meta, schema)
}

/// Checks a written table against its schema file in schemas/tables/.
pub fn check_schema(path: &std::path::Path, schema_file: &str, gyros: &[&str]) {
    let spec: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/tables").join(schema_file),
        )
        .unwrap(),
    )
    .unwrap();
    let (_, meta, schema) = read_parquet_schema(path);
    let mut want: Vec<(String, String, bool)> = Vec::new();
    for c in spec["columns"].as_array().unwrap() {
        let (name, ty, nullable) =
            (c["name"].as_str().unwrap(), c["type"].as_str().unwrap(), c["nullable"].as_bool().unwrap());
        if name == "<gyro>" {
            want.extend(gyros.iter().map(|g| (g.to_string(), ty.to_string(), nullable)));
        } else {
            want.push((name.into(), ty.into(), nullable));
        }
    }
    let got: Vec<(String, String, bool)> =
        schema.fields().iter().map(|f| (f.name().clone(), f.data_type().to_string(), f.is_nullable())).collect();
    assert_eq!(got, want, "{}", path.display());
    for key in ["gyrofuse_version", "pipeline", "input_file", "input_size", "input_hash"] {
        assert!(meta.contains_key(key), "{}: footer metadata lacks {key}", path.display());
    }
}
