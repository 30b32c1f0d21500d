//! Parameter recovery on simulated data with known parameters, over many seeds: the
//! estimates centre on the truth and the standard errors match their spread.
//!
//! Figures measured when these tests were written (release build,
//! `cargo test --release --test recovery -- --nocapture` prints them again):
//! - GARCH(1,1), T = 2000, 200 seeds, truth (mu, omega, alpha, beta) = (0.01, 1e-4, 0.10, 0.80):
//!   means 1.0047e-2, 1.1006e-4, 0.1014, 0.7886 (the known small-sample bias of omega up and
//!   beta down); median robust SE / spread of the estimates: 1.02, 0.84, 1.02, 0.86.
//! - DCC(1,1), 3 series, T = 1500, 100 seeds, truth (a, b) = (0.05, 0.90): means 0.0510,
//!   0.8932; median two-step SE / spread 0.87 and 0.87 (stage-2-only: 0.85, 0.86).

mod common;

use common::simulate::{self, mean, std};
use gyrofuse::model::dcc::{self, DccFitOptions, DccSpec};
use gyrofuse::model::garch::{self, FitOptions, GarchSpec};
use nalgebra::DMatrix;

#[test]
fn garch11_estimates_centre_on_the_truth_and_std_errors_match_the_spread() {
    let truth = [0.01, 1e-4, 0.10, 0.80];
    let seeds = 200;
    let t = 2000;
    let mut est: Vec<Vec<f64>> = vec![Vec::new(); 4];
    let mut se_r: Vec<Vec<f64>> = vec![Vec::new(); 4];
    let mut se_c: Vec<Vec<f64>> = vec![Vec::new(); 4];
    for seed in 0..seeds {
        let mut rng = simulate::rng(1000 + seed);
        let y = simulate::garch11(&mut rng, t, truth[0], truth[1], truth[2], truth[3]);
        let fit = garch::fit(&y, &GarchSpec::default(), &FitOptions::default()).unwrap();
        assert!(fit.status.is_converged(), "seed {seed}: {:?}", fit.status);
        let p = &fit.params;
        let r = fit.std_err_robust.unwrap();
        let c = fit.std_err_classic.unwrap();
        for (k, (v, (sr, sc))) in [p.mu, p.omega, p.alpha[0], p.beta[0]]
            .into_iter()
            .zip([r.mu, r.omega, r.alpha[0], r.beta[0]].into_iter().zip([c.mu, c.omega, c.alpha[0], c.beta[0]]))
            .enumerate()
        {
            est[k].push(v);
            se_r[k].push(sr);
            se_c[k].push(sc);
        }
    }
    let names = ["mu", "omega", "alpha", "beta"];
    for k in 0..4 {
        // median SE is robust to the odd boundary fit
        let mut r = se_r[k].clone();
        r.sort_by(f64::total_cmp);
        let mut c = se_c[k].clone();
        c.sort_by(f64::total_cmp);
        let (m, s) = (mean(&est[k]), std(&est[k]));
        let (med_r, med_c) = (r[r.len() / 2], c[c.len() / 2]);
        eprintln!(
            "{:>5}: truth {:.4e} mean {:.4e} (bias {:+.2} sd/sqrt(n)) spread {:.3e} median robust se {:.3e} ({:.2}x) classic {:.3e} ({:.2}x)",
            names[k],
            truth[k],
            m,
            (m - truth[k]) / (s / (seeds as f64).sqrt()),
            s,
            med_r,
            med_r / s,
            med_c,
            med_c / s
        );
        // centred: the mean is within 4 standard errors of the mean plus a 3 % small-sample bias allowance
        assert!((m - truth[k]).abs() < 4.0 * s / (seeds as f64).sqrt() + 0.03 * truth[k].abs(), "{} biased", names[k]);
        assert!((0.75..1.33).contains(&(med_r / s)), "{}: robust se {med_r} vs spread {s}", names[k]);
        assert!((0.75..1.33).contains(&(med_c / s)), "{}: classic se {med_c} vs spread {s}", names[k]);
    }
}

#[test]
fn dcc_estimates_centre_on_the_truth_and_two_step_std_errors_match_the_spread() {
    let (a, b) = (0.05, 0.90);
    let qbar = [1.0, 0.4, 0.2, 0.4, 1.0, 0.3, 0.2, 0.3, 1.0];
    let margins = [(0.0, 1e-4, 0.08, 0.85), (0.01, 2e-4, 0.12, 0.75), (-0.01, 5e-5, 0.05, 0.90)];
    let seeds = 100;
    let t = 1500;
    let (mut ea, mut eb, mut sa, mut sb, mut sa2, mut sb2) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    for seed in 0..seeds {
        let mut rng = simulate::rng(5000 + seed);
        let ys = simulate::dcc(&mut rng, t, a, b, &qbar, &margins);
        let fits: Vec<_> =
            ys.iter().map(|y| garch::fit(y, &GarchSpec::default(), &FitOptions::default()).unwrap()).collect();
        let zs: Vec<Vec<f64>> = fits
            .iter()
            .zip(&ys)
            .map(|(f, y)| f.params.filter(&f.spec, y, f.backcast).unwrap().standardized())
            .collect();
        let z = DMatrix::from_fn(t, 3, |r, c| zs[c][r]);
        let fit = dcc::fit(&z, &DccSpec::default(), &DccFitOptions::default()).unwrap();
        let se = dcc::two_step_std_errors(&fits, &fit).unwrap();
        ea.push(fit.params.a);
        eb.push(fit.params.b);
        sa.push(se.a);
        sb.push(se.b);
        sa2.push(se.a_stage2_only);
        sb2.push(se.b_stage2_only);
    }
    let med = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        s[s.len() / 2]
    };
    for (name, truth, e, s, s2) in [("a", a, &ea, &sa, &sa2), ("b", b, &eb, &sb, &sb2)] {
        let (m, sd) = (mean(e), std(e));
        eprintln!(
            "{name}: truth {truth} mean {m:.4} spread {sd:.4} median two-step se {:.4} ({:.2}x), stage-2-only {:.4} ({:.2}x)",
            med(s),
            med(s) / sd,
            med(s2),
            med(s2) / sd
        );
        assert!((m - truth).abs() < 4.0 * sd / (seeds as f64).sqrt() + 0.01, "{name} biased: {m}");
        assert!((0.7..1.4).contains(&(med(s) / sd)), "{name}: two-step se {} vs spread {sd}", med(s));
    }
}
