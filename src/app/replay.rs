//! Replaying a trajectory: the robot it plays on (a hopper or a biped, simulated or
//! external), the episode (`replay::Episode`), the recording of it if asked, the spread over
//! varied starts (the simulated hopper) and, for the thesis's own gait, table 3.5's row beside
//! it. `telerun replay`, `demo` and `serve` do it this way.

use std::path::{Path, PathBuf};
use std::time::Duration;

use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng as _};
use serde::Serialize;

use super::{open_robot, RobotBackend};
use crate::config::robot::HopperDescription;
use crate::config::{LoadError, RobotDescription, Setting, Source};
use crate::fit::trajectory::{Theta, Trajectory, TrajectoryError};
use crate::gait::cpg::{self, Preset, UnknownPreset};
use crate::kinematics::{SolveError, Vec2};
use crate::record::outputs::{OutputError, Outputs};
use crate::record::rerun_stream::RerunTarget;
use crate::recording::{Metadata, Shape};
use crate::replay::{
    cost_of_transport, Episode, GaitSource, Metrics, Spread, Targets, TargetsError,
};
use crate::robot::sim::quadruped::CpgSource;
use crate::robot::sim::quadruped::QuadrupedRobot;
use crate::robot::sim::{HopperSim, HopperStart};
use crate::robot::{Robot, RobotError, RobotState};
use crate::teleop::sample::Sample;

/// What to replay, on what, and how.
#[derive(Debug, Clone)]
pub struct ReplayRequest {
    /// A trajectory file, or `thesis`.
    pub trajectory: PathBuf,
    /// Parameters of Θ to play instead of the file's: (name, value), names as
    /// `Theta::names` (A1, d1, omega, phi2, …; `phi` is phi2).
    pub theta: Vec<(String, f64)>,
    /// n0, transient periods.
    pub transient: u32,
    /// n, measured periods.
    pub periods: u32,
    /// The robot description.
    pub robot: String,
    /// Keys of the robot file changed for this replay.
    pub set: Vec<Setting>,
    /// Where the robot runs.
    pub backend: RobotBackend,
    /// v0 of eq. 3.10 (the trajectory's demonstration's when `None`).
    pub v0: Option<f64>,
    /// Episodes from varied starts besides the nominal one (the simulated hopper only); 1:
    /// none.
    pub episodes: u32,
    /// Their seed.
    pub seed: u64,
    /// Record the nominal episode to this CSV.
    pub record: Option<PathBuf>,
    /// Overwrite an existing recording.
    pub force: bool,
    /// A live rerun stream of it.
    pub rerun: RerunTarget,
    /// Keep the nominal episode's state every this many seconds in the report (figures).
    pub keep_every_s: Option<f64>,
    /// Draw the gait's figures ([`gait_plots`]) into this folder (overwriting them only with
    /// `force`).
    pub plots: Option<PathBuf>,
}

impl ReplayRequest {
    /// The episode it asks for: its transient and measured periods, the thesis's hold, of a
    /// robot of `mass_kg` scored against `v0`.
    pub fn episode(&self, mass_kg: f64, v0: f64) -> Episode {
        Episode {
            transient: self.transient,
            periods: self.periods,
            ..Episode::thesis(mass_kg, v0)
        }
    }

    /// The thesis's episode of `trajectory` on the simulated hopper, Θ from the file, no
    /// recording.
    pub fn new(trajectory: PathBuf) -> Self {
        Self {
            trajectory,
            theta: Vec::new(),
            transient: 5,
            periods: 20,
            robot: "hopper".into(),
            set: Vec::new(),
            backend: RobotBackend::Sim,
            v0: None,
            episodes: 1,
            seed: 0,
            record: None,
            force: false,
            rerun: RerunTarget::Off,
            keep_every_s: None,
            plots: None,
        }
    }
}

/// What a replay measured, and with which Θ.
#[derive(Debug, Serialize)]
pub struct ReplayReport {
    /// The nominal episode.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Θ played.
    pub theta: Theta,
    /// With more than one episode: the varied ones.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spread: Option<Episodes>,
    /// For the built-in `thesis` trajectory: table 3.5's row.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thesis: Option<TableRow>,
    /// The recording written, if asked.
    #[serde(skip)]
    pub recorded: Option<PathBuf>,
    /// The states kept ([`ReplayRequest::keep_every_s`]): episode time, state.
    #[serde(skip)]
    pub states: Vec<(f64, RobotState)>,
    /// The figures written ([`ReplayRequest::plots`]).
    #[serde(skip)]
    pub plots: Vec<PathBuf>,
}

