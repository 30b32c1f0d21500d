//! The rolling fusion against the reference (`rolling_fusion`, `table3`,
//! `reference_series.parquet`), and its independence of the thread count.

#![allow(clippy::needless_range_loop)]

mod common;

use std::fs::File;

use arrow_array::cast::AsArray;
use arrow_array::types::Float64Type;
use common::*;
use gyrofuse::fusion::errors::ErrorModel;
use gyrofuse::fusion::rolling::{fuse, run_rolling, window_plan, Fusion, Mode, RollingOptions, WindowEstimate};
use gyrofuse::model::allan::{allan_deviation, allan_figures, TauGrid};
use gyrofuse::model::dcc::DccParams;
use gyrofuse::model::garch::GarchParams;
use gyrofuse::series::{ModelSeries, Segment};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

fn series() -> ModelSeries {
    let rates = paper_rates();
    ModelSeries {
        gyros: (1..=6).map(|i| format!("gyro{i}")).collect(),
        rate_hz: 1.0,
        timestamps: (0..3600).map(|k| 1_433_145_600_000_000_000 + k * 1_000_000_000).collect(),
        rates: rates.into_iter().map(Into::into).collect(),
        segments: vec![Segment { start: 0, end: 3600 }],
        temperatures: None,
    }
}

/// Columns of the reference series file by name.
fn reference_series(names: &[&str]) -> Vec<Vec<f64>> {
    let f = File::open(shared_dir().join("reference/paper_like_seed1.reference_series.parquet")).unwrap();
    let reader = ParquetRecordBatchReaderBuilder::try_new(f).unwrap().build().unwrap();
    let mut out = vec![Vec::new(); names.len()];
    for b in reader {
        let b = b.unwrap();
        for (i, n) in names.iter().enumerate() {
            out[i].extend_from_slice(b.column_by_name(n).unwrap().as_primitive::<Float64Type>().values());
        }
    }
    out
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The reference's method: the paper's, which models the outputs of its static recording.
fn paper() -> RollingOptions {
    RollingOptions { errors: ErrorModel::Outputs, remove_relative_biases: false, ..RollingOptions::default() }
}

fn fused() -> Fusion {
    run_rolling(&series(), &paper())
}

#[test]
fn windows_weights_fused_series_and_table3_match_the_reference() {
    let refj = reference();
    let f = fused();
    let rw = refj["rolling_fusion"]["windows"].as_array().unwrap();
    assert_eq!(f.windows.len(), rw.len());
    // every window's GARCH fits reach the reference likelihood; note the better optima
    let mut better_windows = Vec::new();
    for (w, r) in f.windows.iter().zip(rw) {
        assert_eq!(w.end, r["k"].as_u64().unwrap() as usize);
        let lls = f64s(&r["garch_loglik"]);
        let mut better = false;
        for (g, ll) in w.gyros.iter().zip(&lls) {
            assert!(g.loglik >= ll - 1e-5, "window k={}: {} < {}", w.end, g.loglik, ll);
            better |= g.loglik > ll + 1e-6;
        }
        let dll = r["dcc_corr_loglik"].as_f64().unwrap();
        if !better {
            // same stage 1: the DCC optimum is the reference's or better
            assert!(w.dcc_loglik >= dll - 1e-6, "window k={}: DCC {} < {dll}", w.end, w.dcc_loglik);
        }
        if better {
            better_windows.push(w.end);
        }
        assert!(
            matches!(w.outcome, gyrofuse::fusion::rolling::Outcome::Fitted),
            "window k={} fell back: {:?}",
            w.end,
            w.failure
        );
    }
    eprintln!("windows with a better GARCH optimum than the reference: {better_windows:?}");
    // weights and fused series, per row; rows covered by windows where we found a better
    // optimum are compared separately (there the reference weights are not the optimum's)
    let cols = reference_series(&["w1", "w2", "w3", "w4", "w5", "w6", "dcc_fused_dps"]);
    let in_better = |t: usize| better_windows.iter().any(|&k| (k..k + 30).contains(&t));
    let (mut dw, mut dw_better, mut df) = (Vec::new(), Vec::new(), Vec::new());
    for t in 360..3600 {
        assert_eq!(f.mode[t], Mode::Model);
        let d = (0..6).map(|g| (f.weights[g][t] - cols[g][t]).abs()).fold(0.0, f64::max);
        if in_better(t) {
            dw_better.push(d);
        } else {
            dw.push(d);
            df.push((f.rate[t] - cols[6][t]).abs());
        }
    }
    let (p99, med) = (quantile(dw.clone(), 0.99), quantile(dw.clone(), 0.5));
    let fp99 = quantile(df.clone(), 0.99);
    eprintln!(
        "weights |diff|: median {med:.2e}, p99 {p99:.2e} over {} rows; fused p99 {fp99:.2e} deg/s; rows under better optima: {} (max {:.2e})",
        dw.len(),
        dw_better.len(),
        dw_better.iter().cloned().fold(0.0, f64::max)
    );
    assert!(p99 <= 1e-2 && med <= 1e-4, "weights p99 {p99}, median {med}");
    assert!(fp99 <= 1e-3, "fused p99 {fp99}");
    assert!(dw.len() >= 2800, "too few rows compared: {}", dw.len());
    // Table 3 with our (sometimes better) optima: close to the reference, not equal; the
    // replay test below checks the exact tolerances with the reference's own estimates
    table3(&f, &refj, [1e-4, 2e-3, 2e-3, 5e-2]);
    // the faulty gyro 4 loses its weight after the fault starts (paper's Figure 7)
    let fw = &refj["rolling_fusion"]["fault_weight"];
    let first = (1000..3600).find(|&t| f.weights[3][t] < 0.05).unwrap();
    let want_first = fw["first_row_below_after_fault_start"].as_u64().unwrap() as i64;
    assert!((first as i64 - want_first).abs() <= 30, "first row below 0.05 after the fault: {first} vs {want_first}");
    let mean_before: f64 = f.weights[3][360..1000].iter().sum::<f64>() / 640.0;
    let mean_last: f64 = f.weights[3][3570..].iter().sum::<f64>() / 30.0;
    assert!(mean_last < 0.3 * mean_before, "gyro 4 weight {mean_before} -> {mean_last}");
}

/// Table 3's DCC row from the fused series over rows [360, 3600), against the reference with
/// tolerances [mean abs, std rel, ARW rel, BI rel].
fn table3(f: &Fusion, refj: &serde_json::Value, tol: [f64; 4]) {
    let y: Vec<f64> = f.rate[360..].to_vec();
    let r = &refj["table3"]["dcc_fusion"];
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let curve = allan_deviation(&y, 1.0, &TauGrid::Octave).unwrap();
    let fig = allan_figures(&y, 1.0, &curve).unwrap();
    let want = |k: &str| r[k].as_f64().unwrap();
    eprintln!(
        "Table 3 DCC: mean {mean:.6} ({:.6}), std {std:.6} ({:.6}), ARW {:.4} ({:.4}), BI {:.3} ({:.3})",
        want("mean_dps"),
        want("std_dps"),
        fig.arw_deg_sqrt_h.unwrap(),
        want("arw_deg_per_sqrt_h"),
        fig.bias_instability_deg_h,
        want("bias_instability_deg_per_h")
    );
    assert!((mean - want("mean_dps")).abs() < tol[0], "mean {mean}");
    assert!(rel(std, want("std_dps")) < tol[1], "std {std}");
    assert!(rel(fig.arw_deg_sqrt_h.unwrap(), want("arw_deg_per_sqrt_h")) < tol[2]);
    assert!(rel(fig.bias_instability_deg_h, want("bias_instability_deg_per_h")) < tol[3]);
}

/// The reference's own per-window estimates replayed through our filter and weights: the
/// fused series and Table 3 within the README's tolerances (this isolates the forward
/// filtering, the one-step-ahead covariance and the QP from the estimation).
#[test]
fn replaying_the_reference_estimates_reproduces_its_fusion() {
    let refj = reference();
    let s = series();
    let opts = paper();
    let plan = window_plan(&s, &opts);
    let estimates: Vec<WindowEstimate> = refj["rolling_fusion"]["windows"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&plan)
        .enumerate()
        .map(|(i, (r, &(st, e, c)))| {
            assert_eq!(e, r["k"].as_u64().unwrap() as usize);
            let garch = matrix(&r["garch_mu_omega_alpha_beta"])
                .iter()
                .map(|p| GarchParams::garch11(p[0], p[1], p[2], p[3]))
                .collect();
            let dcc = DccParams { a: r["dcc_a"].as_f64().unwrap(), b: r["dcc_b"].as_f64().unwrap() };
            WindowEstimate::with_parameters(&s, &opts, i, st, e, c, garch, dcc).unwrap()
        })
        .collect();
    let f = fuse(&s, &opts, &estimates);
    let cols = reference_series(&["w1", "w2", "w3", "w4", "w5", "w6", "dcc_fused_dps"]);
    let dw: Vec<f64> =
        (360..3600).map(|t| (0..6).map(|g| (f.weights[g][t] - cols[g][t]).abs()).fold(0.0, f64::max)).collect();
    let df: Vec<f64> = (360..3600).map(|t| (f.rate[t] - cols[6][t]).abs()).collect();
    let (p99, med, fp99) = (quantile(dw.clone(), 0.99), quantile(dw.clone(), 0.5), quantile(df.clone(), 0.99));
    eprintln!(
        "replay: weights median {med:.2e}, p99 {p99:.2e}, max {:.2e}; fused p99 {fp99:.2e}",
        dw.iter().cloned().fold(0.0, f64::max)
    );
    assert!(p99 <= 1e-2 && med <= 1e-4 && fp99 <= 1e-3);
    table3(&f, &refj, [1e-5, 1e-4, 1e-3, 5e-3]);
    // the reference's checksum of its fused series
    let sum: f64 = f.rate[360..].iter().sum();
    let want = refj["rolling_fusion"]["fused_series_checksum"]["sum"].as_f64().unwrap();
    assert!((sum - want).abs() < 1e-3 * 3240.0, "checksum {sum} vs {want}");
}

#[test]
fn output_is_identical_for_one_two_and_four_threads() {
    let s = series();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_rolling(&s, &RollingOptions { shard_windows: 7, ..paper() }))
    };
    let a = run(1);
    for threads in [2, 4] {
        let b = run(threads);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.rate), bits(&b.rate), "{threads} threads");
        assert_eq!(bits(&a.variance), bits(&b.variance));
        for g in 0..6 {
            assert_eq!(bits(&a.weights[g]), bits(&b.weights[g]));
        }
        assert_eq!(a.windows, b.windows);
    }
}

