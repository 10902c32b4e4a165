//! A study over Θ as the library runs it (`telerun optimize`, `serve`, `bench`): open a new
//! study or resume one, play Θ0 as the baseline, run the sampler's rounds on simulated robots
//! (hopper or biped, in parallel) or on one external robot (in turn), and write `study.json`, `study.csv`,
//! `best.json` (the trajectory with the best Θ), `history.svg` (thesis figure 3.22),
//! `parameters.svg` (figure 3.21: the best Θ against Θ0) and `importance.svg` (see
//! `optimize::importance` for the estimate).
//!
//! In simulation each trial plays its episode on a fresh simulated robot, on `jobs` threads;
//! against an external robot trials run one after the other on the robot's own clock. Every
//! episode starts with the hold of `crate::replay::HOLD_S`. A stop (SIGINT in the commands)
//! ends the study after the running episodes and keeps every finished trial; resuming the
//! folder continues it. Before the study, Θ0 (the trajectory's own Θ) is played once as the
//! baseline the report compares with.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::replay::ReplayError;
use super::{open_robot, RobotBackend, SpecError};
use crate::config::{RobotDescription, Setting};
use crate::fit::trajectory::{Bounds, Theta, Trajectory, TrajectoryError};
use crate::optimize::record::{read_trials, StudyFile, StudyFileError, TrialWriter, FORMAT};
use crate::optimize::sampler::Kind;
use crate::optimize::{self, Objective, OptimizeError, Outcome, Player, Settings, State, Trial};
use crate::plot::{bars, chart, Line};
use crate::replay::{Episode, Metrics, Targets};
use crate::robot::sim::simulate;
use crate::robot::Robot;

/// The thesis's number of trials (3.4.3).
pub const TRIALS: usize = 50;

/// Episode threads of a simulated study by default (the two cores telerun is developed on;
/// the study is the same for any number).
pub const JOBS: usize = 2;

/// A new study.
#[derive(Debug, Clone)]
pub struct NewStudy {
    /// The trajectory optimised (a file or `thesis`); its bounds bound the search.
    pub trajectory: PathBuf,
    /// What is minimised.
    pub objective: Objective,
    /// Trials in all.
    pub trials: usize,
    /// Random start-up trials (TPE).
    pub startup: usize,
    /// The sampler.
    pub sampler: Kind,
    /// The seed the study follows from.
    pub seed: u64,
    /// Where the episodes run.
    pub backend: RobotBackend,
    /// Transient periods per episode.
    pub transient: u32,
    /// Measured periods per episode.
    pub periods: u32,
    /// v0 of eq. 3.10 (the trajectory's demonstration's when `None`).
    pub v0: Option<f64>,
    /// The output folder (default: `studies/<trajectory stem>`).
    pub out: Option<PathBuf>,
    /// Start over in a folder that holds a study.
    pub force: bool,
    /// The robot description.
    pub robot: String,
    /// Keys of the robot file changed for the study.
    pub set: Vec<Setting>,
}

impl NewStudy {
    /// The thesis's study of `trajectory` (CoT_v0, 50 trials, TPE after 5 start-up trials,
    /// seed 0) on the simulated hopper into `out`.
    pub fn new(trajectory: PathBuf, out: Option<PathBuf>) -> Self {
        Self {
            trajectory,
            objective: Objective::CotV0,
            trials: TRIALS,
            startup: 5,
            sampler: Kind::Tpe,
            seed: 0,
            backend: RobotBackend::Sim,
            transient: 5,
            periods: 20,
            v0: None,
            out,
            force: false,
            robot: "hopper".into(),
            set: Vec::new(),
        }
    }
}

/// Which study to run.
#[derive(Debug, Clone)]
pub enum StudyPlan {
    /// A new one.
    New(NewStudy),
    /// The one in `dir`, continued (to `trials` in all, when given).
    Resume {
        /// The study's folder.
        dir: PathBuf,
        /// The new total.
        trials: Option<usize>,
    },
}

/// A trial in the report.
#[derive(Debug, Clone, Serialize)]
pub struct TrialSummary {
    /// Its number (the baseline: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trial: Option<usize>,
    /// Θ played.
    pub theta: Theta,
    /// The objective's value.
    pub cost: Option<f64>,
    /// What the episode measured.
    pub metrics: Option<Metrics>,
    /// Why it failed (the baseline).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<Option<String>>,
}

