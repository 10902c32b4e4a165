//! `telerun run`: teleoperation without the web page.
//!
//! The loop runs on its own OS thread (real-time scheduling when the system grants it, on the
//! wall clock); this thread drains the sample queue, waits for the end (`--seconds`, SIGINT or
//! SIGTERM) and prints the statistics — with `--json`, one JSON object on stdout instead:
//! `{"robot", "clock", "stats": {…}, "distance_m", "mean_velocity_last_half_m_s", "stale_samples",
//! "rejected_samples", "error"}`.

use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context};
use serde::Serialize;
use telerun::app::teleop::{LoopSpec, Running, StartError, QUEUE};
use telerun::app::{ClockKind, DeviceSpec, OperatorSpec, RobotBackend};
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::record::outputs::Outputs;
use telerun::record::rerun_stream::RerunTarget;
use telerun::teleop::runner::RunOutcome;
use telerun::teleop::stats::LoopReport;

/// Arguments of `telerun run`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Robot description: a name in robots/ (hopper, biped) or a path.
    #[arg(long, default_value = "hopper")]
    pub(crate) robot: String,
    /// A device: `virtual` or `shm:NAME` (services telerun/device/NAME/…). Repeat it for the
    /// biped, left foot first; one `virtual` per leg when not given.
    #[arg(long = "device")]
    pub(crate) devices: Vec<DeviceSpec>,
    /// The device model (workspace, rated force, timeout): omega3, falcon, virtual or a path;
    /// the robot's default device when not given.
    #[arg(long)]
    pub(crate) device_model: Option<String>,
    /// What moves a virtual device: `script` (the robot's periodic preset) or `file:PATH`
    /// (the device track of a recording); `telerun serve` uses `web` (the page's pointer).
    #[arg(long, default_value = "script")]
    pub(crate) operator: OperatorSpec,
    /// Run for this long (loop time), s; without it the wall and device clocks run until
    /// SIGINT.
    #[arg(long)]
    pub(crate) seconds: Option<f64>,
    /// Loop rate, Hz (the robot's control rate when not given).
    #[arg(long)]
    pub(crate) rate: Option<f64>,
    /// What drives the ticks: `wall` (real time), `sim` (as fast as it computes) or `device`
    /// (one tick per pose of the first shm device).
    #[arg(long, default_value = "wall")]
    pub(crate) clock: ClockKind,
    /// The robot: `sim` (in this process) or `shm:NAME` (served by `telerun robot-sim --name NAME`).
    #[arg(long, default_value = "sim")]
    pub(crate) robot_backend: RobotBackend,
    /// Print one JSON object at the end instead of the text statistics.
    #[arg(long)]
    pub(crate) json: bool,
    /// Live rerun stream: `spawn` (start a viewer), `connect[=HOST:PORT]`, `save=PATH` (an
    /// .rrd file) or `off`.
    #[arg(long, default_value = "off")]
    pub(crate) rerun: RerunTarget,
}

impl Args {
    /// `run` arguments for the simulated `robot` driven by `operator` on virtual devices, for
    /// the commands that run the loop themselves (`record`, `bench`, `serve`).
    pub(crate) fn simulated(
        robot: &str,
        operator: OperatorSpec,
        clock: ClockKind,
        seconds: Option<f64>,
    ) -> Self {
        Self {
            robot: robot.into(),
            devices: Vec::new(),
            device_model: None,
            operator,
            seconds,
            rate: None,
            clock,
            robot_backend: RobotBackend::Sim,
            json: false,
            rerun: RerunTarget::Off,
        }
    }

    /// The loop these arguments describe.
    pub(crate) fn spec(&self) -> anyhow::Result<LoopSpec> {
        let robot = RobotDescription::load(&self.robot)?;
        let model = DeviceDescription::load(
            self.device_model
                .as_deref()
                .unwrap_or(robot.default_device()),
        )?;
        let devices = if self.devices.is_empty() {
            vec![DeviceSpec::Virtual; robot.legs()]
        } else {
            self.devices.clone()
        };
        let rate = self.rate.unwrap_or(robot.control_rate_hz());
        Ok(LoopSpec {
            devices,
            operator: self.operator.clone(),
            backend: self.robot_backend.clone(),
            rate,
            duration: self.seconds,
            queue: QUEUE,
            ..LoopSpec::simulated(robot, model, self.clock)
        })
    }
}

