//! `telerun serve`'s hub as a state machine: it owns the loop (whose virtual devices follow
//! the page's pointers through lock-free targets), writes the live rerun stream and
//! recordings, runs fits, replays and studies, and answers the clients.
//!
//! Transport-free: [`Hub::handle`] takes a request and [`Hub::poll`] the passing of time (the
//! loop's samples, finished jobs, the `state` due at [`STATE_HZ`]); both return the messages
//! to send and to whom ([`Outgoing`]). The server's async edge (`telerun::server`) delivers
//! them; tests drive the hub directly.
//!
//! Deterministic when asked: its time is a [`HubClock`] and its jobs go to a [`JobRunner`],
//! both given to [`Hub::new`]. `serve` gives the wall clock (the loop ticks in real time on
//! its own thread) and [`Threads`]; a test gives [`HubClock::mock`], under which each `poll`
//! runs exactly the loop's ticks due by the mock time, and [`Inline`], under which a job is
//! done when its request returns. Nothing in such a test sleeps or waits for a deadline.
//!
//! Its rooms: [`clock`] (the time), [`jobs`] (what runs them), [`store`] (the files in
//! `DIR/recordings/`, `DIR/trajectories/` and `DIR/studies/`), [`state`] (the page's `state`
//! as a function of a sample).

pub mod clock;
pub mod jobs;
pub mod state;
pub mod store;

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use nalgebra::Vector3;

pub use self::clock::{HubClock, MockTime};
use self::jobs::JobDone;
pub use self::jobs::{Inline, JobKind, JobRunner, Threads};
pub use self::state::HandleView;
use self::state::{loop_status, project, wire_strips, LiveMetrics, Status};
use self::store::{file_name, stem, Store};
use super::fit::{fit_recording, FitRequest};
use super::record::{free_path, metadata, new_recording_path};
use super::replay::{cpg_preset, replay, replay_cpg, ReplayRequest};
use super::study::{run_study, NewStudy, StudyPlan, JOBS, TRIALS};
use super::teleop::{LoopSpec, Running, StartError, Started, QUEUE};
use super::{describe, ClockKind, DeviceSpec, OperatorSpec};
use crate::config::quadruped::DriveMode;
use crate::config::{DeviceDescription, LoadError, RobotDescription, Setting};
use crate::device::operator::WebTarget;
use crate::kinematics::Vec2;
use crate::record::outputs::{OutputError, Outputs};
use crate::record::rerun_stream::RerunTarget;
use crate::robot::figure::Figure;
use crate::robot::sim::rotate;
use crate::server::protocol::{
    ClientMessage, DeviceInfo, Fitted, Ghost, Hello, MappingInfo, RecordingStatus, ReplyDetail,
    ServerMessage, StudyProgress, PROTOCOL, STATE_HZ,
};
use crate::teleop::clock::StepGate;
use crate::teleop::sample::{Sample, SampleQueue};

/// What the hub serves.
#[derive(Debug, Clone)]
pub struct HubConfig {
    /// The robot to start with (a name or a description path).
    pub robot: String,
    /// One device per leg (`virtual`: the page's pointer).
    pub devices: Vec<DeviceSpec>,
    /// The device model (the robot's default when `None`).
    pub device_model: Option<String>,
    /// The loop rate (the robot's control rate when `None`), Hz.
    pub rate: Option<f64>,
    /// A live rerun stream of the loop.
    pub rerun: RerunTarget,
    /// Also write each recording live as MCAP (`.mcap` beside its CSV).
    pub mcap: bool,
    /// The folder of `recordings/`, `trajectories/` and `studies/`.
    pub dir: PathBuf,
    /// Called on the loop thread as each loop (the first, and after a reset or a switch)
    /// starts to tick.
    pub announce: fn(Started),
}

/// Who gets a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recipient {
    /// One client.
    Client(u64),
    /// Every client.
    Everyone,
}

/// A message and its recipient.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    /// Who.
    pub to: Recipient,
    /// What.
    pub message: ServerMessage,
}

/// What a client did.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// It connected.
    Connect(u64),
    /// It left.
    Disconnect(u64),
    /// It sent a well-formed message.
    Message(u64, ClientMessage),
}

