//! `telerun robot-sim`: a simulated robot as a separate process, served over iceoryx2 as
//! external robot NAME (services `telerun/robot/NAME/command` and `…/state`, see
//! `telerun::shm::wire`). Prints `ready NAME` on stdout once the services exist; runs until
//! SIGINT or SIGTERM.

use std::io::Write;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use telerun::config::RobotDescription;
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
}

/// Runs `telerun robot-sim`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let description = RobotDescription::load(&args.robot)?;
    let name = args
        .name
        .clone()
        .unwrap_or_else(|| description.name().to_string());
    let stop = Arc::new(AtomicBool::new(false));
    super::run::stop_on_signals(&stop)?;
    let node = shm::node()?;
    let mut robot = simulate(&description);
    let steps = serve(&node, &name, robot.as_mut(), &stop, || {
        println!("ready {name}");
        let _ = std::io::stdout().flush();
    })?;
    eprintln!("robot-sim {name}: {steps} steps served");
    Ok(())
}