/// Starts `spec`'s loop, announcing it on stderr (`telerun: loop running …`: the tests and
/// scripts wait for that line); a refusal names the flag to change.
pub(crate) fn start(spec: LoopSpec) -> anyhow::Result<Running> {
    let (rate, clock) = (spec.rate, spec.clock);
    spec.start(move |realtime| {
        eprintln!(
            "telerun: loop running at {rate} Hz on the {clock} clock{}",
            if realtime { " (SCHED_FIFO)" } else { "" }
        );
    })
    .map_err(|e| match e {
        StartError::DeviceCount { robot, legs, given } => {
            anyhow::anyhow!("the {robot} needs {legs} --device (one per leg), {given} given")
        }
        StartError::Rate(rate) => anyhow::anyhow!("--rate {rate}: must lie in (0, 10000] Hz"),
        StartError::SimClockWithoutEnd => {
            anyhow::anyhow!("--clock sim needs --seconds (it runs as fast as it computes)")
        }
        StartError::DeviceClockWithoutShm => {
            anyhow::anyhow!("--clock device needs a first --device shm:NAME")
        }
        StartError::WebTargets { .. } => {
            anyhow::anyhow!("--operator web: only `telerun serve` has a page to follow")
        }
        other => other.into(),
    })
}

/// SIGINT and SIGTERM set `stop` (the loop then ends after its tick and releases the devices).
pub(crate) fn stop_on_signals(stop: &Arc<std::sync::atomic::AtomicBool>) -> anyhow::Result<()> {
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(stop))
            .context("installing signal handlers")?;
    }
    Ok(())
}

#[derive(Debug, Serialize)]
struct Summary {
    robot: String,
    clock: String,
    stats: LoopReport,
    distance_m: f64,
    mean_velocity_last_half_m_s: f64,
    stale_samples: u64,
    rejected_samples: u64,
    error: Option<String>,
}

/// Runs `telerun run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let spec = args.spec()?;
    stop_on_signals(&spec.stop)?;
    let robot = spec.robot.clone();
    let mut outputs = Outputs::open(&robot, None, &args.rerun, false)?;
    let Running {
        thread: loop_thread,
        queue,
        ..
    } = start(spec)?;
    let mut track: Vec<(f64, f64)> = Vec::new();
    loop {
        let finished = loop_thread.is_finished();
        while let Some(sample) = queue.pop() {
            track.push((sample.t, sample.robot.base.position[0]));
            outputs.write(&sample)?;
        }
        if finished {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    outputs.finish()?;
    let outcome = loop_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the loop thread panicked"))??;
    let summary = summarise(&args, &robot, outcome, &track);
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        println!("{}", summary.stats);
        println!(
            "distance {:.3} m, mean velocity over the last half {:.3} m/s",
            summary.distance_m, summary.mean_velocity_last_half_m_s
        );
    }
    match summary.error {
        Some(e) => bail!("the loop stopped: {e}"),
        None => Ok(()),
    }
}

fn summarise(
    args: &Args,
    robot: &RobotDescription,
    outcome: RunOutcome,
    track: &[(f64, f64)],
) -> Summary {
    let (first, last) = (track.first().copied(), track.last().copied());
    let distance = match (first, last) {
        (Some(a), Some(b)) => b.1 - a.1,
        _ => 0.0,
    };
    let velocity = last
        .and_then(|(t_end, x_end)| {
            let half = t_end / 2.0;
            track
                .iter()
                .find(|(t, _)| *t >= half)
                .filter(|(t, _)| t_end > *t)
                .map(|(t, x)| (x_end - x) / (t_end - t))
        })
        .unwrap_or(0.0);
    Summary {
        robot: robot.name().to_string(),
        clock: args.clock.to_string(),
        stale_samples: outcome.report.stale_samples,
        rejected_samples: outcome.report.rejected_samples,
        stats: outcome.report,
        distance_m: distance,
        mean_velocity_last_half_m_s: velocity,
        error: outcome.error.map(|e| e.to_string()),
    }
}
