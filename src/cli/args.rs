//! Flag groups that several commands share (`#[command(flatten)]`), each documented once.

use std::path::PathBuf;

use telerun::app::record::RecordRequest;
use telerun::config::Setting;
use telerun::mapping::pairs::Pairs;
use telerun::record::rerun_stream::RerunTarget;

/// The robot and the model of its devices (`run`, `serve`, `record`, `demo`).
#[derive(Debug, Clone, clap::Args)]
pub struct RobotArgs {
    /// Robot description: a name in robots/ (hopper, biped) or a path.
    #[arg(long, default_value = "hopper")]
    pub robot: String,
    /// The device model (workspace, rated force, timeout): omega3, falcon, virtual or a path;
    /// the robot's default device when not given.
    #[arg(long)]
    pub device_model: Option<String>,
}

/// Changes to the robot's file for one command (`run`, `record`, `demo`; `serve`'s page drives
/// the robot as its file says, the quadruped with its one-device drive).
#[derive(Debug, Clone, clap::Args)]
pub struct SettingArgs {
    /// Change a value of the robot's file, `KEY=VALUE` in TOML (e.g.
    /// `mapping.pairs=pace`); repeatable. The recording's sidecar keeps the changed file.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Setting>,
    /// The quadruped's leg pairs, one device each: `trot` (FR+RL, FL+RR), `pace` (FR+RR,
    /// FL+RL) or `bound` (FR+FL, RR+RL); short for `--set mapping.pairs=NAME`.
    #[arg(long)]
    pub pairs: Option<Pairs>,
    /// How devices drive the quadruped: `pairs` (two devices) or `cpg` (one device steering
    /// its CPG gait); short for `--set mapping.drive=NAME`.
    #[arg(long)]
    pub drive: Option<String>,
}

impl SettingArgs {
    /// Every change to the robot's file: `--set`, then `--pairs` and `--drive`.
    pub fn settings(&self) -> Vec<Setting> {
        let mut settings = self.set.clone();
        let named = [
            ("mapping.pairs", self.pairs.map(|p| p.name().to_string())),
            ("mapping.drive", self.drive.clone()),
        ];
        for (key, value) in named {
            if let Some(value) = value {
                settings.push(Setting {
                    key: key.into(),
                    value: toml::Value::String(value),
                });
            }
        }
        settings
    }
}

/// Where a recording's samples go besides its CSV, sidecar and `.rrd` (`serve`, `record`,
/// `demo`).
#[derive(Debug, Clone, clap::Args)]
pub struct StreamArgs {
    /// Live rerun stream: `spawn` (start a viewer), `connect[=HOST:PORT]`, `save=PATH` (an
    /// .rrd file) or `off`; a recording's own .rrd is written either way.
    #[arg(long, default_value = "off")]
    pub rerun: RerunTarget,
    /// Also write each recording live as MCAP (ROS 2 messages, zstd), `.mcap` beside its CSV.
    #[arg(long)]
    pub mcap: bool,
}

/// The recording a command writes (`record`, `demo`).
#[derive(Debug, Clone, clap::Args)]
pub struct OutArgs {
    /// The CSV file to write (default: recordings/<UTC time>-<robot>.csv); its sidecar .json
    /// and .rrd go beside it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite existing files.
    #[arg(long)]
    pub force: bool,
}

/// The scripted recording of `seconds` these groups describe (`record` and `demo`).
pub fn record_request(
    robot: &RobotArgs,
    settings: &SettingArgs,
    out: &OutArgs,
    stream: &StreamArgs,
    seconds: f64,
) -> RecordRequest {
    RecordRequest {
        device_model: robot.device_model.clone(),
        out: out.out.clone(),
        force: out.force,
        rerun: stream.rerun.clone(),
        mcap: stream.mcap,
        settings: settings.settings(),
        ..RecordRequest::scripted(&robot.robot, seconds)
    }
}
