//! Moving arrays: the rolling DCC fusion against the true rate of simulated recordings that
//! move (sines, rate-table steps, a vehicle's yaw), with GARCH noise, common-mode bursts,
//! heterogeneous gyros and scale-factor errors (issue 19, docs/errors.md).

use gyrofuse::fusion::errors::ErrorModel;
use gyrofuse::fusion::rolling::{run_rolling, Fusion, Mode, RollingOptions};
use gyrofuse::model::allan::{allan_deviation, allan_figures, TauGrid};
use gyrofuse::series::ModelSeries;
use gyrofuse::simulate::{Profile, SimConfig, Simulation};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// One simulated moving recording at the 1 Hz model rate (block means of 200 Hz).
#[derive(Clone)]
struct Case {
    name: &'static str,
    profile: Profile,
    seconds: f64,
    seed: u64,
    /// Relative scale-factor error of each gyro left by the calibration.
    scale_errors: Vec<f64>,
    /// Extra white noise per gyro at the model rate, deg/s (heterogeneous arrays).
    extra_noise: Vec<f64>,
    common_mode: f64,
    /// Model rate, Hz (block means of the 200 Hz signal).
    model_rate_hz: f64,
}

impl Case {
    fn new(name: &'static str, profile: Profile, seed: u64) -> Case {
        Case {
            name,
            profile,
            seconds: 3600.0,
            seed,
            scale_errors: vec![0.0; 6],
            extra_noise: vec![0.0; 6],
            common_mode: 0.3,
            model_rate_hz: 1.0,
        }
    }

    /// The recording and its true rate per row.
    fn series(&self) -> (ModelSeries, Vec<f64>) {
        let rate_hz = 200.0;
        let cfg = SimConfig {
            seed: self.seed,
            rate_hz,
            duration_s: self.seconds,
            voltage: false,
            temperature: false,
            average_s: Some(1.0 / self.model_rate_hz),
            common_mode_fraction: self.common_mode,
            profile: self.profile.clone(),
            ..SimConfig::default()
        };
        let mut s = Simulation::new(cfg).unwrap().into_series();
        let per = (rate_hz / self.model_rate_hz).round() as u64;
        let truth: Vec<f64> = (0..s.len()).map(|k| self.profile.block_mean(k as u64 * per, per, rate_hz)).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed ^ 0x5eed);
        for (g, col) in s.rates.iter_mut().enumerate() {
            let (sf, extra) = (self.scale_errors[g], self.extra_noise[g]);
            for t in 0..truth.len() {
                let z: f64 = StandardNormal.sample(&mut rng);
                col[t] = (1.0 + sf) * col[t] + extra * z;
            }
        }
        (s, truth)
    }
}

/// Error figures of one output against the truth, from the first window's end.
#[derive(Debug, Clone, Copy)]
struct Figures {
    sigma: f64,
    arw: f64,
}

fn figures(rate: &[f64], truth: &[f64], from: usize, rate_hz: f64) -> Figures {
    let e: Vec<f64> = rate[from..].iter().zip(&truth[from..]).map(|(r, t)| r - t).collect();
    let m = e.iter().sum::<f64>() / e.len() as f64;
    let sigma = (e.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (e.len() - 1) as f64).sqrt();
    let curve = allan_deviation(&e, rate_hz, &TauGrid::Octave).unwrap();
    let arw = allan_figures(&e, rate_hz, &curve).unwrap().arw_deg_sqrt_h.unwrap();
    Figures { sigma, arw }
}

struct Outcome {
    dcc: Figures,
    average: Figures,
    gyros: Vec<Figures>,
    /// Mean weight per gyro over the modelled rows.
    mean_weight: Vec<f64>,
    /// Share of modelled rows where one gyro holds more than 0.9.
    dominated: f64,
    /// Share of windows that fell back.
    fallback_windows: f64,
    /// The `scale_factor` annotations: gyro and detail.
    scale_faults: Vec<(String, String)>,
}

