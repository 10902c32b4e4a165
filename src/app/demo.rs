//! `telerun demo` as a function: the whole pipeline headless. The scripted operator drives the
//! simulated robot (sim clock) → recording → fit → replay of the fitted gait, and the
//! demonstration's own speed and cost of transport (over the fitted window, from the robot's
//! eq. 3.11 energy counter) beside the replay's; for the biped, the replay drawn beside the
//! thesis's figures 4.8 and 4.9 ([`super::walk`]); for the quadruped (two scripted devices
//! trotting its leg pairs), the demonstration's footfalls (duty factors, phases, margin)
//! beside the replay's and both gait diagrams and top views
//! ([`super::replay::write_gait_plots`]) in `<recording>-figures/{demonstration,replay}/`.

use std::path::PathBuf;

use super::fit::{fit_recording, FitRecordingError, FitRequest, Fitted};
use super::record::{
    demonstration_plots, record_observed, RecordRequest, Recorded, RecordingError,
};
use super::replay::{replay, ReplayError, ReplayReport, ReplayRequest, PLOT_EVERY_S};
use super::teleop::Started;
use super::walk::{self, WalkError};
use crate::config::{LoadError, RobotDescription};
use crate::record::rerun_stream::RerunTarget;
use crate::replay::{cost_of_transport, Footfalls, GaitMeter};
use crate::robot::RobotState;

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
    /// Its footfall figures over that window (the quadruped's; none for the planar robots,
    /// whose replay reports its steps).
    pub footfalls_demo: Option<Footfalls>,
    /// The biped's walk figures, the quadruped's gait diagrams and top views (none for the
    /// hopper).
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
    let description = RobotDescription::from_source(&RobotDescription::source(
        &request.robot,
        &request.settings,
    )?)?;
    let quadruped = matches!(description, RobotDescription::Quadruped(_));
    // The quadruped's footfalls are measured from the demonstration's states.
    let mut states: Vec<(f64, RobotState)> = Vec::new();
    let recorded = record_observed(request, announce, |sample| {
        if quadruped {
            states.push((sample.t, sample.robot));
        }
    })?;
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
    let figures_dir = {
        let stem = recorded
            .path
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy();
        recorded.path.with_file_name(format!("{stem}-figures"))
    };
    let replayed = replay(&ReplayRequest {
        rerun,
        robot: request.robot.clone(),
        set: request.settings.clone(),
        keep_every_s: biped.then_some(walk::EVERY_S),
        plots: quadruped.then(|| figures_dir.join("replay")),
        force: request.force,
        ..ReplayRequest::new(fitted.out.clone())
    })?;
    let demonstration = fitted.demonstration.as_ref().ok_or(DemoError::NoBase)?;
    let energy = demonstration.energy_j.ok_or(DemoError::NoEnergy)?;
    let (figures, footfalls_demo) = if biped {
        let figures = walk::write(&description, &fitted.out, &replayed.states, request.force)?;
        (figures, None)
    } else if quadruped {
        let (from, to) = fitted.fit.window;
        let window: Vec<(f64, RobotState)> = states
            .into_iter()
            .filter(|(t, _)| (from..=to).contains(t))
            .collect();
        let mut meter = GaitMeter::default();
        for (_, s) in &window {
            meter.add(s, 1.0 / description.control_rate_hz());
        }
        // The figures want a state every PLOT_EVERY_S, as the replay keeps them.
        let every = (PLOT_EVERY_S * description.control_rate_hz())
            .round()
            .max(1.0) as usize;
        let plotted: Vec<(f64, RobotState)> = window.iter().step_by(every).copied().collect();
        let mut figures = replayed.plots.clone();
        figures.extend(demonstration_plots(
            &description,
            &plotted,
            &figures_dir.join("demonstration"),
            request.force,
        )?);
        (figures, Some(meter.footfalls(description.feet())))
    } else {
        (Vec::new(), None)
    };
    Ok(Demo {
        v_demo: demonstration.v_m_s(),
        cot_demo: cost_of_transport(energy, description.mass_kg(), demonstration.distance_m),
        footfalls_demo,
        recorded,
        fitted,
        replayed,
        figures,
    })
}
