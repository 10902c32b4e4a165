//! Recordings: where they go and what their sidecar says (the one way `record`, `serve` and
//! `replay --record` name and describe one), and a demonstration recorded headless
//! ([`record`]).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use super::replay::{write_gait_plots, ReplayError, PLOT_EVERY_S};
use super::spec::{ClockKind, OperatorSpec};
use super::teleop::{DrainError, LoopSpec, StartError, Started};
use crate::config::quadruped::DriveMode;
use crate::config::{device, locate, robot, LoadError, RobotDescription, Setting};
use crate::feedback::{ForceLimit, MarginFeedback};
use crate::record::outputs::{OutputError, Outputs};
use crate::record::rerun_stream::RerunTarget;
use crate::recording::{utc_now, Metadata};
use crate::robot::{RobotError, RobotState};
use crate::teleop::sample::Sample;
use crate::teleop::stats::LoopReport;

/// A demonstration to record: the operator drives the virtual device(s) of a simulated robot.
#[derive(Debug, Clone)]
pub struct RecordRequest {
    /// The robot: a name in robots/ or a path.
    pub robot: String,
    /// What moves the virtual device(s).
    pub operator: OperatorSpec,
    /// Length (loop time), s.
    pub seconds: f64,
    /// `Sim` (as fast as it computes) or `Wall` (real time).
    pub clock: ClockKind,
    /// The device model; the robot's default when `None`.
    pub device_model: Option<String>,
    /// The CSV file; a new one in `dir` when `None`.
    pub out: Option<PathBuf>,
    /// Where a new recording goes when `out` is `None`.
    pub dir: PathBuf,
    /// Overwrite existing files.
    pub force: bool,
    /// A live rerun stream besides the recording's own .rrd.
    pub rerun: RerunTarget,
    /// Also write the recording live as MCAP (`.mcap` beside the CSV).
    pub mcap: bool,
    /// Set to end the recording early (what was recorded is kept).
    pub stop: Arc<AtomicBool>,
    /// Changes to the robot's file (`--set`); the sidecar keeps the changed text.
    pub settings: Vec<Setting>,
    /// Where to draw the demonstration's figures ([`demonstration_plots`]), if anywhere.
    pub plots: Option<PathBuf>,
}

impl RecordRequest {
    /// `seconds` of `robot` driven by its scripted operator on the sim clock, into
    /// `recordings/`.
    pub fn scripted(robot: &str, seconds: f64) -> Self {
        Self {
            robot: robot.into(),
            operator: OperatorSpec::Script,
            seconds,
            clock: ClockKind::Sim,
            device_model: None,
            out: None,
            dir: PathBuf::from("recordings"),
            force: false,
            rerun: RerunTarget::Off,
            mcap: false,
            stop: Arc::new(AtomicBool::new(false)),
            settings: Vec::new(),
            plots: None,
        }
    }
}

/// What a recording run wrote.
#[derive(Debug)]
pub struct Recorded {
    /// The CSV file (its sidecar `.json` and `.rrd` beside it).
    pub path: PathBuf,
    /// Rows written.
    pub rows: u64,
    /// The loop's statistics.
    pub report: LoopReport,
    /// The figures drawn ([`RecordRequest::plots`]).
    pub plots: Vec<PathBuf>,
}

