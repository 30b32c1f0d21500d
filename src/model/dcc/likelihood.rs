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
//!
//! Speed: the kernels run on fixed-size `[[f64; N]; N]` matrices, so that the compiler
//! unrolls the n x n loops and keeps them free of bounds checks (4-8x faster than the same
//! code on slices). Arrays of a size without its own kernel are padded to the next one
//! with series that are identically zero and uncorrelated (`z = 0`, `Qbar = I` on the
//! padding): their block of `R_t` is the identity, so the likelihood and its derivatives
//! are exactly those of the real series.

use super::DccStartup;
use crate::model::error::ModelError;
use crate::model::garch::likelihood::LogSum;
use crate::model::optimize::Objective;

/// Kernel sizes; an array of n series uses the smallest that is >= n.
const WIDTHS: [usize; 13] = [2, 3, 4, 5, 6, 7, 8, 10, 12, 16, 20, 24, 32];

/// The largest number of series a DCC can be fitted to.
pub const MAX_SERIES: usize = 32;

/// Negative DCC correlation log-likelihood over a panel of standardised residuals.
pub(crate) struct DccObjective {
    /// Kernel width N (>= the number of series).
    width: usize,
    /// Standardised residuals, T x N, row-major, zero-padded.
    z: Vec<f64>,
    /// Long-run target, N x N row-major, identity-padded.
    qbar: Vec<f64>,
    /// How `Q_1` is formed.
    startup: DccStartup,
    /// When set, per-step scores of the log-likelihood (T x 2) are stored here.
    pub scores: Option<Vec<f64>>,
    /// Sum of `z_t'z_t` (a constant of the likelihood).
    pub zz: f64,
}

impl DccObjective {
    /// The objective for `z` (T x n row-major) and `qbar` (n x n row-major).
    pub fn new(z: &[f64], n: usize, qbar: &[f64], startup: DccStartup) -> Result<Self, ModelError> {
        let width =
            WIDTHS.iter().copied().find(|&w| w >= n).ok_or_else(|| {
                ModelError::InvalidInput(format!("DCC supports at most {MAX_SERIES} series, got {n}"))
            })?;
        Ok(Self::with_width(z, n, qbar, startup, width))
    }

    pub(crate) fn with_width(z: &[f64], n: usize, qbar: &[f64], startup: DccStartup, width: usize) -> Self {
        let t_len = z.len() / n;
        let mut zp = vec![0.0; t_len * width];
        for t in 0..t_len {
            zp[t * width..t * width + n].copy_from_slice(&z[t * n..(t + 1) * n]);
        }
        let mut qp = vec![0.0; width * width];
        for i in 0..width {
            for j in 0..width {
                qp[i * width + j] = if i < n && j < n {
                    qbar[i * n + j]
                } else if i == j {
                    1.0
                } else {
                    0.0
                };
            }
        }
        let zz = z.iter().map(|v| v * v).sum();
        DccObjective { width, z: zp, qbar: qp, startup, scores: None, zz }
    }
}

/// Runs `$call::<N>` for the objective's width.
macro_rules! dispatch {
    ($self:ident, $call:ident ( $($arg:expr),* )) => {
        match $self.width {
            2 => $call::<2>($($arg),*),
            3 => $call::<3>($($arg),*),
            4 => $call::<4>($($arg),*),
            5 => $call::<5>($($arg),*),
            6 => $call::<6>($($arg),*),
            7 => $call::<7>($($arg),*),
            8 => $call::<8>($($arg),*),
            10 => $call::<10>($($arg),*),
            12 => $call::<12>($($arg),*),
            16 => $call::<16>($($arg),*),
            20 => $call::<20>($($arg),*),
            24 => $call::<24>($($arg),*),
            32 => $call::<32>($($arg),*),
            w => unreachable!("no DCC kernel of width {w}"),
        }
    };
}

impl Objective for DccObjective {
    fn dim(&self) -> usize {
        2
    }

    fn value(&mut self, theta: &[f64]) -> f64 {
        let nll2 = dispatch!(self, value_kernel(&self.z, &self.qbar, self.startup, theta[0], theta[1]));
        0.5 * (nll2 - self.zz)
    }

