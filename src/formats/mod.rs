//! Recordings in the formats other tools read: MCAP with ROS 2 messages ([`mcap`], for ROS 2
//! bags, Foxglove and rerun) and LeRobot v3 datasets ([`lerobot`], feature `lerobot`), and
//! the [`Recording`] they are made from: a CSV recording with its sidecar, read whole.
//!
//! The CSV (every value bit for bit) and its sidecar stay telerun's record; these are views of
//! it for other tools, made live (`record --format mcap`) or afterwards (`telerun export`),
//! and `fit` and `replay --operator file:` read them back (`crate::table`).

#[cfg(feature = "lerobot")]
pub mod lerobot;
pub mod mcap;
pub mod ros2;

use std::path::{Path, PathBuf};

use crate::record::recorder::{unix_ns, Metadata};
use crate::table::{positions, Columns, ReadError};

/// Why a recording could not be loaded for export.
#[derive(Debug, thiserror::Error)]
pub enum RecordingLoadError {
    /// The CSV could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The sidecar is missing or not a recording's.
    #[error("{path}: {message}")]
    Sidecar {
        /// The sidecar file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The sidecar's columns are not the CSV's.
    #[error("{path}: its columns are not those of its sidecar")]
    Columns {
        /// The CSV file.
        path: String,
    },
}

/// A CSV recording and its sidecar, every row in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The CSV file.
    pub path: PathBuf,
    /// The sidecar (its `columns` are the rows' order, `t` first).
    pub metadata: Metadata,
    /// The rows.
    pub rows: Vec<Vec<f64>>,
    /// Whether the CSV's last row was cut (and dropped).
    pub truncated: bool,
}

impl Recording {
    /// Loads the CSV recording at `path` and its sidecar (`.json` beside it).
    pub fn load(path: &Path) -> Result<Self, RecordingLoadError> {
        let sidecar = path.with_extension("json");
        let name = sidecar.display().to_string();
        let bad = |message: String| RecordingLoadError::Sidecar {
            path: name.clone(),
            message,
        };
        let text = std::fs::read_to_string(&sidecar).map_err(|e| bad(e.to_string()))?;
        let metadata: Metadata = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if Columns::header(path)? != metadata.columns {
            return Err(RecordingLoadError::Columns {
                path: path.display().to_string(),
            });
        }
        let wanted: Vec<&str> = metadata.columns.iter().map(String::as_str).collect();
        let read = Columns::read(path, &wanted)?;
        let rows = (0..read.columns[0].len())
            .map(|k| read.columns.iter().map(|c| c[k]).collect())
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            metadata,
            rows,
            truncated: read.truncated,
        })
    }

    /// The recording's start, ns since the epoch (0 if its sidecar's `start_utc` is not a
    /// time).
    pub fn start_ns(&self) -> u64 {
        unix_ns(&self.metadata.start_utc).unwrap_or(0)
    }
}

/// A recording read back from another format: its columns (`t` first) and rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows {
    /// The recording's columns.
    pub columns: Vec<String>,
    /// One vector per row, in `columns` order.
    pub rows: Vec<Vec<f64>>,
    /// Whether the file ended early (a recorder killed mid-run).
    pub truncated: bool,
}

impl Rows {
    /// The columns `wanted` (as [`Columns::read`] reads a CSV); `path` names the file in
    /// errors.
    pub fn select(self, path: &Path, wanted: &[&str]) -> Result<Columns, ReadError> {
        let name = path.display().to_string();
        let index = positions(&name, &self.columns, wanted)?;
        if self.rows.is_empty() {
            return Err(ReadError::Empty { path: name });
        }
        Ok(Columns {
            columns: index
                .iter()
                .map(|&i| self.rows.iter().map(|row| row[i]).collect())
                .collect(),
            truncated: self.truncated,
        })
    }
}
