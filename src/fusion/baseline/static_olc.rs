//! `static_olc`: the optimal linear combination of Vaccaro and Zaki (2017). One covariance
//! `S` of the gyros over the calibration span gives fixed weights
//! `w = S^-1 1 / (1' S^-1 1)` (the unconstrained minimum-variance combination of the
//! paper: weights may be negative), used for every later sample. A sample where some gyros
//! are missing uses the same formula on the block of `S` of the gyros present. Under
//! consensus errors `S` is the errors' covariance the identifying tilt recovers
//! (docs/errors.md), shifted by a multiple of `11'`: the weights are those of the errors'.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};

use super::{BaselineParameters, CalibrationSpan, GyroNoise};
use crate::fusion::errors::{identified, identifying_tilt, relative_scale, row_consensus, ErrorModel};
use crate::fusion::fuser::Fuser;
use crate::fusion::method::Method;
use crate::fusion::rolling::{Fusion, Keep, Mode};
use crate::series::ModelSeries;

/// Covariance (ddof 1) over the span of the gyros `included`, on the span rows where all
/// of them have a value: of their outputs, or (consensus errors) of their errors as the
/// identifying tilt recovers them from the residuals against the array's median, plus a
/// multiple `c 11'` that makes it positive definite (which no weight summing to one sees,
/// but for the constant `c` in the variance: returned with it).
fn span_covariance(
    series: &ModelSeries,
    span: &CalibrationSpan,
    included: &[usize],
    errors: ErrorModel,
) -> (DMatrix<f64>, f64) {
    let rows: Vec<usize> =
        (span.start..span.end).filter(|&t| included.iter().all(|&g| series.rates[g][t].is_finite())).collect();
    let t = rows.len().max(2);
    let mut scratch = Vec::new();
    let centre: Vec<f64> = rows
        .iter()
        .map(|&r| match errors {
            ErrorModel::Outputs => 0.0,
            ErrorModel::Consensus => row_consensus(series, r, &mut scratch),
        })
        .collect();
    let mut cols: Vec<Vec<f64>> =
        included.iter().map(|&g| rows.iter().zip(&centre).map(|(&r, m)| series.rates[g][r] - m).collect()).collect();
    let k = included.len();
    // consensus errors: each gyro's relative scale-factor error taken out of its residuals
    // (and put back below, at the span's mean square rate), as the rolling estimate does
    let kappa = match errors {
        ErrorModel::Consensus if k >= 3 => {
            let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
            let kappa = relative_scale(&refs, &centre);
            for (c, kk) in cols.iter_mut().zip(&kappa) {
                c.iter_mut().zip(&centre).for_each(|(v, m)| *v -= kk * m);
            }
            kappa
        }
        _ => vec![0.0; k],
    };
    let means: Vec<f64> = cols.iter().map(|c| c.iter().sum::<f64>() / t as f64).collect();
    let cov = DMatrix::from_fn(k, k, |i, j| {
        cols[i].iter().zip(&cols[j]).map(|(a, b)| (a - means[i]) * (b - means[j])).sum::<f64>() / (t - 1) as f64
    });
    if errors == ErrorModel::Outputs || k < 3 {
        return (cov, 0.0);
    }
    let flat: Vec<f64> = cov.transpose().iter().copied().collect();
    let mut a = vec![0.0; k];
    identifying_tilt(&flat, k, &mut a);
    let mean_square = centre.iter().map(|m| m * m).sum::<f64>() / t as f64;
    let sigma = DMatrix::from_row_slice(k, k, &identified(&flat, &a))
        + DMatrix::from_fn(k, k, |i, j| mean_square * kappa[i] * kappa[j]);
    let mut shift = cov.trace().max(f64::MIN_POSITIVE);
    for _ in 0..64 {
        let shifted = sigma.add_scalar(shift);
        if shifted.clone().cholesky().is_some() {
            return (shifted, shift);
        }
        shift *= 4.0;
    }
    (cov, 0.0)
}

/// `S^-1 1 / (1' S^-1 1)`, or why not (a singular covariance).
fn olc(s: &DMatrix<f64>) -> Result<(DVector<f64>, f64), String> {
    let chol = s.clone().cholesky().ok_or("the span covariance is singular")?;
    let x = chol.solve(&DVector::from_element(s.nrows(), 1.0));
    let total = x.sum();
    if !(total > 0.0) {
        return Err("the span covariance is not positive definite".into());
    }
    let w = x / total;
    let var = (w.transpose() * s * &w)[(0, 0)];
    Ok((w, var))
}

