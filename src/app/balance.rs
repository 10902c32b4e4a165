//! The thesis's balance task (3.5) as an environment, in Rust: the hopper with its pitch γ
//! free replays a trajectory, and an agent adds an offset to its two motor targets at 66.6 Hz
//! to keep it upright. It is the core that a Gymnasium environment of the Python package is to
//! wrap, and it steps the same simulator as every other command.
//!
//! - Observation, eq. 3.12, [`OBSERVATION`] values in this order (rad, rad/s, m, m/s, m/s²):
//!   traj(t) (2, the feedforward motor targets), q_u (2), q̇_u (2), q_a (2), q̇_a (2), the base
//!   height x_b,z, the base velocity (x, z), the base acceleration (x, z, as an IMU less
//!   gravity), γ, γ̇. TERMINAL is [`Step::terminated`].
//! - Action, eq. 3.13: two values in [−1, 1] (clipped), scaled to ±[`ACTION_RAD`] and added to
//!   the trajectory, eq. 3.14: q_d,a = traj(t) + q_RL, held for the agent's period
//!   ([`TICKS_PER_ACTION`] control ticks at 1 kHz; the hopper's motors run at 8 kHz within).
//! - Reward, eq. 3.15: R = exp(−½ ((γ − γ_d)/σ)²) / (σ √(2π)), σ = 0.4, γ_d = 0.
//! - Terminated when the base comes down to [`GROUND_M`] or |γ| ≥ 40° (the hardware's
//!   threshold, 3.5.3); truncated after [`SECONDS`].
//! - The feedforward trajectory of 3.5.2 by default ([`BalanceTask::thesis`]): the thesis's Θ0
//!   with d2 = −0.3 in the thesis's convention (+0.3 rad in ours, whose coefficients are
//!   negated, see `fit::trajectory::Trajectory::thesis`), started at t = 0.75 s.

use std::f64::consts::PI;

use crate::config::robot::HopperDescription;
use crate::config::RobotDescription;
use crate::fit::trajectory::{Theta, Trajectory};
use crate::replay::{Targets, TargetsError};
use crate::robot::sim::HopperSim;
use crate::robot::{Robot, RobotCommand, RobotError, RobotState};

/// Values in an observation (eq. 3.12).
pub const OBSERVATION: usize = 17;

/// The largest offset an action adds to a motor target, rad (3.5.1: ±0.2).
pub const ACTION_RAD: f64 = 0.2;

/// Control ticks per agent step: 1 kHz over 66.6 Hz.
pub const TICKS_PER_ACTION: u32 = 15;

/// σ of eq. 3.15.
pub const SIGMA: f64 = 0.4;

/// The base height at which the hopper has fallen, m: its hip down to the ground.
pub const GROUND_M: f64 = 0.05;

/// The pitch at which an episode ends, rad (40°, 3.5.3).
pub const MAX_GAMMA_RAD: f64 = 40.0 * PI / 180.0;

/// Episode length, s (Figure 3.27's 20 s).
pub const SECONDS: f64 = 20.0;

/// Eq. 3.15: the reward of a pitch `gamma` (γ_d = 0, σ = [`SIGMA`]).
pub fn reward(gamma: f64) -> f64 {
    (-0.5 * (gamma / SIGMA).powi(2)).exp() / (SIGMA * (2.0 * PI).sqrt())
}

/// What is balanced: the hopper (γ free) and the feedforward trajectory.
#[derive(Debug, Clone)]
pub struct BalanceTask {
    /// The hopper; its `body.gamma_locked` is set false.
    pub hopper: HopperDescription,
    /// The feedforward trajectory.
    pub trajectory: Trajectory,
    /// Θ it is played at.
    pub theta: Theta,
    /// Trajectory time at the episode's start, s.
    pub start_s: f64,
}

