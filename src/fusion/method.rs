//! The fusion methods gyrofuse implements: the paper's DCC fusion and the simpler methods
//! it competes against. Any of them can be the run's output; the report compares them all.
//!
//! - `average`: the simple mean of the gyros that have a value. Assumes identical,
//!   independent gyros; it cannot down-weight a bad one.
//! - `kalman_rw`: the Kalman filter of Xue, Jiang et al. (2012; the paper's references \[8\]
//!   and \[9\], after Bayard and Ploen's virtual-gyro filter): state `[rate, bias_1..n]`,
//!   the true rate and every bias a random walk, white measurement noise. Assumes the noise
//!   figures of a calibration span hold for the whole recording.
//! - `kalman_markov`: the same filter with a first-order Gauss-Markov true rate (Jiang, Xue
//!   et al. 2012; the paper's reference \[11\]), which pulls the estimate toward zero between
//!   measurements.
//! - `static_olc`: the optimal linear combination of Vaccaro and Zaki (2017, "Reduced-drift
//!   virtual gyro from an array of low-cost gyros", Sensors 17, 352): one set of
//!   minimum-variance weights from the covariance of a calibration span, used for the whole
//!   recording (unconstrained, as in the paper: weights may be negative). Assumes the noise
//!   covariance never changes.
//! - `ccc`: constant-conditional-correlation GARCH (Bollerslev 1990, "Modelling the
//!   coherence in short-run nominal exchange rates: a multivariate generalized ARCH
//!   model"): GARCH(1,1) variances
//!   per gyro, one correlation matrix per window, the same rolling windows and per-step QP
//!   as `dcc`. Assumes correlations are constant within a window.
//! - `dcc`: the paper's method (Engle 2002, "Dynamic conditional correlation: a simple
//!   class of multivariate GARCH models", with rolling re-estimation): time-varying
//!   variances and correlations, per-step minimum-variance weights.

use serde::{Deserialize, Serialize};

/// A fusion method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Simple mean.
    Average,
    /// Kalman filter, random-walk rate.
    KalmanRw,
    /// Kalman filter, Gauss-Markov rate.
    KalmanMarkov,
    /// Fixed optimal linear combination from a calibration span.
    StaticOlc,
    /// Constant-correlation GARCH with per-step weights.
    Ccc,
    /// The paper's DCC fusion.
    #[default]
    Dcc,
}

impl Method {
    /// Every method, in the order the report lists them (simplest first).
    pub const ALL: [Method; 6] =
        [Method::Average, Method::KalmanRw, Method::KalmanMarkov, Method::StaticOlc, Method::Ccc, Method::Dcc];

    /// The name used in configurations, tables and reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Average => "average",
            Method::KalmanRw => "kalman_rw",
            Method::KalmanMarkov => "kalman_markov",
            Method::StaticOlc => "static_olc",
            Method::Ccc => "ccc",
            Method::Dcc => "dcc",
        }
    }

    /// The method of a name.
    pub fn from_name(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The method of a name, or an error that lists the names.
    pub fn parse(name: &str) -> Result<Method, UnknownMethod> {
        Method::from_name(name).ok_or_else(|| UnknownMethod(name.to_string()))
    }

    /// Whether it needs the rolling GARCH estimation.
    pub fn is_rolling(self) -> bool {
        matches!(self, Method::Ccc | Method::Dcc)
    }

    /// Whether it needs the calibration span's noise figures
    /// ([`crate::fusion::baseline::BaselineParameters`]).
    pub fn uses_span(self) -> bool {
        matches!(self, Method::KalmanRw | Method::KalmanMarkov | Method::StaticOlc)
    }

    /// Where it comes from, for the report.
    pub fn citation(self) -> &'static str {
        match self {
            Method::Average => "simple mean of the gyros",
            Method::KalmanRw => "Kalman filter, random-walk rate (Xue, Jiang et al. 2012; the paper's refs. [8], [9])",
            Method::KalmanMarkov => "Kalman filter, Gauss-Markov rate (Jiang, Xue et al. 2012; the paper's ref. [11])",
            Method::StaticOlc => "optimal linear combination (Vaccaro and Zaki 2017)",
            Method::Ccc => "constant-correlation GARCH (Bollerslev 1990), per-step weights",
            Method::Dcc => "DCC-GARCH, per-step minimum-variance weights (the paper)",
        }
    }
}

/// A name that is none of the methods'.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}: unknown method (one of {names})", names = Method::ALL.map(Method::name).join(", "))]
pub struct UnknownMethod(pub String);

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