/// Why the hub could not start, or a request was refused.
#[derive(Debug, thiserror::Error)]
pub enum HubError {
    /// The request is not allowed now (control, a job running, nothing to fit).
    #[error("{0}")]
    Refused(String),
    /// A description could not be loaded.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The loop could not start.
    #[error(transparent)]
    Start(#[from] StartError),
    /// The rerun stream or a recording could not be opened or finished.
    #[error("the recording or the rerun stream")]
    Output(#[from] OutputError),
    /// A folder could not be made or a file copied.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// A worker thread could not be started.
    #[error("starting a worker thread: {0}")]
    Worker(std::io::Error),
}

fn refused(message: impl Into<String>) -> HubError {
    HubError::Refused(message.into())
}

/// The loop the hub runs now.
struct LiveLoop {
    running: Running,
    targets: Vec<Arc<WebTarget>>,
    /// Under a mock clock: how the hub steps it.
    stepping: Option<Stepping>,
}

/// A loop on a [`StepGate`], stepped by the mock time since it started. Dropping it stops the
/// loop and opens the gate, so that nothing waits for a tick that no `poll` will grant.
struct Stepping {
    gate: Arc<StepGate>,
    stop: Arc<AtomicBool>,
    /// The mock time at the start.
    since: Duration,
    period_ns: u128,
    /// Ticks finished.
    done: u64,
}

impl Stepping {
    /// Ticks due at `now`: one at the end of each period since the start, as on the wall clock.
    fn due(&self, now: Duration) -> u64 {
        u64::try_from(now.saturating_sub(self.since).as_nanos() / self.period_ns)
            .unwrap_or(u64::MAX)
    }
}

impl Drop for Stepping {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.gate.open();
    }
}

/// How many ticks a stepped loop runs before the hub drains its queue: half the queue, so
/// that a long advance of the mock time drops no sample.
const STEP_CHUNK: u64 = QUEUE as u64 / 2;

/// A recording in progress.
struct Recording {
    outputs: Outputs,
    file: String,
}

/// The hub.
pub struct Hub {
    config: HubConfig,
    clock: HubClock,
    runner: Box<dyn JobRunner>,
    store: Store,
    description: RobotDescription,
    /// The changes the page makes to the robot's file (the quadruped's one-device drive), in
    /// the recordings' sidecars too.
    settings: Vec<Setting>,
    /// How the page draws its handles (its drags undo it).
    view: HandleView,
    model: DeviceDescription,
    figure: Figure,
    live_loop: Option<LiveLoop>,
    loop_error: Option<String>,
    clients: BTreeSet<u64>,
    controller: Option<u64>,
    live_out: Option<Outputs>,
    recording: Option<Recording>,
    busy: Option<JobKind>,
    jobs: (mpsc::Sender<JobDone>, mpsc::Receiver<JobDone>),
    /// Set on shutdown: a running study ends after its running episodes.
    jobs_stop: Arc<AtomicBool>,
    latest: Option<Sample>,
    metrics: LiveMetrics,
    /// The newest study's progress or result, for pages that connect later.
    study: Option<serde_json::Value>,
    study_progress: (mpsc::Sender<StudyProgress>, mpsc::Receiver<StudyProgress>),
    next_state: Option<Duration>,
}

impl Hub {
    /// Loads the robot and device, opens the live rerun stream and starts the loop, on `clock`
    /// (the wall clock in `serve`, a mock in tests); `runner` runs its jobs.
    pub fn new(
        config: HubConfig,
        clock: HubClock,
        runner: Box<dyn JobRunner>,
    ) -> Result<Self, HubError> {
        let (description, settings, view, model) = load(&config, &config.robot)?;
        let live_out = Outputs::open(&description, None, &config.rerun, false)?;
        let mut hub = Self {
            clock,
            runner,
            store: Store::new(config.dir.clone()),
            figure: Figure::new(&description),
            description,
            settings,
            view,
            model,
            config,
            live_loop: None,
            loop_error: None,
            clients: BTreeSet::new(),
            controller: None,
            live_out: Some(live_out),
            recording: None,
            busy: None,
            jobs: mpsc::channel(),
            jobs_stop: Arc::new(AtomicBool::new(false)),
            latest: None,
            metrics: LiveMetrics::default(),
            study: None,
            study_progress: mpsc::channel(),
            next_state: None,
        };
        hub.start_loop()?;
        Ok(hub)
    }

