//! `telerun serve`: the web page as a virtual haptic device, the robot live, and the controls
//! (record, fit, replay) behind one page.
//!
//! Threads: the loop (wall clock, its own OS thread, as in `telerun run`, its virtual devices
//! following the page's pointer through lock-free targets); the hub (this file, a plain thread)
//! that owns the loop, drains its samples into the live rerun stream and the recording, answers
//! the clients' requests and broadcasts `state` at 60 Hz; a worker thread per fit or replay;
//! and tokio (`telerun::server`) for HTTP and the WebSocket. The loop never waits on any of
//! them. Files go to `DIR/recordings/`, `DIR/trajectories/` and `DIR/studies/` (`--dir`,
//! default `.`).
//!
//! Readiness: once it listens, serve prints `telerun: serving http://ADDR/` on stdout (tests
//! and scripts wait for that line).

use std::collections::{BTreeMap, VecDeque};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use nalgebra::Vector3;
use serde_json::{json, Value};
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::device::operator::WebTarget;
use telerun::record::outputs::Outputs;
use telerun::record::rerun_stream::RerunTarget;
use telerun::robot::figure::Figure;
use telerun::robot::sim::rotate;
use telerun::server::protocol::{self, ClientMessage, LIVE_WINDOW_S, PROTOCOL, STATE_HZ};
use telerun::server::{self as web, Hub, Options, Request};
use telerun::teleop::sample::{Sample, SampleQueue};
use telerun::teleop::stats::LiveStats;
use tokio::sync::{broadcast, mpsc as async_mpsc};

use super::record::{free_path, metadata, new_recording_path};
use telerun::app::fit::{fit_recording, FitRequest};
use telerun::app::replay::{replay, ReplayRequest};
use telerun::app::study::{run_study, NewStudy, StudyPlan, JOBS};
use telerun::app::teleop::{LoopSpec, Running};
use telerun::app::{ClockKind, DeviceSpec, OperatorSpec};

use super::run::Args as RunArgs;

/// Arguments of `telerun serve`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The robot to start with: hopper, biped or a description path.
    #[arg(long, default_value = "hopper")]
    robot: String,
    /// A device: `virtual` (the page's pointer) or `shm:NAME` (a real device's bridge).
    /// Repeat it for the biped; one `virtual` per leg when not given.
    #[arg(long = "device")]
    devices: Vec<DeviceSpec>,
    /// The device model (omega3, falcon, virtual or a path); the robot's default when not given.
    #[arg(long)]
    device_model: Option<String>,
    /// Where to listen. Anything but loopback needs --token.
    #[arg(long, default_value = "127.0.0.1:8080")]
    bind: SocketAddr,
    /// A token the WebSocket handshake must carry (`/ws?token=…`; the printed URL has it).
    #[arg(long)]
    token: Option<String>,
    /// Loop rate, Hz (the robot's control rate when not given).
    #[arg(long)]
    rate: Option<f64>,
    /// Live rerun stream: `spawn`, `connect[=HOST:PORT]`, `save=PATH` or `off`.
    #[arg(long, default_value = "off")]
    rerun: RerunTarget,
    /// Folder for recordings/ and trajectories/.
    #[arg(long, default_value = ".")]
    dir: PathBuf,
}

