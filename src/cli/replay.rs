//! `telerun replay`: a trajectory played on the hopper as motor targets, measured like the
//! thesis (see `telerun::replay`); prints one JSON object: distance_m, time_s, v_m_s,
//! energy_j, cot, cot_v0, v0_m_s, clearance_m, hops, the energy ledger (simulation), the theta
//! used; with `--episodes N` the spread over N varied starts; for the built-in `thesis`
//! trajectory, table 3.5's Θ0 row beside it.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context};
use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng as _};
use serde::Serialize;
use telerun::app::{open_robot, RobotBackend};
use telerun::config::robot::HopperDescription;
use telerun::config::{RobotDescription, Setting};
use telerun::fit::trajectory::{Theta, Trajectory};
use telerun::kinematics::Vec2;
use telerun::record::outputs::Outputs;
use telerun::record::recorder::Metadata;
use telerun::record::rerun_stream::RerunTarget;
use telerun::replay::{Episode, Metrics, Spread};
use telerun::robot::sim::{HopperSim, HopperStart};
use telerun::teleop::sample::Sample;

/// Arguments of `telerun replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The trajectory file (telerun.trajectory/1), or `thesis` for the thesis's own gait
    /// (appendix B at table 3.4's Θ0).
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
    /// Change a key of the robot file for this run, KEY=VALUE (repeatable), e.g.
    /// `--set contact.stiffness_hz=100`.
    #[arg(long = "set")]
    pub(crate) set: Vec<Setting>,
    /// `sim`, or `shm:NAME` for a robot served by `telerun robot-sim --name NAME`.
    #[arg(long, default_value = "sim")]
    pub(crate) robot_backend: RobotBackend,
    /// v0 of eq. 3.10, m/s (the trajectory's source velocity when not given).
    #[arg(long)]
    pub(crate) v0: Option<f64>,
    /// Also play N episodes from varied starts (simulation) and report their spread.
    #[arg(long, default_value_t = 1)]
    pub(crate) episodes: u32,
    /// The seed of the varied starts.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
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
    /// With `--episodes N > 1`: the N varied episodes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) spread: Option<Episodes>,
    /// For the built-in `thesis` trajectory: table 3.5's row.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) thesis: Option<TableRow>,
}

/// The spread of v, CoT and clearance over varied episodes.
#[derive(Debug, Serialize)]
pub(crate) struct Episodes {
    episodes: u32,
    seed: u64,
    v_m_s: Spread,
    cot: Spread,
    clearance_m: Spread,
}

/// A row of table 3.5 (hardware, five episodes; ± half the range).
#[derive(Debug, Serialize)]
pub(crate) struct TableRow {
    row: &'static str,
    cot: [f64; 2],
    v_m_s: [f64; 2],
    clearance_m: f64,
}

/// Table 3.5, Θ0 with the old foot tip (the demonstration's).
pub(crate) const TABLE_3_5_THETA0: TableRow = TableRow {
    row: "table 3.5, Θ0, old foot tip (hardware)",
    cot: [0.2467, 0.0214],
    v_m_s: [0.6268, 0.0283],
    clearance_m: 0.048,
};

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
            set: Vec::new(),
            robot_backend: RobotBackend::Sim,
            v0: None,
            episodes: 1,
            seed: 0,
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

/// A hopper described by `name` with `settings` applied: the description and its source.
pub(crate) fn hopper(
    name: &str,
    settings: &[Setting],
) -> anyhow::Result<(HopperDescription, telerun::config::Source)> {
    let source = RobotDescription::source(name, settings)?;
    match RobotDescription::from_source(&source)? {
        RobotDescription::Hopper(d) => Ok((d, source)),
        RobotDescription::Biped(_) => {
            bail!("--robot `{name}`: replay plays two-joint trajectories on a hopper")
        }
    }
}

/// The start of a varied episode: dropped from up to 1 cm, pushed by up to ±0.05 m/s
/// forwards or backwards, the trajectory entered at any phase.
fn varied(rng: &mut StdRng, d: &HopperDescription) -> (HopperStart, f64) {
    let start = HopperStart {
        height: rng.random_range(0.0..0.01),
        velocity: Vec2::new(rng.random_range(-0.05..0.05), 0.0),
        ..HopperStart::standing(Vec2::from(d.mapping.x0_m))
    };
    (start, rng.random_range(0.0..1.0))
}

/// Plays and measures the trajectory `args` name.
pub(crate) fn execute(args: &Args) -> anyhow::Result<Report> {
    let trajectory = Trajectory::open(&args.trajectory)?;
    let theta = parse_theta(trajectory.theta, &args.theta)?;
    let (hopper, source) = self::hopper(&args.robot, &args.set)?;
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
    if args.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if args.episodes > 1 && args.robot_backend != RobotBackend::Sim {
        bail!(
            "--episodes varies the simulated robot's start; an external robot starts where it is"
        );
    }
    let description = RobotDescription::Hopper(hopper.clone());
    let mut robot = open_robot(
        &args.robot_backend,
        &description,
        1.0 / hopper.control_rate_hz,
        Duration::from_secs(1),
    )?;
    let episode = Episode {
        transient: args.transient,
        periods: args.periods,
        ..Episode::thesis(hopper.body.mass_kg, v0)
    };
    let metadata = args.record.as_ref().map(|_| {
        Metadata::new(
            &hopper.name,
            source.clone(),
            Vec::new(),
            hopper.control_rate_hz,
            description.joints(),
            description.legs(),
        )
    });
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
    let spread = (args.episodes > 1)
        .then(|| spread(args, &hopper, &episode, &trajectory, &theta))
        .transpose()?;
    let thesis = (trajectory == Trajectory::thesis()).then_some(TABLE_3_5_THETA0);
    Ok(Report {
        metrics,
        theta,
        spread,
        thesis,
    })
}

/// `--episodes N`: N episodes from varied starts on fresh simulated hoppers.
fn spread(
    args: &Args,
    hopper: &HopperDescription,
    episode: &Episode,
    trajectory: &Trajectory,
    theta: &Theta,
) -> anyhow::Result<Episodes> {
    let mut rng = StdRng::seed_from_u64(args.seed);
    let mut runs = Vec::new();
    for k in 0..args.episodes {
        let (start, phase) = varied(&mut rng, hopper);
        let mut robot = HopperSim::with_start(hopper, start)?;
        let m = Episode { phase, ..*episode }
            .run(&mut robot, trajectory, theta, |_, _, _| {})
            .with_context(|| format!("varied episode {k} (start {start:?}, phase {phase})"))?;
        runs.push(m);
    }
    let of = |f: fn(&Metrics) -> f64| Spread::of(&runs.iter().map(f).collect::<Vec<_>>());
    Ok(Episodes {
        episodes: args.episodes,
        seed: args.seed,
        v_m_s: of(|m| m.v_m_s),
        cot: of(|m| m.cot),
        clearance_m: of(|m| m.clearance_m),
    })
}
