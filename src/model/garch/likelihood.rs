//! The Gaussian GARCH(p, q) log-likelihood with exact first and second derivatives.
//!
//! Parameter layout (`theta`): `[mu]` (constant mean only), `omega`, `alpha_1..alpha_q`,
//! `beta_1..beta_p`. The pre-sample squared residuals and variances are the fixed backcast
//! (Python `arch`'s convention), so their derivatives are zero. The derivatives follow from
//! differentiating the variance recursion, which is again a linear recursion:
//!
//! ```text
//! D_t = c_t + sum_j beta_j D_{t-j}                         (D = dh/dtheta)
//! S_t = C_t + sum_j [beta_j S_{t-j} + e_bj D_{t-j}' + D_{t-j} e_bj']  (S = d2h/dtheta2)
//! ```
//!
//! with `c_t` and `C_t` the direct terms. Exact Hessians let Newton's method converge in a
//! handful of iterations, which is what makes a warm-started fit take microseconds.

use crate::model::lanes::{avx2_dispatch, LaneLogSum, F4, LANES};
use crate::model::optimize::{LaneObjective, Objective};

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// `arch`'s backcast: the 0.94-weighted mean of the first (up to 75) squared residuals.
pub fn backcast(resid: &[f64]) -> f64 {
    let n = resid.len().min(75);
    let mut w = 1.0;
    let (mut num, mut den) = (0.0, 0.0);
    for r in &resid[..n] {
        num += w * r * r;
        den += w;
        w *= 0.94;
    }
    num / den
}

/// The negative log-likelihood of one GARCH(p, q) series, as an [`Objective`].
pub(crate) struct GarchObjective<'a> {
    /// The series the variance model sees (standardised), before `mu` is removed.
    pub x: &'a [f64],
    /// Pre-sample value of both `eps^2` and `h`.
    pub backcast: f64,
    /// Whether `theta[0]` is a mean.
    pub has_mu: bool,
    /// ARCH order (number of alphas).
    pub q: usize,
    /// GARCH order (number of betas).
    pub p: usize,
    /// When set, per-observation scores of the log-likelihood (T x k, row-major) are stored
    /// here by `value_grad_hess`.
    pub scores: Option<Vec<f64>>,
}

impl<'a> GarchObjective<'a> {
    fn m0(&self) -> usize {
        self.has_mu as usize
    }

    /// Splits theta into (mu, omega, alphas, betas).
    fn split<'t>(&self, theta: &'t [f64]) -> (f64, f64, &'t [f64], &'t [f64]) {
        let m0 = self.m0();
        let mu = if self.has_mu { theta[0] } else { 0.0 };
        (mu, theta[m0], &theta[m0 + 1..m0 + 1 + self.q], &theta[m0 + 1 + self.q..])
    }

    /// Conditional variances h_0..h_T (T+1 values: the last is the one-step-ahead forecast).
    pub fn variances(&self, theta: &[f64]) -> Vec<f64> {
        let (mu, omega, alpha, beta) = self.split(theta);
        let t_len = self.x.len();
        let mut h = Vec::with_capacity(t_len + 1);
        for t in 0..=t_len {
            let mut ht = omega;
            for (i, a) in alpha.iter().enumerate() {
                let lag = i + 1;
                ht += a * if t >= lag { sq(self.x[t - lag] - mu) } else { self.backcast };
            }
            for (j, b) in beta.iter().enumerate() {
                let lag = j + 1;
                ht += b * if t >= lag { h[t - lag] } else { self.backcast };
            }
            h.push(ht);
        }
        h
    }
}

#[inline]
fn sq(v: f64) -> f64 {
    v * v
}

/// Lane `lane` of kernel results into a gradient and a full row-major Hessian; the value.
fn unpack<const N: usize>(
    lane: usize,
    f: &F4,
    g: &[F4; N],
    hs: &[[F4; N]; N],
    grad: &mut [f64],
    hess: &mut [f64],
) -> f64 {
    for a in 0..N {
        grad[a] = g[a].0[lane];
        for b in 0..N {
            hess[a * N + b] = if b >= a { hs[a][b].0[lane] } else { hs[b][a].0[lane] };
        }
    }
    f.0[lane]
}

