//! `kalman_rw` and `kalman_markov`: the Kalman-filter virtual gyros of Xue, Jiang et al.
//! (2012) and Jiang, Xue et al. (2012).
//!
//! State `x = [omega, b_1 .. b_n]` (true rate and each gyro's bias), one model sample apart
//! (`dt = 1 / rate`):
//!
//! ```text
//! omega_{k+1} = phi omega_k + w,   w ~ N(0, q)     random walk: phi = 1, q = Qr^2 dt
//!                                                  Gauss-Markov: phi = exp(-dt/tau),
//!                                                  q = sd^2 (1 - phi^2)
//! b_i,{k+1}  = b_i,k + u_i,        u_i ~ N(0, K_i^2 dt)       (rate random walk)
//! y_i,k      = omega_k + b_i,k + v_i,  v_i ~ N(0, N_i^2 / dt)  (white noise, ARW)
//! ```
//!
//! `N_i` and `K_i` come from the Allan analysis of the calibration span
//! ([`super::span`]); the rate model's `Qr`, `sd` and `tau` from the settings (the true
//! rate's dynamics cannot be read off a static span). The filter starts at each segment's
//! first sample with a diffuse (random walk) or stationary (Gauss-Markov) rate prior and
//! zero biases whose prior spread is the spread of the gyros' span means. A missing sample
//! leaves that gyro out of the update.
//!
//! The `weights` columns hold the filter's rate gain per gyro, normalised to sum to 1: the
//! relative trust the update puts in each gyro. The `variance` column is the posterior
//! variance of `omega`; a common bias of all gyros cannot be told from the rate, so with
//! bias random walks this variance grows over long recordings (what the filter does not
//! know), while the estimate itself stays put.

use nalgebra::{DMatrix, DVector};

use super::BaselineParameters;
use crate::fusion::fuser::Fuser;
use crate::fusion::method::Method;
use crate::fusion::rolling::{Fusion, Keep, Mode};
use crate::series::ModelSeries;

/// Diffuse prior variance of a random-walk rate, (deg/s)^2.
const DIFFUSE: f64 = 1e6;

/// The filter of `kalman_rw` or `kalman_markov`, block by block: its state carries over
/// from one block to the next.
pub struct KalmanFuser {
    method: Method,
    n: usize,
    keep: Keep,
    done: usize,
    notes: Vec<String>,
    /// Absent without a calibration span (then every row is the simple average).
    model: Option<KalmanModel>,
    /// The state after the last row fused, and the segment it belongs to.
    state: Option<(usize, State)>,
}

/// What the filter runs on: the gyros it includes, its matrices, where the span ends.
struct KalmanModel {
    included: Vec<usize>,
    filter: Filter,
    span_end: usize,
}

impl KalmanFuser {
    /// The filter of `method` for `series` (its rate), with the span and noise figures of
    /// `params`.
    pub fn new(method: Method, series: &ModelSeries, params: &BaselineParameters, keep: Keep) -> Self {
        let n = series.gyros.len();
        let mut notes = Vec::new();
        let model = match params.span {
            None => {
                notes
                    .push(format!("{method}: no calibration span (no segment long enough): simple average throughout"));
                None
            }
            Some(span) => {
                let included: Vec<usize> = (0..n).filter(|&g| params.gyros[g].included()).collect();
                for g in (0..n).filter(|g| !included.contains(g)) {
                    notes.push(format!(
                        "{method}: {} left out ({})",
                        series.gyros[g],
                        params.gyros[g].excluded.as_deref().unwrap_or("")
                    ));
                }
                let filter = Filter::for_method(method, series.rate_hz, params, &included, span.end - span.start);
                Some(KalmanModel { included, filter, span_end: span.end })
            }
        };
        KalmanFuser { method, n, keep, done: 0, notes, model, state: None }
    }
}

impl Fuser for KalmanFuser {
    fn method(&self) -> Method {
        self.method
    }

    fn done(&self) -> usize {
        self.done
    }

    fn advance(&mut self, series: &ModelSeries, to: usize) -> Fusion {
        let mut fusion = Fusion::block(self.method, self.n, self.done..to, self.keep);
        let Some(model) = &self.model else {
            fusion.set_average_rows(series, self.done..to, Mode::Warmup);
            self.done = to;
            return fusion;
        };
        let (included, filter) = (&model.included, &model.filter);
        let k = included.len();
        for (si, seg) in series.segments.iter().enumerate() {
            for t in seg.start.max(self.done)..seg.end.min(to) {
                match &mut self.state {
                    Some((s, state)) if *s == si => filter.predict(state),
                    _ => self.state = Some((si, filter.start(k))),
                }
                let (_, state) = self.state.as_mut().expect("set above");
                let present: Vec<usize> = (0..k).filter(|&j| series.rates[included[j]][t].is_finite()).collect();
                let gain = filter.update(state, &present, |j| series.rates[included[j]][t]);
                if t < model.span_end || k == 0 {
                    fusion.set_average(series, t, Mode::Warmup);
                    continue;
                }
                let rate = if present.is_empty() { f64::NAN } else { state.x[0] };
                fusion.set_row(t, Mode::Model, rate, state.p[(0, 0)]);
                let total: f64 = gain.iter().sum();
                for (j, &g) in included.iter().enumerate() {
                    fusion.set_weight(g, t, if total != 0.0 { gain[j] / total } else { 0.0 });
                }
            }
        }
        self.done = to;
        fusion
    }

    fn notes(&self) -> &[String] {
        &self.notes
    }
}

/// The filter's constant matrices (diagonal ones as vectors).
struct Filter {
    phi: f64,
    q_rate: f64,
    q_bias: Vec<f64>,
    r: Vec<f64>,
    p_rate0: f64,
    p_bias0: f64,
}

