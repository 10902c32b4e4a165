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
//! - `{"type": "drag", "device": i, "delta": [dx, dz]}`: move virtual device `i`'s hand by a
//!   pointer displacement seen in the view (W's axes, m): by `delta / K_S` in Ω, clamped to the
//!   device's workspace as a handle is by its stops. The page sends this, so that it needs no
//!   mapping of its own. Only the client in control may send it.
//! - `{"type": "take_control"}`, `{"type": "release_control"}`: one client controls at a
//!   time; the others watch. Taking control while another client holds it is refused.
//! - `{"type": "reset"}`: restart the robot and the loop. `{"type": "switch_robot", "robot":
//!   "hopper" | "biped" | "quadruped" | path}`. Both need control (when nobody holds it, any
//!   client may). The page drives the quadruped with one pointer: its one-device drive, the
//!   handle steering its CPG gait (`mapping.drive = "cpg"` whatever its file says).
//! - `{"type": "record"}` / `{"type": "stop"}`: start / stop recording to
//!   `recordings/<UTC time>-<robot>.csv` (+ `.json` sidecar, + `.rrd`).
//! - `{"type": "fit", "recording": name?}`: fit a recording (the newest when not given) into
//!   `trajectories/<recording stem>.json`.
//! - `{"type": "replay", "trajectory": name?, "theta": {"A1": …, …}?}`: replay a trajectory
//!   (the newest when not given) on the simulated robot the page drives and measure it;
//!   `"cpg:PRESET"` (`trot-slow`, …) plays a CPG preset on the quadruped instead, `theta` then
//!   its parameters (`omega_swing`, `d_step`, …).
//! - `{"type": "optimize", "trajectory": name?, "trials": n?}`: a study over Θ for the lowest
//!   CoT_v0 (`telerun optimize`, 50 trials by default, at most [`MAX_TRIALS`]) into
//!   `studies/<stem>/`; the best
//!   trajectory is copied to `trajectories/<stem>-best.json`.
//! - `{"type": "list"}`: the recordings and trajectories.
//!
//! Server → client:
//! - `hello` (on connect and after a robot switch): `{"type": "hello", "protocol":
//!   "telerun.ws/1", "client": id, "robot": name, "kind": "hopper" | "biped" | "quadruped", "rate_hz",
//!   "legs", "mapping": {"k_s": [x, z], "x0": [x, z], "r_min", "r_max"}, "device": {"name",
//!   "workspace_min": [x, y, z], "workspace_max": [x, y, z], "rated_force_n"}, "controller":
//!   id | null}`.
//! - `state` at [`STATE_HZ`]: `{"type": "state", "t", "tick_ns", "base": [x, z, γ], "feet":
//!   [[x, z], …], "contacts": [bool, …], "devices": [{"pos": [x, y, z], "force": [fx, fy, fz],
//!   "target": [x, y, z], "live": bool, "foot_target": [x, z], "handle_w": [x, z], "target_w":
//!   [x, z], "force_w": [fx, fz]}, …], "strips": [[[x, z], …], …], "top": {"feet": [[x, y],
//!   …], "support": [[x, y], …], "com": [x, y], "zmp": [x, y] | null, "margin": m | null}
//!   (the quadruped only), "q_da": […], "q_a":
//!   […], "tau_j": […], "v": m/s, "cot": number | null, "recording": {"active", "file",
//!   "rows"}, "loop": {"ticks", "overruns", "stale", "rejected", "dropped", "period_us",
//!   "compute_us", "error"}, "controller": id | null, "busy": job | null, "study": progress |
//!   null}`: `study` is the newest progress of a study (running or ended; a page loaded later
//!   sees it); `loop.error` says why the loop stopped, if it did. `tick_ns` is the
//!   CLOCK_MONOTONIC time at which the loop tick woke (a client on the same machine measures
//!   latency with it); `foot_target` is x_sat, the foot position the device commands, in W;
//!   `handle_w` and `target_w` are the handle and the pointer's target mapped into W (x_in
//!   of eq. 3.2 placed at the base; the quadruped's handle at a standing foot under the trunk,
//!   ×4: `app::hub::HandleView`), `force_w` the force on the handle in W's axes, N: what the
//!   page draws, so that it repeats none of the mapping;
//!   `strips` is the robot drawing (`telerun::robot::figure`; the quadruped's side view);
//!   `top` the quadruped seen from above (its feet, the support polygon of those in contact,
//!   CoM, ZMP, in W's x–y plane); v and CoT
//!   are over the last [`LIVE_WINDOW_S`].
//! - `reply`: `{"type": "reply", "re": request type, …}` to the client that asked;
//!   `error`: `{"type": "error", "re": request type | null, "message"}` (a malformed frame
//!   gets one and the connection stays up).
//! - events to everyone: `recording` (`{"active", "file", "rows"}`), `fitted` (`{"recording",
//!   "trajectory", "omega0", "phases": […], "channels": […], "window": [from, to], "periods", "rmse_mean": […],
//!   "rmse_raw": […]}`),
//!   `replayed` (`{"trajectory", "metrics": {…telerun replay's JSON…}, "ghost": {"dt_s",
//!   "frames": [[strip, …], …]}}`: the replayed robot drawn every `dt_s` of the episode, each
//!   frame its strips in W as in `state`), `lists`
//!   (`{"recordings": […], "trajectories": […]}`, newest last), `control` (`{"controller"}`),
//!   `optimizing` (after each trial: `{"trajectory", "trial", "total", "cost", "best_cost",
//!   "done": false}`), `optimized` (`{"trajectory", "best", "report": {…telerun optimize's
//!   JSON…}, "done": true}`).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The protocol's name and version, sent in `hello`.
pub const PROTOCOL: &str = "telerun.ws/1";