/// The spread of v, CoT and clearance over varied episodes.
#[derive(Debug, Serialize)]
pub struct Episodes {
    /// How many.
    pub episodes: u32,
    /// Their seed.
    pub seed: u64,
    /// v, m/s.
    pub v_m_s: Spread,
    /// CoT.
    pub cot: Spread,
    /// Foot clearance, m.
    pub clearance_m: Spread,
}

/// A row of table 3.5 (hardware, five episodes; ± half the range).
#[derive(Debug, Serialize)]
pub struct TableRow {
    /// Which row.
    pub row: &'static str,
    /// CoT, ±.
    pub cot: [f64; 2],
    /// v, ±, m/s.
    pub v_m_s: [f64; 2],
    /// Foot clearance, m.
    pub clearance_m: f64,
}

/// Table 3.5, Θ0 with the old foot tip (the demonstration's).
pub const TABLE_3_5_THETA0: TableRow = TableRow {
    row: "table 3.5, Θ0, old foot tip (hardware)",
    cot: [0.2467, 0.0214],
    v_m_s: [0.6268, 0.0283],
    clearance_m: 0.048,
};

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The trajectory could not be read.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The robot description could not be loaded.
    #[error(transparent)]
    Robot(#[from] LoadError),
    /// The trajectory does not fit the robot's joints.
    #[error(transparent)]
    Targets(#[from] TargetsError),
    /// A CPG gait walks the quadruped only.
    #[error("robot `{0}`: a CPG gait walks a quadruped")]
    NotQuadruped(String),
    /// A CPG gait is played once.
    #[error("a CPG gait plays one episode")]
    CpgEpisodes,
    /// A figure exists and overwriting was not asked for.
    #[error("the gait's figures")]
    Exists(#[from] crate::overwrite::Exists),
    /// A figure could not be written.
    #[error("{}: {error}", path.display())]
    Plots {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// No CPG preset of that name.
    #[error(transparent)]
    Preset(#[from] UnknownPreset),
    /// Varied starts are the simulated hopper's.
    #[error("robot `{0}`: varied episodes vary the simulated hopper's start; a biped replays one episode")]
    VariedBiped(String),
    /// A parameter of Θ to play is unknown or out of range.
    #[error("Θ: {0}")]
    Theta(String),
    /// No v0 given and the trajectory's recording had none.
    #[error("no v0: the trajectory's recording had no base_x")]
    NoV0,
    /// A v0 that eq. 3.10 cannot divide by.
    #[error("v0 = {0}: must be finite and non-zero")]
    BadV0(f64),
    /// No measured periods, or no episodes.
    #[error("{0} must be at least 1")]
    Zero(&'static str),
    /// Varied starts need the simulated robot.
    #[error(
        "varied episodes vary the simulated robot's start; an external robot starts where it is"
    )]
    VariedExternal,
    /// The external robot could not be reached.
    #[error(transparent)]
    Open(#[from] super::OpenError),
    /// The recording or the rerun stream failed.
    #[error("recording the replay")]
    Output(#[from] OutputError),
    /// The episode failed (divergence, an unresponsive robot).
    #[error(transparent)]
    Episode(#[from] RobotError),
    /// A varied start could not be built or played.
    #[error("varied episode {episode}: {message}")]
    Varied {
        /// Which.
        episode: u32,
        /// Why.
        message: String,
    },
}

/// Θ of `trajectory` with the parameters `changes` set (names as `Theta::names`).
pub fn theta_with(
    trajectory: &Trajectory,
    changes: &[(String, f64)],
) -> Result<Theta, ReplayError> {
    let mut theta = trajectory.theta.clone();
    for (name, value) in changes {
        if !value.is_finite() {
            return Err(ReplayError::Theta(format!(
                "{name} = {value} is not finite"
            )));
        }
        theta.set(name, *value).ok_or_else(|| {
            ReplayError::Theta(format!(
                "unknown parameter `{name}` ({})",
                theta.names().join(", ")
            ))
        })?;
    }
    if theta.omega <= 0.0 {
        return Err(ReplayError::Theta("omega must be positive".into()));
    }
    Ok(theta)
}

/// Plays and measures what `request` asks.
pub fn replay(request: &ReplayRequest) -> Result<ReplayReport, ReplayError> {
    let trajectory = Trajectory::open(&request.trajectory)?;
    let theta = theta_with(&trajectory, &request.theta)?;
    let source = RobotDescription::source(&request.robot, &request.set)?;
    let description = RobotDescription::from_source(&source)?;
    let targets = Targets::new(&trajectory, &theta, &description)?;
    let v0 = request
        .v0
        .or(trajectory.source.v0_m_s)
        .ok_or(ReplayError::NoV0)?;
    if !(v0.is_finite() && v0 != 0.0) {
        return Err(ReplayError::BadV0(v0));
    }
    if request.periods == 0 {
        return Err(ReplayError::Zero("periods"));
    }
    if request.episodes == 0 {
        return Err(ReplayError::Zero("episodes"));
    }
    if request.episodes > 1 && request.backend != RobotBackend::Sim {
        return Err(ReplayError::VariedExternal);
    }
    let hopper = match &description {
        RobotDescription::Hopper(d) => Some(d),
        RobotDescription::Biped(_) | RobotDescription::Quadruped(_) => None,
    };
    if request.episodes > 1 && hopper.is_none() {
        return Err(ReplayError::VariedBiped(request.robot.clone()));
    }
    let mut robot = open_robot(
        &request.backend,
        &description,
        1.0 / description.control_rate_hz(),
        Duration::from_secs(1),
    )?;
    let episode = request.episode(description.mass_kg(), v0);
    let played = play(
        request,
        &description,
        &source,
        robot.as_mut(),
        &episode,
        &mut targets.clone(),
    )?;
    let spread = hopper
        .filter(|_| request.episodes > 1)
        .map(|hopper| spread(request, hopper, &episode, &targets))
        .transpose()?;
    let thesis = (trajectory == Trajectory::thesis()).then_some(TABLE_3_5_THETA0);
    Ok(ReplayReport {
        metrics: played.metrics,
        theta,
        spread,
        thesis,
        recorded: played.recorded,
        states: played.states,
        plots: played.plots,
    })
}

/// What [`play`] gives.
struct Played {
    /// The measured episode.
    metrics: Metrics,
    /// The recording written.
    recorded: Option<PathBuf>,
    /// The states kept.
    states: Vec<(f64, RobotState)>,
    /// The figures written.
    plots: Vec<PathBuf>,
}

/// Plays `gait` on `robot` as `episode` says, recording it, keeping states and drawing the
/// gait's figures as `request` asks (the states every [`PLOT_EVERY_S`] at least, for the
/// figures).
fn play(
    request: &ReplayRequest,
    description: &RobotDescription,
    source: &Source,
    robot: &mut dyn Robot,
    episode: &Episode,
    gait: &mut dyn GaitSource,
) -> Result<Played, ReplayError> {
    // A replay has no devices, and its recording no device columns.
    let shape = Shape {
        devices: 0,
        ..description.shape()
    };
    let metadata = request.record.as_ref().map(|_| {
        Metadata::new(
            description.name(),
            source.clone().into(),
            Vec::new(),
            description.control_rate_hz(),
            shape,
        )
    });
    let recording = request.record.as_deref().zip(metadata.as_ref());
    let mut outputs = Outputs::open(description, recording, &request.rerun, request.force)?;
    let mut write_error = None;
    let mut states = Vec::new();
    let mut next_kept = 0.0;
    let keep_every_s = match (request.keep_every_s, &request.plots) {
        (Some(every), Some(_)) => Some(every.min(PLOT_EVERY_S)),
        (None, Some(_)) => Some(PLOT_EVERY_S),
        (every, None) => every,
    };
    let metrics = episode.run(robot, gait, |t, q, state| {
        if let Some(every) = keep_every_s {
            if t >= next_kept {
                states.push((t, *state));
                next_kept += every;
            }
        }
        if write_error.is_none() {
            let sample = Sample {
                t,
                devices: 0,
                robot: *state,
                q_da: *q,
                ..Sample::default()
            };
            write_error = outputs.write(&sample).err();
        }
    })?;
    if let Some(e) = write_error {
        return Err(e.into());
    }
    let recorded = outputs.finish()?.map(|written| written.csv);
    let plots = match &request.plots {
        Some(dir) => write_gait_plots(dir, &states, request.force)?,
        None => Vec::new(),
    };
    Ok(Played {
        metrics,
        recorded,
        states,
        plots,
    })
}

/// Writes [`gait_plots`] of `states` into `dir` (made if missing), refusing to overwrite a
/// figure unless `force`; the files written.
pub fn write_gait_plots(
    dir: &Path,
    states: &[(f64, RobotState)],
    force: bool,
) -> Result<Vec<PathBuf>, ReplayError> {
    let failed = |path: &Path| {
        let path = path.to_path_buf();
        move |error| ReplayError::Plots { path, error }
    };
    std::fs::create_dir_all(dir).map_err(failed(dir))?;
    let mut written = Vec::new();
    for (name, svg) in gait_plots(states) {
        let path = dir.join(name);
        crate::overwrite::refuse(&path, force)?;
        std::fs::write(&path, svg).map_err(failed(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// The CPG preset a trajectory argument names (`cpg:trot-slow` names `trot-slow`), if any.
pub fn cpg_preset(trajectory: &Path) -> Option<&str> {
    trajectory.to_str()?.strip_prefix(CPG_PREFIX)
}

/// The robot a trajectory argument plays on when none is named: the quadruped for a CPG
/// gait, else the hopper.
pub fn default_robot(trajectory: &Path) -> &'static str {
    if cpg_preset(trajectory).is_some() {
        "quadruped"
    } else {
        "hopper"
    }
}

/// The feet's names in a robot's order, for `feet` feet: the hopper's one, the biped's left
/// and right, the quadruped's FR, FL, RR, RL.
fn foot_names(feet: usize) -> &'static [&'static str] {
    match feet {
        0 | 1 => &["foot"],
        2 => &["left", "right"],
        _ => &["FR", "FL", "RR", "RL"],
    }
}

/// The prefix that names a CPG preset where a trajectory goes: `cpg:trot-slow`.
pub const CPG_PREFIX: &str = "cpg:";

/// v0 of eq. 3.10 for a CPG gait when none is given, m/s: a trot's speed, between the CPG
/// report's slow and fast trots (table 2.5: 0.218 and 0.355 m/s).
pub const CPG_V0_M_S: f64 = 0.3;

/// What a CPG gait's replay measured, and which gait it played.
#[derive(Debug, Serialize)]
pub struct CpgReport {
    /// The episode.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// The preset.
    pub preset: String,
    /// Its parameters as played (Θ: `cpg::Gait::THETA`).
    pub theta: std::collections::BTreeMap<String, f64>,
    /// The duty factor its pattern commands (π/ω_stance over the stride).
    pub commanded_duty_factor: f64,
    /// The CPG report's eq. 3.3 with E read as what the motors consume, E⁺ = ∫ Σ max(0, τ_j
    /// q̇_a) dt over the measured strides (nothing credited for what the springs or links give
    /// back), beside `cot`, eq. 3.11's signed E; from the simulator's ledger (none for an
    /// external robot).
    pub cot_consumed: Option<f64>,
    /// The recording written, if asked.
    #[serde(skip)]
    pub recorded: Option<PathBuf>,
    /// The states kept ([`ReplayRequest::keep_every_s`]): episode time, state.
    #[serde(skip)]
    pub states: Vec<(f64, RobotState)>,
    /// The figures written ([`ReplayRequest::plots`]).
    #[serde(skip)]
    pub plots: Vec<PathBuf>,
}

/// How often [`gait_plots`] wants a state, s: a swing lasts 20 ms at least
/// (`replay::MIN_FLIGHT_S`).
pub const PLOT_EVERY_S: f64 = 0.005;

/// A gait's figures from its states (kept every [`PLOT_EVERY_S`]), as SVG: the gait diagram
/// (each foot's stance phases over time, as the CPG report's figures 2.4–2.16; feet named
/// `feet`), and for a 3-D base the top view (the feet's paths, the centre of mass's and the
/// ZMP's, and the support polygon every half second).
pub fn gait_plots(states: &[(f64, RobotState)]) -> Vec<(&'static str, String)> {
    use crate::plot::{chart, timeline, Line};
    let feet = foot_names(states.first().map_or(1, |(_, s)| s.feet));
    let mut stances: Vec<Vec<(f64, f64)>> = vec![Vec::new(); feet.len()];
    for (k, bars) in stances.iter_mut().enumerate() {
        let mut since = None;
        for (t, s) in states {
            match (s.foot[k].contact, since) {
                (true, None) => since = Some(*t),
                (false, Some(t0)) => {
                    bars.push((t0, *t));
                    since = None;
                }
                _ => {}
            }
        }
        if let (Some(t0), Some((t, _))) = (since, states.last()) {
            bars.push((t0, *t));
        }
    }
    let rows: Vec<(&str, &[(f64, f64)])> = feet
        .iter()
        .zip(&stances)
        .map(|(name, bars)| (*name, bars.as_slice()))
        .collect();
    let mut figures = vec![(
        "gait-diagram.svg",
        timeline("Gait diagram: stance phases", "t, s", &rows),
    )];
    if states.iter().any(|(_, s)| s.spatial.is_filled()) {
        let path = |f: &dyn Fn(&RobotState) -> (f64, f64)| -> Vec<(f64, f64)> {
            states.iter().map(|(_, s)| f(s)).collect()
        };
        let mut paths: Vec<Vec<(f64, f64)>> = (0..feet.len())
            .map(|k| path(&|s| (s.foot[k].in_world[0], s.foot[k].lateral.in_world)))
            .collect();
        paths.push(path(&|s| (s.com[0], s.spatial.com_y[0])));
        paths.push(path(&|s| (s.spatial.zmp[0], s.spatial.zmp[1])));
        let mut polygons = Vec::new();
        let mut next = 0.0;
        for (t, s) in states {
            if *t < next {
                continue;
            }
            next = t + 0.5;
            let support = s.support();
            let corners = support.corners();
            if let Some(first) = corners.first() {
                let mut ring: Vec<(f64, f64)> = corners.iter().map(|p| (p[0], p[1])).collect();
                ring.push((first[0], first[1]));
                polygons.push(ring);
            }
        }
        const COLOURS: [&str; 4] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];
        let mut lines: Vec<Line> = feet
            .iter()
            .zip(&paths)
            .enumerate()
            .map(|(k, (name, points))| Line {
                name,
                points,
                colour: COLOURS[k % COLOURS.len()],
                dashed: false,
            })
            .collect();
        lines.push(Line {
            name: "centre of mass",
            points: &paths[feet.len()],
            colour: "#000",
            dashed: false,
        });
        lines.push(Line {
            name: "ZMP",
            points: &paths[feet.len() + 1],
            colour: "#ff7f0e",
            dashed: true,
        });
        lines.extend(polygons.iter().map(|ring| Line {
            name: "",
            points: ring,
            colour: "#999",
            dashed: false,
        }));
        figures.push((
            "top-view.svg",
            chart(
                "Top view: feet, centre of mass, ZMP, support polygons (every 0.5 s)",
                "x, m",
                "y, m",
                &lines,
                None,
                true,
            ),
        ));
    }
    figures
}

/// Plays CPG preset `preset` (with `request.theta`'s changes to its Θ) on the quadruped
/// `request.robot`: simulated, the robot servoed with the preset's gains (tables 2.2–2.4); an
/// external robot with its own servo. `request.trajectory`, `episodes` and `seed` do not
/// apply.
pub fn replay_cpg(request: &ReplayRequest, preset: &str) -> Result<CpgReport, ReplayError> {
    let preset: Preset = preset.parse()?;
    let mut gait = preset.gait();
    for (name, value) in &request.theta {
        if !value.is_finite() || *value < 0.0 {
            return Err(ReplayError::Theta(format!(
                "{name} = {value}: must be finite and not negative"
            )));
        }
        gait.set(name, *value).ok_or_else(|| {
            ReplayError::Theta(format!(
                "unknown parameter `{name}` of a CPG gait ({})",
                cpg::Gait::THETA.join(", ")
            ))
        })?;
    }
    if gait.hopf.omega_stance <= 0.0 || gait.hopf.omega_swing <= 0.0 {
        return Err(ReplayError::Theta(
            "omega_stance and omega_swing must be positive".into(),
        ));
    }
    let source = RobotDescription::source(&request.robot, &request.set)?;
    let description = RobotDescription::from_source(&source)?;
    let RobotDescription::Quadruped(quadruped) = &description else {
        return Err(ReplayError::NotQuadruped(request.robot.clone()));
    };
    let v0 = request.v0.unwrap_or(CPG_V0_M_S);
    if !(v0.is_finite() && v0 != 0.0) {
        return Err(ReplayError::BadV0(v0));
    }
    if request.periods == 0 {
        return Err(ReplayError::Zero("periods"));
    }
    if request.episodes > 1 {
        return Err(ReplayError::CpgEpisodes);
    }
    let mut robot: Box<dyn Robot> = match request.backend {
        RobotBackend::Sim => Box::new(QuadrupedRobot::with_gains(quadruped, gait.gains.into())),
        _ => open_robot(
            &request.backend,
            &description,
            1.0 / description.control_rate_hz(),
            Duration::from_secs(1),
        )?,
    };
    let episode = request.episode(description.mass_kg(), v0);
    let mut cpg = CpgSource::new(gait, quadruped);
    let Played {
        metrics,
        recorded,
        states,
        plots,
    } = play(
        request,
        &description,
        &source,
        robot.as_mut(),
        &episode,
        &mut cpg,
    )?;
    let cot_consumed = metrics.ledger.map(|b| {
        cost_of_transport(
            b.ledger.spring_input_positive,
            description.mass_kg(),
            metrics.distance_m,
        )
    });
    Ok(CpgReport {
        metrics,
        preset: preset.name().to_string(),
        theta: cpg::Gait::THETA
            .iter()
            .filter_map(|n| gait.get(n).map(|v| (n.to_string(), v)))
            .collect(),
        commanded_duty_factor: gait.duty_factor(),
        cot_consumed,
        recorded,
        states,
        plots,
    })
}

/// `start` varied: dropped from up to 1 cm, pushed by up to ±0.05 m/s forwards or backwards.
pub fn vary(rng: &mut StdRng, start: HopperStart) -> HopperStart {
    HopperStart {
        height: rng.random_range(0.0..0.01),
        velocity: Vec2::new(rng.random_range(-0.05..0.05), 0.0),
        ..start
    }
}

/// The start of a varied episode: standing at x_0, [`vary`]-ed, the trajectory entered at any
/// phase.
fn varied(rng: &mut StdRng, d: &HopperDescription) -> (HopperStart, f64) {
    let start = vary(rng, HopperStart::standing(Vec2::from(d.mapping.x0_m)));
    (start, rng.random_range(0.0..1.0))
}

/// The varied episodes, on fresh simulated hoppers.
fn spread(
    request: &ReplayRequest,
    hopper: &HopperDescription,
    episode: &Episode,
    targets: &Targets,
) -> Result<Episodes, ReplayError> {
    let mut rng = StdRng::seed_from_u64(request.seed);
    let mut runs = Vec::new();
    for k in 0..request.episodes {
        let (start, phase) = varied(&mut rng, hopper);
        let failed = |message: String| ReplayError::Varied {
            episode: k,
            message: format!("{message} (start {start:?}, phase {phase})"),
        };
        let mut robot =
            HopperSim::with_start(hopper, start).map_err(|e: SolveError| failed(e.to_string()))?;
        let m = Episode { phase, ..*episode }
            .run(&mut robot, &mut targets.clone(), |_, _, _| {})
            .map_err(|e| failed(e.to_string()))?;
        runs.push(m);
    }
    let of = |f: fn(&Metrics) -> f64| Spread::of(&runs.iter().map(f).collect::<Vec<_>>());
    Ok(Episodes {
        episodes: request.episodes,
        seed: request.seed,
        v_m_s: of(|m| m.v_m_s),
        cot: of(|m| m.cot),
        clearance_m: of(|m| m.clearance_m),
    })
}
