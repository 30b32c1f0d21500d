//! Fault detection and isolation on simulated arrays with injected faults (many seeds), on
//! fault-free simulations and on the real ADIS16405 recordings.

mod common;

use std::path::Path;
use std::process::Command;

use gyrofuse::detect::{DetectOptions, Detector, FaultKind};
use gyrofuse::fusion::rolling::{run_rolling, RollingOptions};
use gyrofuse::report::accuracy::figures;
use gyrofuse::series::{ModelSeries, Segment};
use gyrofuse::simulate::{Fault, FaultKind as SimFault, Profile, SimConfig, Simulation, FAULT_FREE_DAYS};

/// A 1 Hz series (block means of a 10 Hz simulation) in deg/s.
fn simulate(seed: u64, duration_s: f64, profile: Profile, faults: Vec<Fault>) -> ModelSeries {
    let cfg = SimConfig { profile, ..SimConfig::detection_array(seed, duration_s, faults) };
    Simulation::new(cfg).unwrap().into_series()
}

/// NaN for no values (so that an assertion on it fails with its message).
fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// One injected case: the series, the faulty gyro and the fault's rows `[start, end)`.
struct Case {
    series: ModelSeries,
    gyro: usize,
    start: usize,
    end: usize,
}

/// What a campaign found.
struct Outcome {
    kind: FaultKind,
    cases: usize,
    found: usize,
    delays: Vec<f64>,
    /// How far each found fault's `start` (its estimated onset) is from the true onset, s.
    onset_errors: Vec<f64>,
    /// How long after the true end each found fault ended, s (negative: before).
    end_errors: Vec<f64>,
    /// Faults on another gyro while the injected one was active (wrong isolation).
    misisolated: usize,
    /// Faults elsewhere: on another gyro outside the fault, or before it starts.
    false_alarms: usize,
    days: f64,
}

/// Injects a fault of `kind` per seed (`make`); counts the cases found on the right gyro
/// with the right kind, the delays, wrong isolations and false alarms.
fn campaign(kind: FaultKind, seeds: std::ops::RangeInclusive<u64>, make: impl Fn(u64) -> Case) -> Outcome {
    let opts = DetectOptions::default();
    let mut o = Outcome {
        kind,
        cases: 0,
        found: 0,
        delays: Vec::new(),
        onset_errors: Vec::new(),
        end_errors: Vec::new(),
        misisolated: 0,
        false_alarms: 0,
        days: 0.0,
    };
    for seed in seeds {
        let c = make(seed);
        let d = Detector::run(&opts, &c.series);
        o.cases += 1;
        o.days += c.series.len() as f64 / c.series.rate_hz / 86_400.0;
        // found: reported on the faulty gyro, of this kind, detected after the injection (a
        // fault already open at the injection's start is a false alarm that happens to
        // overlap it, not a detection of it)
        let hit = d.faults.iter().find(|f| {
            f.gyro == c.gyro && f.kind == kind && f.detected_at >= c.start && f.start < c.end && f.end > c.start
        });
        if let Some(f) = hit {
            o.found += 1;
            o.delays.push(f.detected_at.saturating_sub(c.start) as f64);
            o.onset_errors.push((f.start as f64 - c.start as f64).abs());
            o.end_errors.push(f.end as f64 - c.end as f64);
            // dated from its onset, excluded causally: from its detection on
            assert!(f.start <= f.detected_at, "{f:?}");
            if matches!(kind, FaultKind::BiasDrift | FaultKind::NoiseBurst | FaultKind::ExcessNoise) && f.excluded {
                assert_eq!(f.excluded_from, Some(f.detected_at), "{f:?}");
            }
        }
        for f in &d.faults {
            let during = f.detected_at >= c.start && f.detected_at < c.end + opts.recovery + opts.burst_window;
            if f.gyro != c.gyro && during {
                o.misisolated += 1;
            } else if f.detected_at < c.start || (f.gyro != c.gyro && !during) {
                o.false_alarms += 1;
            }
        }
    }
    o
}

