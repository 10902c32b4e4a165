//! A device behind a delayed channel, in loop ticks: the network between an operator and the
//! loop, simulated in process and deterministic, with the passivity ports of
//! [`crate::passivity`] at its two ends. What `run --delay-ms` uses, and how the stability of
//! force feedback under delay is tested without a network.
//!
//! Each tick the device's pose enters the uplink and the pose that entered `up` ticks ago
//! leaves it; the loop's force enters the downlink and the one that entered `down` ticks ago
//! is rendered. Every message carries its sender port's `E_in`, as over the network.

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::{Device, DeviceSample, ForceCommand, LinkReport};
use crate::feedback::ForceLimit;
use crate::passivity::{OperatorPort, RobotPort};

/// A device whose poses and forces are delayed by whole ticks.
pub struct Delayed {
    inner: Box<dyn Device>,
    up: VecDeque<Option<(DeviceSample, f64)>>,
    down: VecDeque<(ForceCommand, f64)>,
    operator: OperatorPort,
    robot: RobotPort,
    limit: ForceLimit,
    /// The operator side's newest handle velocity, m/s.
    velocity: Vector3<f64>,
    dt: f64,
}

impl Delayed {
    /// `inner` behind `up` ticks of pose delay and `down` ticks of force delay, ticking every
    /// `dt` s; the passivity controllers act if `passive` (the observers always run). The
    /// operator port clamps what it renders to `limit`.
    pub fn new(
        inner: Box<dyn Device>,
        (up, down): (usize, usize),
        dt: f64,
        passive: bool,
        limit: ForceLimit,
    ) -> Self {
        let mut up_line = VecDeque::with_capacity(up + 1);
        up_line.extend(std::iter::repeat_n(None, up));
        let mut down_line = VecDeque::with_capacity(down + 1);
        down_line.extend(std::iter::repeat_n((ForceCommand::default(), 0.0), down));
        Self {
            inner,
            up: up_line,
            down: down_line,
            operator: OperatorPort::new(passive),
            robot: RobotPort::new(passive),
            limit,
            velocity: Vector3::zeros(),
            dt,
        }
    }
}

impl Device for Delayed {
    fn poll(&mut self) -> Option<DeviceSample> {
        let polled = self.inner.poll();
        if let Some(s) = &polled {
            self.velocity = s.velocity;
        }
        self.up.push_back(polled.map(|s| (s, self.operator.e_in())));
        let (mut sample, e_in) = self.up.pop_front().flatten()?;
        sample.position = self.robot.position(sample.position, e_in, self.dt);
        Some(sample)
    }

    fn send(&mut self, command: &ForceCommand) {
        let force = command.rendered();
        self.robot.force(force);
        self.down.push_back((*command, self.robot.e_in()));
        let Some((arrived, e_in)) = self.down.pop_front() else {
            return;
        };
        let f = arrived.rendered();
        let rendered = self
            .operator
            .render(f, self.velocity, e_in, self.dt, &self.limit);
        self.inner.send(&ForceCommand {
            force: rendered,
            ..arrived
        });
    }

    fn transport_errors(&self) -> u64 {
        self.inner.transport_errors()
    }

    fn link(&self) -> Option<LinkReport> {
        Some(LinkReport {
            operator: Some(self.operator.energies()),
            robot: self.robot.energies(),
            ..LinkReport::default()
        })
    }
}