/// The fixed weights over all gyros (0 for those left out).
pub fn weights(
    series: &ModelSeries,
    span: &CalibrationSpan,
    noise: &[GyroNoise],
    errors: ErrorModel,
) -> Result<Vec<f64>, String> {
    let included: Vec<usize> = (0..series.gyros.len()).filter(|&g| noise[g].included()).collect();
    if included.is_empty() {
        return Err("no gyro is usable in the calibration span".into());
    }
    let (w, _) = olc(&span_covariance(series, span, &included, errors).0)?;
    let mut out = vec![0.0; series.gyros.len()];
    for (i, &g) in included.iter().enumerate() {
        out[g] = w[i];
    }
    Ok(out)
}

/// The fixed-weight fusion, block by block.
pub struct StaticOlcFuser {
    n: usize,
    keep: Keep,
    done: usize,
    notes: Vec<String>,
    /// The gyros included, their span covariance and where the span ends; absent without
    /// a usable span (then every row is the simple average).
    model: Option<(Vec<usize>, DMatrix<f64>, usize)>,
    /// The multiple of `11'` in the covariance (subtracted from the variances).
    shift: f64,
    /// Weights per pattern of present gyros (almost always one pattern).
    cache: HashMap<Vec<usize>, Option<(DVector<f64>, f64)>>,
}

impl StaticOlcFuser {
    /// The fusion of `series` with the span of `params`.
    pub fn new(series: &ModelSeries, params: &BaselineParameters, keep: Keep) -> Self {
        let n = series.gyros.len();
        let mut notes = Vec::new();
        let included: Vec<usize> = (0..n).filter(|&g| params.gyros.get(g).is_some_and(GyroNoise::included)).collect();
        let mut shift = 0.0;
        let model = match (params.span, included.is_empty()) {
            (Some(span), false) => {
                let (cov, c) = span_covariance(series, &span, &included, params.errors);
                shift = c;
                Some((included, cov, span.end))
            }
            _ => {
                notes.push("static_olc: no usable calibration span: simple average throughout".into());
                None
            }
        };
        StaticOlcFuser { n, keep, done: 0, notes, model, shift, cache: HashMap::new() }
    }
}

impl Fuser for StaticOlcFuser {
    fn method(&self) -> Method {
        Method::StaticOlc
    }

    fn done(&self) -> usize {
        self.done
    }

    fn advance(&mut self, series: &ModelSeries, to: usize) -> Fusion {
        let mut fusion = Fusion::block(Method::StaticOlc, self.n, self.done..to, self.keep);
        let Some((included, cov, span_end)) = &self.model else {
            fusion.set_average_rows(series, self.done..to, Mode::Warmup);
            self.done = to;
            return fusion;
        };
        for t in self.done..to {
            if t < *span_end {
                fusion.set_average(series, t, Mode::Warmup);
                continue;
            }
            let present: Vec<usize> =
                (0..included.len()).filter(|&i| series.rates[included[i]][t].is_finite()).collect();
            let notes = &mut self.notes;
            let sol = self.cache.entry(present.clone()).or_insert_with(|| {
                let sub = DMatrix::from_fn(present.len(), present.len(), |i, j| cov[(present[i], present[j])]);
                match olc(&sub) {
                    Ok(s) => Some(s),
                    Err(why) => {
                        notes.push(format!("static_olc: {why} for gyros {present:?}: simple average there"));
                        None
                    }
                }
            });
            match (sol, present.is_empty()) {
                (Some((w, var)), false) => {
                    let mut rate = 0.0;
                    for (i, &p) in present.iter().enumerate() {
                        rate += w[i] * series.rates[included[p]][t];
                    }
                    fusion.set_row(t, Mode::Model, rate, *var - self.shift);
                    for (i, &p) in present.iter().enumerate() {
                        fusion.set_weight(included[p], t, w[i]);
                    }
                }
                _ => fusion.set_average(series, t, Mode::Fallback),
            }
        }
        self.done = to;
        fusion
    }

    fn notes(&self) -> &[String] {
        &self.notes
    }
}
