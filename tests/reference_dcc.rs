//! DCC stage 2, its filter and forecast, and the Engle-Sheppard test against the reference
//! (`dcc_first_window`, `rolling_fusion.windows`, `engle_sheppard_first_window`,
//! `minvar_weights.H_*`).

mod common;

use common::*;
use gyrofuse::model::dcc::{self, DccFitOptions, DccSpec, QbarEstimator};
use gyrofuse::model::engle_sheppard::engle_sheppard;
use gyrofuse::model::garch::likelihood::backcast;
use gyrofuse::model::garch::{self, FitOptions, GarchParams, GarchSpec};
use nalgebra::DMatrix;

/// Conditional variances (T+1) and standardised residuals of `y` under the given
/// (mu, omega, alpha, beta), with arch's backcast from the demeaned data.
fn filter(y: &[f64], p: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let demeaned: Vec<f64> = y.iter().map(|v| v - mean).collect();
    let params = GarchParams::garch11(p[0], p[1], p[2], p[3]);
    let f = params.filter(&GarchSpec::default(), y, backcast(&demeaned)).unwrap();
    let z = f.standardized();
    (f.variance, z)
}

fn panel(cols: &[Vec<f64>]) -> DMatrix<f64> {
    DMatrix::from_fn(cols[0].len(), cols.len(), |t, j| cols[j][t])
}

/// Reference z for rows [start, start + 360) from per-gyro parameters.
fn reference_z(rates: &[Vec<f64>], start: usize, params: &[Vec<f64>]) -> (DMatrix<f64>, Vec<Vec<f64>>) {
    let mut zs = Vec::new();
    let mut hs = Vec::new();
    for (g, p) in params.iter().enumerate() {
        let (h, z) = filter(&rates[g][start..start + 360], p);
        zs.push(z);
        hs.push(h);
    }
    (panel(&zs), hs)
}

fn first_window_params(refj: &serde_json::Value) -> Vec<Vec<f64>> {
    refj["garch_first_window"]["gyros"].as_array().unwrap().iter().map(|g| f64s(&g["exact_mle"]["params"])).collect()
}

#[test]
fn first_window_dcc_matches_for_every_qbar_convention() {
    let rates = paper_rates();
    let refj = reference();
    let (z, _) = reference_z(&rates, 0, &first_window_params(&refj));
    let conv = &refj["dcc_first_window"]["by_qbar_convention"];
    for (name, est) in [
        ("cov_ddof1", QbarEstimator::CovDdof1),
        ("cov_ddof0", QbarEstimator::CovDdof0),
        ("zz_over_T", QbarEstimator::SecondMoment),
    ] {
        let r = &conv[name];
        let spec = DccSpec { qbar: est, ..DccSpec::default() };
        let fit = dcc::fit(&z, &spec, &DccFitOptions::default()).unwrap();
        let (a, b) = (r["a"].as_f64().unwrap(), r["b"].as_f64().unwrap());
        let ll = r["corr_loglik"].as_f64().unwrap();
        assert!((fit.params.a - a).abs() < 1e-6, "{name}: a {} vs {a}", fit.params.a);
        assert!((fit.params.b - b).abs() < 1e-6, "{name}: b {} vs {b}", fit.params.b);
        assert!(fit.loglik >= ll - 1e-8, "{name}: loglik {} vs {ll}", fit.loglik);
        assert!((fit.loglik_full - r["corr_loglik_full"].as_f64().unwrap()).abs() < 1e-6);
        assert!(fit.status.is_converged() && fit.b_identified);
        eprintln!(
            "{name}: a {:.9} b {:.9} loglik {:.9} (ref {ll:.9}), {} runs {} iterations",
            fit.params.a, fit.params.b, fit.loglik, fit.runs, fit.iterations
        );
    }
}

