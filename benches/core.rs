//! Benchmarks of the statistics core (`cargo bench --bench core`).
//!
//! Inputs are simulated with a fixed seed at the paper's scale: 6 gyros, windows of 360
//! samples at 1 Hz, rates of a few hundredths of a deg/s with GARCH noise and common-mode
//! correlation. Targets (issue 2): warm GARCH fit < 100 us, DCC stage 2 < 2 ms, fast weight
//! solve < 1 us, Allan deviation of 1e6 samples < 50 ms.

use divan::{black_box, Bencher};
use gyrofuse::fusion::weights::{solve_clarabel, ActiveSetSolver};
use gyrofuse::model::allan::{allan_deviation, TauGrid};
use gyrofuse::model::dcc::{self, DccFitOptions, DccSpec, DccStart};
use gyrofuse::model::garch::{self, FitOptions, GarchFit, GarchSpec, Start};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn main() {
    divan::main();
}

/// Six gyro-like series of `t` samples: GARCH(1,1) idiosyncratic noise plus a common mode.
fn array(t: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = |rng: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };
    let n = 6;
    let mut h = vec![1e-3f64; n];
    let mut hc = 3e-4f64;
    let mut out: Vec<Vec<f64>> = (0..n).map(|_| Vec::with_capacity(t)).collect();
    for _ in 0..t {
        let c = hc.sqrt() * g(&mut rng);
        hc = 3e-5 + 0.1 * c * c + 0.8 * hc;
        for i in 0..n {
            let e = h[i].sqrt() * g(&mut rng);
            h[i] = (1.0 + i as f64 * 0.1) * 1e-4 + 0.1 * e * e + 0.8 * h[i];
            out[i].push(0.01 * i as f64 + e + c);
        }
    }
    out
}

fn fit_window(y: &[f64], start: Start) -> GarchFit {
    garch::fit(y, &GarchSpec::default(), &FitOptions { start, std_errors: false, ..FitOptions::default() }).unwrap()
}

#[divan::bench]
fn garch_fit_cold_360(b: Bencher) {
    let y = array(390, 1).swap_remove(0);
    b.bench(|| fit_window(black_box(&y[..360]), Start::Cold));
}

#[divan::bench]
fn garch_fit_warm_360(b: Bencher) {
    // the next window of a rolling run, started from the previous window's estimate
    let y = array(390, 1).swap_remove(0);
    let prev = fit_window(&y[..360], Start::Cold).params;
    b.bench(|| fit_window(black_box(&y[30..390]), Start::Warm(prev.clone())));
}

#[divan::bench]
fn garch_fit_cold_with_std_errors_360(b: Bencher) {
    let y = array(360, 1).swap_remove(0);
    b.bench(|| garch::fit(black_box(&y), &GarchSpec::default(), &FitOptions::default()).unwrap());
}

fn standardized_panel(t: usize) -> DMatrix<f64> {
    let ys = array(t, 2);
    let zs: Vec<Vec<f64>> = ys
        .iter()
        .map(|y| {
            let f = fit_window(y, Start::Cold);
            f.params.filter(&f.spec, y, f.backcast).unwrap().standardized()
        })
        .collect();
    DMatrix::from_fn(t, 6, |r, c| zs[c][r])
}

#[divan::bench]
fn dcc_stage2_cold_6x360(b: Bencher) {
    let z = standardized_panel(360);
    let opts = DccFitOptions { std_errors: false, ..DccFitOptions::default() };
    b.bench(|| dcc::fit(black_box(&z), &DccSpec::default(), &opts).unwrap());
}

#[divan::bench]
fn dcc_stage2_cold_with_scores_6x360(b: Bencher) {
    let z = standardized_panel(360);
    b.bench(|| dcc::fit(black_box(&z), &DccSpec::default(), &DccFitOptions::default()).unwrap());
}

#[divan::bench]
fn dcc_stage2_warm_6x360(b: Bencher) {
    let z = standardized_panel(360);
    let prev = dcc::fit(&z, &DccSpec::default(), &DccFitOptions::default()).unwrap().params;
    let start = dcc::DccParams { a: prev.a * 1.1, b: prev.b * 0.98 };
    let opts = DccFitOptions { start: DccStart::Warm(start), std_errors: false, ..DccFitOptions::default() };
    b.bench(|| dcc::fit(black_box(&z), &DccSpec::default(), &opts).unwrap());
}

/// A realistic one-step-ahead covariance of six gyros.
fn gyro_cov() -> Vec<f64> {
    let sd = [0.031, 0.029, 0.030, 0.045, 0.033, 0.028];
    let mut h = vec![0.0; 36];
    for i in 0..6 {
        for j in 0..6 {
            let rho = if i == j { 1.0 } else { 0.25 + 0.02 * ((i + j) % 3) as f64 };
            h[i * 6 + j] = rho * sd[i] * sd[j];
        }
    }
    h
}

#[divan::bench]
fn weights_fast_6(b: Bencher) {
    let h = gyro_cov();
    let mut solver = ActiveSetSolver::new(6);
    let mut w = [0.0; 6];
    b.bench_local(|| {
        solver.solve(black_box(&h), &mut w).unwrap();
        black_box(w[0])
    });
}

#[divan::bench]
fn weights_fast_6_with_active_bounds(b: Bencher) {
    // a faulty, noisy gyro correlated with the others gets weight 0: the active set loops
    let mut h = gyro_cov();
    for j in 0..6 {
        h[3 * 6 + j] *= 3.0;
        h[j * 6 + 3] *= 3.0;
    }
    h[3 * 6 + 3] = 0.02;
    let mut solver = ActiveSetSolver::new(6);
    let mut w = [0.0; 6];
    b.bench_local(|| {
        solver.solve(black_box(&h), &mut w).unwrap();
        black_box(w[0])
    });
}

#[divan::bench]
fn weights_clarabel_6(b: Bencher) {
    let h = gyro_cov();
    let (lo, hi) = ([0.0; 6], [0.4; 6]);
    b.bench(|| solve_clarabel(black_box(&h), &lo, &hi).unwrap());
}

#[divan::bench(sample_count = 20)]
fn allan_octave_1e6(b: Bencher) {
    let y = array(1_000_000, 3).swap_remove(0);
    b.bench(|| allan_deviation(black_box(&y), 200.0, &TauGrid::Octave).unwrap());
}
