//! Robots: what the control loop drives, behind one interface ([`Robot`]).
//!
//! A robot takes a [`RobotCommand`] (motor-position targets q_da for the hopper, link-side
//! targets for the biped), advances one control period per [`Robot::step`] and reports a
//! [`RobotState`]: every signal the mapping and feedback code and the recorder read. The
//! simulated robots live in [`sim`]; an external robot over shared memory (`crate::shm::robot`)
//! implements the same trait. Commands and states are fixed-size and `Copy`, so handing them
//! over allocates nothing (rapier2d does allocate a few small blocks inside the simulated
//! robots' step).

pub mod figure;
pub mod sim;

use serde::Serialize;

use crate::feedback::{BipedSignals, HopperSignals};
use crate::kinematics::Vec2;

/// The most joints any robot has (the biped's six).
pub const MAX_JOINTS: usize = 6;

/// Targets for the robot's joints, in its joint coordinates (rad): the hopper's two coupled
/// motor positions q_da, or the biped's six serial link-side positions q_d,u (hip, knee, ankle
/// left, then right). Entries past the robot's joint count are ignored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotCommand {
    /// The targets, rad.
    pub q_d: [f64; MAX_JOINTS],
    /// With `false` the motors are unpowered (zero motor torque): the robot goes limp.
    pub enabled: bool,
}

impl RobotCommand {
    /// Powered targets for the first `q.len()` joints.
    pub fn targets(q: &[f64]) -> Self {
        let mut q_d = [0.0; MAX_JOINTS];
        q_d[..q.len()].copy_from_slice(q);
        Self { q_d, enabled: true }
    }
}

/// The base's pose, velocity and acceleration in the world frame W (x forward, z up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BaseState {
    /// x_b: the base frame's origin (the hip), m.
    pub position: Vec2,
    /// ẋ_b, m/s.
    pub velocity: Vec2,
    /// ẍ_b, m/s²: the mean over the last control period (what an IMU on the base measures,
    /// with gravity added; thesis 3.2, figures 3.13, 3.16, 3.17).
    pub acceleration: Vec2,
    /// γ: the base's pitch, rad, positive from −z towards +x (like the joint angles).
    pub gamma: f64,
    /// γ̇, rad/s.
    pub gamma_rate: f64,
}

/// One foot's contact and position.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootState {
    /// Whether the foot touches the ground.
    pub contact: bool,
    /// The ground's force on the foot in W (x, z), N.
    pub force: Vec2,
    /// x_f: the foot point (hopper: foot tip; biped: ankle joint) in the base frame B, m.
    pub in_base: Vec2,
    /// The same point in W, m.
    pub in_world: Vec2,
    /// Height of the foot's lowest point above the ground, m (0 in contact).
    pub clearance: f64,
}

impl BaseState {
    /// The recordings' column names of [`BaseState::to_array`]'s values.
    pub const COLUMNS: [&'static str; 8] = crate::recording::BASE;

    /// x, z, ẋ, ż, ẍ, z̈, γ, γ̇: the order the wire format and the recordings use.
    pub fn to_array(&self) -> [f64; 8] {
        [
            self.position[0],
            self.position[1],
            self.velocity[0],
            self.velocity[1],
            self.acceleration[0],
            self.acceleration[1],
            self.gamma,
            self.gamma_rate,
        ]
    }

    /// The inverse of [`BaseState::to_array`].
    pub fn from_array(b: [f64; 8]) -> Self {
        Self {
            position: Vec2::new(b[0], b[1]),
            velocity: Vec2::new(b[2], b[3]),
            acceleration: Vec2::new(b[4], b[5]),
            gamma: b[6],
            gamma_rate: b[7],
        }
    }
}

impl FootState {
    /// contact (0/1), f_x, f_z, x_B, z_B, x_W, z_W, clearance: the order the wire format and
    /// the recordings use.
    pub fn to_array(&self) -> [f64; 8] {
        [
            f64::from(u8::from(self.contact)),
            self.force[0],
            self.force[1],
            self.in_base[0],
            self.in_base[1],
            self.in_world[0],
            self.in_world[1],
            self.clearance,
        ]
    }

