//! Scripted joint commands that exercise a robot without an operator: the hopper's hopping
//! pattern and the biped's sway. The physics tests and `telerun bench` drive the simulations
//! with them.

use std::f64::consts::PI;

use crate::kinematics::Knee;
use crate::mapping::Overdrive;
use crate::robot::{RobotCommand, MAX_JOINTS};

/// Hopping in motor space about the start pose `q0`: a 2 Hz leg-length oscillation of
/// 0.15 rad along the leg-extension direction of the knee side (near the bounce
/// frequency, it lifts the foot), plus a leg-angle oscillation of `swing` rad (both motors
/// together) half a period behind, so that the leg swings back as it lands and the hopper
/// moves forwards.
pub fn hop(q0: [f64; 2], knee: Knee, swing: f64) -> impl FnMut(f64) -> RobotCommand {
    let e = Overdrive::extension(knee);
    move |t| {
        let phase = 2.0 * PI * 2.0 * t;
        let length = 0.15 * phase.sin();
        let angle = swing * (phase + PI).sin();
        RobotCommand::targets(&[q0[0] + length * e[0] + angle, q0[1] + length * e[1] + angle])
    }
}

/// The biped rocking its torso over its feet: both hips by `amplitude` rad at 1 Hz about the
/// standing targets `q0`, the ankles countering so that the feet stay flat.
pub fn sway(q0: [f64; MAX_JOINTS], amplitude: f64) -> impl FnMut(f64) -> RobotCommand {
    move |t| {
        let hip = amplitude * (2.0 * PI * t).sin();
        let mut q = q0;
        for leg in [0, 3] {
            q[leg] += hip;
            q[leg + 2] -= hip;
        }
        RobotCommand::targets(&q)
    }
}
