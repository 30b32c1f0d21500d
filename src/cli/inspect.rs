//! `gyrofuse inspect FILE...`

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args as ClapArgs;
use gyrofuse::inspect::{inspect, Inspection};

use super::input::InputArgs;

/// Arguments of `inspect`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Recordings (.parquet, .mcap, .csv).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Print JSON (one array of objects) instead of tables.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    input: InputArgs,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let pipeline = args.input.pipeline()?;
    let opts = pipeline.read_options();
    let mut reports = Vec::new();
    let mut failed = 0;
    for f in &args.files {
        match inspect(f, &opts) {
            Ok(r) => reports.push(r),
            Err(e) => {
                eprintln!("error: {e}");
                failed += 1;
            }
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        for r in &reports {
            print_table(r);
        }
    }
    Ok(if failed > 0 { ExitCode::from(1) } else { ExitCode::SUCCESS })
}

fn print_table(r: &Inspection) {
    println!("{}  ({}, {} bytes)", r.file, r.format, r.size_bytes);
    println!(
        "  rows {}, {} .. {}, duration {:.3} s, sample rate {}",
        r.rows,
        r.start.as_deref().unwrap_or("-"),
        r.end.as_deref().unwrap_or("-"),
        r.duration_s,
        r.sample_rate_hz.map_or("-".into(), |h| format!("{h:.6} Hz"))
    );
    if r.gaps.count == 0 {
        println!("  gaps: none");
    } else {
        println!(
            "  gaps: {} (longest {:.3} s after {})",
            r.gaps.count,
            r.gaps.longest_s,
            r.gaps.longest_at.as_deref().unwrap_or("-")
        );
    }
    if !r.topics.is_empty() {
        println!("  topics:");
        for t in &r.topics {
            let read = if t.read { "read" } else { "ignored" };
            println!("    {:<28} {:<40} {:<5} {read}", t.topic, t.schema, t.encoding);
        }
    }
    println!(
        "  {:<12} {:<6} {:>5} {:>16} {:>14} {:>14} {:>14} {:>9}",
        "gyro", "unit", "temp", "mean", "std", "min", "max", "missing"
    );
    for g in &r.gyros {
        let temp = g.temperature_mean_c.map_or("no".to_string(), |t| format!("{t:.1}C"));
        println!(
            "  {:<12} {:<6} {:>5} {:>16.9} {:>14.6e} {:>14.6} {:>14.6} {:>9}",
            g.name, g.unit, temp, g.mean, g.std, g.min, g.max, g.missing
        );
    }
    for (k, v) in &r.metadata {
        println!("  metadata {k} = {v}");
    }
    for n in &r.notes {
        println!("  note: {n}");
    }
}
