//! `average`: the simple mean of the gyros that have a value, at every sample.

use crate::fusion::method::Method;
use crate::fusion::rolling::{Fusion, Keep, Mode};
use crate::series::ModelSeries;

/// The simple average over the whole series (every row is the method's own, mode `average`).
pub fn fuse(series: &ModelSeries, keep: Keep) -> Fusion {
    let mut f = Fusion::empty(Method::Average, series.gyros.len(), series.len(), keep);
    for t in 0..series.len() {
        f.set_average(series, t, Mode::Model);
    }
    f
}
