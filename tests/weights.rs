//! Minimum-variance weights: the reference cases, 10,000 random covariance matrices (fast
//! active set against Clarabel, KKT conditions), and general bounds against brute force.

mod common;

use common::*;
use gyrofuse::fusion::weights::{fused_variance, solve_clarabel, ActiveSetSolver, WeightError};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn flat(h: &[Vec<f64>]) -> Vec<f64> {
    h.iter().flatten().copied().collect()
}

#[test]
fn reference_cases() {
    let refj = reference();
    for (name, case) in refj["minvar_weights"].as_object().unwrap() {
        let h = flat(&matrix(&case["H"]));
        let n = case["weights"].as_array().unwrap().len();
        let want = f64s(&case["weights"]);
        let mut w = vec![0.0; n];
        let sol = ActiveSetSolver::new(n).solve(&h, &mut w).unwrap();
        let cl = solve_clarabel(&h, &vec![0.0; n], &vec![1.0; n]).unwrap().weights;
        for i in 0..n {
            assert!((w[i] - want[i]).abs() < 1e-8, "{name}: fast w{i} {} vs {}", w[i], want[i]);
            assert!((cl[i] - want[i]).abs() < 1e-8, "{name}: clarabel w{i} {} vs {}", cl[i], want[i]);
        }
        assert!(rel(sol.variance, case["objective"].as_f64().unwrap()) < 1e-9, "{name}");
    }
}

/// Random covariance matrices of the kinds that are hard for a QP.
fn random_cov(rng: &mut ChaCha8Rng, kind: usize) -> (usize, Vec<f64>) {
    let n = if kind == 4 { 6 } else { rng.random_range(2..=8) };
    let scale = 10f64.powf(rng.random_range(-6.0..2.0));
    let gauss = |rng: &mut ChaCha8Rng| -> f64 { rng.sample(StandardNormal) };
    let q = {
        let a = DMatrix::from_fn(n, n, |_, _| gauss(rng));
        a.qr().q()
    };
    let eig: Vec<f64> = match kind {
        // well-conditioned
        0 => (0..n).map(|_| rng.random_range(0.2..2.0)).collect(),
        // ill-conditioned: log-uniform spectrum over six decades
        1 => (0..n).map(|_| 10f64.powf(rng.random_range(-6.0..0.0))).collect(),
        // near-singular: one eigenvalue at 1e-12 of the largest
        2 => (0..n).map(|i| if i == 0 { 1e-12 } else { rng.random_range(0.1..1.0) }).collect(),
        // gyro-like: equicorrelated with jitter (built below)
        _ => vec![],
    };
    let mut h = if kind <= 2 {
        let d = DMatrix::from_diagonal(&DVector::from_vec(eig));
        &q * d * q.transpose()
    } else {
        let rho = rng.random_range(-0.1..0.9);
        let sd: Vec<f64> = (0..n).map(|_| rng.random_range(0.02..0.1)).collect();
        let mut m = DMatrix::from_fn(n, n, |i, j| if i == j { sd[i] * sd[i] } else { rho * sd[i] * sd[j] });
        // jitter via a small random PSD term
        let e = DMatrix::from_fn(n, n, |_, _| gauss(rng) * 0.005);
        m += &e * e.transpose();
        m
    };
    h = (&h + h.transpose()) * 0.5 * scale;
    if kind == 4 {
        // a stuck gyro: zero variance, zero covariance
        let i = rng.random_range(0..n);
        for j in 0..n {
            h[(i, j)] = 0.0;
            h[(j, i)] = 0.0;
        }
    }
    (n, (0..n * n).map(|k| h[(k / n, k % n)]).collect())
}

fn check_kkt(h: &[f64], w: &[f64], tol: f64) {
    let n = w.len();
    let sum: f64 = w.iter().sum();
    assert!((sum - 1.0).abs() < 1e-12, "sum {sum}");
    assert!(w.iter().all(|v| (0.0..=1.0).contains(v) && v.is_finite()));
    let nu = fused_variance(h, w);
    let scale = (0..n).map(|i| h[i * n + i]).fold(0.0f64, f64::max);
    for i in 0..n {
        let hw: f64 = (0..n).map(|j| h[i * n + j] * w[j]).sum();
        if w[i] > 1e-9 {
            assert!((hw - nu).abs() <= tol * scale, "free gyro {i}: (Hw)_i {hw} vs w'Hw {nu}");
        } else {
            assert!(hw - nu >= -tol * scale, "bound gyro {i}: multiplier {}", hw - nu);
        }
    }
}