/// Runs `telerun serve`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let options = Options {
        bind: args.bind,
        token: args.token.clone(),
    };
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing signal handlers")?;
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    // Bind first: a port in use fails before the loop starts.
    let listener = runtime.block_on(web::bind(&options))?;
    let addr = listener.local_addr().context("the listening address")?;
    let (requests_tx, requests_rx) = mpsc::channel();
    let (broadcast_tx, _) = broadcast::channel(64);
    let hub = Hub {
        requests: requests_tx,
        broadcast: broadcast_tx.clone(),
    };
    let mut state = HubState::new(args.clone(), broadcast_tx)?;
    let hub_stop = Arc::clone(&stop);
    let hub_thread = std::thread::Builder::new()
        .name("telerun-hub".into())
        .spawn(move || state.run(&requests_rx, &hub_stop))
        .context("starting the hub thread")?;
    let query = args
        .token
        .as_ref()
        .map(|t| format!("?token={t}"))
        .unwrap_or_default();
    println!("telerun: serving http://{addr}/{query}");
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    let shutdown_stop = Arc::clone(&stop);
    let shutdown = async move {
        while !shutdown_stop.load(Ordering::Relaxed) {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    };
    let served = runtime.block_on(web::serve(listener, &options, hub, shutdown));
    stop.store(true, Ordering::Relaxed);
    let hub_result = hub_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the hub thread panicked"))?;
    served?;
    hub_result
}

/// The loop the hub runs now.
struct LiveLoop {
    running: Running,
    stop: Arc<AtomicBool>,
    live: Arc<LiveStats>,
    targets: Vec<Arc<WebTarget>>,
}

/// A recording in progress.
struct Recording {
    outputs: Outputs,
    file: String,
}

/// A finished fit or replay, from its worker.
struct JobDone {
    client: u64,
    kind: &'static str,
    result: anyhow::Result<Value>,
}

/// Live v and CoT over the last [`LIVE_WINDOW_S`].
#[derive(Default)]
struct LiveMetrics {
    /// (t, base x, the robot's eq. 3.11 energy).
    window: VecDeque<(f64, f64, f64)>,
}

impl LiveMetrics {
    fn mark(&mut self, s: &Sample) {
        self.window
            .push_back((s.t, s.robot.base.position[0], s.robot.energy));
        while self
            .window
            .front()
            .is_some_and(|(t, _, _)| s.t - t > LIVE_WINDOW_S)
        {
            self.window.pop_front();
        }
    }

    /// (v, CoT by eq. 2.1 when the robot moved at least 1 cm).
    fn values(&self, mass_kg: f64) -> (f64, Option<f64>) {
        match (self.window.front(), self.window.back()) {
            (Some(a), Some(b)) if b.0 > a.0 => {
                let distance = b.1 - a.1;
                let cot = (distance.abs() >= 0.01)
                    .then(|| telerun::replay::cost_of_transport(b.2 - a.2, mass_kg, distance));
                (distance / (b.0 - a.0), cot)
            }
            _ => (0.0, None),
        }
    }
}

struct HubState {
    args: Args,
    robot: String,
    description: RobotDescription,
    model: DeviceDescription,
    figure: Figure,
    live_loop: Option<LiveLoop>,
    loop_error: Option<String>,
    clients: BTreeMap<u64, async_mpsc::UnboundedSender<String>>,
    controller: Option<u64>,
    broadcast: broadcast::Sender<Arc<str>>,
    live_out: Option<Outputs>,
    recording: Option<Recording>,
    busy: Option<&'static str>,
    jobs: (mpsc::Sender<JobDone>, mpsc::Receiver<JobDone>),
    /// Set when serve stops: a running study ends after its running episodes.
    jobs_stop: Arc<AtomicBool>,
    latest: Option<Sample>,
    metrics: LiveMetrics,
    /// Progress of the newest study, from its worker; kept for pages that connect later.
    study: Option<Value>,
    study_progress: (mpsc::Sender<Value>, mpsc::Receiver<Value>),
}

impl HubState {
    fn new(args: Args, broadcast: broadcast::Sender<Arc<str>>) -> anyhow::Result<Self> {
        let description = RobotDescription::load(&args.robot)?;
        let model = DeviceDescription::load(
            args.device_model
                .as_deref()
                .unwrap_or(description.default_device()),
        )?;
        let live_out = Outputs::open(&description, None, &args.rerun, false)?;
        let mut hub = Self {
            robot: args.robot.clone(),
            figure: Figure::new(&description),
            description,
            model,
            args,
            live_loop: None,
            loop_error: None,
            clients: BTreeMap::new(),
            controller: None,
            broadcast,
            live_out: Some(live_out),
            recording: None,
            busy: None,
            jobs: mpsc::channel(),
            jobs_stop: Arc::new(AtomicBool::new(false)),
            latest: None,
            metrics: LiveMetrics::default(),
            study: None,
            study_progress: mpsc::channel(),
        };
        hub.start_loop()?;
        Ok(hub)
    }

