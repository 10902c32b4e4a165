//! `telerun device-sim`: a shm device bridge emulator as a separate process (see
//! `telerun::shm::emulator`). Prints `ready NAME` once its services exist, and at the end
//! one JSON object: poses, forces, answered, disabled, max_force_n, all_finite and the
//! round trip pose → force in µs (p50, p99, max).

use std::io::Write;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use telerun::shm;
use telerun::shm::emulator::{self, Pattern};

/// Arguments of `telerun device-sim`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The device's service name NAME (`--device shm:NAME` on the loop's side).
    #[arg(long)]
    name: String,
    /// Poses per second.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Stop after this long, s (otherwise at SIGINT or SIGTERM).
    #[arg(long)]
    seconds: Option<f64>,
    /// What the emulated hand does.
    #[arg(long, value_enum, default_value = "circle")]
    pattern: Pattern,
}

/// Runs `telerun device-sim`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.rate > 0.0 && args.rate <= 20_000.0,
        "--rate must lie in (0, 20000] Hz"
    );
    let stop = Arc::new(AtomicBool::new(false));
    super::run::stop_on_signals(&stop)?;
    let node = shm::node()?;
    let report = emulator::run(
        &node,
        &args.name,
        args.rate,
        args.seconds,
        args.pattern,
        &stop,
        || {
            println!("ready {}", args.name);
            let _ = std::io::stdout().flush();
        },
    )?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
