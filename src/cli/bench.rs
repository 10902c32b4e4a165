//! `telerun bench`: speed figures as JSON on stdout (the sections and what they measure:
//! `telerun::app::bench`).

use anyhow::Context;
use telerun::app::bench::{run as bench, BenchRequest, Section};

/// Arguments of `telerun bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sim time per run, s (at least 20 s for a figure worth quoting).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Runs per robot; the median is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Wall time of each loop-jitter run, s.
    #[arg(long, default_value_t = 60.0)]
    loop_seconds: f64,
    /// Wall time of each round-trip run, s.
    #[arg(long, default_value_t = 20.0)]
    round_trip_seconds: f64,
    /// Wall time of the web run, s.
    #[arg(long, default_value_t = 20.0)]
    web_seconds: f64,
    /// Loop time of the formats' recording, s.
    #[arg(long, default_value_t = 60.0)]
    format_seconds: f64,
    /// Where `passivity` writes its plots (SVG), if anywhere.
    #[arg(long)]
    plots: Option<std::path::PathBuf>,
    /// Which sections to run.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "sim,gaits,loop,round-trip,web,optimize,formats,passivity"
    )]
    sections: Vec<Section>,
}

/// Runs `telerun bench`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let report = bench(&BenchRequest {
        exe: std::env::current_exe().context("locating telerun")?,
        sections: args.sections.clone(),
        seconds: args.seconds,
        repeats: args.repeats,
        loop_seconds: args.loop_seconds,
        round_trip_seconds: args.round_trip_seconds,
        web_seconds: args.web_seconds,
        format_seconds: args.format_seconds,
        plots: args.plots.clone(),
    })?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
