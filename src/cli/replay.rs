//! `telerun replay`: a trajectory played on the hopper as motor targets, measured like the
//! thesis (see `telerun::replay`); prints one JSON object: distance_m, time_s, v_m_s,
//! energy_j, cot, cot_v0, v0_m_s, clearance_m, hops, and the theta used.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context};
use serde::Serialize;
use telerun::config::RobotDescription;
use telerun::config::{locate, robot};
use telerun::device::shm;
use telerun::fit::trajectory::{Theta, Trajectory};
use telerun::record::outputs::Outputs;
use telerun::record::recorder::Metadata;
use telerun::record::rerun_stream::RerunTarget;
use telerun::replay::{Episode, Metrics};
use telerun::robot::shm::ShmRobot;
use telerun::robot::sim::HopperSim;
use telerun::robot::Robot;
use telerun::teleop::sample::Sample;

/// Arguments of `telerun replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The trajectory file (telerun.trajectory/1).
    pub(crate) trajectory: PathBuf,
    /// Θ to play instead of the file's, as NAME=VALUE pairs: A1, A2, d1, d2, omega, phi.
    #[arg(long, value_delimiter = ',')]
    pub(crate) theta: Vec<String>,
    /// Transient periods before measuring.
    #[arg(long, default_value_t = 5)]
    pub(crate) transient: u32,
    /// Periods measured.
    #[arg(long, default_value_t = 20)]
    pub(crate) periods: u32,
    /// The robot (a hopper description).
    #[arg(long, default_value = "hopper")]
    pub(crate) robot: String,
    /// `sim`, or `shm:NAME` for a robot served by `telerun robot-sim --name NAME`.
    #[arg(long, default_value = "sim")]
    pub(crate) robot_backend: String,
    /// v0 of eq. 3.10, m/s (the trajectory's source velocity when not given).
    #[arg(long)]
    pub(crate) v0: Option<f64>,
    /// Record the replay to this CSV (with its .json sidecar), as `telerun record` does.
    #[arg(long)]
    pub(crate) record: Option<PathBuf>,
    /// Overwrite an existing recording.
    #[arg(long)]
    pub(crate) force: bool,
    /// Live rerun stream: `spawn`, `connect[=HOST:PORT]`, `save=PATH` or `off`.
    #[arg(long, default_value = "off")]
    pub(crate) rerun: RerunTarget,
}

/// What a replay measured, and with which Θ.
#[derive(Debug, Serialize)]
pub(crate) struct Report {
    #[serde(flatten)]
    pub(crate) metrics: Metrics,
    pub(crate) theta: Theta,
}

fn parse_theta(base: Theta, pairs: &[String]) -> anyhow::Result<Theta> {
    let mut theta = base;
    for pair in pairs {
        let Some((name, value)) = pair.split_once('=') else {
            bail!("--theta `{pair}`: expected NAME=VALUE");
        };
        let v: f64 = value
            .trim()
            .parse()
            .with_context(|| format!("--theta `{pair}`: `{value}` is not a number"))?;
        if !v.is_finite() {
            bail!("--theta `{pair}`: not finite");
        }
        let slot = match name.trim() {
            "A1" => &mut theta.A1,
            "A2" => &mut theta.A2,
            "d1" => &mut theta.d1,
            "d2" => &mut theta.d2,
            "omega" => &mut theta.omega,
            "phi" => &mut theta.phi,
            other => bail!("--theta: unknown parameter `{other}` (A1, A2, d1, d2, omega, phi)"),
        };
        *slot = v;
    }
    if theta.omega <= 0.0 {
        bail!("--theta: omega must be positive");
    }
    Ok(theta)
}

impl Args {
    /// The defaults of `telerun replay TRAJECTORY` on the simulated hopper (5 transient and 20
    /// measured periods, Θ from the file, no recording), for the commands that replay
    /// themselves (`demo`, `serve`).
    pub(crate) fn simulated(trajectory: PathBuf, rerun: RerunTarget) -> Self {
        Self {
            trajectory,
            theta: Vec::new(),
            transient: 5,
            periods: 20,
            robot: "hopper".into(),
            robot_backend: "sim".into(),
            v0: None,
            record: None,
            force: false,
            rerun,
        }
    }
}

/// Runs `telerun replay`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string(&execute(args)?)?);
    Ok(())
}

/// Plays and measures the trajectory `args` name.
pub(crate) fn execute(args: &Args) -> anyhow::Result<Report> {
    let trajectory = Trajectory::load(&args.trajectory)?;
    let theta = parse_theta(trajectory.theta, &args.theta)?;
    let description = RobotDescription::load(&args.robot)?;
    let RobotDescription::Hopper(hopper) = &description else {
        bail!(
            "--robot `{}`: replay plays two-joint trajectories on a hopper",
            args.robot
        );
    };
    let v0 = args
        .v0
        .or(trajectory.source.v0_m_s)
        .context("no v0: the trajectory's recording had no base_x; give --v0")?;
    if !(v0.is_finite() && v0 != 0.0) {
        bail!("v0 = {v0}: must be finite and non-zero");
    }
    if args.periods == 0 {
        bail!("--periods must be at least 1");
    }
    let node;
    let mut robot: Box<dyn Robot> = match args.robot_backend.split_once(':') {
        None if args.robot_backend == "sim" => Box::new(HopperSim::new(hopper)),
        Some(("shm", name)) if !name.is_empty() => {
            node = shm::node()?;
            let period = 1.0 / hopper.control_rate_hz;
            Box::new(ShmRobot::connect(
                &node,
                name,
                period,
                Duration::from_secs(5),
                Duration::from_secs(1),
            )?)
        }
        _ => bail!(
            "--robot-backend `{}`: expected `sim` or `shm:NAME`",
            args.robot_backend
        ),
    };
    let episode = Episode {
        transient: args.transient,
        periods: args.periods,
        mass_kg: hopper.body.mass_kg,
        v0,
    };
    let metadata = match &args.record {
        Some(_) => Some(Metadata::new(
            &hopper.name,
            locate("robot", "robots", robot::BUILTIN, &args.robot)?,
            Vec::new(),
            hopper.control_rate_hz,
            description.joints(),
            description.legs(),
        )),
        None => None,
    };
    let recording = args.record.as_deref().zip(metadata.as_ref());
    let mut outputs = Outputs::open(&description, recording, &args.rerun, args.force)?;
    let mut write_error = None;
    let metrics = episode.run(robot.as_mut(), &trajectory, &theta, |t, q, state| {
        if write_error.is_none() {
            let mut sample = Sample {
                t,
                devices: 1,
                robot: *state,
                ..Sample::default()
            };
            sample.q_da[..2].copy_from_slice(q);
            write_error = outputs.write(&sample).err();
        }
    })?;
    if let Some(e) = write_error {
        return Err(e.into());
    }
    if let Some(written) = outputs.finish()? {
        eprintln!("recorded {}", written.csv.display());
    }
    Ok(Report { metrics, theta })
}
