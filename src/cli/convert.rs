//! `gyrofuse convert IN OUT`

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args as ClapArgs;
use gyrofuse::calibrate::Calibrator;
use gyrofuse::io::mcap::McapLayout;
use gyrofuse::io::{self, AtomicPath, Format, IoError, IoErrorKind, WriteOptions};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use super::input::InputArgs;
use super::UsageError;

/// Arguments of `convert`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Input recording.
    input_file: PathBuf,
    /// Output recording; the extension (.parquet, .mcap, .csv) picks the format.
    output_file: PathBuf,
    /// Convert volts to deg/s with the calibration on the way.
    #[arg(long)]
    calibrate: bool,
    /// How MCAP output carries the gyros.
    #[arg(long, value_enum, default_value = "array-cdr")]
    mcap_layout: McapLayoutArg,
    /// Overwrite an existing output.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    input: InputArgs,
}

/// MCAP layouts on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum McapLayoutArg {
    /// gyrofuse_msgs/msg/GyroArray, CDR
    ArrayCdr,
    /// gyrofuse_msgs/msg/GyroArray, JSON
    ArrayJson,
    /// sensor_msgs/msg/Imu, one topic per gyro (rates only)
    Imu,
}

impl From<McapLayoutArg> for McapLayout {
    fn from(a: McapLayoutArg) -> Self {
        match a {
            McapLayoutArg::ArrayCdr => McapLayout::ArrayCdr,
            McapLayoutArg::ArrayJson => McapLayout::ArrayJson,
            McapLayoutArg::Imu => McapLayout::Imu,
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode> {
    let pipeline = args.input.pipeline()?;
    let out_format = Format::from_path(&args.output_file).ok_or_else(|| {
        UsageError(format!("{}: unknown output format (use .parquet, .mcap or .csv)", args.output_file.display()))
    })?;
    if args.output_file.exists() && !args.force {
        return Err(UsageError(format!("{} exists; pass --force to overwrite", args.output_file.display())).into());
    }
    if args.output_file.canonicalize().ok() == args.input_file.canonicalize().ok() && args.output_file.exists() {
        return Err(UsageError("the output would overwrite the input".into()).into());
    }
    let calibration = InputArgs::calibration(&pipeline)?;
    let mut reader = io::open(&args.input_file, &pipeline.read_options())?;
    let calibrator = if args.calibrate {
        Some(
            Calibrator::new(reader.layout(), calibration.as_ref())
                .with_context(|| args.input_file.display().to_string())?,
        )
    } else {
        None
    };
    let layout = calibrator.as_ref().map_or_else(|| reader.layout().clone(), |c| c.layout().clone());
    let mut metadata = reader.info().metadata.clone();
    metadata.retain(|(k, _)| k != "converted_from");
    metadata.push(("converted_from".into(), args.input_file.display().to_string()));
    if args.calibrate {
        metadata.retain(|(k, _)| k != "units");
        metadata.push(("units".into(), "<gyro>_rate: deg/s (calibrated by gyrofuse convert)".into()));
    }
    let target = AtomicPath::new(&args.output_file);
    let mut writer =
        io::create(target.tmp(), out_format, &layout, &metadata, &WriteOptions { mcap: args.mcap_layout.into() })
            .map_err(|e| IoError::new(&args.output_file, e.kind))?;
    let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
    bar.set_style(ProgressStyle::with_template("{spinner} {human_pos} rows {per_sec}").expect("valid template"));
    let mut rows = 0u64;
    while let Some(mut b) = reader.next_batch()? {
        if let Some(c) = &calibrator {
            c.apply(&mut b);
        }
        writer.write(&b).map_err(|e| IoError::new(&args.output_file, e.kind))?;
        rows += b.len() as u64;
        bar.set_position(rows);
    }
    bar.finish_and_clear();
    if rows == 0 {
        return Err(IoError::new(&args.input_file, IoErrorKind::Invalid("no samples to convert".into())).into());
    }
    writer.finish().map_err(|e| IoError::new(&args.output_file, e.kind))?;
    target.commit()?;
    for n in &reader.info().notes {
        eprintln!("note: {n}");
    }
    eprintln!("{} -> {}: {rows} rows", args.input_file.display(), args.output_file.display());
    Ok(ExitCode::SUCCESS)
}
