//! DCC(1,1) dynamic conditional correlation (Engle 2002), stage 2 of the two-step
//! estimator.
//!
//! ```text
//! Q_t = (1 - a - b) Qbar + a z_{t-1} z_{t-1}' + b Q_{t-1}
//! R_t = diag(Q_t)^-1/2 Q_t diag(Q_t)^-1/2,   H_t = D_t R_t D_t
//! L_C = -1/2 sum_t [ ln|R_t| + z_t'R_t^-1 z_t - z_t'z_t ]
//! ```
//!
//! Given the stage-1 standardised residuals `z` (from [`crate::model::garch`]), [`fit`]
//! maximises `L_C` over `a, b >= 0, a + b <= 1 - 1e-8`, [`DccParams::filter`] runs the
//! recursion forward with fixed parameters (one-step-ahead `Q_{T+1|T}` included), and
//! [`two_step_std_errors`] gives Engle and Sheppard's two-step sandwich.
//!
//! The likelihood can be bimodal (an interior `b ~ 0.8` against `b = 0`), so a cold fit
//! first scans a grid and runs Newton from the best point of each mode. With `a = 0`,
//! `Q_t = Qbar` and `b` is not identified: [`DccFit::b_identified`] says so.

mod filter;
mod fit;
pub(crate) mod likelihood;
mod std_errors;

pub use filter::{DccFiltered, DccRecursion};
pub use fit::{estimate_qbar, fit, DccFit, DccFitOptions, DccStart};
pub use std_errors::{two_step_std_errors, DccStdErrors};

/// Upper bound on `a + b`.
pub const MAX_PERSISTENCE: f64 = 1.0 - 1e-8;

/// How `Qbar` is estimated from the standardised residuals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QbarEstimator {
    /// Sample covariance with divisor T - 1 (numpy `cov`, R `cov`; the reference's choice).
    #[default]
    CovDdof1,
    /// Sample covariance with divisor T.
    CovDdof0,
    /// Uncentred second moment `Z'Z / T` (Python `arch`/multiarch's choice).
    SecondMoment,
}

/// How the recursion starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DccStartup {
    /// `Q_1 = Qbar` (METHOD.md, the reference).
    #[default]
    Qbar,
    /// A zero pre-sample outer product with `Q_0 = Qbar`, so `Q_1 = (1 - a) Qbar`: the
    /// convention of implementations that pad the residuals with a zero row (rmgarch style).
    ZeroPadded,
}

/// What to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DccSpec {
    /// `Qbar` estimator.
    pub qbar: QbarEstimator,
    /// Start-up of the recursion.
    pub startup: DccStartup,
}

/// DCC(1,1) parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DccParams {
    /// News coefficient.
    pub a: f64,
    /// Decay coefficient.
    pub b: f64,
}
