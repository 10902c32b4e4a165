//! Robots: what the control loop drives. The simulated robots and the robot interface grow
//! here; for now this holds the names shared by every multi-legged part of telerun.

use serde::{Deserialize, Serialize};

/// A leg of the biped, and the haptic device that drives it (thesis 4.1: joints 1–3 are the
/// left leg, 4–6 the right).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The left leg (joints 1, 2, 3) and device 0.
    Left,
    /// The right leg (joints 4, 5, 6) and device 1.
    Right,
}

impl Side {
    /// Both sides in device order.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// 0 for the left side, 1 for the right: the index into per-foot arrays.
    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }
}
