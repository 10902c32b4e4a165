//! `telerun bench`: speed figures as JSON on stdout.
//!
//! - `sim`: the real-time factor of each simulated robot at its control rate with all its
//!   substeps (rapier steps, motor controller), over `--seconds` of sim time (20 by default),
//!   repeated `--repeats` times; the median is the figure to quote. The hopper hops
//!   (`exercise::hop`), the biped sways (`exercise::sway`), so contacts open and close as in use.
//! - `loop`: the wall-clock loop with the simulated hopper and the scripted virtual device at
//!   1 kHz and 4 kHz for `--loop-seconds` (60 by default): tick period p50/p99/max, overruns.
//! - `round-trip`: device pose → force from a separate process over iceoryx2: `telerun
//!   device-sim` publishes poses at 1 kHz and busy-polls for the force answering each (by
//!   `pose_seq`), against the loop on the device clock and on the 1 kHz wall clock, each for
//!   `--round-trip-seconds` (20 by default). Then the same over Zenoh on the wall clock:
//!   `device-sim` → `relay` → the loop (`run --device zenoh:…`, a process of its own) and back,
//!   on loopback, and across two network namespaces joined by a veth pair when this process
//!   may make them (root; they are removed afterwards).
//! - `web`: `telerun serve` started as a separate process, one WebSocket client on the same
//!   machine for `--web-seconds` (20 by default): the rate of `state` messages, and their
//!   latency from the loop tick that made them (its CLOCK_MONOTONIC wake time, `tick_ns`) to
//!   their arrival at the client.
//! - `optimize`: `telerun optimize`'s default study (50 trials of 5 + 20 periods on 2 jobs) of
//!   the trajectory fitted to a 30 s scripted demonstration (as `telerun demo` makes it) of
//!   each robot, the hopper and the biped, with TPE and with CMA-ES, each `--repeats` times:
//!   the study's wall time (target ≤ 15 s for the hopper).
//! - `passivity`: the press of `telerun::app::press` (the hopper's foot pressed into the
//!   ground through a 100 ms round trip, 20 s, sim clock) without and with the passivity
//!   controllers: the observer's minimum, the energy the channel generated and the handle's
//!   swing, second by second; `--plots DIR` also writes them as SVG.
//! - `formats`: a `--format-seconds` (60 by default) scripted hopper demonstration at 1 kHz
//!   written as CSV (with its `.rrd`), live MCAP, exported MCAP and a LeRobot dataset, each
//!   `--repeats` times: wall time and size, and the size over the CSV's.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use anyhow::Context;
use serde::Serialize;
use telerun::app::bench::{
    format_figures, hopper_loop, loop_figures, optimize_figures, run_loop, sim_figures, web_states,
    FormatFigure, LoopFigure, OptimizeFigure, SimFigure, WebFigure,
};
use telerun::app::DeviceSpec;
use telerun::process::ChildGroup;

/// Arguments of `telerun bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sim time per run, s (at least 20 s for a figure worth quoting).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Runs per robot; the median is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Wall time of each loop-jitter run, s.
    #[arg(long, default_value_t = 60.0)]
    loop_seconds: f64,
    /// Wall time of each round-trip run, s.
    #[arg(long, default_value_t = 20.0)]
    round_trip_seconds: f64,
    /// Wall time of the web run, s.
    #[arg(long, default_value_t = 20.0)]
    web_seconds: f64,
    /// Loop time of the formats' recording, s.
    #[arg(long, default_value_t = 60.0)]
    format_seconds: f64,
    /// Where `passivity` writes its plots (SVG), if anywhere.
    #[arg(long)]
    plots: Option<std::path::PathBuf>,
    /// Which sections to run.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "sim,loop,round-trip,web,optimize,formats,passivity"
    )]
    sections: Vec<Section>,
}

/// A part of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Section {
    Sim,
    Loop,
    RoundTrip,
    Web,
    Optimize,
    Formats,
    Passivity,
}

#[derive(Debug, Serialize)]
struct RoundTripFigure {
    /// `shm`, `zenoh-loopback` or `zenoh-veth`.
    transport: &'static str,
    clock: &'static str,
    rate_hz: f64,
    seconds: f64,
    poses: u64,
    answered: u64,
    round_trip_us: serde_json::Value,
}