#[test]
fn fast_and_clarabel_agree_on_ten_thousand_matrices() {
    let mut rng = ChaCha8Rng::seed_from_u64(20261213);
    let mut worst = [0.0f64; 5];
    let mut counts = [0usize; 5];
    let mut polished = 0;
    let total = 10_000;
    for case in 0..total {
        let kind = case % 5;
        let (n, h) = random_cov(&mut rng, kind);
        let mut w = vec![0.0; n];
        ActiveSetSolver::new(n).solve(&h, &mut w).unwrap();
        check_kkt(&h, &w, 1e-9);
        let sol = solve_clarabel(&h, &vec![0.0; n], &vec![1.0; n]).unwrap();
        polished += sol.polished as usize;
        let cl = sol.weights;
        let diff = w.iter().zip(&cl).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        worst[kind] = worst[kind].max(diff);
        counts[kind] += 1;
        assert!(diff < 1e-8, "case {case} (kind {kind}, n {n}): max |fast - clarabel| = {diff:e}\nH = {h:?}\nfast {w:?}\nclarabel {cl:?}");
    }
    eprintln!("max |fast - clarabel| by kind (well, ill, near-singular, gyro-like, zero-variance): {worst:?} over {counts:?}; {polished} of {total} polished");
}

#[test]
fn zero_variance_gyro_takes_all_weight_and_nothing_is_nan() {
    let h = vec![0.0, 0.0, 0.0, 0.0, 1e-3, 2e-4, 0.0, 2e-4, 2e-3];
    let mut w = vec![0.0; 3];
    let sol = ActiveSetSolver::new(3).solve(&h, &mut w).unwrap();
    assert!((w[0] - 1.0).abs() < 1e-9 && sol.regularized);
    // all-zero covariance: equal weights, flagged
    let mut w = vec![0.0; 2];
    let sol = ActiveSetSolver::new(2).solve(&[0.0; 4], &mut w).unwrap();
    assert_eq!(w, vec![0.5, 0.5]);
    assert!(sol.regularized);
    // two identical gyros: any split is optimal; the result is still a valid weight vector
    let h = vec![1.0, 1.0, 1.0, 1.0];
    let mut w = vec![0.0; 2];
    ActiveSetSolver::new(2).solve(&h, &mut w).unwrap();
    assert!((w[0] + w[1] - 1.0).abs() < 1e-12 && w.iter().all(|v| (0.0..=1.0).contains(v)));
}

#[test]
fn non_finite_and_misshapen_input_are_typed_errors() {
    let mut w = vec![0.0; 2];
    let err = ActiveSetSolver::new(2).solve(&[1.0, f64::NAN, 0.0, 1.0], &mut w).unwrap_err();
    assert_eq!(err, WeightError::NonFinite { index: 1 });
    assert!(matches!(ActiveSetSolver::new(2).solve(&[1.0; 3], &mut w), Err(WeightError::Shape { .. })));
    assert!(matches!(
        solve_clarabel(&[1.0, 0.0, 0.0, 1.0], &[0.6, 0.6], &[1.0, 1.0]),
        Err(WeightError::Infeasible { .. })
    ));
}

/// Exact solution by enumerating every assignment (lower / upper / free) of the gyros.
fn brute_force(h: &[f64], lo: &[f64], hi: &[f64]) -> Vec<f64> {
    let n = lo.len();
    let hm = DMatrix::from_row_slice(n, n, h);
    let mut best = (f64::INFINITY, vec![]);
    for code in 0..3usize.pow(n as u32) {
        let mut state = vec![0; n];
        let mut c = code;
        for s in state.iter_mut() {
            *s = c % 3;
            c /= 3;
        }
        let free: Vec<usize> = (0..n).filter(|&i| state[i] == 2).collect();
        let mut w: Vec<f64> = (0..n).map(|i| if state[i] == 0 { lo[i] } else { hi[i] }).collect();
        let fixed_sum: f64 = (0..n).filter(|&i| state[i] != 2).map(|i| w[i]).sum();
        if free.is_empty() {
            if (fixed_sum - 1.0).abs() > 1e-12 {
                continue;
            }
        } else {
            // min over free: w_F' H_FF w_F + 2 w_F' H_FB w_B  s.t. 1'w_F = 1 - fixed_sum
            let m = free.len();
            let mut k = DMatrix::zeros(m + 1, m + 1);
            let mut rhs = DVector::zeros(m + 1);
            for (a, &i) in free.iter().enumerate() {
                for (b, &j) in free.iter().enumerate() {
                    k[(a, b)] = 2.0 * hm[(i, j)];
                }
                k[(a, m)] = 1.0;
                k[(m, a)] = 1.0;
                rhs[a] = -2.0 * (0..n).filter(|&j| state[j] != 2).map(|j| hm[(i, j)] * w[j]).sum::<f64>();
            }
            rhs[m] = 1.0 - fixed_sum;
            let Some(sol) = k.lu().solve(&rhs) else { continue };
            for (a, &i) in free.iter().enumerate() {
                w[i] = sol[a];
            }
            if free.iter().any(|&i| w[i] < lo[i] - 1e-12 || w[i] > hi[i] + 1e-12) {
                continue;
            }
        }
        let v = fused_variance(h, &w);
        if v < best.0 {
            best = (v, w);
        }
    }
    best.1
}

