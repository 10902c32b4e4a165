//! Where recordings go and what their sidecar says: the one way `record`, `serve` and
//! `replay --record` name and describe a recording.

use std::path::{Path, PathBuf};

use crate::config::{device, locate, robot, LoadError, RobotDescription};
use crate::record::recorder::{utc_now, Metadata};

/// The sidecar of a new recording of `robot` (as named on the command line, loaded as
/// `description`) with the device model `model` (the robot's default when `None`) at `rate`.
pub fn metadata(
    robot: &str,
    description: &RobotDescription,
    model: Option<&str>,
    rate: f64,
) -> Result<Metadata, LoadError> {
    let robot_source = locate("robot", "robots", robot::BUILTIN, robot)?;
    let model = model.unwrap_or(description.default_device());
    let device_source = locate("device", "devices", device::BUILTIN, model)?;
    let legs = description.legs();
    Ok(Metadata::new(
        description.name(),
        robot_source,
        vec![device_source; legs],
        rate,
        description.joints(),
        legs,
    ))
}

/// `dir/<UTC time>-<robot>.csv`, made unique by [`free_path`] (with its sidecar and .rrd).
pub fn new_recording_path(dir: &Path, robot: &RobotDescription) -> PathBuf {
    let stem = format!("{}-{}", utc_now().1, robot.name());
    free_path(dir, &stem, "csv", &["json", "rrd"])
}

/// `dir/stem.ext`, or `stem-2.ext`, `stem-3.ext`, …: the first for which neither it nor a file
/// with one of the `companions` extensions exists (two files in one second never collide).
/// An empty `ext` names a folder, `dir/stem`, `dir/stem-2`, ….
pub fn free_path(dir: &Path, stem: &str, ext: &str, companions: &[&str]) -> PathBuf {
    let name = |stem: String| {
        if ext.is_empty() {
            dir.join(stem)
        } else {
            dir.join(format!("{stem}.{ext}"))
        }
    };
    let taken = |p: &PathBuf| p.exists() || companions.iter().any(|e| p.with_extension(e).exists());
    std::iter::once(name(stem.to_string()))
        .chain((2..).map(|n| name(format!("{stem}-{n}"))))
        .find(|p| !taken(p))
        .unwrap_or_else(|| name(stem.to_string()))
}