fn run(case: &Case, errors: ErrorModel) -> Outcome {
    let (s, truth) = case.series();
    // (the outputs model as the paper has it: the outputs weighed as they are)
    let paper = errors == ErrorModel::Outputs;
    let opts = RollingOptions { errors, remove_relative_biases: !paper, ..RollingOptions::default() };
    let f: Fusion = run_rolling(&s, &opts);
    let from = opts.window;
    let n = s.gyros.len();
    let average: Vec<f64> = (0..s.len()).map(|t| (0..n).map(|g| s.rates[g][t]).sum::<f64>() / n as f64).collect();
    let rows: Vec<usize> = (from..s.len()).filter(|&t| f.mode[t] == Mode::Model).collect();
    // the fused variance under the identified errors' covariance is a variance
    let bad = rows.iter().filter(|&&t| f.variance[t].is_nan() || f.variance[t] <= 0.0).count();
    assert_eq!(bad, 0, "{}: {bad} rows without a positive fused variance", case.name);
    let mean_weight = (0..n).map(|g| rows.iter().map(|&t| f.weights[g][t]).sum::<f64>() / rows.len() as f64).collect();
    let dominated =
        rows.iter().filter(|&&t| (0..n).any(|g| f.weights[g][t] > 0.9)).count() as f64 / rows.len().max(1) as f64;
    let fallback_windows = f.windows.iter().filter(|w| w.failure.is_some()).count() as f64 / f.windows.len() as f64;
    let scale_faults = gyrofuse::report::faults::from_fusion(&s, &f.windows, false)
        .into_iter()
        .filter(|x| x.kind == "scale_factor")
        .map(|x| (x.gyro, x.detail))
        .collect();
    Outcome {
        dcc: figures(&f.rate, &truth, from, s.rate_hz),
        average: figures(&average, &truth, from, s.rate_hz),
        gyros: (0..n).map(|g| figures(&s.rates[g][..], &truth, from, s.rate_hz)).collect(),
        mean_weight,
        dominated,
        fallback_windows,
        scale_faults,
    }
}

fn report(case: &Case, errors: ErrorModel, o: &Outcome) {
    let best = o.gyros.iter().map(|g| g.arw).fold(f64::INFINITY, f64::min);
    eprintln!(
        "{:<28} {:<9} dcc sigma {:.4} arw {:.3} | average sigma {:.4} arw {:.3} | best gyro arw {:.3} | \
         dominated {:.3} fallback {:.3} | weights {:?}",
        case.name,
        errors.name(),
        o.dcc.sigma,
        o.dcc.arw,
        o.average.sigma,
        o.average.arw,
        best,
        o.dominated,
        o.fallback_windows,
        o.mean_weight.iter().map(|w| (w * 1000.0).round() / 1000.0).collect::<Vec<_>>()
    );
}

fn cases() -> Vec<Case> {
    let sine = |a, f| Profile::Sine { amplitude_dps: a, frequency_hz: f };
    let mut v = vec![
        Case::new("sine 20@0.01", sine(20.0, 0.01), 1),
        Case::new("sine 100@0.05", sine(100.0, 0.05), 2),
        Case::new("vehicle 100@0.5", Profile::Vehicle { peak_dps: 100.0, bandwidth_hz: 0.5 }, 3),
        Case::new(
            "ratetable",
            Profile::RateTable { rates: vec![0.0, 50.0, -100.0, 150.0, -20.0, 80.0], dwell_s: 600.0 },
            4,
        ),
    ];
    let mut sf = Case::new("sine 100@0.05 gyro3 sf 0.5%", sine(100.0, 0.05), 5);
    sf.scale_errors = vec![0.0, 0.0, -0.005, 0.0, 0.0, 0.0];
    v.push(sf);
    let mut sf = Case::new("sine 100@0.05 spread+gyro3 0.5%", sine(100.0, 0.05), 9);
    sf.scale_errors = vec![0.001, -0.002, -0.005, 0.0015, -0.001, 0.002];
    v.push(sf);
    let mut spread = Case::new("sine 20@0.01 sf spread 0.2%", sine(20.0, 0.01), 7);
    spread.scale_errors = vec![0.001, -0.002, 0.0005, 0.0015, -0.001, -0.0003];
    v.push(spread);
    let mut spread =
        Case::new("vehicle 100 sf spread 0.2%", Profile::Vehicle { peak_dps: 100.0, bandwidth_hz: 0.5 }, 8);
    spread.scale_errors = vec![0.001, -0.002, 0.0005, 0.0015, -0.001, -0.0003];
    v.push(spread);
    let mut fast =
        Case::new("vehicle 100@0.5 at 10 Hz, sf spread", Profile::Vehicle { peak_dps: 100.0, bandwidth_hz: 0.5 }, 10);
    fast.model_rate_hz = 10.0;
    fast.seconds = 1800.0;
    fast.scale_errors = vec![0.001, -0.002, 0.0005, 0.0015, -0.001, -0.0003];
    v.push(fast);
    let mut het = Case::new("vehicle, heterogeneous", Profile::Vehicle { peak_dps: 60.0, bandwidth_hz: 0.3 }, 6);
    het.extra_noise = vec![0.0, 0.0, 0.0, 0.03, 0.05, 0.08];
    v.push(het);
    v
}

