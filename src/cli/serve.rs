//! `telerun serve`: the web page as a virtual haptic device, the robot live, and the controls
//! (record, fit, replay, optimise) behind one page.
//!
//! Threads: the loop (wall clock, its own OS thread, its virtual devices following the page's
//! pointer through lock-free targets); the hub (`telerun::app::hub`, driven by a plain thread
//! here) that owns the loop, drains its samples into the live rerun stream and the recording,
//! answers the clients' requests and broadcasts `state` at 60 Hz; a worker thread per fit,
//! replay or study; and tokio (`telerun::server`) for HTTP and the WebSocket. The loop never
//! waits on any of them. Files go to `DIR/recordings/`, `DIR/trajectories/` and
//! `DIR/studies/`: `--dir`, by default the platform's data directory for telerun
//! (`$XDG_DATA_HOME/telerun`, usually `~/.local/share/telerun`), never the working directory,
//! so that a server started in a checkout does not fill it.
//!
//! Readiness: once it listens, serve prints `telerun: serving http://ADDR/` on stdout (tests
//! and scripts wait for that line).

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use anyhow::Context;
use telerun::app::hub::{Event, Hub, HubConfig, HubError, Outgoing, Recipient};
use telerun::app::DeviceSpec;
use telerun::record::rerun_stream::RerunTarget;
use telerun::server::{self as web, HubChannels, Options, Request};
use tokio::sync::{broadcast, mpsc as async_mpsc};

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
    /// Also write each recording live as MCAP (ROS 2 messages, zstd), `.mcap` beside its CSV.
    #[arg(long)]
    mcap: bool,
    /// Folder for recordings/, trajectories/ and studies/ (default: telerun's data directory,
    /// e.g. ~/.local/share/telerun).
    #[arg(long)]
    dir: Option<PathBuf>,
}

/// Runs `telerun serve`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let options = Options {
        bind: args.bind,
        token: args.token.clone(),
    };
    let dir = match &args.dir {
        Some(dir) => dir.clone(),
        None => directories::ProjectDirs::from("", "", "telerun")
            .context("no home directory for telerun's data: give --dir")?
            .data_dir()
            .to_path_buf(),
    };
    let stop = Arc::new(AtomicBool::new(false));
    super::run::stop_on_signals(&stop)?;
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
    let channels = HubChannels {
        requests: requests_tx,
        broadcast: broadcast_tx.clone(),
    };
    let hub = Hub::new(HubConfig {
        robot: args.robot.clone(),
        devices: args.devices.clone(),
        device_model: args.device_model.clone(),
        rate: args.rate,
        rerun: args.rerun.clone(),
        mcap: args.mcap,
        dir: dir.clone(),
        announce: super::run::announce,
    })
    .map_err(|e| match e {
        HubError::Start(e) => super::run::start_error(e),
        other => other.into(),
    })?;
    let hub_stop = Arc::clone(&stop);
    let hub_thread = std::thread::Builder::new()
        .name("telerun-hub".into())
        .spawn(move || drive(hub, &requests_rx, &broadcast_tx, &hub_stop))
        .context("starting the hub thread")?;
    let query = args
        .token
        .as_ref()
        .map(|t| format!("?token={t}"))
        .unwrap_or_default();
    println!("telerun: serving http://{addr}/{query}");
    eprintln!("telerun: files in {}", dir.display());
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    let shutdown_stop = Arc::clone(&stop);
    let shutdown = async move {
        while !shutdown_stop.load(Ordering::Relaxed) {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    };
    let served = runtime.block_on(web::serve(listener, &options, channels, shutdown));
    stop.store(true, Ordering::Relaxed);
    let hub_result = hub_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the hub thread panicked"))?;
    served?;
    hub_result
}

/// The hub's thread: requests in, messages out to one client or all, `state` when due.
fn drive(
    mut hub: Hub,
    requests: &mpsc::Receiver<Request>,
    broadcast: &broadcast::Sender<Arc<str>>,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let mut clients: BTreeMap<u64, async_mpsc::UnboundedSender<String>> = BTreeMap::new();
    let send = |clients: &BTreeMap<u64, async_mpsc::UnboundedSender<String>>,
                out: Vec<Outgoing>| {
        for o in out {
            let frame = o.message.frame();
            match o.to {
                // No subscriber is not an error: nobody is watching.
                Recipient::Everyone => {
                    let _ = broadcast.send(Arc::from(frame));
                }
                Recipient::Client(id) => {
                    if let Some(tx) = clients.get(&id) {
                        let _ = tx.send(frame);
                    }
                }
            }
        }
    };
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let wait = hub
            .next_state()
            .map_or(Duration::ZERO, |due| due.saturating_duration_since(now))
            .min(Duration::from_millis(2));
        let mut events = Vec::new();
        match requests.recv_timeout(wait) {
            Ok(request) => events.push(request),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        events.extend(requests.try_iter());
        for request in events {
            let event = match request {
                Request::Connect { client, out } => {
                    clients.insert(client, out);
                    Event::Connect(client)
                }
                Request::Disconnect { client } => {
                    clients.remove(&client);
                    Event::Disconnect(client)
                }
                Request::Message { client, message } => Event::Message(client, message),
            };
            send(&clients, hub.handle(event));
        }
        send(&clients, hub.poll(Instant::now()));
    }
    send(&clients, hub.shutdown()?);
    Ok(())
}