impl Objective for GarchObjective<'_> {
    fn dim(&self) -> usize {
        self.m0() + 1 + self.q + self.p
    }

    fn value(&mut self, theta: &[f64]) -> f64 {
        if self.p == 1 && self.q == 1 {
            return values11(self.has_mu, &[self.x; LANES], F4::splat(self.backcast), &[theta]).0[0];
        }
        let (mu, _, _, _) = self.split(theta);
        let h = self.variances(theta);
        let mut ll = 0.0;
        for (t, &xt) in self.x.iter().enumerate() {
            if !(h[t] > 0.0) {
                return f64::INFINITY;
            }
            ll += h[t].ln() + sq(xt - mu) / h[t];
        }
        0.5 * (ll + self.x.len() as f64 * LN_2PI)
    }

    fn value_grad_hess(&mut self, theta: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64 {
        if self.p == 1 && self.q == 1 {
            let mut scores = self.scores.take();
            let mut f = [0.0];
            let one = [self.x; LANES];
            derivatives11(
                self.has_mu,
                &one,
                F4::splat(self.backcast),
                &[theta],
                scores.as_mut(),
                &mut f,
                &mut [grad],
                &mut [hess],
            );
            self.scores = scores;
            return f[0];
        }
        self.vgh_general(theta, grad, hess)
    }
}

/// The GARCH likelihoods of several series of one length (the gyros of a window), for
/// [`multi_start_lanes`](crate::model::optimize::multi_start_lanes): GARCH(1,1) evaluates
/// four points, of any of the series, in one pass; other orders one point at a time.
pub(crate) struct GarchPanel<'a> {
    /// One objective per series; all of one spec and, for GARCH(1,1), one length.
    pub objs: Vec<GarchObjective<'a>>,
}

impl LaneObjective for GarchPanel<'_> {
    fn dim(&self) -> usize {
        self.objs[0].dim()
    }

    fn values(&mut self, xs: &[(usize, &[f64])], out: &mut [f64]) {
        let o = &self.objs[0];
        if o.p == 1 && o.q == 1 {
            let (data, bc, points) = self.lanes(xs);
            out.copy_from_slice(&values11(o.has_mu, &data, bc, &points).0[..xs.len()]);
            return;
        }
        for (o, &(p, x)) in out.iter_mut().zip(xs) {
            *o = self.objs[p].value(x);
        }
    }

    fn values_grads_hessians(&mut self, xs: &[(usize, &[f64])], f: &mut [f64], g: &mut [Vec<f64>], h: &mut [Vec<f64>]) {
        let o = &self.objs[0];
        if o.p == 1 && o.q == 1 {
            let (data, bc, points) = self.lanes(xs);
            let mut g: Vec<&mut [f64]> = g.iter_mut().map(|v| v.as_mut_slice()).collect();
            let mut h: Vec<&mut [f64]> = h.iter_mut().map(|v| v.as_mut_slice()).collect();
            derivatives11(o.has_mu, &data, bc, &points, None, f, &mut g, &mut h);
            return;
        }
        for (i, &(p, x)) in xs.iter().enumerate() {
            f[i] = self.objs[p].value_grad_hess(x, &mut g[i], &mut h[i]);
        }
    }
}

/// GARCH(1,1) values at up to four points: lane `i` is `points[i]` on series `data[i]`
/// with backcast `bc[i]` (a mean when `has_mu`).
fn values11(has_mu: bool, data: &[&[f64]; LANES], bc: F4, points: &[&[f64]]) -> F4 {
    if has_mu {
        value11::<4>(data, bc, &gather(points))
    } else {
        value11::<3>(data, bc, &gather(points))
    }
}