/// Prints the outcome; asserts a detection rate of `min_rate`, no wrong isolation and at
/// most one false alarm per simulated day.
fn check(o: &Outcome, what: &str, min_rate: f64) {
    eprintln!(
        "{} ({what}): found on the right gyro in {} of {}; delay median {} s, p95 {} s; onset error median {} s, \
         p95 {} s; end error median {} s, p95 {} s; wrong gyro {}; false alarms {} in {:.1} simulated days",
        o.kind.name(),
        o.found,
        o.cases,
        quantile(o.delays.clone(), 0.5),
        quantile(o.delays.clone(), 0.95),
        quantile(o.onset_errors.clone(), 0.5),
        quantile(o.onset_errors.clone(), 0.95),
        quantile(o.end_errors.clone(), 0.5),
        quantile(o.end_errors.clone(), 0.95),
        o.misisolated,
        o.false_alarms,
        o.days
    );
    // a slow test's estimated onset is nearer the truth than its detection (measured: 40-48 %
    // of the median delay)
    if matches!(o.kind, FaultKind::BiasDrift | FaultKind::NoiseBurst) {
        let (onset, delay) = (quantile(o.onset_errors.clone(), 0.5), quantile(o.delays.clone(), 0.5));
        assert!(onset <= 0.6 * delay, "{} ({what}): onset error {onset} s against a delay of {delay} s", o.kind.name());
    }
    // a burst is seen to end soon after it does, not once its CUSUM has drained (measured
    // 141-151 s median; 480 s before the end followed the CUSUM's excess)
    if o.kind == FaultKind::NoiseBurst {
        let end = quantile(o.end_errors.clone(), 0.5);
        assert!(end <= 240.0, "{} ({what}): ended a median {end} s after the fault", o.kind.name());
    }
    assert!(o.found as f64 >= min_rate * o.cases as f64, "{} ({what}): {} of {}", o.kind.name(), o.found, o.cases);
    assert_eq!(o.misisolated, 0, "{} ({what}): healthy gyros flagged during the fault", o.kind.name());
    assert!(o.false_alarms as f64 <= o.days.max(1.0), "{} ({what}): {} false alarms", o.kind.name(), o.false_alarms);
}

fn fault(gyro: usize, kind: SimFault, start: f64, duration: Option<f64>) -> Fault {
    Fault { gyro, kind, start_s: start, duration_s: duration }
}

#[test]
fn stuck_dropout_and_saturation_are_found_on_the_right_gyro() {
    let injected = |seed: u64, kind: SimFault, dur: f64| {
        let (gyro, start) = ((seed % 6) as usize, 600 + (seed * 37 % 900) as usize);
        let series = simulate(seed, 2400.0, Profile::Static, vec![fault(gyro, kind, start as f64, Some(dur))]);
        Case { series, gyro, start, end: start + dur as usize }
    };
    check(&campaign(FaultKind::Stuck, 1..=100, |seed| injected(seed, SimFault::Stuck, 300.0)), "300 s", 0.99);
    check(&campaign(FaultKind::Dropout, 1..=100, |seed| injected(seed, SimFault::Dropout, 60.0)), "60 s", 0.99);
    // a rate table whose plateaus go beyond one gyro's range
    let table = Profile::RateTable { rates: vec![0.0, 50.0, 0.0, -50.0], dwell_s: 300.0 };
    let saturation = campaign(FaultKind::Saturation, 1..=100, |seed| {
        let gyro = (seed % 6) as usize;
        let f = fault(gyro, SimFault::Saturation { limit_dps: 40.0 }, 0.0, None);
        Case { series: simulate(seed, 1200.0, table.clone(), vec![f]), gyro, start: 300, end: 1200 }
    });
    check(&saturation, "range 40 deg/s on +-50 deg/s plateaus", 0.99);
}

