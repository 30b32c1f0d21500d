//! `gyrofuse simulate -o FILE`

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args as ClapArgs;
use gyrofuse::io::{self, AtomicPath, Format, WriteOptions};
use gyrofuse::simulate::board::{BoardConfig, BoardSimulation, Mountings};
use gyrofuse::simulate::{Fault, FaultKind, Profile, SimConfig, Simulation};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::convert::McapLayoutArg;
use super::UsageError;

/// Arguments of `simulate`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Output recording; the extension (.parquet, .mcap, .csv) picks the format.
    #[arg(short, long)]
    output: PathBuf,
    /// Number of gyros.
    #[arg(long, default_value_t = 6)]
    gyros: usize,
    /// A board of this many three-axis IMUs instead (columns <imu>_x_rate ... in deg/s in
    /// each IMU's sensor frame, accelerometers <imu>_x_acc ... in m/s^2; the mountings in
    /// <stem>.calibration.toml; the motion of --profile about body z).
    #[arg(long, value_name = "N", conflicts_with_all = ["gyros", "output_rates", "calibration_out", "reference"])]
    imus: Option<usize>,
    /// With --imus: how the IMUs are mounted.
    #[arg(long, value_enum, default_value = "random", requires = "imus")]
    mounting: MountingArg,
    /// With --imus: IMUs without accelerometers.
    #[arg(long, requires = "imus")]
    no_accelerometers: bool,
    /// With --imus: also write each body axis' array as a co-axial recording,
    /// <stem>.body_x.<ext> ... (what a three-axis run of the board must reproduce).
    #[arg(long, requires = "imus")]
    body_frame: bool,
    /// Sample rate of the simulated signal, Hz.
    #[arg(long, default_value_t = 200.0)]
    rate: f64,
    /// Duration, s.
    #[arg(long, default_value_t = 3600.0)]
    duration: f64,
    /// Seed of all random streams.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Time of the first sample (RFC 3339).
    #[arg(long, default_value = "2015-06-01T08:00:00Z")]
    start: String,
    /// Write rates in deg/s instead of voltages.
    #[arg(long)]
    output_rates: bool,
    /// Leave out the temperature channels.
    #[arg(long)]
    no_temperature: bool,
    /// Block-average the output over this many seconds (e.g. 1 for the paper's 1-Hz data).
    #[arg(long, value_name = "S")]
    average: Option<f64>,
    /// Angle random walk, deg/sqrt(h).
    #[arg(long, default_value_t = 1.8)]
    arw: f64,
    /// Bias instability, deg/h.
    #[arg(long, default_value_t = 40.0)]
    bias_instability: f64,
    /// Rate random walk, deg/h/sqrt(h).
    #[arg(long, default_value_t = 3.0)]
    rrw: f64,
    /// GARCH-like alpha,beta of the noise variance (per second), as `0.1,0.85` or
    /// `0.1 0.85`.
    #[arg(long, value_name = "ALPHA,BETA", value_delimiter = ',', num_args = 1..=2, default_values_t = [0.12, 0.80])]
    garch: Vec<f64>,
    /// Share of the white-noise variance common to all gyros.
    #[arg(long, default_value_t = 0.3)]
    common_mode: f64,
    /// True rate: static, ratetable:R1,R2,...@DWELL_S, sine:AMP_DPS@FREQ_HZ or
    /// vehicle:PEAK_DPS@BANDWIDTH_HZ (band-limited random motion like a vehicle's yaw).
    #[arg(long, default_value = "static")]
    profile: String,
    /// Inject a fault: GYRO:KIND[:VALUE]@START_S[+DURATION_S], KIND one of bias_drift:DPS_PER_S,
    /// noise_burst:GAIN, noise_ramp:GAIN/SECONDS (rising to GAIN), stuck, dropout,
    /// saturation:LIMIT_DPS (gyros numbered from 1; several faults on one gyro add up).
    #[arg(long, value_name = "SPEC")]
    fault: Vec<String>,
    /// How MCAP output carries the gyros (default array-cdr; imu for a board).
    #[arg(long, value_enum)]
    mcap_layout: Option<McapLayoutArg>,
    /// Where to write the exact calibration of the voltages (default: beside the output,
    /// `<stem>.calibration.toml`; only for voltage output).
    #[arg(long, value_name = "FILE")]
    calibration_out: Option<PathBuf>,
    /// Write every drawn parameter as JSON here.
    #[arg(long, value_name = "FILE")]
    truth_out: Option<PathBuf>,
    /// Also write the true rate as a recording of its own (.parquet or .csv, one column
    /// `true_rate` in deg/s at the output's timestamps), for `gyrofuse run --truth FILE`.
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// Overwrite existing outputs.
    #[arg(long)]
    force: bool,
}

