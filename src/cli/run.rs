//! `telerun run`: teleoperation without the web page.
//!
//! The loop runs on its own OS thread (real-time scheduling when the system grants it, on the
//! wall clock); this thread drains the sample queue, waits for the end (`--seconds`, SIGINT or
//! SIGTERM) and prints the statistics — with `--json`, one JSON object on stdout instead:
//! `{"robot", "clock", "stats": {…}, "distance_m", "mean_velocity_last_half_m_s", "stale_samples",
//! "rejected_samples", "error"}`.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context};
use iceoryx2::prelude::{ipc, Node};
use serde::Serialize;
use telerun::config::robot::RobotKind;
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::device::operator::{Operator, Replay, Script, WebTarget};
use telerun::device::shm::{self, PoseEvent, ShmDevice};
use telerun::device::virtual_device::{Drive, Hand, VirtualDevice};
use telerun::device::Device;
use telerun::record::outputs::Outputs;
use telerun::record::rerun_stream::RerunTarget;
use telerun::robot::shm::ShmRobot;
use telerun::robot::sim::simulate;
use telerun::robot::{Robot, RobotCommand, Side};
use telerun::teleop::clock::{prepare_realtime_thread, Clock, DeviceClock, SimClock, WallClock};
use telerun::teleop::runner::{Loop, RunOutcome};
use telerun::teleop::sample::SampleQueue;
use telerun::teleop::stats::{LiveStats, LoopReport};
use telerun::teleop::tick::Teleop;

/// Arguments of `telerun run`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Robot description: a name in robots/ (hopper, biped) or a path.
    #[arg(long, default_value = "hopper")]
    pub(crate) robot: String,
    /// A device: `virtual` or `shm:NAME` (services telerun/device/NAME/…). Repeat it for the
    /// biped, left foot first; one `virtual` per leg when not given.
    #[arg(long = "device")]
    pub(crate) devices: Vec<String>,
    /// The device model (workspace, rated force, timeout): omega3, falcon, virtual or a path;
    /// the robot's default device when not given.
    #[arg(long)]
    pub(crate) device_model: Option<String>,
    /// What moves a virtual device: `script` (the robot's periodic preset) or `file:PATH`
    /// (the device track of a recording); `telerun serve` uses `web` (the page's pointer).
    #[arg(long, default_value = "script")]
    pub(crate) operator: String,
    /// Run for this long (loop time), s; without it the wall and device clocks run until
    /// SIGINT.
    #[arg(long)]
    pub(crate) seconds: Option<f64>,
    /// Loop rate, Hz (the robot's control rate when not given).
    #[arg(long)]
    pub(crate) rate: Option<f64>,
    /// What drives the ticks: `wall` (real time), `sim` (as fast as it computes) or `device`
    /// (one tick per pose of the first shm device).
    #[arg(long, default_value = "wall", value_parser = ["wall", "sim", "device"])]
    pub(crate) clock: String,
    /// The robot: `sim` (in this process) or `shm:NAME` (served by `telerun robot-sim --name NAME`).
    #[arg(long, default_value = "sim")]
    pub(crate) robot_backend: String,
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
    /// the commands that run the loop themselves (`record`, `bench`).
    pub(crate) fn simulated(robot: &str, operator: &str, clock: &str, seconds: f64) -> Self {
        Self {
            robot: robot.into(),
            devices: Vec::new(),
            device_model: None,
            operator: operator.into(),
            seconds: Some(seconds),
            rate: None,
            clock: clock.into(),
            robot_backend: "sim".into(),
            json: false,
            rerun: RerunTarget::Off,
        }
    }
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

enum DeviceSpec {
    Virtual,
    Shm(String),
}

fn parse_device(text: &str) -> anyhow::Result<DeviceSpec> {
    match text.split_once(':') {
        None if text == "virtual" => Ok(DeviceSpec::Virtual),
        Some(("shm", name)) if !name.is_empty() => Ok(DeviceSpec::Shm(name.to_string())),
        _ => bail!("--device `{text}`: expected `virtual` or `shm:NAME`"),
    }
}

