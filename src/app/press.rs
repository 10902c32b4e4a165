//! The stability experiment of force feedback under delay: a scripted operator presses the
//! hopper's foot into the ground through a delayed channel (`crate::device::delayed`) and
//! holds it there, with and without the passivity controllers. Deterministic: the sim clock,
//! the simulated hopper and the virtual device with its hand, tick by tick.
//!
//! What it shows is what the operator would feel: the handle's height, the force rendered and
//! the operator port's observer (the energy the channel may still hand out; below zero it has
//! generated energy).

use std::cell::Cell;
use std::rc::Rc;

use nalgebra::Vector3;
use serde::Serialize;

use crate::config::{DeviceDescription, RobotDescription};
use crate::device::delayed::Delayed;
use crate::device::operator::Operator;
use crate::device::virtual_device::{Drive, Hand, VirtualDevice};
use crate::device::{Device, DeviceSample, ForceCommand};
use crate::robot::sim::simulate;
use crate::robot::RobotCommand;
use crate::teleop::tick::{SetupError, Teleop};

/// The hand's path: down by `depth` over `ramp` s from the device's zero, then held.
#[derive(Debug, Clone, Copy)]
struct Press {
    depth: f64,
    ramp: f64,
}

impl Operator for Press {
    fn target(&mut self, t: f64) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, -self.depth * (t / self.ramp).min(1.0))
    }
}

/// The operator's side of the channel, watched: the handle's height as it moves.
struct Watched {
    inner: VirtualDevice,
    height: Rc<Cell<f64>>,
}

impl Device for Watched {
    fn poll(&mut self) -> Option<DeviceSample> {
        let sample = self.inner.poll();
        if let Some(s) = &sample {
            self.height.set(s.position[2]);
        }
        sample
    }

    fn send(&mut self, command: &ForceCommand) {
        self.inner.send(command);
    }
}

/// One press.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressSpec {
    /// Round-trip delay, s (half each way).
    pub delay: f64,
    /// Whether the passivity controllers act.
    pub passive: bool,
    /// How far the hand goes down, m.
    pub depth: f64,
    /// Over how long, s.
    pub ramp: f64,
    /// Loop time, s.
    pub seconds: f64,
}

/// What a press looked like, one row per tick.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PressTrace {
    /// Loop time, s.
    pub t: Vec<f64>,
    /// The handle's height z in Ω, m.
    pub handle_z: Vec<f64>,
    /// The operator port's observer after the tick, J.
    pub observed: Vec<f64>,
    /// The energy the whole channel has generated so far (out minus in at both ports), J.
    pub generated: Vec<f64>,
}

impl PressTrace {
    /// The handle's peak-to-peak height over the last `seconds`, m: how much it still moves.
    pub fn swing(&self, seconds: f64) -> f64 {
        self.swing_of(self.t.len(), seconds)
    }

    /// [`PressTrace::swing`] of the first `rows` rows.
    fn swing_of(&self, rows: usize, seconds: f64) -> f64 {
        let (t, z) = (&self.t[..rows], &self.handle_z[..rows]);
        let end = t.last().copied().unwrap_or(0.0);
        let tail = t
            .iter()
            .zip(z)
            .filter(|(t, _)| **t >= end - seconds)
            .map(|(_, z)| *z);
        let (lo, hi) = tail.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), z| {
            (lo.min(z), hi.max(z))
        });
        if hi >= lo {
            hi - lo
        } else {
            0.0
        }
    }

    /// The lowest the operator port's observer went, J.
    pub fn observed_min(&self) -> f64 {
        self.observed.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// The figures of this trace.
    pub fn figure(&self, passive: bool) -> PressFigure {
        let seconds = self.t.last().map_or(0, |t| (t + 1e-9).ceil() as usize);
        let mut generated = Vec::new();
        let mut swing = Vec::new();
        for s in 1..=seconds {
            let end = self.t.partition_point(|t| *t < s as f64);
            generated.push(
                self.generated
                    .get(end.saturating_sub(1))
                    .copied()
                    .unwrap_or(0.0),
            );
            swing.push(self.swing_of(end, 1.0));
        }
        PressFigure {
            passive,
            observed_min_j: self.observed_min(),
            generated_j: generated,
            swing_m: swing,
        }
    }
}