    /// The inverse of [`FootState::to_array`].
    pub fn from_array(f: [f64; 8]) -> Self {
        Self {
            contact: f[0] != 0.0,
            force: Vec2::new(f[1], f[2]),
            in_base: Vec2::new(f[3], f[4]),
            in_world: Vec2::new(f[5], f[6]),
            clearance: f[7],
        }
    }
}

/// Everything a robot reports after a step. Joint arrays hold `joints` valid entries.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Time since the robot started, s.
    pub t: f64,
    /// Number of valid joint entries (2 or 6).
    pub joints: usize,
    /// q_a, motor positions, rad.
    pub q_a: [f64; MAX_JOINTS],
    /// q̇_a, motor velocities, rad/s.
    pub qd_a: [f64; MAX_JOINTS],
    /// q_u, link positions, rad (hopper: coupled; biped: serial).
    pub q_u: [f64; MAX_JOINTS],
    /// q̇_u, link velocities, rad/s.
    pub qd_u: [f64; MAX_JOINTS],
    /// τ_j = K (q_a − q_u), spring torques, N m.
    pub tau_j: [f64; MAX_JOINTS],
    /// Eq. 3.11's integral since the robot started, J: E = ∫ Σ_j τ_j q̇_a,j dt, the motors'
    /// mechanical output into the springs, integrated by the robot at the rate its motors are
    /// integrated or servoed (not from the control ticks' samples). Energy over an interval is
    /// the difference of two states' values.
    pub energy: f64,
    /// The base.
    pub base: BaseState,
    /// Number of valid feet (1 or 2).
    pub feet: usize,
    /// Per foot, indexed like [`crate::kinematics::Side`] (the hopper's one foot is index 0).
    pub foot: [FootState; 2],
    /// The robot's centre of mass in W, m.
    pub com: Vec2,
    /// The centre of mass in B, m.
    pub com_in_base: Vec2,
}

impl RobotState {
    /// What the hopper's feedback law (eq. 3.5/3.6) reads.
    pub fn hopper_signals(&self) -> HopperSignals {
        HopperSignals {
            q_u: Vec2::new(self.q_u[0], self.q_u[1]),
            tau_j: Vec2::new(self.tau_j[0], self.tau_j[1]),
        }
    }

    /// What the biped's feedback law (eq. 4.7–4.9) reads.
    pub fn biped_signals(&self) -> BipedSignals {
        BipedSignals {
            com_x: self.com_in_base[0],
            foot_x: [self.foot[0].in_base[0], self.foot[1].in_base[0]],
            f_z: [self.foot[0].force[1], self.foot[1].force[1]],
        }
    }
}

/// Why a robot could not step.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The simulation diverged: a quantity became non-finite or left its plausible range.
    #[error("simulation diverged at tick {tick} (t = {t} s): {quantity} = {value}")]
    Diverged {
        /// The control tick at which it was seen.
        tick: u64,
        /// Sim time, s.
        t: f64,
        /// The quantity's name (`q_u_2`, `base_vz`, …).
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// An external robot did not answer a command in time (it may be restarting: the loop
    /// holds, sends no force and tries again next tick).
    #[error("the external robot did not answer command {seq} within {waited:?}")]
    Unresponsive {
        /// The command's seq.
        seq: u64,
        /// How long the loop waited.
        waited: std::time::Duration,
    },
}

/// A robot the control loop can drive: simulated or external, the loop cannot tell.
pub trait Robot {
    /// Number of joints (2 for the hopper, 6 for the biped).
    fn joints(&self) -> usize;
    /// The control period, s: one [`Robot::step`] advances this much.
    fn period(&self) -> f64;
    /// Sets the targets the next steps track.
    fn command(&mut self, command: &RobotCommand);
    /// Advances one control period; on divergence the state is left as it was before.
    fn step(&mut self) -> Result<&RobotState, RobotError>;
    /// The state after the latest step.
    fn state(&self) -> &RobotState;
    /// The energy ledger after the latest step, where the robot keeps one (the simulators);
    /// `None` for robots that cannot (hardware, external robots).
    fn ledger(&self) -> Option<Ledger> {
        None
    }
}

