//! The WebSocket protocol between `telerun serve` and the web page (or any other client),
//! version `telerun.ws/1`. `web/README.md` repeats it for page authors.
//!
//! Wire format: JSON text frames, one message per frame, each an object with a `"type"`.
//! Units are SI (m, rad, s, N, N m); positions in the world frame W (x forwards, z up) unless
//! named device coordinates (Ω: the device's x, y, z, m, as in `devices/*.toml`).
//!
//! Client → server ([`ClientMessage`]; unknown types or fields are refused):
//! - `{"type": "target", "device": i, "pos": [x, y, z]}`: where the pointer holds virtual
//!   device `i`'s hand, in Ω. Only the client in control may send it.
//! - `{"type": "take_control"}`, `{"type": "release_control"}`: one client controls at a
//!   time; the others watch. Taking control while another client holds it is refused.
//! - `{"type": "reset"}`: restart the robot and the loop. `{"type": "switch_robot", "robot":
//!   "hopper" | "biped" | path}`. Both need control (when nobody holds it, any client may).
//! - `{"type": "record"}` / `{"type": "stop"}`: start / stop recording to
//!   `recordings/<UTC time>-<robot>.csv` (+ `.json` sidecar, + `.rrd`).
//! - `{"type": "fit", "recording": name?}`: fit a recording (the newest when not given) into
//!   `trajectories/<recording stem>.json`.
//! - `{"type": "replay", "trajectory": name?, "theta": {"A1": …, …}?}`: replay a trajectory
//!   (the newest when not given) on a simulated hopper and measure it.
//! - `{"type": "optimize", "trajectory": name?, "trials": n?}`: a study over Θ for the lowest
//!   CoT_v0 (`telerun optimize`, 50 trials by default) into `studies/<stem>/`; the best
//!   trajectory is copied to `trajectories/<stem>-best.json`.
//! - `{"type": "list"}`: the recordings and trajectories.
//!
//! Server → client:
//! - `hello` (on connect and after a robot switch): `{"type": "hello", "protocol":
//!   "telerun.ws/1", "client": id, "robot": name, "kind": "hopper" | "biped", "rate_hz",
//!   "legs", "mapping": {"k_s": [x, z], "x0": [x, z], "r_min", "r_max"}, "device": {"name",
//!   "workspace_min": [x, y, z], "workspace_max": [x, y, z], "rated_force_n"}}`.
//! - `state` at [`STATE_HZ`]: `{"type": "state", "t", "tick_ns", "base": [x, z, γ], "feet":
//!   [[x, z], …], "contacts": [bool, …], "devices": [{"pos": [x, y, z], "force": [fx, fy, fz],
//!   "target": [x, y, z], "live": bool, "foot_target": [x, z]}, …], "strips": [[[x, z], …], …], "q_da": […], "q_a":
//!   […], "tau_j": […], "v": m/s, "cot": number | null, "recording": {"active", "file",
//!   "rows"}, "loop": {"ticks", "overruns", "stale", "rejected", "dropped", "period_us",
//!   "compute_us"}, "controller": id | null, "busy": job | null, "study": progress | null}`: `study` is the
//!   newest progress of a study (running or ended; a page loaded later sees it). `tick_ns` is the
//!   CLOCK_MONOTONIC time at which the loop tick woke (a client on the same machine measures
//!   latency with it); `foot_target` is x_sat, the foot position the device commands, in W;
//!   `strips` is the robot drawing (`telerun::robot::figure`); v and CoT
//!   are over the last [`LIVE_WINDOW_S`].
//! - `reply`: `{"type": "reply", "re": request type, …}` to the client that asked;
//!   `error`: `{"type": "error", "re": request type | null, "message"}` (a malformed frame
//!   gets one and the connection stays up).
//! - events to everyone: `recording` (`{"active", "file", "rows"}`), `fitted` (`{"recording",
//!   "trajectory", "omega0", "phi0", "periods", "rmse_mean": […], "rmse_raw": […]}`),
//!   `replayed` (`{"trajectory", "metrics": {…telerun replay's JSON…}}`), `lists`
//!   (`{"recordings": […], "trajectories": […]}`, newest last), `control` (`{"controller"}`),
//!   `optimizing` (after each trial: `{"trajectory", "trial", "total", "cost", "best_cost",
//!   "done": false}`), `optimized` (`{"trajectory", "best", "report": {…telerun optimize's
//!   JSON…}, "done": true}`).