    /// The loop rate, Hz.
    pub fn rate(&self) -> f64 {
        self.config
            .rate
            .unwrap_or(self.description.control_rate_hz())
    }

    /// A client's event; returns what to send.
    pub fn handle(&mut self, event: Event) -> Vec<Outgoing> {
        let mut out = Vec::new();
        match event {
            Event::Connect(client) => {
                self.clients.insert(client);
                out.push(to(client, self.hello(client)));
                out.push(to(client, self.lists()));
            }
            Event::Disconnect(client) => {
                self.clients.remove(&client);
                if self.controller == Some(client) {
                    out.push(self.release());
                }
            }
            Event::Message(client, message) => {
                let kind = message.kind();
                if let Err(e) = self.answer(client, message, &mut out) {
                    out.push(to(
                        client,
                        ServerMessage::Error {
                            re: Some(kind),
                            message: describe(&e),
                        },
                    ));
                }
            }
        }
        out
    }

    /// Time passed: the loop's samples into the outputs (under a mock clock the loop first
    /// runs the ticks due by now), finished jobs and study progress as events, and `state`
    /// when it is due.
    pub fn poll(&mut self) -> Vec<Outgoing> {
        let mut out = Vec::new();
        let now = self.clock.now();
        self.step_loop(now, &mut out);
        if let Some(queue) = self
            .live_loop
            .as_ref()
            .map(|l| Arc::clone(&l.running.queue))
        {
            self.drain(&queue, &mut out);
        }
        self.idle(&mut out);
        if self
            .live_loop
            .as_ref()
            .is_some_and(|l| l.running.thread.is_finished())
        {
            self.loop_ended(&mut out);
        }
        self.progress(&mut out);
        while let Ok(done) = self.jobs.1.try_recv() {
            self.job_done(done, &mut out);
        }
        let period = Duration::from_secs_f64(1.0 / STATE_HZ);
        let due = *self.next_state.get_or_insert(now);
        if now >= due {
            if let Some(state) = self.state() {
                out.push(everyone(state));
            }
            let next = due + period;
            self.next_state = Some(if next < now { now + period } else { next });
        }
        out
    }

    /// How long until the next `state` is due (none: at once).
    pub fn until_state(&self) -> Duration {
        self.next_state
            .map_or(Duration::ZERO, |due| due.saturating_sub(self.clock.now()))
    }

    /// Under a mock clock: the loop runs the ticks due at `now`, its queue drained into the
    /// outputs every [`STEP_CHUNK`] ticks.
    fn step_loop(&mut self, now: Duration, out: &mut Vec<Outgoing>) {
        loop {
            let Some(l) = self.live_loop.as_mut() else {
                return;
            };
            let Some(stepping) = l.stepping.as_mut() else {
                return;
            };
            let due = stepping.due(now);
            if stepping.done >= due {
                return;
            }
            let next = due.min(stepping.done + STEP_CHUNK);
            let done = stepping.gate.run_to(next);
            stepping.done = done;
            let queue = Arc::clone(&l.running.queue);
            self.drain(&queue, out);
            // A loop that ended finishes no more ticks; `poll` reports its end.
            if done < next {
                return;
            }
        }
    }

    /// Stops the jobs, the loop and the recording, and closes the live stream.
    pub fn shutdown(mut self) -> Result<Vec<Outgoing>, HubError> {
        let mut out = Vec::new();
        self.jobs_stop.store(true, Ordering::Relaxed);
        self.stop_loop(&mut out);
        self.finish_recording(&mut out);
        if let Some(live) = self.live_out.take() {
            live.finish()?;
        }
        Ok(out)
    }

