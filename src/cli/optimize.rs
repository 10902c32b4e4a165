//! `telerun optimize`: a study over Θ for the lowest CoT or CoT_v0 (see `telerun::optimize`).
//!
//! In simulation each trial plays its episode on a fresh simulated hopper, on `--jobs` threads;
//! against an external robot (`--robot-backend shm:NAME`) trials run one after the other on the
//! robot's own clock. Every episode starts with the hold of `telerun::replay::HOLD_S`. SIGINT
//! stops the study after the running episodes and keeps every finished trial; `--resume DIR`
//! continues it. Before the study, Θ0 (the trajectory's own Θ) is played once as the baseline
//! the report compares with. Output in `--out`: `study.json`, `study.csv` (see
//! `telerun::optimize::record`), `best.json` (the trajectory with Θ set to the best trial's),
//! `parameters.svg` (the best Θ against Θ0, thesis figure 3.21), `history.svg` (cost per
//! trial and the best so far, figure 3.22), `importance.svg` (see
//! `telerun::optimize::importance` for the estimate); and one JSON report on stdout.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use serde_json::json;
use telerun::app::{open_robot, RobotBackend};
use telerun::config::{RobotDescription, Setting};
use telerun::fit::plot::{bars, chart, Line};
use telerun::fit::trajectory::{Theta, Trajectory};
use telerun::optimize::record::{read_trials, StudyFile, TrialWriter, FORMAT};
use telerun::optimize::sampler::Kind;
use telerun::optimize::{self, Objective, Outcome, Player, Settings, State, Trial, PARAMETERS};
use telerun::replay::Episode;
use telerun::robot::sim::HopperSim;

/// Arguments of `telerun optimize`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The trajectory to optimise (telerun.trajectory/1, or `thesis`); its bounds bound the
    /// search. Not needed with --resume.
    pub(crate) trajectory: Option<PathBuf>,
    /// What to minimise.
    #[arg(long, value_enum, default_value = "cot-v0")]
    pub(crate) objective: Objective,
    /// Trials in all (with --resume: the new total).
    #[arg(long)]
    pub(crate) trials: Option<usize>,
    /// Random start-up trials before TPE.
    #[arg(long, default_value_t = 5)]
    pub(crate) startup: usize,
    /// The sampler (`tpe`, `cmaes` or `random`).
    #[arg(long, value_enum, default_value = "tpe")]
    pub(crate) sampler: Kind,
    /// The seed the whole study follows from.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Threads for the episodes in simulation (the study is the same for any number).
    #[arg(long, default_value_t = 2)]
    pub(crate) jobs: usize,
    /// `sim`, or `shm:NAME` for a robot served by `telerun robot-sim --name NAME` (trials one
    /// after the other).
    #[arg(long, default_value = "sim")]
    pub(crate) robot_backend: RobotBackend,
    /// Transient periods per episode.
    #[arg(long, default_value_t = 5)]
    pub(crate) transient: u32,
    /// Measured periods per episode.
    #[arg(long, default_value_t = 20)]
    pub(crate) periods: u32,
    /// v0 of eq. 3.10, m/s (the trajectory's source velocity when not given).
    #[arg(long)]
    pub(crate) v0: Option<f64>,
    /// The output folder (default: studies/<trajectory stem>).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Continue the study in this folder.
    #[arg(long, conflicts_with_all = ["trajectory", "out"])]
    pub(crate) resume: Option<PathBuf>,
    /// Start over in a folder that holds a study.
    #[arg(long)]
    pub(crate) force: bool,
    /// The robot (a hopper description).
    #[arg(long, default_value = "hopper")]
    pub(crate) robot: String,
    /// Change a key of the robot file for the study, KEY=VALUE (repeatable), e.g.
    /// `--set contact.stiffness_n_per_m=5000` (recorded in study.json).
    #[arg(long = "set")]
    pub(crate) set: Vec<Setting>,
}

/// Default number of trials (the thesis's study).
pub(crate) const TRIALS: usize = 50;

impl Args {
    /// A new study of `trajectory` into `out` with the defaults (`telerun serve` starts these).
    pub(crate) fn new(trajectory: PathBuf, out: PathBuf, trials: usize) -> Self {
        Self {
            trajectory: Some(trajectory),
            objective: Objective::CotV0,
            trials: Some(trials),
            startup: 5,
            sampler: Kind::Tpe,
            seed: 0,
            jobs: 2,
            robot_backend: RobotBackend::Sim,
            transient: 5,
            periods: 20,
            v0: None,
            out: Some(out),
            resume: None,
            force: false,
            robot: "hopper".into(),
            set: Vec::new(),
        }
    }
}

