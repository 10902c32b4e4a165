//! `telerun record`: a demonstration without the web page — the operator drives the virtual
//! device(s), the loop drives the robot, every sample goes to `recordings/<UTC time>-<robot>.csv`
//! (or `--out`) with its `.json` sidecar (format in `telerun::record::recorder`).

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{bail, Context};
use telerun::app::record::{metadata, new_recording_path};
use telerun::record::outputs::Outputs;

use telerun::record::rerun_stream::RerunTarget;

use telerun::app::teleop::Running;
use telerun::app::{ClockKind, OperatorSpec};

use super::run::{start, stop_on_signals, Args as RunArgs};

/// Arguments of `telerun record`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Robot description: a name in robots/ (hopper, biped) or a path.
    #[arg(long, default_value = "hopper")]
    pub(crate) robot: String,
    /// What moves the virtual device(s): `script` or `file:PATH` (see `telerun run`).
    #[arg(long, default_value = "script")]
    pub(crate) operator: OperatorSpec,
    /// Length of the demonstration (loop time), s.
    #[arg(long)]
    pub(crate) seconds: f64,
    /// `sim`: as fast as it computes; `wall`: in real time.
    #[arg(long, default_value = "sim")]
    pub(crate) clock: ClockKind,
    /// The device model (omega3, falcon, virtual or a path); the robot's default when not given.
    #[arg(long)]
    pub(crate) device_model: Option<String>,
    /// The CSV file to write (the sidecar goes beside it as .json).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Overwrite existing files.
    #[arg(long)]
    pub(crate) force: bool,
    /// Live rerun stream besides the recording's own .rrd: `spawn`, `connect[=HOST:PORT]`,
    /// `save=PATH` or `off`.
    #[arg(long, default_value = "off")]
    pub(crate) rerun: RerunTarget,
}

/// What a recording run wrote.
pub(crate) struct Recorded {
    /// The CSV file.
    pub(crate) path: PathBuf,
    /// Rows written.
    pub(crate) rows: u64,
    /// The loop's statistics.
    pub(crate) report: telerun::teleop::stats::LoopReport,
}

/// Runs `telerun record`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let r = execute(args)?;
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

/// Records a demonstration as `args` say.
pub(crate) fn execute(args: &Args) -> anyhow::Result<Recorded> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds {}: must be positive", args.seconds);
    }
    if args.clock == ClockKind::Device {
        bail!("--clock device: a recording runs on the sim or the wall clock");
    }
    let run_args = RunArgs {
        device_model: args.device_model.clone(),
        ..RunArgs::simulated(
            &args.robot,
            args.operator.clone(),
            args.clock,
            Some(args.seconds),
        )
    };
    let mut spec = run_args.spec()?;
    stop_on_signals(&spec.stop)?;
    let metadata = metadata(
        &args.robot,
        &spec.robot,
        args.device_model.as_deref(),
        spec.rate,
    )?;
    let path = match &args.out {
        Some(path) => path.clone(),
        None => new_recording_path(Path::new("recordings"), &spec.robot),
    };
    let mut outputs = Outputs::open(
        &spec.robot,
        Some((&path, &metadata)),
        &args.rerun,
        args.force,
    )?;
    // On the sim clock the loop outruns any writer: size the queue so that nothing drops.
    if args.clock == ClockKind::Sim {
        spec.queue = (args.seconds * spec.rate) as usize + 16;
    }
    let Running { thread, queue, .. } = start(spec)?;
    loop {
        let finished = thread.is_finished();
        while let Some(sample) = queue.pop() {
            outputs.write(&sample)?;
        }
        outputs.idle()?;
        if finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let outcome = thread
        .join()
        .map_err(|_| anyhow::anyhow!("the loop thread panicked"))??;
    let written = outputs.finish()?.context("the recording was not opened")?;
    if let Some(e) = outcome.error {
        bail!("the loop stopped: {e}");
    }
    Ok(Recorded {
        path: written.csv,
        rows: written.rows,
        report: outcome.report,
    })
}