    fn start_loop(&mut self) -> Result<(), HubError> {
        let targets: Vec<Arc<WebTarget>> = (0..self.description.devices())
            .map(|_| WebTarget::new())
            .collect();
        let devices = if self.config.devices.is_empty() {
            vec![DeviceSpec::Virtual; self.description.devices()]
        } else {
            self.config.devices.clone()
        };
        let steps = self.clock.is_mock().then(StepGate::new);
        let spec = LoopSpec {
            devices,
            operator: OperatorSpec::Web,
            web: targets.clone(),
            steps: steps.clone(),
            rate: self.rate(),
            ..LoopSpec::simulated(
                self.description.clone(),
                self.model.clone(),
                ClockKind::Wall,
            )
        };
        let since = self.clock.now();
        let stop = Arc::clone(&spec.stop);
        let period_ns = (1e9 / spec.rate).round() as u128;
        let running = spec.start(self.config.announce)?;
        let stepping = steps.map(|gate| Stepping {
            gate,
            stop,
            since,
            period_ns,
            done: 0,
        });
        self.live_loop = Some(LiveLoop {
            running,
            targets,
            stepping,
        });
        self.loop_error = None;
        self.latest = None;
        self.metrics = LiveMetrics::default();
        Ok(())
    }

    fn stop_loop(&mut self, out: &mut Vec<Outgoing>) {
        if let Some(l) = self.live_loop.take() {
            l.running.stop.store(true, Ordering::Relaxed);
            // A stepped loop waits for its next tick: let it go.
            drop(l.stepping);
            let queue = Arc::clone(&l.running.queue);
            let outcome = l.running.thread.join();
            self.drain(&queue, out);
            if let Ok(Err(e)) = outcome {
                self.loop_error = Some(describe(&e));
            }
        }
    }

    fn drain(&mut self, queue: &SampleQueue, out: &mut Vec<Outgoing>) {
        while let Some(sample) = queue.pop() {
            let mut failed = None;
            if let Some(live) = self.live_out.as_mut() {
                if let Err(e) = live.write(&sample) {
                    failed = Some(format!("the live rerun stream stopped: {e}"));
                    self.live_out = None;
                }
            }
            if let Some(rec) = self.recording.as_mut() {
                if let Err(e) = rec.outputs.write(&sample) {
                    failed = Some(format!("recording {} stopped: {e}", rec.file));
                    self.recording = None;
                }
            }
            if let Some(message) = failed {
                out.push(everyone(ServerMessage::Error { re: None, message }));
            }
            self.latest = Some(sample);
        }
    }

    fn idle(&mut self, out: &mut Vec<Outgoing>) {
        if let Some(rec) = self.recording.as_mut() {
            if let Err(e) = rec.outputs.idle() {
                let message = format!("recording {} stopped: {e}", rec.file);
                self.recording = None;
                out.push(everyone(ServerMessage::Error { re: None, message }));
            }
        }
    }

    fn loop_ended(&mut self, out: &mut Vec<Outgoing>) {
        let Some(l) = self.live_loop.take() else {
            return;
        };
        let queue = Arc::clone(&l.running.queue);
        let message = match l.running.thread.join() {
            Ok(Ok(outcome)) => outcome
                .error
                .map_or_else(|| "the loop ended".to_string(), |e| describe(&e)),
            Ok(Err(e)) => describe(&e),
            Err(_) => "the loop thread panicked".to_string(),
        };
        self.drain(&queue, out);
        self.finish_recording(out);
        let message = format!("{message}; send reset to restart");
        out.push(everyone(ServerMessage::Error {
            re: None,
            message: message.clone(),
        }));
        self.loop_error = Some(message);
    }

    fn hello(&self, client: u64) -> ServerMessage {
        let view = &self.view;
        ServerMessage::Hello(Box::new(Hello {
            protocol: PROTOCOL,
            client,
            robot: self.description.name().to_string(),
            kind: match self.figure {
                Figure::Hopper { .. } => "hopper",
                Figure::Biped { .. } => "biped",
                Figure::Quadruped { .. } => "quadruped",
            },
            rate_hz: self.rate(),
            legs: self.description.devices(),
            mapping: MappingInfo {
                k_s: [view.k_s[0], view.k_s[1]],
                x0: [view.x0[0], view.x0[1]],
                r_min: view.r_min,
                r_max: view.r_max,
            },
            device: DeviceInfo {
                name: self.model.name.clone(),
                workspace_min: self.model.workspace_min_m,
                workspace_max: self.model.workspace_max_m,
                rated_force_n: self.model.rated_force_n,
            },
            controller: self.controller,
        }))
    }

