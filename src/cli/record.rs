//! `telerun record`: a demonstration without the web page — the operator drives the virtual
//! device(s), the loop drives the robot, every sample goes to `recordings/<UTC time>-<robot>.csv`
//! (or `--out`) with its `.json` sidecar (format in `telerun::record::recorder`).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context};
use telerun::config::{device, locate, robot};
use telerun::record::recorder::{columns, git_revision, utc_now, Metadata, Recorder};

use super::run::{Args as RunArgs, Plan, Running};

/// Arguments of `telerun record`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Robot description: a name in robots/ (hopper, biped) or a path.
    #[arg(long, default_value = "hopper")]
    pub(crate) robot: String,
    /// What moves the virtual device(s): `script` or `file:PATH` (see `telerun run`).
    #[arg(long, default_value = "script")]
    pub(crate) operator: String,
    /// Length of the demonstration (loop time), s.
    #[arg(long)]
    pub(crate) seconds: f64,
    /// `sim`: as fast as it computes; `wall`: in real time.
    #[arg(long, default_value = "sim", value_parser = ["sim", "wall"])]
    pub(crate) clock: String,
    /// The device model (omega3, falcon, virtual or a path); the robot's default when not given.
    #[arg(long)]
    pub(crate) device_model: Option<String>,
    /// The CSV file to write (the sidecar goes beside it as .json).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Overwrite existing files.
    #[arg(long)]
    pub(crate) force: bool,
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
        "{} ({} rows, {} dropped) and {}",
        r.path.display(),
        r.rows,
        r.report.dropped_samples,
        r.path.with_extension("json").display()
    );
    Ok(())
}

/// Records a demonstration as `args` say.
pub(crate) fn execute(args: &Args) -> anyhow::Result<Recorded> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds {}: must be positive", args.seconds);
    }
    let run_args = RunArgs {
        device_model: args.device_model.clone(),
        ..RunArgs::simulated(&args.robot, &args.operator, &args.clock, args.seconds)
    };
    let plan = Plan::new(&run_args)?;
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&plan.stop))
            .context("installing signal handlers")?;
    }
    let robot_source = locate("robot", "robots", robot::BUILTIN, &args.robot)?;
    let model_name = args
        .device_model
        .clone()
        .unwrap_or_else(|| plan.robot.default_device().to_string());
    let device_source = locate("device", "devices", device::BUILTIN, &model_name)?;
    let (joints, devices) = match plan.robot {
        telerun::config::RobotDescription::Hopper(_) => (2, 1),
        telerun::config::RobotDescription::Biped(_) => (6, 2),
    };
    let (start_utc, stamp) = utc_now();
    let path = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("recordings").join(format!("{stamp}-{}.csv", plan.robot.name()))
    });
    let metadata = Metadata {
        format: "telerun.recording/1",
        robot: plan.robot.name().to_string(),
        robot_file: (robot_source.name, robot_source.text),
        device_files: vec![(device_source.name, device_source.text); devices],
        rate_hz: plan.rate,
        start_utc,
        telerun_version: env!("CARGO_PKG_VERSION"),
        git_revision: git_revision(),
        columns: columns(joints, devices),
    };
    let mut recorder = Recorder::create(&path, &metadata, args.force)?;
    // On the sim clock the loop outruns any writer: size the queue so that nothing drops.
    let capacity = if args.clock == "sim" {
        (args.seconds * plan.rate) as usize + 16
    } else {
        4096
    };
    let Running { thread, queue } = plan.with_queue_capacity(capacity).start()?;
    loop {
        let finished = thread.is_finished();
        while let Some(sample) = queue.pop() {
            recorder.write(&sample)?;
        }
        recorder.flush_when_due()?;
        if finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let outcome = thread
        .join()
        .map_err(|_| anyhow::anyhow!("the loop thread panicked"))??;
    let rows = recorder.rows;
    let path = recorder.finish()?;
    if let Some(e) = outcome.error {
        bail!("the loop stopped: {e}");
    }
    Ok(Recorded {
        path,
        rows,
        report: outcome.report,
    })
}