#[derive(Debug, Serialize, Default)]
struct Report {
    #[serde(skip_serializing_if = "Vec::is_empty")]
    sim: Vec<SimFigure>,
    #[serde(skip_serializing_if = "Vec::is_empty", rename = "loop")]
    loop_: Vec<LoopFigure>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    round_trip: Vec<RoundTripFigure>,
    #[serde(skip_serializing_if = "Option::is_none")]
    web: Option<WebFigure>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    optimize: Vec<OptimizeFigure>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    formats: Vec<FormatFigure>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    passivity: Vec<telerun::app::press::PressFigure>,
}

fn round_trip_figures(seconds: f64) -> anyhow::Result<Vec<RoundTripFigure>> {
    let exe = std::env::current_exe().context("locating telerun")?;
    let mut figures = Vec::new();
    for clock in ["device", "wall"] {
        let name = format!("bench-{}-{clock}", std::process::id());
        let mut emulator = ChildGroup::spawn(
            Command::new(&exe)
                .args(["device-sim", "--name", &name, "--rate", "1000"])
                .stdout(Stdio::piped()),
        )?;
        let mut lines = BufReader::new(
            emulator
                .child_mut()
                .stdout
                .take()
                .context("device-sim stdout")?,
        )
        .lines();
        match lines.next() {
            Some(Ok(line)) if line.starts_with("ready") => {}
            other => anyhow::bail!("device-sim did not start: {other:?}"),
        }
        let report = hopper_loop(
            clock.parse()?,
            1000.0,
            seconds,
            Some(DeviceSpec::Shm(name.clone())),
        )
        .map_err(anyhow::Error::from)
        .and_then(|spec| Ok(run_loop(spec)?));
        // SIGINT: it prints its report and exits.
        emulator.signal_leader(libc::SIGINT);
        let answer: serde_json::Value = match lines.next() {
            Some(Ok(line)) => serde_json::from_str(&line).context("device-sim's report")?,
            other => anyhow::bail!("device-sim gave no report: {other:?}"),
        };
        emulator.wait().context("waiting for device-sim")?;
        report?;
        figures.push(RoundTripFigure {
            transport: "shm",
            clock,
            rate_hz: 1000.0,
            seconds,
            poses: answer["poses"].as_u64().unwrap_or(0),
            answered: answer["answered"].as_u64().unwrap_or(0),
            round_trip_us: answer["round_trip_us"].clone(),
        });
    }
    // The network figures are best effort: one that fails is reported, the others stand.
    match zenoh_round_trip("zenoh-loopback", None, seconds) {
        Ok(figure) => figures.push(figure),
        Err(e) => eprintln!("bench: no zenoh-loopback figure ({e:#})"),
    }
    match Namespaces::new().and_then(|hosts| zenoh_round_trip("zenoh-veth", Some(&hosts), seconds))
    {
        Ok(figure) => figures.push(figure),
        Err(e) => eprintln!("bench: no zenoh-veth figure ({e:#})"),
    }
    Ok(figures)
}

/// Two network namespaces joined by a veth pair (10.202.0.1 and .2), deleted on drop.
struct Namespaces {
    robot: String,
    operator: String,
}