    fn run_args(&self) -> RunArgs {
        RunArgs {
            devices: self.args.devices.clone(),
            device_model: self.args.device_model.clone(),
            rate: self.args.rate,
            ..RunArgs::simulated(&self.robot, OperatorSpec::Web, ClockKind::Wall, None)
        }
    }

    /// The loop rate: `--rate`, or the robot's control rate.
    fn rate(&self) -> f64 {
        self.args.rate.unwrap_or(self.description.control_rate_hz())
    }

    fn start_loop(&mut self) -> anyhow::Result<()> {
        let targets: Vec<Arc<WebTarget>> = (0..self.description.legs())
            .map(|_| WebTarget::new())
            .collect();
        let spec = LoopSpec {
            web: targets.clone(),
            ..self.run_args().spec()?
        };
        let running = super::run::start(spec)?;
        let (stop, live) = (Arc::clone(&running.stop), Arc::clone(&running.live));
        self.live_loop = Some(LiveLoop {
            running,
            stop,
            live,
            targets,
        });
        self.loop_error = None;
        self.latest = None;
        self.metrics = LiveMetrics::default();
        Ok(())
    }

    fn stop_loop(&mut self) {
        if let Some(l) = self.live_loop.take() {
            l.stop.store(true, Ordering::Relaxed);
            let queue = Arc::clone(&l.running.queue);
            let outcome = l.running.thread.join();
            self.drain(&queue);
            if let Ok(Err(e)) = outcome {
                self.loop_error = Some(format!("{e:#}"));
            }
        }
    }

    fn run(&mut self, requests: &mpsc::Receiver<Request>, stop: &AtomicBool) -> anyhow::Result<()> {
        let period = Duration::from_secs_f64(1.0 / STATE_HZ);
        let mut next_state = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            let wait = next_state
                .saturating_duration_since(Instant::now())
                .min(Duration::from_millis(2));
            match requests.recv_timeout(wait) {
                Ok(request) => self.handle(request),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            while let Ok(request) = requests.try_recv() {
                self.handle(request);
            }
            if let Some(queue) = self
                .live_loop
                .as_ref()
                .map(|l| Arc::clone(&l.running.queue))
            {
                self.drain(&queue);
            }
            self.idle();
            if self
                .live_loop
                .as_ref()
                .is_some_and(|l| l.running.thread.is_finished())
            {
                self.loop_ended();
            }
            while let Ok(progress) = self.study_progress.1.try_recv() {
                self.broadcast(progress.to_string());
                self.study = Some(progress);
            }
            while let Ok(done) = self.jobs.1.try_recv() {
                self.job_done(done);
            }
            let now = Instant::now();
            if now >= next_state {
                self.send_state();
                next_state += period;
                if next_state < now {
                    next_state = now + period;
                }
            }
        }
        self.jobs_stop.store(true, Ordering::Relaxed);
        self.stop_loop();
        self.finish_recording();
        if let Some(out) = self.live_out.take() {
            out.finish()?;
        }
        Ok(())
    }

