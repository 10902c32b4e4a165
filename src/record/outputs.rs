//! Where a loop command's samples go: a recording (the CSV with its JSON sidecar, and the
//! rerun `.rrd` beside them) and a live rerun stream. `run`, `record`, `replay` and `serve`
//! all feed their samples through one [`Outputs`], on a thread of their own, never the loop's.
//! A build without the `rerun` feature (the Python extension) writes no `.rrd` and refuses a
//! live stream. A recording may also be written live as MCAP ([`Outputs::with_mcap`]).

use std::path::{Path, PathBuf};

use super::recorder::{for_each_value, RecordError, Recorder};
#[cfg(feature = "rerun")]
use super::rerun_stream::RerunStream;
use super::rerun_stream::{RerunError, RerunTarget};
use crate::config::RobotDescription;
use crate::formats::mcap::{McapError, McapRecorder, Writing};
use crate::recording::{shape, unix_ns, Metadata, Shape};
#[cfg(feature = "rerun")]
use crate::robot::figure::Figure;
use crate::teleop::sample::Sample;

/// Why samples could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The CSV recording or its sidecar.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The rerun file or stream.
    #[error(transparent)]
    Rerun(#[from] RerunError),
    /// The MCAP recording.
    #[error(transparent)]
    Mcap(#[from] McapError),
}

/// A recording and a live stream being written (either may be absent).
pub struct Outputs {
    recorder: Option<Recorder>,
    mcap: Option<LiveMcap>,
    #[cfg(feature = "rerun")]
    rerun: Option<RerunStream>,
}

/// An MCAP recording written beside the CSV, and the row it is given.
struct LiveMcap {
    recorder: McapRecorder,
    row: Vec<f64>,
    shape: Shape,
}

/// What a finished recording wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// The CSV file (its sidecar is `.json`, its rerun file `.rrd` beside it).
    pub csv: PathBuf,
    /// Rows written.
    pub rows: u64,
}

impl Outputs {
    /// Opens, for `robot`, the recording at `csv` (with `metadata`; refused if any of its
    /// three files exists unless `force`) and the live stream `live`.
    pub fn open(
        robot: &RobotDescription,
        recording: Option<(&Path, &Metadata)>,
        live: &RerunTarget,
        force: bool,
    ) -> Result<Self, OutputError> {
        #[cfg(feature = "rerun")]
        let rrd = recording.map(|(csv, _)| csv.with_extension("rrd"));
        #[cfg(feature = "rerun")]
        if let Some(rrd) = rrd.as_deref() {
            crate::overwrite::refuse(rrd, force).map_err(RerunError::from)?;
        }
        #[cfg(not(feature = "rerun"))]
        let _ = robot;
        #[cfg(not(feature = "rerun"))]
        if *live != RerunTarget::Off {
            return Err(RerunError::NotBuilt.into());
        }
        let recorder = recording
            .map(|(csv, metadata)| Recorder::create(csv, metadata, force))
            .transpose()?;
        Ok(Self {
            recorder,
            mcap: None,
            #[cfg(feature = "rerun")]
            rerun: RerunStream::open(
                rrd.as_deref(),
                live,
                force,
                Figure::new(robot),
                robot.shape(),
            )?,
        })
    }

    /// Also writes the recording live as the MCAP file `path` (`crate::formats::mcap`),
    /// refused if it exists unless `force`.
    pub fn with_mcap(
        mut self,
        path: &Path,
        metadata: &Metadata,
        force: bool,
    ) -> Result<Self, OutputError> {
        let shape = shape(&metadata.columns);
        let start_ns = unix_ns(&metadata.start_utc).unwrap_or(0);
        self.mcap = Some(LiveMcap {
            recorder: McapRecorder::create(path, metadata, start_ns, Writing::Live, force)?,
            row: Vec::with_capacity(metadata.columns.len()),
            shape,
        });
        Ok(self)
    }

    /// Writes one sample to every output.
    pub fn write(&mut self, sample: &Sample) -> Result<(), OutputError> {
        if let Some(r) = self.recorder.as_mut() {
            r.write(sample)?;
        }
        if let Some(m) = self.mcap.as_mut() {
            m.row.clear();
            for_each_value(sample, m.shape, |v| m.row.push(v));
            m.recorder.write(&m.row)?;
        }
        #[cfg(feature = "rerun")]
        if let Some(r) = self.rerun.as_mut() {
            r.log(sample)?;
        }
        Ok(())
    }

    /// Call while no samples come: flushes the CSV when a flush is due.
    pub fn idle(&mut self) -> Result<(), OutputError> {
        if let Some(r) = self.recorder.as_mut() {
            r.flush_when_due()?;
        }
        if let Some(m) = self.mcap.as_mut() {
            m.recorder.flush_when_due()?;
        }
        Ok(())
    }

    /// Rows written to the CSV so far.
    pub fn rows(&self) -> u64 {
        self.recorder.as_ref().map_or(0, |r| r.rows)
    }

    /// Flushes and closes everything; what the recording wrote, if there was one.
    pub fn finish(self) -> Result<Option<Written>, OutputError> {
        if let Some(m) = self.mcap {
            m.recorder.finish()?;
        }
        #[cfg(feature = "rerun")]
        if let Some(r) = self.rerun {
            r.finish()?;
        }
        match self.recorder {
            Some(r) => {
                let rows = r.rows;
                Ok(Some(Written {
                    csv: r.finish()?,
                    rows,
                }))
            }
            None => Ok(None),
        }
    }
}
