//! The robot drawn as line strips in the world frame W (x forwards, z up, m): what the rerun
//! stream and the web page show. One place turns a [`RobotState`] into the drawing, so the two
//! viewers cannot disagree.
//!
//! Strips: the base first (the hopper's base as a 10 cm bar through the hip, the biped's torso
//! from the hip up to twice its CoM height), then one strip per leg: hip → knee → foot (the
//! hopper), or hip → knee → ankle → heel → toe → ankle (the biped, the sole as the simulated
//! foot's box: 30 % of its length behind the ankle, `ankle_height` below it), or for the
//! quadruped the side view of its 3-D pose (the x–z projection): the trunk from the rear hips
//! to the front ones, and hip → knee → foot of FR, FL, RR, RL.
//!
//! A robot in 3-D is drawn in 3-D too ([`Figure::scene`], rerun's 3-D view): its trunk as the
//! ring of its hips, each leg hip → knee → foot, the feet (and which stand), the support
//! polygon on the ground, the centre of mass and its ground projection, and the ZMP.

use crate::config::quadruped::LEGS;
use crate::config::RobotDescription;
use crate::kinematics::leg3::{Leg3, Vec3};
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
    strips: [Strip; 1 + LEGS],
    len: usize,
}

impl Drawing {
    /// The strips: the base, then the legs in [`crate::kinematics::Side`] order (the
    /// quadruped's FR, FL, RR, RL).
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
    /// The quadruped: serial link angles per leg (abduction, hip, knee), its pose in
    /// [`RobotState::spatial`].
    Quadruped {
        /// Each leg's kinematics in its hip frame.
        legs: [Leg3; LEGS],
        /// Each hip in the trunk frame, m.
        hips: [Vec3; LEGS],
    },
}

/// A 3-D robot's drawing in W (m): what rerun's 3-D view shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The trunk's ring of hips (FR, FL, RL, RR, FR), then each leg hip → knee → foot.
    pub strips: Vec<Vec<Vec3>>,
    /// Each foot, and whether it stands.
    pub feet: Vec<(Vec3, bool)>,
    /// The support polygon's corners on the ground, closed (empty with no foot down).
    pub support: Vec<Vec3>,
    /// The centre of mass.
    pub com: Vec3,
    /// The ZMP on the ground, when the feet carry load.
    pub zmp: Option<Vec3>,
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
            RobotDescription::Quadruped(d) => Self::Quadruped {
                legs: std::array::from_fn(|leg| d.leg(leg)),
                hips: std::array::from_fn(|leg| d.hip(leg)),
            },
        }
    }

    /// The 3-D drawing of `state`, for a robot that moves in 3-D (`None` for the planar ones).
    pub fn scene(&self, state: &RobotState) -> Option<Scene> {
        let Self::Quadruped { legs, hips } = self else {
            return None;
        };
        let [w, x, y, z] = state.spatial.orientation;
        let rotation =
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let b = &state.base;
        let origin = Vec3::new(b.position[0], state.spatial.y[0], b.position[1]);
        let world = |p: Vec3| origin + rotation * p;
        let mut strips = vec![[0, 1, 3, 2, 0].iter().map(|&i| world(hips[i])).collect()];
        for (leg, (k, at)) in legs.iter().zip(hips).enumerate() {
            let q = Vec3::new(
                state.q_u[3 * leg],
                state.q_u[3 * leg + 1],
                state.q_u[3 * leg + 2],
            );
            strips.push(vec![
                world(*at),
                world(at + k.knee(q)),
                world(at + k.foot(q)),
            ]);
        }
        let feet: Vec<(Vec3, bool)> = state.foot[..state.feet]
            .iter()
            .map(|f| {
                let p = Vec3::new(f.in_world[0], f.lateral.in_world, f.in_world[1]);
                (p, f.contact)
            })
            .collect();
        let mut support: Vec<Vec3> = state
            .support()
            .corners()
            .iter()
            .map(|c| Vec3::new(c[0], c[1], 0.0))
            .collect();
        if let Some(&first) = support.first() {
            support.push(first);
        }
        let [zx, zy] = state.spatial.zmp;
        Some(Scene {
            strips,
            feet,
            support,
            com: Vec3::new(state.com[0], state.spatial.com_y[0], state.com[1]),
            zmp: (zx.is_finite() && zy.is_finite()).then(|| Vec3::new(zx, zy, 0.0)),
        })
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
            Self::Quadruped { legs, hips } => {
                let [w, x, y, z] = state.spatial.orientation;
                let rotation = nalgebra::UnitQuaternion::from_quaternion(
                    nalgebra::Quaternion::new(w, x, y, z),
                );
                let origin = Vec3::new(hip[0], state.spatial.y[0], hip[1]);
                let side = |p: Vec3| {
                    let p = origin + rotation * p;
                    Vec2::new(p[0], p[2])
                };
                // Front and rear hips' midpoints: the trunk's line.
                let front = (hips[0] + hips[1]) / 2.0;
                let rear = (hips[2] + hips[3]) / 2.0;
                drawing.strips[0] = Strip::from_points(&[side(rear), side(front)]);
                for (leg, (k, at)) in legs.iter().zip(hips).enumerate() {
                    let q = Vec3::new(
                        state.q_u[3 * leg],
                        state.q_u[3 * leg + 1],
                        state.q_u[3 * leg + 2],
                    );
                    drawing.strips[1 + leg] =
                        Strip::from_points(&[side(at), side(at + k.knee(q)), side(at + k.foot(q))]);
                }
                drawing.len = 1 + LEGS;
            }
        }
        drawing
    }
}