#[test]
fn every_rolling_window_dcc_reaches_the_reference_likelihood() {
    let rates = paper_rates();
    let refj = reference();
    let mut compared = 0;
    for w in refj["rolling_fusion"]["windows"].as_array().unwrap() {
        let k = w["k"].as_u64().unwrap() as usize;
        let (z, _) = reference_z(&rates, k - 360, &matrix(&w["garch_mu_omega_alpha_beta"]));
        let fit = dcc::fit(&z, &DccSpec::default(), &DccFitOptions::default()).unwrap();
        let ll = w["dcc_corr_loglik"].as_f64().unwrap();
        assert!(fit.loglik >= ll - 1e-7, "window k={k}: loglik {} < reference {ll}", fit.loglik);
        let (a, b) = (w["dcc_a"].as_f64().unwrap(), w["dcc_b"].as_f64().unwrap());
        if a >= 0.005 && (0.05..=0.99).contains(&b) && (fit.loglik - ll).abs() < 1e-6 {
            assert!(
                (fit.params.a - a).abs() < 1e-4 && (fit.params.b - b).abs() < 1e-3,
                "k={k}: ({}, {}) vs ({a}, {b})",
                fit.params.a,
                fit.params.b
            );
            compared += 1;
        }
        if fit.loglik > ll + 1e-6 {
            eprintln!("better DCC optimum at k={k}: {:+.3e}", fit.loglik - ll);
        }
    }
    eprintln!("{compared} identified windows compared parameter by parameter");
    assert!(compared > 50);
}

#[test]
fn filter_and_forecast_reproduce_the_reference_covariances() {
    let rates = paper_rates();
    let refj = reference();
    let (z, hs) = reference_z(&rates, 0, &first_window_params(&refj));
    let r = &refj["dcc_first_window"]["primary"];
    let params = dcc::DccParams { a: r["a"].as_f64().unwrap(), b: r["b"].as_f64().unwrap() };
    let qbar = dcc::estimate_qbar(&z, QbarEstimator::CovDdof1);
    let filtered = params.filter(&z, &qbar, Default::default()).unwrap();
    assert_eq!(filtered.len(), 361);
    for (key, t) in [("H_T_last_in_sample", 359usize), ("H_T+1_one_step_ahead", 360)] {
        let h_ref = matrix(&refj["minvar_weights"][key]["H"]);
        let h: Vec<f64> = hs.iter().map(|v| v[t]).collect();
        let cov = filtered.covariance(t, &h);
        for i in 0..6 {
            for j in 0..6 {
                assert!(rel(cov[(i, j)], h_ref[i][j]) < 1e-6, "{key} [{i},{j}]: {} vs {}", cov[(i, j)], h_ref[i][j]);
            }
        }
    }
}

#[test]
fn engle_sheppard_on_reference_and_own_residuals() {
    let rates = paper_rates();
    let refj = reference();
    let (z, _) = reference_z(&rates, 0, &first_window_params(&refj));
    // our own stage 1
    let own: Vec<Vec<f64>> = (0..6)
        .map(|g| {
            let fit = garch::fit(&rates[g][..360], &GarchSpec::default(), &FitOptions::default()).unwrap();
            let p = &fit.params;
            filter(&rates[g][..360], &[p.mu, p.omega, p.alpha[0], p.beta[0]]).1
        })
        .collect();
    let own = panel(&own);
    for lags in ["1", "5"] {
        let r = &refj["engle_sheppard_first_window"][lags];
        let l: usize = lags.parse().unwrap();
        let es = engle_sheppard(&z, l).unwrap();
        let stat = r["statistic"].as_f64().unwrap();
        assert!(rel(es.statistic, stat) < 1e-9, "lags {l}: {} vs {stat}", es.statistic);
        assert!(rel(es.p_value, r["pvalue"].as_f64().unwrap()) < 1e-9);
        assert_eq!(es.df, r["df"].as_u64().unwrap() as usize);
        assert_eq!(es.n_rows, r["n_regression_rows"].as_u64().unwrap() as usize);
        assert!(rel(es.sigma2, r["sigma2"].as_f64().unwrap()) < 1e-9);
        let es_own = engle_sheppard(&own, l).unwrap();
        assert!(rel(es_own.statistic, stat) < 1e-3, "own z, lags {l}: {} vs {stat}", es_own.statistic);
    }
}