/// GARCH(1,1) value, gradient and Hessian at up to four points (lanes as [`values11`])
/// into `f[i]`, `g[i]`, `h[i]`; the scores of lane 0 into `scores` when given.
#[allow(clippy::too_many_arguments)]
fn derivatives11(
    has_mu: bool,
    data: &[&[f64]; LANES],
    bc: F4,
    points: &[&[f64]],
    scores: Option<&mut Vec<f64>>,
    f: &mut [f64],
    g: &mut [&mut [f64]],
    h: &mut [&mut [f64]],
) {
    fn fill<const K: usize>(out: Derivatives<K>, f: &mut [f64], g: &mut [&mut [f64]], h: &mut [&mut [f64]]) {
        for i in 0..f.len() {
            f[i] = unpack(i, &out.0, &out.1, &out.2, g[i], h[i]);
        }
    }
    let n = points.len();
    if has_mu {
        fill(vgh11_kernel::<4>(data, bc, &gather(points), scores), &mut f[..n], g, h);
    } else {
        fill(vgh11_kernel::<3>(data, bc, &gather(points), scores), &mut f[..n], g, h);
    }
}

impl GarchPanel<'_> {
    /// Per lane: the series, its backcast and the point (the last repeated into lanes
    /// without a point).
    fn lanes<'s>(&'s self, xs: &[(usize, &'s [f64])]) -> ([&'s [f64]; LANES], F4, Vec<&'s [f64]>) {
        let last = xs.len() - 1;
        let data = std::array::from_fn(|i| self.objs[xs[i.min(last)].0].x);
        let bc = F4(std::array::from_fn(|i| self.objs[xs[i.min(last)].0].backcast));
        (data, bc, xs.iter().map(|x| x.1).collect())
    }
}

/// Lane `i` of entry `k` = `xs[i][k]`.
fn gather<const N: usize>(xs: &[&[f64]]) -> [F4; N] {
    std::array::from_fn(|k| F4::gather(xs, k))
}

avx2_dispatch! {
    /// GARCH(1,1) negative log-likelihood at four points (`theta`: `[mu], omega, alpha,
    /// beta` per lane, `N = 4` with a mean, 3 without); infinite where a variance is not
    /// positive.
    fn value11<const N> = value11_lanes(x: &[&[f64]; LANES], bc: F4, theta: &[F4; N]) -> F4
}

#[inline(always)]
fn value11_lanes<const N: usize>(x: &[&[f64]; LANES], bc: F4, theta: &[F4; N]) -> F4 {
    let len = x[0].len();
    let x: [&[f64]; LANES] = std::array::from_fn(|i| &x[i][..len]);
    let m0 = N - 3;
    let mu = if m0 == 1 { theta[0] } else { F4::ZERO };
    let (omega, alpha, beta) = (theta[m0], theta[m0 + 1], theta[m0 + 2]);
    let mut h = omega + (alpha + beta) * bc;
    let mut hmin = h;
    let mut quad = F4::ZERO;
    let mut logs = LaneLogSum::default();
    for t in 0..len {
        let r = F4(std::array::from_fn(|i| x[i][t])) - mu;
        let r2 = r * r;
        hmin = hmin.min(h);
        logs.add(h);
        quad += r2 / h;
        h = omega + alpha * r2 + beta * h;
    }
    let total = (logs.totals() + quad + len as f64 * LN_2PI) * 0.5;
    F4(std::array::from_fn(|i| if hmin.0[i] > 0.0 { total.0[i] } else { f64::INFINITY }))
}

/// Per lane: negative log-likelihood, gradient, Hessian (upper triangle).
type Derivatives<const N: usize> = (F4, [F4; N], [[F4; N]; N]);

avx2_dispatch! {
    /// GARCH(1,1) value, gradient and Hessian at four points (as [`value11`]); the scores
    /// of lane 0 into `scores` when given.
    fn vgh11_kernel<const N> = vgh11_lanes(
        x: &[&[f64]; LANES],
        bc: F4,
        theta: &[F4; N],
        scores: Option<&mut Vec<f64>>
    ) -> Derivatives<N>
}