/// The campaign: against the true rate, the default (consensus errors) DCC fusion is
/// within 3 % of the simple average on homogeneous arrays, beats it on heterogeneous ones,
/// is never worse than the best single gyro, turns a gyro 0.5 % off in scale factor down,
/// keeps its windows fitted, and lets no gyro dominate.
#[test]
fn moving_arrays_are_fused_as_well_as_static_ones() {
    for case in cases() {
        let o = run(&case, ErrorModel::Consensus);
        report(&case, ErrorModel::Consensus, &o);
        let best = o.gyros.iter().map(|g| g.arw).fold(f64::INFINITY, f64::min);
        let best_sigma = o.gyros.iter().map(|g| g.sigma).fold(f64::INFINITY, f64::min);
        assert!(o.dcc.arw < best && o.dcc.sigma < best_sigma, "{}: worse than the best gyro", case.name);
        let heterogeneous = case.extra_noise.iter().any(|&v| v > 0.0);
        if heterogeneous {
            assert!(o.dcc.arw < 0.9 * o.average.arw && o.dcc.sigma < 0.9 * o.average.sigma, "{}", case.name);
        } else {
            assert!(o.dcc.arw < 1.03 * o.average.arw, "{}: ARW {} vs {}", case.name, o.dcc.arw, o.average.arw);
            assert!(
                o.dcc.sigma < 1.03 * o.average.sigma,
                "{}: 1-sigma {} vs {}",
                case.name,
                o.dcc.sigma,
                o.average.sigma
            );
        }
        for (g, &sf) in case.scale_errors.iter().enumerate() {
            if sf.abs() >= 0.005 {
                assert!(
                    o.mean_weight[g] < 1.0 / 6.0,
                    "{}: gyro {} keeps weight {}",
                    case.name,
                    g + 1,
                    o.mean_weight[g]
                );
            }
        }
        // the gyro 0.5 % off is annotated `scale_factor`, and only that one: a calibration's
        // spread (up to 0.2 % here) raises nothing
        let off: Vec<String> =
            (0..6).filter(|&g| case.scale_errors[g].abs() >= 0.005).map(|g| format!("gyro{}", g + 1)).collect();
        let flagged: Vec<String> = o.scale_faults.iter().map(|(g, _)| g.clone()).collect();
        eprintln!("  scale_factor: {:?}", o.scale_faults);
        assert_eq!(flagged, off, "{}: scale_factor annotations", case.name);
        assert!(o.fallback_windows < 0.01, "{}: {} of the windows fell back", case.name, o.fallback_windows);
        assert!(o.dominated < 0.05, "{}: one gyro holds > 0.9 on {} of the rows", case.name, o.dominated);
    }
}

/// What the issue found, kept as the contrast: modelling the outputs of a moving array hands
/// the weight to the gyro whose scale factor under-reads the motion.
#[test]
fn modelling_the_outputs_of_a_moving_array_picks_the_under_reading_gyro() {
    let case = &cases()[4];
    assert_eq!(case.scale_errors[2], -0.005);
    let o = run(case, ErrorModel::Outputs);
    report(case, ErrorModel::Outputs, &o);
    assert!(o.mean_weight[2] > 0.9 && o.dcc.arw > 3.0 * o.average.arw);
}

