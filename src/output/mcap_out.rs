//! `<stem>.mcap`: the run's results for Foxglove.
//!
//! Topics `/gyrofuse/fused`, `/gyrofuse/weights` and `/gyrofuse/faults` in JSON with JSON
//! Schemas (`schemas/mcap/`), which Foxglove plots without any ROS installation; the report
//! as the attachment `report.json`; the run parameters as the metadata record
//! `gyrofuse.run`.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};
use serde_json::json;

use crate::fusion::rolling::Fusion;
use crate::io::mcap::{close_writer, create_writer};
use crate::io::{IoError, IoErrorKind, IoResult};
use crate::report::faults::Fault;
use crate::series::ModelSeries;

/// Topic of the fused output.
pub const FUSED_TOPIC: &str = "/gyrofuse/fused";
/// Topic of the weights.
pub const WEIGHTS_TOPIC: &str = "/gyrofuse/weights";
/// Topic of the faults.
pub const FAULTS_TOPIC: &str = "/gyrofuse/faults";

const FUSED_SCHEMA: &str = include_str!("../../schemas/mcap/Fused.schema.json");
const WEIGHTS_SCHEMA: &str = include_str!("../../schemas/mcap/Weights.schema.json");
const FAULT_SCHEMA: &str = include_str!("../../schemas/mcap/Fault.schema.json");

fn num(v: f64) -> serde_json::Value {
    if v.is_finite() {
        json!(v)
    } else {
        serde_json::Value::Null
    }
}

/// `<stem>.mcap`, written block by block as the fusion advances; the faults, the report
/// and the metadata go in when it is complete.
pub struct McapResults {
    path: std::path::PathBuf,
    writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    fused: u16,
    weights: u16,
    faults: u16,
}

impl McapResults {
    /// Creates the file with its schemas and channels.
    pub fn create(path: &Path) -> IoResult<Self> {
        let err = |e: mcap::McapError| IoError::new(path, IoErrorKind::Invalid(e.to_string()));
        let mut w = create_writer(path, "")?;
        let none = BTreeMap::new();
        let sf = w.add_schema("gyrofuse.Fused", "jsonschema", FUSED_SCHEMA.as_bytes()).map_err(err)?;
        let sw = w.add_schema("gyrofuse.Weights", "jsonschema", WEIGHTS_SCHEMA.as_bytes()).map_err(err)?;
        let sa = w.add_schema("gyrofuse.Fault", "jsonschema", FAULT_SCHEMA.as_bytes()).map_err(err)?;
        let fused = w.add_channel(sf, FUSED_TOPIC, "json", &none).map_err(err)?;
        let weights = w.add_channel(sw, WEIGHTS_TOPIC, "json", &none).map_err(err)?;
        let faults = w.add_channel(sa, FAULTS_TOPIC, "json", &none).map_err(err)?;
        Ok(McapResults { path: path.to_path_buf(), writer: w, fused, weights, faults })
    }

    fn log_time(&self, ns: i64) -> IoResult<u64> {
        u64::try_from(ns).map_err(|_| {
            IoError::new(&self.path, IoErrorKind::Invalid(format!("timestamp {ns} ns cannot be stored in MCAP")))
        })
    }

    fn err(&self, e: mcap::McapError) -> IoError {
        IoError::new(&self.path, IoErrorKind::Invalid(e.to_string()))
    }

    /// Appends the fused rate and weights of the rows of `f` (a block of the run's own
    /// fusion).
    pub fn write(&mut self, s: &ModelSeries, f: &Fusion) -> IoResult<()> {
        for t in f.start..f.end() {
            let i = t - f.start;
            let lt = self.log_time(s.timestamps.at(t))?;
            let fused = json!({ "rate": num(f.rate[i]), "variance": num(f.variance[i]), "mode": f.mode_name(t) });
            let mut weights = serde_json::Map::new();
            for (g, col) in s.gyros.iter().zip(&f.weights) {
                weights.insert(g.clone(), json!(col[i]));
            }
            let seq = t as u32;
            let header = MessageHeader { channel_id: self.fused, sequence: seq, log_time: lt, publish_time: lt };
            let r = self.writer.write_to_known_channel(&header, fused.to_string().as_bytes());
            r.map_err(|e| self.err(e))?;
            let body = serde_json::Value::Object(weights).to_string();
            let header = MessageHeader { channel_id: self.weights, sequence: seq, log_time: lt, publish_time: lt };
            let r = self.writer.write_to_known_channel(&header, body.as_bytes());
            r.map_err(|e| self.err(e))?;
        }
        Ok(())
    }

    /// Adds the faults, the report (attachment `report.json`) and the run's metadata, and
    /// closes the file.
    pub fn finish(
        mut self,
        s: &ModelSeries,
        faults: &[Fault],
        report_json: &str,
        meta: &[(String, String)],
    ) -> IoResult<()> {
        for (i, fault) in faults.iter().enumerate() {
            let lt = self.log_time(fault.start_ns)?;
            let body = serde_json::to_string(fault).expect("plain struct");
            let header = MessageHeader { channel_id: self.faults, sequence: i as u32, log_time: lt, publish_time: lt };
            let r = self.writer.write_to_known_channel(&header, body.as_bytes());
            r.map_err(|e| self.err(e))?;
        }
        let when = s.timestamps.last().unwrap_or(0).max(0) as u64;
        let r = self.writer.attach(&mcap::Attachment {
            log_time: when,
            create_time: when,
            name: "report.json".into(),
            media_type: "application/json".into(),
            data: std::borrow::Cow::Borrowed(report_json.as_bytes()),
        });
        r.map_err(|e| self.err(e))?;
        let r = self
            .writer
            .write_metadata(&Metadata { name: "gyrofuse.run".into(), metadata: meta.iter().cloned().collect() });
        r.map_err(|e| self.err(e))?;
        close_writer(self.writer, &self.path)
    }
}
