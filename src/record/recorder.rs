//! The recorder: every sample of the loop into a CSV file with a JSON sidecar.
//!
//! Files: `<dir>/<UTC time>-<robot>.csv` (a header row of column names, `t` first, then one row
//! per tick) and `<dir>/<UTC time>-<robot>.json` (format `telerun.recording/1`: robot and
//! device files used with their full text, so the gains travel with the data; rate; start time;
//! telerun version; git revision when known; the columns). Values are written with Rust's
//! shortest round-trip formatting, so reading a file back gives every value bit for bit.
//!
//! Column names are signal names with a joint or axis suffix: joints numbered from 1 across
//! the robot (`q_da_1`, `tau_j_4`), devices and legs by index from 0 (`dev0_x`, `x_in0_z`,
//! `foot1_fz`). The recorder flushes at least every [`FLUSH`]: a process killed with SIGKILL
//! loses at most the last 100 ms, and the reader drops a last row cut mid-write.

use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::config::Source;
use crate::robot::BaseState;
use crate::teleop::sample::Sample;

/// The longest time a written row may wait in the buffer.
pub const FLUSH: Duration = Duration::from_millis(100);

/// Why a recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The CSV or its sidecar exists and overwriting was not asked for.
    #[error("recording")]
    Exists(#[from] crate::overwrite::Exists),
    /// The file could not be created or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        error: std::io::Error,
    },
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
    /// The sidecar of a recording starting now, of a robot with `joints` joints and `devices`
    /// devices, from the description files used.
    pub fn new(
        robot: &str,
        robot_file: Source,
        device_files: Vec<Source>,
        rate_hz: f64,
        joints: usize,
        devices: usize,
    ) -> Self {
        Self {
            format: "telerun.recording/1".into(),
            robot: robot.into(),
            robot_file: (robot_file.name, robot_file.text),
            device_files: device_files.into_iter().map(|s| (s.name, s.text)).collect(),
            rate_hz,
            start_utc: utc_now().0,
            telerun_version: env!("CARGO_PKG_VERSION").into(),
            git_revision: git_revision(),
            columns: columns(joints, devices),
        }
    }
}

/// A CSV recording being written.
pub struct Recorder {
    path: PathBuf,
    out: BufWriter<File>,
    joints: usize,
    devices: usize,
    line: String,
    last_flush: Instant,
    /// Rows written.
    pub rows: u64,
}

/// The columns for a robot with `joints` joints and `devices` devices (legs).
pub fn columns(joints: usize, devices: usize) -> Vec<String> {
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
    for s in BaseState::COLUMNS.iter().chain(&["com_x", "com_z"]) {
        c.push(s.to_string());
    }
    for d in 0..devices {
        for s in ["contact", "fx", "fz", "x", "z", "wx", "wz", "clearance"] {
            c.push(format!("foot{d}_{s}"));
        }
    }
    c
}

/// The joints and devices of a recording with these `columns` (the inverse of [`columns`]):
/// the joints `q_da_1`, `q_da_2`, … and the devices `dev0_live`, `dev1_live`, … it has.
pub fn shape(columns: &[String]) -> (usize, usize) {
    let has = |c: String| columns.contains(&c);
    let joints = (1..).take_while(|j| has(format!("q_da_{j}"))).count();
    let devices = (0..).take_while(|d| has(format!("dev{d}_live"))).count();
    (joints, devices)
}

/// Calls `put` with each value of a sample in [`columns`] order.
pub fn for_each_value(s: &Sample, joints: usize, devices: usize, mut put: impl FnMut(f64)) {
    put(s.t);
    for d in &s.device[..devices] {
        d.position
            .iter()
            .chain(d.velocity.iter())
            .chain(d.force.iter())
            .for_each(|v| put(*v));
        put(f64::from(u8::from(d.live)));
    }
    for leg in &s.leg[..devices] {
        for v in [
            leg.x_in[0],
            leg.x_in[1],
            leg.x_sat[0],
            leg.x_sat[1],
            leg.delta,
            leg.f_ext[0],
            leg.f_ext[1],
        ] {
            put(v);
        }
        put(leg.q_sat[0]);
        put(leg.q_sat[1]);
    }
    let r = &s.robot;
    for values in [&s.q_da, &r.q_a, &r.qd_a, &r.q_u, &r.qd_u, &r.tau_j] {
        values[..joints].iter().for_each(|v| put(*v));
    }
    put(r.energy);
    r.base.to_array().iter().for_each(|v| put(*v));
    put(r.com[0]);
    put(r.com[1]);
    for f in &r.foot[..devices] {
        f.to_array().iter().for_each(|v| put(*v));
    }
}

impl Recorder {
    /// Creates `path` (and its sidecar beside it, `.json`), refusing to overwrite either
    /// unless `force`.
    pub fn create(path: &Path, metadata: &Metadata, force: bool) -> Result<Self, RecordError> {
        let sidecar = path.with_extension("json");
        let io = |p: &Path| {
            let name = p.display().to_string();
            move |error| RecordError::Io { path: name, error }
        };
        for p in [path, sidecar.as_path()] {
            crate::overwrite::refuse(p, force)?;
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
        }
        let json = serde_json::to_string_pretty(metadata).map_err(|e| RecordError::Io {
            path: sidecar.display().to_string(),
            error: std::io::Error::other(e),
        })?;
        std::fs::write(&sidecar, json + "\n").map_err(io(&sidecar))?;
        let file = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(path)
            .map_err(io(path))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{}", metadata.columns.join(",")).map_err(io(path))?;
        let (joints, devices) = shape(&metadata.columns);
        Ok(Self {
            path: path.to_path_buf(),
            out,
            joints,
            devices,
            line: String::with_capacity(4096),
            last_flush: Instant::now(),
            rows: 0,
        })
    }

    /// The CSV file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one sample as a row; flushes when the last flush is [`FLUSH`] old.
    pub fn write(&mut self, s: &Sample) -> Result<(), RecordError> {
        let line = &mut self.line;
        line.clear();
        for_each_value(s, self.joints, self.devices, |v| {
            let _ = write!(line, "{v},");
        });
        line.pop();
        line.push('\n');
        let path = &self.path;
        self.out
            .write_all(line.as_bytes())
            .map_err(|error| RecordError::Io {
                path: path.display().to_string(),
                error,
            })?;
        self.rows += 1;
        self.flush_when_due()
    }

    /// Flushes if the last flush is [`FLUSH`] old; call it also while no samples come, so that
    /// nothing written waits longer.
    pub fn flush_when_due(&mut self) -> Result<(), RecordError> {
        if self.last_flush.elapsed() >= FLUSH {
            self.out.flush().map_err(|error| RecordError::Io {
                path: self.path.display().to_string(),
                error,
            })?;
            self.last_flush = Instant::now();
        }
        Ok(())
    }

    /// Flushes everything written.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        let path = self.path.clone();
        self.out.flush().map_err(|error| RecordError::Io {
            path: path.display().to_string(),
            error,
        })?;
        Ok(path)
    }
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
