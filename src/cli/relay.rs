//! `telerun relay`: the operator's machine. Takes the poses of a local shared-memory device
//! (a bridge of `devices/`, or `telerun device-sim`) onto the network as device NAME and
//! renders the forces that come back through the operator port of the passivity scheme.
//! Prints `ready NAME` on stdout once both sides are open, a JSON report at the end; runs
//! until SIGINT or SIGTERM.

use std::io::Write;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::Context as _;
use telerun::config::DeviceDescription;
use telerun::net::device::{relay, Impairment, RelaySpec};
use telerun::net::{NetConfig, Role};
use telerun::shm;

/// Arguments of `telerun relay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The local device's service name (`telerun/device/NAME/…` in shared memory).
    #[arg(long)]
    device: String,
    /// The name on the network (`--device zenoh:NAME` on the loop's machine); the local
    /// name when not given.
    #[arg(long = "as")]
    remote: Option<String>,
    /// The device model: its rated force and its timeout (zero force when no force arrived
    /// for that long).
    #[arg(long, default_value = "omega3")]
    model: String,
    /// Turn off the operator port's passivity controller (its observer still reports).
    #[arg(long)]
    no_passivity: bool,
    /// Emulate a network: round-trip delay, ms (half each way).
    #[arg(long, default_value_t = 0.0)]
    delay_ms: f64,
    /// Emulate a network: each message's delay varies by up to ± this, ms.
    #[arg(long, default_value_t = 0.0)]
    jitter_ms: f64,
    /// Emulate a network: the share of messages dropped, each direction (0…1).
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// The emulator's seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Runs `telerun relay`.
pub fn run(args: &Args, net: &NetConfig) -> anyhow::Result<()> {
    let model = DeviceDescription::load(&args.model)?;
    let (delay, jitter) = (args.delay_ms * 1e-3, args.jitter_ms * 1e-3);
    let spec = RelaySpec {
        timeout: model.stale_timeout_s,
        passive: !args.no_passivity,
        limit: model.force_limit(),
        impairment: Impairment::new(delay, jitter, args.loss, args.seed)
            .context("--delay-ms, --jitter-ms, --loss")?,
    };
    let remote = args.remote.as_deref().unwrap_or(&args.device);
    let stop = Arc::new(AtomicBool::new(false));
    super::run::stop_on_signals(&stop)?;
    let node = shm::node()?;
    let session = net.open(Role::Connect)?;
    let report = relay(
        &node,
        &session,
        (&args.device, remote),
        &spec,
        &stop,
        || {
            println!("ready {remote}");
            let _ = std::io::stdout().flush();
        },
    )
    .with_context(|| format!("relay of device `{}`", args.device))?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