/// Rate of `state` messages, Hz.
pub const STATE_HZ: f64 = 60.0;

/// Window of the live v and CoT in `state`, s.
pub const LIVE_WINDOW_S: f64 = 3.0;

/// Most trials a client may ask a study for (a study from the page cannot be stopped but by
/// the server's own stop).
pub const MAX_TRIALS: usize = 1000;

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
    /// A pointer displacement in the view for virtual device `device`.
    Drag {
        /// Device index.
        device: usize,
        /// dx, dz in W's axes, m.
        delta: [f64; 2],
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
        /// Θ entries to change, by name (A1, d1, omega, phi2, …: `Theta::names`).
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
        match &message {
            Self::Target { pos, .. } if !pos.iter().all(|v| v.is_finite()) => {
                return Err("target: pos must be finite".into());
            }
            Self::Drag { delta, .. } if !delta.iter().all(|v| v.is_finite()) => {
                return Err("drag: delta must be finite".into());
            }
            Self::Optimize {
                trials: Some(n), ..
            } if !(1..=MAX_TRIALS).contains(n) => {
                return Err(format!("optimize: trials {n} must lie in 1..={MAX_TRIALS}"));
            }
            _ => {}
        }
        Ok(message)
    }

    /// The message's `type`, for replies.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Target { .. } => "target",
            Self::Drag { .. } => "drag",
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

