//! Operators: where a virtual device's hand wants to be, over time.
//!
//! - [`Script`]: a periodic path in Ω (frequency, amplitude, phase, centre per axis), with
//!   presets that make the hopper hop forwards, the biped step and the quadruped trot.
//! - [`Replay`]: the device track of a recording (`dev{i}_x`, `dev{i}_y`, `dev{i}_z` against
//!   `t`), linearly interpolated, held at its last value.
//! - [`WebTarget`]: a target set from another thread (the browser); lock-free.

use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use nalgebra::Vector3;

use crate::config::robot::RobotKind;
use crate::kinematics::Side;
use crate::table::Columns;

/// A source of hand targets in Ω, m.
pub trait Operator: Send {
    /// Where the hand wants the handle at loop time `t`, s.
    fn target(&mut self, t: f64) -> Vector3<f64>;
}

/// A periodic path: x_i(t) = centre_i + amplitude_i sin(2π f t + phase_i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Script {
    /// f, Hz.
    pub frequency_hz: f64,
    /// Centre, m.
    pub centre: Vector3<f64>,
    /// Amplitude per axis, m.
    pub amplitude: Vector3<f64>,
    /// Phase per axis, rad.
    pub phase: Vector3<f64>,
}

impl Script {
    /// The preset for a robot's device. The hopper hops forwards: a 2 Hz vertical push of ±3 cm
    /// about 1 cm below the device's zero (past r_max at its lowest, loading the springs by
    /// overdrive) and a ±5 cm fore-aft swing in phase with it (found by a sweep over frequency,
    /// amplitudes and phase: ≈ 0.35 m/s on the simulated hopper; the opposite phase hops
    /// backwards). The biped's two devices step in antiphase at 0.8 Hz: ±4 cm fore-aft with
    /// the lift (±2 cm, ×5 at the ankle) a quarter period ahead, so each foot rises as it
    /// swings forwards (≈ 0.39 m/s with γ locked, from a sweep like the hopper's).
    pub fn preset(kind: RobotKind, side: Side) -> Self {
        match kind {
            RobotKind::Hopper => Self {
                frequency_hz: 2.0,
                centre: Vector3::new(0.0, 0.0, -0.01),
                amplitude: Vector3::new(0.05, 0.0, 0.03),
                phase: Vector3::zeros(),
            },
            RobotKind::Biped => {
                let shift = match side {
                    Side::Left => 0.0,
                    Side::Right => PI,
                };
                Self {
                    frequency_hz: 0.8,
                    centre: Vector3::new(0.0, 0.0, 0.0),
                    amplitude: Vector3::new(0.04, 0.0, 0.02),
                    phase: Vector3::new(shift, 0.0, shift + PI / 2.0),
                }
            }
        }
    }

    /// The quadruped's two devices trotting, one per virtual leg pair
    /// (`crate::mapping::pairs`; `pair` 0 or 1): the biped's step at 2 Hz, the pairs in
    /// antiphase, ±2 cm fore-aft (±4 cm at the feet) with the lift (±1.5 cm, ±3 cm at the
    /// feet) a quarter period ahead, so a pair's feet rise as they swing forwards and sweep
    /// backwards while down.
    pub fn trot(pair: usize) -> Self {
        let shift = if pair == 0 { 0.0 } else { PI };
        Self {
            frequency_hz: 2.0,
            centre: Vector3::zeros(),
            amplitude: Vector3::new(0.02, 0.0, 0.015),
            phase: Vector3::new(shift, 0.0, shift + PI / 2.0),
        }
    }

    /// The hand held at `at`, m: a rate command held (the quadruped's one-device drive
    /// walking forwards).
    pub fn steady(at: Vector3<f64>) -> Self {
        Self {
            frequency_hz: 0.0,
            centre: at,
            amplitude: Vector3::zeros(),
            phase: Vector3::zeros(),
        }
    }
}

impl Operator for Script {
    fn target(&mut self, t: f64) -> Vector3<f64> {
        let w = 2.0 * PI * self.frequency_hz * t;
        self.centre
            + self
                .amplitude
                .zip_map(&self.phase, |a, p| a * (w + p).sin())
    }
}

/// A recorded device track, replayed.
#[derive(Debug, Clone)]
pub struct Replay {
    t: Vec<f64>,
    xyz: [Vec<f64>; 3],
    /// Index of the segment the last lookup fell into (lookups move forwards).
    cursor: usize,
}

impl Replay {
    /// A device's track: the columns `t` (s) and x, y, z (m, in Ω) of a recording, as
    /// `crate::formats::Opened::select` reads `t` and `crate::recording::device_track`.
    /// `None` unless there are four columns of one length, not empty.
    pub fn new(track: Columns) -> Option<Self> {
        let [t, x, y, z]: [Vec<f64>; 4] = track.columns.try_into().ok()?;
        let whole = !t.is_empty() && [&x, &y, &z].iter().all(|c| c.len() == t.len());
        whole.then_some(Self {
            t,
            xyz: [x, y, z],
            cursor: 0,
        })
    }
}

impl Operator for Replay {
    fn target(&mut self, t: f64) -> Vector3<f64> {
        let n = self.t.len();
        if t <= self.t[0] || n == 1 {
            return Vector3::new(self.xyz[0][0], self.xyz[1][0], self.xyz[2][0]);
        }
        if self.cursor + 1 < n && t < self.t[self.cursor] {
            self.cursor = 0;
        }
        while self.cursor + 2 < n && self.t[self.cursor + 1] <= t {
            self.cursor += 1;
        }
        let (i, j) = (self.cursor, (self.cursor + 1).min(n - 1));
        let span = self.t[j] - self.t[i];
        let a = if span > 0.0 {
            ((t - self.t[i]) / span).clamp(0.0, 1.0)
        } else {
            1.0
        };
        Vector3::from_fn(|k, _| self.xyz[k][i] + a * (self.xyz[k][j] - self.xyz[k][i]))
    }
}

/// A hand target shared with another thread (the web page's pointer): written there, read by
/// the loop, through atomics (no lock).
#[derive(Debug, Default)]
pub struct WebTarget {
    bits: [AtomicU64; 3],
}

impl WebTarget {
    /// A target at the device's zero.
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }

    /// Sets the target, m; non-finite values are ignored.
    pub fn set(&self, target: Vector3<f64>) {
        if target.iter().all(|v| v.is_finite()) {
            for (slot, v) in self.bits.iter().zip(target.iter()) {
                slot.store(v.to_bits(), Ordering::Relaxed);
            }
        }
    }

    /// The current target, m.
    pub fn get(&self) -> Vector3<f64> {
        Vector3::from_fn(|i, _| f64::from_bits(self.bits[i].load(Ordering::Relaxed)))
    }
}

impl Operator for Arc<WebTarget> {
    fn target(&mut self, _t: f64) -> Vector3<f64> {
        self.get()
    }
}