/// The derivative recursions of the module docs for GARCH(1,1), lag loops unrolled, on
/// four points at once: the hot path of every rolling window.
#[inline(always)]
fn vgh11_lanes<const N: usize>(
    x: &[&[f64]; LANES],
    bc: F4,
    theta: &[F4; N],
    mut scores: Option<&mut Vec<f64>>,
) -> Derivatives<N> {
    let len = x[0].len();
    let x: [&[f64]; LANES] = std::array::from_fn(|i| &x[i][..len]);
    let m0 = N - 3;
    let has_mu = m0 == 1;
    let mu = if has_mu { theta[0] } else { F4::ZERO };
    let (omega, alpha, beta) = (theta[m0], theta[m0 + 1], theta[m0 + 2]);
    let (ia, ib) = (m0 + 1, m0 + 2);
    if let Some(sc) = scores.as_mut() {
        sc.clear();
        sc.resize(len * N, 0.0);
    }
    let zero = F4::ZERO;
    let mut g = [zero; N];
    let mut hs = [[zero; N]; N];
    let mut d = [zero; N];
    let mut sm = [[zero; N]; N];
    let mut h = zero;
    let mut hmin = F4::splat(f64::INFINITY);
    let mut e_prev = zero;
    let mut nll = zero;
    let mut logs = LaneLogSum::default();
    for t in 0..len {
        let mut dn = [zero; N];
        let mut sn = [[zero; N]; N];
        let hn;
        if t == 0 {
            hn = omega + (alpha + beta) * bc;
            dn[m0] = F4::ONE;
            dn[ia] = bc;
            dn[ib] = bc;
        } else {
            let e2 = e_prev * e_prev;
            hn = omega + alpha * e2 + beta * h;
            for a in 0..N {
                dn[a] = beta * d[a];
            }
            dn[m0] += F4::ONE;
            dn[ia] += e2;
            dn[ib] += h;
            for a in 0..N {
                for b in a..N {
                    sn[a][b] = beta * sm[a][b];
                }
            }
            for a in 0..=ib {
                sn[a][ib] += d[a];
            }
            sn[ib][ib] += d[ib];
            if has_mu {
                dn[0] += alpha * -2.0 * e_prev;
                sn[0][0] += alpha * 2.0;
                sn[0][ia] += e_prev * -2.0;
            }
        }
        h = hn;
        d = dn;
        sm = sn;
        hmin = hmin.min(h);
        let r = F4(std::array::from_fn(|i| x[i][t])) - mu;
        let r2 = r * r;
        let inv_h = F4::ONE / h;
        logs.add(h);
        nll += (r2 * inv_h + LN_2PI) * 0.5;
        let a1 = (F4::ONE - r2 * inv_h) * inv_h;
        let a2 = r2 * 2.0 * inv_h * inv_h * inv_h - inv_h * inv_h;
        let mut gt = [zero; N];
        for a in 0..N {
            gt[a] = a1 * 0.5 * d[a];
        }
        if has_mu {
            gt[0] -= r * inv_h;
        }
        for a in 0..N {
            g[a] += gt[a];
        }
        if let Some(sc) = scores.as_mut() {
            for a in 0..N {
                sc[t * N + a] = -gt[a].0[0];
            }
        }
        for a in 0..N {
            for b in a..N {
                hs[a][b] += (a1 * sm[a][b] + a2 * d[a] * d[b]) * 0.5;
            }
        }
        if has_mu {
            hs[0][0] += inv_h + r * 2.0 * inv_h * inv_h * d[0];
            for b in 1..N {
                hs[0][b] += r * inv_h * inv_h * d[b];
            }
        }
        e_prev = r;
    }
    let total = nll + logs.totals() * 0.5;
    let total = F4(std::array::from_fn(|i| if hmin.0[i] > 0.0 { total.0[i] } else { f64::INFINITY }));
    (total, g, hs)
}