/// Runs `telerun optimize`: the study with a progress bar (plain lines when not on a
/// terminal), stopped cleanly by SIGINT or SIGTERM; prints the report.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing signal handlers")?;
    }
    let mut progress: Option<Progress> = None;
    let report = execute(args, &stop, &mut |t, done, total| {
        progress
            .get_or_insert_with(|| Progress::new(total, done))
            .update(t);
    })?;
    if let Some(p) = &progress {
        p.finish();
    }
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}

/// Runs the study `args` describe until it ends or `stop` is set; `on_trial` sees each new
/// trial with the number finished before this run and the total. Returns the report.
pub(crate) fn execute(
    args: &Args,
    stop: &AtomicBool,
    on_trial: &mut dyn FnMut(&Trial, usize, usize),
) -> anyhow::Result<serde_json::Value> {
    let (dir, study, finished) = open(args)?;
    let trajectory = Trajectory::open(&study.trajectory)?;
    let settings = study
        .set
        .iter()
        .map(|s| s.parse::<Setting>().map_err(anyhow::Error::msg))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (hopper, _) = telerun::app::replay::hopper(&study.robot, &settings)?;
    let episode = Episode {
        transient: study.transient,
        periods: study.periods,
        ..Episode::thesis(hopper.body.mass_kg, study.v0_m_s)
    };
    let backend: RobotBackend = study.robot_backend.parse()?;
    let external = backend != RobotBackend::Sim;
    // One external robot plays every trial in turn; simulated trials get a fresh robot each.
    let mut robot = external
        .then(|| {
            let description = RobotDescription::Hopper(hopper.clone());
            open_robot(
                &backend,
                &description,
                1.0 / hopper.control_rate_hz,
                Duration::from_secs(1),
            )
        })
        .transpose()?;
    let simulated = |theta: &Theta| -> Outcome {
        let mut robot = HopperSim::new(&hopper);
        episode
            .run(&mut robot, &trajectory, theta, |_, _, _| {})
            .map_err(|e| e.to_string())
    };
    let mut external_episode = |theta: &Theta| -> Outcome {
        let robot = robot.as_mut().ok_or("no external robot")?;
        episode
            .run(robot.as_mut(), &trajectory, theta, |_, _, _| {})
            .map_err(|e| e.to_string())
    };
    let started = Instant::now();
    let baseline_outcome = if !external {
        simulated(&trajectory.theta)
    } else {
        external_episode(&trajectory.theta)
    };
    let baseline = Trial::scored(0, trajectory.theta, study.objective, baseline_outcome);
    let settings = Settings {
        objective: study.objective,
        trials: study.trials,
        startup: study.startup,
        sampler: study.sampler,
        seed: study.seed,
        bounds: study.bounds,
        theta0: trajectory.theta,
    };
    // The record is rewritten from what was read (a row cut by a kill goes), then appended to.
    let mut writer = TrialWriter::open(&dir, false)?;
    for t in &finished {
        writer.write(t)?;
    }
    let (jobs, player) = if !external {
        let jobs = args.jobs.max(1);
        (
            jobs,
            Player::Parallel {
                jobs,
                play: &simulated,
            },
        )
    } else {
        (1, Player::Sequential(&mut external_episode))
    };
    let (done, total) = (finished.len(), study.trials);
    let trials = optimize::run(&settings, &finished, player, stop, &mut |t| {
        writer.write(t)?;
        on_trial(t, done, total);
        Ok(())
    })?;
    let wall = started.elapsed().as_secs_f64();
    let interrupted = trials.len() < study.trials;
    let best = optimize::best(&trials);
    if let Some(b) = best {
        let mut out = trajectory.clone();
        out.theta = b.theta;
        let path = dir.join("best.json");
        std::fs::write(&path, serde_json::to_string_pretty(&out)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    plots(&dir, &trials, &trajectory.theta, best, study.bounds)?;
    let base_cost = baseline.cost;
    let improvement = match (base_cost, best.and_then(|b| b.cost)) {
        (Some(b0), Some(b)) if b0 > 0.0 => Some((b0 - b) / b0),
        _ => None,
    };
    let report = json!({
        "objective": study.objective,
        "sampler": study.sampler,
        "seed": study.seed,
        "trials": trials.len(),
        "complete": trials.iter().filter(|t| t.state == State::Complete).count(),
        "interrupted": interrupted,
        "jobs": jobs,
        "wall_s": wall,
        "baseline": {"theta": trajectory.theta, "cost": base_cost, "metrics": baseline.metrics, "error": baseline.error},
        "best": best.map(|b| json!({"trial": b.number, "theta": b.theta, "cost": b.cost, "metrics": b.metrics})),
        "improvement": improvement,
        "out": dir,
    });
    Ok(report)
}

/// The output folder, the study's settings and the trials already finished.
fn open(args: &Args) -> anyhow::Result<(PathBuf, StudyFile, Vec<Trial>)> {
    if let Some(dir) = &args.resume {
        let mut study = StudyFile::load(dir)?;
        if let Some(trials) = args.trials {
            study.trials = trials;
        }
        let finished = read_trials(dir, study.v0_m_s)?;
        study.save(dir)?;
        return Ok((dir.clone(), study, finished));
    }
    let path = args
        .trajectory
        .clone()
        .context("give the trajectory to optimise (or --resume DIR)")?;
    let trajectory = Trajectory::open(&path)?;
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
    let dir = args.out.clone().unwrap_or_else(|| {
        let stem = path
            .file_stem()
            .map_or_else(|| "study".into(), |s| s.to_string_lossy().into_owned());
        Path::new("studies").join(stem)
    });
    if dir.join("study.csv").exists() && !args.force {
        return Err(
            telerun::optimize::record::RecordError::Exists(dir.display().to_string()).into(),
        );
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let study = StudyFile {
        format: FORMAT.into(),
        trajectory: path,
        objective: args.objective,
        sampler: args.sampler,
        seed: args.seed,
        startup: args.startup,
        trials: args.trials.unwrap_or(TRIALS),
        transient: args.transient,
        periods: args.periods,
        v0_m_s: v0,
        bounds: trajectory.bounds,
        robot_backend: args.robot_backend.to_string(),
        robot: args.robot.clone(),
        set: args.set.iter().map(Setting::to_string).collect(),
    };
    // The robot and its changed keys are checked before anything is written.
    telerun::app::replay::hopper(&study.robot, &args.set)?;
    study.save(&dir)?;
    Ok((dir, study, Vec::new()))
}

/// A progress bar on a terminal, plain lines otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    best: f64,
    total: usize,
}

impl Progress {
    fn new(total: usize, done: usize) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{bar:30} trial {pos}/{len}  best {msg}  ETA {eta}",
            ) {
                bar.set_style(style);
            }
            bar.set_position(done as u64);
            bar
        });
        Self {
            bar,
            best: f64::INFINITY,
            total,
        }
    }

    fn update(&mut self, t: &Trial) {
        if let Some(c) = t.cost {
            self.best = self.best.min(c);
        }
        let best = if self.best.is_finite() {
            format!("{:.4}", self.best)
        } else {
            "–".into()
        };
        match &self.bar {
            Some(bar) => {
                bar.set_message(best);
                bar.set_position(t.number as u64 + 1);
            }
            None => eprintln!(
                "trial {}/{}: {} (best {best})",
                t.number + 1,
                self.total,
                t.cost
                    .map_or_else(|| "failed".to_string(), |c| format!("{c:.4}"))
            ),
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

/// The study's figures (see the module docs).
fn plots(
    dir: &Path,
    trials: &[Trial],
    theta0: &Theta,
    best: Option<&Trial>,
    bounds: telerun::fit::trajectory::Bounds,
) -> anyhow::Result<()> {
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
    let b = optimize::bounds_array(&bounds);
    let change: Vec<(&str, f64)> = match best {
        Some(best) => {
            let (x0, x) = (optimize::to_array(theta0), optimize::to_array(&best.theta));
            PARAMETERS
                .iter()
                .enumerate()
                .map(|(p, name)| (*name, 100.0 * (x[p] - x0[p]) / (b[p][1] - b[p][0])))
                .collect()
        }
        None => Vec::new(),
    };
    let parameters = bars(
        "Best Θ against Θ0, % of each bound's width (thesis figure 3.21)",
        "change [%]",
        &change,
    );
    let importance: Vec<(&str, f64)> = PARAMETERS
        .iter()
        .zip(optimize::importance(trials))
        .map(|(n, v)| (*n, v))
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
        std::fs::write(&path, svg).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
