//! Seeded simulators of GARCH and DCC data for the recovery tests.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// GARCH(1,1) with constant mean, started from the unconditional variance, 500 burn-in.
pub fn garch11(rng: &mut ChaCha8Rng, t: usize, mu: f64, omega: f64, alpha: f64, beta: f64) -> Vec<f64> {
    let mut h = omega / (1.0 - alpha - beta);
    let mut out = Vec::with_capacity(t);
    for k in 0..t + 500 {
        let e = h.sqrt() * normal(rng);
        if k >= 500 {
            out.push(mu + e);
        }
        h = omega + alpha * e * e + beta * h;
    }
    out
}

/// n-variate DCC(1,1) with GARCH(1,1) margins: returns one Vec per series.
pub fn dcc(
    rng: &mut ChaCha8Rng,
    t: usize,
    a: f64,
    b: f64,
    qbar: &[f64],
    garch: &[(f64, f64, f64, f64)],
) -> Vec<Vec<f64>> {
    let n = garch.len();
    let mut q = qbar.to_vec();
    let mut h: Vec<f64> = garch.iter().map(|g| g.1 / (1.0 - g.2 - g.3)).collect();
    let mut out: Vec<Vec<f64>> = (0..n).map(|_| Vec::with_capacity(t)).collect();
    let burn = 500;
    let mut r = vec![0.0; n * n];
    for k in 0..t + burn {
        for i in 0..n {
            for j in 0..n {
                r[i * n + j] = q[i * n + j] / (q[i * n + i] * q[j * n + j]).sqrt();
            }
        }
        let l = cholesky(&r, n);
        let e: Vec<f64> = (0..n).map(|_| normal(rng)).collect();
        let z: Vec<f64> = (0..n).map(|i| (0..=i).map(|j| l[i * n + j] * e[j]).sum()).collect();
        for i in 0..n {
            let (mu, omega, alpha, beta) = garch[i];
            let eps = h[i].sqrt() * z[i];
            if k >= burn {
                out[i].push(mu + eps);
            }
            h[i] = omega + alpha * eps * eps + beta * h[i];
        }
        for i in 0..n {
            for j in 0..n {
                let k2 = i * n + j;
                q[k2] = (1.0 - a - b) * qbar[k2] + a * z[i] * z[j] + b * q[k2];
            }
        }
    }
    out
}

fn cholesky(a: &[f64], n: usize) -> Vec<f64> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = a[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            l[i * n + j] = if i == j { s.sqrt() } else { s / l[j * n + j] };
        }
    }
    l
}

pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

pub fn std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}
