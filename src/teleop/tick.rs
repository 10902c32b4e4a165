//! One control tick as a plain function of the loop's state:
//!
//! ```text
//! devices.poll → guard → mapping → robot.command, robot.step → feedback → clamp → devices.send → sample
//! ```
//!
//! [`Teleop::tick`] allocates nothing, takes no lock and does no I/O of its own (what a device
//! or robot does inside `poll`, `send` and `step` is theirs: shared memory for the shm kinds,
//! rapier for the simulated robots). The mapping is a planar leg per device (hopper, biped),
//! a pair of the quadruped's legs per device (`mapping::pairs`), or one device steering the
//! quadruped's CPG network, which the tick steps (`mapping::steer`).

use nalgebra::Vector3;

use crate::config::quadruped::DriveMode;
use crate::config::{DeviceDescription, RobotDescription};
use crate::device::{Device, ForceCommand, Guard, Guarded};
use crate::feedback::{
    BipedFeedback, DeviceMotion, Force, ForceLimit, HopperFeedback, MarginFeedback,
    QuadrupedFeedback,
};
use crate::gait::cpg::Steer;
use crate::kinematics::Side;
use crate::kinematics::{TwoLink, Vec2};
use crate::mapping::pairs::PairMapping;
use crate::mapping::steer::{SteerMapping, STAND_S};
use crate::mapping::LegMapping;
use crate::robot::sim::quadruped::CpgSource;
use crate::robot::{Robot, RobotCommand, RobotError, RobotState};
use crate::teleop::sample::Sample;

/// The feedback law of the robot being driven.
#[derive(Debug, Clone, Copy)]
enum Law {
    Hopper(HopperFeedback, TwoLink),
    Biped(BipedFeedback),
    /// The law and the legs each device drives.
    Quadruped(QuadrupedFeedback, [[usize; 2]; 2]),
    /// One device steering the quadruped's CPG gait.
    Margin(MarginFeedback),
}

/// How a device's pose becomes joint targets: one leg per device (hopper, biped), a pair of
/// legs per device (the quadruped), or one device steering the quadruped's CPG gait.
#[derive(Debug, Clone)]
enum Mapping {
    Leg(LegMapping),
    Pairs(PairMapping),
    /// Boxed: the network and its legs are most of the loop state.
    Cpg(Box<CpgDrive>),
}

/// The one-device drive's state: the handle's mapping, the gait it steers, the last steer a
/// live handle asked for and how much of it is left (1 while live; a silent handle's fades
/// to standing at its height over `mapping::steer::STAND_S`).
#[derive(Debug, Clone)]
struct CpgDrive {
    mapping: SteerMapping,
    cpg: CpgSource,
    last: Steer,
    left: f64,
}

/// The loop's state between ticks: mapping, feedback, guards and the held command.
#[derive(Debug, Clone)]
pub struct Teleop {
    mapping: Mapping,
    law: Law,
    legs: usize,
    guards: [Guard; 2],
    limits: [ForceLimit; 2],
    command: RobotCommand,
    sample: Sample,
    map_rejected: u64,
}

/// Why the loop could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// The robot needs a different number of devices.
    #[error("the {robot} needs {needed} device(s), {given} given")]
    DeviceCount {
        /// The robot's name.
        robot: String,
        /// Devices it needs (1 for the hopper and the quadruped's one-device drive, 2 for the
        /// biped and the quadruped's leg pairs).
        needed: usize,
        /// Devices given.
        given: usize,
    },
}

