//! Upper-tail probabilities of the test distributions (via `statrs`).

use statrs::distribution::{ChiSquared, ContinuousCDF, FisherSnedecor};

/// `P(X >= stat)` for `X ~ chi2(df)`, computed as an upper tail (not `1 - cdf`) so that
/// tiny p-values keep their relative precision.
pub fn chi2_sf(stat: f64, df: f64) -> f64 {
    if !(stat > 0.0) {
        return 1.0;
    }
    match ChiSquared::new(df) {
        Ok(d) => d.sf(stat),
        Err(_) => f64::NAN,
    }
}

/// `P(X >= stat)` for `X ~ F(d1, d2)`.
pub fn f_sf(stat: f64, d1: f64, d2: f64) -> f64 {
    if !(stat > 0.0) {
        return 1.0;
    }
    match FisherSnedecor::new(d1, d2) {
        Ok(d) => d.sf(stat),
        Err(_) => f64::NAN,
    }
}
