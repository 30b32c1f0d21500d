//! Degenerate input never panics: typed errors for what cannot be estimated, reported
//! statuses for what can but is awkward.

mod common;

use common::simulate;
use gyrofuse::model::allan::{allan_deviation, TauGrid};
use gyrofuse::model::arch_lm::arch_lm;
use gyrofuse::model::dcc::{self, DccFitOptions, DccSpec};
use gyrofuse::model::engle_sheppard::engle_sheppard;
use gyrofuse::model::garch::{self, FitOptions, GarchParams, GarchSpec, Start};
use gyrofuse::model::mean::MeanModel;
use gyrofuse::model::ModelError;
use nalgebra::DMatrix;

fn sample(seed: u64, t: usize) -> Vec<f64> {
    let mut rng = simulate::rng(seed);
    simulate::garch11(&mut rng, t, 0.01, 1e-4, 0.1, 0.8)
}

#[test]
fn constant_series_is_a_typed_error_everywhere() {
    let y = vec![2.5; 400];
    assert!(matches!(
        garch::fit(&y, &GarchSpec::default(), &FitOptions::default()),
        Err(ModelError::ConstantSeries { .. })
    ));
    assert!(matches!(arch_lm(&y, 1), Err(ModelError::ConstantSeries { .. })));
    // the Allan deviation of a constant is zero, not an error
    let c = allan_deviation(&y, 1.0, &TauGrid::Octave).unwrap();
    assert!(c.adev.iter().all(|d| *d == 0.0));
    // rounding noise on a constant is still a constant
    let y: Vec<f64> = (0..400).map(|i| 2.5 + if i % 2 == 0 { 1e-15 } else { 0.0 }).collect();
    assert!(matches!(
        garch::fit(&y, &GarchSpec::default(), &FitOptions::default()),
        Err(ModelError::ConstantSeries { .. })
    ));
}

#[test]
fn scaling_the_data_scales_the_estimates() {
    let y = sample(3, 600);
    let base = garch::fit(&y, &GarchSpec::default(), &FitOptions::default()).unwrap();
    for s in [1e-8, 1e8] {
        let ys: Vec<f64> = y.iter().map(|v| v * s).collect();
        let fit = garch::fit(&ys, &GarchSpec::default(), &FitOptions::default()).unwrap();
        let (p, q) = (&fit.params, &base.params);
        assert!((p.mu / s - q.mu).abs() < 1e-9 * q.mu.abs().max(1e-6), "mu at scale {s}");
        assert!((p.omega / (s * s) / q.omega - 1.0).abs() < 1e-7, "omega at scale {s}");
        assert!((p.alpha[0] - q.alpha[0]).abs() < 1e-7 && (p.beta[0] - q.beta[0]).abs() < 1e-7);
        let ll_shift = fit.loglik - (base.loglik - y.len() as f64 * s.ln());
        assert!(ll_shift.abs() < 1e-6, "loglik at scale {s}: {ll_shift}");
        let se = fit.std_err_robust.unwrap();
        assert!((se.omega / (s * s) / base.std_err_robust.as_ref().unwrap().omega - 1.0).abs() < 1e-5);
    }
}

#[test]
fn stuck_gyro_is_refused_by_dcc_and_reported_by_column() {
    let t = 400;
    let cols: Vec<Vec<f64>> = (0..3).map(|k| sample(10 + k, t)).collect();
    let mut z = DMatrix::from_fn(t, 3, |r, c| cols[c][r] * 30.0);
    for r in 0..t {
        z[(r, 1)] = 0.7; // stuck
    }
    assert!(matches!(
        dcc::fit(&z, &DccSpec::default(), &DccFitOptions::default()),
        Err(ModelError::ConstantSeries { series: 1, .. })
    ));
    assert!(matches!(engle_sheppard(&z, 1), Err(ModelError::ConstantSeries { series: 1, .. })));
    // two identical gyros: Qbar is singular
    let z = DMatrix::from_fn(t, 2, |r, _| cols[0][r] * 30.0);
    assert!(matches!(
        dcc::fit(&z, &DccSpec::default(), &DccFitOptions::default()),
        Err(ModelError::NotPositiveDefinite(_))
    ));
}