impl Teleop {
    /// The loop state for `robot` driven by devices of `devices`' descriptions (one for the
    /// hopper; left then right for the biped; the first pair's then the second's for the
    /// quadruped's leg pairs, one for its one-device drive), starting from the robot's current
    /// command.
    pub fn new(
        robot: &RobotDescription,
        devices: &[DeviceDescription],
        start: RobotCommand,
    ) -> Result<Self, SetupError> {
        let (mapping, law, legs) = match robot {
            RobotDescription::Hopper(d) => (
                Mapping::Leg(d.leg_mapping()),
                Law::Hopper(d.feedback(), d.leg.two_link()),
                1,
            ),
            RobotDescription::Biped(d) => {
                (Mapping::Leg(d.leg_mapping()), Law::Biped(d.feedback()), 2)
            }
            RobotDescription::Quadruped(d) => match d.mapping.drive {
                DriveMode::Pairs => {
                    let m = d.pair_mapping();
                    let law = Law::Quadruped(d.feedback(), m.pairs.legs());
                    (Mapping::Pairs(m), law, 2)
                }
                DriveMode::Cpg => {
                    let mut cpg = CpgSource::new(d.cpg_drive.preset.gait(), d);
                    let last = SteerMapping::stand(0.0);
                    cpg.steer(last);
                    let drive = CpgDrive {
                        mapping: d.steer_mapping(),
                        cpg,
                        last,
                        left: 0.0,
                    };
                    (
                        Mapping::Cpg(Box::new(drive)),
                        Law::Margin(d.margin_feedback()),
                        1,
                    )
                }
            },
        };
        if devices.len() != legs {
            return Err(SetupError::DeviceCount {
                robot: robot.name().to_string(),
                needed: legs,
                given: devices.len(),
            });
        }
        let pick = |i: usize| &devices[i.min(devices.len() - 1)];
        Ok(Self {
            mapping,
            law,
            legs,
            guards: [Guard::new(pick(0)), Guard::new(pick(1))],
            limits: [pick(0).force_limit(), pick(1).force_limit()],
            command: start,
            sample: Sample {
                devices: legs,
                q_da: start.q_d,
                ..Sample::default()
            },
            map_rejected: 0,
        })
    }

    /// The guards' and the mapping's counts since the start: (stale device-ticks, rejected).
    pub fn totals(&self) -> (u64, u64) {
        let guards = &self.guards[..self.legs];
        (
            guards.iter().map(|g| g.stale_ticks).sum(),
            guards.iter().map(|g| g.rejected).sum::<u64>() + self.map_rejected,
        )
    }