impl PressSpec {
    /// The experiment the bench draws and the tests check: the hand pressed 30 mm into the
    /// ground over 0.5 s through a 100 ms round trip, for `seconds`.
    pub fn standard(passive: bool, seconds: f64) -> Self {
        Self {
            delay: 0.1,
            passive,
            depth: 0.03,
            ramp: 0.5,
            seconds,
        }
    }
}

/// Runs one press of `robot` (a hopper) with a device of `model`.
pub fn press(
    robot: &RobotDescription,
    model: &DeviceDescription,
    spec: &PressSpec,
) -> Result<PressTrace, SetupError> {
    let rate = robot.control_rate_hz();
    let dt = 1.0 / rate;
    let hand = Press {
        depth: spec.depth,
        ramp: spec.ramp,
    };
    let height = Rc::new(Cell::new(0.0));
    let handle = Watched {
        inner: VirtualDevice::new(model, Box::new(hand), Drive::Hand(Hand::default()), dt),
        height: Rc::clone(&height),
    };
    let each_way = (spec.delay / 2.0 * rate).round() as usize;
    let mut devices: Vec<Box<dyn Device>> = vec![Box::new(Delayed::new(
        Box::new(handle),
        (each_way, each_way),
        dt,
        spec.passive,
        model.force_limit(),
    ))];
    let mut sim = simulate(robot);
    let start = RobotCommand {
        q_d: sim.state().q_a,
        enabled: true,
    };
    let mut teleop = Teleop::new(robot, std::slice::from_ref(model), start)?;
    let ticks = (spec.seconds * rate).round() as usize;
    let mut trace = PressTrace::default();
    for k in 0..ticks {
        let t = k as f64 * dt;
        if teleop.tick(t, dt, &mut devices, sim.as_mut()).is_err() {
            break;
        }
        if let Some(link) = devices[0].link() {
            let op = link.operator.unwrap_or_default();
            trace.t.push(t);
            trace.handle_z.push(height.get());
            trace.observed.push(op.observed);
            trace
                .generated
                .push(op.e_out + link.robot.e_out - op.e_in - link.robot.e_in);
        }
    }
    Ok(trace)
}

/// How a press went, in figures: the experiment's summary and its plots.
#[derive(Debug, Clone, Serialize)]
pub struct PressFigure {
    /// Whether the controllers acted.
    pub passive: bool,
    /// The lowest the operator port's observer went, J.
    pub observed_min_j: f64,
    /// The energy the channel had generated at the end of each second, J.
    pub generated_j: Vec<f64>,
    /// The handle's peak-to-peak height over each second, m.
    pub swing_m: Vec<f64>,
}

/// One plot: its file name, title, y label and the series it shows.
type Panel = (
    &'static str,
    &'static str,
    &'static str,
    fn(&PressTrace) -> &[f64],
);

/// Plots of a press without (`free`) and with (`passive`) the controllers, as SVG: the
/// handle's height, the operator port's observer, and the energy the channel generated.
pub fn plots(free: &PressTrace, passive: &PressTrace) -> Vec<(&'static str, String)> {
    use crate::plot::{chart, Line};
    // Every 10th tick (100 Hz at 1 kHz): the swing is a few Hz, and the files stay small.
    let series = |trace: &PressTrace, ys: &[f64]| -> Vec<(f64, f64)> {
        trace
            .t
            .iter()
            .copied()
            .zip(ys.iter().copied())
            .step_by(10)
            .collect()
    };
    let pair = |title: &str, y: &str, a: Vec<(f64, f64)>, b: Vec<(f64, f64)>| {
        chart(
            title,
            "t (s)",
            y,
            &[
                Line {
                    name: "without the controllers",
                    points: &a,
                    colour: "#c0392b",
                    dashed: false,
                },
                Line {
                    name: "with the controllers",
                    points: &b,
                    colour: "#2471a3",
                    dashed: false,
                },
            ],
            None,
            false,
        )
    };
    let panels: [Panel; 3] = [
        (
            "press-handle.svg",
            "Handle height, foot pressed into the ground, 100 ms round trip",
            "z (m)",
            |t| &t.handle_z,
        ),
        (
            "press-observer.svg",
            "Operator port's passivity observer",
            "W (J)",
            |t| &t.observed,
        ),
        (
            "press-generated.svg",
            "Energy the channel generated (out minus in, both ports)",
            "E (J)",
            |t| &t.generated,
        ),
    ];
    panels
        .into_iter()
        .map(|(name, title, y, pick)| {
            let (a, b) = (series(free, pick(free)), series(passive, pick(passive)));
            (name, pair(title, y, a, b))
        })
        .collect()
}
