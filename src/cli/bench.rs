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
//!   `--round-trip-seconds` (20 by default).
//! - `web`: `telerun serve` started as a separate process, one WebSocket client on the same
//!   machine for `--web-seconds` (20 by default): the rate of `state` messages, and their
//!   latency from the loop tick that made them (its CLOCK_MONOTONIC wake time, `tick_ns`) to
//!   their arrival at the client.
//! - `optimize`: `telerun optimize`'s default study (50 trials of 5 + 20 periods on 2 jobs) of
//!   the trajectory fitted to a 30 s scripted demonstration (as `telerun demo` makes it), with
//!   TPE and with CMA-ES, each `--repeats` times: the study's wall time (target ≤ 15 s).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use anyhow::Context;
use serde::Serialize;
use telerun::app::{ClockKind, OperatorSpec};
use telerun::config::RobotDescription;
use telerun::optimize::sampler::Kind;
use telerun::record::rerun_stream::RerunTarget;
use telerun::robot::sim::{exercise, BipedSim, HopperSim};
use telerun::robot::{Robot, RobotCommand};
use telerun::teleop::stats::LoopReport;
use telerun::time::monotonic_ns;
use telerun::time::{Histogram, Quantiles};

use telerun::app::fit::{fit_recording, FitRequest};
use telerun::app::study::{run_study, NewStudy, StudyPlan, JOBS, TRIALS};
use telerun::app::teleop::Running;
use telerun::app::DeviceSpec;

use super::record;
use super::run::{start, Args as RunArgs};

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
    /// Which sections to run.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "sim,loop,round-trip,web,optimize"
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
}

#[derive(Debug, Serialize)]
struct OptimizeFigure {
    sampler: Kind,
    trials: usize,
    periods: u32,
    jobs: usize,
    wall_seconds: Vec<f64>,
    wall_seconds_median: f64,
    /// Θ0's cost and the study's best (the same in every repeat: one seed).
    baseline_cost: f64,
    best_cost: f64,
}

#[derive(Debug, Serialize)]
struct WebFigure {
    seconds: f64,
    states: u64,
    rate_hz: f64,
    /// From the loop tick's wake to the client's receipt, µs.
    latency_us: Quantiles,
}

#[derive(Debug, Serialize)]
struct LoopFigure {
    rate_hz: f64,
    seconds: f64,
    period_us: Quantiles,
    /// p99 of the period minus the nominal period, µs (target: ≤ 100).
    p99_minus_period_us: f64,
    overruns: u64,
    achieved_rate_hz: f64,
    compute_us: Quantiles,
}

#[derive(Debug, Serialize)]
struct RoundTripFigure {
    clock: &'static str,
    rate_hz: f64,
    seconds: f64,
    poses: u64,
    answered: u64,
    round_trip_us: serde_json::Value,
}

#[derive(Debug, Serialize)]
struct SimFigure {
    robot: String,
    workload: &'static str,
    control_rate_hz: f64,
    physics_rate_hz: f64,
    motor_rate_hz: Option<f64>,
    sim_seconds: f64,
    wall_seconds: Vec<f64>,
    real_time_factor_median: f64,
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
}

/// `telerun run` arguments for the hopper.
fn run_args(clock: ClockKind, rate: f64, seconds: f64, device: Option<DeviceSpec>) -> RunArgs {
    RunArgs {
        devices: device.into_iter().collect(),
        rate: Some(rate),
        ..RunArgs::simulated("hopper", OperatorSpec::Script, clock, Some(seconds))
    }
}

/// Runs a loop to its end, discarding the samples, and returns its statistics.
fn run_loop(args: &RunArgs) -> anyhow::Result<LoopReport> {
    let Running { thread, queue, .. } = start(args.spec()?)?;
    while !thread.is_finished() {
        while queue.pop().is_some() {}
        std::thread::sleep(Duration::from_millis(5));
    }
    let outcome = thread
        .join()
        .map_err(|_| anyhow::anyhow!("the loop thread panicked"))??;
    if let Some(e) = outcome.error {
        anyhow::bail!("the loop stopped: {e}");
    }
    Ok(outcome.report)
}

fn loop_figures(seconds: f64) -> anyhow::Result<Vec<LoopFigure>> {
    [1000.0, 4000.0]
        .into_iter()
        .map(|rate| {
            let report = run_loop(&run_args(ClockKind::Wall, rate, seconds, None))?;
            Ok(LoopFigure {
                rate_hz: rate,
                seconds,
                p99_minus_period_us: report.period_us.p99 - 1e6 / rate,
                period_us: report.period_us,
                overruns: report.overruns,
                achieved_rate_hz: report.achieved_rate_hz,
                compute_us: report.compute_us,
            })
        })
        .collect()
}

