//! `telerun map`: one device position, or a stream of them, through the mapping chain.
//!
//! With `--pos X,Y,Z` it maps that position; without, it reads one JSON object per line on
//! stdin, `{"pos": [x, y, z]}` (optionally `"gamma": rad`), and answers each with one JSON
//! line. A line that cannot be mapped gets `{"error": …, "line": n}` and the stream goes on.
//!
//! Output fields (SI units, pairs [x, z] in the base frame B): `x_do` (the input, Ω),
//! `in_device_workspace`, `x_in`, `x_sat`, `saturated`, `r_o`, `delta`, `q_sat`, `q_da`
//! (hopper: the two motor targets; biped: hip, knee and ankle link targets) and `foot`
//! (forward kinematics of q_sat), and `joints`, the names of the joints q_da commands
//! (`q_da_1`, `q_da_2` for the hopper; `q_da_1`…`q_da_3` for the biped's left leg, `q_da_4`…
//! `q_da_6` for its right).

use std::io::{BufRead, Write};

use anyhow::{bail, Context};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::kinematics::Side;
use telerun::mapping::{LegMapping, MapError};

/// Arguments of `telerun map`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Robot description: a name in robots/ (hopper, biped) or a path to a TOML file.
    #[arg(long, default_value = "hopper")]
    robot: String,
    /// Which leg of the biped the device drives (the hopper has one).
    #[arg(long, value_enum)]
    leg: Option<Side>,
    /// Device description: a name in devices/ (omega3, falcon, virtual) or a path; the
    /// robot's default device when not given.
    #[arg(long)]
    device: Option<String>,
    /// Base pitch γ in rad, for the biped's ankle rule (eq. 4.1/4.2).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    gamma: f64,
    /// Device position x_do in Ω, m, as X,Y,Z; without it, JSON lines are read from stdin.
    #[arg(long, value_parser = parse_position, allow_hyphen_values = true)]
    pos: Option<[f64; 3]>,
}

fn parse_position(text: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, z] = parts.as_slice() else {
        return Err(format!("`{text}` is not X,Y,Z (three numbers)"));
    };
    let number = |s: &str| {
        s.parse::<f64>()
            .map_err(|_| format!("`{s}` in `{text}` is not a number"))
    };
    Ok([number(x)?, number(y)?, number(z)?])
}

/// One request line on stdin.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    pos: [f64; 3],
    gamma: Option<f64>,
}

/// One answer line.
#[derive(Debug, Serialize)]
struct Answer<'a> {
    joints: &'a [String],
    x_do: [f64; 3],
    in_device_workspace: bool,
    x_in: [f64; 2],
    x_sat: [f64; 2],
    saturated: bool,
    r_o: f64,
    delta: f64,
    q_sat: [f64; 2],
    q_da: Vec<f64>,
    foot: [f64; 2],
}

struct Mapper {
    mapping: LegMapping,
    device: DeviceDescription,
    joints: Vec<String>,
}

impl Mapper {
    fn answer(&self, pos: [f64; 3], gamma: f64) -> Result<Answer<'_>, MapError> {
        let x_do = Vector3::from(pos);
        let t = self.mapping.map(x_do, gamma)?;
        let mut q_da = vec![t.q_da[0], t.q_da[1]];
        q_da.extend(t.ankle);
        Ok(Answer {
            joints: &self.joints,
            x_do: pos,
            in_device_workspace: self.device.contains(x_do),
            x_in: t.x_in.into(),
            x_sat: t.x_sat.into(),
            saturated: t.saturated,
            r_o: t.r_o,
            delta: t.delta,
            q_sat: t.q_sat.into(),
            q_da,
            foot: t.foot.into(),
        })
    }
}

/// Runs `telerun map`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let robot = RobotDescription::load(&args.robot)?;
    let first_joint = match (&robot, args.leg) {
        (RobotDescription::Hopper(_), Some(_)) => bail!(
            "--leg: the robot `{}` has one leg; --leg is for the biped",
            robot.name()
        ),
        (RobotDescription::Hopper(_), None) => 1,
        (RobotDescription::Biped(_), leg) => 1 + 3 * leg.unwrap_or(Side::Left).index(),
    };
    let device_name = args.device.as_deref().unwrap_or(robot.default_device());
    let device = DeviceDescription::load(device_name)?;
    // Every leg of a robot maps alike; the leg only decides which joints the targets are for.
    let mapping = robot.leg_mapping();
    let count = if mapping.has_ankle() { 3 } else { 2 };
    let mapper = Mapper {
        mapping,
        device,
        joints: (first_joint..first_joint + count)
            .map(|j| format!("q_da_{j}"))
            .collect(),
    };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if let Some(pos) = args.pos {
        let answer = mapper.answer(pos, args.gamma)?;
        writeln!(out, "{}", serde_json::to_string(&answer)?)?;
        return Ok(());
    }
    for (index, line) in std::io::stdin().lock().lines().enumerate() {
        let line = line.context("reading stdin")?;
        if line.trim().is_empty() {
            continue;
        }
        let reply = serde_json::from_str::<Request>(&line)
            .map_err(|e| format!("not a request {{\"pos\": [x, y, z]}}: {e}"))
            .and_then(|r| {
                mapper
                    .answer(r.pos, r.gamma.unwrap_or(args.gamma))
                    .map_err(|e| e.to_string())
            });
        let text = match reply {
            Ok(answer) => serde_json::to_string(&answer)?,
            Err(error) => serde_json::json!({ "error": error, "line": index + 1 }).to_string(),
        };
        if let Err(e) = writeln!(out, "{text}").and_then(|()| out.flush()) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                return Ok(());
            }
            return Err(e).context("writing stdout");
        }
    }
    Ok(())
}
