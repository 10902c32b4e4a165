//! `telerun robot-sim`: a simulated robot as a separate process, served over iceoryx2 as
//! external robot NAME (services `telerun/robot/NAME/command` and `…/state`, see
//! `telerun::shm::wire`), or with `--zenoh` over the network (the same keys; it connects to
//! the loop's machine as the global `--connect`/`--zenoh-config` say). Prints `ready NAME` on
//! stdout once the services exist; runs until SIGINT or SIGTERM.

use std::io::Write;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use telerun::config::RobotDescription;
use telerun::net::Role;
use telerun::robot::sim::simulate;
use telerun::shm;
use telerun::shm::robot::serve;

/// Arguments of `telerun robot-sim`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Robot description: a name in robots/ (hopper, biped) or a path.
    #[arg(long, default_value = "hopper")]
    robot: String,
    /// The service name NAME (`--robot-backend shm:NAME` on the loop's side); the robot's
    /// name when not given.
    #[arg(long)]
    name: Option<String>,
    /// Serve over Zenoh (`--robot-backend zenoh:NAME`) instead of shared memory.
    #[arg(long)]
    zenoh: bool,
}

/// Runs `telerun robot-sim`.
pub fn run(args: &Args, net: &telerun::net::NetConfig) -> anyhow::Result<()> {
    let description = RobotDescription::load(&args.robot)?;
    let name = args
        .name
        .clone()
        .unwrap_or_else(|| description.name().to_string());
    let stop = Arc::new(AtomicBool::new(false));
    super::run::stop_on_signals(&stop)?;
    let mut robot = simulate(&description);
    let ready = || {
        println!("ready {name}");
        let _ = std::io::stdout().flush();
    };
    let steps = if args.zenoh {
        let session = net.open(Role::Connect)?;
        telerun::net::robot::serve(&session, &name, robot.as_mut(), &stop, ready)?
    } else {
        serve(&shm::node()?, &name, robot.as_mut(), &stop, ready)?
    };
    eprintln!("robot-sim {name}: {steps} steps served");
    Ok(())
}
