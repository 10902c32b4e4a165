//! `telerun record`: a demonstration without the web page — the operator drives the virtual
//! device(s), the loop drives the robot, every sample goes to `recordings/<UTC time>-<robot>.csv`
//! (or `--out`) with its `.json` sidecar (format in `telerun::record::recorder`).

use std::path::PathBuf;

use telerun::app::record::{record, RecordRequest, RecordingError};
use telerun::app::{ClockKind, OperatorSpec};
use telerun::record::rerun_stream::RerunTarget;

use super::run::{announce, start_error, stop_on_signals};

/// Arguments of `telerun record`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Robot description: a name in robots/ (hopper, biped) or a path.
    #[arg(long, default_value = "hopper")]
    robot: String,
    /// What moves the virtual device(s): `script` or `file:PATH` (see `telerun run`).
    #[arg(long, default_value = "script")]
    operator: OperatorSpec,
    /// Length of the demonstration (loop time), s.
    #[arg(long)]
    seconds: f64,
    /// `sim`: as fast as it computes; `wall`: in real time.
    #[arg(long, default_value = "sim")]
    clock: ClockKind,
    /// The device model (omega3, falcon, virtual or a path); the robot's default when not given.
    #[arg(long)]
    device_model: Option<String>,
    /// The CSV file to write (the sidecar goes beside it as .json).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite existing files.
    #[arg(long)]
    force: bool,
    /// Live rerun stream besides the recording's own .rrd: `spawn`, `connect[=HOST:PORT]`,
    /// `save=PATH` or `off`.
    #[arg(long, default_value = "off")]
    rerun: RerunTarget,
    /// Also write the recording live as MCAP (ROS 2 messages, zstd), `.mcap` beside the CSV.
    #[arg(long)]
    mcap: bool,
}

/// Runs `telerun record`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let request = RecordRequest {
        robot: args.robot.clone(),
        operator: args.operator.clone(),
        seconds: args.seconds,
        clock: args.clock,
        device_model: args.device_model.clone(),
        out: args.out.clone(),
        force: args.force,
        rerun: args.rerun.clone(),
        mcap: args.mcap,
        ..RecordRequest::scripted(&args.robot, args.seconds)
    };
    stop_on_signals(&request.stop)?;
    let r = record(&request, announce).map_err(|e| match e {
        RecordingError::Seconds(s) => anyhow::anyhow!("--seconds {s}: must be positive"),
        RecordingError::DeviceClock => {
            anyhow::anyhow!("--clock device: a recording runs on the sim or the wall clock")
        }
        RecordingError::Start(e) => start_error(e),
        other => other.into(),
    })?;
    eprintln!("{}", r.report);
    println!(
        "{} ({} rows, {} dropped), {} and {}",
        r.path.display(),
        r.rows,
        r.report.dropped_samples,
        r.path.with_extension("json").display(),
        r.path.with_extension("rrd").display()
    );
    Ok(())
}
