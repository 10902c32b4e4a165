//! `telerun record`: a demonstration without the web page — the operator drives the virtual
//! device(s), the loop drives the robot, every sample goes to `recordings/<UTC time>-<robot>.csv`
//! (or `--out`) with its `.json` sidecar (format in `telerun::record::recorder`).

use telerun::app::record::{record, RecordRequest, RecordingError};
use telerun::app::{ClockKind, OperatorSpec};

use super::args::{record_request, OutArgs, RobotArgs, SettingArgs, StreamArgs};
use super::run::{announce, start_error, stop_on_signals};

/// Arguments of `telerun record`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    robot: RobotArgs,
    #[command(flatten)]
    settings: SettingArgs,
    /// What moves the virtual device(s): `script` or `file:PATH` (see `telerun run`).
    #[arg(long, default_value = "script")]
    operator: OperatorSpec,
    /// Length of the demonstration (loop time), s.
    #[arg(long)]
    seconds: f64,
    /// `sim`: as fast as it computes; `wall`: in real time.
    #[arg(long, default_value = "sim")]
    clock: ClockKind,
    #[command(flatten)]
    out: OutArgs,
    #[command(flatten)]
    stream: StreamArgs,
    /// Draw the quadruped's demonstration into this folder: its gait diagram and top view,
    /// and with `--drive cpg` its stability margin beside the handle's push.
    #[arg(long)]
    plots: Option<std::path::PathBuf>,
}

/// Runs `telerun record`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let request = RecordRequest {
        operator: args.operator.clone(),
        clock: args.clock,
        plots: args.plots.clone(),
        ..record_request(
            &args.robot,
            &args.settings,
            &args.out,
            &args.stream,
            args.seconds,
        )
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
    for figure in &r.plots {
        println!("{}", figure.display());
    }
    Ok(())
}
