//! The biped's part of `telerun demo`: the replay's figures beside the thesis's figures 4.8
//! (snapshots of the walking robot) and 4.9 (the base's and feet's paths in W), and its
//! report. Drawn with [`telerun::fit::plot`], as the fit's figures are.

use std::path::{Path, PathBuf};

use anyhow::Context;
use telerun::config::RobotDescription;
use telerun::fit::plot::{chart, Line};
use telerun::replay::Metrics;
use telerun::robot::figure::Figure;
use telerun::robot::RobotState;

/// The replay's states are kept this often for the figures, s.
pub const EVERY_S: f64 = 0.01;

/// Snapshots in figure 4.8's manner: this often, s, over the last [`SNAPSHOT_SPAN_S`].
const SNAPSHOT_S: f64 = 0.15;
const SNAPSHOT_SPAN_S: f64 = 2.4;

/// Writes `<trajectory stem>-walk.svg` (figure 4.8) and `-paths.svg` (figure 4.9) beside the
/// trajectory; returns their paths.
pub fn write(
    description: &RobotDescription,
    trajectory: &Path,
    states: &[(f64, RobotState)],
    force: bool,
) -> anyhow::Result<Vec<PathBuf>> {
    let (end, _) = states.last().context("the replay kept no states")?;
    let figure = Figure::new(description);
    let colours = ["#555555", "#1f77b4", "#d62728"];
    let names = ["torso", "left leg", "right leg"];
    // Figure 4.8: the robot every SNAPSHOT_S over the last SNAPSHOT_SPAN_S, as it walks.
    let mut strips: Vec<(usize, Vec<(f64, f64)>)> = Vec::new();
    let mut next = end - SNAPSHOT_SPAN_S;
    for (t, state) in states {
        if *t + 1e-9 < next {
            continue;
        }
        next += SNAPSHOT_S;
        for (k, strip) in figure.draw(state).strips().iter().enumerate() {
            strips.push((k, strip.points().iter().map(|p| (p[0], p[1])).collect()));
        }
    }
    let ground: Vec<(f64, f64)> = {
        let xs = strips.iter().flat_map(|(_, s)| s.iter().map(|p| p.0));
        let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
        vec![(lo - 0.1, 0.0), (hi + 0.1, 0.0)]
    };
    let mut named = [false; 3];
    let mut lines: Vec<Line> = strips
        .iter()
        .map(|(k, points)| Line {
            name: if std::mem::replace(&mut named[*k], true) {
                ""
            } else {
                names[*k]
            },
            points,
            colour: colours[*k],
            dashed: false,
        })
        .collect();
    lines.push(Line {
        name: "ground",
        points: &ground,
        colour: "#8c564b",
        dashed: true,
    });
    let walk = chart(
        &format!("Replayed walking gait, every {SNAPSHOT_S} s (cf. thesis figure 4.8)"),
        "x_W [m]",
        "z_W [m]",
        &lines,
        None,
        true,
    );
    // Figure 4.9: the base's and the ankles' paths in W.
    let path = |f: &dyn Fn(&RobotState) -> (f64, f64)| -> Vec<(f64, f64)> {
        states.iter().map(|(_, s)| f(s)).collect()
    };
    let base = path(&|s| (s.base.position[0], s.base.position[1]));
    let feet =
        [0, 1].map(|k| path(&|s: &RobotState| (s.foot[k].in_world[0], s.foot[k].in_world[1])));
    let paths = chart(
        "Base and ankle paths in W over the replay (cf. thesis figure 4.9)",
        "x_W [m]",
        "z_W [m]",
        &[
            Line {
                name: "base (hip)",
                points: &base,
                colour: colours[0],
                dashed: false,
            },
            Line {
                name: "left ankle",
                points: &feet[0],
                colour: colours[1],
                dashed: false,
            },
            Line {
                name: "right ankle",
                points: &feet[1],
                colour: colours[2],
                dashed: false,
            },
        ],
        None,
        false,
    );
    let stem = trajectory
        .file_stem()
        .map_or("trajectory".into(), |s| s.to_string_lossy().into_owned());
    let mut written = Vec::new();
    for (suffix, svg) in [("walk", walk), ("paths", paths)] {
        let file = trajectory.with_file_name(format!("{stem}-{suffix}.svg"));
        if file.exists() && !force {
            anyhow::bail!("{}: exists (--force overwrites)", file.display());
        }
        std::fs::write(&file, svg).with_context(|| format!("writing {}", file.display()))?;
        written.push(file);
    }
    Ok(written)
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