/// Drifts and bursts injected after the tests' warm-up (the first half hour): 900 s at a
/// random start between 3000 s and 4800 s of a 2 h recording.
#[test]
fn drifts_and_bursts_are_found_on_the_right_gyro() {
    let injected = |seed: u64, kind: SimFault| {
        let (gyro, start) = ((seed % 6) as usize, 3000 + (seed * 37 % 1800) as usize);
        let series = simulate(seed, 7200.0, Profile::Static, vec![fault(gyro, kind, start as f64, Some(900.0))]);
        Case { series, gyro, start, end: start + 900 }
    };
    let drift = |rate: f64| move |seed| injected(seed, SimFault::BiasDrift { rate_dps_per_s: rate });
    let burst = |gain: f64| move |seed| injected(seed, SimFault::NoiseBurst { gain });
    check(&campaign(FaultKind::BiasDrift, 1..=200, drift(3e-4)), "3e-4 deg/s per s", 0.99);
    check(&campaign(FaultKind::NoiseBurst, 1..=200, burst(5.0)), "gain 5", 0.99);
    // weaker faults: the power curve (README), with floors that catch a regression
    check(&campaign(FaultKind::BiasDrift, 201..=300, drift(1e-4)), "1e-4 deg/s per s", 0.6);
    check(&campaign(FaultKind::NoiseBurst, 201..=300, burst(4.0)), "gain 4", 0.95);
    check(&campaign(FaultKind::NoiseBurst, 201..=300, burst(3.0)), "gain 3", 0.8);
}

/// The weak faults of issue 21 (as `benches/detection_power.rs`, whose README table sets
/// them beside an ideal detector): 100 seeds each, a 3 h recording, the fault from a random
/// time between 3000 s and 4800 s to its end. Floors at the figures where they are
/// met, else a little under what is measured (README), so a regression fails.
#[test]
fn weak_faults_are_found_near_the_physical_limit() {
    let injected = |seed: u64, faults: &dyn Fn(usize, f64) -> Vec<Fault>| {
        let (gyro, start) = ((seed % 6) as usize, 3000 + (seed * 37 % 1800) as usize);
        let series = simulate(seed, 10_800.0, Profile::Static, faults(gyro, start as f64));
        Case { series, gyro, start, end: 10_800 }
    };
    let noise = |gain: f64| move |g: usize, s: f64| vec![fault(g, SimFault::NoiseBurst { gain }, s, None)];
    let drift =
        |rate: f64| move |g: usize, s: f64| vec![fault(g, SimFault::BiasDrift { rate_dps_per_s: rate }, s, None)];
    let ramp = |g: usize, s: f64| {
        let mut f = drift(6e-5)(g, s);
        f.push(fault(g, SimFault::NoiseRamp { gain: 2.5, over_s: 300.0 }, s, None));
        f
    };
    // (the noise ramp with its drift is found as a noise burst: in all seeds of the bench)
    let weak = |kind, seeds, make: &dyn Fn(u64) -> Case, what: &str, within_s: f64, share: f64, median_s: f64| {
        let o = campaign(kind, seeds, make);
        let found_within = o.delays.iter().filter(|&&d| d <= within_s).count();
        let median = quantile(o.delays.clone(), 0.5);
        eprintln!(
            "{what}: found in {} of {}, {found_within} within {within_s} s, delay median {median} s, p95 {} s; \
             other gyros flagged {}",
            o.found,
            o.cases,
            quantile(o.delays.clone(), 0.95),
            o.misisolated + o.false_alarms
        );
        assert!(
            found_within as f64 >= share * o.cases as f64,
            "{what}: {found_within} of {} within {within_s} s",
            o.cases
        );
        assert!(median < median_s, "{what}: median delay {median} s");
        // some 9 array-days at 0.1 false alarms per day, 0.9 expected: at most two (measured:
        // 0-2, mostly one seed's healthy gyro whose own bias excursion meets the consensus
        // share of the faulty gyro's drift, README)
        assert!(o.misisolated + o.false_alarms <= 2, "{what}: {} other gyros flagged", o.misisolated + o.false_alarms);
    };
    let (burst, bias) = (FaultKind::NoiseBurst, FaultKind::BiasDrift);
    weak(burst, 1..=100, &|seed| injected(seed, &noise(2.0)), "noise x2", 10_800.0, 0.95, 360.0);
    weak(burst, 101..=200, &|seed| injected(seed, &ramp), "noise to x2.5 over 300 s + drift 6e-5", 600.0, 0.95, 600.0);
    // (found by the CUSUM of the whitened level)
    weak(bias, 201..=300, &|seed| injected(seed, &drift(1e-4)), "drift 1e-4", 1200.0, 0.95, 1200.0);
    // the median under 400 s is not met yet (README)
    weak(bias, 301..=400, &|seed| injected(seed, &drift(2e-4)), "drift 2e-4", 10_800.0, 0.99, 520.0);
    // the issue asks 90 % within 2000 s: not met yet (README)
    weak(bias, 401..=500, &|seed| injected(seed, &drift(5e-5)), "drift 5e-5", 2000.0, 0.75, 2000.0);
}