    /// Virtual device `device`'s target, for the client in control.
    fn target(&self, client: u64, device: usize) -> Result<&Arc<WebTarget>, HubError> {
        if self.controller != Some(client) {
            return Err(refused("take control before moving the device"));
        }
        let l = self
            .live_loop
            .as_ref()
            .ok_or_else(|| refused("the loop is not running"))?;
        l.targets.get(device).ok_or_else(|| {
            refused(format!(
                "device {device}: the {} has {}",
                self.description.name(),
                l.targets.len()
            ))
        })
    }

    fn state(&mut self) -> Option<ServerMessage> {
        let s = self.latest?;
        self.metrics.mark(&s);
        let l = self.live_loop.as_ref();
        let status = Status {
            targets: l.map_or_else(Vec::new, |l| l.targets.iter().map(|t| t.get()).collect()),
            motion: self.metrics.values(self.description.mass_kg()),
            recording: self.recording_status(),
            loop_: loop_status(
                l.map(|l| &*l.running.live),
                l.map_or(0, |l| l.running.queue.dropped()),
                self.loop_error.clone(),
            ),
            controller: self.controller,
            busy: self.busy.map(JobKind::as_str),
            study: self.study.clone(),
        };
        Some(ServerMessage::State(Box::new(project(
            &self.figure,
            &self.view,
            &s,
            status,
        ))))
    }

    fn recording_status(&self) -> RecordingStatus {
        match &self.recording {
            Some(r) => RecordingStatus {
                active: true,
                file: Some(r.file.clone()),
                rows: r.outputs.rows(),
            },
            None => RecordingStatus {
                active: false,
                file: None,
                rows: 0,
            },
        }
    }

    /// Whether `client` may change what the robot does: it holds control, or nobody does.
    fn may_act(&self, client: u64) -> Result<(), HubError> {
        match self.controller {
            Some(holder) if holder != client => Err(refused(format!(
                "client {holder} holds control; watch, or wait until it releases it"
            ))),
            _ => Ok(()),
        }
    }

    fn release(&mut self) -> Outgoing {
        self.controller = None;
        // Nobody holds the handle: it returns to the device's zero (the nominal stance).
        if let Some(l) = &self.live_loop {
            l.targets.iter().for_each(|t| t.set(Vector3::zeros()));
        }
        everyone(ServerMessage::Control { controller: None })
    }

