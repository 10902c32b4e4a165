//! The sample record the loop hands out every tick, and the bounded lock-free queue it goes
//! through to the recorder and the viewers (drop and count when full: the loop never waits).

use std::sync::atomic::{AtomicU64, Ordering};

use crossbeam_queue::ArrayQueue;
use nalgebra::Vector3;

use crate::kinematics::Vec2;
use crate::robot::{RobotState, MAX_JOINTS};

/// One device's part of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeviceTrace {
    /// x_do as measured, m.
    pub position: Vector3<f64>,
    /// ẋ_do, m/s.
    pub velocity: Vector3<f64>,
    /// f_Ω sent, N (zero while stale).
    pub force: Vector3<f64>,
    /// Whether the device had a fresh, valid sample this tick.
    pub live: bool,
}

/// One leg's mapping chain in a sample (eq. 3.2–3.4).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegTrace {
    /// x_in, m in B.
    pub x_in: Vec2,
    /// x_sat, m in B.
    pub x_sat: Vec2,
    /// q_sat, rad.
    pub q_sat: Vec2,
    /// δ, rad.
    pub delta: f64,
    /// f_ext: the estimated (hopper, eq. 3.5) or measured (biped) force on the foot, N in B.
    pub f_ext: Vec2,
}

/// Everything one tick did: the signals a recording holds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Loop time, s.
    pub t: f64,
    /// When the tick woke, CLOCK_MONOTONIC ns (system-wide: a viewer in another process can
    /// measure how late a sample reaches it).
    pub woke_ns: u64,
    /// Number of valid devices and legs (1 or 2).
    pub devices: usize,
    /// Per device / leg.
    pub device: [DeviceTrace; 2],
    /// Per leg.
    pub leg: [LegTrace; 2],
    /// The command sent to the robot, rad.
    pub q_da: [f64; MAX_JOINTS],
    /// The robot's state after the step.
    pub robot: RobotState,
}

/// The bounded queue between the loop (producer) and one consumer.
#[derive(Debug)]
pub struct SampleQueue {
    queue: ArrayQueue<Sample>,
    dropped: AtomicU64,
}

impl SampleQueue {
    /// A queue holding up to `capacity` samples.
    pub fn new(capacity: usize) -> Self {
        Self {
            queue: ArrayQueue::new(capacity),
            dropped: AtomicU64::new(0),
        }
    }

    /// Offers a sample; if the queue is full it is dropped and counted. Never blocks.
    pub fn push(&self, sample: Sample) -> bool {
        let accepted = self.queue.push(sample).is_ok();
        if !accepted {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        accepted
    }

    /// Takes the oldest sample, if any.
    pub fn pop(&self) -> Option<Sample> {
        self.queue.pop()
    }

    /// Samples dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}
