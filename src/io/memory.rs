//! A recording held in memory: batches handed out one after the other (the tests' source
//! of hand-made recordings, without a file).

use super::{Header, IoResult, RecordingReader};
use crate::series::Batch;

/// Hands out `batches` in order under `header`.
pub struct Batches(pub Header, pub std::vec::IntoIter<Batch>);

impl RecordingReader for Batches {
    fn header(&self) -> &Header {
        &self.0
    }
    fn next_batch(&mut self) -> IoResult<Option<Batch>> {
        Ok(self.1.next())
    }
}
