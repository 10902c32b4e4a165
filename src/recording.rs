//! The layout of a recording, as every reader and writer of one sees it: its sidecar's
//! fields ([`Metadata`], format [`FORMAT`]), its columns and their order ([`columns`], the
//! inverse [`shape`]), the device track's names ([`device_track`]) and its timestamps. A leaf:
//! it imports nothing of telerun's, so the recorder (`record`), the readers of other formats
//! (`formats`) and the CSV reader (`table`) all stand on it without reaching each other.
//!
//! Column names are signal names with a joint or axis suffix: joints numbered from 1 across
//! the robot (`q_da_1`, `tau_j_4`), devices and legs by index from 0 (`dev0_x`, `x_in0_z`,
//! `foot1_fz`).

use serde::{Deserialize, Serialize};

/// The sidecar's format.
pub const FORMAT: &str = "telerun.recording/1";

/// The base's columns: x, z, ẋ, ż, ẍ, z̈, γ, γ̇ (the order of `robot::BaseState::to_array`).
pub const BASE: [&str; 8] = [
    "base_x",
    "base_z",
    "base_vx",
    "base_vz",
    "base_ax",
    "base_az",
    "gamma",
    "gamma_rate",
];

/// A 3-D base's columns (the quadruped's; the order of `robot::Spatial::to_array`), then the
/// orientation's roll, pitch and yaw, derived for a reader's convenience.
pub const SPATIAL: [&str; 17] = [
    "base_y",
    "base_vy",
    "base_ay",
    "base_qw",
    "base_qx",
    "base_qy",
    "base_qz",
    "base_wx",
    "base_wy",
    "base_wz",
    "com_y",
    "com_in_base_y",
    "zmp_x",
    "zmp_y",
    "cop_x",
    "cop_y",
    "margin",
];

/// Roll, pitch, yaw columns (rad) after [`SPATIAL`]'s.
pub const ATTITUDE: [&str; 3] = ["roll", "pitch", "yaw"];

/// A foot's columns: the sagittal eight of every robot, then the lateral three of a 3-D one.
pub const FOOT: [&str; 11] = [
    "contact",
    "fx",
    "fz",
    "x",
    "z",
    "wx",
    "wz",
    "clearance",
    "fy",
    "y",
    "wy",
];

/// What a recording holds: the robot's joints and feet, the devices (each with its leg's
/// mapping chain), and whether the robot moves in 3-D (then [`SPATIAL`], [`ATTITUDE`] and the
/// feet's lateral columns are there too).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Joints.
    pub joints: usize,
    /// Devices.
    pub devices: usize,
    /// Feet.
    pub feet: usize,
    /// A 3-D base.
    pub spatial: bool,
}

impl Shape {
    /// A planar robot's recording: one foot per device (the hopper's one leg, the biped's
    /// two), as every recording before the quadruped.
    pub fn planar(joints: usize, devices: usize) -> Self {
        Self {
            joints,
            devices,
            feet: devices,
            spatial: false,
        }
    }

    /// The feet's columns of one foot in this shape.
    pub fn foot_columns(&self) -> &'static [&'static str] {
        if self.spatial {
            &FOOT
        } else {
            &FOOT[..8]
        }
    }
}

/// What the sidecar says about the recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// `telerun.recording/1`.
    pub format: String,
    /// The robot's name.
    pub robot: String,
    /// Where the robot description came from, and its text.
    pub robot_file: (String, String),
    /// Where each device description came from, and its text.
    pub device_files: Vec<(String, String)>,
    /// The loop rate, Hz.
    pub rate_hz: f64,
    /// Start of the recording, UTC, ISO 8601.
    pub start_utc: String,
    /// The telerun version that wrote it.
    pub telerun_version: String,
    /// The git revision of the working directory, if it is a checkout.
    pub git_revision: Option<String>,
    /// The CSV's columns, in order.
    pub columns: Vec<String>,
}

impl Metadata {
    /// The sidecar of a recording starting now, of a robot and devices of `shape`, from the
    /// description files used (where each came from, and its text).
    pub fn new(
        robot: &str,
        robot_file: (String, String),
        device_files: Vec<(String, String)>,
        rate_hz: f64,
        shape: Shape,
    ) -> Self {
        Self {
            format: FORMAT.into(),
            robot: robot.into(),
            robot_file,
            device_files,
            rate_hz,
            start_utc: utc_now().0,
            telerun_version: env!("CARGO_PKG_VERSION").into(),
            git_revision: git_revision(),
            columns: columns(shape),
        }
    }
}

/// The columns of a recording of `shape`.
pub fn columns(shape: Shape) -> Vec<String> {
    let Shape {
        joints,
        devices,
        feet,
        spatial,
    } = shape;
    let mut c = vec!["t".to_string()];
    for d in 0..devices {
        for s in ["x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz", "live"] {
            c.push(format!("dev{d}_{s}"));
        }
    }
    for d in 0..devices {
        for s in [
            "x_in{d}_x",
            "x_in{d}_z",
            "x_sat{d}_x",
            "x_sat{d}_z",
            "delta{d}",
            "f_ext{d}_x",
            "f_ext{d}_z",
        ] {
            c.push(s.replace("{d}", &d.to_string()));
        }
        for j in 1..=2 {
            c.push(format!("q_sat_{}", 3 * d + j));
        }
    }
    for signal in ["q_da", "q_a", "qd_a", "q_u", "qd_u", "tau_j"] {
        for j in 1..=joints {
            c.push(format!("{signal}_{j}"));
        }
    }
    c.push("energy".to_string());
    for s in BASE.iter().chain(&["com_x", "com_z"]) {
        c.push(s.to_string());
    }
    if spatial {
        c.extend(SPATIAL.iter().chain(&ATTITUDE).map(|s| s.to_string()));
    }
    for d in 0..feet {
        for s in shape.foot_columns() {
            c.push(format!("foot{d}_{s}"));
        }
    }
    c
}

/// The shape of a recording with these `columns` (the inverse of [`columns`]): the joints
/// `q_da_1`, `q_da_2`, …, the devices `dev0_live`, …, the feet `foot0_contact`, … it has, and
/// whether `base_y` is there.
pub fn shape(columns: &[String]) -> Shape {
    let has = |c: String| columns.contains(&c);
    Shape {
        joints: (1..).take_while(|j| has(format!("q_da_{j}"))).count(),
        devices: (0..).take_while(|d| has(format!("dev{d}_live"))).count(),
        feet: (0..)
            .take_while(|d| has(format!("foot{d}_contact")))
            .count(),
        spatial: has(SPATIAL[0].to_string()),
    }
}

/// Device `d`'s position columns: what a file operator plays back onto a handle.
pub fn device_track(d: usize) -> [String; 3] {
    ["x", "y", "z"].map(|axis| format!("dev{d}_{axis}"))
}

/// Now as an ISO 8601 UTC time, and as a file-name stamp (`20261214T054112Z`).
pub fn utc_now() -> (String, String) {
    let now = jiff::Timestamp::now();
    (
        now.strftime("%Y-%m-%dT%H:%M:%SZ").to_string(),
        now.strftime("%Y%m%dT%H%M%SZ").to_string(),
    )
}

/// An ISO 8601 time (a sidecar's `start_utc`) as ns since the epoch; `None` if it is not one
/// or lies before the epoch.
pub fn unix_ns(utc: &str) -> Option<u64> {
    let t: jiff::Timestamp = utc.parse().ok()?;
    u64::try_from(t.as_nanosecond()).ok()
}

/// The git revision of the current directory's checkout, if any.
pub fn git_revision() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}
