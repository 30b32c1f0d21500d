//! Detection power near the physical limit (`cargo bench --bench detection_power`): the
//! weak faults of issue 21 injected into the standard simulated arrays (6 gyros, 10 Hz
//! averaged to 1 Hz, no temperature channel), each campaign beside the delay of an ideal
//! detector at the same false-alarm budget, then fault-free days of several kinds with
//! their false alarms.
//!
//! A fault starts at a random time between 3000 s and 4800 s of a 3 h recording (after the
//! tests' warm-up) and lasts to its end, on gyro `seed % 6`. Found: a `bias_drift` or
//! `noise_burst` fault on that gyro detected after the start. The ideal detectors know the
//! true noise model: for a variance change, the CUSUM of the exact likelihood ratio of the
//! parity deviation's white noise (its delay the log of the false-alarm period over the
//! Kullback-Leibler rate, accumulated while a ramp grows); for a drift, the accumulated
//! drift against the gyro's own bias wander (the time at which the drift reaches the
//! alarm level times the measured spread of the deviation's one-minute level about its
//! level over the hour before). `GYROFUSE_BENCH_SEEDS` sets the seeds per campaign
//! (default 100), `GYROFUSE_BENCH_DAYS` the fault-free days per kind (default 5),
//! `GYROFUSE_BENCH_DETECT` other `[detect]` settings (TOML, e.g. `burst_window = 60`), and
//! `GYROFUSE_BENCH_CASES` which fault campaigns to run (their numbers in the table, from 1,
//! comma-separated; default all).

use gyrofuse::detect::threshold::upcrossing_level;
use gyrofuse::detect::{DetectOptions, Detected, Detection, Detector, FaultKind, Thresholds};
use gyrofuse::series::ModelSeries;
use gyrofuse::simulate::{Fault, FaultKind as SimFault, SimConfig, Simulation, FAULT_FREE_DAYS};

const N: usize = 6;
const DURATION: f64 = 10_800.0;

fn series(cfg: SimConfig) -> ModelSeries {
    Simulation::new(cfg).unwrap().into_series()
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// A weak fault: what is injected (from `start`, on one gyro) and the ideal delay.
struct Case {
    name: &'static str,
    faults: fn(usize, f64) -> Vec<Fault>,
    /// The figure: delay within which it must be found (and how often), or the
    /// median delay (`None` share).
    target: (&'static str, f64, Option<f64>),
    ideal: fn(&Ideal) -> f64,
}

/// What an ideal detector needs: the false-alarm period of one test, the per-gyro white
/// variance share of the parity deviation, and the spread of its level against its past.
struct Ideal {
    log_period: f64,
    /// The alarm level of a level difference, in standard deviations.
    z: f64,
    /// The spread of the one-minute level of the deviation about the hour before, deg/s.
    level_sd: f64,
}

impl Ideal {
    /// The variance ratio of the parity deviation's white noise when one gyro's is
    /// `gain^2` times larger (the common mode cancels; the others' mean adds `1 / (n-1)`).
    fn ratio(gain: f64) -> f64 {
        let o = 1.0 / (N as f64 - 1.0);
        (gain * gain + o) / (1.0 + o)
    }

    fn kl(r: f64) -> f64 {
        0.5 * (r - 1.0 - r.ln())
    }

    /// Seconds until the accumulated Kullback-Leibler information of the noise gain
    /// `gain(t)` reaches the CUSUM threshold.
    fn variance_delay(&self, gain: impl Fn(f64) -> f64) -> f64 {
        let mut info = 0.0;
        for t in 0..100_000 {
            info += Self::kl(Self::ratio(gain(t as f64)));
            if info >= self.log_period {
                return t as f64 + 1.0;
            }
        }
        f64::INFINITY
    }

    /// Seconds until a drift of `rate` deg/s per s reaches the alarm level of the level
    /// difference.
    fn drift_delay(&self, rate: f64) -> f64 {
        self.z * self.level_sd / rate
    }
}

fn drift(gyro: usize, start: f64, rate: f64) -> Fault {
    Fault { gyro, kind: SimFault::BiasDrift { rate_dps_per_s: rate }, start_s: start, duration_s: None }
}

fn noise(gyro: usize, start: f64, gain: f64) -> Fault {
    Fault { gyro, kind: SimFault::NoiseBurst { gain }, start_s: start, duration_s: None }
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "white noise x2 (variance x4), abrupt",
            faults: |g, s| vec![noise(g, s, 2.0)],
            target: ("found, median delay < 300 s", 0.95, None),
            ideal: |i| i.variance_delay(|_| 2.0),
        },
        Case {
            name: "white noise x1.5, abrupt",
            faults: |g, s| vec![noise(g, s, 1.5)],
            target: ("power figure", 0.0, None),
            ideal: |i| i.variance_delay(|_| 1.5),
        },
        Case {
            name: "noise to x2.5 over 300 s + drift 6e-5",
            faults: |g, s| {
                let ramp = SimFault::NoiseRamp { gain: 2.5, over_s: 300.0 };
                vec![Fault { gyro: g, kind: ramp, start_s: s, duration_s: None }, drift(g, s, 6e-5)]
            },
            target: ("within 600 s", 0.95, Some(600.0)),
            ideal: |i| i.variance_delay(|t| 1.0 + 1.5 * (t / 300.0).min(1.0)).min(i.drift_delay(6e-5)),
        },
        Case {
            name: "drift 1e-4 deg/s per s",
            faults: |g, s| vec![drift(g, s, 1e-4)],
            target: ("within 1200 s", 0.95, Some(1200.0)),
            ideal: |i| i.drift_delay(1e-4),
        },
        Case {
            name: "drift 5e-5 deg/s per s",
            faults: |g, s| vec![drift(g, s, 5e-5)],
            target: ("within 2000 s", 0.90, Some(2000.0)),
            ideal: |i| i.drift_delay(5e-5),
        },
        Case {
            name: "drift 2e-4 deg/s per s",
            faults: |g, s| vec![drift(g, s, 2e-4)],
            target: ("median delay < 400 s", 0.0, None),
            ideal: |i| i.drift_delay(2e-4),
        },
    ]
}

