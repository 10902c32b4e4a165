//! `telerun demo` as a function: the whole pipeline headless. The scripted operator drives the
//! simulated robot (sim clock) → recording → fit → replay of the fitted gait, and the
//! demonstration's own speed and cost of transport (over the fitted window, from the robot's
//! eq. 3.11 energy counter) beside the replay's; for the biped, the replay drawn beside the
//! thesis's figures 4.8 and 4.9 ([`super::walk`]).

use std::path::PathBuf;

use super::fit::{fit_recording, FitRecordingError, FitRequest, Fitted};
use super::record::{record, RecordRequest, Recorded, RecordingError};
use super::replay::{replay, ReplayError, ReplayReport, ReplayRequest};
use super::teleop::Started;
use super::walk::{self, WalkError};
use crate::config::{LoadError, RobotDescription};
use crate::record::rerun_stream::RerunTarget;
use crate::replay::cost_of_transport;

/// What a demo made and measured.
#[derive(Debug)]
pub struct Demo {
    /// The recording of the demonstration.
    pub recorded: Recorded,
    /// Its fit (the trajectory written beside it).
    pub fitted: Fitted,
    /// The fitted gait replayed.
    pub replayed: ReplayReport,
    /// The demonstration's speed over the fitted window, m/s.
    pub v_demo: f64,
    /// Its cost of transport over that window.
    pub cot_demo: f64,
    /// The biped's walk figures written (none for the hopper).
    pub figures: Vec<PathBuf>,
}

/// Why a demo stopped.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// The robot's description could not be loaded.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The demonstration could not be recorded.
    #[error(transparent)]
    Record(#[from] RecordingError),
    /// It could not be fitted.
    #[error(transparent)]
    Fit(#[from] FitRecordingError),
    /// The fitted gait could not be replayed.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The recording has no base track over the fitted window.
    #[error("the recording has no base track over the fitted window")]
    NoBase,
    /// The recording has no energy column.
    #[error("the recording has no energy column")]
    NoEnergy,
    /// The biped's figures could not be written.
    #[error(transparent)]
    Figures(#[from] WalkError),
}

/// Records what `request` asks (its robot, length, files, live streams), fits it, replays the
/// fit and measures both.
pub fn demo(
    request: &RecordRequest,
    announce: impl FnOnce(Started) + Send + 'static,
) -> Result<Demo, DemoError> {
    let description = RobotDescription::load(&request.robot)?;
    let recorded = record(request, announce)?;
    let fitted = fit_recording(&FitRequest {
        force: request.force,
        ..FitRequest::new(recorded.path.clone())
    })?;
    // A live viewer sees the replay too; a saved file holds the demonstration only.
    let rerun = match &request.rerun {
        RerunTarget::Save(_) => RerunTarget::Off,
        live => live.clone(),
    };
    let biped = matches!(description, RobotDescription::Biped(_));
    let replayed = replay(&ReplayRequest {
        rerun,
        robot: request.robot.clone(),
        keep_every_s: biped.then_some(walk::EVERY_S),
        ..ReplayRequest::new(fitted.out.clone())
    })?;
    let demonstration = fitted.demonstration.as_ref().ok_or(DemoError::NoBase)?;
    let energy = demonstration.energy_j.ok_or(DemoError::NoEnergy)?;
    let figures = if biped {
        walk::write(&description, &fitted.out, &replayed.states, request.force)?
    } else {
        Vec::new()
    };
    Ok(Demo {
        v_demo: demonstration.v_m_s(),
        cot_demo: cost_of_transport(energy, description.mass_kg(), demonstration.distance_m),
        recorded,
        fitted,
        replayed,
        figures,
    })
}