/// The operator and how it drives the handle: a script through the hand, a recorded device
/// track played back as it was.
fn operator(
    spec: &str,
    kind: RobotKind,
    side: Side,
    index: usize,
    web: &[Arc<WebTarget>],
) -> anyhow::Result<(Box<dyn Operator>, Drive)> {
    match spec.split_once(':') {
        // Only `telerun serve` has a page to follow, and gives its targets.
        None if spec == "web" && !web.is_empty() => {
            let target = web
                .get(index)
                .context("--operator web: one web target per device")?;
            Ok((Box::new(Arc::clone(target)), Drive::Hand(Hand::default())))
        }
        None if spec == "script" => Ok((
            Box::new(Script::preset(kind, side)),
            Drive::Hand(Hand::default()),
        )),
        Some(("file", path)) => Ok((
            Box::new(
                Replay::from_recording(&PathBuf::from(path), index)
                    .with_context(|| format!("--operator {spec}"))?,
            ),
            Drive::Playback,
        )),
        _ => bail!("--operator `{spec}`: expected `script` or `file:PATH`"),
    }
}

fn kind(robot: &RobotDescription) -> RobotKind {
    match robot {
        RobotDescription::Hopper(_) => RobotKind::Hopper,
        RobotDescription::Biped(_) => RobotKind::Biped,
    }
}

/// A checked set of `telerun run` arguments: what the loop thread needs to build the loop.
pub(crate) struct Plan {
    args: Args,
    pub(crate) robot: RobotDescription,
    pub(crate) model: DeviceDescription,
    specs: Vec<DeviceSpec>,
    pub(crate) rate: f64,
    queue: Arc<SampleQueue>,
    pub(crate) stop: Arc<AtomicBool>,
    pub(crate) live: Arc<LiveStats>,
    web: Vec<Arc<WebTarget>>,
}

/// A loop running on its own thread.
pub(crate) struct Running {
    /// The loop thread; it ends with the run's outcome.
    pub(crate) thread: std::thread::JoinHandle<anyhow::Result<RunOutcome>>,
    /// The samples it hands out.
    pub(crate) queue: Arc<SampleQueue>,
}

impl Plan {
    /// Loads the descriptions and checks the arguments.
    pub(crate) fn new(args: &Args) -> anyhow::Result<Self> {
        let robot = RobotDescription::load(&args.robot)?;
        let model = DeviceDescription::load(
            args.device_model
                .as_deref()
                .unwrap_or(robot.default_device()),
        )?;
        let legs = robot.legs();
        let specs = if args.devices.is_empty() {
            (0..legs).map(|_| DeviceSpec::Virtual).collect()
        } else {
            args.devices
                .iter()
                .map(|d| parse_device(d))
                .collect::<anyhow::Result<Vec<_>>>()?
        };
        if specs.len() != legs {
            bail!(
                "the {} needs {legs} --device (one per leg), {} given",
                robot.name(),
                specs.len()
            );
        }
        let rate = args.rate.unwrap_or(robot.control_rate_hz());
        if !(rate.is_finite() && rate > 0.0 && rate <= 10_000.0) {
            bail!("--rate {rate}: must lie in (0, 10000] Hz");
        }
        if args.clock == "sim" && args.seconds.is_none() {
            bail!("--clock sim needs --seconds (it runs as fast as it computes)");
        }
        Ok(Self {
            args: args.clone(),
            robot,
            model,
            specs,
            rate,
            queue: Arc::new(SampleQueue::new(4096)),
            stop: Arc::new(AtomicBool::new(false)),
            live: Arc::new(LiveStats::default()),
            web: Vec::new(),
        })
    }

    fn needs_shm(&self) -> bool {
        self.specs.iter().any(|s| matches!(s, DeviceSpec::Shm(_)))
            || self.args.robot_backend.starts_with("shm:")
            || self.args.clock == "device"
    }

    /// Makes the sample queue hold `capacity` samples (a recording on the sim clock must not
    /// drop any: it sizes the queue for the whole run).
    pub(crate) fn with_queue_capacity(mut self, capacity: usize) -> Self {
        self.queue = Arc::new(SampleQueue::new(capacity));
        self
    }

    /// Lets `--operator web` follow these targets, one per device (the web page's pointers).
    pub(crate) fn with_web_targets(mut self, targets: Vec<Arc<WebTarget>>) -> Self {
        self.web = targets;
        self
    }