impl GarchObjective<'_> {
    /// Any orders: ring buffers of the last `p` variances and their derivatives.
    fn vgh_general(&mut self, theta: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64 {
        let k = self.dim();
        let (mu, omega, alpha, beta) = self.split(theta);
        let (p, q, has_mu, bc) = (self.p, self.q, self.has_mu, self.backcast);
        let m0 = self.m0();
        let i_omega = m0;
        let i_alpha = m0 + 1;
        let i_beta = m0 + 1 + q;
        let t_len = self.x.len();
        // ring buffers of the last p values of h, D (k) and S (k x k)
        let mut h_hist = vec![0.0; p.max(1)];
        let mut d_hist = vec![0.0; p.max(1) * k];
        let mut s_hist = vec![0.0; p.max(1) * k * k];
        let mut d = vec![0.0; k];
        let mut s = vec![0.0; k * k];
        grad.iter_mut().for_each(|g| *g = 0.0);
        hess.iter_mut().for_each(|g| *g = 0.0);
        let mut scores = self.scores.take();
        if let Some(sc) = scores.as_mut() {
            sc.clear();
            sc.resize(t_len * k, 0.0);
        }
        let mut nll = 0.0;
        for t in 0..t_len {
            // direct terms
            let mut h = omega;
            d.iter_mut().for_each(|v| *v = 0.0);
            s.iter_mut().for_each(|v| *v = 0.0);
            d[i_omega] = 1.0;
            for i in 0..q {
                let lag = i + 1;
                if t >= lag {
                    let e = self.x[t - lag] - mu;
                    h += alpha[i] * e * e;
                    d[i_alpha + i] += e * e;
                    if has_mu {
                        d[0] += -2.0 * alpha[i] * e;
                        s[0] += 2.0 * alpha[i];
                        s[i_alpha + i] += -2.0 * e;
                        s[(i_alpha + i) * k] += -2.0 * e;
                    }
                } else {
                    h += alpha[i] * bc;
                    d[i_alpha + i] += bc;
                }
            }
            for j in 0..p {
                let lag = j + 1;
                let bj = beta[j];
                if t >= lag {
                    let slot = (t - lag) % p;
                    h += bj * h_hist[slot];
                    d[i_beta + j] += h_hist[slot];
                    let dl = &d_hist[slot * k..(slot + 1) * k];
                    let sl = &s_hist[slot * k * k..(slot + 1) * k * k];
                    for a in 0..k {
                        d[a] += bj * dl[a];
                    }
                    for a in 0..k * k {
                        s[a] += bj * sl[a];
                    }
                    for a in 0..k {
                        s[a * k + i_beta + j] += dl[a];
                        s[(i_beta + j) * k + a] += dl[a];
                    }
                } else {
                    h += bj * bc;
                    d[i_beta + j] += bc;
                }
            }
            if !(h > 0.0) {
                self.scores = scores;
                return f64::INFINITY;
            }
            let r = self.x[t] - mu;
            let r2 = r * r;
            let inv_h = 1.0 / h;
            nll += 0.5 * (LN_2PI + h.ln() + r2 * inv_h);
            // l_t derivatives (of the log-likelihood, negated below)
            let a1 = (1.0 - r2 * inv_h) * inv_h; // 1/h - r^2/h^2
            let a2 = 2.0 * r2 * inv_h * inv_h * inv_h - inv_h * inv_h; // 2r^2/h^3 - 1/h^2
                                                                       // gradient of nll_t = 1/2 [a1 D + 2 r dr / h], dr = -e_mu
            for a in 0..k {
                let mut ga = 0.5 * a1 * d[a];
                if has_mu && a == 0 {
                    ga += -r * inv_h;
                }
                grad[a] += ga;
                if let Some(sc) = scores.as_mut() {
                    sc[t * k + a] = -ga;
                }
            }
            // Hessian of nll_t = 1/2 [a1 S + a2 D D' + 2 dr dr'/h - 2 r/h^2 (dr D' + D dr')]
            for a in 0..k {
                for b in a..k {
                    let mut v = a1 * s[a * k + b] + a2 * d[a] * d[b];
                    if has_mu {
                        if a == 0 && b == 0 {
                            v += 2.0 * inv_h + 4.0 * r * inv_h * inv_h * d[0];
                        } else if a == 0 {
                            v += 2.0 * r * inv_h * inv_h * d[b];
                        }
                    }
                    hess[a * k + b] += 0.5 * v;
                }
            }
            if p > 0 {
                let slot = t % p;
                h_hist[slot] = h;
                d_hist[slot * k..(slot + 1) * k].copy_from_slice(&d);
                s_hist[slot * k * k..(slot + 1) * k * k].copy_from_slice(&s);
            }
        }
        for a in 0..k {
            for b in 0..a {
                hess[a * k + b] = hess[b * k + a];
            }
        }
        self.scores = scores;
        nll
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series() -> Vec<f64> {
        // a deterministic, heteroskedastic-looking sequence
        (0..200).map(|i| ((i as f64 * 0.7).sin() * (1.0 + 0.5 * (i as f64 * 0.05).cos())) + 0.1).collect()
    }

    fn check_derivatives(has_mu: bool, q: usize, p: usize, theta: &[f64]) {
        let x = series();
        let mut obj = GarchObjective { x: &x, backcast: backcast(&x), has_mu, q, p, scores: None };
        let k = obj.dim();
        let mut g = vec![0.0; k];
        let mut h = vec![0.0; k * k];
        let f = obj.value_grad_hess(theta, &mut g, &mut h);
        assert!((f - obj.value(theta)).abs() < 1e-9 * f.abs());
        for a in 0..k {
            let eps = 1e-6 * theta[a].abs().max(1e-3);
            let mut tp = theta.to_vec();
            let mut tm = theta.to_vec();
            tp[a] += eps;
            tm[a] -= eps;
            let fd = (obj.value(&tp) - obj.value(&tm)) / (2.0 * eps);
            assert!((fd - g[a]).abs() < 1e-5 * (1.0 + g[a].abs()), "grad {a}: {fd} vs {}", g[a]);
            let mut gp = vec![0.0; k];
            let mut gm = vec![0.0; k];
            let mut hh = vec![0.0; k * k];
            obj.value_grad_hess(&tp, &mut gp, &mut hh);
            obj.value_grad_hess(&tm, &mut gm, &mut hh);
            for b in 0..k {
                let fd = (gp[b] - gm[b]) / (2.0 * eps);
                assert!(
                    (fd - h[a * k + b]).abs() < 1e-4 * (1.0 + h[a * k + b].abs()),
                    "hess {a},{b}: {fd} vs {}",
                    h[a * k + b]
                );
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        check_derivatives(true, 1, 1, &[0.05, 0.1, 0.1, 0.8]);
        check_derivatives(false, 1, 1, &[0.1, 0.15, 0.7]);
        check_derivatives(true, 2, 1, &[0.05, 0.1, 0.05, 0.08, 0.7]);
        check_derivatives(true, 1, 2, &[-0.02, 0.1, 0.1, 0.5, 0.2]);
        check_derivatives(true, 2, 2, &[0.0, 0.1, 0.05, 0.05, 0.4, 0.3]);
    }

    #[test]
    fn unrolled_garch11_derivatives_equal_the_general_ones() {
        let x = series();
        for (has_mu, theta) in [(true, vec![0.05, 0.1, 0.1, 0.8]), (false, vec![0.1, 0.15, 0.7])] {
            let mut obj = GarchObjective { x: &x, backcast: backcast(&x), has_mu, q: 1, p: 1, scores: Some(vec![]) };
            let k = theta.len();
            let (mut g1, mut h1, mut g2, mut h2) = (vec![0.0; k], vec![0.0; k * k], vec![0.0; k], vec![0.0; k * k]);
            let f1 = obj.value_grad_hess(&theta, &mut g1, &mut h1);
            let s1 = obj.scores.clone().unwrap();
            let f2 = obj.vgh_general(&theta, &mut g2, &mut h2);
            let s2 = obj.scores.clone().unwrap();
            assert!((f1 - f2).abs() < 1e-12 * f1.abs());
            for (a, b) in g1.iter().zip(&g2).chain(h1.iter().zip(&h2)).chain(s1.iter().zip(&s2)) {
                assert!((a - b).abs() < 1e-10 * (1.0 + b.abs()), "{a} vs {b}");
            }
        }
    }

    #[test]
    fn general_and_fast_paths_agree() {
        let x = series();
        let mut obj = GarchObjective { x: &x, backcast: backcast(&x), has_mu: true, q: 1, p: 1, scores: None };
        let theta = [0.03, 0.2, 0.12, 0.75];
        let fast = obj.value(&theta);
        let h = obj.variances(&theta);
        let slow: f64 = x.iter().zip(&h).map(|(xt, ht)| 0.5 * (LN_2PI + ht.ln() + sq(xt - 0.03) / ht)).sum();
        assert!((fast - slow).abs() < 1e-10 * fast.abs());
    }
}