fn round_trip_figures(seconds: f64) -> anyhow::Result<Vec<RoundTripFigure>> {
    let exe = std::env::current_exe().context("locating telerun")?;
    let mut figures = Vec::new();
    for clock in ["device", "wall"] {
        let name = format!("bench-{}-{clock}", std::process::id());
        let mut emulator = Command::new(&exe)
            .args(["device-sim", "--name", &name, "--rate", "1000"])
            .stdout(Stdio::piped())
            .spawn()
            .context("starting telerun device-sim")?;
        let mut lines =
            BufReader::new(emulator.stdout.take().context("device-sim stdout")?).lines();
        match lines.next() {
            Some(Ok(line)) if line.starts_with("ready") => {}
            other => anyhow::bail!("device-sim did not start: {other:?}"),
        }
        let report = run_loop(&run_args(
            clock.parse()?,
            1000.0,
            seconds,
            Some(DeviceSpec::Shm(name.clone())),
        ));
        // SAFETY: kill(2) on the child we spawned, with SIGINT: it prints its report and exits.
        unsafe {
            libc::kill(emulator.id() as libc::pid_t, libc::SIGINT);
        }
        let answer: serde_json::Value = match lines.next() {
            Some(Ok(line)) => serde_json::from_str(&line).context("device-sim's report")?,
            other => anyhow::bail!("device-sim gave no report: {other:?}"),
        };
        emulator.wait().context("waiting for device-sim")?;
        report?;
        figures.push(RoundTripFigure {
            clock,
            rate_hz: 1000.0,
            seconds,
            poses: answer["poses"].as_u64().unwrap_or(0),
            answered: answer["answered"].as_u64().unwrap_or(0),
            round_trip_us: answer["round_trip_us"].clone(),
        });
    }
    Ok(figures)
}

fn web_figure(seconds: f64) -> anyhow::Result<WebFigure> {
    let exe = std::env::current_exe().context("locating telerun")?;
    let dir = std::env::temp_dir().join(format!("telerun-bench-web-{}", std::process::id()));
    let mut server = Command::new(&exe)
        .args(["serve", "--bind", "127.0.0.1:0", "--dir"])
        .arg(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("starting telerun serve")?;
    let mut lines = BufReader::new(server.stdout.take().context("serve stdout")?).lines();
    let url = match lines.next() {
        Some(Ok(line)) => line
            .strip_prefix("telerun: serving http://")
            .map(|rest| format!("ws://{}/ws", rest.trim_end_matches('/'))),
        _ => None,
    };
    let measured = match url {
        Some(url) => measure_states(&url, seconds),
        None => Err(anyhow::anyhow!("telerun serve did not start")),
    };
    // SAFETY: kill(2) on the child we spawned, with SIGINT: it stops its loop and exits.
    unsafe {
        libc::kill(server.id() as libc::pid_t, libc::SIGINT);
    }
    server.wait().context("waiting for telerun serve")?;
    let _ = std::fs::remove_dir_all(&dir);
    measured
}

fn measure_states(url: &str, seconds: f64) -> anyhow::Result<WebFigure> {
    use futures_util::StreamExt;
    use tokio_tungstenite::tungstenite::Message;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async {
        // The client side without Nagle too, as a browser does.
        let (mut socket, _) = tokio_tungstenite::connect_async_with_config(url, None, true)
            .await
            .with_context(|| format!("connecting to {url}"))?;
        let mut latency = Histogram::new(100_000);
        let mut states = 0u64;
        let start = Instant::now();
        let end = start + Duration::from_secs_f64(seconds);
        while let Ok(Some(frame)) = tokio::time::timeout_at(end.into(), socket.next()).await {
            let Message::Text(text) = frame.context("reading a frame")? else {
                continue;
            };
            let received = monotonic_ns();
            let v: serde_json::Value = serde_json::from_str(text.as_str())?;
            if v["type"] == "state" {
                if let Some(tick) = v["tick_ns"].as_u64() {
                    latency.record(received.saturating_sub(tick));
                    states += 1;
                }
            }
        }
        let elapsed = start.elapsed().as_secs_f64();
        Ok(WebFigure {
            seconds: elapsed,
            states,
            rate_hz: states as f64 / elapsed,
            latency_us: (&latency).into(),
        })
    })
}

