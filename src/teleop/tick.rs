//! One control tick as a plain function of the loop's state:
//!
//! ```text
//! devices.poll → guard → mapping → robot.command, robot.step → feedback → clamp → devices.send → sample
//! ```
//!
//! [`Teleop::tick`] allocates nothing, takes no lock and does no I/O of its own (what a device
//! or robot does inside `poll`, `send` and `step` is theirs: shared memory for the shm kinds,
//! rapier2d for the simulated robots).

use nalgebra::Vector3;

use crate::config::{DeviceDescription, NotTeleoperated, RobotDescription};
use crate::device::{Device, ForceCommand, Guard, Guarded};
use crate::feedback::{BipedFeedback, DeviceMotion, Force, ForceLimit, HopperFeedback};
use crate::kinematics::Side;
use crate::kinematics::{TwoLink, Vec2};
use crate::mapping::LegMapping;
use crate::robot::{Robot, RobotCommand, RobotError, RobotState};
use crate::teleop::sample::Sample;

/// The feedback law of the robot being driven.
#[derive(Debug, Clone, Copy)]
enum Law {
    Hopper(HopperFeedback, TwoLink),
    Biped(BipedFeedback),
}

/// The loop's state between ticks: mapping, feedback, guards and the held command.
#[derive(Debug, Clone)]
pub struct Teleop {
    mapping: LegMapping,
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
        /// Devices it needs (1 for the hopper, 2 for the biped).
        needed: usize,
        /// Devices given.
        given: usize,
    },
    /// The robot is not one a device drives.
    #[error(transparent)]
    NotTeleoperated(#[from] NotTeleoperated),
}

impl Teleop {
    /// The loop state for `robot` driven by devices of `devices`' descriptions (one for the
    /// hopper; left then right for the biped), starting from the robot's current command.
    pub fn new(
        robot: &RobotDescription,
        devices: &[DeviceDescription],
        start: RobotCommand,
    ) -> Result<Self, SetupError> {
        let mapping = robot.leg_mapping()?;
        let (law, legs) = match robot {
            RobotDescription::Hopper(d) => (Law::Hopper(d.feedback(), d.leg.two_link()), 1),
            RobotDescription::Biped(d) => (Law::Biped(d.feedback()), 2),
            RobotDescription::Quadruped(d) => {
                return Err(NotTeleoperated {
                    robot: d.name.clone(),
                }
                .into())
            }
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
                match self.mapping.map(position, gamma) {
                    Ok(targets) => {
                        trace.live = true;
                        let j = 3 * i;
                        self.command.q_d[j] = targets.q_da[0];
                        self.command.q_d[j + 1] = targets.q_da[1];
                        if let Some(ankle) = targets.ankle {
                            self.command.q_d[j + 2] = ankle;
                        }
                        let leg = &mut self.sample.leg[i];
                        leg.x_in = targets.x_in;
                        leg.x_sat = targets.x_sat;
                        leg.q_sat = targets.q_sat;
                        leg.delta = targets.delta;
                        live[i] = Some((pose_seq, velocity));
                    }
                    Err(_) => self.map_rejected += 1,
                }
            }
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