/// Why a demonstration could not be recorded.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The demonstration's figures could not be drawn.
    #[error(transparent)]
    Plots(#[from] ReplayError),
    /// The length is not a positive number of seconds.
    #[error("recording length {0} s: must be positive")]
    Seconds(f64),
    /// The device clock ticks on a real device's poses; a recording drives virtual ones.
    #[error("a recording runs on the sim or the wall clock, not the device clock")]
    DeviceClock,
    /// A description file could not be loaded.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The loop could not start.
    #[error(transparent)]
    Start(#[from] StartError),
    /// The recording or the rerun stream could not be opened or written.
    #[error("the recording or the rerun stream")]
    Output(#[source] OutputError),
    /// The loop thread panicked.
    #[error("the loop thread panicked")]
    Panicked,
    /// The robot failed and ended the loop (what was recorded up to then is kept).
    #[error("the loop stopped")]
    Robot(#[source] RobotError),
}

impl From<DrainError<OutputError>> for RecordingError {
    fn from(e: DrainError<OutputError>) -> Self {
        match e {
            DrainError::Sink(e) => Self::Output(e),
            DrainError::Panicked => Self::Panicked,
            DrainError::Start(e) => Self::Start(e),
        }
    }
}

/// Records the demonstration `request` describes: every sample to the CSV, its sidecar and
/// `.rrd`, and to the live stream if any. On the sim clock the sample queue holds the whole
/// run, so that nothing drops however slow the writer.
/// `announce` is called as the loop starts.
pub fn record(
    request: &RecordRequest,
    announce: impl FnOnce(Started) + Send + 'static,
) -> Result<Recorded, RecordingError> {
    record_observed(request, announce, |_| {})
}

/// [`record`], handing every sample written to `observe` too (the demo measures the
/// demonstration's footfalls from them).
pub fn record_observed(
    request: &RecordRequest,
    announce: impl FnOnce(Started) + Send + 'static,
    mut observe: impl FnMut(&Sample),
) -> Result<Recorded, RecordingError> {
    let mut plotted: Vec<(f64, RobotState)> = Vec::new();
    let mut next_plotted = 0.0;
    if !(request.seconds.is_finite() && request.seconds > 0.0) {
        return Err(RecordingError::Seconds(request.seconds));
    }
    if request.clock == ClockKind::Device {
        return Err(RecordingError::DeviceClock);
    }
    let mut spec = LoopSpec::load(
        &request.robot,
        &request.settings,
        request.device_model.as_deref(),
        request.clock,
    )?;
    spec.operator = request.operator.clone();
    spec.duration = Some(request.seconds);
    spec.stop = Arc::clone(&request.stop);
    if request.clock == ClockKind::Sim {
        spec.queue = ((request.seconds * spec.rate) as usize).saturating_add(16);
    }
    let metadata = metadata(
        &request.robot,
        &request.settings,
        &spec.robot,
        request.device_model.as_deref(),
        spec.rate,
    )?;
    let path = match &request.out {
        Some(path) => path.clone(),
        None => new_recording_path(&request.dir, &spec.robot),
    };
    let mut outputs = Outputs::open(
        &spec.robot,
        Some((&path, &metadata)),
        &request.rerun,
        request.force,
    )
    .and_then(|o| match request.mcap {
        true => o.with_mcap(&path.with_extension("mcap"), &metadata, request.force),
        false => Ok(o),
    })
    .map_err(RecordingError::Output)?;
    let spec_robot = spec.robot.clone();
    let outcome = spec.start(announce)?.drain(|samples| {
        for sample in samples {
            observe(&sample);
            if request.plots.is_some() && sample.t >= next_plotted {
                plotted.push((sample.t, sample.robot));
                next_plotted += PLOT_EVERY_S;
            }
            outputs.write(&sample)?;
        }
        outputs.idle()
    })?;
    let written = outputs.finish().map_err(RecordingError::Output)?;
    if let Some(e) = outcome.error {
        return Err(RecordingError::Robot(e));
    }
    let plots = match &request.plots {
        Some(dir) => demonstration_plots(&spec_robot, &plotted, dir, request.force)?,
        None => Vec::new(),
    };
    Ok(Recorded {
        rows: written.map_or(0, |w| w.rows),
        path,
        report: outcome.report,
        plots,
    })
}

/// The sidecar of a new recording of `robot` (as named on the command line, loaded as
/// `description`) with the device model `model` (the robot's default when `None`) at `rate`.
pub fn metadata(
    robot: &str,
    settings: &[Setting],
    description: &RobotDescription,
    model: Option<&str>,
    rate: f64,
) -> Result<Metadata, LoadError> {
    let robot_source = locate("robot", "robots", robot::BUILTIN, robot)?.with(settings)?;
    let model = model.unwrap_or(description.default_device());
    let device_source = locate("device", "devices", device::BUILTIN, model)?;
    Ok(Metadata::new(
        description.name(),
        robot_source.into(),
        vec![device_source.into(); description.devices()],
        rate,
        description.shape(),
    ))
}

/// `dir/<UTC time>-<robot>.csv`, made unique by [`free_path`] (with its sidecar and .rrd).
pub fn new_recording_path(dir: &Path, robot: &RobotDescription) -> PathBuf {
    let stem = format!("{}-{}", utc_now().1, robot.name());
    free_path(dir, &stem, "csv", &["json", "rrd", "mcap"])
}

/// `dir/stem.ext`, or `stem-2.ext`, `stem-3.ext`, …: the first for which neither it nor a file
/// with one of the `companions` extensions exists (two files in one second never collide).
/// An empty `ext` names a folder, `dir/stem`, `dir/stem-2`, ….
pub fn free_path(dir: &Path, stem: &str, ext: &str, companions: &[&str]) -> PathBuf {
    let name = |stem: String| {
        if ext.is_empty() {
            dir.join(stem)
        } else {
            dir.join(format!("{stem}.{ext}"))
        }
    };
    let taken = |p: &PathBuf| p.exists() || companions.iter().any(|e| p.with_extension(e).exists());
    std::iter::once(name(stem.to_string()))
        .chain((2..).map(|n| name(format!("{stem}-{n}"))))
        .find(|p| !taken(p))
        .unwrap_or_else(|| name(stem.to_string()))
}

/// A quadruped's demonstration drawn into `dir` from its `states` (one every
/// [`PLOT_EVERY_S`]): the gait diagram and the top view ([`write_gait_plots`]), and with the
/// one-device drive `margin-push.svg`, the stability margin beside the handle's push
/// ([`margin_plot`]); the files written. Nothing for a planar robot.
pub fn demonstration_plots(
    description: &RobotDescription,
    states: &[(f64, RobotState)],
    dir: &Path,
    force: bool,
) -> Result<Vec<PathBuf>, ReplayError> {
    let RobotDescription::Quadruped(d) = description else {
        return Ok(Vec::new());
    };
    let mut figures = write_gait_plots(dir, states, force)?;
    if d.mapping.drive == DriveMode::Cpg {
        let path = dir.join("margin-push.svg");
        crate::overwrite::refuse(&path, force)?;
        let svg = margin_plot(&d.margin_feedback(), states);
        std::fs::write(&path, svg).map_err(|error| ReplayError::Plots {
            path: path.clone(),
            error,
        })?;
        figures.push(path);
    }
    Ok(figures)
}

/// How long the margin figure shows, s: a few strides, readable.
const MARGIN_PLOT_S: f64 = 4.0;

/// The one-device drive's feedback over the first [`MARGIN_PLOT_S`] of `states`: the ZMP's
/// stability margin (cm) and the handle's push along its gradient (N,
/// [`MarginFeedback::push`] at a rated force the law never reaches), with the reference
/// below which it pushes.
fn margin_plot(law: &MarginFeedback, states: &[(f64, RobotState)]) -> String {
    use crate::plot::{chart, Line};
    let t0 = states.first().map_or(0.0, |(t, _)| *t);
    let shown = states.iter().take_while(|(t, _)| *t - t0 <= MARGIN_PLOT_S);
    let limit = ForceLimit { rated: f64::MAX };
    let (mut margin, mut push) = (Vec::new(), Vec::new());
    for (t, s) in shown {
        let m = s.spatial.margin;
        if m.is_finite() {
            margin.push((*t, 100.0 * m));
            let [x, y] = law.push(&s.margin_signals(), limit);
            push.push((*t, x.hypot(y)));
        }
    }
    let reference = [
        (t0, 100.0 * law.margin_ref_m),
        (t0 + MARGIN_PLOT_S, 100.0 * law.margin_ref_m),
    ];
    chart(
        "One device steering the trot: the stability margin and the handle's push",
        "t, s",
        "margin, cm; push, N",
        &[
            Line {
                name: "margin, cm",
                points: &margin,
                colour: "#1f77b4",
                dashed: false,
            },
            Line {
                name: "reference",
                points: &reference,
                colour: "#1f77b4",
                dashed: true,
            },
            Line {
                name: "push, N",
                points: &push,
                colour: "#d62728",
                dashed: false,
            },
        ],
        None,
        false,
    )
}