#[test]
fn near_integrated_garch_fits_without_panic() {
    let mut rng = simulate::rng(99);
    // alpha + beta = 0.9999
    let y = simulate::garch11(&mut rng, 1500, 0.0, 1e-7, 0.05, 0.9499);
    let fit = garch::fit(&y, &GarchSpec::default(), &FitOptions::default()).unwrap();
    assert!(fit.loglik.is_finite());
    assert!(fit.params.persistence() <= garch::MAX_PERSISTENCE + 1e-15);
    // warm start exactly on the stationarity boundary
    let warm = GarchParams::garch11(0.0, 1e-7, 0.5, 0.5);
    let fit2 = garch::fit(&y, &GarchSpec::default(), &FitOptions { start: Start::Warm(warm), ..FitOptions::default() })
        .unwrap();
    assert!(fit2.loglik.is_finite() && fit2.params.persistence() <= garch::MAX_PERSISTENCE + 1e-15);
}

#[test]
fn non_finite_and_short_input_are_typed_errors() {
    let mut y = sample(4, 300);
    y[17] = f64::NAN;
    assert!(matches!(
        garch::fit(&y, &GarchSpec::default(), &FitOptions::default()),
        Err(ModelError::NonFinite { index: 17, .. })
    ));
    assert!(matches!(arch_lm(&y, 1), Err(ModelError::NonFinite { index: 17, .. })));
    assert!(matches!(allan_deviation(&y, 1.0, &TauGrid::Octave), Err(ModelError::NonFinite { index: 17, .. })));
    y[17] = f64::INFINITY;
    assert!(matches!(garch::fit(&y, &GarchSpec::default(), &FitOptions::default()), Err(ModelError::NonFinite { .. })));
    let short = sample(5, 10);
    assert!(matches!(
        garch::fit(&short, &GarchSpec::default(), &FitOptions::default()),
        Err(ModelError::TooFewSamples { .. })
    ));
    assert!(matches!(arch_lm(&short[..3], 1), Err(ModelError::TooFewSamples { .. })));
    let z = DMatrix::from_fn(5, 2, |r, c| (r + c) as f64);
    assert!(matches!(
        dcc::fit(&z, &DccSpec::default(), &DccFitOptions::default()),
        Err(ModelError::TooFewSamples { .. })
    ));
}

#[test]
fn an_iteration_limit_is_a_status_not_a_failure() {
    let y = sample(6, 500);
    let fit =
        garch::fit(&y, &GarchSpec::default(), &FitOptions { max_iterations: 1, ..FitOptions::default() }).unwrap();
    assert!(!fit.status.is_converged());
    assert_eq!(fit.status.name(), "max_iterations");
}

#[test]
fn other_mean_models_and_orders_fit() {
    let y = sample(7, 800);
    for mean in [MeanModel::Zero, MeanModel::RandomWalk] {
        let fit = garch::fit(&y, &GarchSpec::garch11(mean), &FitOptions::default()).unwrap();
        assert!(fit.status.is_converged(), "{mean:?}: {:?}", fit.status);
        assert_eq!(fit.params.mu, 0.0);
        let expected_obs = if mean == MeanModel::RandomWalk { 799 } else { 800 };
        assert_eq!(fit.n_obs, expected_obs);
    }
    // GARCH(2,2): never worse than the nested GARCH(1,1)
    let g11 = garch::fit(&y, &GarchSpec::default(), &FitOptions::default()).unwrap();
    let g22 = garch::fit(&y, &GarchSpec { q: 2, p: 2, ..GarchSpec::default() }, &FitOptions::default()).unwrap();
    assert!(g22.loglik >= g11.loglik - 1e-6, "{} < {}", g22.loglik, g11.loglik);
    // filtering carries the window's model forward: h over [0, T + 30) starts like the fit
    let f = g11.params.filter(&g11.spec, &y, g11.backcast).unwrap();
    let inner = g11.conditional_variance(&y[..500]).unwrap();
    assert_eq!(&f.variance[..500], &inner[..500]);
    let ahead = g11.params.forecast(&f, 3);
    assert_eq!(ahead[0], f.one_step_forecast());
    let p = &g11.params;
    assert!((ahead[1] - (p.omega + (p.alpha[0] + p.beta[0]) * ahead[0])).abs() < 1e-18);
}
