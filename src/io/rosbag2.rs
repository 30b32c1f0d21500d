//! rosbag2 folders: a `metadata.yaml` and the storage files it lists
//! (`relative_file_paths`), read in that order as one recording; a listed path leaving the
//! folder (`..`, absolute, a symbolic link out of it) is refused. Only MCAP storage is read
//! (`ros2 bag convert` turns a sqlite3 bag into one); compressed bags are refused with the
//! command that decompresses them. [`BagWriter`] writes such a folder: one MCAP file of
//! CDR topics with `ros2msg` schemas and the metadata `ros2 bag play` and `rosbags` read.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use serde::{Deserialize, Serialize};

use super::error::{IoError, IoErrorKind, IoResult};
use super::mcap::{close_writer, create_writer};

/// The metadata file of a bag folder.
pub const METADATA: &str = "metadata.yaml";

/// Whether `path` is a rosbag2 folder (a folder holding `metadata.yaml`).
pub fn is_bag(path: &Path) -> bool {
    path.is_dir() && path.join(METADATA).is_file()
}

#[derive(Debug, Deserialize)]
struct Metadata {
    rosbag2_bagfile_information: BagFileInformation,
}

/// The keys we need; the others (and those of later versions) are left alone.
#[derive(Debug, Deserialize)]
struct BagFileInformation {
    #[serde(default)]
    storage_identifier: String,
    #[serde(default)]
    relative_file_paths: Vec<String>,
    #[serde(default)]
    compression_mode: String,
    #[serde(default)]
    compression_format: String,
}

/// The storage files of the bag in `dir`, in reading order, each checked to exist.
pub fn storage_files(dir: &Path) -> IoResult<Vec<PathBuf>> {
    let meta_path = dir.join(METADATA);
    let invalid = |detail: String| IoError::new(&meta_path, IoErrorKind::Invalid(detail));
    let text = std::fs::read_to_string(&meta_path).map_err(|e| IoError::new(&meta_path, e))?;
    let m: Metadata = yaml_serde::from_str(&text).map_err(|e| invalid(format!("not rosbag2 metadata: {e}")))?;
    let info = m.rosbag2_bagfile_information;
    if info.storage_identifier != "mcap" {
        return Err(invalid(format!(
            "storage '{}': gyrofuse reads MCAP bags (convert this one with `ros2 bag convert`, storage_id mcap)",
            info.storage_identifier
        )));
    }
    if !info.compression_mode.is_empty() && !info.compression_mode.eq_ignore_ascii_case("none") {
        return Err(invalid(format!(
            "a compressed bag ({} compression, {}): decompress it with `ros2 bag decompress` first (MCAP's own \
             chunk compression is read as is)",
            info.compression_mode, info.compression_format
        )));
    }
    if info.relative_file_paths.is_empty() {
        return Err(invalid("relative_file_paths lists no file".into()));
    }
    let mut files = Vec::with_capacity(info.relative_file_paths.len());
    for rel in &info.relative_file_paths {
        if let Some(why) = leaves(rel) {
            return Err(invalid(format!(
                "lists {rel}, {why}: refused, not followed (a bag's files are in its folder)"
            )));
        }
        // (older rosbag2 versions wrote the paths with the bag folder's name in front)
        let direct = dir.join(rel);
        let file = match (direct.is_file(), Path::new(rel).file_name()) {
            (true, _) => direct,
            (false, Some(name)) if dir.join(name).is_file() => dir.join(name),
            _ => {
                return Err(invalid(format!(
                    "lists {rel}, which is not in {} (a bag copied without all its files?)",
                    dir.display()
                )))
            }
        };
        if !within(dir, &file) {
            return Err(invalid(format!(
                "lists {rel}, a symbolic link leading out of {}: refused, not followed",
                dir.display()
            )));
        }
        files.push(file);
    }
    Ok(files)
}

/// Why the listed path `rel` would leave the bag's folder whatever the folder holds (a
/// bag's metadata comes from elsewhere): an absolute path or a `..`; `None` if it does not.
fn leaves(rel: &str) -> Option<&'static str> {
    use std::path::Component;
    Path::new(rel).components().find_map(|c| match c {
        Component::Normal(_) | Component::CurDir => None,
        Component::ParentDir => Some("which goes up out of the bag's folder (..)"),
        Component::RootDir | Component::Prefix(_) => Some("an absolute path"),
    })
}

/// Whether `file`, symbolic links resolved, is inside `dir` (symbolic links resolved).
fn within(dir: &Path, file: &Path) -> bool {
    match (dir.canonicalize(), file.canonicalize()) {
        (Ok(d), Ok(f)) => f.starts_with(d),
        _ => false,
    }
}

/// The files whose bytes make up the recording at `path`: the file itself, or a bag's
/// `metadata.yaml` and storage files (what a content hash and a change check read).
pub fn recording_files(path: &Path) -> IoResult<Vec<PathBuf>> {
    if is_bag(path) {
        let mut files = vec![path.join(METADATA)];
        files.extend(storage_files(path)?);
        Ok(files)
    } else {
        Ok(vec![path.to_path_buf()])
    }
}