/// The whole run (detection, every method, the input-rate output) on a 200 Hz moving
/// recording with a realistic scale-factor spread: no fault is raised by the motion, and the
/// input-rate output fuses as well as the simple average of the input samples does.
#[test]
fn a_moving_recording_runs_whole_without_false_alarms_and_fuses_at_the_input_rate() {
    for profile in [
        Profile::Sine { amplitude_dps: 20.0, frequency_hz: 0.01 },
        Profile::Vehicle { peak_dps: 100.0, bandwidth_hz: 0.5 },
    ] {
        whole_run_at_the_input_rate(profile);
    }
}

fn whole_run_at_the_input_rate(profile: Profile) {
    use arrow_array::{ArrayRef, Float64Array, RecordBatch, TimestampNanosecondArray};
    use arrow_schema::{DataType, Field, Schema, TimeUnit};
    use gyrofuse::pipeline::Pipeline;
    use gyrofuse::run::{fuse_table, MemoryRecording};
    use std::sync::Arc;

    let rate_hz = 200.0;
    let cfg = SimConfig {
        seed: 21,
        rate_hz,
        duration_s: 2400.0,
        voltage: false,
        temperature: false,
        profile: profile.clone(),
        ..SimConfig::default()
    };
    let scale = [0.001, -0.003, 0.0005, 0.003, -0.001, -0.0003]; // a spread of 0.1-0.3 %
    let mut sim = Simulation::new(cfg).unwrap();
    let names = sim.layout().names();
    let mut fields =
        vec![Field::new("timestamp", DataType::Timestamp(TimeUnit::Nanosecond, Some("UTC".into())), false)];
    fields.extend(names.iter().map(|g| Field::new(format!("{g}_rate"), DataType::Float64, true)));
    // the true rate rides along as a column, named like a gyro's: the reference says what
    // it is, and without one it would be a seventh gyro
    fields.push(Field::new("table_rate", DataType::Float64, false));
    let schema = Arc::new(Schema::new(fields));
    let (mut batches, mut truth, mut inputs) = (Vec::new(), Vec::new(), vec![Vec::new(); 6]);
    while let Some((b, true_rate)) = sim.next_batch_with_truth(65_536) {
        let mut cols: Vec<ArrayRef> =
            vec![Arc::new(TimestampNanosecondArray::from(b.timestamps.clone()).with_timezone("UTC"))];
        for (g, v) in b.values.iter().enumerate() {
            let scaled: Vec<f64> = v.iter().map(|x| (1.0 + scale[g]) * x).collect();
            inputs[g].extend_from_slice(&scaled);
            cols.push(Arc::new(Float64Array::from(scaled)));
        }
        truth.extend_from_slice(&true_rate);
        cols.push(Arc::new(Float64Array::from(true_rate)));
        batches.push(RecordBatch::try_new(schema.clone(), cols).unwrap());
    }
    let table = MemoryRecording { name: "moving".into(), schema, batches };
    let p = Pipeline::parse(
        "[fusion]\ninput_rate_output = true\n[report.reference]\ncolumn = \"table_rate\"\n",
        std::path::Path::new("moving.toml"),
    )
    .unwrap();
    let r = fuse_table(&table, &p, None, None).unwrap();
    assert_eq!(r.report.gyros, names, "the true rate's column is not a gyro");
    let faults: usize = r.tables.faults.batches.iter().map(|b| b.num_rows()).sum();
    assert_eq!(faults, 0, "faults raised on a fault-free moving recording: {:?}", r.tables.faults.batches);
    // against the recorded truth, Table 3 and the verdict are there, every method in them
    let compared = r.report.compared.as_ref().expect("accuracy against the recorded truth");
    assert_eq!(compared.truth, "recorded: column 'table_rate' of the recording");
    let acc = r.report.accuracy.as_ref().unwrap();
    assert!(r.report.verdict.is_some());
    for m in &r.report.methods {
        assert!(
            m.left_out.is_none() && acc.contains_key(&m.method),
            "{profile:?}: {} left out: {:?}",
            m.method,
            m.left_out
        );
    }
    let (dcc, avg) = (&acc["dcc"], &acc["average"]);
    eprintln!(
        "{profile:?}, report against the recorded truth: dcc sigma {:.4} arw {:.3?}; average sigma {:.4} arw {:.3?}",
        dcc.std, dcc.arw_deg_sqrt_h, avg.std, avg.arw_deg_sqrt_h
    );
    assert!(dcc.std < 1.05 * avg.std && dcc.arw_deg_sqrt_h.unwrap() < 1.05 * avg.arw_deg_sqrt_h.unwrap());
    for g in &names {
        assert!(dcc.std < acc[g].std, "{g}");
    }
    // truth = "auto" does not take the moving recording for a static one, and says so
    let auto = Pipeline::parse("[fusion]\nmethod = \"dcc\"\n", std::path::Path::new("auto.toml")).unwrap();
    let mut without = table.clone();
    without.batches = without.batches.iter().map(|b| b.project(&(0..7).collect::<Vec<_>>()).unwrap()).collect();
    without.schema = without.batches[0].schema();
    let r_auto = fuse_table(&without, &auto, None, None).unwrap();
    assert!(r_auto.report.accuracy.is_none(), "{profile:?}: accuracy figures against a static truth");
    assert!(r_auto.report.notes.iter().any(|n| n.starts_with("no accuracy figures")), "{:?}", r_auto.report.notes);
    let fused: Vec<f64> = r
        .tables
        .input_rate
        .as_ref()
        .expect("asked for")
        .batches
        .iter()
        .flat_map(|b| {
            b.column_by_name("rate").unwrap().as_any().downcast_ref::<Float64Array>().unwrap().values().to_vec()
        })
        .collect();
    assert_eq!(fused.len(), truth.len());
    let average: Vec<f64> = (0..truth.len()).map(|t| inputs.iter().map(|c| c[t]).sum::<f64>() / 6.0).collect();
    let from = 400 * 200; // after the first window
    let dcc = figures(&fused, &truth, from, rate_hz);
    let avg = figures(&average, &truth, from, rate_hz);
    eprintln!(
        "{profile:?} at the input rate: dcc sigma {:.4} arw {:.3}; average sigma {:.4} arw {:.3}",
        dcc.sigma, dcc.arw, avg.sigma, avg.arw
    );
    assert!(dcc.arw < 1.03 * avg.arw && dcc.sigma < 1.03 * avg.sigma);
}

