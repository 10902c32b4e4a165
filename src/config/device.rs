//! Haptic device description files (`devices/*.toml`, format `telerun.device/1`).
//!
//! A device file describes the hardware (or its virtual stand-in): its workspace in the device
//! frame Ω (x forward, y lateral, z up, m), the force it may be sent, its nominal rate and how
//! old its newest sample may get before telerun treats it as lost (then zero force, the robot
//! holds).

use nalgebra::Vector3;
use serde::Deserialize;

use super::{locate, parse, Checker, LoadError, Source};
use crate::feedback::ForceLimit;

/// The format tag every device file carries.
pub const FORMAT: &str = "telerun.device/1";

/// The device files built into the binary (this repository's `devices/`).
pub const BUILTIN: &[(&str, &str)] = &[
    ("omega3", include_str!("../../devices/omega3.toml")),
    ("falcon", include_str!("../../devices/falcon.toml")),
    ("virtual", include_str!("../../devices/virtual.toml")),
];

/// A loaded and validated device description.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceDescription {
    /// Must be [`FORMAT`].
    pub format: String,
    /// A short name (`omega3`).
    pub name: String,
    /// The product the file describes.
    pub model: String,
    /// Lower corner of the workspace box in Ω [x, y, z], m.
    pub workspace_min_m: [f64; 3],
    /// Upper corner of the workspace box in Ω [x, y, z], m.
    pub workspace_max_m: [f64; 3],
    /// The largest force telerun sends, N: every force is clamped to it.
    pub rated_force_n: f64,
    /// The rate at which the device publishes poses, Hz.
    pub nominal_rate_hz: f64,
    /// Age of the newest sample beyond which the device counts as lost (force to zero, robot
    /// holds its target), s.
    pub stale_timeout_s: f64,
    /// The handle's effective moving mass, kg (the virtual device simulates it).
    pub handle_mass_kg: f64,
    /// The handle's own damping, N s/m.
    pub handle_damping_n_s_per_m: f64,
}

impl DeviceDescription {
    /// Loads a device by name (`omega3`, `falcon`, `virtual`, or any `devices/NAME.toml`) or
    /// by path.
    pub fn load(name_or_path: &str) -> Result<Self, LoadError> {
        Self::from_source(&locate("device", "devices", BUILTIN, name_or_path)?)
    }

    /// Parses and validates a device description.
    pub fn from_source(source: &Source) -> Result<Self, LoadError> {
        let d: Self = parse(source)?;
        let c = Checker::new(source);
        c.require(d.format == FORMAT, "format", || {
            format!("`{}` is not `{FORMAT}`", d.format)
        })?;
        for axis in 0..3 {
            let (lo, hi) = (d.workspace_min_m[axis], d.workspace_max_m[axis]);
            c.require(
                lo.is_finite() && hi.is_finite() && lo < 0.0 && hi > 0.0,
                &format!("workspace_max_m[{axis}]"),
                || {
                    format!(
                        "the workspace [{lo}, {hi}] m must be finite and contain the device's zero"
                    )
                },
            )?;
        }
        c.positive("rated_force_n", d.rated_force_n)?;
        c.positive("nominal_rate_hz", d.nominal_rate_hz)?;
        c.positive("stale_timeout_s", d.stale_timeout_s)?;
        c.positive("handle_mass_kg", d.handle_mass_kg)?;
        c.non_negative("handle_damping_n_s_per_m", d.handle_damping_n_s_per_m)?;
        c.require(
            d.stale_timeout_s * d.nominal_rate_hz >= 1.0,
            "stale_timeout_s",
            || {
                format!(
                    "{} s is shorter than one sample period at {} Hz",
                    d.stale_timeout_s, d.nominal_rate_hz
                )
            },
        )?;
        Ok(d)
    }

    /// The clamp every force sent to this device goes through.
    pub fn force_limit(&self) -> ForceLimit {
        ForceLimit {
            rated: self.rated_force_n,
        }
    }

    /// The nearest position inside the device's workspace box, Ω.
    pub fn clamp(&self, x: Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| x[i].clamp(self.workspace_min_m[i], self.workspace_max_m[i]))
    }

    /// Whether a position in Ω lies inside the device's workspace box.
    pub fn contains(&self, x: Vector3<f64>) -> bool {
        (0..3).all(|i| (self.workspace_min_m[i]..=self.workspace_max_m[i]).contains(&x[i]))
    }
}
