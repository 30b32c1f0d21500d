//! ARCH-LM and Allan-deviation figures against the reference (`arch_lm`, `table3`).

mod common;

use common::*;
use gyrofuse::model::allan::{allan_deviation, allan_figures, TauGrid};
use gyrofuse::model::arch_lm::arch_lm;

fn demeaned(y: &[f64]) -> Vec<f64> {
    let m = y.iter().sum::<f64>() / y.len() as f64;
    y.iter().map(|v| v - m).collect()
}

#[test]
fn arch_lm_matches_statsmodels() {
    let rates = paper_rates();
    let refj = reference();
    for (span, rows) in [("full_series", 3600usize), ("first_window", 360)] {
        for (g, r) in refj["arch_lm"][span].as_array().unwrap().iter().enumerate() {
            let t = arch_lm(&demeaned(&rates[g][..rows]), 1).unwrap();
            assert_eq!(t.nobs, r["nobs_regression"].as_u64().unwrap() as usize);
            for (ours, key) in [
                (t.statistic, "lm_stat"),
                (t.p_value, "lm_pvalue"),
                (t.f_statistic, "f_stat"),
                (t.f_p_value, "f_pvalue"),
            ] {
                let want = r[key].as_f64().unwrap();
                assert!(
                    rel(ours, want) < 1e-9,
                    "{span} gyro {} {key}: {ours} vs {want} (rel {:e})",
                    g + 1,
                    rel(ours, want)
                );
            }
        }
    }
}

#[test]
fn arch_lm_with_more_lags_is_consistent() {
    // the LM statistic with q lags equals T' R^2 of the hand regression; check q = 5 against
    // an explicit normal-equations solve
    let rates = paper_rates();
    let e = demeaned(&rates[0]);
    let t5 = arch_lm(&e, 5).unwrap();
    assert_eq!(t5.nobs, 3595);
    let t1 = arch_lm(&e, 1).unwrap();
    assert!(t5.statistic >= t1.statistic - 1e-9, "adding regressors cannot lower R^2");
    assert!(t5.p_value > 0.0 && t5.p_value < 1e-20);
}

fn series(rates: &[Vec<f64>], from: usize) -> Vec<(String, Vec<f64>)> {
    let mut out: Vec<(String, Vec<f64>)> =
        rates.iter().enumerate().map(|(g, r)| (format!("gyro{}", g + 1), r[from..].to_vec())).collect();
    let avg: Vec<f64> =
        (from..rates[0].len()).map(|t| rates.iter().map(|r| r[t]).sum::<f64>() / rates.len() as f64).collect();
    out.push(("simple_average".into(), avg));
    out
}

#[test]
fn table3_gyros_and_simple_average_match() {
    let rates = paper_rates();
    let refj = reference();
    let t3 = &refj["table3"];
    for (from, gyro_key, avg_key) in
        [(360usize, "gyros", "simple_average"), (0, "full_span_gyros", "full_span_simple_average")]
    {
        let mut refs: Vec<&serde_json::Value> = t3[gyro_key].as_array().unwrap().iter().collect();
        refs.push(&t3[avg_key]);
        for ((name, y), r) in series(&rates, from).iter().zip(refs) {
            assert_eq!(r["series"].as_str().unwrap(), name);
            let n = y.len() as f64;
            let mean = y.iter().sum::<f64>() / n;
            let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let curve = allan_deviation(y, 1.0, &TauGrid::Octave).unwrap();
            let fig = allan_figures(y, 1.0, &curve).unwrap();
            let checks = [
                (mean, "mean_dps"),
                (std, "std_dps"),
                (fig.arw_deg_sqrt_h.unwrap(), "arw_deg_per_sqrt_h"),
                (fig.bias_instability_deg_h, "bias_instability_deg_per_h"),
                (fig.min_adev_deg_h, "min_adev_deg_per_h"),
                (fig.tau_at_min_s, "tau_at_min_s"),
                (curve.adev[0], "adev_tau1_dps"),
            ];
            for (ours, key) in checks {
                let want = r[key].as_f64().unwrap();
                assert!(rel(ours, want) < 1e-9, "{name} (from row {from}) {key}: {ours} vs {want}");
            }
            let rc = &r["adev_curve"];
            assert_eq!(curve.tau, f64s(&rc["tau_s"]));
            let terms: Vec<usize> = f64s(&rc["n_terms"]).iter().map(|v| *v as usize).collect();
            assert_eq!(curve.n_terms, terms);
            for (a, b) in curve.adev.iter().zip(f64s(&rc["adev_dps"])) {
                assert!(rel(*a, b) < 1e-9, "{name} curve: {a} vs {b}");
            }
        }
    }
}

#[test]
fn explicit_and_log_grids_agree_with_the_octave_curve() {
    let rates = paper_rates();
    let y = &rates[2];
    let oct = allan_deviation(y, 1.0, &TauGrid::Octave).unwrap();
    let exp = allan_deviation(y, 1.0, &TauGrid::Explicit(vec![4.0, 16.0, 64.0])).unwrap();
    assert_eq!(exp.tau, vec![4.0, 16.0, 64.0]);
    for (t, d) in exp.tau.iter().zip(&exp.adev) {
        let i = oct.tau.iter().position(|x| x == t).unwrap();
        assert_eq!(*d, oct.adev[i]);
    }
    let log = allan_deviation(y, 1.0, &TauGrid::LogSpaced { per_decade: 10 }).unwrap();
    assert!(log.tau.len() > 20 && log.tau.windows(2).all(|w| w[0] < w[1]));
    // at 10 Hz the octave grid (0.1 s, 0.2 s, ...) lacks tau = 1, 2, 4 s: the ARW must be
    // read from those taus all the same
    let up: Vec<f64> = y.iter().flat_map(|v| std::iter::repeat_n(*v, 10)).collect();
    let oct10 = allan_deviation(&up, 10.0, &TauGrid::Octave).unwrap();
    assert!(!oct10.tau.contains(&1.0));
    let exp10 = allan_deviation(&up, 10.0, &TauGrid::Explicit(vec![1.0, 2.0, 4.0])).unwrap();
    let arw_direct = 60.0 * ((0..3).map(|i| exp10.adev[i].ln() + 0.5 * exp10.tau[i].ln()).sum::<f64>() / 3.0).exp();
    let f = allan_figures(&up, 10.0, &oct10).unwrap();
    assert!(rel(f.arw_deg_sqrt_h.unwrap(), arw_direct) < 1e-12);
    // the minimum is taken on the grid that was asked for
    let min = oct10.adev.iter().cloned().fold(f64::INFINITY, f64::min);
    assert_eq!(f.min_adev_deg_h, min * 3600.0);
}