/// What a study did.
#[derive(Debug, Clone, Serialize)]
pub struct StudyReport {
    /// What was minimised.
    pub objective: Objective,
    /// The sampler.
    pub sampler: Kind,
    /// The seed.
    pub seed: u64,
    /// Trials recorded in all.
    pub trials: usize,
    /// Of them complete.
    pub complete: usize,
    /// Whether a stop ended it early.
    pub interrupted: bool,
    /// Episode threads used.
    pub jobs: usize,
    /// Wall time of this run, s.
    pub wall_s: f64,
    /// Θ0.
    pub baseline: TrialSummary,
    /// The best trial.
    pub best: Option<TrialSummary>,
    /// (baseline − best) / baseline.
    pub improvement: Option<f64>,
    /// The study's folder.
    pub out: PathBuf,
}

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The trajectory could not be read.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The robot could not be loaded, or the trajectory does not fit its joints.
    #[error(transparent)]
    Robot(#[from] ReplayError),
    /// No v0 given and the trajectory's recording had none.
    #[error("no v0: the trajectory's recording had no base_x")]
    NoV0,
    /// A v0 that eq. 3.10 cannot divide by.
    #[error("v0 = {0}: must be finite and non-zero")]
    BadV0(f64),
    /// No measured periods.
    #[error("periods must be at least 1")]
    NoPeriods,
    /// A study's record exists in the folder (the error's path).
    #[error("study")]
    Exists(#[from] crate::overwrite::Exists),
    /// A file or folder could not be written.
    #[error("writing {}: {error}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The study's record could not be read or written.
    #[error(transparent)]
    Record(#[from] StudyFileError),
    /// The study itself failed (bounds, a record of another study).
    #[error(transparent)]
    Optimize(#[from] OptimizeError),
    /// The recorded robot backend or setting is not one telerun reads.
    #[error("study.json: {0}")]
    Recorded(String),
    /// The external robot could not be reached.
    #[error(transparent)]
    Open(#[from] super::OpenError),
}

impl From<SpecError> for StudyError {
    fn from(e: SpecError) -> Self {
        Self::Recorded(e.to_string())
    }
}

/// Runs the study `plan` names until it ends or `stop` is set, simulated episodes on `jobs`
/// threads; `on_trial` sees each new trial with the number finished before this run and the
/// total.
pub fn run_study(
    plan: &StudyPlan,
    jobs: usize,
    stop: &AtomicBool,
    on_trial: &mut dyn FnMut(&Trial, usize, usize),
) -> Result<StudyReport, StudyError> {
    let (dir, study, finished) = open(plan)?;
    let trajectory = Trajectory::open(&study.trajectory)?;
    // A resumed study's trajectory may have been fitted again since, over other channels.
    if study.bounds.channels() != Some(trajectory.channels.len()) {
        return Err(StudyError::Recorded(format!(
            "study.json's bounds are for {} channels; {} has {}",
            study.bounds.gain.len(),
            study.trajectory.display(),
            trajectory.channels.len()
        )));
    }
    let settings = study
        .set
        .iter()
        .map(|s| s.parse::<Setting>().map_err(StudyError::Recorded))
        .collect::<Result<Vec<_>, _>>()?;
    let description = robot_of(&study.robot, &settings, &trajectory)?;
    let episode = Episode {
        transient: study.transient,
        periods: study.periods,
        ..Episode::thesis(description.mass_kg(), study.v0_m_s)
    };
    let backend: RobotBackend = study.robot_backend.parse()?;
    let external = backend != RobotBackend::Sim;
    // One external robot plays every trial in turn; simulated trials get a fresh robot each.
    let mut robot = external
        .then(|| {
            open_robot(
                &backend,
                &description,
                1.0 / description.control_rate_hz(),
                Duration::from_secs(1),
            )
        })
        .transpose()?;
    // Every Θ drives the joints Θ0 does (checked by `robot_of`).
    let play = |robot: &mut dyn Robot, theta: &Theta| -> Outcome {
        let mut targets =
            Targets::new(&trajectory, theta, &description).map_err(|e| e.to_string())?;
        let metrics = episode
            .run(robot, &mut targets, |_, _, _| {})
            .map_err(|e| e.to_string())?;
        // A trial that throws a 3-D base over is failed, as a CPG study's fall is: the sampler
        // learns to stay away rather than from the speed of a robot on its back.
        if robot.state().fallen() {
            return Err("fell (the trunk tilted past 60 degrees)".into());
        }
        Ok(metrics)
    };
    let simulated = |theta: &Theta| -> Outcome { play(simulate(&description).as_mut(), theta) };
    let mut external_episode = |theta: &Theta| -> Outcome {
        play(robot.as_mut().ok_or("no external robot")?.as_mut(), theta)
    };
    let started = Instant::now();
    let baseline_outcome = if external {
        external_episode(&trajectory.theta)
    } else {
        simulated(&trajectory.theta)
    };
    let baseline = Trial::scored(
        0,
        trajectory.theta.clone(),
        study.objective,
        baseline_outcome,
    );
    let settings = Settings {
        objective: study.objective,
        trials: study.trials,
        startup: study.startup,
        sampler: study.sampler,
        seed: study.seed,
        bounds: study.bounds.clone(),
        theta0: trajectory.theta.clone(),
    };
    // The record is rewritten from what was read (a row cut by a kill goes), then appended to.
    let mut writer = TrialWriter::open(&dir, study.bounds.gain.len(), false)?;
    for t in &finished {
        writer.write(t)?;
    }
    let (jobs, player) = if external {
        (1, Player::Sequential(&mut external_episode))
    } else {
        let jobs = jobs.max(1);
        (
            jobs,
            Player::Parallel {
                jobs,
                play: &simulated,
            },
        )
    };
    let (done, total) = (finished.len(), study.trials);
    let trials = optimize::run(&settings, &finished, player, stop, &mut |t| {
        writer.write(t)?;
        on_trial(t, done, total);
        Ok(())
    })?;
    let wall = started.elapsed().as_secs_f64();
    let best = optimize::best(&trials);
    if let Some(b) = best {
        let mut out = trajectory.clone();
        out.theta = b.theta.clone();
        let path = dir.join("best.json");
        let text = serde_json::to_string_pretty(&out).map_err(|e| StudyError::Write {
            path: path.clone(),
            error: std::io::Error::other(e),
        })?;
        std::fs::write(&path, text + "\n").map_err(|error| StudyError::Write { path, error })?;
    }
    plots(&dir, &trials, &trajectory.theta, best, &study.bounds)?;
    let improvement = match (baseline.cost, best.and_then(|b| b.cost)) {
        (Some(b0), Some(b)) if b0 > 0.0 => Some((b0 - b) / b0),
        _ => None,
    };
    Ok(StudyReport {
        objective: study.objective,
        sampler: study.sampler,
        seed: study.seed,
        trials: trials.len(),
        complete: trials.iter().filter(|t| t.state == State::Complete).count(),
        interrupted: trials.len() < study.trials,
        jobs,
        wall_s: wall,
        baseline: TrialSummary {
            trial: None,
            theta: trajectory.theta,
            cost: baseline.cost,
            metrics: baseline.metrics,
            error: Some(baseline.error),
        },
        best: best.map(|b| TrialSummary {
            trial: Some(b.number),
            theta: b.theta.clone(),
            cost: b.cost,
            metrics: b.metrics.clone(),
            error: None,
        }),
        improvement,
        out: dir,
    })
}

/// The output folder, the study's settings and the trials already finished.
fn open(plan: &StudyPlan) -> Result<(PathBuf, StudyFile, Vec<Trial>), StudyError> {
    let new = match plan {
        StudyPlan::Resume { dir, trials } => {
            let mut study = StudyFile::load(dir)?;
            if let Some(trials) = trials {
                study.trials = *trials;
            }
            let finished = read_trials(dir, study.bounds.gain.len(), study.v0_m_s)?;
            study.save(dir)?;
            return Ok((dir.clone(), study, finished));
        }
        StudyPlan::New(new) => new,
    };
    let trajectory = Trajectory::open(&new.trajectory)?;
    let v0 = new
        .v0
        .or(trajectory.source.v0_m_s)
        .ok_or(StudyError::NoV0)?;
    if !(v0.is_finite() && v0 != 0.0) {
        return Err(StudyError::BadV0(v0));
    }
    if new.periods == 0 {
        return Err(StudyError::NoPeriods);
    }
    let dir = new.out.clone().unwrap_or_else(|| {
        let stem = new
            .trajectory
            .file_stem()
            .map_or_else(|| "study".into(), |s| s.to_string_lossy().into_owned());
        Path::new("studies").join(stem)
    });
    if dir.join("study.csv").exists() && !new.force {
        return Err(crate::overwrite::Exists { path: dir }.into());
    }
    // The robot, its changed keys and the trajectory's joints on it are checked before
    // anything is written.
    robot_of(&new.robot, &new.set, &trajectory)?;
    std::fs::create_dir_all(&dir).map_err(|error| StudyError::Write {
        path: dir.clone(),
        error,
    })?;
    let study = StudyFile {
        format: FORMAT.into(),
        trajectory: new.trajectory.clone(),
        objective: new.objective,
        sampler: new.sampler,
        seed: new.seed,
        startup: new.startup,
        trials: new.trials,
        transient: new.transient,
        periods: new.periods,
        v0_m_s: v0,
        bounds: trajectory.bounds.clone(),
        robot_backend: new.backend.to_string(),
        robot: new.robot.clone(),
        set: new.set.iter().map(Setting::to_string).collect(),
    };
    study.save(&dir)?;
    Ok((dir, study, Vec::new()))
}

/// The robot `name` describes with `settings`, checked to have every joint `trajectory`
/// drives and no other without a target.
fn robot_of(
    name: &str,
    settings: &[Setting],
    trajectory: &Trajectory,
) -> Result<RobotDescription, StudyError> {
    let source = RobotDescription::source(name, settings).map_err(ReplayError::from)?;
    let description = RobotDescription::from_source(&source).map_err(ReplayError::from)?;
    Targets::new(trajectory, &trajectory.theta, &description).map_err(ReplayError::from)?;
    Ok(description)
}

/// The study's figures (see the module docs).
fn plots(
    dir: &Path,
    trials: &[Trial],
    theta0: &Theta,
    best: Option<&Trial>,
    bounds: &Bounds,
) -> Result<(), StudyError> {
    // On a log scale: one failed-looking trial (a robot hopping backwards costs ×100) would
    // flatten everything else.
    let costs: Vec<(f64, f64)> = trials
        .iter()
        .filter_map(|t| t.cost.map(|c| (t.number as f64, c.max(1e-9).log10())))
        .collect();
    let mut low = f64::INFINITY;
    let best_so_far: Vec<(f64, f64)> = costs
        .iter()
        .map(|&(n, c)| {
            low = low.min(c);
            (n, low)
        })
        .collect();
    let history = chart(
        "Study history (thesis figure 3.22)",
        "trial",
        "log10 cost",
        &[
            Line {
                name: "trial",
                points: &costs,
                colour: "#9aa1ad",
                dashed: true,
            },
            Line {
                name: "best so far",
                points: &best_so_far,
                colour: "#2a62c9",
                dashed: false,
            },
        ],
        None,
        false,
    );
    let b = bounds.free();
    let names = theta0.names();
    let change: Vec<(&str, f64)> = match best {
        Some(best) => {
            let (x0, x) = (theta0.values(), best.theta.values());
            names
                .iter()
                .enumerate()
                .map(|(p, name)| (name.as_str(), 100.0 * (x[p] - x0[p]) / (b[p][1] - b[p][0])))
                .collect()
        }
        None => Vec::new(),
    };
    let parameters = bars(
        "Best Θ against Θ0, % of each bound's width (thesis figure 3.21)",
        "change [%]",
        &change,
    );
    let importance: Vec<(&str, f64)> = names
        .iter()
        .zip(optimize::importance(trials))
        .map(|(n, v)| (n.as_str(), v))
        .collect();
    let importance = bars(
        "Parameter importance (share of the cost's variance its quartile explains)",
        "importance",
        &importance,
    );
    for (name, svg) in [
        ("history.svg", history),
        ("parameters.svg", parameters),
        ("importance.svg", importance),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, svg).map_err(|error| StudyError::Write { path, error })?;
    }
    Ok(())
}
