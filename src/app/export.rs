//! `telerun export`: CSV recordings (with their sidecars) into MCAP files or one LeRobot v3
//! dataset (`crate::formats`).

use std::path::{Path, PathBuf};

use crate::formats::mcap::{McapError, McapRecorder, Writing};
use crate::formats::{Recording, RecordingLoadError};

/// What a recording is exported to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// MCAP with ROS 2 messages, one file per recording.
    Mcap,
    /// One LeRobot v3 dataset, one episode per recording.
    Lerobot,
}

impl std::str::FromStr for Format {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mcap" => Ok(Self::Mcap),
            "lerobot" => Ok(Self::Lerobot),
            _ => Err(format!("`{s}`: one of mcap, lerobot")),
        }
    }
}

/// An export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportRequest {
    /// The CSV recordings.
    pub recordings: Vec<PathBuf>,
    /// Into what.
    pub to: Format,
    /// MCAP: the file (one recording) or the folder (several, `<stem>.mcap` each); LeRobot: the
    /// dataset's folder.
    pub out: PathBuf,
    /// LeRobot: the dataset's frame rate, Hz.
    pub fps: f64,
    /// LeRobot: the task of every episode.
    pub task: String,
    /// MCAP: leave out the message indexes (a third smaller; Foxglove cannot open it).
    pub compact: bool,
    /// Overwrite existing files.
    pub force: bool,
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// No recording was named.
    #[error("no recording to export")]
    Nothing,
    /// A recording could not be loaded.
    #[error(transparent)]
    Load(#[from] RecordingLoadError),
    /// Two recordings would be written to one MCAP file.
    #[error("{} and {} would both be written to {}", .0.display(), .1.display(), .2.display())]
    SameName(PathBuf, PathBuf, PathBuf),
    /// An MCAP file could not be written.
    #[error(transparent)]
    Mcap(#[from] McapError),
    /// The LeRobot dataset could not be written.
    #[cfg(feature = "lerobot")]
    #[error(transparent)]
    Lerobot(#[from] crate::formats::lerobot::LerobotError),
    /// This build has no LeRobot writer.
    #[cfg(not(feature = "lerobot"))]
    #[error("this telerun was built without the `lerobot` feature")]
    NoLerobot,
}

/// Runs `request`; the files written.
pub fn export(request: &ExportRequest) -> Result<Vec<PathBuf>, ExportError> {
    if request.recordings.is_empty() {
        return Err(ExportError::Nothing);
    }
    match request.to {
        Format::Mcap => {
            let several = request.recordings.len() > 1;
            for (k, a) in request.recordings.iter().enumerate() {
                if let Some(b) = request.recordings[..k]
                    .iter()
                    .find(|b| mcap_name(b) == mcap_name(a))
                {
                    let out = request.out.join(mcap_name(a));
                    return Err(ExportError::SameName(b.clone(), a.clone(), out));
                }
            }
            request
                .recordings
                .iter()
                .map(|csv| {
                    let out = if several {
                        request.out.join(mcap_name(csv))
                    } else {
                        request.out.clone()
                    };
                    let writing = match request.compact {
                        true => Writing::Compact,
                        false => Writing::Export,
                    };
                    to_mcap(&Recording::load(csv)?, &out, writing, request.force)
                })
                .collect()
        }
        #[cfg(feature = "lerobot")]
        Format::Lerobot => {
            let recordings = request
                .recordings
                .iter()
                .map(|p| Recording::load(p))
                .collect::<Result<Vec<_>, _>>()?;
            let dataset = crate::formats::lerobot::Dataset {
                fps: request.fps,
                task: request.task.clone(),
            };
            Ok(dataset.write(&recordings, &request.out, request.force)?)
        }
        #[cfg(not(feature = "lerobot"))]
        Format::Lerobot => Err(ExportError::NoLerobot),
    }
}

/// `<stem>.mcap` for the recording `csv`.
fn mcap_name(csv: &Path) -> PathBuf {
    PathBuf::from(csv.file_stem().unwrap_or(csv.as_os_str())).with_extension("mcap")
}

/// Writes `recording` as the MCAP file `out`.
pub fn to_mcap(
    recording: &Recording,
    out: &Path,
    writing: Writing,
    force: bool,
) -> Result<PathBuf, ExportError> {
    let mut w = McapRecorder::create(
        out,
        &recording.metadata,
        recording.start_ns(),
        writing,
        force,
    )?;
    for row in &recording.rows {
        w.write(row)?;
    }
    Ok(w.finish()?)
}
