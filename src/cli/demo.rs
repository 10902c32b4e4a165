//! `telerun demo`: the whole pipeline without a browser — the scripted operator drives the
//! simulated robot (sim clock) → recording → fit → replay of the fitted gait → a short report
//! (the hopper's beside the thesis's table 3.5 row for Θ0; the biped's with its gait figures
//! and the thesis's figures 4.8/4.9 drawn again from the replay, see [`super::walk`]), and the
//! files written.

use std::path::PathBuf;

use anyhow::Context;
use telerun::app::fit::{fit_recording, FitRequest};
use telerun::app::record::{record, RecordRequest};
use telerun::app::replay::{ReplayRequest, TABLE_3_5_THETA0};
use telerun::config::RobotDescription;
use telerun::record::rerun_stream::RerunTarget;
use telerun::replay::cost_of_transport;

use super::replay;
use super::run::{announce, stop_on_signals};

/// Arguments of `telerun demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The robot: `hopper` or `biped` (a name or a robot file).
    #[arg(long, default_value = "hopper")]
    robot: String,
    /// Length of the demonstration, s.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// The recording to write (default: recordings/<UTC time>-<robot>.csv).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite existing files.
    #[arg(long)]
    force: bool,
    /// Live rerun stream of the demonstration and the replay: `spawn`, `connect[=HOST:PORT]`,
    /// `save=PATH` or `off` (the recording's own .rrd is written either way).
    #[arg(long, default_value = "off")]
    rerun: RerunTarget,
    /// Also write the demonstration live as MCAP (ROS 2 messages, zstd), `.mcap` beside the
    /// CSV.
    #[arg(long)]
    mcap: bool,
}

/// Runs `telerun demo`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let request = RecordRequest {
        out: args.out.clone(),
        force: args.force,
        rerun: args.rerun.clone(),
        mcap: args.mcap,
        ..RecordRequest::scripted(&args.robot, args.seconds)
    };
    let description = RobotDescription::load(&args.robot)?;
    stop_on_signals(&request.stop)?;
    let recorded = record(&request, announce)?;
    if args.mcap {
        eprintln!("wrote {}", recorded.path.with_extension("mcap").display());
    }
    let fitted = fit_recording(&FitRequest {
        force: args.force,
        ..FitRequest::new(recorded.path.clone())
    })?;
    // A live viewer sees the replay too; a saved file holds the demonstration only.
    let replay_rerun = match &args.rerun {
        RerunTarget::Save(_) => RerunTarget::Off,
        live => live.clone(),
    };
    let biped = matches!(description, RobotDescription::Biped(_));
    let replayed = replay::execute(&ReplayRequest {
        rerun: replay_rerun,
        robot: args.robot.clone(),
        keep_every_s: biped.then_some(super::walk::EVERY_S),
        ..ReplayRequest::new(fitted.out.clone())
    })?;
    // The demonstration's own v and CoT over the fit window, from the recording (the robot's
    // eq. 3.11 energy counter).
    let demo = fitted
        .demonstration
        .context("the recording has no base track over the fitted window")?;
    let energy = demo
        .energy_j
        .context("the recording has no energy column")?;
    let cot_demo = cost_of_transport(energy, description.mass_kg(), demo.distance_m);
    let v_demo = demo.v_m_s();
    let f = &fitted.fit;
    let m = &replayed.metrics;
    let phases: Vec<String> = f.phases.iter().map(|p| format!("{p:.4}")).collect();
    let rmse: Vec<String> = f
        .channels
        .iter()
        .map(|c| format!("{} {:.4}", c.name, c.rmse_mean))
        .collect();
    println!(
        "fit: omega0 {:.4} rad/s ({:.4} Hz), phases [{}] s, {} periods, RMSE against the mean period: {} rad",
        f.omega0,
        f.omega0 / (2.0 * std::f64::consts::PI),
        phases.join(", "),
        f.periods,
        rmse.join(", ")
    );
    if biped {
        let figures = super::walk::write(&description, &fitted.out, &replayed.states, args.force)?;
        super::walk::report(v_demo, cot_demo, m);
        println!(
            "files: {}, {}, {}, {}, {}",
            recorded.path.display(),
            recorded.path.with_extension("json").display(),
            recorded.path.with_extension("rrd").display(),
            fitted.out.display(),
            figures
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        return Ok(());
    }
    let thesis = TABLE_3_5_THETA0;
    println!(
        "{:<16}{:>15}{:>15}{:>26}",
        "", "demonstration", "replay (Θ0)", "thesis 3.5 (Θ0, hardware)"
    );
    println!(
        "{:<16}{:>15.3}{:>15.3}{:>26.4}",
        "v [m/s]", v_demo, m.v_m_s, thesis.v_m_s[0]
    );
    println!(
        "{:<16}{:>15.3}{:>15.3}{:>26}",
        "CoT",
        cot_demo,
        m.cot,
        format!("{:.4} ± {:.4}", thesis.cot[0], thesis.cot[1])
    );
    println!(
        "{:<16}{:>15}{:>15.3}{:>26.3}",
        "clearance [m]", "", m.clearance_m, thesis.clearance_m
    );
    println!("{:<16}{:>15}{:>15.3}", "CoT_v0", "", m.cot_v0);
    println!(
        "files: {}, {}, {}, {}",
        recorded.path.display(),
        recorded.path.with_extension("json").display(),
        recorded.path.with_extension("rrd").display(),
        fitted.out.display()
    );
    Ok(())
}