/// The calibration-span baselines read their figures off the gyros' errors too: on moving
/// recordings they are no longer nonsense (docs/errors.md section 6).
#[test]
fn the_baselines_read_the_errors_of_a_moving_array() {
    use gyrofuse::fusion::baseline::{self, BaselineOptions};
    use gyrofuse::fusion::method::Method;
    for case in cases() {
        let (s, truth) = case.series();
        let from = 360;
        let n = s.gyros.len();
        let average: Vec<f64> = (0..s.len()).map(|t| (0..n).map(|g| s.rates[g][t]).sum::<f64>() / n as f64).collect();
        let avg = figures(&average, &truth, from, s.rate_hz);
        let mut line = format!("{:<30} average arw {:.3}", case.name, avg.arw);
        // the rate table's span holds one rate: it cannot show the Kalman rate models the
        // steps to come (docs/errors.md section 7)
        let span_moves = !matches!(case.profile, Profile::RateTable { .. });
        for errors in [ErrorModel::Consensus, ErrorModel::Outputs] {
            let params = baseline::parameters(&s, &BaselineOptions::default(), errors);
            for m in [Method::StaticOlc, Method::KalmanRw, Method::KalmanMarkov] {
                let f = baseline::run(m, &s, &params).fusion;
                let fig = figures(&f.rate, &truth, from, s.rate_hz);
                line += &format!(" | {} {} arw {:.3}", errors.name(), m.name(), fig.arw);
                if errors == ErrorModel::Consensus {
                    let limit = if m == Method::StaticOlc { 1.05 } else { 1.6 };
                    if m == Method::StaticOlc || span_moves {
                        assert!(fig.arw < limit * avg.arw, "{}: {m} ARW {} vs average {}", case.name, fig.arw, avg.arw);
                    }
                }
            }
        }
        eprintln!("{line}");
    }
}