/// The spread of each gyro's one-minute parity level about its level over the hour
/// before, on fault-free simulations (pooled over gyros and seeds).
fn level_sd(seeds: u64) -> f64 {
    let (w, r) = (60usize, 3600usize);
    let mut d2 = Vec::new();
    for seed in 0..seeds {
        let s = series(SimConfig::detection_array(900 + seed, DURATION, Vec::new()));
        let y: Vec<Vec<f64>> = s.rates.iter().map(|c| (0..s.len()).map(|t| c[t]).collect()).collect();
        for g in 0..N {
            let e: Vec<f64> = (0..s.len())
                .map(|t| y[g][t] - (0..N).filter(|&k| k != g).map(|k| y[k][t]).sum::<f64>() / 5.0)
                .collect();
            let mean = |a: usize, b: usize| e[a..b].iter().sum::<f64>() / (b - a) as f64;
            for t in (r + w..e.len()).step_by(w) {
                d2.push((mean(t - w, t) - mean(t - w - r, t - w)).powi(2));
            }
        }
    }
    (d2.iter().sum::<f64>() / d2.len() as f64).sqrt()
}

/// One fault, for the bench's log of alarms it did not expect.
fn alarm(f: &Detected) -> String {
    let by = if f.cumulative { "its CUSUM" } else { "its window" };
    format!("gyro {} {} detected at {} s by {by}", f.gyro + 1, f.kind.name(), f.detected_at)
}

