//! GARCH(1,1) against the reference optimum (`garch_first_window` and every rolling
//! window of `rolling_fusion`), with the tolerances of `../shared/reference/README.md`.

mod common;

use common::*;
use gyrofuse::model::garch::{self, FitOptions, GarchSpec};

#[test]
fn first_window_matches_the_exact_mle() {
    let rates = paper_rates();
    let refj = reference();
    let spec = GarchSpec::default();
    for g in refj["garch_first_window"]["gyros"].as_array().unwrap() {
        let i = g["gyro"].as_u64().unwrap() as usize - 1;
        let exact = &g["exact_mle"];
        let rp = f64s(&exact["params"]);
        let fit = garch::fit(&rates[i][..360], &spec, &FitOptions::default()).unwrap();
        let p = &fit.params;
        let ll_ref = exact["loglik"].as_f64().unwrap();
        assert!(fit.loglik >= ll_ref - 1e-5, "gyro {}: loglik {} < reference {}", i + 1, fit.loglik, ll_ref);
        assert!(fit.status.is_converged(), "gyro {}: {:?}", i + 1, fit.status);
        // every first-window fit is interior, so the parameters are compared too
        assert!((p.mu - rp[0]).abs() < 1e-5, "mu {} vs {}", p.mu, rp[0]);
        assert!(rel(p.omega, rp[1]) < 5e-3, "omega {} vs {}", p.omega, rp[1]);
        assert!((p.alpha[0] - rp[2]).abs() < 1e-3, "alpha {} vs {}", p.alpha[0], rp[2]);
        assert!((p.beta[0] - rp[3]).abs() < 5e-3, "beta {} vs {}", p.beta[0], rp[3]);
        let ser = fit.std_err_robust.as_ref().unwrap();
        let sec = fit.std_err_classic.as_ref().unwrap();
        let rr = f64s(&exact["std_err_robust"]);
        let rc = f64s(&exact["std_err_classic"]);
        let ours_r = [ser.mu, ser.omega, ser.alpha[0], ser.beta[0]];
        let ours_c = [sec.mu, sec.omega, sec.alpha[0], sec.beta[0]];
        for k in 0..4 {
            assert!(rel(ours_r[k], rr[k]) < 0.02, "gyro {} robust se {k}: {} vs {}", i + 1, ours_r[k], rr[k]);
            assert!(rel(ours_c[k], rc[k]) < 0.02, "gyro {} classic se {k}: {} vs {}", i + 1, ours_c[k], rc[k]);
        }
        eprintln!(
            "gyro {}: loglik {:.6} (reference {:.6}, diff {:+.2e}), {} runs, {} iterations",
            i + 1,
            fit.loglik,
            ll_ref,
            fit.loglik - ll_ref,
            fit.runs,
            fit.iterations
        );
    }
}

#[test]
fn every_rolling_window_reaches_the_reference_likelihood() {
    let rates = paper_rates();
    let refj = reference();
    let spec = GarchSpec::default();
    let opts = FitOptions { std_errors: false, ..FitOptions::default() };
    let (mut better, mut worst_gap, mut fits) = (0, f64::INFINITY, 0);
    for w in refj["rolling_fusion"]["windows"].as_array().unwrap() {
        let k = w["k"].as_u64().unwrap() as usize;
        let lls = f64s(&w["garch_loglik"]);
        let params = matrix(&w["garch_mu_omega_alpha_beta"]);
        for g in 0..6 {
            let fit = garch::fit(&rates[g][k - 360..k], &spec, &opts).unwrap();
            let gap = fit.loglik - lls[g];
            assert!(
                gap >= -1e-5,
                "window k={k} gyro {}: loglik {} < reference {} ({gap:e})",
                g + 1,
                fit.loglik,
                lls[g]
            );
            if gap > 1e-6 {
                better += 1;
                eprintln!(
                    "better optimum: window k={k} gyro {}: {:+.3e} (ours {:?} vs reference {:?})",
                    g + 1,
                    gap,
                    fit.params,
                    params[g]
                );
            }
            let rp = &params[g];
            let interior = rp[2] >= 1e-3 && rp[3] >= 1e-3 && rp[2] + rp[3] <= 0.9999;
            if interior && gap.abs() < 1e-6 {
                assert!((fit.params.mu - rp[0]).abs() < 1e-5);
                assert!(rel(fit.params.omega, rp[1]) < 5e-3, "k={k} g={g} omega {} vs {}", fit.params.omega, rp[1]);
                assert!((fit.params.alpha[0] - rp[2]).abs() < 1e-3);
                assert!((fit.params.beta[0] - rp[3]).abs() < 5e-3);
            }
            worst_gap = worst_gap.min(gap);
            fits += 1;
        }
    }
    eprintln!("{fits} rolling fits: worst gap {worst_gap:+.3e}, {better} better optima than the reference");
    assert_eq!(fits, 648);
}