    /// Runs one tick at loop time `t` with period `dt`: reads the devices, commands and steps
    /// the robot, sends the forces. On a robot error the devices have been sent zero force.
    pub fn tick(
        &mut self,
        t: f64,
        dt: f64,
        devices: &mut [Box<dyn Device>],
        robot: &mut dyn Robot,
    ) -> Result<&Sample, RobotError> {
        let gamma = robot.state().base.gamma;
        let mut live = [None; 2];
        for (i, device) in devices.iter_mut().enumerate().take(self.legs) {
            let guarded = self.guards[i].update(device.poll(), t, dt);
            let trace = &mut self.sample.device[i];
            trace.live = false;
            if let Guarded::Live {
                position,
                measured,
                velocity,
                pose_seq,
            } = guarded
            {
                trace.position = measured;
                trace.velocity = velocity;
                let leg = &mut self.sample.leg[i];
                let q_d = &mut self.command.q_d;
                let mapped = match &mut self.mapping {
                    Mapping::Leg(m) => m.map(position, gamma).ok().map(|targets| {
                        let j = 3 * i;
                        q_d[j] = targets.q_da[0];
                        q_d[j + 1] = targets.q_da[1];
                        if let Some(ankle) = targets.ankle {
                            q_d[j + 2] = ankle;
                        }
                        leg.x_in = targets.x_in;
                        leg.x_sat = targets.x_sat;
                        leg.q_sat = targets.q_sat;
                        leg.delta = targets.delta;
                    }),
                    // A pair's trace is its first leg's, in the sagittal plane (its twelve
                    // joint targets are in q_da).
                    Mapping::Pairs(m) => m.map(i, position).ok().map(|targets| {
                        for t in targets.legs {
                            q_d[3 * t.leg..3 * t.leg + 3].copy_from_slice(t.q.as_slice());
                        }
                        let sagittal = |x: Vector3<f64>| Vec2::new(x[0], x[2]);
                        leg.x_in = sagittal(targets.x_in);
                        leg.x_sat = sagittal(targets.x_sat);
                        let q = targets.legs[0].q;
                        leg.q_sat = Vec2::new(q[1], q[2]);
                        leg.delta = 0.0;
                    }),
                    // The handle's pose steers; the gait's targets follow below.
                    Mapping::Cpg(drive) => drive.mapping.steer(position).ok().map(|steer| {
                        (drive.last, drive.left) = (steer, 1.0);
                        drive.cpg.steer(steer);
                        leg.x_in = Vec2::new(position[0], position[2]);
                    }),
                };
                match mapped {
                    Some(()) => {
                        trace.live = true;
                        live[i] = Some((pose_seq, velocity));
                    }
                    None => self.map_rejected += 1,
                }
            }
        }
        if let Mapping::Cpg(drive) = &mut self.mapping {
            if live[0].is_none() {
                drive.left = (drive.left - dt / STAND_S).max(0.0);
                let last = &drive.last;
                let faded = SteerMapping::fade(last, drive.left, last.height_m);
                drive.cpg.steer(faded);
            }
            let q = drive.cpg.at(t, robot.state());
            let n = self.command.q_d.len().min(q.len());
            self.command.q_d[..n].copy_from_slice(&q[..n]);
        }
        robot.command(&self.command);
        let state = match robot.step() {
            Ok(state) => *state,
            Err(e) => {
                release(devices);
                return Err(e);
            }
        };
        for (i, device) in devices.iter_mut().enumerate().take(self.legs) {
            let command = match live[i] {
                Some((pose_seq, velocity)) => {
                    let motion = DeviceMotion {
                        position: self.sample.device[i].position,
                        velocity,
                    };
                    let (force, f_ext) = self.feedback(i, &state, &motion);
                    self.sample.leg[i].f_ext = f_ext;
                    ForceCommand {
                        force,
                        pose_seq,
                        enable: true,
                    }
                }
                None => ForceCommand::default(),
            };
            self.sample.device[i].force = command.force;
            device.send(&command);
        }
        self.sample.t = t;
        self.sample.q_da = self.command.q_d;
        self.sample.robot = state;
        Ok(&self.sample)
    }

    /// The force for device `i` and the foot force it is based on; zero (and counted as
    /// rejected) if a signal was not finite.
    fn feedback(&mut self, i: usize, state: &RobotState, motion: &DeviceMotion) -> (Force, Vec2) {
        let limit = self.limits[i];
        let result = match self.law {
            Law::Hopper(law, leg) => {
                let signals = state.hopper_signals();
                let f_ext = law.foot_force(&leg, signals.q_u, signals.tau_j);
                law.force(&leg, &signals, motion, limit).map(|f| (f, f_ext))
            }
            Law::Biped(law) => {
                let side = if i == 0 { Side::Left } else { Side::Right };
                let foot = state.foot[side.index()].force;
                law.force(side, &state.biped_signals(), motion, limit)
                    .map(|f| (f, foot))
            }
            Law::Quadruped(law, pairs) => {
                let [a, b] = pairs[i];
                let pair_force = state.foot[a].force + state.foot[b].force;
                law.force(i, &state.quadruped_signals(pairs), motion, limit)
                    .map(|f| (f, pair_force))
            }
            Law::Margin(law) => law
                .force(&state.margin_signals(), motion, limit)
                .map(|f| (f, Vec2::zeros())),
        };
        result.unwrap_or_else(|_| {
            self.map_rejected += 1;
            (Vector3::zeros(), Vec2::zeros())
        })
    }
}

/// Sends every device zero force with `enable` off: what the loop does when it stops.
pub fn release(devices: &mut [Box<dyn Device>]) {
    for device in devices.iter_mut() {
        device.send(&ForceCommand::default());
    }
}
