//! Haptic devices: the [`Device`] trait the control loop reads poses from and sends forces to,
//! the safety [`Guard`] every device's samples pass through, and the simulated kind,
//! [`virtual_device`] (a handle pulled by an [`operator`]), and a device behind a simulated
//! delayed channel ([`delayed`]). A real device's bridge in another process is
//! `crate::shm::ShmDevice`, or `crate::net::NetDevice` across the network.

pub mod delayed;
pub mod operator;
pub mod virtual_device;

use nalgebra::Vector3;
use serde::Serialize;

use crate::config::DeviceDescription;
use crate::passivity::Energies;
use crate::time::Quantiles;

/// One pose sample of a device, in its frame Ω.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeviceSample {
    /// The device's sequence number of this pose.
    pub seq: u64,
    /// When it was read, CLOCK_MONOTONIC ns (0 if the device does not say).
    pub stamp_ns: u64,
    /// x_do, m.
    pub position: Vector3<f64>,
    /// ẋ_do, m/s.
    pub velocity: Vector3<f64>,
    /// Button bits.
    pub buttons: u32,
}

/// The force a device is told to render.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceCommand {
    /// f_Ω, N: finite and within the rated force (the loop guarantees it).
    pub force: Vector3<f64>,
    /// The seq of the newest pose this force answers.
    pub pose_seq: u64,
    /// `false`: render no force (the device is stale, or the loop stops).
    pub enable: bool,
}

impl ForceCommand {
    /// The force to render: `force` if enabled, zero otherwise.
    pub fn rendered(&self) -> Vector3<f64> {
        if self.enable {
            self.force
        } else {
            Vector3::zeros()
        }
    }
}

/// A haptic device as the control loop sees it. Neither call blocks, allocates or locks.
pub trait Device {
    /// The newest pose that arrived since the last call, if any.
    fn poll(&mut self) -> Option<DeviceSample>;
    /// Sends this tick's force.
    fn send(&mut self, command: &ForceCommand);
    /// Transport errors so far (a pose that could not be received, a force that could not be
    /// sent): counted, never fatal, since the guard judges silence; the loop reports them.
    fn transport_errors(&self) -> u64 {
        0
    }
    /// What the device's channel measured, if it has one (a network or a simulated delay).
    fn link(&self) -> Option<LinkReport> {
        None
    }
}

/// What a device's channel reports at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LinkReport {
    /// One-way delay of the poses, send time to their arrival on the loop's machine, µs (none
    /// when the channel does not stamp them).
    pub delay_us: Option<Quantiles>,
    /// Interarrival jitter of the poses (RFC 3550: the smoothed change of delay), µs.
    pub jitter_us: f64,
    /// Poses that never arrived (gaps in their seq).
    pub lost: u64,
    /// Poses that arrived after a newer one and were dropped.
    pub reordered: u64,
    /// The operator port's energies, where this side can see them (in process only), J.
    pub operator: Option<Energies>,
    /// The robot port's energies, J.
    pub robot: Energies,
}

/// What the guard makes of a device in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Guarded {
    /// A valid, fresh pose: map `position` (ramped after a gap) and render the force.
    Live {
        /// The position to map, m (the device's, blended in after a gap).
        position: Vector3<f64>,
        /// The newest valid position as measured, m: what the feedback law reads.
        measured: Vector3<f64>,
        /// ẋ_do, m/s.
        velocity: Vector3<f64>,
        /// The seq the force answers.
        pose_seq: u64,
    },
    /// No valid pose within the device's timeout: hold the robot's target, render no force.
    Stale,
}

/// The safety gate between a device and the loop.
///
/// - A pose with a non-finite value or outside the device's workspace box is rejected and
///   counted, never mapped.
/// - No valid pose for longer than the device's `stale_timeout_s` → [`Guarded::Stale`]: the
///   loop holds the robot's last target and sends zero force. Before the first pose the
///   device is stale too.
/// - When poses come back, the position handed to the mapping moves from where it was held
///   to the device's over `resume_s` (a linear blend), so the robot does not jump. Silence is
///   judged in loop time, so a loop that wakes later than the timeout (skipped deadlines)
///   blends too: it has not heard from the device for that long and the handle may have moved.
#[derive(Debug, Clone)]
pub struct Guard {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    timeout: f64,
    resume_s: f64,
    last: Option<(DeviceSample, f64)>,
    /// The position the mapping last saw, m; the device's zero before the first pose.
    held: Vector3<f64>,
    /// Blend from `ramp_from` towards the device, 0…1; 1 when not resuming.
    ramp: f64,
    ramp_from: Vector3<f64>,
    /// Poses rejected as non-finite or outside the workspace.
    pub rejected: u64,
    /// Ticks spent stale.
    pub stale_ticks: u64,
}

/// How long a resumed device takes to regain full authority, s.
pub const RESUME_S: f64 = 0.2;

impl Guard {
    /// A guard for a device of this description, stale until its first pose.
    pub fn new(description: &DeviceDescription) -> Self {
        Self {
            lo: Vector3::from(description.workspace_min_m),
            hi: Vector3::from(description.workspace_max_m),
            timeout: description.stale_timeout_s,
            resume_s: RESUME_S,
            last: None,
            held: Vector3::zeros(),
            ramp: 0.0,
            ramp_from: Vector3::zeros(),
            rejected: 0,
            stale_ticks: 0,
        }
    }

    /// Whether a sample seen at `seen` is too old at `t` (one exactly a timeout old is not: the
    /// nanosecond of slack keeps tick arithmetic in floating point from deciding).
    fn expired(&self, seen: f64, t: f64) -> bool {
        t - seen > self.timeout + 1e-9
    }

    fn valid(&self, s: &DeviceSample) -> bool {
        let finite = s
            .position
            .iter()
            .chain(s.velocity.iter())
            .all(|v| v.is_finite());
        finite && (0..3).all(|i| (self.lo[i]..=self.hi[i]).contains(&s.position[i]))
    }

    /// Takes this tick's poll result at loop time `t` (s) and `dt` (the tick period, s).
    pub fn update(&mut self, polled: Option<DeviceSample>, t: f64, dt: f64) -> Guarded {
        if let Some(sample) = polled {
            if self.valid(&sample) {
                let was_stale = match self.last {
                    None => true,
                    Some((_, seen)) => self.expired(seen, t),
                };
                if was_stale {
                    self.ramp = 0.0;
                    self.ramp_from = self.held;
                }
                self.last = Some((sample, t));
            } else {
                self.rejected += 1;
            }
        }
        match self.last {
            Some((sample, seen)) if !self.expired(seen, t) => {
                self.ramp = (self.ramp + dt / self.resume_s).min(1.0);
                let position = self.ramp_from + (sample.position - self.ramp_from) * self.ramp;
                self.held = position;
                Guarded::Live {
                    position,
                    measured: sample.position,
                    velocity: sample.velocity,
                    pose_seq: sample.seq,
                }
            }
            _ => {
                self.stale_ticks += 1;
                Guarded::Stale
            }
        }
    }
}
