//! Simulated robots: the elastic hopper ([`HopperSim`]) and the biped C-Runner ([`BipedSim`])
//! on rapier2d, the quadruped ([`quadruped::QuadrupedRobot`]) on rapier3d. rapier2d integrates the rigid links and the ground contact; the motor side
//! and the springs of the series elastic actuators are telerun's own code ([`actuator`]).
//!
//! Both are deterministic: the same description and commands give bit-identical states
//! (single-threaded rapier, no clocks, no randomness).

pub mod actuator;
pub mod biped;
pub mod contact;
pub mod exercise;
pub mod hopper;
pub mod quadruped;
pub mod world;

pub use biped::BipedSim;
pub use hopper::{HopperSim, HopperStart};

use crate::config::RobotDescription;
use crate::kinematics::{wrap_angle, Vec2};
use crate::robot::{Robot, RobotError, RobotState, MAX_JOINTS};

/// The simulated robot a description stands for.
pub fn simulate(description: &RobotDescription) -> Box<dyn Robot + Send> {
    match description {
        RobotDescription::Hopper(d) => Box::new(HopperSim::new(d)),
        RobotDescription::Biped(d) => Box::new(BipedSim::new(d)),
        RobotDescription::Quadruped(d) => Box::new(quadruped::QuadrupedRobot::new(d)),
    }
}

/// Fills the joint arrays of `state` from the motors and the links.
pub(crate) fn fill_joints(
    state: &mut RobotState,
    motors: &[actuator::Motor],
    params: &[actuator::MotorParams],
    q_u: &[f64],
    qd_u: &[f64],
) {
    for (j, (motor, p)) in motors.iter().zip(params).enumerate() {
        state.q_a[j] = motor.q;
        state.qd_a[j] = motor.qd;
        state.q_u[j] = q_u[j];
        state.qd_u[j] = qd_u[j];
        state.tau_j[j] = p.spring_torque(motor, q_u[j], qd_u[j]);
    }
}

/// Moves the continuous angle `q` to `wrapped` (an angle known only modulo 2π, as rapier's
/// rotations are), by the shortest way: link angles stay continuous across ±π, so that a
/// spring's deflection q_a − q_u never steps by 2π (a biped's leg folded past π once met a
/// 2πK ≈ 3500 N m step of its spring torque and flew apart).
pub(crate) fn follow_angle(q: &mut f64, wrapped: f64) {
    *q += wrap_angle(wrapped - *q);
}

/// Rotates a vector by `angle` (rad, counter-clockwise in the x–z plane).
pub fn rotate(v: Vec2, angle: f64) -> Vec2 {
    let (s, c) = angle.sin_cos();
    Vec2::new(c * v[0] - s * v[1], s * v[0] + c * v[1])
}

/// Divergence detection: every state value finite and within a range no sane robot leaves.
pub(crate) struct Diverge;

impl Diverge {
    /// Largest plausible |velocity| of the base, m/s.
    const SPEED: f64 = 50.0;
    /// Largest plausible |angular rate| of a motor or link, rad/s.
    const RATE: f64 = 1e3;
    /// Largest plausible |spring torque|, N m.
    const TORQUE: f64 = 1e5;
    /// Largest plausible |position|, m or rad.
    const POSITION: f64 = 1e4;

    /// The first quantity of `state` that is non-finite or out of range, as an error.
    pub(crate) fn check(state: &RobotState, tick: u64) -> Result<(), RobotError> {
        const NAMES: [[&str; MAX_JOINTS]; 5] = [
            [
                "q_a_1", "q_a_2", "q_a_3", "q_a_4", "q_a_5", "q_a_6", "q_a_7", "q_a_8", "q_a_9",
                "q_a_10", "q_a_11", "q_a_12",
            ],
            [
                "qd_a_1", "qd_a_2", "qd_a_3", "qd_a_4", "qd_a_5", "qd_a_6", "qd_a_7", "qd_a_8",
                "qd_a_9", "qd_a_10", "qd_a_11", "qd_a_12",
            ],
            [
                "q_u_1", "q_u_2", "q_u_3", "q_u_4", "q_u_5", "q_u_6", "q_u_7", "q_u_8", "q_u_9",
                "q_u_10", "q_u_11", "q_u_12",
            ],
            [
                "qd_u_1", "qd_u_2", "qd_u_3", "qd_u_4", "qd_u_5", "qd_u_6", "qd_u_7", "qd_u_8",
                "qd_u_9", "qd_u_10", "qd_u_11", "qd_u_12",
            ],
            [
                "tau_j_1", "tau_j_2", "tau_j_3", "tau_j_4", "tau_j_5", "tau_j_6", "tau_j_7",
                "tau_j_8", "tau_j_9", "tau_j_10", "tau_j_11", "tau_j_12",
            ],
        ];
        let n = state.joints;
        let joint_groups = [
            (&state.q_a, Self::POSITION),
            (&state.qd_a, Self::RATE),
            (&state.q_u, Self::POSITION),
            (&state.qd_u, Self::RATE),
            (&state.tau_j, Self::TORQUE),
        ];
        let joints = joint_groups
            .iter()
            .zip(NAMES)
            .flat_map(|((values, bound), names)| {
                values[..n]
                    .iter()
                    .zip(names)
                    .map(move |(v, name)| (name, *v, *bound))
            });
        let b = &state.base;
        let base = [
            ("base_x", b.position[0], Self::POSITION),
            ("base_z", b.position[1], Self::POSITION),
            ("base_vx", b.velocity[0], Self::SPEED),
            ("base_vz", b.velocity[1], Self::SPEED),
            ("gamma", b.gamma, Self::POSITION),
            ("gamma_rate", b.gamma_rate, Self::RATE),
        ];
        for (quantity, value, bound) in joints.chain(base) {
            if !(value.is_finite() && value.abs() <= bound) {
                return Err(RobotError::Diverged {
                    tick,
                    t: state.t,
                    quantity,
                    value,
                });
            }
        }
        Ok(())
    }
}