/// Wall time of `seconds` of sim time, s.
fn time_run(
    robot: &mut dyn Robot,
    seconds: f64,
    mut command: impl FnMut(f64) -> RobotCommand,
) -> anyhow::Result<f64> {
    let ticks = (seconds / robot.period()).round() as u64;
    let start = Instant::now();
    for _ in 0..ticks {
        robot.command(&command(robot.state().t));
        robot
            .step()
            .context("the benchmark's simulation diverged")?;
    }
    Ok(start.elapsed().as_secs_f64())
}

fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
    }
}

/// Runs `telerun bench`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.seconds > 0.0
            && args.repeats > 0
            && args.loop_seconds > 0.0
            && args.round_trip_seconds > 0.0
            && args.web_seconds > 0.0,
        "--seconds, --repeats and every --*-seconds must be positive"
    );
    let mut report = Report::default();
    if args.sections.contains(&Section::Sim) {
        report.sim = sim_figures(args)?;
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
        report.optimize = optimize_figures(args.repeats)?;
    }
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

fn sim_figures(args: &Args) -> anyhow::Result<Vec<SimFigure>> {
    let mut sim = Vec::new();
    for name in ["hopper", "biped"] {
        let robot = RobotDescription::load(name)?;
        let mut wall = Vec::new();
        for _ in 0..args.repeats {
            wall.push(match &robot {
                RobotDescription::Hopper(d) => {
                    let mut r = HopperSim::new(d);
                    let q = r.state().q_a;
                    time_run(
                        &mut r,
                        args.seconds,
                        exercise::hop([q[0], q[1]], d.leg.knee, 0.1),
                    )?
                }
                RobotDescription::Biped(d) => {
                    let mut r = BipedSim::new(d);
                    let q0 = r.state().q_u;
                    time_run(&mut r, args.seconds, exercise::sway(q0, 0.1))?
                }
            });
        }
        let (control, physics, motor, workload) = match &robot {
            RobotDescription::Hopper(d) => (
                d.control_rate_hz,
                d.simulation.physics_rate_hz,
                Some(d.actuators.motor_controller_rate_hz),
                "2 Hz hopping, leg swing 0.1 rad",
            ),
            RobotDescription::Biped(d) => (
                d.control_rate_hz,
                d.simulation.physics_rate_hz,
                None,
                "standing, hips swaying 0.1 rad at 1 Hz",
            ),
        };
        sim.push(SimFigure {
            robot: name.to_string(),
            workload,
            control_rate_hz: control,
            physics_rate_hz: physics,
            motor_rate_hz: motor,
            sim_seconds: args.seconds,
            real_time_factor_median: args.seconds / median(&wall),
            wall_seconds: wall,
        });
    }
    Ok(sim)
}

fn optimize_figures(repeats: usize) -> anyhow::Result<Vec<OptimizeFigure>> {
    let dir = std::env::temp_dir().join(format!("telerun-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let figures = optimize_in(&dir, repeats);
    // Best effort: the figures stand whether or not the scratch files go.
    let _ = std::fs::remove_dir_all(&dir);
    figures
}

fn optimize_in(dir: &Path, repeats: usize) -> anyhow::Result<Vec<OptimizeFigure>> {
    let recorded = record::execute(&record::Args {
        robot: "hopper".into(),
        operator: OperatorSpec::Script,
        seconds: 30.0,
        clock: ClockKind::Sim,
        device_model: None,
        out: Some(dir.join("demo.csv")),
        force: true,
        rerun: RerunTarget::Off,
    })?;
    let fitted = fit_recording(&FitRequest {
        force: true,
        ..FitRequest::new(recorded.path)
    })?;
    let stop = AtomicBool::new(false);
    let mut figures = Vec::new();
    for sampler in [Kind::Tpe, Kind::Cmaes] {
        let study = |i: usize| {
            StudyPlan::New(NewStudy {
                sampler,
                ..NewStudy::new(
                    fitted.out.clone(),
                    Some(dir.join(format!("{sampler:?}-{i}"))),
                )
            })
        };
        let mut wall = Vec::new();
        let (mut baseline, mut best) = (f64::NAN, f64::NAN);
        for i in 0..repeats {
            let report = run_study(&study(i), JOBS, &stop, &mut |_, _, _| {})?;
            wall.push(report.wall_s);
            baseline = report.baseline.cost.unwrap_or(f64::NAN);
            best = report.best.and_then(|b| b.cost).unwrap_or(f64::NAN);
        }
        let episode = NewStudy::new(fitted.out.clone(), None);
        figures.push(OptimizeFigure {
            sampler,
            trials: TRIALS,
            periods: episode.transient + episode.periods,
            jobs: JOBS,
            wall_seconds_median: median(&wall),
            wall_seconds: wall,
            baseline_cost: baseline,
            best_cost: best,
        });
    }
    Ok(figures)
}
