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

use anyhow::Context;
use serde::Deserialize;
use telerun::app::map::{Mapper, MapperError};
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::kinematics::Side;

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

/// Runs `telerun map`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let robot = RobotDescription::load(&args.robot)?;
    let device_name = args.device.as_deref().unwrap_or(robot.default_device());
    let device = DeviceDescription::load(device_name)?;
    let mapper = Mapper::new(&robot, device, args.leg).map_err(|e| match e {
        MapperError::OneLeg(_) => anyhow::anyhow!("--leg: {e}; --leg is for the biped"),
        MapperError::NoPlanarLeg(_) => e.into(),
    })?;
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