#[test]
fn shards_planned_while_reading_give_the_same_result() {
    use gyrofuse::fusion::rolling::{assemble, ShardPlanner};
    let s = series();
    let opts = RollingOptions { shard_windows: 5, ..paper() };
    let whole = run_rolling(&s, &opts);
    let mut planner = ShardPlanner::new(&opts);
    let mut parts = Vec::new();
    for len in (0..=3600).step_by(437).chain([3600]) {
        let prefix = first_rows(&s, len);
        for job in planner.ready(&prefix, len == 3600) {
            parts.push((job.key, job.run(&opts, &|| {})));
        }
    }
    let streamed = fuse(&s, &opts, &assemble(&s, &opts, parts));
    assert_eq!(streamed.windows, whole.windows);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&streamed.rate), bits(&whole.rate));
    for g in 0..6 {
        assert_eq!(bits(&streamed.weights[g]), bits(&whole.weights[g]));
    }
}

/// Shards cut while the fault detection is still deciding (final rows only, their
/// excluded samples set missing in place as a run does) equal the estimation of the
/// masked series in one pass.
#[test]
fn masked_shards_planned_while_reading_give_the_same_result() {
    use gyrofuse::fusion::rolling::{assemble, ShardPlanner};
    let s = series();
    let opts = RollingOptions { shard_windows: 5, ..paper() };
    // gyro 2 left out over rows 1000..1400, gyro 4 over 2500..2510
    let mut excluded = vec![vec![false; 3600]; 6];
    excluded[2][1000..1400].iter_mut().for_each(|x| *x = true);
    excluded[4][2500..2510].iter_mut().for_each(|x| *x = true);
    let mut masked = s.clone();
    for (g, col) in masked.rates.iter_mut().enumerate() {
        col[..].iter_mut().zip(&excluded[g]).filter(|(_, x)| **x).for_each(|(v, _)| *v = f64::NAN);
    }
    let whole = run_rolling(&masked, &opts);
    let mut planner = ShardPlanner::new(&opts);
    let mut parts = Vec::new();
    for len in (0..=3600usize).step_by(437).chain([3600]) {
        // decisions lag the rows read by 100 rows, as the detector's do: only those rows
        // are masked yet
        let final_rows = len.saturating_sub(100);
        let mut prefix = first_rows(&s, len);
        for (g, col) in prefix.rates.iter_mut().enumerate() {
            col[..final_rows].iter_mut().zip(&excluded[g]).filter(|(_, x)| **x).for_each(|(v, _)| *v = f64::NAN);
        }
        for job in planner.ready_within(&prefix, final_rows) {
            parts.push((job.key, job.run(&opts, &|| {})));
        }
    }
    for job in planner.ready(&masked, true) {
        parts.push((job.key, job.run(&opts, &|| {})));
    }
    let streamed = fuse(&masked, &opts, &assemble(&masked, &opts, parts));
    // as text: a left-out gyro's log-likelihood is NaN
    assert_eq!(format!("{:?}", streamed.windows), format!("{:?}", whole.windows));
    // the messages name rows of the whole series
    let w = whole.windows.iter().find(|w| w.start == 660).unwrap();
    assert_eq!(w.gyros[2].excluded.as_deref(), Some("missing sample at row 1000"));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&streamed.rate), bits(&whole.rate));
    for g in 0..6 {
        assert_eq!(bits(&streamed.weights[g]), bits(&whole.weights[g]));
    }
}

