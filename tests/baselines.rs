//! The baseline fusion methods, each against what it must be: the optimal linear
//! combination minimises the span variance, CCC keeps one correlation matrix per window
//! while DCC's moves, and the Kalman filters weight gyros by their measured noise.

mod common;

use common::simulate::{normal, rng};
use gyrofuse::fusion::baseline::{self, BaselineOptions};
use gyrofuse::fusion::method::Method;
use gyrofuse::fusion::rolling::{estimate_windows, fuse, pairs, Correlation, Mode, RollingOptions};
use gyrofuse::series::{ModelSeries, Segment};

fn series_of(rates: Vec<Vec<f64>>) -> ModelSeries {
    let n = rates[0].len();
    ModelSeries {
        gyros: (1..=rates.len()).map(|g| format!("gyro{g}")).collect(),
        rate_hz: 1.0,
        timestamps: (0..n as i64).map(|t| 1_433_145_600_000_000_000 + t * 1_000_000_000).collect(),
        rates: rates.into_iter().map(Into::into).collect(),
        segments: vec![Segment { start: 0, end: n }],
        temperatures: None,
    }
}

/// Four static gyros with white noise of different levels and fixed biases.
fn white_array(seed: u64, t: usize) -> (ModelSeries, [f64; 4]) {
    let sd = [0.01, 0.02, 0.04, 0.08];
    let bias = [0.01, -0.01, 0.005, 0.0];
    let mut r = rng(seed);
    let rates = (0..4).map(|g| (0..t).map(|_| bias[g] + sd[g] * normal(&mut r)).collect()).collect();
    (series_of(rates), sd)
}