    fn answer(
        &mut self,
        client: u64,
        message: ClientMessage,
        out: &mut Vec<Outgoing>,
    ) -> Result<(), HubError> {
        let reply =
            |re: &'static str, detail: ReplyDetail| to(client, ServerMessage::Reply { re, detail });
        let started = |job: JobKind| reply(job.as_str(), ReplyDetail::Started { started: true });
        match message {
            ClientMessage::Target { device, pos } => {
                self.target(client, device)?.set(Vector3::from(pos));
            }
            ClientMessage::Drag { device, delta } => {
                let target = self.target(client, device)?;
                // The view shows Ω through the base's pitch (`handle_w`): undo it, then K_S.
                let gamma = self.latest.map_or(0.0, |s| s.robot.base.gamma);
                let step = self.view.unscale_step(rotate(Vec2::from(delta), -gamma));
                let moved = target.get() + Vector3::new(step[0], 0.0, step[1]);
                target.set(self.model.clamp(moved));
            }
            ClientMessage::TakeControl {} => {
                self.may_act(client)?;
                self.controller = Some(client);
                out.push(everyone(ServerMessage::Control {
                    controller: Some(client),
                }));
                out.push(reply(
                    "take_control",
                    ReplyDetail::Controller { controller: client },
                ));
            }
            ClientMessage::ReleaseControl {} => {
                if self.controller == Some(client) {
                    out.push(self.release());
                }
                out.push(reply("release_control", ReplyDetail::Done {}));
            }
            ClientMessage::Reset {} => {
                self.may_act(client)?;
                self.finish_recording(out);
                self.stop_loop(out);
                self.start_loop()?;
                out.push(reply("reset", ReplyDetail::Done {}));
            }
            ClientMessage::SwitchRobot { robot } => {
                self.may_act(client)?;
                self.switch_robot(&robot, out)?;
                let clients: Vec<u64> = self.clients.iter().copied().collect();
                for id in clients {
                    out.push(to(id, self.hello(id)));
                }
                out.push(reply(
                    "switch_robot",
                    ReplyDetail::Robot {
                        robot: self.description.name().to_string(),
                    },
                ));
            }
            ClientMessage::Record {} => {
                self.may_act(client)?;
                if self.recording.is_some() {
                    return Err(refused("already recording"));
                }
                let path = new_recording_path(&self.store.path("recordings"), &self.description);
                let meta = metadata(
                    &self.config.robot,
                    &self.settings,
                    &self.description,
                    self.config.device_model.as_deref(),
                    self.rate(),
                )?;
                let mut outputs = Outputs::open(
                    &self.description,
                    Some((&path, &meta)),
                    &RerunTarget::Off,
                    false,
                )?;
                if self.config.mcap {
                    outputs = outputs.with_mcap(&path.with_extension("mcap"), &meta, false)?;
                }
                let file = file_name(&path);
                self.recording = Some(Recording {
                    outputs,
                    file: file.clone(),
                });
                out.push(everyone(ServerMessage::Recording(RecordingStatus {
                    active: true,
                    file: Some(file.clone()),
                    rows: 0,
                })));
                out.push(reply("record", ReplyDetail::File { file }));
            }
            ClientMessage::Stop {} => {
                self.may_act(client)?;
                if self.recording.is_none() {
                    return Err(refused("not recording"));
                }
                self.finish_recording(out);
                out.push(reply("stop", ReplyDetail::Done {}));
            }
            ClientMessage::Fit { recording } => {
                self.may_act(client)?;
                self.free()?;
                let (name, source) = self.store.chosen(
                    "recordings",
                    "csv",
                    recording,
                    "no recording yet: record one first",
                )?;
                let dir = self.store.folder("trajectories")?;
                let trajectory = free_path(&dir, &stem(&name), "json", &[]);
                self.spawn_job(client, JobKind::Fit, move || {
                    let fitted = fit_recording(&FitRequest {
                        out: Some(trajectory),
                        ..FitRequest::new(source)
                    })
                    .map_err(|e| describe(&e))?;
                    let f = &fitted.fit;
                    Ok(ServerMessage::Fitted(Fitted {
                        recording: name,
                        trajectory: file_name(&fitted.out),
                        omega0: f.omega0,
                        phases: f.phases.clone(),
                        channels: f.channels.iter().map(|c| c.name.clone()).collect(),
                        window: [f.window.0, f.window.1],
                        periods: f.periods,
                        rmse_mean: f.channels.iter().map(|c| c.rmse_mean).collect(),
                        rmse_raw: f.channels.iter().map(|c| c.rmse_raw).collect(),
                    }))
                })?;
                out.push(started(JobKind::Fit));
            }
            ClientMessage::Replay { trajectory, theta } => {
                self.may_act(client)?;
                self.free()?;
                // A CPG preset is played as it is named; a trajectory comes from the store.
                let preset = trajectory
                    .as_deref()
                    .and_then(|t| cpg_preset(std::path::Path::new(t)))
                    .map(str::to_string);
                let (name, path) = match (&preset, trajectory) {
                    (Some(_), Some(t)) => (t.clone(), PathBuf::from(t)),
                    (_, trajectory) => self.store.chosen_trajectory(trajectory)?,
                };
                // On the robot the page drives, drawn for the page's ghost.
                let request = ReplayRequest {
                    theta: theta.into_iter().collect(),
                    robot: self.config.robot.clone(),
                    set: self.settings.clone(),
                    keep_every_s: Some(GHOST_DT_S),
                    ..ReplayRequest::new(path)
                };
                let figure = self.figure;
                self.spawn_job(client, JobKind::Replay, move || {
                    let (metrics, states) = match preset {
                        Some(preset) => {
                            let report = replay_cpg(&request, &preset).map_err(|e| describe(&e))?;
                            let metrics = serde_json::to_value(&report);
                            (metrics, report.states)
                        }
                        None => {
                            let report = replay(&request).map_err(|e| describe(&e))?;
                            (serde_json::to_value(&report), report.states)
                        }
                    };
                    let frames = states
                        .iter()
                        .map(|(_, state)| wire_strips(&figure, state))
                        .collect();
                    Ok(ServerMessage::Replayed {
                        trajectory: name,
                        metrics: metrics.map_err(|e| e.to_string())?,
                        ghost: Ghost {
                            dt_s: GHOST_DT_S,
                            frames,
                        },
                    })
                })?;
                out.push(started(JobKind::Replay));
            }
            ClientMessage::Optimize { trajectory, trials } => {
                self.may_act(client)?;
                self.free()?;
                self.optimize(client, trajectory, trials.unwrap_or(TRIALS))?;
                out.push(started(JobKind::Optimize));
            }
            ClientMessage::List {} => out.push(to(client, self.lists())),
        }
        Ok(())
    }