/// `--mounting`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum MountingArg {
    /// every IMU aligned with the body
    Aligned,
    /// each IMU at its own random orientation
    Random,
}

fn parse_profile(s: &str) -> Result<Profile, String> {
    if s == "static" {
        return Ok(Profile::Static);
    }
    let bad = || {
        format!(
            "bad --profile '{s}': use static, ratetable:R1,R2,...@DWELL_S, sine:AMP_DPS@FREQ_HZ or \
             vehicle:PEAK_DPS@BANDWIDTH_HZ"
        )
    };
    let (kind, rest) = s.split_once(':').ok_or_else(bad)?;
    let (a, b) = rest.split_once('@').ok_or_else(bad)?;
    match kind {
        "ratetable" => Ok(Profile::RateTable {
            rates: a.split(',').map(|r| r.trim().parse::<f64>().map_err(|_| bad())).collect::<Result<_, _>>()?,
            dwell_s: b.parse().map_err(|_| bad())?,
        }),
        "sine" => Ok(Profile::Sine {
            amplitude_dps: a.parse().map_err(|_| bad())?,
            frequency_hz: b.parse().map_err(|_| bad())?,
        }),
        "vehicle" => Ok(Profile::Vehicle {
            peak_dps: a.parse().map_err(|_| bad())?,
            bandwidth_hz: b.parse().map_err(|_| bad())?,
        }),
        _ => Err(bad()),
    }
}

fn parse_fault(s: &str) -> Result<Fault, String> {
    let bad = |why: &str| format!("bad --fault '{s}': {why} (GYRO:KIND[:VALUE]@START_S[+DURATION_S])");
    let (head, when) = s.split_once('@').ok_or_else(|| bad("missing @START"))?;
    let (gyro, kind) = head.split_once(':').ok_or_else(|| bad("missing GYRO:"))?;
    let gyro: usize = gyro.parse().map_err(|_| bad("GYRO must be a number from 1"))?;
    if gyro == 0 {
        return Err(bad("gyros are numbered from 1"));
    }
    let (start, dur) = when.split_once('+').map_or((when, None), |(a, b)| (a, Some(b)));
    Ok(Fault {
        gyro: gyro - 1,
        kind: FaultKind::parse(kind)?,
        start_s: start.parse().map_err(|_| bad("START_S must be a number"))?,
        duration_s: dur.map(|d| d.parse().map_err(|_| bad("DURATION_S must be a number"))).transpose()?,
    })
}