impl BalanceTask {
    /// 3.5.2's task on `hopper`: the thesis's Θ0 with d2 = −0.3 (thesis convention), from
    /// t = 0.75 s.
    pub fn thesis(mut hopper: HopperDescription) -> Self {
        hopper.body.gamma_locked = false;
        let trajectory = Trajectory::thesis();
        let mut theta = trajectory.theta.clone();
        theta.offset[1] = 0.3;
        Self {
            hopper,
            trajectory,
            theta,
            start_s: 0.75,
        }
    }
}

/// What an agent step returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The observation after it (eq. 3.12).
    pub observation: [f64; OBSERVATION],
    /// Eq. 3.15 at its end.
    pub reward: f64,
    /// The hopper fell (base down, or |γ| ≥ 40°).
    pub terminated: bool,
    /// The episode's time is up.
    pub truncated: bool,
}

/// Why the task could not be set up or stepped.
#[derive(Debug, thiserror::Error)]
pub enum BalanceError {
    /// The trajectory does not drive the hopper's two joints.
    #[error(transparent)]
    Targets(#[from] TargetsError),
    /// The simulation failed.
    #[error(transparent)]
    Robot(#[from] RobotError),
}

/// The balance environment: one episode at a time on a fresh simulated hopper.
pub struct BalanceEnv {
    task: BalanceTask,
    robot: HopperSim,
    /// Trajectory time, s.
    t: f64,
}

impl BalanceEnv {
    /// The environment of `task`, reset.
    pub fn new(task: BalanceTask) -> Result<Self, BalanceError> {
        let description = RobotDescription::Hopper(task.hopper.clone());
        Targets::new(&task.trajectory, &task.theta, &description)?;
        let robot = HopperSim::new(&task.hopper);
        let t = task.start_s;
        Ok(Self { task, robot, t })
    }

    /// Starts a new episode: a fresh hopper standing at its start pose; the first
    /// observation.
    pub fn reset(&mut self) -> [f64; OBSERVATION] {
        self.robot = HopperSim::new(&self.task.hopper);
        self.t = self.task.start_s;
        self.observe(self.robot.state())
    }

    /// The feedforward targets at trajectory time `t` (eq. 3.8; `BalanceEnv::new` checked
    /// that the trajectory drives both joints).
    fn feedforward(&self, t: f64) -> [f64; 2] {
        let mut q = [0.0; 2];
        self.task.trajectory.targets(t, &self.task.theta, &mut q);
        q
    }

    /// Eq. 3.12 of `state` at the current trajectory time.
    fn observe(&self, s: &RobotState) -> [f64; OBSERVATION] {
        let traj = self.feedforward(self.t);
        let b = &s.base;
        [
            traj[0],
            traj[1],
            s.q_u[0],
            s.q_u[1],
            s.qd_u[0],
            s.qd_u[1],
            s.q_a[0],
            s.q_a[1],
            s.qd_a[0],
            s.qd_a[1],
            b.position[1],
            b.velocity[0],
            b.velocity[1],
            b.acceleration[0],
            b.acceleration[1],
            b.gamma,
            b.gamma_rate,
        ]
    }

    /// One agent step: `action` (eq. 3.13, each in [−1, 1], clipped) added to the trajectory
    /// for [`TICKS_PER_ACTION`] ticks (eq. 3.14).
    pub fn step(&mut self, action: [f64; 2]) -> Result<Step, BalanceError> {
        let offset = action.map(|a| ACTION_RAD * a.clamp(-1.0, 1.0));
        let dt = self.robot.period();
        for _ in 0..TICKS_PER_ACTION {
            let q = self.feedforward(self.t);
            self.robot.command(&RobotCommand::targets(&[
                q[0] + offset[0],
                q[1] + offset[1],
            ]));
            self.robot.step()?;
            self.t += dt;
        }
        let s = *self.robot.state();
        let fell = s.base.position[1] <= GROUND_M || s.base.gamma.abs() >= MAX_GAMMA_RAD;
        Ok(Step {
            observation: self.observe(&s),
            reward: reward(s.base.gamma),
            terminated: fell,
            truncated: !fell && self.t - self.task.start_s >= SECONDS,
        })
    }

    /// The robot's state now.
    pub fn state(&self) -> &RobotState {
        self.robot.state()
    }
}