/// A message to clients (the module doc lists their fields). Serialised as one JSON object
/// with its `type`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    /// On connect and after a robot switch.
    Hello(Box<Hello>),
    /// The robot and the loop now, at [`STATE_HZ`].
    State(Box<State>),
    /// The answer to a request, to the client that sent it.
    Reply {
        /// The request's type.
        re: &'static str,
        /// What the answer carries besides.
        #[serde(flatten)]
        detail: ReplyDetail,
    },
    /// A request refused or failed, or an event that went wrong (`re` null).
    Error {
        /// The request's type, if it was one.
        re: Option<&'static str>,
        /// What happened.
        message: String,
    },
    /// A recording started or stopped.
    Recording(RecordingStatus),
    /// A fit finished.
    Fitted(Fitted),
    /// A replay finished: `metrics` is `telerun replay`'s JSON.
    Replayed {
        /// The trajectory's file name.
        trajectory: String,
        /// What it measured.
        metrics: serde_json::Value,
        /// The replayed robot, for the page's ghost.
        ghost: Ghost,
    },
    /// The recordings and trajectories, newest last.
    Lists {
        /// `recordings/*.csv`.
        recordings: Vec<String>,
        /// `trajectories/*.json`.
        trajectories: Vec<String>,
    },
    /// Who controls now.
    Control {
        /// The client in control, if any.
        controller: Option<u64>,
    },
    /// A study's progress after each trial (or its start, trial 0).
    Optimizing(StudyProgress),
    /// A study ended: `report` is `telerun optimize`'s JSON.
    Optimized {
        /// The trajectory optimised.
        trajectory: String,
        /// The best trajectory's file name in `trajectories/`.
        best: String,
        /// The study's report.
        report: serde_json::Value,
        /// Always true.
        done: bool,
    },
}

impl ServerMessage {
    /// The JSON text frame.
    pub fn frame(&self) -> String {
        // Every field is a number, string, array or map with string keys: this cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// What a reply carries besides `re`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ReplyDetail {
    /// Nothing.
    Done {},
    /// The client now in control.
    Controller {
        /// Its id.
        controller: u64,
    },
    /// The recording started.
    File {
        /// Its file name.
        file: String,
    },
    /// The robot now running.
    Robot {
        /// Its name.
        robot: String,
    },
    /// A job started on a worker; its result comes as an event.
    Started {
        /// Always true.
        started: bool,
    },
}

/// `hello`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Hello {
    /// [`PROTOCOL`].
    pub protocol: &'static str,
    /// The client's id.
    pub client: u64,
    /// The robot's name.
    pub robot: String,
    /// `hopper` or `biped`.
    pub kind: &'static str,
    /// The loop rate, Hz.
    pub rate_hz: f64,
    /// Legs, one device each.
    pub legs: usize,
    /// The mapping's gain, offset and workspace.
    pub mapping: MappingInfo,
    /// The device model.
    pub device: DeviceInfo,
    /// The client in control, if any.
    pub controller: Option<u64>,
}

/// The mapping in `hello`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MappingInfo {
    /// K_S [x, z].
    pub k_s: [f64; 2],
    /// x_0 [x, z], m.
    pub x0: [f64; 2],
    /// r_min, m.
    pub r_min: f64,
    /// r_max, m.
    pub r_max: f64,
}

/// The device model in `hello`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeviceInfo {
    /// Its name.
    pub name: String,
    /// Workspace box, Ω, m.
    pub workspace_min: [f64; 3],
    /// Workspace box, Ω, m.
    pub workspace_max: [f64; 3],
    /// Rated force, N.
    pub rated_force_n: f64,
}

/// `state`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct State {
    /// Loop time, s.
    pub t: f64,
    /// When the tick woke, CLOCK_MONOTONIC ns.
    pub tick_ns: u64,
    /// x, z, γ of the base in W.
    pub base: [f64; 3],
    /// Each foot in W.
    pub feet: Vec<[f64; 2]>,
    /// Each foot's contact.
    pub contacts: Vec<bool>,
    /// Each device.
    pub devices: Vec<DeviceState>,
    /// The robot drawn as line strips in W.
    pub strips: Vec<Vec<[f64; 2]>>,
    /// A 3-D base's top view (the quadruped's; absent for the planar robots).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub top: Option<TopView>,
    /// q_da.
    pub q_da: Vec<f64>,
    /// q_a.
    pub q_a: Vec<f64>,
    /// τ_j.
    pub tau_j: Vec<f64>,
    /// v over the last [`LIVE_WINDOW_S`], m/s.
    pub v: f64,
    /// CoT over it, when the robot moved at least 1 cm.
    pub cot: Option<f64>,
    /// The recording.
    pub recording: RecordingStatus,
    /// The loop's counters.
    #[serde(rename = "loop")]
    pub loop_: LoopStatus,
    /// The client in control, if any.
    pub controller: Option<u64>,
    /// The job running, if any.
    pub busy: Option<&'static str>,
    /// The newest study's progress or result.
    pub study: Option<serde_json::Value>,
}