/// At most the budget of 0.1 false alarms per array-day over 20 fault-free simulated days
/// of four kinds, other seeds than the bench's.
#[test]
fn false_alarms_stay_within_the_budget_on_twenty_fault_free_days() {
    let opts = DetectOptions::default();
    let mut alarms = Vec::new();
    for (number, (what, tweak)) in FAULT_FREE_DAYS.into_iter().enumerate() {
        for day in 0..5 {
            let mut cfg = SimConfig::detection_array(20_000 + 1000 * number as u64 + day, 86_400.0, Vec::new());
            tweak(&mut cfg);
            let d = Detector::run(&opts, &Simulation::new(cfg).unwrap().into_series());
            alarms.extend(d.faults.iter().map(|f| format!("{what}, day {day}: {f:?}")));
        }
    }
    eprintln!("{} false alarms in 20 fault-free days: {alarms:#?}", alarms.len());
    assert!(alarms.len() <= 2, "{alarms:#?}");
}

#[test]
fn no_false_alarms_on_fault_free_data() {
    let opts = DetectOptions::default();
    // simulated days: at most one false alarm in each
    for seed in 1..=4 {
        let s = simulate(100 + seed, 86_400.0, Profile::Static, Vec::new());
        let d = Detector::run(&opts, &s);
        eprintln!("fault-free day {seed}: {} false alarms {:?}", d.faults.len(), d.faults.first());
        assert!(d.faults.len() <= 1, "day {seed}: {:?}", d.faults);
    }
    // none on spans as long as the real recordings (10,000 s)
    for seed in 1..=20 {
        let s = simulate(200 + seed, 10_000.0, Profile::Static, Vec::new());
        let d = Detector::run(&opts, &s);
        assert_eq!(d.faults.len(), 0, "span {seed}: {:?}", d.faults.first());
    }
    // and the real ADIS16405 recordings themselves
    let p = gyrofuse::pipeline::Pipeline::paper();
    for axis in ["x", "y", "z"] {
        let path = common::shared_dir().join(format!("realdata/adis16405_gyro_{axis}.parquet"));
        let got = gyrofuse::ingest::ingest(&path, &p.read_options(), None, p.resample_options()).unwrap();
        let d = Detector::run(&opts, &got.series);
        assert_eq!(d.faults.len(), 0, "{axis}: {:?}", d.faults.first());
    }
}

#[test]
fn a_stuck_gyro_is_kept_out_and_the_fused_arw_stays_within_ten_percent() {
    let opts = DetectOptions::default();
    let ropts = RollingOptions::default();
    let stuck = Fault { gyro: 1, kind: SimFault::Stuck, start_s: 1800.0, duration_s: Some(3600.0) };
    for seed in [3u64, 4, 5] {
        let clean = simulate(seed, 7200.0, Profile::Static, Vec::new());
        let faulty = simulate(seed, 7200.0, Profile::Static, vec![stuck.clone()]);
        let arw = |s: &ModelSeries| {
            let f = run_rolling(s, &ropts);
            figures(f.rate[360..].to_vec(), 1.0).unwrap().arw_deg_sqrt_h.unwrap()
        };
        let d = Detector::run(&opts, &faulty);
        assert!(d.faults.iter().any(|f| f.gyro == 1 && f.kind == FaultKind::Stuck && f.excluded));
        let masked = d.masked(&faulty);
        let (a_clean, a_fixed, a_raw) = (arw(&clean), arw(&masked), arw(&faulty));
        eprintln!("seed {seed}: fused ARW fault-free {a_clean:.3}, stuck gyro excluded {a_fixed:.3}, not excluded {a_raw:.3} deg/sqrt(h)");
        assert!((a_fixed / a_clean - 1.0).abs() < 0.10, "seed {seed}: {a_fixed} vs {a_clean}");
    }
}

