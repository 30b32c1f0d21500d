//! `gyrofuse calibrate FILE -o CALIB.toml`

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args as ClapArgs;
use gyrofuse::calibrate::fit::{fit_rate_table, to_file, Schedule};
use gyrofuse::io;
use gyrofuse::series::Quantity;

use super::input::InputArgs;
use super::simulate::write_text;
use super::UsageError;

/// Arguments of `calibrate`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Rate-table recording with the gyros in volts.
    file: PathBuf,
    /// Calibration file to write (TOML).
    #[arg(short, long)]
    output: PathBuf,
    /// Table rates in the order they were run (deg/s, comma-separated); the plateaus are
    /// found automatically.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_name = "RATES")]
    rates: Vec<f64>,
    /// Schedule CSV with columns start_s,end_s,rate_dps (seconds from the first sample)
    /// instead of automatic plateaus.
    #[arg(long, value_name = "CSV", conflicts_with = "rates")]
    schedule: Option<PathBuf>,
    /// Shortest run of samples that counts as a plateau.
    #[arg(long, default_value_t = 5)]
    min_plateau: usize,
    /// Overwrite an existing output.
    #[arg(long)]
    force: bool,
    /// Print the fit as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    input: InputArgs,
}

fn read_schedule(path: &PathBuf) -> Result<Vec<(f64, f64, f64)>> {
    let mut r = csv::Reader::from_path(path).with_context(|| path.display().to_string())?;
    let mut out = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| path.display().to_string())?;
        let num = |k: usize| -> Result<f64> {
            rec.get(k).and_then(|s| s.trim().parse().ok()).ok_or_else(|| {
                UsageError(format!("{}: line {}: expected start_s,end_s,rate_dps", path.display(), i + 2)).into()
            })
        };
        out.push((num(0)?, num(1)?, num(2)?));
    }
    Ok(out)
}

pub fn run(args: Args) -> Result<ExitCode> {
    if args.output.exists() && !args.force {
        return Err(UsageError(format!("{} exists; pass --force to overwrite", args.output.display())).into());
    }
    let schedule = match (&args.schedule, args.rates.is_empty()) {
        (Some(s), _) => Schedule::Segments(read_schedule(s)?),
        (None, false) => Schedule::Auto { rates: args.rates.clone(), min_plateau: args.min_plateau },
        (None, true) => {
            return Err(UsageError("give the table rates with --rates R1,R2,... or a --schedule CSV".into()).into())
        }
    };
    let pipeline = args.input.pipeline()?;
    let (layout, batch) = io::read_all(&args.file, &pipeline.read_options())?;
    if let Some(g) = layout.gyros.iter().find(|g| g.quantity != Quantity::Voltage) {
        return Err(io::IoError::new(
            &args.file,
            io::IoErrorKind::Invalid(format!(
                "gyro '{}' is not in volts: a calibration is fitted to raw outputs",
                g.name
            )),
        )
        .into());
    }
    let fits = fit_rate_table(&layout.names(), &batch.timestamps, &batch.values, &schedule)
        .map_err(|e| io::IoError::new(&args.file, io::IoErrorKind::Invalid(e.to_string())))?;
    write_text(&args.output, &to_file(&fits).to_toml())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&fits)?);
    } else {
        println!(
            "{:<10} {:>12} {:>16} {:>12} {:>12} {:>12} {:>8}",
            "gyro", "null_v", "sf_v_per_dps", "rms_mV", "rms_dps", "nonlin_%FS", "samples"
        );
        for f in &fits {
            println!(
                "{:<10} {:>12.7} {:>16.9} {:>12.5} {:>12.5} {:>12.5} {:>8}",
                f.gyro,
                f.null_v,
                f.scale_factor_v_per_dps,
                f.residual_rms_v * 1e3,
                f.residual_rms_dps,
                f.nonlinearity_pct_fs,
                f.samples
            );
        }
    }
    eprintln!("calibration written to {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}
