//! The writer interface of recordings, `create` to pick one, and atomic output files.

use std::path::{Path, PathBuf};

use super::error::{IoError, IoErrorKind, IoResult};
use super::mcap::{McapLayout, McapRecordingWriter};
use super::source::Format;
use crate::series::{Batch, Layout};

/// A recording being written.
pub trait RecordingWriter {
    /// Appends samples.
    fn write(&mut self, batch: &Batch) -> IoResult<()>;
    /// Flushes and closes the file (must be called; a writer dropped without it leaves an
    /// incomplete file, which [`AtomicPath`] then deletes).
    fn finish(&mut self) -> IoResult<()>;
}

/// Options for writing recordings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WriteOptions {
    /// How MCAP recordings carry the gyros.
    pub mcap: McapLayout,
}

/// Creates a writer of `format` at `path`.
pub fn create(
    path: &Path,
    format: Format,
    layout: &Layout,
    metadata: &[(String, String)],
    opts: &WriteOptions,
) -> IoResult<Box<dyn RecordingWriter>> {
    Ok(match format {
        Format::Parquet => Box::new(super::parquet::ParquetRecordingWriter::create(path, layout, metadata)?),
        Format::Csv => Box::new(super::csv::CsvRecordingWriter::create(path, layout)?),
        Format::Mcap => Box::new(McapRecordingWriter::create(path, layout, metadata, opts.mcap)?),
        // a file is never an in-memory table
        Format::Arrow => return Err(IoError::new(path, IoErrorKind::UnknownFormat)),
    })
}

/// A file written under a temporary name beside its destination and renamed into place
/// only by [`AtomicPath::commit`]: a crash or an error never leaves a complete-looking
/// output. Dropping it uncommitted removes the temporary file.
#[derive(Debug)]
pub struct AtomicPath {
    tmp: PathBuf,
    dest: PathBuf,
    done: bool,
}

impl AtomicPath {
    /// Reserves a temporary name for `dest` (same directory, so the rename is atomic).
    pub fn new(dest: &Path) -> Self {
        let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let tmp = dest.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        AtomicPath { tmp, dest: dest.to_path_buf(), done: false }
    }

    /// Where to write.
    pub fn tmp(&self) -> &Path {
        &self.tmp
    }

    /// The final name.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Moves the finished file into place.
    pub fn commit(mut self) -> IoResult<()> {
        std::fs::rename(&self.tmp, &self.dest).map_err(|e| IoError::new(&self.dest, e))?;
        self.done = true;
        Ok(())
    }
}

impl Drop for AtomicPath {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}
