//! Errors of the readers and writers: every one names the file and says what is wrong.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// A recording that could not be read or written.
#[derive(Debug, Error)]
#[error("{}: {kind}", path.display())]
pub struct IoError {
    /// The file concerned.
    pub path: PathBuf,
    /// What went wrong.
    pub kind: IoErrorKind,
}

/// What went wrong with a file.
#[derive(Debug, Error)]
pub enum IoErrorKind {
    /// The operating system refused (missing file, permissions, disk full).
    #[error("{0}")]
    Os(#[from] std::io::Error),
    /// The file is empty.
    #[error("the file is empty")]
    Empty,
    /// The file extension or magic bytes name no format we read.
    #[error("unknown format (expected .parquet, .mcap or .csv)")]
    UnknownFormat,
    /// The container is damaged or truncated.
    #[error("not a readable {format} file: {detail}")]
    Corrupt {
        /// Format name.
        format: &'static str,
        /// The decoder's message.
        detail: String,
    },
    /// A Parquet page header declares sizes the page cannot have (checked before the
    /// parquet crate allocates them, see [`super::parquet_pages`]).
    #[error("not a readable Parquet file: {0}")]
    ParquetPage(#[from] super::parquet_pages::PageError),
    /// The file is valid but holds no gyro data we recognise.
    #[error("no gyro data: {0}")]
    NoGyroData(String),
    /// A column or topic the configuration asks for is missing.
    #[error("missing {what} '{name}' (found: {found})")]
    Missing {
        /// "column" or "topic".
        what: &'static str,
        /// The missing name.
        name: String,
        /// What the file has instead.
        found: String,
    },
    /// A column has a type we cannot read as gyro data.
    #[error("column '{column}' has type {found}, expected {expected}")]
    WrongType {
        /// Column name.
        column: String,
        /// Type found.
        found: String,
        /// Type(s) accepted.
        expected: &'static str,
    },
    /// A value that is not a number (CSV) or a message that does not decode (MCAP).
    #[error("{location}: {detail}")]
    BadValue {
        /// Where: "line 17, column gyro3_v", "message 42 on /gyro1/imu".
        location: String,
        /// What is wrong.
        detail: String,
    },
    /// Timestamps go backwards or repeat.
    #[error(
        "timestamps are not increasing at sample {index} ({previous} ns then {current} ns); \
         pass --sort to sort and drop duplicates instead"
    )]
    Unsorted {
        /// Sample position (0-based) in the file.
        index: u64,
        /// Timestamp before.
        previous: i64,
        /// Offending timestamp.
        current: i64,
    },
    /// Anything else about the file's content.
    #[error("{0}")]
    Invalid(String),
}

impl IoError {
    /// Wraps `kind` for `path`.
    pub fn new(path: &Path, kind: impl Into<IoErrorKind>) -> Self {
        IoError { path: path.to_path_buf(), kind: kind.into() }
    }
}

/// Shorthand for a result naming a file.
pub type IoResult<T> = Result<T, IoError>;
