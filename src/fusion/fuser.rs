//! Fusion methods advanced over a series block by block.
//!
//! Every method is a [`Fuser`]: a state machine that fuses the next rows of a series on
//! each call, with exactly the output it would give for the whole series at once (the
//! tests cut series at random rows, across windows and segments, and compare). A run can
//! then carry all the compared methods forward together and hand each block on to the
//! outputs and the report, instead of holding every method's output for the whole
//! recording.

use crate::fusion::method::Method;
use crate::fusion::rolling::{Conditional, Fusion, WindowEstimate};
use crate::series::ModelSeries;

/// One method's fusion, advanced in consecutive blocks of rows.
pub trait Fuser {
    /// The method.
    fn method(&self) -> Method;

    /// Rows fused so far: the next block starts here.
    fn done(&self) -> usize;

    /// Takes the next window estimates, in time order, as they are released
    /// ([`crate::fusion::rolling::Assembler`]); the methods without windows ignore them.
    fn feed(&mut self, _estimates: &[WindowEstimate]) {}

    /// Fuses rows `[done, to)` of `series` (`done <= to <= series.len()`; `series` holds
    /// at least those rows and, for a rolling method, the estimation rows of the windows
    /// they need; a rolling method must have been fed every window that ends before `to`)
    /// and returns them, with the windows completed in them.
    fn advance(&mut self, series: &ModelSeries, to: usize) -> Fusion;

    /// The first row of the series the next blocks can read (the rows before it may be
    /// dropped): by default the next block's first row.
    fn needed_from(&self) -> usize {
        self.done()
    }

    /// What the reader should know about this method's output (fallbacks, gyros left
    /// out), so far.
    fn notes(&self) -> &[String] {
        &[]
    }

    /// The figures' conditional covariances (rolling methods that keep them), once done.
    fn finish(self: Box<Self>) -> Option<Conditional> {
        None
    }
}

/// Runs `fuser` over the whole of `series` in one block: the fusion and the notes.
pub fn fuse_whole(mut fuser: Box<dyn Fuser + '_>, series: &ModelSeries) -> (Fusion, Vec<String>) {
    let mut fusion = fuser.advance(series, series.len());
    let notes = fuser.notes().to_vec();
    fusion.conditional = fuser.finish();
    (fusion, notes)
}
