//! Errors of the statistics core.

use thiserror::Error;

/// Why an estimator or test could not run on the data it was given.
///
/// Numerical trouble *during* an estimation (no convergence, a boundary optimum) is not an
/// error: it is reported in the result's status so that callers can fall back and say so.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// A value is NaN or infinite.
    #[error("value at index {index} is not finite ({value}); mark or drop missing samples before estimating")]
    NonFinite {
        /// Position of the first offending value (row-major for panels).
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// The series is too short for the estimator.
    #[error("{what} needs at least {needed} samples, got {got}")]
    TooFewSamples {
        /// Estimator or test name.
        what: &'static str,
        /// Minimum length.
        needed: usize,
        /// Length given.
        got: usize,
    },
    /// The series (or one column of a panel) does not vary, so there is no variance to model.
    #[error("series {series} is constant (std {std:e}); a stuck sensor cannot be modelled, exclude it")]
    ConstantSeries {
        /// Column index (0 for a single series).
        series: usize,
        /// Its standard deviation.
        std: f64,
    },
    /// Inputs that do not fit together (lengths, dimensions, orders).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// A matrix that must be positive definite is not (after the usual safeguards).
    #[error("{0} is not positive definite")]
    NotPositiveDefinite(&'static str),
}

/// Checks that every value is finite.
pub(crate) fn check_finite(values: &[f64]) -> Result<(), ModelError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ModelError::NonFinite { index, value: values[index] }),
        None => Ok(()),
    }
}