    /// Starts the loop on its own thread (real-time scheduling on the wall clock when the
    /// system grants it) and returns once it runs, or with the reason it could not start.
    pub(crate) fn start(self) -> anyhow::Result<Running> {
        let queue = Arc::clone(&self.queue);
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), String>>();
        let thread = std::thread::Builder::new()
            .name("telerun-loop".into())
            .spawn(move || -> anyhow::Result<RunOutcome> {
                // The clocks that spin get the real-time scheduler; the sim clock never waits.
                let wall = self.args.clock != "sim";
                let (rate, clock) = (self.rate, self.args.clock.clone());
                let node = match self.needs_shm().then(shm::node).transpose() {
                    Ok(node) => node,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return Err(e.into());
                    }
                };
                let l = match build(self, node.as_ref()) {
                    Ok(l) => l,
                    Err(e) => {
                        let _ = ready_tx.send(Err(format!("{e:#}")));
                        return Err(e);
                    }
                };
                let realtime = wall && prepare_realtime_thread();
                eprintln!(
                    "telerun: loop running at {rate} Hz on the {clock} clock{}",
                    if realtime { " (SCHED_FIFO)" } else { "" }
                );
                let _ = ready_tx.send(Ok(()));
                Ok(l.run())
            })
            .context("starting the loop thread")?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Running { thread, queue }),
            Ok(Err(message)) => bail!("{message}"),
            Err(_) => bail!("the loop thread ended before it started"),
        }
    }
}

/// Builds the loop on the loop thread (iceoryx2 ports stay on the thread that made them).
fn build(plan: Plan, node: Option<&Node<ipc::Service>>) -> anyhow::Result<Loop> {
    let Plan {
        args,
        robot,
        model,
        specs,
        rate,
        queue,
        stop,
        live,
        web,
    } = plan;
    let node = || node.context("no iceoryx2 node");
    let (args, robot, model) = (&args, &robot, &model);
    let mut devices: Vec<Box<dyn Device>> = Vec::new();
    for (i, spec) in specs.iter().enumerate() {
        let side = if i == 0 { Side::Left } else { Side::Right };
        devices.push(match spec {
            DeviceSpec::Virtual => {
                let (operator, drive) = operator(&args.operator, kind(robot), side, i, &web)?;
                Box::new(VirtualDevice::new(model, operator, drive, 1.0 / rate))
            }
            DeviceSpec::Shm(name) => Box::new(ShmDevice::open(node()?, name)?),
        });
    }
    let robot_box: Box<dyn Robot> = match args.robot_backend.split_once(':') {
        None if args.robot_backend == "sim" => simulate(robot),
        Some(("shm", name)) if !name.is_empty() => {
            // Lockstep on the sim clock may wait long; in real time a tick waits one period.
            let step_timeout = if args.clock == "sim" {
                Duration::from_secs(1)
            } else {
                Duration::from_secs_f64(1.0 / rate)
            };
            let first = Duration::from_secs(5);
            Box::new(ShmRobot::connect(
                node()?,
                name,
                1.0 / rate,
                first,
                step_timeout,
            )?)
        }
        _ => bail!(
            "--robot-backend `{}`: expected `sim` or `shm:NAME`",
            args.robot_backend
        ),
    };
    let clock: Box<dyn Clock> = match args.clock.as_str() {
        "sim" => Box::new(SimClock::new(rate)),
        "device" => {
            let Some(DeviceSpec::Shm(name)) = specs.first() else {
                bail!("--clock device needs a first device `shm:NAME`");
            };
            let timeout = Duration::from_secs_f64(model.stale_timeout_s);
            Box::new(DeviceClock::new(
                PoseEvent::open(node()?, name)?,
                rate,
                timeout,
            ))
        }
        _ => Box::new(WallClock::new(rate)),
    };
    let models = vec![model.clone(); specs.len()];
    let start = RobotCommand {
        q_d: robot_box.state().q_a,
        enabled: true,
    };
    let start = match robot {
        RobotDescription::Hopper(_) => start,
        RobotDescription::Biped(_) => RobotCommand::targets(&robot_box.state().q_u),
    };
    let teleop = Teleop::new(robot, &models, start)?;
    Ok(Loop {
        teleop,
        devices,
        robot: robot_box,
        clock,
        queue: Some(queue),
        stop,
        live,
        duration: args.seconds,
    })
}

/// Runs `telerun run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let plan = Plan::new(&args)?;
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&plan.stop))
            .context("installing signal handlers")?;
    }
    let robot = plan.robot.clone();
    let mut outputs = Outputs::open(&robot, None, &args.rerun, false)?;
    let Running {
        thread: loop_thread,
        queue,
    } = plan.start()?;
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
        clock: args.clock.clone(),
        stale_samples: outcome.report.stale_samples,
        rejected_samples: outcome.report.rejected_samples,
        stats: outcome.report,
        distance_m: distance,
        mean_velocity_last_half_m_s: velocity,
        error: outcome.error.map(|e| e.to_string()),
    }
}