    fn drain(&mut self, queue: &SampleQueue) {
        while let Some(sample) = queue.pop() {
            let mut failed = None;
            if let Some(out) = self.live_out.as_mut() {
                if let Err(e) = out.write(&sample) {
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
                self.broadcast(protocol::error(None, &message));
            }
            self.latest = Some(sample);
        }
    }

    fn idle(&mut self) {
        if let Some(rec) = self.recording.as_mut() {
            if let Err(e) = rec.outputs.idle() {
                let message = format!("recording {} stopped: {e}", rec.file);
                self.recording = None;
                self.broadcast(protocol::error(None, &message));
            }
        }
    }

    fn loop_ended(&mut self) {
        let Some(l) = self.live_loop.take() else {
            return;
        };
        let queue = Arc::clone(&l.running.queue);
        let message = match l.running.thread.join() {
            Ok(Ok(outcome)) => outcome
                .error
                .map_or_else(|| "the loop ended".to_string(), |e| e.to_string()),
            Ok(Err(e)) => format!("{e:#}"),
            Err(_) => "the loop thread panicked".to_string(),
        };
        self.drain(&queue);
        self.finish_recording();
        let message = format!("{message}; send reset to restart");
        self.broadcast(protocol::error(None, &message));
        self.loop_error = Some(message);
    }

    fn broadcast(&self, frame: String) {
        // No subscriber is not an error: nobody is watching.
        let _ = self.broadcast.send(Arc::from(frame));
    }

    fn reply(&self, client: u64, frame: String) {
        if let Some(out) = self.clients.get(&client) {
            let _ = out.send(frame);
        }
    }

    fn hello(&self, client: u64) -> String {
        let mapping = self.description.leg_mapping();
        json!({
            "type": "hello",
            "protocol": PROTOCOL,
            "client": client,
            "robot": self.description.name(),
            "kind": match self.figure { Figure::Hopper { .. } => "hopper", Figure::Biped { .. } => "biped" },
            "rate_hz": self.rate(),
            "legs": self.description.legs(),
            "mapping": {
                "k_s": [mapping.k_s[0], mapping.k_s[1]],
                "x0": [mapping.x0[0], mapping.x0[1]],
                "r_min": mapping.workspace.r_min,
                "r_max": mapping.workspace.r_max,
            },
            "device": {
                "name": self.model.name,
                "workspace_min": self.model.workspace_min_m,
                "workspace_max": self.model.workspace_max_m,
                "rated_force_n": self.model.rated_force_n,
            },
            "controller": self.controller,
        })
        .to_string()
    }

    fn send_state(&mut self) {
        let Some(s) = self.latest else {
            return;
        };
        self.metrics.mark(&s);
        let (v, cot) = self.metrics.values(self.description.mass_kg());
        let r = &s.robot;
        let drawing = self.figure.draw(r);
        let strips: Vec<Vec<[f64; 2]>> = drawing
            .strips()
            .iter()
            .map(|strip| strip.points().iter().map(|p| [p[0], p[1]]).collect())
            .collect();
        let targets = self
            .live_loop
            .as_ref()
            .map(|l| l.targets.clone())
            .unwrap_or_default();
        let devices: Vec<Value> = (0..s.devices)
            .map(|i| {
                let d = &s.device[i];
                let target = targets.get(i).map_or(Vector3::zeros(), |t| t.get());
                let x_sat = r.base.position + rotate(s.leg[i].x_sat, r.base.gamma);
                json!({
                    "pos": [d.position[0], d.position[1], d.position[2]],
                    "force": [d.force[0], d.force[1], d.force[2]],
                    "target": [target[0], target[1], target[2]],
                    "live": d.live,
                    "foot_target": [x_sat[0], x_sat[1]],
                })
            })
            .collect();
        let live = self.live_loop.as_ref().map(|l| Arc::clone(&l.live));
        let load = |f: fn(&LiveStats) -> u64| live.as_ref().map_or(0, |l| f(l));
        let state = json!({
            "type": "state",
            "t": s.t,
            "tick_ns": s.woke_ns,
            "base": [r.base.position[0], r.base.position[1], r.base.gamma],
            "feet": (0..r.feet).map(|i| [r.foot[i].in_world[0], r.foot[i].in_world[1]]).collect::<Vec<_>>(),
            "contacts": (0..r.feet).map(|i| r.foot[i].contact).collect::<Vec<_>>(),
            "devices": devices,
            "strips": strips,
            "q_da": &s.q_da[..r.joints],
            "q_a": &r.q_a[..r.joints],
            "tau_j": &r.tau_j[..r.joints],
            "v": v,
            "cot": cot,
            "recording": self.recording_status(),
            "loop": {
                "ticks": load(|l| l.ticks.load(Ordering::Relaxed)),
                "overruns": load(|l| l.overruns.load(Ordering::Relaxed)),
                "stale": load(|l| l.stale.load(Ordering::Relaxed)),
                "rejected": load(|l| l.rejected.load(Ordering::Relaxed)),
                "dropped": self.live_loop.as_ref().map_or(0, |l| l.running.queue.dropped()),
                "period_us": load(|l| l.last_period_ns.load(Ordering::Relaxed)) as f64 / 1e3,
                "compute_us": load(|l| l.last_compute_ns.load(Ordering::Relaxed)) as f64 / 1e3,
                "error": self.loop_error,
            },
            "controller": self.controller,
            "busy": self.busy,
            "study": self.study,
        });
        self.broadcast(state.to_string());
    }

    fn recording_status(&self) -> Value {
        match &self.recording {
            Some(r) => json!({"active": true, "file": r.file, "rows": r.outputs.rows()}),
            None => json!({"active": false, "file": null, "rows": 0}),
        }
    }

    fn handle(&mut self, request: Request) {
        match request {
            Request::Connect { client, out } => {
                self.clients.insert(client, out);
                self.reply(client, self.hello(client));
                let lists = self.lists();
                self.reply(client, lists);
            }
            Request::Disconnect { client } => {
                self.clients.remove(&client);
                if self.controller == Some(client) {
                    self.release();
                }
            }
            Request::Message { client, message } => {
                let kind = message.kind();
                match self.answer(client, message) {
                    Ok(Some(reply)) => self.reply(client, reply),
                    Ok(None) => {}
                    Err(e) => self.reply(client, protocol::error(Some(kind), &format!("{e:#}"))),
                }
            }
        }
    }

    /// Whether `client` may change what the robot does: it holds control, or nobody does.
    fn may_act(&self, client: u64) -> anyhow::Result<()> {
        match self.controller {
            Some(holder) if holder != client => {
                bail!("client {holder} holds control; watch, or wait until it releases it")
            }
            _ => Ok(()),
        }
    }

    fn release(&mut self) {
        self.controller = None;
        // Nobody holds the handle: it returns to the device's zero (the nominal stance).
        if let Some(l) = &self.live_loop {
            l.targets.iter().for_each(|t| t.set(Vector3::zeros()));
        }
        self.broadcast(json!({"type": "control", "controller": null}).to_string());
    }

    fn answer(&mut self, client: u64, message: ClientMessage) -> anyhow::Result<Option<String>> {
        let ok = |re: &str, extra: Value| {
            let mut reply = json!({"type": "reply", "re": re});
            if let (Some(r), Value::Object(extra)) = (reply.as_object_mut(), extra) {
                r.extend(extra);
            }
            Some(reply.to_string())
        };
        match message {
            ClientMessage::Target { device, pos } => {
                if self.controller != Some(client) {
                    bail!("take control before moving the device");
                }
                let l = self.live_loop.as_ref().context("the loop is not running")?;
                let target = l.targets.get(device).with_context(|| {
                    format!(
                        "device {device}: the {} has {}",
                        self.description.name(),
                        l.targets.len()
                    )
                })?;
                target.set(Vector3::from(pos));
                Ok(None)
            }
            ClientMessage::TakeControl {} => {
                self.may_act(client)?;
                self.controller = Some(client);
                self.broadcast(json!({"type": "control", "controller": client}).to_string());
                Ok(ok("take_control", json!({"controller": client})))
            }
            ClientMessage::ReleaseControl {} => {
                if self.controller == Some(client) {
                    self.release();
                }
                Ok(ok("release_control", json!({})))
            }
            ClientMessage::Reset {} => {
                self.may_act(client)?;
                self.finish_recording();
                self.stop_loop();
                self.start_loop()?;
                Ok(ok("reset", json!({})))
            }
            ClientMessage::SwitchRobot { robot } => {
                self.may_act(client)?;
                let description = RobotDescription::load(&robot)?;
                let model = DeviceDescription::load(
                    self.args
                        .device_model
                        .as_deref()
                        .unwrap_or(description.default_device()),
                )?;
                self.finish_recording();
                self.stop_loop();
                let previous = std::mem::replace(&mut self.robot, robot);
                let old = (
                    std::mem::replace(&mut self.description, description),
                    std::mem::replace(&mut self.model, model),
                );
                self.figure = Figure::new(&self.description);
                if let Err(e) = self.start_loop() {
                    self.robot = previous;
                    (self.description, self.model) = old;
                    self.figure = Figure::new(&self.description);
                    self.start_loop()?;
                    return Err(e);
                }
                self.live_out = match self.live_out.take() {
                    Some(out) => {
                        out.finish()?;
                        Some(Outputs::open(
                            &self.description,
                            None,
                            &self.args.rerun,
                            true,
                        )?)
                    }
                    None => None,
                };
                for &id in self.clients.keys() {
                    self.reply(id, self.hello(id));
                }
                Ok(ok(
                    "switch_robot",
                    json!({"robot": self.description.name()}),
                ))
            }
            ClientMessage::Record {} => {
                self.may_act(client)?;
                if self.recording.is_some() {
                    bail!("already recording");
                }
                let dir = self.args.dir.join("recordings");
                let path = new_recording_path(&dir, &self.description);
                let rate = self.rate();
                let meta = metadata(
                    &self.robot,
                    &self.description,
                    self.args.device_model.as_deref(),
                    rate,
                )?;
                let outputs = Outputs::open(
                    &self.description,
                    Some((&path, &meta)),
                    &RerunTarget::Off,
                    false,
                )?;
                let file = file_name(&path);
                self.recording = Some(Recording { outputs, file });
                self.broadcast(json!({"type": "recording", "active": true, "file": file_name(&path), "rows": 0}).to_string());
                Ok(ok("record", json!({"file": file_name(&path)})))
            }
            ClientMessage::Stop {} => {
                self.may_act(client)?;
                if self.recording.is_none() {
                    bail!("not recording");
                }
                self.finish_recording();
                Ok(ok("stop", json!({})))
            }
            ClientMessage::Fit { recording } => {
                self.may_act(client)?;
                let (name, source) = self.chosen(
                    "recordings",
                    "csv",
                    recording,
                    "no recording yet: record one first",
                )?;
                let out_dir = self.args.dir.join("trajectories");
                std::fs::create_dir_all(&out_dir)
                    .with_context(|| format!("creating {}", out_dir.display()))?;
                let stem = stem(&name);
                let out = free_path(&out_dir, &stem, "json", &[]);
                self.spawn_job(client, "fit", move || {
                    let fitted = fit_recording(&FitRequest {
                        out: Some(out),
                        ..FitRequest::new(source)
                    })?;
                    let f = &fitted.fit;
                    Ok(json!({
                        "recording": name,
                        "trajectory": file_name(&fitted.out),
                        "omega0": f.omega0,
                        "phi0": f.phi0,
                        "window": [f.window.0, f.window.1],
                        "periods": f.periods,
                        "rmse_mean": f.channels.iter().map(|c| c.rmse_mean).collect::<Vec<_>>(),
                        "rmse_raw": f.channels.iter().map(|c| c.rmse_raw).collect::<Vec<_>>(),
                    }))
                })?;
                Ok(ok("fit", json!({"started": true})))
            }
            ClientMessage::Replay { trajectory, theta } => {
                self.may_act(client)?;
                let (name, path) = self.chosen_trajectory(trajectory)?;
                let theta: Vec<(String, f64)> =
                    theta.iter().map(|(k, v)| (k.clone(), *v)).collect();
                self.spawn_job(client, "replay", move || {
                    let report = replay(&ReplayRequest {
                        theta,
                        ..ReplayRequest::new(path)
                    })?;
                    Ok(json!({"trajectory": name, "metrics": serde_json::to_value(&report)?}))
                })?;
                Ok(ok("replay", json!({"started": true})))
            }
            ClientMessage::Optimize { trajectory, trials } => {
                self.may_act(client)?;
                let (name, path) = self.chosen_trajectory(trajectory)?;
                let stem = stem(&name);
                let studies = self.args.dir.join("studies");
                std::fs::create_dir_all(&studies)
                    .with_context(|| format!("creating {}", studies.display()))?;
                let out = free_path(&studies, &stem, "", &[]);
                let best = free_path(
                    &self.args.dir.join("trajectories"),
                    &format!("{stem}-best"),
                    "json",
                    &[],
                );
                let trials = trials.unwrap_or(50);
                let progress = self.study_progress.0.clone();
                let stop = Arc::clone(&self.jobs_stop);
                self.study = Some(
                    json!({"type": "optimizing", "trajectory": name, "trial": 0, "total": trials, "done": false}),
                );
                self.spawn_job(client, "optimize", move || {
                    let mut best_cost = f64::INFINITY;
                    let plan = StudyPlan::New(NewStudy {
                        trials,
                        ..NewStudy::new(path, Some(out.clone()))
                    });
                    let report = run_study(
                        &plan,
                        JOBS,
                        &stop,
                        &mut |t, _, total| {
                            if let Some(c) = t.cost {
                                best_cost = best_cost.min(c);
                            }
                            let _ = progress.send(json!({
                                "type": "optimizing",
                                "trajectory": name,
                                "trial": t.number + 1,
                                "total": total,
                                "cost": t.cost,
                                "best_cost": best_cost.is_finite().then_some(best_cost),
                                "done": false,
                            }));
                        },
                    )?;
                    std::fs::copy(out.join("best.json"), &best)
                        .with_context(|| format!("copying the best trajectory to {}", best.display()))?;
                    Ok(json!({"trajectory": name, "best": file_name(&best), "report": report, "done": true}))
                })?;
                Ok(ok("optimize", json!({"started": true})))
            }
            ClientMessage::List {} => Ok(Some(self.lists())),
        }
    }

    /// The file a request names in `DIR/folder` (checked to be a plain `*.ext` there), or the
    /// newest one; `missing` says what to do when there is none.
    fn chosen(
        &self,
        folder: &str,
        ext: &str,
        name: Option<String>,
        missing: &'static str,
    ) -> anyhow::Result<(String, PathBuf)> {
        let dir = self.args.dir.join(folder);
        let name = match name {
            Some(name) => name,
            None => newest(&dir, ext).context(missing)?,
        };
        let path = within(&dir, &name, ext)?;
        Ok((name, path))
    }

    /// The trajectory named, or the newest one.
    fn chosen_trajectory(&self, name: Option<String>) -> anyhow::Result<(String, PathBuf)> {
        self.chosen(
            "trajectories",
            "json",
            name,
            "no trajectory yet: fit a recording first",
        )
    }

    fn spawn_job(
        &mut self,
        client: u64,
        kind: &'static str,
        job: impl FnOnce() -> anyhow::Result<Value> + Send + 'static,
    ) -> anyhow::Result<()> {
        if let Some(busy) = self.busy {
            bail!("a {busy} is running; wait for it");
        }
        let done = self.jobs.0.clone();
        std::thread::Builder::new()
            .name(format!("telerun-{kind}"))
            .spawn(move || {
                let _ = done.send(JobDone {
                    client,
                    kind,
                    result: job(),
                });
            })
            .context("starting a worker thread")?;
        self.busy = Some(kind);
        Ok(())
    }

    fn job_done(&mut self, done: JobDone) {
        self.busy = None;
        // The study's last progress may still wait in its channel: pass it on first, so that
        // it cannot come after (and overwrite) the result.
        while let Ok(progress) = self.study_progress.1.try_recv() {
            self.broadcast(progress.to_string());
        }
        match done.result {
            Ok(Value::Object(mut body)) => {
                let event = match done.kind {
                    "fit" => "fitted",
                    "optimize" => "optimized",
                    _ => "replayed",
                };
                body.insert("type".into(), event.into());
                let body = Value::Object(body);
                self.broadcast(body.to_string());
                if done.kind == "optimize" {
                    self.study = Some(body);
                }
                if done.kind != "replay" {
                    self.broadcast(self.lists());
                }
            }
            Ok(other) => self.reply(
                done.client,
                protocol::error(Some(done.kind), &format!("unexpected result {other}")),
            ),
            Err(e) => {
                if done.kind == "optimize" {
                    self.study = None;
                }
                self.reply(
                    done.client,
                    protocol::error(Some(done.kind), &format!("{e:#}")),
                )
            }
        }
    }

    fn finish_recording(&mut self) {
        if let Some(rec) = self.recording.take() {
            let file = rec.file.clone();
            match rec.outputs.finish() {
                Ok(written) => {
                    let rows = written.map_or(0, |w| w.rows);
                    self.broadcast(
                        json!({"type": "recording", "active": false, "file": file, "rows": rows})
                            .to_string(),
                    );
                }
                Err(e) => self.broadcast(protocol::error(
                    Some("stop"),
                    &format!("recording {file}: {e}"),
                )),
            }
            self.broadcast(self.lists());
        }
    }

    fn lists(&self) -> String {
        let list = |folder: &str, ext: &str| {
            let mut files = listing(&self.args.dir.join(folder), ext);
            files.sort_by(|a, b| a.1.cmp(&b.1).then_with(|| a.0.cmp(&b.0)));
            files.into_iter().map(|(name, _)| name).collect::<Vec<_>>()
        };
        json!({
            "type": "lists",
            "recordings": list("recordings", "csv"),
            "trajectories": list("trajectories", "json"),
        })
        .to_string()
    }
}

/// A listed file's name without its extension (names are checked plain file names).
fn stem(name: &str) -> String {
    Path::new(name)
        .file_stem()
        .map_or_else(|| name.to_string(), |s| s.to_string_lossy().into_owned())
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// Files `*.ext` in `dir` with their modification times.
fn listing(dir: &Path, ext: &str) -> Vec<(String, std::time::SystemTime)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    entries
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == ext))
        .filter_map(|e| {
            let modified = e.metadata().and_then(|m| m.modified()).ok()?;
            Some((e.file_name().to_string_lossy().into_owned(), modified))
        })
        .collect()
}

/// The newest `*.ext` in `dir`, if any.
fn newest(dir: &Path, ext: &str) -> Option<String> {
    listing(dir, ext)
        .into_iter()
        .max_by(|a, b| a.1.cmp(&b.1).then_with(|| a.0.cmp(&b.0)))
        .map(|(name, _)| name)
}

/// `dir/name`, refusing names that are not a plain `*.ext` file name in `dir`.
fn within(dir: &Path, name: &str, ext: &str) -> anyhow::Result<PathBuf> {
    let plain = Path::new(name)
        .file_name()
        .is_some_and(|n| n == std::ffi::OsStr::new(name));
    if !plain || !name.ends_with(&format!(".{ext}")) {
        bail!("`{name}`: give a .{ext} file name from the list");
    }
    let path = dir.join(name);
    if !path.is_file() {
        bail!("`{name}`: no such file in {}", dir.display());
    }
    Ok(path)
}
