//! Recordings in the formats other tools read: MCAP with ROS 2 messages ([`mcap`], for ROS 2
//! bags, Foxglove and rerun) and LeRobot v3 datasets ([`lerobot`], feature `lerobot`), and
//! the [`Recording`] they are made from: a CSV recording with its sidecar, read whole.
//!
//! The CSV (every value bit for bit) and its sidecar stay telerun's record; these are views of
//! it for other tools, made live (`record --format mcap`) or afterwards (`telerun export`),
//! and [`open`] reads any of them back, a CSV of another tool's too (for `fit` and the file
//! operator).

#[cfg(feature = "lerobot")]
pub mod lerobot;
pub mod mcap;
pub mod ros2;

use std::path::{Path, PathBuf};

use crate::recording::{unix_ns, Metadata};
use crate::table::{positions, Columns, ReadError};

/// Why a recording could not be loaded for export.
#[derive(Debug, thiserror::Error)]
pub enum RecordingLoadError {
    /// The CSV could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The sidecar is missing or not a recording's.
    #[error("{path}: {message}", path = path.display())]
    Sidecar {
        /// The sidecar file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The sidecar's columns are not the CSV's.
    #[error("{path}: its columns are not those of its sidecar", path = path.display())]
    Columns {
        /// The CSV file.
        path: std::path::PathBuf,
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
        let bad = |message: String| RecordingLoadError::Sidecar {
            path: sidecar.clone(),
            message,
        };
        let text = std::fs::read_to_string(&sidecar).map_err(|e| bad(e.to_string()))?;
        let metadata: Metadata = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if Columns::header(path)? != metadata.columns {
            return Err(RecordingLoadError::Columns {
                path: path.to_path_buf(),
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

/// A recording opened once ([`open`]): an MCAP file or a LeRobot episode decoded whole, or a
/// CSV file's text, whose columns are parsed as they are selected (another tool's CSV need
/// hold numbers only in the columns wanted).
#[derive(Debug, Clone, PartialEq)]
pub enum Opened {
    /// A CSV file and its text.
    Csv {
        /// The file.
        path: PathBuf,
        /// Its text.
        text: String,
    },
    /// Another format, decoded: the file (or folder) and its rows.
    Decoded {
        /// The file or folder.
        path: PathBuf,
        /// Its rows.
        rows: Rows,
    },
}

impl Opened {
    /// The recording's column names.
    pub fn columns(&self) -> Vec<String> {
        match self {
            Self::Csv { text, .. } => Columns::header_in(text),
            Self::Decoded { rows, .. } => rows.columns.clone(),
        }
    }

    /// The columns `wanted`, as [`Columns::read`] reads a CSV.
    pub fn select(&self, wanted: &[&str]) -> Result<Columns, ReadError> {
        match self {
            Self::Csv { path, text } => Columns::parse(path, text, wanted),
            Self::Decoded { path, rows } => rows.select(path, wanted),
        }
    }
}

/// Opens the recording at `path`, read once: a CSV file; an MCAP file (`.mcap`); or the folder
/// of a LeRobot dataset, its episode `episode` (default 0). An episode of anything but a
/// dataset is refused.
pub fn open(path: &Path, episode: Option<usize>) -> Result<Opened, ReadError> {
    let decoded = |rows| Opened::Decoded {
        path: path.to_path_buf(),
        rows,
    };
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    {
        return Ok(decoded(mcap::read_rows(path)?));
    }
    if !path.is_dir() {
        if let Some(e) = episode {
            return Err(ReadError::Format {
                path: path.to_path_buf(),
                message: format!("episode {e}: only a LeRobot dataset's folder has episodes"),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|error| ReadError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        return Ok(Opened::Csv {
            path: path.to_path_buf(),
            text,
        });
    }
    #[cfg(feature = "lerobot")]
    return Ok(decoded(lerobot::read_episode(path, episode.unwrap_or(0))?));
    #[cfg(not(feature = "lerobot"))]
    return Err(ReadError::Format {
        path: path.to_path_buf(),
        message: format!(
            "a folder (a LeRobot dataset, episode {}?): this build has no `lerobot` feature",
            episode.unwrap_or(0)
        ),
    });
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
    pub fn select(&self, path: &Path, wanted: &[&str]) -> Result<Columns, ReadError> {
        let index = positions(path, &self.columns, wanted)?;
        if self.rows.is_empty() {
            return Err(ReadError::Empty {
                path: path.to_path_buf(),
            });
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
