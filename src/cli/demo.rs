//! `telerun demo`: the whole pipeline without a browser — the scripted operator drives the
//! simulated robot (sim clock) → recording → fit → replay of the fitted gait → a short report
//! (the hopper's beside the thesis's table 3.5 row for Θ0; the biped's with its gait figures
//! and the thesis's figures 4.8/4.9 drawn again from the replay, `telerun::app::walk`; the
//! quadruped's footfalls beside the demonstration's, with both gait diagrams and top views),
//! and the files written (`telerun::app::demo`).

use telerun::app::demo::{demo, Demo};
use telerun::app::replay::TABLE_3_5_THETA0;
use telerun::replay::{Footfalls, Metrics};

use super::args::{record_request, OutArgs, RobotArgs, SettingArgs, StreamArgs};
use super::run::{announce, stop_on_signals};

/// Arguments of `telerun demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    // The robot: `hopper` or `biped`.
    #[command(flatten)]
    robot: RobotArgs,
    #[command(flatten)]
    settings: SettingArgs,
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
    let request = record_request(
        &args.robot,
        &args.settings,
        &args.out,
        &args.stream,
        args.seconds,
    );
    stop_on_signals(&request.stop)?;
    let Demo {
        recorded,
        fitted,
        replayed,
        v_demo,
        cot_demo,
        footfalls_demo,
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
        match (footfalls_demo, &m.footfalls) {
            (Some(demo), Some(replay)) => footfalls(*v_demo, *cot_demo, demo, m, replay),
            _ => report(*v_demo, *cot_demo, m),
        }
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

/// Prints the quadruped's demonstration against its replay: speed, CoT, and the footfalls
/// (feet FR, FL, RR, RL).
fn footfalls(v_demo: f64, cot_demo: f64, demo: &Footfalls, m: &Metrics, replay: &Footfalls) {
    let feet = |values: &[f64]| {
        values
            .iter()
            .map(|v| format!("{v:.2}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let phases = |f: &Footfalls| {
        f.phase
            .iter()
            .map(|p| p.map_or("–".to_string(), |p| format!("{p:.2}")))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mm = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{:.0}", 1000.0 * v));
    let rad = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.3}"));
    let rows = [
        ("v [m/s]", format!("{v_demo:.3}"), format!("{:.3}", m.v_m_s)),
        ("CoT", format!("{cot_demo:.3}"), format!("{:.3}", m.cot)),
        (
            "duty FR FL RR RL",
            feet(&demo.duty_factor),
            feet(&replay.duty_factor),
        ),
        ("phase vs FR", phases(demo), phases(replay)),
        (
            "stride [s]",
            format!("{:.3}", demo.stride_s),
            format!("{:.3}", replay.stride_s),
        ),
        (
            "roll amplitude [rad]",
            rad(demo.roll_amplitude_rad),
            rad(replay.roll_amplitude_rad),
        ),
        (
            "pitch amplitude [rad]",
            rad(demo.pitch_amplitude_rad),
            rad(replay.pitch_amplitude_rad),
        ),
        (
            "margin min [mm]",
            mm(demo.margin_min_m),
            mm(replay.margin_min_m),
        ),
        (
            "margin mean [mm]",
            mm(demo.margin_mean_m),
            mm(replay.margin_mean_m),
        ),
    ];
    println!("{:<22}{:>22}{:>22}", "", "demonstration", "replay (Θ0)");
    for (name, d, r) in rows {
        println!("{name:<22}{d:>22}{r:>22}");
    }
    println!(
        "{:<22}{:>22}{:>21.1}%",
        "replay v vs demo",
        "",
        100.0 * (m.v_m_s / v_demo - 1.0)
    );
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