    fn switch_robot(&mut self, robot: &str, out: &mut Vec<Outgoing>) -> Result<(), HubError> {
        let (description, settings, view, model) = load(&self.config, robot)?;
        self.finish_recording(out);
        self.stop_loop(out);
        let previous = std::mem::replace(&mut self.config.robot, robot.to_string());
        let old = (
            std::mem::replace(&mut self.description, description),
            std::mem::replace(&mut self.settings, settings),
            std::mem::replace(&mut self.view, view),
            std::mem::replace(&mut self.model, model),
        );
        self.figure = Figure::new(&self.description);
        if let Err(e) = self.start_loop() {
            self.config.robot = previous;
            (self.description, self.settings, self.view, self.model) = old;
            self.figure = Figure::new(&self.description);
            self.start_loop()?;
            return Err(e);
        }
        if let Some(live) = self.live_out.take() {
            live.finish()?;
            self.live_out = Some(Outputs::open(
                &self.description,
                None,
                &self.config.rerun,
                true,
            )?);
        }
        Ok(())
    }

    fn optimize(
        &mut self,
        client: u64,
        trajectory: Option<String>,
        trials: usize,
    ) -> Result<(), HubError> {
        let (name, path) = self.store.chosen_trajectory(trajectory)?;
        let stem = stem(&name);
        let studies = self.store.folder("studies")?;
        let out = free_path(&studies, &stem, "", &[]);
        let best = free_path(
            &self.store.path("trajectories"),
            &format!("{stem}-best"),
            "json",
            &[],
        );
        let progress = self.study_progress.0.clone();
        let stop = Arc::clone(&self.jobs_stop);
        let robot = self.config.robot.clone();
        self.study = serde_json::to_value(ServerMessage::Optimizing(StudyProgress {
            trajectory: name.clone(),
            trial: 0,
            total: trials,
            cost: None,
            best_cost: None,
            done: false,
        }))
        .ok();
        self.spawn_job(client, JobKind::Optimize, move || {
            let mut best_cost = f64::INFINITY;
            let plan = StudyPlan::New(NewStudy {
                trials,
                robot,
                ..NewStudy::new(path, Some(out.clone()))
            });
            let report = run_study(&plan, JOBS, &stop, &mut |t, _, total| {
                if let Some(c) = t.cost {
                    best_cost = best_cost.min(c);
                }
                let _ = progress.send(StudyProgress {
                    trajectory: name.clone(),
                    trial: t.number + 1,
                    total,
                    cost: Some(t.cost),
                    best_cost: Some(best_cost.is_finite().then_some(best_cost)),
                    done: false,
                });
            })
            .map_err(|e| describe(&e))?;
            std::fs::copy(out.join("best.json"), &best)
                .map_err(|e| format!("copying the best trajectory to {}: {e}", best.display()))?;
            Ok(ServerMessage::Optimized {
                trajectory: name,
                best: file_name(&best),
                report: serde_json::to_value(&report).map_err(|e| e.to_string())?,
                done: true,
            })
        })
    }

    /// Refuses a job while another runs.
    fn free(&self) -> Result<(), HubError> {
        match self.busy {
            Some(busy) => Err(refused(format!(
                "a {} is running; wait for it",
                busy.as_str()
            ))),
            None => Ok(()),
        }
    }

