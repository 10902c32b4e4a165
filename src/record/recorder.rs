//! The recorder: every sample of the loop into a CSV file with a JSON sidecar.
//!
//! Files: `<dir>/<UTC time>-<robot>.csv` (a header row of column names, `t` first, then one row
//! per tick) and `<dir>/<UTC time>-<robot>.json` (format `telerun.recording/1`: robot and
//! device files used with their full text, so the gains travel with the data; rate; start time;
//! telerun version; git revision when known; the columns). Values are written with Rust's
//! shortest round-trip formatting, so reading a file back gives every value bit for bit.
//!
//! The columns and the sidecar's fields are the recording's layout, `crate::recording`. The
//! recorder flushes at least every [`FLUSH`]: a process killed with SIGKILL
//! loses at most the last 100 ms, and the reader drops a last row cut mid-write.

use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::recording::{shape, Metadata, Shape};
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
    #[error("{path}: {error}", path = path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
}

/// A CSV recording being written.
pub struct Recorder {
    path: PathBuf,
    out: BufWriter<File>,
    shape: Shape,
    line: String,
    last_flush: Instant,
    /// Rows written.
    pub rows: u64,
}

/// Calls `put` with each value of a sample in [`columns`](crate::recording::columns) order.
pub fn for_each_value(s: &Sample, shape: Shape, mut put: impl FnMut(f64)) {
    let Shape {
        joints,
        devices,
        feet,
        spatial,
    } = shape;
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
    if spatial {
        r.spatial.to_array().iter().for_each(|v| put(*v));
        r.spatial.roll_pitch_yaw().iter().for_each(|v| put(*v));
    }
    let per_foot = shape.foot_columns().len();
    for f in &r.foot[..feet] {
        f.to_array()[..per_foot].iter().for_each(|v| put(*v));
    }
}

impl Recorder {
    /// Creates `path` (and its sidecar beside it, `.json`), refusing to overwrite either
    /// unless `force`.
    pub fn create(path: &Path, metadata: &Metadata, force: bool) -> Result<Self, RecordError> {
        let sidecar = path.with_extension("json");
        let io = |p: &Path| {
            let path = p.to_path_buf();
            move |error| RecordError::Io { path, error }
        };
        for p in [path, sidecar.as_path()] {
            crate::overwrite::refuse(p, force)?;
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
        }
        let json = serde_json::to_string_pretty(metadata).map_err(|e| RecordError::Io {
            path: sidecar.to_path_buf(),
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
        Ok(Self {
            path: path.to_path_buf(),
            out,
            shape: shape(&metadata.columns),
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
        for_each_value(s, self.shape, |v| {
            let _ = write!(line, "{v},");
        });
        line.pop();
        line.push('\n');
        let path = &self.path;
        self.out
            .write_all(line.as_bytes())
            .map_err(|error| RecordError::Io {
                path: path.to_path_buf(),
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
                path: self.path.to_path_buf(),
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
            path: path.to_path_buf(),
            error,
        })?;
        Ok(path)
    }
}
