//! `telerun optimize`: a study over Θ for the lowest CoT or CoT_v0 (`telerun::app::study`: the
//! baseline, the rounds, SIGINT and `--resume`, the files in `--out`), with a progress bar and
//! one JSON report on stdout.
//!
//! `telerun optimize cpg:PRESET` searches a CPG gait's Θ on the simulated quadruped instead
//! (`telerun::app::cpg_study`): the same samplers and objectives, the trials one after the
//! other, the report on stdout (no study folder, no `--resume`).

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::{bail, Context};
use telerun::app::cpg_study::{cpg_study, CpgStudyRequest};
use telerun::app::replay::{cpg_preset, default_robot, CPG_V0_M_S};
use telerun::app::study::{run_study, NewStudy, StudyError, StudyPlan, StudyReport, JOBS, TRIALS};
use telerun::app::RobotBackend;
use telerun::config::Setting;
use telerun::optimize::sampler::Kind;
use telerun::optimize::{Objective, Trial};

/// Arguments of `telerun optimize`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The trajectory to optimise (telerun.trajectory/2 or /1, or `thesis`); its bounds bound the
    /// search. Or `cpg:PRESET`, a CPG gait on the quadruped. Not needed with --resume.
    trajectory: Option<PathBuf>,
    /// What to minimise.
    #[arg(long, value_enum, default_value = "cot-v0")]
    objective: Objective,
    /// Trials in all (50 by default; with --resume: the new total).
    #[arg(long)]
    trials: Option<usize>,
    /// Random start-up trials before TPE (CMA-ES starts from Θ0 without them).
    #[arg(long, default_value_t = 5)]
    startup: usize,
    /// The sampler (`tpe`, `cmaes` or `random`).
    #[arg(long, value_enum, default_value = "tpe")]
    sampler: Kind,
    /// The seed the whole study follows from.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Threads for the episodes in simulation (the study is the same for any number).
    #[arg(long, default_value_t = JOBS)]
    jobs: usize,
    /// `sim`, or `shm:NAME` for a robot served by `telerun robot-sim --name NAME` (trials one
    /// after the other).
    #[arg(long, default_value = "sim")]
    robot_backend: RobotBackend,
    /// Transient periods per episode.
    #[arg(long, default_value_t = 5)]
    transient: u32,
    /// Measured periods per episode.
    #[arg(long, default_value_t = 20)]
    periods: u32,
    /// v0 of eq. 3.10, m/s (the trajectory's source velocity when not given).
    #[arg(long)]
    v0: Option<f64>,
    /// The output folder (default: studies/<trajectory stem>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the study in this folder.
    #[arg(long, conflicts_with_all = ["trajectory", "out"])]
    resume: Option<PathBuf>,
    /// Start over in a folder that holds a study.
    #[arg(long)]
    force: bool,
    /// The robot: `hopper`, `biped`, `quadruped` or a robot file (default: the hopper, or
    /// the quadruped for a CPG gait).
    #[arg(long)]
    robot: Option<String>,
    /// Change a key of the robot file for the study, KEY=VALUE (repeatable), e.g.
    /// `--set contact.stiffness_n_per_m=5000` (recorded in study.json).
    #[arg(long = "set")]
    set: Vec<Setting>,
}

impl Args {
    /// The study these arguments describe.
    fn plan(&self) -> anyhow::Result<StudyPlan> {
        if let Some(dir) = &self.resume {
            return Ok(StudyPlan::Resume {
                dir: dir.clone(),
                trials: self.trials,
            });
        }
        let trajectory = self
            .trajectory
            .clone()
            .context("give the trajectory to optimise (or --resume DIR)")?;
        Ok(StudyPlan::New(NewStudy {
            objective: self.objective,
            trials: self.trials.unwrap_or(TRIALS),
            startup: self.startup,
            sampler: self.sampler,
            seed: self.seed,
            backend: self.robot_backend.clone(),
            transient: self.transient,
            periods: self.periods,
            v0: self.v0,
            force: self.force,
            robot: self.robot.clone().unwrap_or_else(|| "hopper".into()),
            set: self.set.clone(),
            ..NewStudy::new(trajectory, self.out.clone())
        }))
    }
}

/// Runs `telerun optimize`: the study with a progress bar (plain lines when not on a
/// terminal), stopped cleanly by SIGINT or SIGTERM; prints the report.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let trajectory = args.trajectory.as_deref();
    if let Some((trajectory, preset)) = trajectory.and_then(|t| Some((t, cpg_preset(t)?))) {
        if args.out.is_some() || args.robot_backend != RobotBackend::Sim {
            bail!("a CPG study runs on the simulated quadruped and writes no folder: drop --out and --robot-backend");
        }
        let report = cpg_study(&CpgStudyRequest {
            preset: preset.to_string(),
            trials: args.trials.unwrap_or(TRIALS),
            startup: args.startup,
            sampler: args.sampler,
            seed: args.seed,
            objective: args.objective,
            v0: args.v0.unwrap_or(CPG_V0_M_S),
            transient: args.transient,
            periods: args.periods,
            robot: args
                .robot
                .clone()
                .unwrap_or_else(|| default_robot(trajectory).into()),
            set: args.set.clone(),
        })?;
        println!("{}", serde_json::to_value(&report)?);
        return Ok(());
    }
    let stop = Arc::new(AtomicBool::new(false));
    super::run::stop_on_signals(&stop)?;
    let mut progress: Option<Progress> = None;
    let report = execute(&args.plan()?, args.jobs, &stop, &mut |t, done, total| {
        progress
            .get_or_insert_with(|| Progress::new(total, done))
            .update(t);
    })?;
    if let Some(p) = &progress {
        p.finish();
    }
    // As a JSON value: its keys sorted.
    println!("{}", serde_json::to_value(&report)?);
    Ok(())
}

/// Runs the study; refusals name the flag.
fn execute(
    plan: &StudyPlan,
    jobs: usize,
    stop: &AtomicBool,
    on_trial: &mut dyn FnMut(&Trial, usize, usize),
) -> anyhow::Result<StudyReport> {
    run_study(plan, jobs, stop, on_trial).map_err(|e| match e {
        StudyError::Exists(exists) => {
            anyhow::anyhow!(
                "{}: holds a study already (use --resume to continue it, or --force to start over)",
                exists.path.display()
            )
        }
        StudyError::NoV0 => anyhow::anyhow!("{e}; give --v0"),
        StudyError::NoPeriods => anyhow::anyhow!("--periods must be at least 1"),
        other => other.into(),
    })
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