/// A 3-D base seen from above, in W's ground plane (x, y), m.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopView {
    /// Each foot.
    pub feet: Vec<[f64; 2]>,
    /// The support polygon of the feet in contact, counter-clockwise.
    pub support: Vec<[f64; 2]>,
    /// The centre of mass.
    pub com: [f64; 2],
    /// The ZMP, when the feet carry load.
    pub zmp: Option<[f64; 2]>,
    /// The ZMP's stability margin, m, with two feet or more down.
    pub margin: Option<f64>,
}

/// One device in `state`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeviceState {
    /// Its position, Ω, m.
    pub pos: [f64; 3],
    /// The force sent, N.
    pub force: [f64; 3],
    /// The page's target, Ω, m.
    pub target: [f64; 3],
    /// Whether its poses are fresh.
    pub live: bool,
    /// x_sat in W: where it commands the foot.
    pub foot_target: [f64; 2],
    /// The handle mapped into W (eq. 3.2's x_in at the base), m.
    pub handle_w: [f64; 2],
    /// The pointer's target mapped into W, m.
    pub target_w: [f64; 2],
    /// The force on the handle in W's axes, N.
    pub force_w: [f64; 2],
}

/// A recording's status.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingStatus {
    /// Whether one runs.
    pub active: bool,
    /// Its file name.
    pub file: Option<String>,
    /// Rows written.
    pub rows: u64,
}

/// The loop's counters in `state`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopStatus {
    /// Ticks so far.
    pub ticks: u64,
    /// Deadlines missed.
    pub overruns: u64,
    /// Stale device samples.
    pub stale: u64,
    /// Rejected poses.
    pub rejected: u64,
    /// Samples dropped by the queue.
    pub dropped: u64,
    /// The last tick period, µs.
    pub period_us: f64,
    /// The last tick's compute time, µs.
    pub compute_us: f64,
    /// Why the loop stopped, if it did.
    pub error: Option<String>,
}

/// The replayed robot drawn at intervals, for the page to play beside the live one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ghost {
    /// The interval between frames, s of the episode.
    pub dt_s: f64,
    /// Each frame's strips in W, m (as `State::strips`).
    pub frames: Vec<Vec<Vec<[f64; 2]>>>,
}

/// `fitted`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fitted {
    /// The recording's file name.
    pub recording: String,
    /// The trajectory's file name.
    pub trajectory: String,
    /// ω0, rad/s.
    pub omega0: f64,
    /// The fitted phases s_j0 per channel, s (channel 1's 0).
    pub phases: Vec<f64>,
    /// The channels fitted.
    pub channels: Vec<String>,
    /// The window, s.
    pub window: [f64; 2],
    /// Whole periods in it.
    pub periods: usize,
    /// RMS against the mean period, per channel, rad.
    pub rmse_mean: Vec<f64>,
    /// RMS against the recording, per channel, rad.
    pub rmse_raw: Vec<f64>,
}

/// `optimizing`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyProgress {
    /// The trajectory optimised.
    pub trajectory: String,
    /// Trials done.
    pub trial: usize,
    /// Trials in all.
    pub total: usize,
    /// The last trial's cost.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost: Option<Option<f64>>,
    /// The best cost so far.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best_cost: Option<Option<f64>>,
    /// Always false.
    pub done: bool,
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
