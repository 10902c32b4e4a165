//! `telerun demo`: the whole pipeline without a browser — the scripted operator drives the
//! simulated hopper (sim clock) → recording → fit → replay of the fitted gait → a short report
//! beside the thesis's table 3.5 row for Θ0, and the files written.

use std::path::PathBuf;

use telerun::app::fit::{fit_recording, FitRequest};
use telerun::app::replay::ReplayRequest;
use telerun::app::{ClockKind, OperatorSpec};
use telerun::config::RobotDescription;
use telerun::fit::periods::index_range;
use telerun::record::rerun_stream::RerunTarget;
use telerun::replay::cost_of_transport;
use telerun::table::Columns;

use super::{record, replay};

/// Arguments of `telerun demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Length of the demonstration, s.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// The recording to write (default: recordings/<UTC time>-hopper.csv).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite existing files.
    #[arg(long)]
    force: bool,
    /// Live rerun stream of the demonstration and the replay: `spawn`, `connect[=HOST:PORT]`,
    /// `save=PATH` or `off` (the recording's own .rrd is written either way).
    #[arg(long, default_value = "off")]
    rerun: RerunTarget,
}

/// Table 3.5, Θ0 on the hardware: CoT, its uncertainty, v (m/s), foot clearance (m).
const THESIS: (f64, f64, f64, f64) = (0.2467, 0.0214, 0.6268, 0.048);

/// Runs `telerun demo`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let recorded = record::execute(&record::Args {
        robot: "hopper".into(),
        operator: OperatorSpec::Script,
        seconds: args.seconds,
        clock: ClockKind::Sim,
        device_model: None,
        out: args.out.clone(),
        force: args.force,
        rerun: args.rerun.clone(),
    })?;
    let fitted = fit_recording(&FitRequest {
        force: args.force,
        ..FitRequest::new(recorded.path.clone())
    })?;
    // A live viewer sees the replay too; a saved file holds the demonstration only.
    let replay_rerun = match &args.rerun {
        RerunTarget::Save(_) => RerunTarget::Off,
        live => live.clone(),
    };
    let replayed = replay::execute(&ReplayRequest {
        rerun: replay_rerun,
        ..ReplayRequest::new(fitted.out.clone())
    })?;
    // The demonstration's own v and CoT over the fit window, from the recording (the robot's
    // eq. 3.11 energy counter).
    let c = Columns::read(&recorded.path, &["t", "base_x", "energy"])?.columns;
    let rows = index_range(&c[0], fitted.fit.window.0, fitted.fit.window.1);
    let (from, to) = (rows.start, rows.end - 1);
    let (t, x, e) = (&c[0], &c[1], &c[2]);
    let distance = x[to] - x[from];
    let v_demo = distance / (t[to] - t[from]);
    let mass = match RobotDescription::load("hopper")? {
        RobotDescription::Hopper(d) => d.body.mass_kg,
        RobotDescription::Biped(_) => unreachable!("hopper.toml is a hopper"),
    };
    let cot_demo = cost_of_transport(e[to] - e[from], mass, distance);
    let f = &fitted.fit;
    let m = &replayed.metrics;
    println!(
        "fit: omega0 {:.4} rad/s ({:.4} Hz), phi0 {:.4} s, {} periods, RMSE {:.4} / {:.4} rad (joint 1 / 2, against the mean period)",
        f.omega0,
        f.omega0 / (2.0 * std::f64::consts::PI),
        f.phi0,
        f.periods,
        f.channels[0].rmse_mean,
        f.channels[1].rmse_mean
    );
    println!(
        "{:<16}{:>15}{:>15}{:>26}",
        "", "demonstration", "replay (Θ0)", "thesis 3.5 (Θ0, hardware)"
    );
    println!(
        "{:<16}{:>15.3}{:>15.3}{:>26.4}",
        "v [m/s]", v_demo, m.v_m_s, THESIS.2
    );
    println!(
        "{:<16}{:>15.3}{:>15.3}{:>26}",
        "CoT",
        cot_demo,
        m.cot,
        format!("{:.4} ± {:.4}", THESIS.0, THESIS.1)
    );
    println!(
        "{:<16}{:>15}{:>15.3}{:>26.3}",
        "clearance [m]", "", m.clearance_m, THESIS.3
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
