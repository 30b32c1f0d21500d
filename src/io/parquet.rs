//! Parquet recordings, wide layout: a timestamp column (any Arrow timestamp unit, or int64
//! nanoseconds) and one numeric column per gyro (see [`super::columns`]).
//!
//! Reading streams record batches through a column projection, so memory is bounded by a
//! batch and a row group, not by the file; the page headers of the projected columns are
//! checked first ([`super::parquet_pages`]). Writing uses zstd and the same layout.

use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_schema::{DataType, Schema};
use parquet::arrow::arrow_reader::{ArrowReaderOptions, ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};
use parquet::arrow::{ArrowWriter, ProjectionMask};
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::{KeyValue, PageIndexPolicy};
use parquet::file::properties::WriterProperties;
use parquet::schema::types::ColumnPath;

use super::arrow::{RecordingSchema, WideColumns};
use super::columns::ColumnMap;
use super::error::{IoError, IoErrorKind, IoResult};
use super::parquet_pages;
use super::source::{Format, Header, RecordingReader, SourceInfo, BATCH_ROWS};
use super::writer::RecordingWriter;
use crate::series::{Batch, Layout};

/// Streaming reader of a wide Parquet recording.
pub struct ParquetReader {
    header: Header,
    /// The mapped columns' positions in the projected batches.
    columns: WideColumns,
    reader: ParquetRecordBatchReader,
    /// Rows in the file (from the footer).
    pub rows: i64,
}

fn corrupt(path: &Path, e: impl std::fmt::Display) -> IoError {
    IoError::new(path, IoErrorKind::Corrupt { format: "Parquet", detail: e.to_string() })
}

impl ParquetReader {
    /// Opens a recording; `columns` overrides the naming convention, which does not take
    /// `not_gyros`.
    pub fn open(path: &Path, columns: Option<&ColumnMap>, not_gyros: &[String]) -> IoResult<Self> {
        let file = ParquetFile::open(path)?;
        let builder = file.builder();
        let (wanted, columns) = WideColumns::resolve(builder.schema(), columns, not_gyros, path)?.projected();
        let metadata = builder
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .map(|kv| {
                // ARROW:schema is Arrow's own serialised schema, not the user's metadata
                kv.iter()
                    .filter(|k| !k.key.starts_with("ARROW:"))
                    .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                    .collect()
            })
            .unwrap_or_default();
        let rows = builder.metadata().file_metadata().num_rows();
        let mask = ProjectionMask::roots(builder.parquet_schema(), wanted.iter().copied());
        let reader = file.reader(mask, BATCH_ROWS)?;
        Ok(ParquetReader {
            header: Header {
                path: path.to_path_buf(),
                format: Format::Parquet,
                layout: columns.layout(),
                info: SourceInfo { metadata, ..SourceInfo::default() },
            },
            columns,
            reader,
            rows,
        })
    }
}

/// A Parquet file whose footer is read, not yet its pages. Every read of Parquet data in
/// gyrofuse (recordings, and the fused tables a three-axis run reads back) goes through
/// [`ParquetFile::reader`], so the page guard ([`super::parquet_pages`]) runs before the
/// parquet crate decodes any column chunk.
pub struct ParquetFile {
    path: PathBuf,
    /// A second handle on the file, for the guard's walk.
    file: File,
    builder: ParquetRecordBatchReaderBuilder<File>,
}

impl ParquetFile {
    /// Reads the footer of `path`. The page index is not loaded: the crate then finds each
    /// page after the previous one, the walk the guard checks.
    pub fn open(path: &Path) -> IoResult<Self> {
        let file = File::open(path).map_err(|e| IoError::new(path, e))?;
        let walk = file.try_clone().map_err(|e| IoError::new(path, e))?;
        let options = ArrowReaderOptions::new().with_page_index_policy(PageIndexPolicy::Skip);
        let builder = std::panic::catch_unwind(|| ParquetRecordBatchReaderBuilder::try_new_with_options(file, options))
            .map_err(|_| corrupt(path, "the Parquet footer could not be decoded (corrupt file)"))?
            .map_err(|e| corrupt(path, e))?;
        Ok(ParquetFile { path: path.to_path_buf(), file: walk, builder })
    }