fn main() {
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    let env = |k: &str, d: u64| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let (seeds, days) = (env("GYROFUSE_BENCH_SEEDS", 100), env("GYROFUSE_BENCH_DAYS", 5));
    let opts: DetectOptions = match std::env::var("GYROFUSE_BENCH_DETECT") {
        Ok(t) => toml::from_str(&t).expect("GYROFUSE_BENCH_DETECT: [detect] settings as TOML"),
        Err(_) => DetectOptions::default(),
    };
    let rate = Thresholds::test_rate(&opts, N, 1.0);
    let ideal = Ideal { log_period: (1.0 / rate).ln(), z: upcrossing_level(rate / 2.0, 60), level_sd: level_sd(10) };
    println!(
        "false-alarm budget {} per array-day: {rate:.2e} per gyro, test and sample (ln period {:.1}); \
         drift: level sd {:.4} deg/s, alarm at {:.2} sd",
        opts.false_alarms_per_day, ideal.log_period, ideal.level_sd, ideal.z
    );
    println!(
        "| fault | ideal delay | found | within target | delay median / p95 | kinds | wrong gyro | early alarms |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let chosen: Option<Vec<usize>> = std::env::var("GYROFUSE_BENCH_CASES")
        .ok()
        .map(|v| v.split(',').filter_map(|c| c.trim().parse().ok()).collect());
    for (number, case) in cases().into_iter().enumerate() {
        if chosen.as_ref().is_some_and(|c| !c.contains(&(number + 1))) {
            continue;
        }
        let (mut found, mut within, mut wrong, mut early) = (0, 0, 0, 0);
        let (mut delays, mut kinds) = (Vec::new(), [0usize; 2]);
        for seed in 1..=seeds {
            let (gyro, start) = ((seed % N as u64) as usize, 3000 + (seed * 37 % 1800) as usize);
            let s = series(SimConfig::detection_array(seed, DURATION, (case.faults)(gyro, start as f64)));
            let d: Detection = Detector::run(&opts, &s);
            let statistical = |k: FaultKind| matches!(k, FaultKind::BiasDrift | FaultKind::NoiseBurst);
            let hit = d.faults.iter().find(|f| f.gyro == gyro && statistical(f.kind) && f.detected_at >= start);
            if let Some(f) = hit {
                found += 1;
                let delay = (f.detected_at - start) as f64;
                delays.push(delay);
                within += case.target.2.is_none_or(|t| delay <= t) as usize;
                kinds[(f.kind == FaultKind::NoiseBurst) as usize] += 1;
            }
            for f in d.faults.iter().filter(|f| f.gyro != gyro && f.detected_at >= start) {
                wrong += 1;
                let found = hit.map(|h| h.detected_at);
                eprintln!(
                    "wrong gyro (case {}, seed {seed}, fault on gyro {} from {start} s, found at {found:?}): {}",
                    number + 1,
                    gyro + 1,
                    alarm(f)
                );
            }
            for f in d.faults.iter().filter(|f| f.detected_at < start) {
                early += 1;
                eprintln!("early alarm (case {}, seed {seed}): {}", number + 1, alarm(f));
            }
        }
        println!(
            "| {} | {:.0} s | {found} of {seeds} | {within} ({}) | {:.0} / {:.0} s | drift {}, burst {} | {wrong} | {early} |",
            case.name,
            (case.ideal)(&ideal),
            case.target.0,
            quantile(delays.clone(), 0.5),
            quantile(delays, 0.95),
            kinds[0],
            kinds[1]
        );
    }
    // fault-free days of several kinds
    println!("\n| fault-free days | days | false alarms | per array-day | gyros' largest statistic (median / max, of the alarm level) | largest noise ratio to the peers (excess_noise's limit 2) |");
    println!("|---|---|---|---|---|---|");
    for (number, (what, tweak)) in FAULT_FREE_DAYS.into_iter().enumerate() {
        let mut alarms = 0;
        let (mut peaks, mut peer) = (Vec::new(), 0.0f64);
        for day in 0..days {
            // (independent days: each kind its own seeds)
            let mut cfg = SimConfig::detection_array(5000 + 1000 * number as u64 + day, 86_400.0, Vec::new());
            tweak(&mut cfg);
            let d = Detector::run(&opts, &series(cfg));
            alarms += d.faults.len();
            for f in &d.faults {
                eprintln!("false alarm ({what}, day {day}): {}", alarm(f));
            }
            peaks.extend(d.health.iter().map(|h| h.worst().1));
            // (health holds (r - 1) / (limit - 1))
            let limit = opts.peer_noise_ratio;
            peer = peer.max(d.health.iter().map(|h| 1.0 + h.peer * (limit - 1.0)).fold(0.0, f64::max));
        }
        println!(
            "| {what} | {days} | {alarms} | {:.2} | {:.2} / {:.2} | {peer:.2} |",
            alarms as f64 / days as f64,
            quantile(peaks.clone(), 0.5),
            quantile(peaks, 1.0)
        );
    }
}