/// Where a simulated robot's energy went since it started, J: what the motors put in, what is
/// stored now, and every loss. An interval's balance is the difference of two ledgers
/// ([`Ledger::since`]); it closes when `motor_work − Δstored − losses` ([`Ledger::residual`])
/// is small against `motor_work`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Ledger {
    /// Input: ∫ Σ u q̇_a dt, the motor torques (servo or ESπ, after the limit) times the motor
    /// speeds.
    pub motor_work: f64,
    /// Eq. 3.11: ∫ Σ τ_j q̇_a dt, what the motors pass on to the springs (the thesis's E).
    pub spring_input: f64,
    /// The positive part of that integrand alone, ∫ Σ max(0, τ_j q̇_a) dt: what E would be if
    /// the springs' returns were not credited (motors that cannot take energy back).
    pub spring_input_positive: f64,
    /// Stored: Σ ½ b q̇_a², the motors' kinetic energy.
    pub motor_kinetic: f64,
    /// Stored: Σ ½ K (q_a − q_u)², the springs' elastic energy.
    pub spring: f64,
    /// Stored: the links' and base's kinetic energy (the boom's effective mass included).
    pub kinetic: f64,
    /// Stored: the robot's potential energy in gravity.
    pub potential: f64,
    /// Stored: the foot pads' springs on the ground.
    pub pads: f64,
    /// Loss: ∫ −Q_a q̇_a dt, the motors' Coulomb and viscous friction.
    pub motor_friction: f64,
    /// Loss: ∫ D (q̇_a − q̇_u)² dt, the springs' structural damping.
    pub spring_damping: f64,
    /// Loss: what the ground's normal forces take out of the feet and do not keep in the pads'
    /// springs (impacts, the pads' damping).
    pub contact: f64,
    /// Loss: the same of the ground's friction (slip, the pads' tangential damping).
    pub slip: f64,
    /// Loss of the integration, not of the robot: the work rapier's joints take out of the links
    /// (their constraints, solved once per step, are not ideal).
    pub joints: f64,
}

impl Ledger {
    /// The sum of the stored parts.
    pub fn stored(&self) -> f64 {
        self.motor_kinetic + self.spring + self.kinetic + self.potential + self.pads
    }

    /// A simulator's ledger whose `contact` and `slip` hold minus the ground's work on the
    /// feet so far, completed with the pads' spring energy now (normal, tangential per pad):
    /// a pad's loss is the work it took less what its springs still hold.
    pub fn with_pads(self, pads: &[(f64, f64)]) -> Self {
        let normal: f64 = pads.iter().map(|p| p.0).sum();
        let tangential: f64 = pads.iter().map(|p| p.1).sum();
        Self {
            pads: normal + tangential,
            contact: self.contact - normal,
            slip: self.slip - tangential,
            ..self
        }
    }

    /// The sum of the losses.
    pub fn losses(&self) -> f64 {
        self.motor_friction + self.spring_damping + self.contact + self.slip + self.joints
    }

    /// The flows from `earlier` to this ledger, the stored parts as their changes.
    pub fn since(&self, earlier: &Ledger) -> Ledger {
        Ledger {
            motor_work: self.motor_work - earlier.motor_work,
            spring_input: self.spring_input - earlier.spring_input,
            spring_input_positive: self.spring_input_positive - earlier.spring_input_positive,
            motor_kinetic: self.motor_kinetic - earlier.motor_kinetic,
            spring: self.spring - earlier.spring,
            kinetic: self.kinetic - earlier.kinetic,
            potential: self.potential - earlier.potential,
            pads: self.pads - earlier.pads,
            motor_friction: self.motor_friction - earlier.motor_friction,
            spring_damping: self.spring_damping - earlier.spring_damping,
            contact: self.contact - earlier.contact,
            slip: self.slip - earlier.slip,
            joints: self.joints - earlier.joints,
        }
    }

    /// What the balance leaves unexplained: motor work − stored − losses (of a ledger
    /// [`since`](Ledger::since) another, whose stored parts are changes). It is the
    /// integrators' own error.
    pub fn residual(&self) -> f64 {
        self.motor_work - self.stored() - self.losses()
    }
}
