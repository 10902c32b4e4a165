//! `telerun bench`: speed figures as JSON on stdout.
//!
//! `sim`: the real-time factor of each simulated robot at its control rate with all its
//! substeps (rapier steps, motor controller), over `--seconds` of sim time (20 by default),
//! repeated `--repeats` times; the median is the figure to quote. The hopper hops
//! (`exercise::hop`), the biped sways (`exercise::sway`), so contacts open and close as in use.

use std::time::Instant;

use anyhow::Context;
use serde::Serialize;
use telerun::config::RobotDescription;
use telerun::robot::sim::{exercise, BipedSim, HopperSim};
use telerun::robot::{Robot, RobotCommand};

/// Arguments of `telerun bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sim time per run, s (at least 20 s for a figure worth quoting).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Runs per robot; the median is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
}

#[derive(Debug, Serialize)]
struct SimFigure {
    robot: String,
    workload: &'static str,
    control_rate_hz: f64,
    physics_rate_hz: f64,
    motor_rate_hz: Option<f64>,
    sim_seconds: f64,
    wall_seconds: Vec<f64>,
    real_time_factor_median: f64,
}

#[derive(Debug, Serialize)]
struct Report {
    sim: Vec<SimFigure>,
}

/// Wall time of `seconds` of sim time, s.
fn time_run(
    robot: &mut dyn Robot,
    seconds: f64,
    mut command: impl FnMut(f64) -> RobotCommand,
) -> anyhow::Result<f64> {
    let ticks = (seconds / robot.period()).round() as u64;
    let start = Instant::now();
    for _ in 0..ticks {
        robot.command(&command(robot.state().t));
        robot
            .step()
            .context("the benchmark's simulation diverged")?;
    }
    Ok(start.elapsed().as_secs_f64())
}

fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
    }
}

/// Runs `telerun bench`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.seconds > 0.0 && args.repeats > 0,
        "--seconds and --repeats must be positive"
    );
    let mut sim = Vec::new();
    for name in ["hopper", "biped"] {
        let robot = RobotDescription::load(name)?;
        let mut wall = Vec::new();
        for _ in 0..args.repeats {
            wall.push(match &robot {
                RobotDescription::Hopper(d) => {
                    let mut r = HopperSim::new(d);
                    let q = r.state().q_a;
                    time_run(
                        &mut r,
                        args.seconds,
                        exercise::hop([q[0], q[1]], d.leg.knee, 0.1),
                    )?
                }
                RobotDescription::Biped(d) => {
                    let mut r = BipedSim::new(d);
                    let q0 = r.state().q_u;
                    time_run(&mut r, args.seconds, exercise::sway(q0, 0.1))?
                }
            });
        }
        let (control, physics, motor, workload) = match &robot {
            RobotDescription::Hopper(d) => (
                d.control_rate_hz,
                d.simulation.physics_rate_hz,
                Some(d.actuators.motor_controller_rate_hz),
                "2 Hz hopping, leg swing 0.1 rad",
            ),
            RobotDescription::Biped(d) => (
                d.control_rate_hz,
                d.simulation.physics_rate_hz,
                None,
                "standing, hips swaying 0.1 rad at 1 Hz",
            ),
        };
        sim.push(SimFigure {
            robot: name.to_string(),
            workload,
            control_rate_hz: control,
            physics_rate_hz: physics,
            motor_rate_hz: motor,
            sim_seconds: args.seconds,
            real_time_factor_median: args.seconds / median(&wall),
            wall_seconds: wall,
        });
    }
    println!("{}", serde_json::to_string_pretty(&Report { sim })?);
    Ok(())
}
