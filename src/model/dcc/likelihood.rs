//! The DCC(1,1) correlation log-likelihood with exact first and second derivatives.
//!
//! Per step, with `P = Q^-1`, `x_i = z_i sqrt(q_ii)` and `v = P x`:
//!
//! ```text
//! f_t = ln|R_t| + z'R_t^-1 z = ln|Q| - sum ln q_ii + x'Px
//! df  = <G, dQ>,   G = P - v v' + diag((v_i x_i - 1) / q_ii)
//! d2f = <dG_b, dQ_a> + <G, d2Q_ab>
//! ```
//!
//! and the derivatives of `Q_t` follow their own recursions (`d2Q/da2 = 0`). The
//! objective is `nll = 1/2 sum_t (f_t - z_t'z_t)`, i.e. minus METHOD.md's `L_C`.

use super::DccStartup;
use crate::model::linalg::{cholesky_in_place, forward_solve, inverse_from_cholesky};
use crate::model::optimize::Objective;

/// Negative DCC correlation log-likelihood over a panel of standardised residuals.
pub(crate) struct DccObjective<'a> {
    /// Standardised residuals, T x n, row-major (one time step per row).
    pub z: &'a [f64],
    /// Number of series.
    pub n: usize,
    /// Long-run target, n x n row-major.
    pub qbar: &'a [f64],
    /// How `Q_1` is formed.
    pub startup: DccStartup,
    /// When set, per-step scores of the log-likelihood (T x 2) are stored here.
    pub scores: Option<Vec<f64>>,
    /// Sum of `z_t'z_t` (a constant of the likelihood).
    pub zz: f64,
}

impl<'a> DccObjective<'a> {
    pub fn new(z: &'a [f64], n: usize, qbar: &'a [f64], startup: DccStartup) -> Self {
        let zz = z.iter().map(|v| v * v).sum();
        DccObjective { z, n, qbar, startup, scores: None, zz }
    }

    fn t_len(&self) -> usize {
        self.z.len() / self.n
    }

    /// `Q_1` and its derivatives with respect to (a, b).
    fn initial(&self, a: f64, q: &mut [f64], dqa: &mut [f64], dqb: &mut [f64]) {
        match self.startup {
            DccStartup::Qbar => {
                q.copy_from_slice(self.qbar);
                dqa.iter_mut().for_each(|v| *v = 0.0);
            }
            DccStartup::ZeroPadded => {
                for (qi, qb) in q.iter_mut().zip(self.qbar) {
                    *qi = (1.0 - a) * qb;
                }
                for (d, qb) in dqa.iter_mut().zip(self.qbar) {
                    *d = -qb;
                }
            }
        }
        dqb.iter_mut().for_each(|v| *v = 0.0);
    }
}

