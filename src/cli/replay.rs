//! `telerun replay`: a trajectory played on the hopper (motor targets) or the biped (link
//! targets through ESπ, its ankles by eq. 4.1/4.2 unless fitted), measured like the thesis
//! (`telerun::app::replay`); prints one JSON object: distance_m, time_s, v_m_s, energy_j, cot,
//! cot_v0, v0_m_s, clearance_m, hops (steps), step_length_m, cadence_per_min, double_support,
//! slip_m, the energy ledger (simulation), the theta used; with `--episodes N` the spread over
//! N varied starts (the hopper); for the built-in `thesis` trajectory, table 3.5's Θ0 row
//! beside it.
//!
//! `telerun replay cpg:PRESET` (trot-slow, trot-fast, pace, walk-fast, walk-slow, bound) plays
//! a CPG gait of the CPG report on the quadruped instead (`app::replay::replay_cpg`), its
//! `--theta` the gait's own parameters (omega_stance, omega_swing, coupling, d_step, g_c, g_p,
//! h); the report adds each foot's duty factor and phase against FR, the stride, the roll and
//! pitch amplitudes and the stability margin (every replay reports the footfalls).
//!
//! With `--policy FILE` it plays the balance task of thesis 3.5 instead (`app::balance`): the
//! hopper with γ free, the trajectory (`thesis`: 3.5.2's gait, Θ0 with d2 = −0.3 in the
//! thesis's convention) from `--start-s`, the learned policy adding its offsets at 66.6 Hz, in
//! Rust; `--episodes N` episodes (N > 1: from varied starts seeded `--seed`, `--seed` + 1, …,
//! as the Python environment's `reset(seed=…)` with `vary_start=True`). It prints each
//! episode's seconds, fall, distance, speed and return, and how many stayed up.

use std::path::PathBuf;

use anyhow::bail;
use telerun::app::balance::{play_policy, ActionMode, PolicyRequest, TaskSpec};
use telerun::app::replay::{
    cpg_preset, default_robot, replay, replay_cpg, ReplayError, ReplayReport, ReplayRequest,
};
use telerun::app::RobotBackend;
use telerun::config::Setting;
use telerun::record::rerun_stream::RerunTarget;

/// Arguments of `telerun replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The trajectory file (telerun.trajectory/2 or /1), `thesis` for the thesis's own gait
    /// (appendix B at table 3.4's Θ0), or `cpg:PRESET` for a CPG gait on the quadruped.
    trajectory: PathBuf,
    /// Θ to play instead of the file's, as NAME=VALUE pairs: A1…An, d1…dn, omega, phi2…phin
    /// (`phi` is phi2).
    #[arg(long, value_delimiter = ',', value_parser = theta_pair)]
    theta: Vec<(String, f64)>,
    /// Transient periods before measuring.
    #[arg(long, default_value_t = 5)]
    transient: u32,
    /// Periods measured.
    #[arg(long, default_value_t = 20)]
    periods: u32,
    /// The robot: `hopper`, `biped`, `quadruped` or a robot file (default: the hopper, or
    /// the quadruped for a CPG gait).
    #[arg(long)]
    robot: Option<String>,
    /// Change a key of the robot file for this run, KEY=VALUE (repeatable), e.g.
    /// `--set contact.stiffness_n_per_m=5000`.
    #[arg(long = "set")]
    set: Vec<Setting>,
    /// `sim`, or `shm:NAME` for a robot served by `telerun robot-sim --name NAME`.
    #[arg(long, default_value = "sim")]
    robot_backend: RobotBackend,
    /// v0 of eq. 3.10, m/s (the trajectory's source velocity when not given).
    #[arg(long)]
    v0: Option<f64>,
    /// Also play N episodes from varied starts (the simulated hopper) and report their spread;
    /// with --policy: N episodes, from varied starts when N > 1.
    #[arg(long, default_value_t = 1)]
    episodes: u32,
    /// The seed of the varied starts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Record the replay to this CSV (with its .json sidecar), as `telerun record` does.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Overwrite an existing recording (and figures).
    #[arg(long)]
    force: bool,
    /// Draw the gait diagram (each foot's stance phases) and, for the quadruped, the top view
    /// (feet, centre of mass, ZMP, support polygons) as SVG files into this folder.
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Live rerun stream: `spawn`, `connect[=HOST:PORT]`, `save=PATH` or `off`.
    #[arg(long, default_value = "off")]
    rerun: RerunTarget,
    /// Play the balance task (γ free) with this learned policy (`telerun.policy/1`);
    /// --transient, --periods and --v0 do not apply to it.
    #[arg(long)]
    policy: Option<PathBuf>,
    /// With --policy: the trajectory time the episodes start at, s.
    #[arg(long, default_value_t = 0.75, requires = "policy")]
    start_s: f64,
}

