//! Mean models: what is subtracted from the data before the variance model sees it.
//!
//! Kept apart from the volatility process (as in Python `arch`) so that a new mean model
//! touches this file only.

/// The conditional mean of a gyro's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeanModel {
    /// `y_t = mu + eps_t` with `mu` estimated (the default; a static gyro's bias).
    #[default]
    Constant,
    /// `y_t = eps_t`.
    Zero,
    /// `y_t = y_{t-1} + eps_t`, the paper's form: the variance model sees the first
    /// differences, which are one shorter than the data.
    RandomWalk,
}

impl MeanModel {
    /// Whether the model has a `mu` parameter to estimate.
    pub fn has_mu(self) -> bool {
        matches!(self, MeanModel::Constant)
    }

    /// Stable lower-case name, as used in pipelines and reports.
    pub fn name(self) -> &'static str {
        match self {
            MeanModel::Constant => "constant",
            MeanModel::Zero => "zero",
            MeanModel::RandomWalk => "random_walk",
        }
    }

    /// The series the variance model is fitted to, before any estimated `mu` is removed:
    /// `y` itself, or its first differences for the random walk.
    pub fn innovations_base(self, y: &[f64]) -> Vec<f64> {
        match self {
            MeanModel::Constant | MeanModel::Zero => y.to_vec(),
            MeanModel::RandomWalk => y.windows(2).map(|w| w[1] - w[0]).collect(),
        }
    }

    /// Residuals `eps_t` for a given `mu` (ignored unless the model has one).
    pub fn residuals(self, y: &[f64], mu: f64) -> Vec<f64> {
        match self {
            MeanModel::Constant => y.iter().map(|v| v - mu).collect(),
            MeanModel::Zero => y.to_vec(),
            MeanModel::RandomWalk => self.innovations_base(y),
        }
    }
}