    /// The footer: schema and metadata.
    pub fn builder(&self) -> &ParquetRecordBatchReaderBuilder<File> {
        &self.builder
    }

    /// The reader of the leaf columns `mask` selects, in batches of `batch_rows`, once the
    /// guard has found every page header of those columns plausible.
    pub fn reader(self, mask: ProjectionMask, batch_rows: usize) -> IoResult<ParquetRecordBatchReader> {
        let metadata = self.builder.metadata().clone();
        parquet_pages::check(&self.file, &metadata, |leaf| mask.leaf_included(leaf))
            .map_err(|e| IoError::new(&self.path, e))?;
        self.builder.with_projection(mask).with_batch_size(batch_rows).build().map_err(|e| corrupt(&self.path, e))
    }
}

impl RecordingReader for ParquetReader {
    fn header(&self) -> &Header {
        &self.header
    }
    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        // a panic inside the decoder on hostile input becomes an error about this file
        let next = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.reader.next()));
        match next {
            Err(_) => Err(corrupt(&self.header.path, "the Parquet decoder failed on this data (corrupt file)")),
            Ok(None) => Ok(None),
            Ok(Some(Err(e))) => Err(corrupt(&self.header.path, e)),
            Ok(Some(Ok(rb))) => self.columns.convert(&rb, &self.header.path).map(Some),
        }
    }
}

/// Writer of a wide Parquet recording (zstd, TIMESTAMP(ns, UTC)).
pub struct ParquetRecordingWriter {
    path: PathBuf,
    writer: Option<ArrowWriter<File>>,
    schema: RecordingSchema,
}

impl ParquetRecordingWriter {
    /// Creates `path` (the caller picks a temporary name) for `layout`, with footer
    /// `metadata`.
    pub fn create(path: &Path, layout: &Layout, metadata: &[(String, String)]) -> IoResult<Self> {
        let schema = RecordingSchema::new(layout);
        let file = File::create(path).map_err(|e| IoError::new(path, e))?;
        let writer =
            ArrowWriter::try_new(file, schema.schema().clone(), Some(writer_properties(schema.schema(), metadata)))
                .map_err(|e| corrupt(path, e))?;
        Ok(ParquetRecordingWriter { path: path.to_path_buf(), writer: Some(writer), schema })
    }
}

impl RecordingWriter for ParquetRecordingWriter {
    fn write(&mut self, batch: &Batch) -> IoResult<()> {
        let rb = self.schema.record_batch(batch.clone()).map_err(|e| corrupt(&self.path, e))?;
        self.writer.as_mut().expect("not finished").write(&rb).map_err(|e| corrupt(&self.path, e))
    }

    fn finish(&mut self) -> IoResult<()> {
        if let Some(w) = self.writer.take() {
            let file = w.into_inner().map_err(|e| corrupt(&self.path, e))?;
            file.sync_all().map_err(|e| IoError::new(&self.path, e))?;
        }
        Ok(())
    }
}

/// Rows per row group of every Parquet file gyrofuse writes. The writer holds a row group's
/// pages in memory until it is complete, so this bounds the memory of writing a long table
/// (with 2^20 rows, a day's weights at 10 Hz sat in memory whole); 2^17 is still large
/// enough for DuckDB, polars and Spark to read efficiently (DuckDB's own is 122,880).
pub const ROW_GROUP_ROWS: usize = 1 << 17;

/// The settings of every Parquet file gyrofuse writes: zstd, row groups of
/// [`ROW_GROUP_ROWS`], and `metadata` in the footer. Dictionary encoding only for the text
/// columns of `schema` (modes, gyro names: a handful of values): measured numbers and
/// timestamps hardly ever repeat, and a dictionary that is tried and abandoned still holds
/// its hash table for the row group (about 27 MB while writing a weights table).
pub fn writer_properties(schema: &Schema, metadata: &[(String, String)]) -> WriterProperties {
    let mut b = WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).expect("valid level")))
        .set_key_value_metadata(Some(metadata.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect()))
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_dictionary_enabled(false);
    for f in schema.fields().iter().filter(|f| matches!(f.data_type(), DataType::Utf8 | DataType::LargeUtf8)) {
        b = b.set_column_dictionary_enabled(ColumnPath::from(f.name().as_str()), true);
    }
    b.build()
}