impl Objective for DccObjective<'_> {
    fn dim(&self) -> usize {
        2
    }

    fn value(&mut self, theta: &[f64]) -> f64 {
        let (a, b) = (theta[0], theta[1]);
        let n = self.n;
        let nn = n * n;
        let mut q = vec![0.0; nn];
        let mut scratch = vec![0.0; nn];
        let mut dummy = vec![0.0; nn];
        let mut dummy2 = vec![0.0; nn];
        self.initial(a, &mut q, &mut dummy, &mut dummy2);
        let mut x = vec![0.0; n];
        let c = 1.0 - a - b;
        let mut f = 0.0;
        for t in 0..self.t_len() {
            let z = &self.z[t * n..(t + 1) * n];
            scratch.copy_from_slice(&q);
            if !cholesky_in_place(&mut scratch, n, 0.0) {
                return f64::INFINITY;
            }
            let mut logdet = 0.0;
            for i in 0..n {
                logdet += 2.0 * scratch[i * n + i].ln() - q[i * n + i].ln();
                x[i] = z[i] * q[i * n + i].sqrt();
            }
            forward_solve(&scratch, n, &mut x);
            f += logdet + x.iter().map(|v| v * v).sum::<f64>();
            for i in 0..n {
                for j in 0..n {
                    q[i * n + j] = c * self.qbar[i * n + j] + a * z[i] * z[j] + b * q[i * n + j];
                }
            }
        }
        0.5 * (f - self.zz)
    }

    fn value_grad_hess(&mut self, theta: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64 {
        let (a, b) = (theta[0], theta[1]);
        let n = self.n;
        let nn = n * n;
        let t_len = self.t_len();
        let mut q = vec![0.0; nn];
        let mut dq = [vec![0.0; nn], vec![0.0; nn]];
        let mut d2q_ab = vec![0.0; nn];
        let mut d2q_bb = vec![0.0; nn];
        {
            let (dqa, dqb) = dq.split_at_mut(1);
            self.initial(a, &mut q, &mut dqa[0], &mut dqb[0]);
        }
        let mut l = vec![0.0; nn];
        let mut p = vec![0.0; nn];
        let mut col = vec![0.0; n];
        let mut x = vec![0.0; n];
        let mut v = vec![0.0; n];
        let mut g = vec![0.0; nn];
        let mut pdq = [vec![0.0; nn], vec![0.0; nn]];
        let mut dx = [vec![0.0; n], vec![0.0; n]];
        let mut dv = [vec![0.0; n], vec![0.0; n]];
        let mut dd = [vec![0.0; n], vec![0.0; n]];
        let mut scores = self.scores.take();
        if let Some(s) = scores.as_mut() {
            s.clear();
            s.resize(t_len * 2, 0.0);
        }
        let c = 1.0 - a - b;
        let mut f = 0.0;
        let mut gr = [0.0; 2];
        let mut he = [0.0; 3]; // aa, ab, bb
        for t in 0..t_len {
            let z = &self.z[t * n..(t + 1) * n];
            l.copy_from_slice(&q);
            if !cholesky_in_place(&mut l, n, 0.0) {
                self.scores = scores;
                return f64::INFINITY;
            }
            inverse_from_cholesky(&l, n, &mut p, &mut col);
            let mut logdet = 0.0;
            for i in 0..n {
                logdet += 2.0 * l[i * n + i].ln() - q[i * n + i].ln();
                x[i] = z[i] * q[i * n + i].sqrt();
            }
            for i in 0..n {
                v[i] = (0..n).map(|j| p[i * n + j] * x[j]).sum();
            }
            let quad: f64 = x.iter().zip(&v).map(|(a, b)| a * b).sum();
            f += logdet + quad;
            // G = P - v v' + diag((v_i x_i - 1)/q_ii)
            for i in 0..n {
                for j in 0..n {
                    g[i * n + j] = p[i * n + j] - v[i] * v[j];
                }
                g[i * n + i] += (v[i] * x[i] - 1.0) / q[i * n + i];
            }
            let mut gt = [0.0; 2];
            for k in 0..2 {
                gt[k] = g.iter().zip(&dq[k]).map(|(a, b)| a * b).sum();
                gr[k] += gt[k];
            }
            if let Some(s) = scores.as_mut() {
                s[2 * t] = -0.5 * gt[0];
                s[2 * t + 1] = -0.5 * gt[1];
            }
            // second derivatives: <dG_b, dQ_a> + <G, d2Q_ab>
            for k in 0..2 {
                let dqk = &dq[k];
                for i in 0..n {
                    for j in 0..n {
                        pdq[k][i * n + j] = (0..n).map(|m| p[i * n + m] * dqk[m * n + j]).sum();
                    }
                }
                for i in 0..n {
                    dx[k][i] = x[i] * dqk[i * n + i] / (2.0 * q[i * n + i]);
                }
                // dv = -P dQ v + P dx
                for i in 0..n {
                    let mut s = 0.0;
                    for j in 0..n {
                        s += -pdq[k][i * n + j] * v[j] + p[i * n + j] * dx[k][j];
                    }
                    dv[k][i] = s;
                }
                for i in 0..n {
                    let qii = q[i * n + i];
                    dd[k][i] =
                        (dv[k][i] * x[i] + v[i] * dx[k][i]) / qii - (v[i] * x[i] - 1.0) * dqk[i * n + i] / (qii * qii);
                }
            }
            let cross = |ka: usize, kb: usize| -> f64 {
                // <dG_kb, dQ_ka> = -tr(P dQb P dQa) - 2 v' dQa dv_b + sum_i dd_b,i dQa_ii
                let mut tr = 0.0;
                for i in 0..n {
                    for j in 0..n {
                        tr += pdq[kb][i * n + j] * pdq[ka][j * n + i];
                    }
                }
                let dqa = &dq[ka];
                let mut vq = 0.0;
                for i in 0..n {
                    let row: f64 = (0..n).map(|j| dqa[i * n + j] * dv[kb][j]).sum();
                    vq += v[i] * row;
                }
                let diag: f64 = (0..n).map(|i| dd[kb][i] * dqa[i * n + i]).sum();
                -tr - 2.0 * vq + diag
            };
            let g_ab: f64 = g.iter().zip(&d2q_ab).map(|(a, b)| a * b).sum();
            let g_bb: f64 = g.iter().zip(&d2q_bb).map(|(a, b)| a * b).sum();
            he[0] += cross(0, 0);
            he[1] += cross(0, 1) + g_ab;
            he[2] += cross(1, 1) + g_bb;
            // advance Q and its derivatives to t + 1 (second derivatives first: they use dQ_t)
            for i in 0..nn {
                d2q_ab[i] = dq[0][i] + b * d2q_ab[i];
                d2q_bb[i] = 2.0 * dq[1][i] + b * d2q_bb[i];
            }
            for i in 0..n {
                for j in 0..n {
                    let k = i * n + j;
                    let zz = z[i] * z[j];
                    dq[0][k] = -self.qbar[k] + zz + b * dq[0][k];
                    dq[1][k] = -self.qbar[k] + q[k] + b * dq[1][k];
                    q[k] = c * self.qbar[k] + a * zz + b * q[k];
                }
            }
        }
        self.scores = scores;
        grad[0] = 0.5 * gr[0];
        grad[1] = 0.5 * gr[1];
        hess[0] = 0.5 * he[0];
        hess[1] = 0.5 * he[1];
        hess[2] = 0.5 * he[1];
        hess[3] = 0.5 * he[2];
        0.5 * (f - self.zz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel() -> (Vec<f64>, usize, Vec<f64>) {
        let n = 3;
        let t = 150;
        let mut z = Vec::with_capacity(t * n);
        for k in 0..t {
            let c = (k as f64 * 0.37).sin();
            z.push(c + 0.3 * (k as f64 * 1.3).cos());
            z.push(0.6 * c + 0.8 * (k as f64 * 0.71).sin());
            z.push(-0.2 * c + (k as f64 * 2.1).cos());
        }
        let mut qbar = vec![0.0; n * n];
        for k in 0..t {
            for i in 0..n {
                for j in 0..n {
                    qbar[i * n + j] += z[k * n + i] * z[k * n + j] / t as f64;
                }
            }
        }
        (z, n, qbar)
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let (z, n, qbar) = panel();
        for startup in [DccStartup::Qbar, DccStartup::ZeroPadded] {
            let mut obj = DccObjective::new(&z, n, &qbar, startup);
            let theta = [0.07, 0.8];
            let mut g = [0.0; 2];
            let mut h = [0.0; 4];
            let f = obj.value_grad_hess(&theta, &mut g, &mut h);
            assert!((f - obj.value(&theta)).abs() < 1e-10 * f.abs().max(1.0));
            let eps = 1e-6;
            for k in 0..2 {
                let mut tp = theta;
                let mut tm = theta;
                tp[k] += eps;
                tm[k] -= eps;
                let fd = (obj.value(&tp) - obj.value(&tm)) / (2.0 * eps);
                assert!((fd - g[k]).abs() < 1e-5 * (1.0 + g[k].abs()), "grad {k}: {fd} vs {}", g[k]);
                let (mut gp, mut gm, mut hh) = ([0.0; 2], [0.0; 2], [0.0; 4]);
                obj.value_grad_hess(&tp, &mut gp, &mut hh);
                obj.value_grad_hess(&tm, &mut gm, &mut hh);
                for j in 0..2 {
                    let fd = (gp[j] - gm[j]) / (2.0 * eps);
                    assert!(
                        (fd - h[k * 2 + j]).abs() < 1e-4 * (1.0 + h[k * 2 + j].abs()),
                        "hess {k}{j}: {fd} vs {}",
                        h[k * 2 + j]
                    );
                }
            }
        }
    }
}
