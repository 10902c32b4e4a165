//! The biped demonstration's replay drawn beside the thesis's figures 4.8 (snapshots of the
//! walking robot) and 4.9 (the base's and feet's paths in W), with [`crate::plot`], as
//! the fit's figures are (`telerun demo --robot biped` writes them).

use std::path::{Path, PathBuf};

use crate::config::RobotDescription;
use crate::plot::{chart, Line};
use crate::robot::figure::Figure;
use crate::robot::RobotState;

/// The replay's states are kept this often for the figures, s.
pub const EVERY_S: f64 = 0.01;

/// Why the figures could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WalkError {
    /// The replay kept no states to draw.
    #[error("the replay kept no states")]
    NoStates,
    /// A figure would be overwritten.
    #[error("walk figure")]
    Exists(#[from] crate::overwrite::Exists),
    /// A figure could not be written.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Writes [`figures`] beside `trajectory` as `<its stem>-walk.svg` (figure 4.8) and
/// `-paths.svg` (figure 4.9); returns their paths.
pub fn write(
    description: &RobotDescription,
    trajectory: &Path,
    states: &[(f64, RobotState)],
    force: bool,
) -> Result<Vec<PathBuf>, WalkError> {
    let drawn = figures(description, states).ok_or(WalkError::NoStates)?;
    let stem = trajectory
        .file_stem()
        .map_or("trajectory".into(), |s| s.to_string_lossy().into_owned());
    let mut written = Vec::new();
    for (suffix, svg) in drawn {
        let path = trajectory.with_file_name(format!("{stem}-{suffix}.svg"));
        crate::overwrite::refuse(&path, force)?;
        if let Err(source) = std::fs::write(&path, svg) {
            return Err(WalkError::Write { path, source });
        }
        written.push(path);
    }
    Ok(written)
}

/// Snapshots in figure 4.8's manner: this often, s, over the last [`SNAPSHOT_SPAN_S`].
const SNAPSHOT_S: f64 = 0.15;
const SNAPSHOT_SPAN_S: f64 = 2.4;

/// The replay's `(t, state)` every [`EVERY_S`] as SVG figures, each with the suffix of its
/// file name: `walk` (figure 4.8) and `paths` (figure 4.9). `None` without states.
pub fn figures(
    description: &RobotDescription,
    states: &[(f64, RobotState)],
) -> Option<[(&'static str, String); 2]> {
    let (end, _) = states.last()?;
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
    Some([("walk", walk), ("paths", paths)])
}