/// One `--theta` pair, `NAME=VALUE`.
fn theta_pair(pair: &str) -> Result<(String, f64), String> {
    let (name, value) = pair.split_once('=').ok_or("expected NAME=VALUE")?;
    let v = value
        .trim()
        .parse()
        .map_err(|_| format!("`{value}` is not a number"))?;
    Ok((name.trim().to_string(), v))
}

/// Runs `telerun replay`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if let Some(policy) = &args.policy {
        if args.robot_backend != RobotBackend::Sim
            || args.record.is_some()
            || args.rerun != RerunTarget::Off
        {
            bail!("--policy plays the simulated hopper only, without --record or --rerun");
        }
        let request = PolicyRequest {
            task: TaskSpec {
                trajectory: args.trajectory.clone(),
                theta: args.theta.clone(),
                start_s: Some(args.start_s),
                action: ActionMode::Joints,
                vary_start: args.episodes > 1,
                robot: args.robot.clone().unwrap_or_else(|| "hopper".into()),
                set: args.set.clone(),
            },
            policy: Some(policy.clone()),
            episodes: args.episodes,
            seed: args.seed,
        };
        let report = play_policy(&request)?;
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    let cpg = cpg_preset(&args.trajectory);
    let request = ReplayRequest {
        theta: args.theta.clone(),
        transient: args.transient,
        periods: args.periods,
        robot: args
            .robot
            .clone()
            .unwrap_or_else(|| default_robot(&args.trajectory).into()),
        set: args.set.clone(),
        backend: args.robot_backend.clone(),
        v0: args.v0,
        episodes: args.episodes,
        seed: args.seed,
        record: args.record.clone(),
        force: args.force,
        rerun: args.rerun.clone(),
        plots: args.plots.clone(),
        ..ReplayRequest::new(args.trajectory.clone())
    };
    let (json, recorded, plots) = match cpg {
        Some(preset) => {
            let report = replay_cpg(&request, preset).map_err(refusal)?;
            (
                serde_json::to_string(&report)?,
                report.recorded,
                report.plots,
            )
        }
        None => {
            let report = execute(&request)?;
            (
                serde_json::to_string(&report)?,
                report.recorded,
                report.plots,
            )
        }
    };
    if let Some(csv) = &recorded {
        eprintln!("recorded {}", csv.display());
    }
    for path in &plots {
        eprintln!("wrote {}", path.display());
    }
    println!("{json}");
    Ok(())
}

/// Replays as `request` asks; refusals name the flag.
pub(crate) fn execute(request: &ReplayRequest) -> anyhow::Result<ReplayReport> {
    replay(request).map_err(refusal)
}

/// A replay's error, naming the flag where one is to blame.
fn refusal(e: ReplayError) -> anyhow::Error {
    match e {
        ReplayError::Theta(message) => anyhow::anyhow!("--theta: {message}"),
        ReplayError::NoV0 => anyhow::anyhow!("{e}; give --v0"),
        ReplayError::Zero(what) => anyhow::anyhow!("--{what} must be at least 1"),
        ReplayError::VariedExternal | ReplayError::CpgEpisodes => {
            anyhow::anyhow!("--episodes: {e}")
        }
        ReplayError::NotQuadruped(_) => anyhow::anyhow!("--robot: {e}"),
        other => other.into(),
    }
}