struct State {
    x: DVector<f64>,
    p: DMatrix<f64>,
}

impl Filter {
    /// The filter of `method` for the gyros `included`, from the span's figures
    /// (`span_len` samples).
    fn for_method(
        method: Method,
        rate_hz: f64,
        params: &BaselineParameters,
        included: &[usize],
        span_len: usize,
    ) -> Self {
        let dt = 1.0 / rate_hz;
        let o = &params.options;
        let (phi, q_rate, p_rate0) = match method {
            Method::KalmanMarkov => {
                let phi = (-dt / o.kalman_rate_correlation_s).exp();
                (phi, o.kalman_rate_sd.powi(2) * (1.0 - phi * phi), o.kalman_rate_sd.powi(2))
            }
            _ => (1.0, o.kalman_rate_noise.powi(2) * dt, DIFFUSE),
        };
        let k = included.len();
        let r: Vec<f64> = included.iter().map(|&g| params.gyros[g].white_variance(rate_hz)).collect();
        let q_bias: Vec<f64> =
            included.iter().map(|&g| params.gyros[g].rate_random_walk_dps_sqrt_s.powi(2) * dt).collect();
        // prior spread of the biases: how far apart the gyros' span means are
        let means: Vec<f64> = included.iter().map(|&g| params.gyros[g].mean_dps).collect();
        let m = means.iter().sum::<f64>() / k.max(1) as f64;
        let spread = means.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (k.max(2) - 1) as f64;
        let r_mean = r.iter().sum::<f64>() / k.max(1) as f64;
        let p_bias0 = spread.max(r_mean / span_len as f64);
        Filter { phi, q_rate, q_bias, r, p_rate0, p_bias0 }
    }

    fn start(&self, k: usize) -> State {
        let mut p = DMatrix::zeros(k + 1, k + 1);
        p[(0, 0)] = self.p_rate0;
        for j in 0..k {
            p[(j + 1, j + 1)] = self.p_bias0;
        }
        State { x: DVector::zeros(k + 1), p }
    }

    fn predict(&self, s: &mut State) {
        let m = s.x.len();
        s.x[0] *= self.phi;
        for j in 0..m {
            s.p[(0, j)] *= self.phi;
            s.p[(j, 0)] *= self.phi;
        }
        s.p[(0, 0)] += self.q_rate;
        for j in 1..m {
            s.p[(j, j)] += self.q_bias[j - 1];
        }
    }

    /// Joseph-form update with the gyros `present`; returns the rate row of the gain
    /// (one entry per included gyro, 0 for those not present).
    fn update(&self, s: &mut State, present: &[usize], y: impl Fn(usize) -> f64) -> Vec<f64> {
        let m = s.x.len();
        let mut gain_rate = vec![0.0; m - 1];
        if present.is_empty() {
            return gain_rate;
        }
        let h = DMatrix::from_fn(present.len(), m, |i, c| if c == 0 || c == present[i] + 1 { 1.0 } else { 0.0 });
        let r = DMatrix::from_fn(present.len(), present.len(), |i, j| if i == j { self.r[present[i]] } else { 0.0 });
        let ph = &s.p * h.transpose();
        let innov_cov = &h * &ph + &r;
        let Some(chol) = innov_cov.cholesky() else { return gain_rate };
        let gain = chol.solve(&ph.transpose()).transpose(); // P H' S^-1
        let nu = DVector::from_fn(present.len(), |i, _| y(present[i]) - s.x[0] - s.x[present[i] + 1]);
        s.x += &gain * nu;
        let ikh = DMatrix::identity(m, m) - &gain * &h;
        let p = &ikh * &s.p * ikh.transpose() + &gain * r * gain.transpose();
        s.p = (&p + p.transpose()) * 0.5;
        for (i, &j) in present.iter().enumerate() {
            gain_rate[j] = gain[(0, i)];
        }
        gain_rate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One gyro, fixed bias, random-walk rate: the filter's steady state is the scalar
    /// Riccati solution, posterior `m = (-q + sqrt(q^2 + 4 q r)) / 2`, prior `p = m + q`,
    /// gain `p / (p + r)`.
    #[test]
    fn scalar_steady_state_matches_riccati() {
        let (q, r) = (0.04, 1.0);
        let f = Filter { phi: 1.0, q_rate: q, q_bias: vec![0.0], r: vec![r], p_rate0: DIFFUSE, p_bias0: 0.0 };
        let mut s = f.start(1);
        let mut gain = 0.0;
        for _ in 0..500 {
            f.predict(&mut s);
            gain = f.update(&mut s, &[0], |_| 0.3)[0];
        }
        let posterior = (-q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
        let prior = posterior + q;
        assert!((s.p[(0, 0)] - posterior).abs() < 1e-12);
        assert!((gain - prior / (prior + r)).abs() < 1e-12, "{gain}");
        assert!((s.x[0] - 0.3).abs() < 1e-9);
    }

    /// With a diffuse rate and known (zero-spread, fixed) biases, one update is the
    /// inverse-variance weighted mean of the gyros.
    #[test]
    fn first_update_is_inverse_variance_mean() {
        let r = vec![1.0, 4.0, 0.25];
        let f = Filter { phi: 1.0, q_rate: 0.0, q_bias: vec![0.0; 3], r: r.clone(), p_rate0: 1e12, p_bias0: 0.0 };
        let mut s = f.start(3);
        let y = [1.0, 2.0, 3.0];
        f.update(&mut s, &[0, 1, 2], |j| y[j]);
        let w: Vec<f64> = r.iter().map(|v| 1.0 / v).collect();
        let expect = w.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>() / w.iter().sum::<f64>();
        assert!((s.x[0] - expect).abs() < 1e-9, "{} vs {expect}", s.x[0]);
    }
}