fn std_after(y: &[f64], from: usize) -> f64 {
    let v = &y[from..];
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

#[test]
fn static_olc_weights_minimise_the_span_variance_and_stay_fixed() {
    let s = series_of(common::paper_rates());
    let params = baseline::parameters(&s, &BaselineOptions::default(), gyrofuse::fusion::errors::ErrorModel::Outputs);
    let w = params.olc_weights.clone().unwrap();
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    let span = params.span.unwrap();
    assert_eq!((span.start, span.end), (0, 360));
    let var = |w: &[f64]| {
        let y: Vec<f64> = (span.start..span.end).map(|t| (0..6).map(|g| w[g] * s.rates[g][t]).sum()).collect();
        std_after(&y, 0).powi(2)
    };
    let best = var(&w);
    // any other combination summing to one has a larger span variance
    let mut r = rng(7);
    for _ in 0..200 {
        let mut d: Vec<f64> = (0..6).map(|_| 0.05 * normal(&mut r)).collect();
        let m = d.iter().sum::<f64>() / 6.0;
        d.iter_mut().for_each(|v| *v -= m);
        let other: Vec<f64> = w.iter().zip(&d).map(|(a, b)| a + b).collect();
        assert!(var(&other) > best, "{} <= {best}", var(&other));
    }
    let run = baseline::run(Method::StaticOlc, &s, &params);
    let f = &run.fusion;
    for t in [0, 359] {
        assert_eq!(f.mode[t], Mode::Warmup);
    }
    for t in [360, 1000, 3599] {
        assert_eq!(f.mode[t], Mode::Model);
        let y: f64 = (0..6).map(|g| w[g] * s.rates[g][t]).sum();
        assert!((f.rate[t] - y).abs() < 1e-12);
        assert!((0..6).all(|g| (f.weights[g][t] - w[g]).abs() < 1e-15));
    }
}

#[test]
fn ccc_holds_one_correlation_per_window_while_dcc_moves() {
    let s = series_of(common::paper_rates());
    // the models' own correlations: those of the outputs (with consensus errors the
    // figures show the identified errors' covariance, whose correlations move with h)
    let opts = RollingOptions { errors: gyrofuse::fusion::errors::ErrorModel::Outputs, ..RollingOptions::default() };
    let est = estimate_windows(&s, &opts);
    let dcc = fuse(&s, &opts, &est);
    let ccc = fuse(&s, &RollingOptions { correlation: Correlation::Constant, ..opts.clone() }, &est);
    assert_eq!((dcc.method, ccc.method), (Method::Dcc, Method::Ccc));
    let (cd, cc) = (dcc.conditional.as_ref().unwrap(), ccc.conditional.as_ref().unwrap());
    let npairs = pairs(6).len();
    assert_eq!(cc.corr.len(), npairs);
    let buckets = &cc.buckets;
    assert_eq!(&cd.buckets, buckets);
    let (mut dcc_moves, mut blocks) = (0, 0);
    for k in (360..3600).step_by(30) {
        // the largest spread (max - min) of any pair's correlation over the buckets of the block
        let spread = |c: &[gyrofuse::decimate::Decimated]| {
            let mut worst = 0.0f64;
            for (b, r) in buckets.ranges().iter().enumerate() {
                let Some((a, e)) = *r else { continue };
                if a < k || e > k + 30 {
                    continue;
                }
                for d in c {
                    let (lo, hi, _) = d.summary().nth(b).unwrap().expect("a modelled row");
                    // correlations are correlations
                    assert!(lo >= -1.0 && hi <= 1.0, "correlation out of [-1, 1] in block {k}");
                    worst = worst.max(hi - lo);
                }
            }
            worst
        };
        blocks += 1;
        assert!(spread(&cc.corr) < 1e-9, "CCC correlation moves within block {k}");
        dcc_moves += (spread(&cd.corr) > 1e-4) as usize;
    }
    assert!(dcc_moves > blocks / 2, "DCC correlations moved in only {dcc_moves} of {blocks} blocks");
    // same variances: the GARCH stage is shared
    assert!((0..6).all(|g| cd.sd[g] == cc.sd[g]));
    // the CCC windows carry no DCC estimates
    assert!(ccc.windows.iter().all(|w| w.dcc.is_none()) && dcc.windows.iter().all(|w| w.dcc.is_some()));
}

#[test]
fn kalman_filters_weight_the_quieter_gyros_and_read_the_noise_right() {
    let (s, sd) = white_array(11, 6000);
    let opts = BaselineOptions { calibration_span: 2000, ..BaselineOptions::default() };
    let params = baseline::parameters(&s, &opts, gyrofuse::fusion::errors::ErrorModel::Outputs);
    // white noise only: N = sd / sqrt(rate) (rate 1 Hz), within the Allan estimate's spread
    for (g, n) in params.gyros.iter().enumerate() {
        let rel = (n.noise_density_dps_sqrt_hz - sd[g]).abs() / sd[g];
        assert!(rel < 0.1, "gyro {g}: N {} vs {}", n.noise_density_dps_sqrt_hz, sd[g]);
    }
    let average = baseline::run(Method::Average, &s, &params).fusion;
    for method in [Method::KalmanRw, Method::KalmanMarkov] {
        let f = baseline::run(method, &s, &params).fusion;
        assert_eq!(f.method, method);
        assert_eq!(f.mode[1999], Mode::Warmup);
        assert_eq!(f.mode[2000], Mode::Model);
        // the gain follows 1 / N^2: descending weights, summing to one
        let w: Vec<f64> = (0..4).map(|g| f.weights[g][3000]).collect();
        assert!(w.windows(2).all(|p| p[0] > p[1]), "{method}: {w:?}");
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let inv: Vec<f64> = sd.iter().map(|s| 1.0 / (s * s)).collect();
        let total: f64 = inv.iter().sum();
        assert!((w[0] - inv[0] / total).abs() < 0.08, "{method}: {w:?}");
        // inverse-variance weighting beats the plain mean on white noise
        let (k, a) = (std_after(&f.rate, 2000), std_after(&average.rate, 2000));
        assert!(k < 0.6 * a, "{method}: std {k} vs average {a}");
        assert!(f.variance[3000] > 0.0 && f.variance[3000].is_finite());
    }
}

#[test]
fn a_stuck_or_missing_gyro_is_left_out_of_the_baselines() {
    let (mut s, _) = white_array(12, 1200);
    s.rates[1] = vec![0.25; 1200].into(); // stuck
    s.rates[2][100..150].iter_mut().for_each(|v| *v = f64::NAN); // a long hole in the span
    s.rates[3][200] = f64::NAN; // a single missing sample in the span: kept
    s.rates[0][800] = f64::NAN; // a hole after it
    let params = baseline::parameters(&s, &BaselineOptions::default(), gyrofuse::fusion::errors::ErrorModel::Outputs);
    assert!(params.gyros[1].excluded.as_deref().unwrap().contains("stuck"));
    assert!(params.gyros[2].excluded.as_deref().unwrap().contains("missing"));
    assert!(params.gyros[3].included(), "{:?}", params.gyros[3].excluded);
    let w = params.olc_weights.clone().unwrap();
    assert_eq!((w[1], w[2]), (0.0, 0.0));
    for m in [Method::StaticOlc, Method::KalmanRw, Method::KalmanMarkov] {
        let run = baseline::run(m, &s, &params);
        let f = &run.fusion;
        assert!(run.notes.iter().any(|n| n.contains("gyro2")) || m == Method::StaticOlc, "{m}: {:?}", run.notes);
        for t in 360..1200 {
            assert!(f.rate[t].is_finite(), "{m} row {t}");
            assert_eq!((f.weights[1][t], f.weights[2][t]), (0.0, 0.0), "{m} row {t}");
        }
        // at the hole, the only gyro left carries everything
        assert!((f.weights[3][800] - 1.0).abs() < 1e-12, "{m}: {}", f.weights[3][800]);
    }
}

/// A compared method keeps only its rate and modes (and, for the rolling method the
/// figures come from, its windows and conditional covariances), and they are the same as
/// when it keeps everything.
#[test]
fn a_compared_method_keeps_less_and_the_same_rate() {
    use gyrofuse::fusion::rolling::{fuse_keeping, Keep};
    let (s, _) = white_array(13, 2400);
    let params = baseline::parameters(&s, &BaselineOptions::default(), gyrofuse::fusion::errors::ErrorModel::Outputs);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let slim = Keep::Comparison { figures: false };
    for m in [Method::Average, Method::StaticOlc, Method::KalmanRw, Method::KalmanMarkov] {
        let (all, less) = (baseline::run(m, &s, &params).fusion, baseline::run_keeping(m, &s, &params, slim).fusion);
        assert_eq!(bits(&all.rate), bits(&less.rate), "{m}");
        assert_eq!(all.mode, less.mode, "{m}");
        assert!(less.weights.is_empty() && less.variance.is_empty(), "{m}");
        assert_eq!(all.weights.len(), 4);
    }
    let opts = RollingOptions::default();
    let est = estimate_windows(&s, &opts);
    let all = fuse(&s, &opts, &est);
    let figures = fuse_keeping(&s, &opts, &est, Keep::Comparison { figures: true });
    let less = fuse_keeping(&s, &opts, &est, slim);
    for f in [&figures, &less] {
        assert_eq!(bits(&all.rate), bits(&f.rate));
        assert_eq!(all.mode, f.mode);
        assert!(f.weights.is_empty() && f.variance.is_empty());
    }
    assert_eq!(figures.windows, all.windows);
    assert_eq!(figures.conditional, all.conditional);
    assert!(less.windows.is_empty() && less.conditional.is_none());
}

/// The accelerometers of a three-axis array fused by a gyro method: on four accelerometers
/// reading gravity with noise levels 1:2:4:8, the DCC and Kalman fusions weight them by
/// their noise and beat the simple average by far (its error is dominated by the noisiest
/// one: 0.23 against an optimum of 0.087 m/s^2; the Kalman filter's random-walk state also
/// averages the constant gravity over time); the average keeps the spread's variance.
#[test]
fn accelerometers_fused_by_a_gyro_method_weight_their_noise() {
    use gyrofuse::fusion::accelerometers;
    let (mut series, _) = white_array(41, 3600);
    for c in &mut series.rates {
        for t in 0..3600 {
            c[t] = 9.80665 + c[t] * 10.0;
        }
    }
    let rolling = RollingOptions::default();
    let baselines = BaselineOptions::default();
    let sd_of = |m: Method| {
        let (f, notes) = accelerometers::fuse(&series, m, &rolling, &baselines);
        assert!(f.mean[400..].iter().all(|v| v.is_finite()), "{m}: {notes:?}");
        // (a variance is positive, or unknown where the identified covariance gives none)
        assert!(f.variance[400..].iter().all(|v| v.is_nan() || *v > 0.0), "{m}");
        let sd = std_after(&f.mean, 400);
        eprintln!("{m}: 1-sigma {sd:.4} m/s^2, notes {notes:?}");
        sd
    };
    let average = sd_of(Method::Average);
    assert!((average - 0.230).abs() < 0.02, "{average}");
    for m in [Method::Dcc, Method::Ccc, Method::KalmanRw, Method::StaticOlc] {
        let sd = sd_of(m);
        assert!(sd < 0.11 && sd < 0.5 * average, "{m}: {sd} against the average's {average}");
    }
}
