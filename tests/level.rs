//! The fused rate's level (`src/fusion/level.rs`): weights that move from row to row must
//! not turn the gyros' different biases into noise.

use gyrofuse::fusion::rolling::{run_rolling, Mode, RollingOptions};
use gyrofuse::simulate::{SimConfig, Simulation};

fn sd(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Five alike static gyros (biases a few hundredths of a deg/s apart), 1 h at 1 Hz: the
/// DCC fusion's spread with the relative biases taken out is below the spread without,
/// and within 3 % of the simple average's (equal weights are near the best for alike
/// gyros; measured -0.2 to 1.8 %, and 1.0-6.6 % without); the rate is the weighted outputs
/// less what was taken out.
#[test]
fn moving_weights_do_not_turn_the_gyros_bias_differences_into_noise() {
    let mut gains = Vec::new();
    for seed in 1..=4 {
        let cfg = SimConfig {
            seed,
            n_gyros: 5,
            rate_hz: 10.0,
            average_s: Some(1.0),
            duration_s: 3600.0,
            voltage: false,
            temperature: false,
            ..SimConfig::default()
        };
        let s = Simulation::new(cfg).unwrap().into_series();
        let with = run_rolling(&s, &RollingOptions::default());
        let without = run_rolling(&s, &RollingOptions { remove_relative_biases: false, ..RollingOptions::default() });
        let rows = 360..s.len();
        let average: Vec<f64> = rows.clone().map(|t| (0..5).map(|g| s.rates[g][t]).sum::<f64>() / 5.0).collect();
        let (a, b, avg) = (sd(&with.rate[rows.clone()]), sd(&without.rate[rows.clone()]), sd(&average));
        eprintln!("seed {seed}: 1-sigma {b:.5} -> {a:.5} deg/s (simple average {avg:.5})");
        assert!(a < b, "seed {seed}: {a} against {b} without");
        assert!(a < 1.03 * avg, "seed {seed}: {a} against the average's {avg}");
        gains.push(b / a);
        for t in rows.clone().filter(|&t| with.mode[t] == Mode::Model) {
            let weighted: f64 = (0..5).map(|g| with.weights[g][t] * s.rates[g][t]).sum();
            assert!((weighted - with.bias_removed[t] - with.rate[t]).abs() < 1e-12, "row {t}");
        }
        // the paper's form takes nothing out
        assert!(without.bias_removed.iter().all(|&b| b == 0.0));
    }
    assert!(gains.iter().any(|&g| g > 1.03), "{gains:?}");
}
