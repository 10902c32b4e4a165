//! `telerun demo`: the whole pipeline without a browser — the scripted operator drives the
//! simulated robot (sim clock) → recording → fit → replay of the fitted gait → a short report
//! (the hopper's beside the thesis's table 3.5 row for Θ0; the biped's with its gait figures
//! and the thesis's figures 4.8/4.9 drawn again from the replay, `telerun::app::walk`), and
//! the files written (`telerun::app::demo`).

use telerun::app::demo::{demo, Demo};
use telerun::app::replay::TABLE_3_5_THETA0;
use telerun::replay::Metrics;

use super::args::{record_request, OutArgs, RobotArgs, StreamArgs};
use super::run::{announce, stop_on_signals};

/// Arguments of `telerun demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    // The robot: `hopper` or `biped`.
    #[command(flatten)]
    robot: RobotArgs,
    /// Length of the demonstration, s.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    #[command(flatten)]
    out: OutArgs,
    #[command(flatten)]
    stream: StreamArgs,
}

/// Runs `telerun demo`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let request = record_request(&args.robot, &args.out, &args.stream, args.seconds);
    stop_on_signals(&request.stop)?;
    let Demo {
        recorded,
        fitted,
        replayed,
        v_demo,
        cot_demo,
        figures,
    } = &demo(&request, announce)?;
    if args.stream.mcap {
        eprintln!("wrote {}", recorded.path.with_extension("mcap").display());
    }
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
    if !figures.is_empty() {
        report(*v_demo, *cot_demo, m);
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
        "v [m/s]", *v_demo, m.v_m_s, thesis.v_m_s[0]
    );
    println!(
        "{:<16}{:>15.3}{:>15.3}{:>26}",
        "CoT",
        *cot_demo,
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

/// Prints the demonstration against the replay.
pub fn report(v_demo: f64, cot_demo: f64, m: &Metrics) {
    println!("{:<22}{:>15}{:>15}", "", "demonstration", "replay (Θ0)");
    println!("{:<22}{:>15.3}{:>15.3}", "v [m/s]", v_demo, m.v_m_s);
    println!("{:<22}{:>15.3}{:>15.3}", "CoT", cot_demo, m.cot);
    println!(
        "{:<22}{:>15}{:>14.1}%",
        "replay v vs demo",
        "",
        100.0 * (m.v_m_s / v_demo - 1.0)
    );
    println!("{:<22}{:>15}{:>15}", "steps", "", m.hops);
    println!(
        "{:<22}{:>15}{:>15.3}",
        "step length [m]", "", m.step_length_m
    );
    println!(
        "{:<22}{:>15}{:>15.1}",
        "cadence [1/min]", "", m.cadence_per_min
    );
    println!(
        "{:<22}{:>15}{:>14.1}%",
        "double support",
        "",
        100.0 * m.double_support
    );
    println!("{:<22}{:>15}{:>15.3}", "clearance [m]", "", m.clearance_m);
    println!("{:<22}{:>15}{:>15.3}", "slip per stance [m]", "", m.slip_m);
}
