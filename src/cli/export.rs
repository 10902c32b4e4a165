//! `telerun export`: recordings into the formats other tools read (`telerun::app::export`):
//! MCAP files for ROS 2 and Foxglove, or one LeRobot v3 dataset.

use std::path::PathBuf;

use telerun::app::export::{export, ExportRequest, Format};

/// Arguments of `telerun export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The CSV recordings (each with its .json sidecar beside it).
    #[arg(required = true)]
    recordings: Vec<PathBuf>,
    /// `mcap` (one file per recording) or `lerobot` (one dataset, an episode per recording).
    #[arg(long)]
    to: Format,
    /// The MCAP file (one recording) or folder (several), or the dataset's folder.
    #[arg(long)]
    out: PathBuf,
    /// LeRobot: the dataset's frame rate, Hz (the recording resampled from the loop rate).
    #[arg(long, default_value_t = 50.0)]
    fps: f64,
    /// LeRobot: what the operator was doing, the task of every episode.
    #[arg(long, default_value = "teleoperated hopping")]
    task: String,
    /// MCAP: without message indexes, a third smaller (the `mcap` libraries, rerun and
    /// telerun read it; Foxglove does not).
    #[arg(long)]
    compact: bool,
    /// Overwrite existing files.
    #[arg(long)]
    force: bool,
}

/// Runs `telerun export`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let written = export(&ExportRequest {
        recordings: args.recordings.clone(),
        to: args.to,
        out: args.out.clone(),
        fps: args.fps,
        task: args.task.clone(),
        compact: args.compact,
        force: args.force,
    })?;
    for path in written {
        println!("wrote {}", path.display());
    }
    Ok(())
}