#[test]
fn the_run_marks_degraded_rows_and_annotates_the_fault() {
    let d = std::env::temp_dir().join(format!("gyrofuse-detect-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let bin = env!("CARGO_BIN_EXE_gyrofuse");
    let rec = d.join("stuck.parquet");
    let o = Command::new(bin)
        .args(["simulate", "-o", rec.to_str().unwrap(), "--rate", "10", "--average", "1", "--duration", "1800"])
        .args(["--output-rates", "--fault", "3:stuck@900+300", "--seed", "9"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = d.join("out");
    let o = Command::new(bin)
        .args(["run", rec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stuck/report.json")).unwrap()).unwrap();
    let faults = report["faults"].as_array().unwrap();
    let stuck: Vec<_> = faults.iter().filter(|f| f["kind"] == "stuck").collect();
    assert_eq!(stuck.len(), 1, "{faults:?}");
    assert_eq!(stuck[0]["gyro"], "gyro3");
    assert!(stuck[0]["detail"].as_str().unwrap().contains("excluded"));
    assert!(report["detection"]["excluded_samples"]["gyro3"].as_u64().unwrap() >= 295, "{}", report["detection"]);
    // the figures shade it
    assert!(report["figures"]["faults"].as_array().unwrap().iter().any(|f| f["kind"] == "stuck"));
    // fused.parquet says when the array ran on five gyros
    let f = std::fs::File::open(out.join("stuck/fused.parquet")).unwrap();
    let batches: Vec<_> = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
        .unwrap()
        .build()
        .unwrap()
        .map(|b| b.unwrap())
        .collect();
    use arrow_array::cast::AsArray;
    let (mut degraded, mut usable5) = (0, 0);
    for b in &batches {
        let mode = b.column_by_name("mode").unwrap().as_string::<i32>();
        let usable = b.column_by_name("gyros_usable").unwrap().as_primitive::<arrow_array::types::Int32Type>();
        for i in 0..b.num_rows() {
            degraded += (mode.value(i) == "degraded_5_of_6") as usize;
            usable5 += (usable.value(i) == 5) as usize;
        }
    }
    assert!(degraded >= 295 && usable5 >= degraded, "{degraded} degraded rows, {usable5} with 5 gyros");
    let _ = std::fs::remove_dir_all(Path::new(&d));
}

fn reference_series() -> ModelSeries {
    let rates = common::paper_rates();
    let len = rates[0].len();
    ModelSeries {
        gyros: (1..=6).map(|g| format!("gyro{g}")).collect(),
        rate_hz: 1.0,
        timestamps: (0..len as i64).map(|t| 1_433_145_600_000_000_000 + t * 1_000_000_000).collect(),
        rates: rates.into_iter().map(Into::into).collect(),
        segments: vec![Segment { start: 0, end: len }],
        temperatures: None,
    }
}

/// The reference's faulty gyro 4 (bias ramp and noise growing to 3x from t = 1000 s) is
/// flagged within 300 s and kept out to the end; no other gyro is flagged.
#[test]
fn the_reference_fault_is_found_within_300_s() {
    let d = Detector::run(&DetectOptions::default(), &reference_series());
    let hit = d
        .faults
        .iter()
        .find(|f| f.gyro == 3 && matches!(f.kind, FaultKind::BiasDrift | FaultKind::NoiseBurst))
        .expect("gyro 4 flagged");
    eprintln!(
        "reference gyro 4: {} at row {} ({} s after the fault), z {:.1} over {:.1}, span to {}",
        hit.kind.name(),
        hit.detected_at,
        hit.detected_at as i64 - 1000,
        hit.peak_z,
        hit.threshold,
        hit.end
    );
    assert!(hit.detected_at >= 1000 && hit.detected_at <= 1300, "{hit:?}");
    assert_eq!(hit.end, 3600, "gyro 4 stays excluded to the end: {hit:?}");
    assert!(d.faults.iter().all(|f| f.gyro == 3), "{:?}", d.faults);
    // the health summary: gyro 4 reached its alarm level, the healthy ones stayed below it
    for (g, h) in d.health.iter().enumerate() {
        eprintln!(
            "gyro {}: drift {:.2} at {:?}, burst {:.2} at {:?}",
            g + 1,
            h.drift,
            h.drift_row,
            h.burst,
            h.burst_row
        );
        let (_, worst) = h.worst();
        assert!(if g == 3 { worst >= 1.0 } else { worst < 1.0 && worst > 0.0 }, "gyro {}: {h:?}", g + 1);
    }
    let at = d.health[3].burst_row.max(d.health[3].drift_row).expect("gyro 4's tests ran");
    assert!(at >= 1000, "gyro 4's largest statistic is in its fault, at row {at}");
}

/// `fit_failure`: a window whose GARCH fit did not converge is annotated on that gyro over
/// that window (the annotation of the estimation's own status).
#[test]
fn a_window_that_did_not_converge_is_annotated_fit_failure() {
    let s = simulate(11, 1200.0, Profile::Static, Vec::new());
    let mut f = run_rolling(&s, &RollingOptions::default());
    assert!(gyrofuse::report::faults::from_fusion(&s, &f.windows, false).is_empty());
    let w = 3;
    f.windows[w].gyros[2].converged = false;
    let faults = gyrofuse::report::faults::from_fusion(&s, &f.windows, false);
    assert_eq!(faults.len(), 1, "{faults:?}");
    let a = &faults[0];
    assert_eq!((a.gyro.as_str(), a.kind.as_str()), ("gyro3", "fit_failure"));
    assert_eq!((a.start_ns, a.end_ns), (s.boundary_ns(f.windows[w].start), s.boundary_ns(f.windows[w].end)));
}

/// The streaming path (rows pushed in pieces, shards cut from the final rows as they come)
/// gives the same faults and exclusions as one pass, and masking in place then restoring
/// gives the masked copy and then the recording back.
#[test]
fn streaming_detection_equals_the_whole_series_pass() {
    let faults =
        vec![fault(1, SimFault::Stuck, 700.0, Some(200.0)), fault(4, SimFault::NoiseBurst { gain: 6.0 }, 2500.0, None)];
    let s = simulate(5, 3600.0, Profile::Static, faults);
    let opts = DetectOptions::default();
    let whole = Detector::run(&opts, &s);
    let mut d = Detector::new(&opts, s.gyros.len(), s.rate_hz);
    let mut decided = vec![Vec::new(); s.gyros.len()];
    for end in (0..s.len()).step_by(317).skip(1).chain([s.len()]) {
        let part = ModelSeries {
            gyros: s.gyros.clone(),
            rate_hz: s.rate_hz,
            timestamps: s.timestamps.slice(0..end),
            rates: s.rates.iter().map(|r| r[..end].to_vec().into()).collect(),
            segments: vec![Segment { start: 0, end }],
            temperatures: None,
        };
        d.push(&part);
        // what was final then stays so
        for (g, col) in decided.iter_mut().enumerate() {
            col.extend(d.excluded()[g].range(col.len()..d.final_rows()));
        }
    }
    let found = d.finish();
    assert_eq!(format!("{:?}", found.faults), format!("{:?}", whole.faults)); // NaN statistics of the exact tests
    assert!(whole.faults.iter().any(|f| f.gyro == 1) && whole.faults.iter().any(|f| f.gyro == 4), "{:?}", whole.faults);
    assert_eq!(found.excluded, whole.excluded);
    for (g, col) in decided.iter().enumerate() {
        assert_eq!(
            *col,
            whole.excluded[g].range(0..col.len()).collect::<Vec<_>>(),
            "gyro {g}: a final decision changed"
        );
    }
    let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    let want = whole.masked(&s);
    let mut m = s.clone();
    let held = found.mask(&mut m);
    assert!((0..s.gyros.len()).all(|g| same(&m.rates[g][..], &want.rates[g][..])));
    assert!(m.rates[1][..].iter().any(|v| v.is_nan()), "the stuck gyro is masked");
    held.restore(&mut m);
    assert!((0..s.gyros.len()).all(|g| same(&m.rates[g][..], &s.rates[g][..])));
}

/// A fault's estimated onset is never dated back across a gap: after two hours without
/// data, a gyro whose bias steps 100 s into the new segment (before its statistics have
/// a window again) is dated from its detection there, not from its last calm sample
/// before the gap.
#[test]
fn an_onset_is_not_dated_back_across_a_gap() {
    let mut s = simulate(8, 7200.0, Profile::Static, Vec::new());
    let base = s.timestamps.get(0).unwrap();
    s.timestamps = (0..7200i64).map(|t| base + (t + if t >= 3600 { 7200 } else { 0 }) * 1_000_000_000).collect();
    s.segments = vec![Segment { start: 0, end: 3600 }, Segment { start: 3600, end: 7200 }];
    for t in 3700..7200 {
        s.rates[2][t] += 0.3;
    }
    let d = Detector::run(&DetectOptions::default(), &s);
    let drift = d.faults.iter().find(|f| f.gyro == 2 && f.kind == FaultKind::BiasDrift).expect("the step");
    eprintln!("drift from {} detected at {}", drift.start, drift.detected_at);
    // (dated from the gap's first row, 3600, it would start 100 s before the step)
    assert!(drift.start > 3650 && drift.start <= drift.detected_at, "{drift:?}");
}

/// A doubled noise is found by the burst test's CUSUM, and its annotation says so (the
/// statistic and threshold are accumulated excess, not a window's sigma).
#[test]
fn a_doubled_noise_is_annotated_as_found_by_the_cusum() {
    let f = fault(2, SimFault::NoiseBurst { gain: 2.0 }, 3000.0, None);
    let s = simulate(7, 10_800.0, Profile::Static, vec![f]);
    let d = Detector::run(&DetectOptions::default(), &s);
    let hit = d.faults.iter().find(|f| f.gyro == 2 && f.kind == FaultKind::NoiseBurst).expect("found");
    assert!(hit.cumulative && hit.peak_z >= hit.threshold, "{hit:?}");
    let notes = gyrofuse::report::faults::from_detection(&s, &d);
    let detail = &notes.iter().find(|n| n.gyro == "gyro3").expect("annotated").detail;
    assert!(detail.contains("CUSUM reached"), "{detail}");
    assert!(d.faults.iter().all(|f| f.gyro == 2), "{:?}", d.faults);
}

/// Drifts already there while the tests learn what healthy is (from a random time in the
/// first 1500 s of a 2 h recording), on arrays of six and four gyros: the healthy spread is
/// the others' without the gyro that moves most (`detect::pool`), so the drift is found,
/// on the right gyro, and the others are not flagged for its share in their consensus.
/// Measured: all 160 found, 154 within the time asked here, none elsewhere. (Before, a
/// drift in a small array was learned as the spread of all: of the four-gyro cases, 3 of
/// 40 were found at 2e-4 and none at 2e-3.)
#[test]
fn drifts_from_the_first_minutes_are_found_on_the_right_gyro() {
    let injected = |seed: u64, n_gyros: usize, rate: f64| {
        let (gyro, start) = ((seed % n_gyros as u64) as usize, (seed * 37 % 1500) as usize);
        let kind = SimFault::BiasDrift { rate_dps_per_s: rate };
        let faults = vec![fault(gyro, kind, start as f64, None)];
        let cfg = SimConfig { n_gyros, ..SimConfig::detection_array(seed, 7200.0, faults) };
        Case { series: Simulation::new(cfg).unwrap().into_series(), gyro, start, end: 7200 }
    };
    for (n_gyros, rate, seeds, within_s) in [
        (6, 2e-4, 1..=40, 2400.0),
        (6, 1e-4, 41..=80, 3600.0),
        (4, 2e-4, 81..=120, 2400.0),
        (4, 2e-3, 121..=160, 2400.0),
    ] {
        let o = campaign(FaultKind::BiasDrift, seeds, |seed| injected(seed, n_gyros, rate));
        let found_within = o.delays.iter().filter(|&&d| d <= within_s).count();
        eprintln!(
            "{n_gyros} gyros, drift {rate} from the start: found in {} of {}, {found_within} within {within_s} s, \
             delay median {} s, max {} s; other gyros flagged {}",
            o.found,
            o.cases,
            quantile(o.delays.clone(), 0.5),
            quantile(o.delays.clone(), 1.0),
            o.misisolated + o.false_alarms
        );
        assert_eq!(o.found, o.cases, "{n_gyros} gyros, drift {rate}");
        assert!(found_within as f64 >= 0.8 * o.cases as f64, "{n_gyros} gyros, drift {rate}: {found_within} in time");
        assert_eq!(o.misisolated + o.false_alarms, 0, "{n_gyros} gyros, drift {rate}: others flagged");
    }
}

#[test]
fn a_gyro_noisy_from_its_first_sample_is_found_against_its_peers() {
    // (the burst test cannot see it: the gyro's own history is noisy from the start)
    let injected = |seed: u64, n_gyros: usize, gain: f64| {
        let gyro = (seed % n_gyros as u64) as usize;
        let faults = vec![fault(gyro, SimFault::NoiseBurst { gain }, 0.0, None)];
        let cfg = SimConfig { n_gyros, ..SimConfig::detection_array(seed, 3600.0, faults) };
        Case { series: Simulation::new(cfg).unwrap().into_series(), gyro, start: 0, end: 3600 }
    };
    for (n_gyros, gain, seeds) in [(6, 3.0, 1..=30), (4, 3.0, 31..=60), (3, 3.0, 61..=80), (6, 2.5, 81..=110)] {
        let o = campaign(FaultKind::ExcessNoise, seeds, |seed| injected(seed, n_gyros, gain));
        eprintln!(
            "{n_gyros} gyros, gyro noise x{gain} from the start: found in {} of {}, delay median {} s, max {} s; \
             other gyros flagged {}",
            o.found,
            o.cases,
            quantile(o.delays.clone(), 0.5),
            quantile(o.delays.clone(), 1.0),
            o.misisolated + o.false_alarms
        );
        assert_eq!(o.found, o.cases, "{n_gyros} gyros, x{gain}");
        // found once the test speaks, its window full (1800 samples)
        assert!(quantile(o.delays.clone(), 1.0) <= 1900.0, "{n_gyros} gyros, x{gain}: {:?}", o.delays);
        assert_eq!(o.misisolated + o.false_alarms, 0, "{n_gyros} gyros, x{gain}: others flagged");
    }
}

#[test]
fn healthy_gyros_of_unequal_noise_are_not_flagged_against_their_peers() {
    // units of one model differ: here by 0.7x to 1.4x the median's noise, for whole days
    for seed in 1..=4 {
        let gains = [0.7, 1.0, 1.4, 0.85, 1.2, 1.0];
        let faults = (0..6).map(|g| fault(g, SimFault::NoiseBurst { gain: gains[(g + seed as usize) % 6] }, 0.0, None));
        let s = simulate(300 + seed, 86_400.0, Profile::Static, faults.collect());
        let d = Detector::run(&DetectOptions::default(), &s);
        let peers: Vec<_> = d.faults.iter().filter(|f| f.kind == FaultKind::ExcessNoise).collect();
        assert!(peers.is_empty(), "day {seed}: {peers:?}");
    }
}

#[test]
fn a_noisy_gyro_stays_flagged_across_its_dropouts() {
    // a missing sample ends nothing but the dropout: the excess noise resumes with it
    let faults = vec![fault(2, SimFault::NoiseBurst { gain: 3.0 }, 0.0, None)];
    let mut s = simulate(77, 7200.0, Profile::Static, faults);
    for t in (2500..7200).step_by(1000) {
        s.rates[2][t] = f64::NAN;
    }
    let d = Detector::run(&DetectOptions::default(), &s);
    let kinds: Vec<(usize, FaultKind)> = d.faults.iter().map(|f| (f.gyro, f.kind)).collect();
    assert!(
        kinds.iter().all(|&(g, k)| g == 2 && matches!(k, FaultKind::ExcessNoise | FaultKind::Dropout)),
        "{kinds:?}"
    );
    let first = d.faults.iter().find(|f| f.kind == FaultKind::ExcessNoise).expect("found").detected_at;
    assert!(first < 1900, "{:?}", d.faults);
    let kept: Vec<usize> = (first..s.len()).filter(|&t| !d.excluded[2].get(t)).collect();
    assert!(kept.is_empty(), "gyro 2 back in the fusion at {kept:?}");
}