/// The metadata version written: Humble's (5), which every later rosbag2 and `rosbags`
/// read; its QoS profiles are a YAML string, empty for the defaults.
const WRITTEN_VERSION: u32 = 5;

/// `metadata.yaml` as [`BagWriter`] writes it.
#[derive(Serialize)]
struct WrittenMetadata {
    rosbag2_bagfile_information: WrittenInformation,
}

#[derive(Serialize)]
struct WrittenInformation {
    version: u32,
    storage_identifier: &'static str,
    duration: Nanoseconds,
    starting_time: SinceEpoch,
    message_count: u64,
    topics_with_message_count: Vec<TopicCount>,
    compression_format: &'static str,
    compression_mode: &'static str,
    relative_file_paths: Vec<String>,
    files: Vec<FileInformation>,
}

#[derive(Serialize)]
struct Nanoseconds {
    nanoseconds: u64,
}

#[derive(Serialize)]
struct SinceEpoch {
    nanoseconds_since_epoch: u64,
}

#[derive(Serialize)]
struct TopicCount {
    topic_metadata: TopicMetadata,
    message_count: u64,
}

#[derive(Serialize)]
struct TopicMetadata {
    name: String,
    #[serde(rename = "type")]
    type_name: String,
    serialization_format: &'static str,
    offered_qos_profiles: &'static str,
}

#[derive(Serialize)]
struct FileInformation {
    path: String,
    starting_time: SinceEpoch,
    duration: Nanoseconds,
    message_count: u64,
}

/// A topic of a [`BagWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BagTopic(usize);

/// Writes a rosbag2 folder: `<dir>/<name>_0.mcap` (profile `ros2`, every channel `cdr`
/// with its `ros2msg` schema) and, when finished, `<dir>/metadata.yaml`. Messages are
/// given in time order (CDR with the encapsulation header: [`super::ros2::to_cdr`]).
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// Per topic: name, type, channel id, messages written.
    topics: Vec<(String, String, u16, u64)>,
    first_ns: Option<u64>,
    last_ns: u64,
}