pub fn run(args: Args) -> Result<ExitCode> {
    let format = Format::from_path(&args.output).ok_or_else(|| {
        UsageError(format!("{}: unknown output format (use .parquet, .mcap or .csv)", args.output.display()))
    })?;
    let start_ns = io::csv::parse_timestamp(&args.start).map_err(|e| UsageError(format!("--start: {e}")))?;
    let &[alpha, beta] = args.garch.as_slice() else {
        return Err(UsageError(format!("--garch takes ALPHA,BETA (two numbers), got {:?}", args.garch)).into());
    };
    let cfg = SimConfig {
        seed: args.seed,
        n_gyros: args.gyros,
        rate_hz: args.rate,
        duration_s: args.duration,
        start_ns,
        voltage: !args.output_rates,
        temperature: !args.no_temperature,
        average_s: args.average,
        arw_deg_sqrt_h: args.arw,
        bias_instability_deg_h: args.bias_instability,
        rrw_deg_h_sqrt_h: args.rrw,
        garch: (alpha, beta),
        common_mode_fraction: args.common_mode,
        profile: parse_profile(&args.profile).map_err(UsageError)?,
        faults: args.fault.iter().map(|f| parse_fault(f)).collect::<Result<_, _>>().map_err(UsageError)?,
        ..SimConfig::default()
    };
    let reference_format = match &args.reference {
        Some(path) => match Format::from_path(path) {
            Some(f @ (Format::Parquet | Format::Csv)) => Some(f),
            _ => {
                return Err(UsageError(format!(
                    "--reference {}: write the true rate as .parquet or .csv (a table: `run --truth` reads a column)",
                    path.display()
                ))
                .into())
            }
        },
        None => None,
    };
    if let Some(imus) = args.imus {
        let cfg = SimConfig { n_gyros: imus, voltage: false, temperature: false, ..cfg };
        return run_board(&args, format, cfg);
    }
    let mut sim = Simulation::new(cfg).map_err(UsageError)?;
    let cal_out = if sim.layout().gyros[0].quantity == gyrofuse::series::Quantity::Voltage {
        Some(args.calibration_out.clone().unwrap_or_else(|| {
            let stem = args.output.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            args.output.with_file_name(format!("{stem}.calibration.toml"))
        }))
    } else {
        None
    };
    let outputs = [Some(&args.output), cal_out.as_ref(), args.truth_out.as_ref(), args.reference.as_ref()];
    for p in outputs.into_iter().flatten() {
        if p.exists() && !args.force {
            return Err(UsageError(format!("{} exists; pass --force to overwrite", p.display())).into());
        }
    }
    let target = AtomicPath::new(&args.output);
    let mut writer = io::create(
        target.tmp(),
        format,
        sim.layout(),
        &sim.metadata(),
        &WriteOptions { mcap: args.mcap_layout.unwrap_or(McapLayoutArg::ArrayCdr).into() },
    )
    .map_err(|e| io::IoError::new(&args.output, e.kind))?;
    let reference_target = args.reference.as_deref().map(AtomicPath::new);
    let mut reference = match (&reference_target, reference_format) {
        (Some(t), Some(f)) => Some(
            io::create(t.tmp(), f, &Simulation::reference_layout(), &sim.metadata(), &WriteOptions::default())
                .map_err(|e| io::IoError::new(t.dest(), e.kind))?,
        ),
        _ => None,
    };
    let total = (args.duration * sim.output_rate_hz()).round() as u64;
    let bar = progress(total);
    let mut rows = 0u64;
    while let Some((b, truth)) = sim.next_batch_with_truth(io::source::BATCH_ROWS) {
        writer.write(&b).map_err(|e| io::IoError::new(&args.output, e.kind))?;
        if let (Some(w), Some(t)) = (reference.as_mut(), &reference_target) {
            w.write(&Simulation::reference_batch(&b, truth)).map_err(|e| io::IoError::new(t.dest(), e.kind))?;
        }
        rows += b.len() as u64;
        bar.set_position(rows);
    }
    bar.finish_and_clear();
    writer.finish().map_err(|e| io::IoError::new(&args.output, e.kind))?;
    target.commit()?;
    if let (Some(mut w), Some(t)) = (reference, reference_target) {
        w.finish().map_err(|e| io::IoError::new(t.dest(), e.kind))?;
        t.commit()?;
    }
    if let Some(p) = &cal_out {
        write_text(p, &sim.truth().calibration().to_toml())?;
    }
    if let Some(p) = &args.truth_out {
        write_text(p, &serde_json::to_string_pretty(sim.truth())?)?;
    }
    eprintln!(
        "{}: {rows} rows of {} gyros at {} Hz{}",
        args.output.display(),
        args.gyros,
        sim.output_rate_hz(),
        cal_out.map_or(String::new(), |p| format!(", calibration in {}", p.display()))
    );
    Ok(ExitCode::SUCCESS)
}