    fn value_grad_hess(&mut self, theta: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64 {
        let mut scores = self.scores.take();
        let out = dispatch!(self, vgh_kernel(&self.z, &self.qbar, self.startup, theta[0], theta[1], scores.as_mut()));
        self.scores = scores;
        let Some((f, g, h)) = out else {
            return f64::INFINITY;
        };
        grad[0] = 0.5 * g[0];
        grad[1] = 0.5 * g[1];
        hess[0] = 0.5 * h[0];
        hess[1] = 0.5 * h[1];
        hess[2] = 0.5 * h[1];
        hess[3] = 0.5 * h[2];
        0.5 * (f - self.zz)
    }
}

type Mat<const N: usize> = [[f64; N]; N];

fn load<const N: usize>(flat: &[f64]) -> Mat<N> {
    let mut m = [[0.0; N]; N];
    for i in 0..N {
        m[i].copy_from_slice(&flat[i * N..(i + 1) * N]);
    }
    m
}

fn rows<const N: usize>(z: &[f64]) -> impl Iterator<Item = &[f64; N]> {
    z.chunks_exact(N).map(|r| r.try_into().expect("row of width N"))
}

/// `Q_1` and `dQ_1/da` (`dQ_1/db = 0`).
fn initial<const N: usize>(qbar: &Mat<N>, startup: DccStartup, a: f64) -> (Mat<N>, Mat<N>) {
    match startup {
        DccStartup::Qbar => (*qbar, [[0.0; N]; N]),
        DccStartup::ZeroPadded => {
            let mut q = *qbar;
            let mut d = *qbar;
            for i in 0..N {
                for j in 0..N {
                    q[i][j] *= 1.0 - a;
                    d[i][j] = -d[i][j];
                }
            }
            (q, d)
        }
    }
}

/// In-place Cholesky (lower triangle); false unless positive definite.
#[inline(always)]
fn cholesky<const N: usize>(a: &mut Mat<N>) -> bool {
    for j in 0..N {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        a[j][j] = d;
        let inv = 1.0 / d;
        for i in j + 1..N {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s * inv;
        }
    }
    true
}

/// `ln|R_t|` terms (through the product `prod L_ii^2 / q_ii`) and `x_t` for one step.
#[inline(always)]
fn det_and_x<const N: usize>(l: &Mat<N>, q: &Mat<N>, z: &[f64; N], x: &mut [f64; N]) -> f64 {
    let mut det = 1.0;
    for i in 0..N {
        let qii = q[i][i];
        det *= l[i][i] * l[i][i] / qii;
        x[i] = z[i] * qii.sqrt();
    }
    det
}

/// `Q <- (1 - a - b) Qbar + a z z' + b Q` on the upper triangle, mirrored.
#[inline(always)]
fn advance<const N: usize>(q: &mut Mat<N>, qbar: &Mat<N>, z: &[f64; N], a: f64, b: f64) {
    let c = 1.0 - a - b;
    for i in 0..N {
        for j in i..N {
            let v = c * qbar[i][j] + a * z[i] * z[j] + b * q[i][j];
            q[i][j] = v;
            q[j][i] = v;
        }
    }
}

/// `sum_t (ln|R_t| + z_t'R_t^-1 z_t)`; infinite if some `Q_t` is not positive definite.
fn value_kernel<const N: usize>(z: &[f64], qbar: &[f64], startup: DccStartup, a: f64, b: f64) -> f64 {
    let qbar: Mat<N> = load(qbar);
    let (mut q, _) = initial(&qbar, startup, a);
    let mut logdet = LogSum::default();
    let mut quad = 0.0;
    let mut x = [0.0; N];
    for zt in rows::<N>(z) {
        let mut l = q;
        if !cholesky(&mut l) {
            return f64::INFINITY;
        }
        logdet.add(det_and_x(&l, &q, zt, &mut x));
        // |L^-1 x|^2
        for i in 0..N {
            let mut s = x[i];
            for k in 0..i {
                s -= l[i][k] * x[k];
            }
            x[i] = s / l[i][i];
            quad += x[i] * x[i];
        }
        advance(&mut q, &qbar, zt, a, b);
    }
    logdet.total() + quad
}

/// `sum_t f_t`, its gradient and Hessian `(aa, ab, bb)` in (a, b); per-step scores of the
/// log-likelihood (`-1/2 df_t`) into `scores` when given.
fn vgh_kernel<const N: usize>(
    z: &[f64],
    qbar: &[f64],
    startup: DccStartup,
    a: f64,
    b: f64,
    mut scores: Option<&mut Vec<f64>>,
) -> Option<(f64, [f64; 2], [f64; 3])> {
    let qbar: Mat<N> = load(qbar);
    let (mut q, dqa0) = initial(&qbar, startup, a);
    let mut dq = [dqa0, [[0.0; N]; N]];
    let mut d2q_ab = [[0.0; N]; N];
    let mut d2q_bb = [[0.0; N]; N];
    if let Some(s) = scores.as_mut() {
        s.clear();
    }
    let mut logdet = LogSum::default();
    let mut quad = 0.0;
    let mut gr = [0.0; 2];
    let mut he = [0.0; 3];
    let mut x = [0.0; N];
    for zt in rows::<N>(z) {
        let mut l = q;
        if !cholesky(&mut l) {
            return None;
        }
        logdet.add(det_and_x(&l, &q, zt, &mut x));
        // P = L^-T L^-1
        let mut li = [[0.0; N]; N];
        for j in 0..N {
            li[j][j] = 1.0 / l[j][j];
            for i in j + 1..N {
                let mut s = 0.0;
                for k in j..i {
                    s += l[i][k] * li[k][j];
                }
                li[i][j] = -s / l[i][i];
            }
        }
        let mut p = [[0.0; N]; N];
        for i in 0..N {
            for j in i..N {
                let mut s = 0.0;
                for k in j..N {
                    s += li[k][i] * li[k][j];
                }
                p[i][j] = s;
                p[j][i] = s;
            }
        }
        let mut v = [0.0; N];
        for i in 0..N {
            let mut s = 0.0;
            for j in 0..N {
                s += p[i][j] * x[j];
            }
            v[i] = s;
            quad += x[i] * s;
        }
        // G = P - v v' + diag((v_i x_i - 1)/q_ii)
        let mut g = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                g[i][j] = p[i][j] - v[i] * v[j];
            }
            g[i][i] += (v[i] * x[i] - 1.0) / q[i][i];
        }
        let mut gt = [0.0; 2];
        for k in 0..2 {
            let mut s = 0.0;
            for i in 0..N {
                for j in 0..N {
                    s += g[i][j] * dq[k][i][j];
                }
            }
            gt[k] = s;
            gr[k] += s;
        }
        if let Some(s) = scores.as_mut() {
            s.push(-0.5 * gt[0]);
            s.push(-0.5 * gt[1]);
        }
        // pieces of dG_k: M_k = L^-1 dQ_k L^-T (so tr(P dQb P dQa) = <M_a, M_b>),
        // y_k = dQ_k v, dv_k = P dx_k - P y_k, and the derivative of the diagonal term
        let mut m = [[[0.0; N]; N]; 2];
        let mut y = [[0.0; N]; 2];
        let mut dv = [[0.0; N]; 2];
        let mut dd = [[0.0; N]; 2];
        for k in 0..2 {
            let d = &dq[k];
            let mut t1 = [[0.0; N]; N];
            for i in 0..N {
                for j in 0..N {
                    let mut s = 0.0;
                    for r in 0..N {
                        s += li[i][r] * d[r][j];
                    }
                    t1[i][j] = s;
                }
            }
            for i in 0..N {
                for j in i..N {
                    let mut s = 0.0;
                    for r in 0..N {
                        s += t1[i][r] * li[j][r];
                    }
                    m[k][i][j] = s;
                    m[k][j][i] = s;
                }
            }
            let mut u = [0.0; N];
            for i in 0..N {
                let mut s = 0.0;
                for j in 0..N {
                    s += d[i][j] * v[j];
                }
                y[k][i] = s;
                // P dx - P y = P (dx - y), dx_i = x_i dq_ii / (2 q_ii)
                u[i] = x[i] * d[i][i] / (2.0 * q[i][i]);
            }
            for i in 0..N {
                let mut s = 0.0;
                for j in 0..N {
                    s += p[i][j] * (u[j] - y[k][j]);
                }
                dv[k][i] = s;
            }
            for i in 0..N {
                let qii = q[i][i];
                dd[k][i] = (dv[k][i] * x[i] + v[i] * u[i]) / qii - (v[i] * x[i] - 1.0) * d[i][i] / (qii * qii);
            }
        }
        // <dG_kb, dQ_ka> = -tr(P dQb P dQa) - 2 v' dQa dv_b + sum_i dd_b,i dQa_ii
        let cross = |ka: usize, kb: usize| -> f64 {
            let mut tr = 0.0;
            let mut vq = 0.0;
            let mut diag = 0.0;
            for i in 0..N {
                for j in 0..N {
                    tr += m[ka][i][j] * m[kb][i][j];
                }
                vq += y[ka][i] * dv[kb][i];
                diag += dd[kb][i] * dq[ka][i][i];
            }
            -tr - 2.0 * vq + diag
        };
        let (mut g_ab, mut g_bb) = (0.0, 0.0);
        for i in 0..N {
            for j in 0..N {
                g_ab += g[i][j] * d2q_ab[i][j];
                g_bb += g[i][j] * d2q_bb[i][j];
            }
        }
        he[0] += cross(0, 0);
        he[1] += cross(0, 1) + g_ab;
        he[2] += cross(1, 1) + g_bb;
        // advance Q and its derivatives to t + 1: second derivatives use dQ_t, dQ/db uses Q_t
        let c = 1.0 - a - b;
        for i in 0..N {
            for j in i..N {
                let zz = zt[i] * zt[j];
                let ab = dq[0][i][j] + b * d2q_ab[i][j];
                let bb = 2.0 * dq[1][i][j] + b * d2q_bb[i][j];
                let da = -qbar[i][j] + zz + b * dq[0][i][j];
                let db = -qbar[i][j] + q[i][j] + b * dq[1][i][j];
                let qn = c * qbar[i][j] + a * zz + b * q[i][j];
                d2q_ab[i][j] = ab;
                d2q_ab[j][i] = ab;
                d2q_bb[i][j] = bb;
                d2q_bb[j][i] = bb;
                dq[0][i][j] = da;
                dq[0][j][i] = da;
                dq[1][i][j] = db;
                dq[1][j][i] = db;
                q[i][j] = qn;
                q[j][i] = qn;
            }
        }
    }
    Some((logdet.total() + quad, gr, he))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pseudo-random panel (LCG) with correlated columns, and its second-moment Qbar.
    fn panel(n: usize, t: usize) -> (Vec<f64>, Vec<f64>) {
        let mut st: u64 = 7;
        let mut u = || {
            st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((st >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.4
        };
        let mut z = Vec::with_capacity(t * n);
        for _ in 0..t {
            let common = u();
            for i in 0..n {
                z.push(0.5 * common + u() * (1.0 + 0.1 * i as f64));
            }
        }
        let mut qbar = vec![0.0; n * n];
        for k in 0..t {
            for i in 0..n {
                for j in 0..n {
                    qbar[i * n + j] += z[k * n + i] * z[k * n + j] / t as f64;
                }
            }
        }
        (z, qbar)
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for n in [3, 6] {
            let (z, qbar) = panel(n, 150);
            for startup in [DccStartup::Qbar, DccStartup::ZeroPadded] {
                let mut obj = DccObjective::new(&z, n, &qbar, startup).unwrap();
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

    #[test]
    fn padding_changes_nothing() {
        let n = 3;
        let (z, qbar) = panel(n, 120);
        let mut exact = DccObjective::with_width(&z, n, &qbar, DccStartup::Qbar, 3);
        let mut padded = DccObjective::with_width(&z, n, &qbar, DccStartup::Qbar, 5);
        let theta = [0.04, 0.9];
        let (mut g1, mut h1, mut g2, mut h2) = ([0.0; 2], [0.0; 4], [0.0; 2], [0.0; 4]);
        let f1 = exact.value_grad_hess(&theta, &mut g1, &mut h1);
        let f2 = padded.value_grad_hess(&theta, &mut g2, &mut h2);
        assert!((f1 - f2).abs() < 1e-10 * f1.abs());
        assert!((exact.value(&theta) - padded.value(&theta)).abs() < 1e-10 * f1.abs());
        for (a, b) in g1.iter().zip(&g2).chain(h1.iter().zip(&h2)) {
            assert!((a - b).abs() < 1e-9 * (1.0 + a.abs()), "{a} vs {b}");
        }
        assert!(DccObjective::new(&z, 40, &qbar, DccStartup::Qbar).is_err());
    }
}
