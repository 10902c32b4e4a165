//! The virtual device: a simulated handle with the mass, damping, workspace and rated force of
//! a device file, pushed by the loop's force and pulled by an operator's hand.
//!
//! Handle dynamics, integrated once per [`Device::send`] (semi-implicit Euler over the loop
//! period): m ẍ = f_Ω + K_h (x_t − x) − D_h ẋ − c ẋ, with x_t the [`Operator`]'s target, K_h and
//! D_h the hand's impedance ([`Hand`]) and c the handle's own damping. The workspace box acts
//! as a hard stop. The force therefore shows as the handle lagging behind the hand, as a real
//! device pushes back on the operator's hand.
//!
//! [`Drive::Playback`] instead puts the handle where the operator says, whatever the force: a
//! recorded device track then replays exactly (the recording holds the handle, not the hand,
//! so pulling it through the hand again would lag it twice).

use nalgebra::Vector3;

use super::operator::Operator;
use super::{Device, DeviceSample, ForceCommand};
use crate::config::DeviceDescription;

/// The operator's hand as a spring and damper between the target and the handle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hand {
    /// K_h, N/m.
    pub stiffness: f64,
    /// D_h, N s/m.
    pub damping: f64,
}

impl Default for Hand {
    /// A relaxed arm holding a handle: ~400 N/m and 10 N s/m (human arm endpoint stiffness is
    /// a few hundred to a few thousand N/m).
    fn default() -> Self {
        Self {
            stiffness: 400.0,
            damping: 10.0,
        }
    }
}

/// What moves the handle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// An operator's hand through its impedance; the force pushes back.
    Hand(Hand),
    /// The operator's target is the handle's position (a recorded track played back).
    Playback,
}

/// A simulated handle driven by an operator.
pub struct VirtualDevice {
    operator: Box<dyn Operator>,
    drive: Drive,
    mass: f64,
    damping: f64,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    dt: f64,
    t: f64,
    seq: u64,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
}

impl VirtualDevice {
    /// A handle of `description`'s device at its zero, stepping `dt` s per tick.
    pub fn new(
        description: &DeviceDescription,
        operator: Box<dyn Operator>,
        drive: Drive,
        dt: f64,
    ) -> Self {
        Self {
            operator,
            drive,
            mass: description.handle_mass_kg,
            damping: description.handle_damping_n_s_per_m,
            lo: Vector3::from(description.workspace_min_m),
            hi: Vector3::from(description.workspace_max_m),
            dt,
            t: 0.0,
            seq: 0,
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
        }
    }
}

impl Device for VirtualDevice {
    fn poll(&mut self) -> Option<DeviceSample> {
        self.seq += 1;
        Some(DeviceSample {
            seq: self.seq,
            stamp_ns: 0,
            position: self.position,
            velocity: self.velocity,
            buttons: 0,
        })
    }

    fn send(&mut self, command: &ForceCommand) {
        let f_device = command.rendered();
        match self.drive {
            Drive::Hand(hand) => {
                let target = self.operator.target(self.t);
                let f_hand =
                    (target - self.position) * hand.stiffness - self.velocity * hand.damping;
                let accel = (f_device + f_hand - self.velocity * self.damping) / self.mass;
                self.velocity += accel * self.dt;
                self.position += self.velocity * self.dt;
            }
            Drive::Playback => {
                let next = self.operator.target(self.t + self.dt);
                self.velocity = (next - self.position) / self.dt;
                self.position = next;
            }
        }
        for i in 0..3 {
            if self.position[i] < self.lo[i] || self.position[i] > self.hi[i] {
                self.position[i] = self.position[i].clamp(self.lo[i], self.hi[i]);
                self.velocity[i] = 0.0;
            }
        }
        self.t += self.dt;
    }
}
