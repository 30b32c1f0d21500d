//! rosbag2 folders: a `metadata.yaml` and the storage files it lists
//! (`relative_file_paths`), read in that order as one recording. Only MCAP storage is read
//! (`ros2 bag convert` turns a sqlite3 bag into one); compressed bags are refused with the
//! command that decompresses them.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::error::{IoError, IoErrorKind, IoResult};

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
        files.push(file);
    }
    Ok(files)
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
        std::fs::remove_dir_all(&dir).ok();
    }
}