impl Namespaces {
    fn new() -> anyhow::Result<Self> {
        let id = std::process::id() % 100_000;
        let hosts = Self {
            robot: format!("trb-r{id}"),
            operator: format!("trb-o{id}"),
        };
        let (a, b) = (format!("trbr{id}"), format!("trbo{id}"));
        let ip = |args: &[&str]| -> anyhow::Result<()> {
            let out = Command::new("ip")
                .args(args)
                .output()
                .context("running ip")?;
            anyhow::ensure!(
                out.status.success(),
                "ip {}: {}",
                args.join(" "),
                String::from_utf8_lossy(&out.stderr).trim()
            );
            Ok(())
        };
        ip(&["netns", "add", &hosts.robot])?;
        ip(&["netns", "add", &hosts.operator])?;
        ip(&["link", "add", &a, "type", "veth", "peer", "name", &b])?;
        ip(&["link", "set", &a, "netns", &hosts.robot])?;
        ip(&["link", "set", &b, "netns", &hosts.operator])?;
        for (ns, link, addr) in [
            (&hosts.robot, &a, "10.202.0.1/24"),
            (&hosts.operator, &b, "10.202.0.2/24"),
        ] {
            ip(&["-n", ns, "addr", "add", addr, "dev", link])?;
            ip(&["-n", ns, "link", "set", link, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(hosts)
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for ns in [&self.robot, &self.operator] {
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

/// `telerun ARGS`, in namespace `ns` if given, with its stdout (and stderr if asked) piped;
/// stopped (SIGTERM, then killed) and reaped when dropped, however the bench leaves the scope.
fn telerun_in(ns: Option<&str>, args: &[&str], stderr: bool) -> anyhow::Result<ChildGroup> {
    let exe = std::env::current_exe().context("locating telerun")?;
    let mut command = match ns {
        Some(ns) => {
            let mut c = Command::new("ip");
            c.args(["netns", "exec", ns]).arg(&exe);
            c
        }
        None => Command::new(&exe),
    };
    command.args(args).stdout(Stdio::piped()).stderr(if stderr {
        Stdio::piped()
    } else {
        Stdio::null()
    });
    ChildGroup::spawn(&mut command).with_context(|| format!("starting telerun {}", args.join(" ")))
}

/// Waits for a line of `stream` that starts with `prefix`; returns the rest of the stream,
/// which the caller keeps open until the child ends (its last lines must not hit a closed
/// pipe).
fn wait_line<R: std::io::Read>(
    stream: R,
    prefix: &str,
) -> anyhow::Result<std::io::Lines<BufReader<R>>> {
    let mut lines = BufReader::new(stream).lines();
    while let Some(line) = lines.next() {
        if line
            .context("reading a child's output")?
            .starts_with(prefix)
        {
            return Ok(lines);
        }
    }
    anyhow::bail!("no line starting with `{prefix}`")
}

/// The pose → force round trip through the relay and the loop over Zenoh, on loopback or
/// across `hosts`.
fn zenoh_round_trip(
    transport: &'static str,
    hosts: Option<&Namespaces>,
    seconds: f64,
) -> anyhow::Result<RoundTripFigure> {
    let id = std::process::id();
    let (robot_ns, operator_ns) = match hosts {
        Some(h) => (Some(h.robot.as_str()), Some(h.operator.as_str())),
        None => (None, None),
    };
    // A port of its own on loopback, so that a telerun already listening is not in the way.
    let endpoint = match hosts {
        Some(_) => "tcp/10.202.0.1:7447".to_string(),
        None => format!("tcp/127.0.0.1:{}", 17_000 + id % 20_000),
    };
    let (device, remote) = (format!("bench-zd-{id}"), format!("bench-zn-{id}"));
    let zenoh_device = format!("zenoh:{remote}");
    let run_seconds = (seconds + 3.0).to_string();
    let mut run = telerun_in(
        robot_ns,
        &[
            "run",
            "--device",
            &zenoh_device,
            "--seconds",
            &run_seconds,
            "--json",
            "--listen",
            &endpoint,
        ],
        true,
    )?;
    let run_err = wait_line(
        run.child_mut().stderr.take().context("run stderr")?,
        "telerun: loop running",
    )?;
    let mut emulator = telerun_in(
        operator_ns,
        &[
            "device-sim",
            "--name",
            &device,
            "--rate",
            "1000",
            "--seconds",
            &(seconds + 1.0).to_string(),
        ],
        false,
    )?;
    let mut emulator_out = BufReader::new(
        emulator
            .child_mut()
            .stdout
            .take()
            .context("device-sim stdout")?,
    )
    .lines();
    match emulator_out.next() {
        Some(Ok(line)) if line.starts_with("ready") => {}
        other => anyhow::bail!("device-sim did not start: {other:?}"),
    }
    let mut relay = telerun_in(
        operator_ns,
        &[
            "relay",
            "--device",
            &device,
            "--as",
            &remote,
            "--connect",
            &endpoint,
        ],
        false,
    )?;
    let relay_out = wait_line(
        relay.child_mut().stdout.take().context("relay stdout")?,
        "ready",
    )?;
    let answer: serde_json::Value = match emulator_out.next() {
        Some(Ok(line)) => serde_json::from_str(&line).context("device-sim's report")?,
        other => anyhow::bail!("device-sim gave no report: {other:?}"),
    };
    // Stopped in this order: the relay, then the loop, then their pipes closed.
    drop((emulator, relay, run, run_err, relay_out));
    Ok(RoundTripFigure {
        transport,
        clock: "wall",
        rate_hz: 1000.0,
        seconds,
        poses: answer["poses"].as_u64().unwrap_or(0),
        answered: answer["answered"].as_u64().unwrap_or(0),
        round_trip_us: answer["round_trip_us"].clone(),
    })
}

fn web_figure(seconds: f64) -> anyhow::Result<WebFigure> {
    let exe = std::env::current_exe().context("locating telerun")?;
    let dir = std::env::temp_dir().join(format!("telerun-bench-web-{}", std::process::id()));
    let mut server = ChildGroup::spawn(
        Command::new(&exe)
            .args(["serve", "--bind", "127.0.0.1:0", "--dir"])
            .arg(&dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::null()),
    )?;
    let mut lines =
        BufReader::new(server.child_mut().stdout.take().context("serve stdout")?).lines();
    let url = match lines.next() {
        Some(Ok(line)) => line
            .strip_prefix("telerun: serving http://")
            .map(|rest| format!("ws://{}/ws", rest.trim_end_matches('/'))),
        _ => None,
    };
    let measured = match url {
        Some(url) => web_states(&url, seconds).map_err(anyhow::Error::from),
        None => Err(anyhow::anyhow!("telerun serve did not start")),
    };
    // SIGINT: it stops its loop and exits.
    server
        .stop(libc::SIGINT, std::time::Duration::from_secs(5))
        .context("stopping telerun serve")?;
    let _ = std::fs::remove_dir_all(&dir);
    measured
}

/// Runs `telerun bench`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.seconds > 0.0
            && args.repeats > 0
            && args.loop_seconds > 0.0
            && args.round_trip_seconds > 0.0
            && args.web_seconds > 0.0
            && args.format_seconds > 0.0,
        "--seconds, --repeats and every --*-seconds must be positive"
    );
    let mut report = Report::default();
    if args.sections.contains(&Section::Sim) {
        report.sim = sim_figures(args.seconds, args.repeats)?;
    }
    if args.sections.contains(&Section::Loop) {
        report.loop_ = loop_figures(args.loop_seconds)?;
    }
    if args.sections.contains(&Section::RoundTrip) {
        report.round_trip = round_trip_figures(args.round_trip_seconds)?;
    }
    if args.sections.contains(&Section::Web) {
        report.web = Some(web_figure(args.web_seconds)?);
    }
    if args.sections.contains(&Section::Optimize) {
        let dir = std::env::temp_dir().join(format!("telerun-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let figures = optimize_figures(&dir, args.repeats);
        // Best effort: the figures stand whether or not the scratch files go.
        let _ = std::fs::remove_dir_all(&dir);
        report.optimize = figures?;
    }
    if args.sections.contains(&Section::Formats) {
        let dir = std::env::temp_dir().join(format!("telerun-formats-{}", std::process::id()));
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let figures = format_figures(&dir, args.format_seconds, args.repeats);
        let _ = std::fs::remove_dir_all(&dir);
        report.formats = figures?;
    }
    if args.sections.contains(&Section::Passivity) {
        report.passivity = passivity_figures(args.plots.as_deref())?;
    }
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

fn passivity_figures(
    plots: Option<&std::path::Path>,
) -> anyhow::Result<Vec<telerun::app::press::PressFigure>> {
    use telerun::app::press::{plots as press_plots, press, PressSpec};
    use telerun::config::{DeviceDescription, RobotDescription};
    let robot = RobotDescription::load("hopper")?;
    let device = DeviceDescription::load(robot.default_device())?;
    let spec = |passive| PressSpec {
        delay: 0.1,
        passive,
        depth: 0.03,
        ramp: 0.5,
        seconds: 20.0,
    };
    let free = press(&robot, &device, &spec(false))?;
    let passive = press(&robot, &device, &spec(true))?;
    if let Some(dir) = plots {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for (name, svg) in press_plots(&free, &passive) {
            let path = dir.join(name);
            std::fs::write(&path, svg).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(vec![free.figure(false), passive.figure(true)])
}
