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
//! Speed: the kernels run on fixed-size `[[F4; N]; N]` matrices, so that the compiler
//! unrolls the n x n loops and keeps them free of bounds checks (4-8x faster than the same
//! code on slices), with four consecutive steps in the lanes of each entry
//! ([`crate::model::lanes`]): once `Q_t` is known, a step's algebra does not depend on
//! the other steps. Triangular factors and symmetric products only touch the triangle
//! they need. Arrays of a size without its own kernel are padded to the next one
//! with series that are identically zero and uncorrelated (`z = 0`, `Qbar = I` on the
//! padding): their block of `R_t` is the identity, so the likelihood and its derivatives
//! are exactly those of the real series.

use super::DccStartup;
use crate::model::error::ModelError;
use crate::model::lanes::{avx2_dispatch, LaneLogSum, F4, LANES};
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

/// Runs `$call::<N, M>` for the objective's width `N` (`M = N (N + 1) / 2`, the entries
/// of a triangle).
macro_rules! dispatch {
    ($self:ident, $call:ident ( $($arg:expr),* )) => {
        match $self.width {
            2 => $call::<2, 3>($($arg),*),
            3 => $call::<3, 6>($($arg),*),
            4 => $call::<4, 10>($($arg),*),
            5 => $call::<5, 15>($($arg),*),
            6 => $call::<6, 21>($($arg),*),
            7 => $call::<7, 28>($($arg),*),
            8 => $call::<8, 36>($($arg),*),
            10 => $call::<10, 55>($($arg),*),
            12 => $call::<12, 78>($($arg),*),
            16 => $call::<16, 136>($($arg),*),
            20 => $call::<20, 210>($($arg),*),
            24 => $call::<24, 300>($($arg),*),
            32 => $call::<32, 528>($($arg),*),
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

/// Entry `(i, j)`, `j <= i`, of a lower triangle stored row by row.
const fn tri(i: usize, j: usize) -> usize {
    i * (i + 1) / 2 + j
}

/// The steps of a T x N row-major panel.
fn steps<const N: usize>(z: &[f64]) -> &[[f64; N]] {
    z.as_chunks::<N>().0
}

/// `N x N` matrices of four time steps, one per lane. Only the lower triangle of the
/// symmetric ones (`Q_t` and its derivatives) is filled; [`sym`] reads them.
type Mat4<const N: usize> = [[F4; N]; N];

/// Entry `(i, j)` of a symmetric matrix kept as its lower triangle.
#[inline(always)]
fn sym<const N: usize>(m: &Mat4<N>, i: usize, j: usize) -> F4 {
    if j <= i {
        m[i][j]
    } else {
        m[j][i]
    }
}

/// The running state of the `Q_t` recursion and, for [`vgh_kernel`], its derivatives, as
/// flat lower triangles (`M = N (N + 1) / 2` entries): the update is then one vectorised
/// loop per matrix.
struct Recursion<const N: usize, const M: usize> {
    qbar: [f64; M],
    a: f64,
    b: f64,
    q: [f64; M],
    /// `dQ/da`, `dQ/db`, `d2Q/dadb`, `d2Q/db2` (`d2Q/da2 = 0`).
    d: [[f64; M]; 4],
}

impl<const N: usize, const M: usize> Recursion<N, M> {
    /// `Q_1` and its derivatives (`dQ_1/da` only with [`DccStartup::ZeroPadded`]).
    #[inline(always)]
    fn new(qbar: &[f64], startup: DccStartup, a: f64, b: f64) -> Self {
        debug_assert_eq!(M, N * (N + 1) / 2);
        let mut lower = [0.0; M];
        for i in 0..N {
            for j in 0..=i {
                lower[tri(i, j)] = qbar[i * N + j];
            }
        }
        let mut rec = Recursion { qbar: lower, a, b, q: lower, d: [[0.0; M]; 4] };
        if startup == DccStartup::ZeroPadded {
            for e in 0..M {
                rec.q[e] = lower[e] * (1.0 - a);
                rec.d[0][e] = -lower[e];
            }
        }
        rec
    }

    /// `Q <- (1 - a - b) Qbar + a z z' + b Q` (derivatives too with `derivatives`): second
    /// derivatives use `dQ_t`, `dQ/db` uses `Q_t`.
    #[inline(always)]
    fn advance(&mut self, z: &[f64; N], derivatives: bool) {
        let (a, b) = (self.a, self.b);
        let c = 1.0 - a - b;
        let mut zz = [0.0; M];
        for i in 0..N {
            for j in 0..=i {
                zz[tri(i, j)] = z[i] * z[j];
            }
        }
        if derivatives {
            let [da, db, dab, dbb] = &mut self.d;
            for e in 0..M {
                dab[e] = da[e] + b * dab[e];
                dbb[e] = 2.0 * db[e] + b * dbb[e];
                da[e] = (zz[e] - self.qbar[e]) + b * da[e];
                db[e] = (self.q[e] - self.qbar[e]) + b * db[e];
            }
        }
        for e in 0..M {
            self.q[e] = c * self.qbar[e] + a * zz[e] + b * self.q[e];
        }
    }
}

/// Four consecutive steps gathered into lanes: `z_t` and `Q_t` (with `derivatives`, also
/// the derivatives of `Q_t`), lower triangles. Lanes past the end hold `z = 0`, `Q = I`
/// and zero derivatives, which add exactly nothing to the likelihood or its derivatives.
#[inline(always)]
fn gather<const N: usize, const M: usize>(
    rec: &mut Recursion<N, M>,
    steps: &[[f64; N]],
    z: &mut [F4; N],
    q: &mut Mat4<N>,
    mut d: Option<&mut [Mat4<N>; 4]>,
) {
    let derivatives = d.is_some();
    for lane in 0..LANES {
        match steps.get(lane) {
            Some(zt) => {
                for i in 0..N {
                    z[i].0[lane] = zt[i];
                    for j in 0..=i {
                        q[i][j].0[lane] = rec.q[tri(i, j)];
                    }
                }
                if let Some(d) = d.as_deref_mut() {
                    for (dl, dr) in d.iter_mut().zip(&rec.d) {
                        for i in 0..N {
                            for j in 0..=i {
                                dl[i][j].0[lane] = dr[tri(i, j)];
                            }
                        }
                    }
                }
                rec.advance(zt, derivatives);
            }
            None => {
                for i in 0..N {
                    z[i].0[lane] = 0.0;
                    for j in 0..=i {
                        q[i][j].0[lane] = if i == j { 1.0 } else { 0.0 };
                        for dl in d.iter_mut().flat_map(|d| d.iter_mut()) {
                            dl[i][j].0[lane] = 0.0;
                        }
                    }
                }
            }
        }
    }
}

/// Cholesky factor `l` (lower triangle) of the lower triangle of `a`, every lane; false
/// unless all are positive definite. Also the reciprocals of the diagonal.
#[inline(always)]
fn cholesky<const N: usize>(a: &Mat4<N>, l: &mut Mat4<N>, inv_diag: &mut [F4; N]) -> bool {
    for j in 0..N {
        let mut d = a[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !d.all_positive() {
            return false;
        }
        let d = d.sqrt();
        l[j][j] = d;
        let inv = F4::ONE / d;
        inv_diag[j] = inv;
        for i in j + 1..N {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s * inv;
        }
    }
    true
}

/// `|R_t| = prod L_ii^2 / q_ii` and `x_t = z_t sqrt(q_ii)` for the four steps, with the
/// `1 / q_ii` the derivatives use again.
#[inline(always)]
fn det_and_x<const N: usize>(l: &Mat4<N>, q: &Mat4<N>, z: &[F4; N], x: &mut [F4; N], inv_q: &mut [F4; N]) -> F4 {
    let mut det = F4::ONE;
    for i in 0..N {
        let qii = q[i][i];
        inv_q[i] = F4::ONE / qii;
        det *= l[i][i] * l[i][i] * inv_q[i];
        x[i] = z[i] * qii.sqrt();
    }
    det
}

/// The lower triangle of `L^-1 A L^-T` for a symmetric `A` (its lower triangle) and the
/// Cholesky factor `L` with the reciprocals of its diagonal: LAPACK's `sygst` (unblocked,
/// lower), about N^3/2 multiply-adds where the two triangular products take 5N^3/6.
#[inline(always)]
fn congruence<const N: usize>(a: &Mat4<N>, l: &Mat4<N>, inv_diag: &[F4; N], c: &mut Mat4<N>) {
    for i in 0..N {
        c[i][..=i].copy_from_slice(&a[i][..=i]);
    }
    for k in 0..N {
        let ik = inv_diag[k];
        let ckk = c[k][k] * ik * ik;
        c[k][k] = ckk;
        let half = ckk * -0.5;
        // the column below the diagonal, scaled and half-corrected
        for i in k + 1..N {
            c[i][k] = c[i][k] * ik + half * l[i][k];
        }
        // the trailing block loses c_k l_k' + l_k c_k' (lower triangle)
        for i in k + 1..N {
            for j in k + 1..=i {
                c[i][j] -= c[i][k] * l[j][k] + l[i][k] * c[j][k];
            }
        }
        // the other half of the correction, then a solve with the trailing factor
        for i in k + 1..N {
            let mut s = c[i][k] + half * l[i][k];
            for r in k + 1..i {
                s -= l[i][r] * c[r][k];
            }
            c[i][k] = s * inv_diag[i];
        }
    }
}

/// `<A, B>` of two symmetric matrices from their lower triangles.
#[inline(always)]
fn sym_dot<const N: usize>(a: &Mat4<N>, b: &Mat4<N>) -> F4 {
    let mut diag = F4::ZERO;
    let mut off = F4::ZERO;
    for i in 0..N {
        diag += a[i][i] * b[i][i];
        for j in 0..i {
            off += a[i][j] * b[i][j];
        }
    }
    diag + off * 2.0
}

fn lane_sum(v: F4) -> f64 {
    v.0.iter().sum()
}

avx2_dispatch! {
    /// `sum_t (ln|R_t| + z_t'R_t^-1 z_t)`; infinite if some `Q_t` is not positive definite.
    fn value_kernel<const N, const M> = value_lanes(z: &[f64], qbar: &[f64], startup: DccStartup, a: f64, b: f64) -> f64
}

#[inline(always)]
fn value_lanes<const N: usize, const M: usize>(z: &[f64], qbar: &[f64], startup: DccStartup, a: f64, b: f64) -> f64 {
    let mut rec = Recursion::<N, M>::new(qbar, startup, a, b);
    let mut logdet = LaneLogSum::default();
    let mut quad = F4::ZERO;
    let (mut zl, mut q) = ([F4::ZERO; N], [[F4::ZERO; N]; N]);
    let (mut x, mut inv, mut inv_q) = ([F4::ZERO; N], [F4::ZERO; N], [F4::ZERO; N]);
    let mut l = q;
    for block in steps::<N>(z).chunks(LANES) {
        gather(&mut rec, block, &mut zl, &mut q, None);
        if !cholesky(&q, &mut l, &mut inv) {
            return f64::INFINITY;
        }
        logdet.add(det_and_x(&l, &q, &zl, &mut x, &mut inv_q));
        // |L^-1 x|^2
        for i in 0..N {
            let mut s = x[i];
            for k in 0..i {
                s -= l[i][k] * x[k];
            }
            x[i] = s * inv[i];
            quad += x[i] * x[i];
        }
    }
    lane_sum(logdet.totals() + quad)
}

avx2_dispatch! {
    /// `sum_t f_t`, its gradient and Hessian `(aa, ab, bb)` in (a, b), four steps at a
    /// time; the per-step scores of the log-likelihood (`-1/2 df_t`) into `scores` when
    /// given. `None` if some `Q_t` is not positive definite.
    fn vgh_kernel<const N, const M> = vgh_lanes(
        z: &[f64],
        qbar: &[f64],
        startup: DccStartup,
        a: f64,
        b: f64,
        scores: Option<&mut Vec<f64>>
    ) -> Option<(f64, [f64; 2], [f64; 3])>
}

#[inline(always)]
fn vgh_lanes<const N: usize, const M: usize>(
    z: &[f64],
    qbar: &[f64],
    startup: DccStartup,
    a: f64,
    b: f64,
    mut scores: Option<&mut Vec<f64>>,
) -> Option<(f64, [f64; 2], [f64; 3])> {
    let mut rec = Recursion::<N, M>::new(qbar, startup, a, b);
    if let Some(s) = scores.as_mut() {
        s.clear();
    }
    let zero = [[F4::ZERO; N]; N];
    let (mut zl, mut q, mut dq) = ([F4::ZERO; N], zero, [zero; 4]);
    let (mut x, mut inv, mut inv_q) = ([F4::ZERO; N], [F4::ZERO; N], [F4::ZERO; N]);
    let mut logdet = LaneLogSum::default();
    let mut quad = F4::ZERO;
    let mut gr = [F4::ZERO; 2];
    let mut he = [F4::ZERO; 3];
    // per-block work space: every entry a block reads is written in that block first
    let (mut l, mut li, mut p, mut g, mut m) = (zero, zero, zero, zero, [zero; 2]);
    let (mut y, mut dv, mut dd, mut u) = ([[F4::ZERO; N]; 2], [[F4::ZERO; N]; 2], [[F4::ZERO; N]; 2], [F4::ZERO; N]);
    for block in steps::<N>(z).chunks(LANES) {
        gather(&mut rec, block, &mut zl, &mut q, Some(&mut dq));
        if !cholesky(&q, &mut l, &mut inv) {
            return None;
        }
        logdet.add(det_and_x(&l, &q, &zl, &mut x, &mut inv_q));
        // Li = L^-1 (lower triangle)
        for j in 0..N {
            li[j][j] = inv[j];
            for i in j + 1..N {
                let mut s = F4::ZERO;
                for k in j..i {
                    s += l[i][k] * li[k][j];
                }
                li[i][j] = -s * inv[i];
            }
        }
        // P = Li' Li (upper triangle, mirrored)
        for i in 0..N {
            for j in i..N {
                let mut s = F4::ZERO;
                for k in j..N {
                    s += li[k][i] * li[k][j];
                }
                p[i][j] = s;
                p[j][i] = s;
            }
        }
        let mut v = [F4::ZERO; N];
        for i in 0..N {
            let mut s = F4::ZERO;
            for j in 0..N {
                s += p[i][j] * x[j];
            }
            v[i] = s;
            quad += x[i] * s;
        }
        // G = P - v v' + diag((v_i x_i - 1)/q_ii), lower triangle
        for i in 0..N {
            for j in 0..=i {
                g[i][j] = p[i][j] - v[i] * v[j];
            }
            g[i][i] += (v[i] * x[i] - 1.0) * inv_q[i];
        }
        let [dqa, dqb, d2ab, d2bb] = &dq;
        let gt = [sym_dot(&g, dqa), sym_dot(&g, dqb)];
        gr[0] += gt[0];
        gr[1] += gt[1];
        if let Some(s) = scores.as_mut() {
            for lane in 0..block.len() {
                s.push(-0.5 * gt[0].0[lane]);
                s.push(-0.5 * gt[1].0[lane]);
            }
        }
        // pieces of dG_k: M_k = Li dQ_k Li' (so tr(P dQb P dQa) = <M_a, M_b>),
        // y_k = dQ_k v, dv_k = P dx_k - P y_k, and the derivative of the diagonal term
        for (k, d) in [dqa, dqb].into_iter().enumerate() {
            congruence(d, &l, &inv, &mut m[k]);
            for i in 0..N {
                let mut s = F4::ZERO;
                for j in 0..N {
                    s += sym(d, i, j) * v[j];
                }
                y[k][i] = s;
                // P dx - P y = P (dx - y), dx_i = x_i dq_ii / (2 q_ii)
                u[i] = x[i] * d[i][i] * inv_q[i] * 0.5;
            }
            let w: [F4; N] = std::array::from_fn(|j| u[j] - y[k][j]);
            for i in 0..N {
                let mut s = F4::ZERO;
                for j in 0..N {
                    s += p[i][j] * w[j];
                }
                dv[k][i] = s;
            }
            for i in 0..N {
                let iq = inv_q[i];
                dd[k][i] = (dv[k][i] * x[i] + v[i] * u[i] - (v[i] * x[i] - 1.0) * d[i][i] * iq) * iq;
            }
        }
        // <dG_kb, dQ_ka> = -tr(P dQb P dQa) - 2 v' dQa dv_b + sum_i dd_b,i dQa_ii
        let cross = |ka: usize, kb: usize| -> F4 {
            let mut vq = F4::ZERO;
            let mut diag = F4::ZERO;
            let da = if ka == 0 { dqa } else { dqb };
            for i in 0..N {
                vq += y[ka][i] * dv[kb][i];
                diag += dd[kb][i] * da[i][i];
            }
            -sym_dot(&m[ka], &m[kb]) - vq * 2.0 + diag
        };
        he[0] += cross(0, 0);
        he[1] += cross(0, 1) + sym_dot(&g, d2ab);
        he[2] += cross(1, 1) + sym_dot(&g, d2bb);
    }
    Some((lane_sum(logdet.totals() + quad), gr.map(lane_sum), he.map(lane_sum)))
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
