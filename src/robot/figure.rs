//! The robot drawn as line strips in the world frame W (x forwards, z up, m): what the rerun
//! stream and the web page show. One place turns a [`RobotState`] into the drawing, so the two
//! viewers cannot disagree.
//!
//! Strips: the base first (the hopper's base as a 10 cm bar through the hip, the biped's torso
//! from the hip up to twice its CoM height), then one strip per leg: hip → knee → foot (the
//! hopper), or hip → knee → ankle → heel → toe → ankle (the biped, the sole as the simulated
//! foot's box: 30 % of its length behind the ankle, `ankle_height` below it).

use crate::config::RobotDescription;
use crate::kinematics::{serial_to_coupled, TwoLink, Vec2};
use crate::robot::sim::rotate;
use crate::robot::RobotState;

/// Most points in one strip.
pub const MAX_POINTS: usize = 6;

/// Half the length of the bar that stands for the hopper's base, m.
const HOPPER_BASE_HALF_M: f64 = 0.05;

/// One polyline of the drawing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Strip {
    points: [Vec2; MAX_POINTS],
    len: usize,
}

impl Strip {
    fn from_points(points: &[Vec2]) -> Self {
        let mut strip = Self::default();
        strip.points[..points.len()].copy_from_slice(points);
        strip.len = points.len();
        strip
    }

    /// The points, in W, m.
    pub fn points(&self) -> &[Vec2] {
        &self.points[..self.len]
    }
}

/// The drawing of one state: the base and each leg (fixed size, no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drawing {
    strips: [Strip; 3],
    len: usize,
}

impl Drawing {
    /// The strips: the base, then the legs in [`crate::kinematics::Side`] order.
    pub fn strips(&self) -> &[Strip] {
        &self.strips[..self.len]
    }
}

/// What the drawing needs of a robot description.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Figure {
    /// The one-leg hopper: link angles q_u are coupled (each link against the base).
    Hopper {
        /// Thigh and shank.
        leg: TwoLink,
    },
    /// The biped: link angles q_u are serial (each link against its parent).
    Biped {
        /// Thigh and shank of each leg.
        leg: TwoLink,
        /// Foot length, m.
        foot_length: f64,
        /// Ankle height above the sole, m.
        ankle_height: f64,
        /// Torso CoM height above the hip, m.
        torso_height: f64,
    },
}

impl Figure {
    /// The figure of a robot description.
    pub fn new(description: &RobotDescription) -> Self {
        match description {
            RobotDescription::Hopper(d) => Self::Hopper {
                leg: d.leg.two_link(),
            },
            RobotDescription::Biped(d) => Self::Biped {
                leg: d.leg.two_link(),
                foot_length: d.body.foot_length_m,
                ankle_height: d.body.ankle_height_m,
                torso_height: d.body.torso_com_height_m,
            },
        }
    }

    /// The drawing of `state` in W.
    pub fn draw(&self, state: &RobotState) -> Drawing {
        let hip = state.base.position;
        let gamma = state.base.gamma;
        let world = |p: Vec2| hip + rotate(p, gamma);
        let mut drawing = Drawing::default();
        match *self {
            Self::Hopper { leg } => {
                let q = Vec2::new(state.q_u[0], state.q_u[1]);
                let bar = Vec2::new(HOPPER_BASE_HALF_M, 0.0);
                drawing.strips[0] = Strip::from_points(&[world(-bar), world(bar)]);
                drawing.strips[1] =
                    Strip::from_points(&[hip, world(leg.knee(q)), world(leg.foot(q))]);
                drawing.len = 2;
            }
            Self::Biped {
                leg,
                foot_length,
                ankle_height,
                torso_height,
            } => {
                let top = Vec2::new(0.0, 2.0 * torso_height);
                drawing.strips[0] = Strip::from_points(&[hip, world(top)]);
                for side in 0..2 {
                    let q = &state.q_u[3 * side..3 * side + 3];
                    let coupled = serial_to_coupled(Vec2::new(q[0], q[1]));
                    let ankle = leg.foot(coupled);
                    let sole = coupled[1] + q[2];
                    let heel = ankle + rotate(Vec2::new(-0.3 * foot_length, -ankle_height), sole);
                    let toe = ankle + rotate(Vec2::new(0.7 * foot_length, -ankle_height), sole);
                    drawing.strips[1 + side] = Strip::from_points(&[
                        hip,
                        world(leg.knee(coupled)),
                        world(ankle),
                        world(heel),
                        world(toe),
                        world(ankle),
                    ]);
                }
                drawing.len = 3;
            }
        }
        drawing
    }
}