/// `simulate --imus N`: a board of three-axis IMUs, its mountings, and with
/// `--body-frame` each body axis' co-axial array.
fn run_board(args: &Args, format: Format, cfg: SimConfig) -> Result<ExitCode> {
    let board = BoardConfig {
        mountings: match args.mounting {
            MountingArg::Aligned => Mountings::Aligned,
            MountingArg::Random => Mountings::Random,
        },
        accelerometers: !args.no_accelerometers,
        ..BoardConfig::default()
    };
    let mut sim = BoardSimulation::new(cfg, board).map_err(UsageError)?;
    let stem = args.output.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = args.output.extension().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let cal_out = args.output.with_file_name(format!("{stem}.calibration.toml"));
    let body_out: Vec<PathBuf> = match args.body_frame {
        true => ["x", "y", "z"].iter().map(|a| args.output.with_file_name(format!("{stem}.body_{a}.{ext}"))).collect(),
        false => Vec::new(),
    };
    let outputs = [&args.output, &cal_out].into_iter().chain(&body_out).chain(args.truth_out.as_ref());
    for p in outputs {
        if p.exists() && !args.force {
            return Err(UsageError(format!("{} exists; pass --force to overwrite", p.display())).into());
        }
    }
    let options = WriteOptions { mcap: args.mcap_layout.unwrap_or(McapLayoutArg::Imu).into() };
    let target = AtomicPath::new(&args.output);
    fn err(path: &std::path::Path) -> impl Fn(io::IoError) -> io::IoError + '_ {
        move |e| io::IoError::new(path, e.kind)
    }
    let mut writer =
        io::create(target.tmp(), format, sim.layout(), &sim.metadata(), &options).map_err(err(&args.output))?;
    let body_targets: Vec<AtomicPath> = body_out.iter().map(|p| AtomicPath::new(p)).collect();
    let mut body_writers = body_targets
        .iter()
        .map(|t| {
            io::create(t.tmp(), format, &sim.body_layout(), &sim.metadata(), &WriteOptions::default())
                .map_err(err(t.dest()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let total = (args.duration * sim.output_rate_hz()).round() as u64;
    let bar = progress(total);
    let mut rows = 0u64;
    while let Some(b) = sim.next_batch(io::source::BATCH_ROWS) {
        writer.write(&b).map_err(err(&args.output))?;
        for ((w, body), p) in body_writers.iter_mut().zip(sim.body_batch()).zip(&body_out) {
            w.write(body).map_err(err(p))?;
        }
        rows += b.len() as u64;
        bar.set_position(rows);
    }
    bar.finish_and_clear();
    // the board's mountings and body arrays first: a board that looks complete has them
    for ((mut w, t), p) in body_writers.into_iter().zip(body_targets).zip(&body_out) {
        w.finish().map_err(err(p))?;
        t.commit()?;
    }
    write_text(&cal_out, &sim.calibration().to_toml())?;
    if let Some(p) = &args.truth_out {
        write_text(p, &serde_json::to_string_pretty(&sim.truths())?)?;
    }
    writer.finish().map_err(err(&args.output))?;
    target.commit()?;
    eprintln!(
        "{}: {rows} rows of {} three-axis IMUs at {} Hz, mountings in {}",
        args.output.display(),
        sim.layout().gyros.len() / if args.no_accelerometers { 3 } else { 6 },
        sim.output_rate_hz(),
        cal_out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The progress bar of a simulation of `total` rows.
fn progress(total: u64) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent}% {human_pos}/{human_len} rows, eta {eta}")
            .expect("valid template"),
    );
    bar
}

/// Writes a small text file atomically.
pub fn write_text(path: &std::path::Path, text: &str) -> Result<()> {
    let target = AtomicPath::new(path);
    std::fs::write(target.tmp(), text).map_err(|e| io::IoError::new(path, e))?;
    target.commit()?;
    Ok(())
}