/// The default error model (each gyro's error against the array's consensus) on the static reference recording: Table 3 moves a little from the
/// reference's (paper's) DCC fusion, and the faulty gyro 4 still loses its weight
/// (docs/errors.md states the figures and why).
#[test]
fn the_consensus_error_model_keeps_the_static_reference_figures_nearly() {
    let refj = reference();
    let f = run_rolling(&series(), &RollingOptions { errors: ErrorModel::Consensus, ..RollingOptions::default() });
    assert!(f.windows.iter().all(|w| matches!(w.outcome, gyrofuse::fusion::rolling::Outcome::Fitted)));
    let y: Vec<f64> = f.rate[360..].to_vec();
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let curve = allan_deviation(&y, 1.0, &TauGrid::Octave).unwrap();
    let fig = allan_figures(&y, 1.0, &curve).unwrap();
    let (arw, bi) = (fig.arw_deg_sqrt_h.unwrap(), fig.bias_instability_deg_h);
    let r = &refj["table3"]["dcc_fusion"];
    let avg = &refj["table3"]["simple_average"];
    let want = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    eprintln!(
        "consensus errors, Table 3 DCC: mean {mean:.5} (reference {:.5}), std {std:.5} ({:.5}), ARW {arw:.4} ({:.4}), \
         BI {bi:.2} ({:.2}); simple average std {:.5}, ARW {:.4}",
        want(r, "mean_dps"),
        want(r, "std_dps"),
        want(r, "arw_deg_per_sqrt_h"),
        want(r, "bias_instability_deg_per_h"),
        want(avg, "std_dps"),
        want(avg, "arw_deg_per_sqrt_h"),
    );
    assert!(rel(std, want(r, "std_dps")) < 0.08, "std {std}");
    assert!(rel(arw, want(r, "arw_deg_per_sqrt_h")) < 0.05, "ARW {arw}");
    assert!(std < want(avg, "std_dps") && arw < want(avg, "arw_deg_per_sqrt_h"));
    let mean_before: f64 = f.weights[3][360..1000].iter().sum::<f64>() / 640.0;
    let mean_after: f64 = f.weights[3][1300..].iter().sum::<f64>() / 2300.0;
    eprintln!("gyro 4 mean weight before the fault {mean_before:.3}, after {mean_after:.3}");
    assert!(mean_after < 0.3 * mean_before, "gyro 4 weight {mean_before} -> {mean_after}");
}