    fn spawn_job(
        &mut self,
        client: u64,
        kind: JobKind,
        job: impl FnOnce() -> Result<ServerMessage, String> + Send + 'static,
    ) -> Result<(), HubError> {
        let done = self.jobs.0.clone();
        // Busy before it runs: an inline job's result must find it so.
        self.busy = Some(kind);
        let ran = self.runner.run(
            kind,
            Box::new(move || {
                // The hub holds the receiver as long as it can take the result.
                let _ = done.send(JobDone {
                    client,
                    kind,
                    result: job(),
                });
            }),
        );
        ran.map_err(|e| {
            self.busy = None;
            HubError::Worker(e)
        })
    }

    /// A study's progress from its worker, to everyone, kept for later pages.
    fn progress(&mut self, out: &mut Vec<Outgoing>) {
        while let Ok(progress) = self.study_progress.1.try_recv() {
            let message = ServerMessage::Optimizing(progress);
            self.study = serde_json::to_value(&message).ok();
            out.push(everyone(message));
        }
    }

    fn job_done(&mut self, done: JobDone, out: &mut Vec<Outgoing>) {
        self.busy = None;
        // The study's last progress may still wait in its channel: pass it on first, so that
        // it cannot come after (and overwrite) the result.
        self.progress(out);
        match done.result {
            Ok(message) => {
                if done.kind == JobKind::Optimize {
                    self.study = serde_json::to_value(&message).ok();
                }
                out.push(everyone(message));
                if done.kind != JobKind::Replay {
                    out.push(everyone(self.lists()));
                }
            }
            Err(message) => {
                if done.kind == JobKind::Optimize {
                    self.study = None;
                }
                out.push(to(
                    done.client,
                    ServerMessage::Error {
                        re: Some(done.kind.as_str()),
                        message,
                    },
                ));
            }
        }
    }

    fn finish_recording(&mut self, out: &mut Vec<Outgoing>) {
        if let Some(rec) = self.recording.take() {
            let file = rec.file.clone();
            match rec.outputs.finish() {
                Ok(written) => out.push(everyone(ServerMessage::Recording(RecordingStatus {
                    active: false,
                    file: Some(file),
                    rows: written.map_or(0, |w| w.rows),
                }))),
                Err(e) => out.push(everyone(ServerMessage::Error {
                    re: Some("stop"),
                    message: format!("recording {file}: {e}"),
                })),
            }
            out.push(everyone(self.lists()));
        }
    }

    fn lists(&self) -> ServerMessage {
        self.store.lists()
    }
}

fn to(client: u64, message: ServerMessage) -> Outgoing {
    Outgoing {
        to: Recipient::Client(client),
        message,
    }
}

fn everyone(message: ServerMessage) -> Outgoing {
    Outgoing {
        to: Recipient::Everyone,
        message,
    }
}

/// The robot `robot` as the page drives it, the changes that takes to its file, how the page
/// draws its handles, and the device model `config` names for it. The page has one pointer per
/// device; the quadruped gets one: its one-device drive.
fn load(
    config: &HubConfig,
    robot: &str,
) -> Result<
    (
        RobotDescription,
        Vec<Setting>,
        HandleView,
        DeviceDescription,
    ),
    HubError,
> {
    let mut description = RobotDescription::load(robot)?;
    let mut settings = Vec::new();
    let view = match &mut description {
        RobotDescription::Hopper(d) => HandleView::leg(&d.leg_mapping()),
        RobotDescription::Biped(d) => HandleView::leg(&d.leg_mapping()),
        RobotDescription::Quadruped(d) => {
            d.mapping.drive = DriveMode::Cpg;
            settings.push(Setting {
                key: "mapping.drive".into(),
                value: toml::Value::String("cpg".into()),
            });
            HandleView::steer(d)
        }
    };
    let model = DeviceDescription::load(
        config
            .device_model
            .as_deref()
            .unwrap_or(description.default_device()),
    )?;
    Ok((description, settings, view, model))
}

/// How often the page's ghost shows the replayed robot, s of the episode (25 frames a second).
const GHOST_DT_S: f64 = 0.04;