use std::collections::BTreeMap;

use serde::Deserialize;

/// The protocol's name and version, sent in `hello`.
pub const PROTOCOL: &str = "telerun.ws/1";

/// Rate of `state` messages, Hz.
pub const STATE_HZ: f64 = 60.0;

/// Window of the live v and CoT in `state`, s.
pub const LIVE_WINDOW_S: f64 = 3.0;

/// Longest text frame a client may send, bytes.
pub const MAX_FRAME: usize = 16 * 1024;

/// A message from a client. Variants without data are empty structs, not unit variants:
/// serde ignores extra fields on unit variants of an internally tagged enum, and every
/// message must refuse unknown fields (regression: `{"type":"list","extra":1}` was accepted).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMessage {
    /// The pointer's target for virtual device `device`, in Ω, m.
    Target {
        /// Device index (0, or 0 and 1 for the biped).
        device: usize,
        /// x, y, z in Ω, m.
        pos: [f64; 3],
    },
    /// Ask for control.
    TakeControl {},
    /// Give control back.
    ReleaseControl {},
    /// Restart the robot and the loop.
    Reset {},
    /// Run another robot.
    SwitchRobot {
        /// A robot name or description path.
        robot: String,
    },
    /// Start recording.
    Record {},
    /// Stop recording.
    Stop {},
    /// Fit a recording.
    Fit {
        /// A file name in `recordings/`; the newest when absent.
        #[serde(default)]
        recording: Option<String>,
    },
    /// Replay a trajectory.
    Replay {
        /// A file name in `trajectories/`; the newest when absent.
        #[serde(default)]
        trajectory: Option<String>,
        /// Θ entries to change (A1, A2, d1, d2, omega, phi).
        #[serde(default)]
        theta: BTreeMap<String, f64>,
    },
    /// Optimise a trajectory's Θ (a study as `telerun optimize` runs it).
    Optimize {
        /// A file name in `trajectories/`; the newest when absent.
        #[serde(default)]
        trajectory: Option<String>,
        /// Trials (50 when absent).
        #[serde(default)]
        trials: Option<usize>,
    },
    /// List recordings and trajectories.
    List {},
}

impl ClientMessage {
    /// Parses one text frame; the error names what is wrong.
    pub fn parse(frame: &str) -> Result<Self, String> {
        if frame.len() > MAX_FRAME {
            return Err(format!(
                "frame of {} bytes: the limit is {MAX_FRAME}",
                frame.len()
            ));
        }
        let message: Self = serde_json::from_str(frame).map_err(|e| e.to_string())?;
        if let Self::Target { pos, .. } = &message {
            if !pos.iter().all(|v| v.is_finite()) {
                return Err("target: pos must be finite".into());
            }
        }
        Ok(message)
    }

    /// The message's `type`, for replies.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Target { .. } => "target",
            Self::TakeControl {} => "take_control",
            Self::ReleaseControl {} => "release_control",
            Self::Reset {} => "reset",
            Self::SwitchRobot { .. } => "switch_robot",
            Self::Record {} => "record",
            Self::Stop {} => "stop",
            Self::Fit { .. } => "fit",
            Self::Replay { .. } => "replay",
            Self::Optimize { .. } => "optimize",
            Self::List {} => "list",
        }
    }
}

/// An `error` frame.
pub fn error(re: Option<&str>, message: &str) -> String {
    serde_json::json!({"type": "error", "re": re, "message": message}).to_string()
}

#[cfg(test)]
mod tests {
    use super::ClientMessage;

    /// Every message refuses fields it does not have, those without data included.
    #[test]
    fn unknown_fields_are_refused() {
        assert_eq!(
            ClientMessage::parse(r#"{"type":"list"}"#),
            Ok(ClientMessage::List {})
        );
        for frame in [
            r#"{"type":"list","extra":true}"#,
            r#"{"type":"take_control","as":"admin"}"#,
            r#"{"type":"target","device":0,"pos":[0,0,0],"force":1}"#,
        ] {
            assert!(ClientMessage::parse(frame).is_err(), "{frame} was accepted");
        }
    }
}