#[test]
fn clarabel_handles_general_bounds_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for case in 0..300 {
        let (n, h) = random_cov(&mut rng, case % 4);
        let n = n.min(6);
        let h: Vec<f64> = (0..n * n).map(|k| h[(k / n) * (h.len() as f64).sqrt() as usize + k % n]).collect();
        let cap = rng.random_range((1.0 / n as f64 + 0.05)..0.9);
        let lo = vec![0.0; n];
        let hi = vec![cap; n];
        let cl = solve_clarabel(&h, &lo, &hi).unwrap().weights;
        let bf = brute_force(&h, &lo, &hi);
        let diff = cl.iter().zip(&bf).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(diff < 1e-7, "case {case}: clarabel {cl:?} vs brute force {bf:?}");
        assert!(cl.iter().all(|v| *v >= 0.0 && *v <= cap));
    }
}

/// The consensus error model's bound (docs/errors.md): residuals against any common
/// consensus have the covariance `Sigma + b1' + 1b'`; the identifying tilt makes the weights
/// independent of `b`, exact for `Sigma = D + c11'`, and in general their excess fused
/// variance is at most `2 (max a* - min a*)`, with `a*` the tilt of `Sigma` itself. Without
/// the tilt the excess is bounded only by the consensus' `2 (max b - min b)`, and reached.
#[test]
fn the_identifying_tilt_removes_the_consensus_bias_within_its_bound() {
    use gyrofuse::fusion::errors::identifying_tilt;
    use gyrofuse::fusion::weights::{objective, solve_clarabel_tilted};
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let mut worst_untilted = 0.0f64;
    for case in 0..2000 {
        let n = 3 + case % 6;
        // errors: independent variances, a common mode, and (in half the cases) arbitrary
        // correlations on top
        let d: Vec<f64> = (0..n).map(|_| 0.2 + rng.random::<f64>() * 3.0).collect();
        let c = rng.random::<f64>();
        let mut sigma = DMatrix::from_fn(n, n, |i, j| if i == j { d[i] } else { 0.0 } + c);
        if case % 2 == 1 {
            let l = DMatrix::from_fn(n, n, |_, _| 0.4 * rng.sample::<f64, _>(StandardNormal));
            sigma += &l * l.transpose();
        }
        let sigma_flat: Vec<f64> = sigma.transpose().iter().copied().collect();
        // a consensus delta = g'eps + nu, correlated with each gyro's own error as a median
        // is: b_i = Var(delta) / 2 - Cov(eps_i, delta)
        let g = DVector::from_fn(n, |_, _| rng.random::<f64>() * 2.0 / n as f64);
        let sg = &sigma * &g;
        let var_delta = g.dot(&sg) + 0.1 * rng.random::<f64>();
        let b: Vec<f64> = (0..n).map(|i| var_delta / 2.0 - sg[i]).collect();
        let resid: Vec<f64> = (0..n * n).map(|x| sigma_flat[x] + b[x / n] + b[x % n]).collect();
        let mut best = vec![0.0; n];
        ActiveSetSolver::new(n).solve(&sigma_flat, &mut best).unwrap();
        let optimum = fused_variance(&sigma_flat, &best);
        let mut tilt = vec![0.0; n];
        identifying_tilt(&resid, n, &mut tilt);
        let mut w = vec![0.0; n];
        ActiveSetSolver::new(n).solve_tilted(&resid, Some(&tilt), &mut w).unwrap();
        // Clarabel agrees on the tilted problem
        let cl = solve_clarabel_tilted(&resid, Some(&tilt), &vec![0.0; n], &vec![1.0; n]).unwrap();
        assert!(
            (objective(&resid, Some(&tilt), &cl.weights) - objective(&resid, Some(&tilt), &w)).abs() < 1e-9,
            "case {case}: the solvers disagree"
        );
        let excess = fused_variance(&sigma_flat, &w) - optimum;
        let mut own = vec![0.0; n];
        identifying_tilt(&sigma_flat, n, &mut own);
        let spread =
            |v: &[f64]| v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
        assert!(
            excess <= 2.0 * spread(&own) + 1e-9,
            "case {case}: excess {excess} over the bound {}",
            2.0 * spread(&own)
        );
        if case % 2 == 0 {
            // diagonal plus common mode: exact
            assert!(excess.abs() < 1e-9, "case {case}: excess {excess}");
            assert!(w.iter().zip(&best).all(|(a, b)| (a - b).abs() < 1e-6), "case {case}: {w:?} vs {best:?}");
        }
        // the residuals' covariance without the tilt
        let mut plain = vec![0.0; n];
        ActiveSetSolver::new(n).solve(&resid, &mut plain).unwrap();
        let plain_excess = fused_variance(&sigma_flat, &plain) - optimum;
        assert!(plain_excess <= 2.0 * spread(&b) + 1e-9, "case {case}");
        worst_untilted = worst_untilted.max(plain_excess / optimum);
    }
    // the bias the tilt removes is real: without it some weights are far from the optimum
    assert!(worst_untilted > 0.5, "untilted worst relative excess {worst_untilted}");
}