/// A second recording holds the true rate (`simulate --reference`, `run --truth FILE`):
/// every method is measured against it; a calibration-span baseline whose rate model the
/// later motion breaks is left out of the comparison, with a note, rather than reported
/// with nonsense; a wrong truth is a clear error that leaves no output.
#[test]
fn a_recorded_true_rate_measures_a_moving_recording_and_a_broken_baseline_is_left_out() {
    use std::process::Command;
    let dir = std::env::temp_dir().join(format!("gyrofuse-truth-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let gyrofuse =
        |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_gyrofuse")).args(args).current_dir(&dir).output().unwrap();
    // at rest for the calibration span, then the rate table steps
    let sim = gyrofuse(&[
        "simulate",
        "-o",
        "steps.parquet",
        "--duration",
        "3600",
        "--rate",
        "20",
        "--output-rates",
        "--profile",
        "ratetable:0,50,-30,80@900",
        "--reference",
        "steps_truth.parquet",
    ]);
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let out = gyrofuse(&["run", "steps.parquet", "--truth", "steps_truth.parquet", "--out", "out", "--quiet"]);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/steps/report.json")).unwrap()).unwrap();
    assert_eq!(report["compared"]["truth"], "recorded: the rate of steps_truth.parquet");
    let acc = &report["accuracy"];
    let fig = |s: &str, k: &str| acc[s][k].as_f64().unwrap_or_else(|| panic!("{s} {k}: {acc}"));
    eprintln!(
        "rate table against its recorded truth: dcc sigma {:.4} arw {:.3}; average sigma {:.4} arw {:.3}",
        fig("dcc", "std"),
        fig("dcc", "arw_deg_sqrt_h"),
        fig("average", "std"),
        fig("average", "arw_deg_sqrt_h")
    );
    assert!(fig("dcc", "arw_deg_sqrt_h") < 1.05 * fig("average", "arw_deg_sqrt_h"));
    assert!(fig("dcc", "std") < 1.1 * fig("average", "std"));
    for g in 1..=6 {
        assert!(fig("dcc", "std") < fig(&format!("gyro{g}"), "std"));
    }
    // the Markov rate model of the static span pulls the fused rate towards zero on the
    // steps: it is named, left out of Table 3 and of the verdict
    let markov = report["methods"].as_array().unwrap().iter().find(|m| m["method"] == "kalman_markov").unwrap();
    assert!(markov["left_out"].as_str().is_some_and(|s| s.contains("strays")), "{markov}");
    assert!(markov["figures"].is_null() && acc.get("kalman_markov").is_none());
    assert!(!report["verdict"].to_string().contains("kalman_markov"));
    assert!(err.contains("kalman_markov (left out of the comparison)"), "{err}");
    for m in report["methods"].as_array().unwrap().iter().filter(|m| m["method"] != "kalman_markov") {
        assert!(m["left_out"].is_null(), "{m}");
    }
    // chosen as the run's method, it is run but the warning says what it is worth
    let own = gyrofuse(&["run", "steps.parquet", "--method", "kalman_markov", "--out", "own", "--quiet"]);
    let own_err = String::from_utf8_lossy(&own.stderr).into_owned();
    assert!(own_err.contains("kalman_markov (the run's method, whose output this is)"), "{own_err}");
    // with no truth the report says why there are no figures
    assert!(own_err.contains("no accuracy figures: the array is not at rest"), "{own_err}");
    // a truth that is not there fails the input, names the problem and leaves no output
    for (truth, says) in [
        ("no_such_column", "missing column 'no_such_column'"),
        ("steps_truth.parquet#rate", "missing column 'rate' (found: timestamp, true_rate)"),
        ("steps.parquet", "6 rate columns"),
        ("absent.parquet", "absent.parquet"),
    ] {
        let bad = gyrofuse(&["run", "steps.parquet", "--truth", truth, "--out", "bad", "--quiet"]);
        let e = String::from_utf8_lossy(&bad.stderr);
        assert!(!bad.status.success() && e.contains("the true rate") && e.contains(says), "{truth}: {e}");
        assert!(!dir.join("bad/steps/report.json").exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
