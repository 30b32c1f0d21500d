//! `average`: the simple mean of the gyros that have a value, at every sample.

use crate::fusion::fuser::Fuser;
use crate::fusion::method::Method;
use crate::fusion::rolling::{Fusion, Keep, Mode};
use crate::series::ModelSeries;

/// The simple average (every row is the method's own), block by block.
pub struct AverageFuser {
    n: usize,
    keep: Keep,
    done: usize,
}

impl AverageFuser {
    /// A fuser of `n` gyros.
    pub fn new(n: usize, keep: Keep) -> Self {
        AverageFuser { n, keep, done: 0 }
    }
}

impl Fuser for AverageFuser {
    fn method(&self) -> Method {
        Method::Average
    }

    fn done(&self) -> usize {
        self.done
    }

    fn advance(&mut self, series: &ModelSeries, to: usize) -> Fusion {
        let mut f = Fusion::block(Method::Average, self.n, self.done..to, self.keep);
        f.set_average_rows(series, self.done..to, Mode::Model);
        self.done = to;
        f
    }
}