impl BagWriter {
    /// Creates the folder `dir` (its last component names the storage file).
    pub fn create(dir: &Path) -> IoResult<BagWriter> {
        std::fs::create_dir_all(dir).map_err(|e| IoError::new(dir, e))?;
        let stem = dir.file_name().map_or("bag".into(), |s| s.to_string_lossy().into_owned());
        let file_name = format!("{stem}_0.mcap");
        let path = dir.join(&file_name);
        let writer = create_writer(&path, "ros2")?;
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            file_name,
            path,
            writer,
            topics: Vec::new(),
            first_ns: None,
            last_ns: 0,
        })
    }

    fn invalid(&self, detail: String) -> IoError {
        IoError::new(&self.path, IoErrorKind::Invalid(detail))
    }

    /// Adds topic `name` of message type `type_name` (`sensor_msgs/msg/Imu`), whose
    /// definition in the concatenated `ros2msg` form is `schema`.
    pub fn add_topic(&mut self, name: &str, type_name: &str, schema: &str) -> IoResult<BagTopic> {
        let schema_id = self.writer.add_schema(type_name, "ros2msg", schema.as_bytes());
        let schema_id = schema_id.map_err(|e| self.invalid(e.to_string()))?;
        // (rosbag2 reads the QoS from the channel's metadata: empty for the defaults)
        let meta = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
        let channel = self.writer.add_channel(schema_id, name, "cdr", &meta);
        let channel = channel.map_err(|e| self.invalid(e.to_string()))?;
        self.topics.push((name.to_string(), type_name.to_string(), channel, 0));
        Ok(BagTopic(self.topics.len() - 1))
    }

    /// Appends message `cdr` on `topic`, received (log time and publish time) at `ns`.
    pub fn write(&mut self, topic: BagTopic, ns: i64, cdr: &[u8]) -> IoResult<()> {
        let t = u64::try_from(ns).map_err(|_| self.invalid(format!("timestamp {ns} ns is before 1970")))?;
        if t < self.last_ns {
            return Err(
                self.invalid(format!("message at {t} ns after one at {} ns: a bag is in time order", self.last_ns))
            );
        }
        let entry = &mut self.topics[topic.0];
        let header = MessageHeader { channel_id: entry.2, sequence: entry.3 as u32, log_time: t, publish_time: t };
        entry.3 += 1;
        self.first_ns.get_or_insert(t);
        self.last_ns = self.last_ns.max(t);
        let r = self.writer.write_to_known_channel(&header, cdr);
        r.map_err(|e| self.invalid(e.to_string()))
    }

    /// Closes the storage file and writes `metadata.yaml`; returns the files written,
    /// relative to the folder's parent (`bag/metadata.yaml`, `bag/bag_0.mcap`).
    pub fn finish(self) -> IoResult<Vec<String>> {
        let BagWriter { dir, file_name, path, writer, topics, first_ns, last_ns } = self;
        close_writer(writer, &path)?;
        let start = first_ns.unwrap_or(0);
        let count: u64 = topics.iter().map(|t| t.3).sum();
        let duration = Nanoseconds { nanoseconds: last_ns.saturating_sub(start) };
        let info = WrittenInformation {
            version: WRITTEN_VERSION,
            storage_identifier: "mcap",
            duration: Nanoseconds { nanoseconds: duration.nanoseconds },
            starting_time: SinceEpoch { nanoseconds_since_epoch: start },
            message_count: count,
            topics_with_message_count: topics
                .into_iter()
                .map(|(name, type_name, _, n)| TopicCount {
                    topic_metadata: TopicMetadata {
                        name,
                        type_name,
                        serialization_format: "cdr",
                        offered_qos_profiles: "",
                    },
                    message_count: n,
                })
                .collect(),
            compression_format: "",
            compression_mode: "",
            relative_file_paths: vec![file_name.clone()],
            files: vec![FileInformation {
                path: file_name.clone(),
                starting_time: SinceEpoch { nanoseconds_since_epoch: start },
                duration,
                message_count: count,
            }],
        };
        let text = yaml_serde::to_string(&WrittenMetadata { rosbag2_bagfile_information: info })
            .expect("plain structs serialise");
        let meta = dir.join(METADATA);
        let mut f = File::create(&meta).map_err(|e| IoError::new(&meta, e))?;
        std::io::Write::write_all(&mut f, text.as_bytes()).map_err(|e| IoError::new(&meta, e))?;
        f.sync_all().map_err(|e| IoError::new(&meta, e))?;
        let folder = dir.file_name().map_or(String::new(), |s| s.to_string_lossy().into_owned());
        Ok(vec![format!("{folder}/{METADATA}"), format!("{folder}/{file_name}")])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_is_read_and_its_problems_named() {
        let dir = std::env::temp_dir().join(format!("gyrofuse-bagmeta-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |text: &str| std::fs::write(dir.join(METADATA), text).unwrap();
        std::fs::write(dir.join("b_0.mcap"), b"x").unwrap();
        std::fs::write(dir.join("b_1.mcap"), b"x").unwrap();
        write(
            "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n  relative_file_paths:\n    - b_0.mcap\n    - b_1.mcap\n  compression_format: \"\"\n  compression_mode: \"\"\n  custom_data: ~\n",
        );
        assert!(is_bag(&dir));
        assert_eq!(storage_files(&dir).unwrap(), vec![dir.join("b_0.mcap"), dir.join("b_1.mcap")]);
        assert_eq!(recording_files(&dir).unwrap().len(), 3);
        write(
            "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: [b_0.mcap, b_2.mcap]\n",
        );
        let e = storage_files(&dir).unwrap_err().to_string();
        assert!(e.contains("metadata.yaml") && e.contains("b_2.mcap"), "{e}");
        write("rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n  relative_file_paths: [b_0.db3]\n");
        assert!(storage_files(&dir).unwrap_err().to_string().contains("ros2 bag convert"));
        write("rosbag2_bagfile_information:\n  storage_identifier: mcap\n  compression_mode: FILE\n  compression_format: zstd\n  relative_file_paths: [b_0.mcap.zstd]\n");
        assert!(storage_files(&dir).unwrap_err().to_string().contains("ros2 bag decompress"));
        // paths leaving the folder are refused, never followed, even to a file that exists
        let outside = std::env::temp_dir().join(format!("gyrofuse-bagmeta-outside-{}.mcap", std::process::id()));
        std::fs::write(&outside, b"x").unwrap();
        let name = outside.file_name().unwrap().to_string_lossy().to_string();
        let listing = |p: &str| {
            format!("rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: ['{p}']\n")
        };
        for (rel, why) in [
            (format!("../{name}"), "(..)"),
            (format!("b_0.mcap/../../{name}"), "(..)"),
            (outside.to_string_lossy().to_string(), "an absolute path"),
        ] {
            write(&listing(&rel));
            let e = storage_files(&dir).unwrap_err().to_string();
            assert!(e.contains("metadata.yaml") && e.contains(why) && e.contains("refused"), "{rel}: {e}");
        }
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&outside, dir.join("b_link.mcap")).unwrap();
            write(&listing("b_link.mcap"));
            let e = storage_files(&dir).unwrap_err().to_string();
            assert!(e.contains("symbolic link") && e.contains("refused"), "{e}");
            // a link to a file of the bag itself stays inside
            std::os::unix::fs::symlink(dir.join("b_0.mcap"), dir.join("b_same.mcap")).unwrap();
            write(&listing("b_same.mcap"));
            assert_eq!(storage_files(&dir).unwrap(), vec![dir.join("b_same.mcap")]);
        }
        std::fs::remove_file(&outside).ok();
        std::fs::remove_dir_all(&dir).ok();
    }
}
