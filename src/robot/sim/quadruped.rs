//! The quadruped in 3-D: a trunk and four legs of three links (abduction body, thigh, calf)
//! in rapier3d, joined by revolute impulse joints as the planar robots' links are (for the
//! reason `world`'s note gives; four solver iterations here, see [`QuadrupedSim::new`]), the
//! joints' torques computed once per step, on the ground of [`super::contact`]: compliant pads under the feet (the foot
//! sphere's lowest point), at the knees and at the trunk's corners, so that a fall is a fall.
//!
//! Each joint is a series elastic actuator ([`super::actuator`]: motor, spring, link) or, where
//! the robot file says `rigid`, a stiff servo whose torque acts on the link directly, as on the
//! CPG report's robot. [`QuadrupedSim::step`] takes one control period's torques: the motor
//! torque u of an elastic joint, the link torque of a rigid one, both clamped to the file's
//! limits. [`PdController`] is the CPG report's controller (eqs. 1.3–1.5: joint PD plus a
//! Cartesian PD on the foot through Jᵀ).
//!
//! Frames: W, z up, the ground z = 0. Joint axes: abduction about the trunk's x, hip and knee
//! about their parent's −y (telerun's sign: a positive hip angle moves the foot forwards,
//! `kinematics::leg3`).
//!
//! The energy ledger ([`QuadrupedSim::ledger`], `robot::Ledger`) is kept as the planar
//! robots' is: every flow the way its integrator moves energy (a force's impulse times the
//! mean velocity of its material point over the step, a joint torque times the mean relative
//! angular velocity), and what rapier's joints take, the change of the bodies' kinetic energy
//! that gravity and the applied forces do not explain.
//!
//! [`QuadrupedRobot`] is the quadruped behind the `Robot` trait, as every robot the loop,
//! `replay` and `robot-sim` drive: twelve link-side joint targets tracked by the file's
//! `[servo]`, and the `RobotState` every robot reports, its 3-D part filled in.

use nalgebra::UnitQuaternion;
use rapier3d_f64::prelude::{
    MassProperties, PhysicsWorld, Pose, RevoluteJointBuilder, RigidBodyBuilder, RigidBodyHandle,
    Rotation, Vector,
};

use super::actuator::{Motor, MotorParams};
use super::contact::{Compliance, Point3};
use super::world::GRAVITY;
use crate::config::quadruped::{is_left, QuadrupedDescription, LEGS};
use crate::gait::cpg::{Gains, Gait, Network, Preset, Steer};
use crate::kinematics::leg3::{Leg3, Mat3, Vec3};
use crate::kinematics::Vec2;
use crate::robot::{
    BaseState, FootLateral, FootState, Ledger, Robot, RobotCommand, RobotError, RobotState,
    Spatial, MAX_JOINTS,
};
use crate::stability::{centre_of_pressure, zmp, BodyMotion, Point, Support};

/// Joints per leg: abduction, hip, knee.
pub const JOINTS: usize = 3;

/// Per leg, per joint.
pub type PerJoint = [[f64; JOINTS]; LEGS];

fn to_glam(v: Vec3) -> Vector {
    Vector::new(v[0], v[1], v[2])
}

fn from_glam(v: Vector) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

fn quat(r: &Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z))
}

fn to_rotation(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}

/// A body's velocity field and pose at one moment, for the ledger.
#[derive(Debug, Clone, Copy)]
struct Motion {
    linvel: Vec3,
    angvel: Vec3,
    com: Vec3,
    rotation: UnitQuaternion<f64>,
}

impl Motion {
    /// The velocity of the material point at `arm` from the centre of mass.
    fn velocity(&self, arm: Vec3) -> Vec3 {
        self.linvel + self.angvel.cross(&arm)
    }
}

/// A body's mass, centre of mass (its frame) and principal moments of inertia (about its
/// own axes).
#[derive(Debug, Clone, Copy)]
struct Inertia {
    mass: f64,
    com: Vec3,
    principal: Vec3,
}

impl Inertia {
    /// ½ m v² + ½ ωᵀ R I Rᵀ ω.
    fn kinetic(&self, m: &Motion) -> f64 {
        let local = m.rotation.inverse() * m.angvel;
        0.5 * self.mass * m.linvel.norm_squared()
            + 0.5 * local.component_mul(&self.principal).dot(&local)
    }
}

/// A leg's three bodies.
#[derive(Debug, Clone, Copy)]
struct LegBodies {
    /// The abduction body, its origin on the abduction axis at the hip.
    hip: RigidBodyHandle,
    /// The thigh, its origin at the hip joint.
    thigh: RigidBodyHandle,
    /// The calf, its origin at the knee.
    calf: RigidBodyHandle,
}

/// What the quadruped is doing, in W.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrupedState {
    /// Simulated time, s.
    pub t: f64,
    /// The trunk frame's origin, m.
    pub position: Vec3,
    /// Its orientation.
    pub orientation: UnitQuaternion<f64>,
    /// The trunk's velocity at its frame's origin, m/s.
    pub velocity: Vec3,
    /// Its angular velocity, rad/s (W).
    pub angular_velocity: Vec3,
    /// The link angles q_u, rad.
    pub q: PerJoint,
    /// Their rates, rad/s.
    pub qd: PerJoint,
    /// The motor angles q_a, rad (a rigid joint's is its link's).
    pub q_a: PerJoint,
    /// Each foot sphere's centre, m.
    pub feet: [Vec3; LEGS],
    /// The ground's force on each foot, N, the mean over the last control period.
    pub foot_forces: [Vec3; LEGS],
    /// The ground's force on the knees and the trunk together, N, the same mean (non-zero:
    /// fallen).
    pub other_contact: Vec3,
}

/// Below this the trunk's origin has sunk so far that the robot lies on the ground, m.
const FALLEN_HEIGHT_M: f64 = 0.15;

impl QuadrupedState {
    /// Whether it has fallen: the trunk or a knee touches the ground, or the trunk has sunk
    /// below [`FALLEN_HEIGHT_M`].
    pub fn fallen(&self) -> bool {
        self.other_contact.norm() > 0.0 || self.position[2] < FALLEN_HEIGHT_M
    }

    /// Roll, pitch and yaw of the trunk, rad.
    pub fn roll_pitch_yaw(&self) -> (f64, f64, f64) {
        self.orientation.euler_angles()
    }
}

/// Why the simulation stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QuadrupedSimError {
    /// A quantity left the finite numbers or a plausible range.
    #[error("the quadruped's simulation diverged at tick {tick}: {quantity} = {value}")]
    Diverged {
        /// The control tick.
        tick: u64,
        /// Which quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
}

/// The quadruped, simulated.
pub struct QuadrupedSim {
    physics: PhysicsWorld,
    trunk: RigidBodyHandle,
    legs: [LegBodies; LEGS],
    /// The trunk and every leg's bodies, whose forces each step clears.
    bodies: [RigidBodyHandle; 1 + JOINTS * LEGS],
    /// Their inertia, in the same order.
    inertias: [Inertia; 1 + JOINTS * LEGS],
    /// The ground's forces of the current step: the body (its index in `bodies`), the point
    /// and the force.
    ground: Vec<(usize, Vec3, Vec3)>,
    /// The flows so far (the stored parts are filled in by [`QuadrupedSim::ledger`]).
    flows: Ledger,
    kinematics: [Leg3; LEGS],
    motors: [[Motor; JOINTS]; LEGS],
    params: [MotorParams; JOINTS],
    rigid: [bool; JOINTS],
    compliance: Compliance,
    feet: [Point3; LEGS],
    knees: [Point3; LEGS],
    trunk_pads: Vec<(Vec3, Point3)>,
    foot_radius: f64,
    calf_length: f64,
    substeps: usize,
    h: f64,
    tick: u64,
    /// The ground's forces on the feet, and on the rest, averaged over the last control
    /// period (the same interval the accelerations of [`QuadrupedSim::stability`] span).
    last_foot_forces: [Vec3; LEGS],
    last_other: Vec3,
    /// The joint torques on the links (a spring's or a rigid servo's), the same mean.
    last_torques: PerJoint,
    /// Each body's centre-of-mass velocity and angular momentum about it (W) at the end of
    /// the previous control period, and their rates over the last one.
    momenta: [(Vec3, Vec3); 1 + JOINTS * LEGS],
    rates: [(Vec3, Vec3); 1 + JOINTS * LEGS],
}

/// How stable the quadruped stands at one moment ([`crate::stability`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stability {
    /// The feet in contact, their lowest points on the ground.
    pub support: Support,
    /// The zero moment point of the whole multibody's motion (over the last control period).
    pub zmp: Option<Point>,
    /// The centre of pressure of the feet's contact forces.
    pub cop: Option<Point>,
    /// The robot's centre of mass, projected on the ground.
    pub com: Point,
    /// The ZMP's stability margin: its signed distance to the support polygon's nearest edge.
    pub margin: Option<f64>,
}

impl QuadrupedSim {
    /// The robot of `d` standing: each foot's centre `d.legs.height_m` straight below its hip
    /// (at the thigh's offset), the trunk level, the feet just touching the ground.
    pub fn standing(d: &QuadrupedDescription) -> Self {
        let kinematics: [Leg3; LEGS] = std::array::from_fn(|leg| d.leg(leg));
        let q: PerJoint = std::array::from_fn(|leg| {
            let k = &kinematics[leg];
            let stand = Vec3::new(0.0, k.offset, -d.legs.height_m);
            // The file's validation keeps the height within the sagittal leg's reach, and the
            // target is at the thigh's offset: the pose always has a solution.
            k.solve(stand).map_or([0.0; JOINTS], |q| [q[0], q[1], q[2]])
        });
        let height = d.legs.height_m + d.legs.foot_radius_m;
        Self::new(d, Vec3::new(0.0, 0.0, height), &q)
    }

    /// The robot of `d` with its trunk frame at `position` (level) and its joints at `q`, at
    /// rest.
    pub fn new(d: &QuadrupedDescription, position: Vec3, q: &PerJoint) -> Self {
        let rate = d.simulation.physics_rate_hz;
        let substeps = (rate / d.control_rate_hz).round() as usize;
        let h = 1.0 / rate;
        let mut physics = PhysicsWorld {
            gravity: Vector::new(0.0, 0.0, -GRAVITY),
            ..PhysicsWorld::default()
        };
        physics.integration_parameters.dt = h;
        // The file's solver iterations (why four, and what they cost the rigid setting: its
        // comment in robots/quadruped.toml).
        physics.integration_parameters.num_solver_iterations = d.simulation.solver_iterations;
        let body = |mass: f64, com: [f64; 3], inertia: [f64; 3], pose: Pose| {
            RigidBodyBuilder::dynamic()
                .pose(pose)
                .additional_mass_properties(MassProperties::new(
                    to_glam(Vec3::from(com)),
                    mass,
                    to_glam(Vec3::from(inertia)),
                ))
                .can_sleep(false)
        };
        let trunk_pose = Pose::from_translation(to_glam(position));
        let trunk = physics.insert_body(body(
            d.trunk.mass_kg,
            d.trunk.com_m,
            d.trunk.inertia_kg_m2,
            trunk_pose,
        ));
        let minus_y = -Vec3::y_axis();
        let links = &d.links;
        let legs: [LegBodies; LEGS] = std::array::from_fn(|leg| {
            let left = is_left(leg);
            let mirror = |v: [f64; 3]| if left { [v[0], -v[1], v[2]] } else { v };
            let [abduction, hip, knee] = q[leg];
            let r_hip = UnitQuaternion::from_axis_angle(&Vec3::x_axis(), abduction);
            let r_thigh = r_hip * UnitQuaternion::from_axis_angle(&minus_y, hip);
            let r_calf = r_thigh * UnitQuaternion::from_axis_angle(&minus_y, knee);
            let hip_at = position + d.hip(leg);
            let offset = d.leg(leg).offset;
            let thigh_at = hip_at + r_hip * Vec3::new(0.0, offset, 0.0);
            let knee_at = thigh_at + r_thigh * Vec3::new(0.0, 0.0, -d.legs.thigh_length_m);
            let pose =
                |at: Vec3, r: &UnitQuaternion<f64>| Pose::from_parts(to_glam(at), to_rotation(r));
            let hip_body = physics.insert_body(body(
                links.hip_mass_kg,
                mirror(links.hip_com_m),
                links.hip_inertia_kg_m2,
                pose(hip_at, &r_hip),
            ));
            let thigh = physics.insert_body(body(
                links.thigh_mass_kg,
                mirror(links.thigh_com_m),
                links.thigh_inertia_kg_m2,
                pose(thigh_at, &r_thigh),
            ));
            let calf = physics.insert_body(body(
                links.calf_mass_kg,
                mirror(links.calf_com_m),
                links.calf_inertia_kg_m2,
                pose(knee_at, &r_calf),
            ));
            let hinge = |axis: Vec3, anchor: Vec3| {
                RevoluteJointBuilder::new(to_glam(axis))
                    .local_anchor1(to_glam(anchor))
                    .local_anchor2(Vector::ZERO)
                    .contacts_enabled(false)
            };
            physics
                .impulse_joints
                .insert(trunk, hip_body, hinge(Vec3::x(), d.hip(leg)), true);
            physics.impulse_joints.insert(
                hip_body,
                thigh,
                hinge(-Vec3::y(), Vec3::new(0.0, offset, 0.0)),
                true,
            );
            physics.impulse_joints.insert(
                thigh,
                calf,
                hinge(-Vec3::y(), Vec3::new(0.0, 0.0, -d.legs.thigh_length_m)),
                true,
            );
            LegBodies {
                hip: hip_body,
                thigh,
                calf,
            }
        });
        let a = &d.actuators;
        let params = MotorParams::frictionless(
            &a.motor_inertia_kg_m2,
            &a.spring_stiffness_nm_per_rad,
            &a.spring_damping_nm_s_per_rad,
            &a.torque_limit_nm,
        );
        let motors = std::array::from_fn(|leg| {
            std::array::from_fn(|j| Motor {
                q: q[leg][j],
                qd: 0.0,
            })
        });
        let bodies = std::array::from_fn(|i| match i {
            0 => trunk,
            i => {
                let b = &legs[(i - 1) / JOINTS];
                [b.hip, b.thigh, b.calf][(i - 1) % JOINTS]
            }
        });
        let inertias = std::array::from_fn(|i| {
            let left = i > 0 && is_left((i - 1) / JOINTS);
            let (mass, com, principal) = match i {
                0 => (d.trunk.mass_kg, d.trunk.com_m, d.trunk.inertia_kg_m2),
                i => match (i - 1) % JOINTS {
                    0 => (links.hip_mass_kg, links.hip_com_m, links.hip_inertia_kg_m2),
                    1 => (
                        links.thigh_mass_kg,
                        links.thigh_com_m,
                        links.thigh_inertia_kg_m2,
                    ),
                    _ => (
                        links.calf_mass_kg,
                        links.calf_com_m,
                        links.calf_inertia_kg_m2,
                    ),
                },
            };
            let com = if left { [com[0], -com[1], com[2]] } else { com };
            Inertia {
                mass,
                com: Vec3::from(com),
                principal: Vec3::from(principal),
            }
        });
        let pads = 2 * LEGS + d.trunk.pads_m.len();
        Self {
            physics,
            trunk,
            legs,
            bodies,
            inertias,
            ground: Vec::with_capacity(pads),
            flows: Ledger::default(),
            kinematics: std::array::from_fn(|leg| d.leg(leg)),
            motors,
            params,
            rigid: a.rigid,
            compliance: Compliance::from(&d.contact),
            feet: [Point3::default(); LEGS],
            knees: [Point3::default(); LEGS],
            trunk_pads: d
                .trunk
                .pads_m
                .iter()
                .map(|p| (Vec3::from(*p), Point3::default()))
                .collect(),
            foot_radius: d.legs.foot_radius_m,
            calf_length: d.legs.calf_length_m,
            substeps,
            h,
            tick: 0,
            last_foot_forces: [Vec3::zeros(); LEGS],
            last_other: Vec3::zeros(),
            last_torques: [[0.0; JOINTS]; LEGS],
            momenta: [(Vec3::zeros(), Vec3::zeros()); 1 + JOINTS * LEGS],
            rates: [(Vec3::zeros(), Vec3::zeros()); 1 + JOINTS * LEGS],
        }
    }

    /// Leg `leg`'s kinematics in its hip frame.
    pub fn leg(&self, leg: usize) -> &Leg3 {
        &self.kinematics[leg]
    }

    /// The control period, s.
    pub fn period(&self) -> f64 {
        self.h * self.substeps as f64
    }

    /// The joint `j` of leg `leg`: its parent, its child and its axis in W.
    fn joint(&self, leg: usize, j: usize) -> (RigidBodyHandle, RigidBodyHandle, Vec3) {
        let b = &self.legs[leg];
        let (parent, child, local) = match j {
            0 => (self.trunk, b.hip, Vec3::x()),
            1 => (b.hip, b.thigh, -Vec3::y()),
            _ => (b.thigh, b.calf, -Vec3::y()),
        };
        let r = quat(self.physics.bodies[parent].rotation());
        (parent, child, r * local)
    }

    /// A joint's angle and rate.
    fn joint_state(&self, leg: usize, j: usize) -> (f64, f64) {
        let (parent, child, axis) = self.joint(leg, j);
        let (p, c) = (&self.physics.bodies[parent], &self.physics.bodies[child]);
        let relative = quat(p.rotation()).inverse() * quat(c.rotation());
        let local = if j == 0 { Vec3::x() } else { -Vec3::y() };
        let along = relative.imag().dot(&local);
        let angle = crate::kinematics::wrap_angle(2.0 * along.atan2(relative.w));
        let rate = (from_glam(c.angvel()) - from_glam(p.angvel())).dot(&axis);
        (angle, rate)
    }

    fn apply_joint_torque(&mut self, leg: usize, j: usize, tau: f64) {
        let (parent, child, axis) = self.joint(leg, j);
        self.physics.bodies[child].add_torque(to_glam(axis * tau), false);
        self.physics.bodies[parent].add_torque(to_glam(-axis * tau), false);
    }

    /// A body's material point at `local` (its frame): where it is and how fast it moves.
    fn point(&self, body: RigidBodyHandle, local: Vec3) -> (Vec3, Vec3) {
        let b = &self.physics.bodies[body];
        let at = b.position().transform_point(to_glam(local));
        (from_glam(at), from_glam(b.velocity_at_point(at)))
    }

    /// The ground's forces on every pad for the next step, applied; the feet's and the rest's
    /// totals.
    fn apply_ground(&mut self) -> ([Vec3; LEGS], Vec3) {
        let c = self.compliance;
        let down = Vec3::new(0.0, 0.0, -self.foot_radius);
        let mut feet = [Vec3::zeros(); LEGS];
        let mut other = Vec3::zeros();
        for (leg, foot_force) in feet.iter_mut().enumerate() {
            let calf = self.legs[leg].calf;
            // The foot sphere and the knee (a sphere of the foot's size) touch at their lowest
            // point; its material point is the calf's there.
            for (pad, local) in [
                (0, Vec3::new(0.0, 0.0, -self.calf_length)),
                (1, Vec3::zeros()),
            ] {
                let (centre, _) = self.point(calf, local);
                let contact = centre + down;
                let v_contact =
                    from_glam(self.physics.bodies[calf].velocity_at_point(to_glam(contact)));
                let point = if pad == 0 {
                    &mut self.feet[leg]
                } else {
                    &mut self.knees[leg]
                };
                let e = point.force(&c, contact, v_contact, self.h);
                if e.force != Vec3::zeros() {
                    self.physics.bodies[calf].add_force_at_point(
                        to_glam(e.force),
                        to_glam(contact),
                        false,
                    );
                    self.ground.push((1 + JOINTS * leg + 2, contact, e.force));
                }
                if pad == 0 {
                    *foot_force = e.force;
                } else {
                    other += e.force;
                }
            }
        }
        for i in 0..self.trunk_pads.len() {
            let (local, _) = self.trunk_pads[i];
            let (at, v) = self.point(self.trunk, local);
            let e = self.trunk_pads[i].1.force(&c, at, v, self.h);
            if e.force != Vec3::zeros() {
                self.physics.bodies[self.trunk].add_force_at_point(
                    to_glam(e.force),
                    to_glam(at),
                    false,
                );
                self.ground.push((0, at, e.force));
                other += e.force;
            }
        }
        (feet, other)
    }

    /// One control period with torques `u` (an elastic joint's motor torque, a rigid joint's
    /// link torque), N m, clamped to the file's limits.
    pub fn step(&mut self, u: &PerJoint) -> Result<(), QuadrupedSimError> {
        let share = 1.0 / self.substeps as f64;
        self.last_foot_forces = [Vec3::zeros(); LEGS];
        self.last_other = Vec3::zeros();
        self.last_torques = [[0.0; JOINTS]; LEGS];
        for _ in 0..self.substeps {
            for b in self.bodies {
                let body = &mut self.physics.bodies[b];
                body.reset_forces(false);
                body.reset_torques(false);
            }
            let before: [Motion; 1 + JOINTS * LEGS] = std::array::from_fn(|i| self.motion(i));
            self.ground.clear();
            let (feet, other) = self.apply_ground();
            for (mean, f) in self.last_foot_forces.iter_mut().zip(feet) {
                *mean += f * share;
            }
            self.last_other += other * share;
            let mut torques = [[(0.0, Vec3::zeros()); JOINTS]; LEGS];
            for (leg, commands) in u.iter().enumerate() {
                for (j, &u) in commands.iter().enumerate() {
                    let p = self.params[j];
                    let (q, qd) = self.joint_state(leg, j);
                    // A rigid joint's motor is its link.
                    let tau = if self.rigid[j] {
                        self.motors[leg][j] = Motor { q, qd };
                        u.clamp(-p.torque_limit, p.torque_limit)
                    } else {
                        let step = p.advance(&mut self.motors[leg][j], u, q, qd, self.h);
                        self.flows.motor_work += step.motor_work;
                        self.flows.spring_input += step.spring_input;
                        self.flows.spring_input_positive += step.spring_input.max(0.0);
                        self.flows.motor_friction += step.friction;
                        self.flows.spring_damping += step.damping;
                        step.tau_j
                    };
                    torques[leg][j] = (tau, self.joint(leg, j).2);
                    self.last_torques[leg][j] += tau * share;
                    self.apply_joint_torque(leg, j, tau);
                }
            }
            self.physics.step();
            self.book(&before, &torques);
        }
        self.tick += 1;
        let period = self.period();
        for i in 0..self.bodies.len() {
            let now = self.momentum(i);
            let before = self.momenta[i];
            self.rates[i] = ((now.0 - before.0) / period, (now.1 - before.1) / period);
            self.momenta[i] = now;
        }
        self.check()
    }

    /// Body `i`'s motion (its centre of mass from its pose, so that it holds before the first
    /// step too: rapier updates its own at a step).
    fn motion(&self, i: usize) -> Motion {
        let b = &self.physics.bodies[self.bodies[i]];
        let com = b.position().transform_point(to_glam(self.inertias[i].com));
        Motion {
            linvel: from_glam(b.linvel()),
            angvel: from_glam(b.angvel()),
            com: from_glam(com),
            rotation: quat(b.rotation()),
        }
    }

    /// The step's flows into the ledger: the ground's work on the pads' material points, the
    /// joint torques' work on the links (a rigid joint's is its motor's work), and what the
    /// joints did, the bodies' change of kinetic energy less gravity's and those works.
    fn book(
        &mut self,
        before: &[Motion; 1 + JOINTS * LEGS],
        torques: &[[(f64, Vec3); JOINTS]; LEGS],
    ) {
        let h = self.h;
        let after: [Motion; 1 + JOINTS * LEGS] = std::array::from_fn(|i| self.motion(i));
        let mut applied = 0.0;
        for &(body, point, force) in &self.ground {
            let arm = point - before[body].com;
            let v = (before[body].velocity(arm) + after[body].velocity(arm)) / 2.0;
            let normal = force[2] * v[2] * h;
            let tangential = (force[0] * v[0] + force[1] * v[1]) * h;
            self.flows.contact -= normal;
            self.flows.slip -= tangential;
            applied += normal + tangential;
        }
        for (leg, joints) in torques.iter().enumerate() {
            for (j, &(tau, axis)) in joints.iter().enumerate() {
                let child = 1 + JOINTS * leg + j;
                let parent = if j == 0 { 0 } else { child - 1 };
                let mean = |i: usize| (before[i].angvel + after[i].angvel) / 2.0;
                let work = tau * axis.dot(&(mean(child) - mean(parent))) * h;
                if self.rigid[j] {
                    self.flows.motor_work += work;
                    self.flows.spring_input += work;
                    self.flows.spring_input_positive += work.max(0.0);
                }
                applied += work;
            }
        }
        let change: f64 = self
            .inertias
            .iter()
            .zip(before.iter().zip(&after))
            .map(|(inertia, (b, a))| {
                let gravity = -inertia.mass * GRAVITY * h * (b.linvel[2] + a.linvel[2]) / 2.0;
                inertia.kinetic(a) - inertia.kinetic(b) - gravity
            })
            .sum();
        self.flows.joints -= change - applied;
    }

    /// Body `i`'s centre-of-mass velocity and angular momentum about its centre of mass, W.
    fn momentum(&self, i: usize) -> (Vec3, Vec3) {
        let m = self.motion(i);
        let local = m.rotation.inverse() * m.angvel;
        let spin = m.rotation * local.component_mul(&self.inertias[i].principal);
        (m.linvel, spin)
    }

    /// The support polygon, ZMP, centre of pressure and margin now: the ZMP from every body's
    /// acceleration and rate of spin over the last control period (finite differences), the
    /// CoP from the feet's forces averaged over the same period (by the momentum theorem the
    /// forces those accelerations imply).
    pub fn stability(&self) -> Stability {
        let bodies: [BodyMotion; 1 + JOINTS * LEGS] = std::array::from_fn(|i| BodyMotion {
            mass: self.inertias[i].mass,
            position: self.motion(i).com,
            acceleration: self.rates[i].0,
            spin_rate: self.rates[i].1,
        });
        let down = Vec3::new(0.0, 0.0, -self.foot_radius);
        let feet: [(Vec3, f64); LEGS] = std::array::from_fn(|leg| {
            let centre = self
                .point(self.legs[leg].calf, Vec3::new(0.0, 0.0, -self.calf_length))
                .0;
            (centre + down, self.last_foot_forces[leg][2])
        });
        let mut touching = [Point::zeros(); LEGS];
        let mut n = 0;
        for (at, f_z) in &feet {
            if *f_z > 0.0 {
                touching[n] = Point::new(at[0], at[1]);
                n += 1;
            }
        }
        let support = Support::of(&touching[..n]);
        let zmp = zmp(&bodies, GRAVITY);
        let com = self.centre_of_mass();
        Stability {
            support,
            zmp,
            cop: centre_of_pressure(&feet),
            com: Point::new(com[0], com[1]),
            margin: zmp.and_then(|z| support.margin(z)),
        }
    }

    /// The whole robot's centre of mass, W, m.
    pub fn centre_of_mass(&self) -> Vec3 {
        let (mut weighted, mut mass) = (Vec3::zeros(), 0.0);
        for (i, inertia) in self.inertias.iter().enumerate() {
            weighted += self.motion(i).com * inertia.mass;
            mass += inertia.mass;
        }
        weighted / mass
    }

    /// Eq. 3.11's E since the start, J: ∫ Σ τ_j q̇_a dt at the physics rate (a rigid joint's
    /// motor is its link).
    pub fn energy(&self) -> f64 {
        self.flows.spring_input
    }

    /// The joint torques on the links over the last control period (its mean), N m.
    pub fn torques(&self) -> &PerJoint {
        &self.last_torques
    }

    /// The energy ledger since the start: the flows so far and what is stored now.
    pub fn ledger(&self) -> Ledger {
        let mut motor_kinetic = 0.0;
        let mut spring = 0.0;
        for leg in 0..LEGS {
            for j in (0..JOINTS).filter(|j| !self.rigid[*j]) {
                let (q, _) = self.joint_state(leg, j);
                motor_kinetic += self.params[j].kinetic_energy(&self.motors[leg][j]);
                spring += self.params[j].elastic_energy(&self.motors[leg][j], q);
            }
        }
        let (mut kinetic, mut potential) = (0.0, 0.0);
        for (i, inertia) in self.inertias.iter().enumerate() {
            let m = self.motion(i);
            kinetic += inertia.kinetic(&m);
            potential += inertia.mass * GRAVITY * m.com[2];
        }
        let c = &self.compliance;
        let down = Vec3::new(0.0, 0.0, -self.foot_radius);
        let mut pads = Vec::with_capacity(2 * LEGS + self.trunk_pads.len());
        for leg in 0..LEGS {
            let calf = self.legs[leg].calf;
            let foot = self.point(calf, Vec3::new(0.0, 0.0, -self.calf_length)).0 + down;
            let knee = self.point(calf, Vec3::zeros()).0 + down;
            pads.push(self.feet[leg].energy(c, foot));
            pads.push(self.knees[leg].energy(c, knee));
        }
        for (local, pad) in &self.trunk_pads {
            pads.push(pad.energy(c, self.point(self.trunk, *local).0));
        }
        Ledger {
            motor_kinetic,
            spring,
            kinetic,
            potential,
            ..self.flows
        }
        .with_pads(&pads)
    }

    /// The trunk's height, speed and spin finite and plausible (the legs follow it: a
    /// diverging joint throws the trunk within a step).
    fn check(&self) -> Result<(), QuadrupedSimError> {
        let trunk = &self.physics.bodies[self.trunk];
        let diverged = |quantity: &'static str, value: f64| QuadrupedSimError::Diverged {
            tick: self.tick,
            quantity,
            value,
        };
        for (quantity, value, bound) in [
            ("trunk height, m", trunk.translation().z, 100.0),
            ("trunk speed, m/s", from_glam(trunk.linvel()).norm(), 100.0),
            (
                "trunk angular speed, rad/s",
                from_glam(trunk.angvel()).norm(),
                1000.0,
            ),
        ] {
            if !value.is_finite() || value.abs() > bound {
                return Err(diverged(quantity, value));
            }
        }
        Ok(())
    }

    /// The state now.
    pub fn state(&self) -> QuadrupedState {
        let trunk = &self.physics.bodies[self.trunk];
        let mut q = [[0.0; JOINTS]; LEGS];
        let mut qd = [[0.0; JOINTS]; LEGS];
        for leg in 0..LEGS {
            for j in 0..JOINTS {
                (q[leg][j], qd[leg][j]) = self.joint_state(leg, j);
            }
        }
        let origin = trunk.translation();
        QuadrupedState {
            t: self.tick as f64 * self.period(),
            position: from_glam(origin),
            orientation: quat(trunk.rotation()),
            velocity: from_glam(trunk.velocity_at_point(origin)),
            angular_velocity: from_glam(trunk.angvel()),
            q,
            qd,
            q_a: std::array::from_fn(|leg| std::array::from_fn(|j| self.motors[leg][j].q)),
            feet: std::array::from_fn(|leg| {
                self.point(self.legs[leg].calf, Vec3::new(0.0, 0.0, -self.calf_length))
                    .0
            }),
            foot_forces: self.last_foot_forces,
            other_contact: self.last_other,
        }
    }
}

/// The CPG report's controller for its rigid robot (eqs. 1.3–1.5): per leg,
/// τ = K_p (q_d − q) − K_d q̇ + Jᵀ (K_p,c (p_d − p) − K_d,c v), with p and v the foot in the
/// hip frame (the trunk's rotation taken out) and q_d = IK(p_d). For an elastic joint the
/// same law acts on the motor instead (q_a, q̇_a for q, q̇), and its spring passes the torque
/// on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdController {
    /// Joint K_p (abduction, hip, knee), N m/rad.
    pub kp: [f64; JOINTS],
    /// Joint K_d, N m s/rad.
    pub kd: [f64; JOINTS],
    /// K_p,c, N/m.
    pub kp_c: f64,
    /// K_d,c, N s/m.
    pub kd_c: f64,
}

impl PdController {
    /// The torques that pull each foot to `targets` (hip frames, m) from `state`.
    pub fn torques(
        &self,
        sim: &QuadrupedSim,
        state: &QuadrupedState,
        targets: &[Vec3; LEGS],
    ) -> PerJoint {
        // A target out of the leg's reach leaves the joint PD where the leg is; the
        // Cartesian term still pulls the foot towards it.
        let q_d: PerJoint = std::array::from_fn(|leg| {
            let q = Vec3::from(state.q[leg]);
            sim.leg(leg).solve(targets[leg]).unwrap_or(q).into()
        });
        self.law(sim, state, &q_d, targets)
    }

    /// The torques that pull each joint to `q_d` (rad), the Cartesian term towards the feet
    /// those angles put in place: the same law as [`PdController::torques`] where the leg
    /// reaches its foot target.
    pub fn joint_torques(
        &self,
        sim: &QuadrupedSim,
        state: &QuadrupedState,
        q_d: &PerJoint,
    ) -> PerJoint {
        let feet: [Vec3; LEGS] = std::array::from_fn(|leg| sim.leg(leg).foot(Vec3::from(q_d[leg])));
        self.law(sim, state, q_d, &feet)
    }

    /// Eqs. 1.3–1.5 for joint targets `q_d` and foot targets `p_d`.
    fn law(
        &self,
        sim: &QuadrupedSim,
        state: &QuadrupedState,
        q_d: &PerJoint,
        targets: &[Vec3; LEGS],
    ) -> PerJoint {
        std::array::from_fn(|leg| {
            let k = sim.leg(leg);
            let q = Vec3::from(state.q[leg]);
            let qd = Vec3::from(state.qd[leg]);
            let q_d = Vec3::from(q_d[leg]);
            let j: Mat3 = k.jacobian(q);
            let p = k.foot(q);
            let v = j * qd;
            let f = (targets[leg] - p) * self.kp_c - v * self.kd_c;
            let cartesian = j.transpose() * f;
            let elastic = |i: usize| !sim.rigid[i];
            std::array::from_fn(|i| {
                let (qi, qdi) = if elastic(i) {
                    (sim.motors[leg][i].q, sim.motors[leg][i].qd)
                } else {
                    (q[i], qd[i])
                };
                self.kp[i] * (q_d[i] - qi) - self.kd[i] * qdi + cartesian[i]
            })
        })
    }
}

impl From<Gains> for PdController {
    /// A CPG preset's gains (tables 2.2–2.4).
    fn from(g: Gains) -> Self {
        Self {
            kp: g.kp,
            kd: g.kd,
            kp_c: g.kp_c,
            kd_c: g.kd_c,
        }
    }
}

/// A CPG gait (the CPG report's §2) as joint targets for the quadruped: its network (eqs.
/// 2.1–2.2, forward Euler at the robot's control period, Listing 2.1's 0.001 s at 1 kHz), each
/// foot's target eqs. 2.3–2.4 under its hip at the thigh's offset, and each leg's inverse
/// kinematics to the twelve joint targets (abduction, hip, knee of FR, FL, RR, RL) that
/// [`QuadrupedRobot`] tracks, the feet's heights moved by the gait's attitude term
/// (`cpg::Attitude`, from the robot's roll and pitch). A target out of the leg's reach keeps
/// that leg's last.
#[derive(Debug, Clone)]
pub struct CpgSource {
    gait: Gait,
    network: Network,
    legs: [Leg3; LEGS],
    /// The hips in the trunk frame: which side and end each leg is on.
    hips: [Vec3; LEGS],
    dt: f64,
    /// The loop's time the network has been stepped to, s.
    t: f64,
    /// How a handle steers it (`cpg::Steer::AS_IS` unless told).
    steer: Steer,
    q: [f64; MAX_JOINTS],
}

impl CpgSource {
    /// `gait` on the quadruped of `d`, from its pattern's phases at r = √μ.
    pub fn new(gait: Gait, d: &QuadrupedDescription) -> Self {
        let r = [gait.hopf.mu.sqrt(); LEGS];
        let theta = gait.pattern.phase_offsets()[0];
        Self::starting(gait, d, r, theta)
    }

    /// The same, its network started at amplitudes `r` and phases `theta`.
    pub fn starting(
        gait: Gait,
        d: &QuadrupedDescription,
        r: [f64; LEGS],
        theta: [f64; LEGS],
    ) -> Self {
        let mut source = Self {
            network: Network::new(&gait, r, theta),
            gait,
            legs: std::array::from_fn(|leg| d.leg(leg)),
            hips: std::array::from_fn(|leg| d.hip(leg)),
            dt: 1.0 / d.control_rate_hz,
            t: 0.0,
            steer: Steer::AS_IS,
            q: [0.0; MAX_JOINTS],
        };
        source.solve(0.0, 0.0);
        source
    }

    /// The gait played.
    pub fn gait(&self) -> &Gait {
        &self.gait
    }

    /// Steers the gait from now on.
    pub fn steer(&mut self, steer: Steer) {
        self.steer = steer;
    }

    /// The joint targets at time `t` (s, never decreasing) for the robot in `state`: the
    /// network stepped to `t`.
    pub fn at(&mut self, t: f64, state: &RobotState) -> [f64; MAX_JOINTS] {
        // Half a step's slack: loop times are sums of periods.
        while self.t + 0.5 * self.dt <= t {
            self.network.step(self.dt * self.steer.rate);
            self.t += self.dt;
        }
        let [roll, pitch, _] = state.spatial.roll_pitch_yaw();
        self.solve(roll, pitch);
        self.q
    }

    fn solve(&mut self, roll: f64, pitch: f64) {
        let feet = self.network.foot_targets();
        let h = self.gait.path.h;
        for (leg, k) in self.legs.iter().enumerate() {
            let foot = self.steer.foot(leg, feet[leg], h);
            // The gait's attitude term (`cpg::Attitude`): a leg on the low side reaches further
            // down, one on the high side less far; a roll lifts the +y side, a pitch lowers
            // the +x end.
            let (hip, a) = (self.hips[leg], self.gait.attitude);
            let level = a.roll_m_per_rad * roll * hip[1].signum()
                - a.pitch_m_per_rad * pitch * hip[0].signum();
            let target = Vec3::new(foot[0], k.offset, foot[1] + level);
            if let Ok(q) = k.solve(target) {
                self.q[JOINTS * leg..JOINTS * (leg + 1)].copy_from_slice(q.as_slice());
            }
        }
    }
}

/// The quadruped walking a CPG preset on its own, as the bench and the tests drive it: the
/// preset's [`CpgSource`] commanding a [`QuadrupedRobot`] servoed with the preset's gains
/// (tables 2.2–2.4), one control period per [`CpgWalker::step`].
pub struct CpgWalker {
    robot: QuadrupedRobot,
    cpg: CpgSource,
}

impl CpgWalker {
    /// The robot of `d` standing, about to walk `preset` from its pattern's phases.
    pub fn new(d: &QuadrupedDescription, preset: Preset) -> Self {
        let gait = preset.gait();
        Self {
            robot: QuadrupedRobot::with_gains(d, gait.gains.into()),
            cpg: CpgSource::new(gait, d),
        }
    }

    /// The robot of `d` standing, its network started at amplitudes `r` and phases `theta`.
    pub fn starting(
        d: &QuadrupedDescription,
        preset: Preset,
        r: [f64; LEGS],
        theta: [f64; LEGS],
    ) -> Self {
        let gait = preset.gait();
        Self {
            robot: QuadrupedRobot::with_gains(d, gait.gains.into()),
            cpg: CpgSource::starting(gait, d, r, theta),
        }
    }

    /// One control period: the network to the robot's time, then the robot.
    pub fn step(&mut self) -> Result<(), RobotError> {
        let state = self.robot.state();
        let q = self.cpg.at(state.t, state);
        self.robot
            .command(&RobotCommand::targets(&q[..ROBOT_JOINTS]));
        self.robot.step().map(|_| ())
    }

    /// The simulation.
    pub fn sim(&self) -> &QuadrupedSim {
        self.robot.sim()
    }
}

/// The quadruped behind [`Robot`]: twelve link-side joint targets (abduction, hip, knee of FR,
/// FL, RR, RL; [`RobotCommand::q_d`]) tracked by [`PdController`] with the file's `[servo]`
/// gains (or a gait's own, [`QuadrupedRobot::with_gains`]), one control period per step; the
/// [`RobotState`] with its 3-D part ([`Spatial`]: lateral motion, orientation, ZMP, CoP and
/// the stability margin, every tick).
///
/// The sagittal fields are the 3-D motion projected on x–z: the base is the trunk frame's
/// origin, γ = −pitch (a rotation about −y, the planar robots' sign), each foot its sphere's
/// centre (its clearance the lowest point's height), the CoM the whole robot's.
pub struct QuadrupedRobot {
    sim: QuadrupedSim,
    pd: PdController,
    command: RobotCommand,
    state: RobotState,
    /// The trunk's velocity at the previous step, for the base's mean acceleration.
    velocity: Vec3,
}

/// The quadruped's joints: three per leg.
pub const ROBOT_JOINTS: usize = JOINTS * LEGS;

impl QuadrupedRobot {
    /// The robot of `d` standing, servoed with the file's gains, commanded to hold its pose.
    pub fn new(d: &QuadrupedDescription) -> Self {
        Self::with_gains(d, Gains::from(d.servo).into())
    }

    /// The same with the servo's gains `pd` (a CPG preset's, tables 2.2–2.4).
    pub fn with_gains(d: &QuadrupedDescription, pd: PdController) -> Self {
        let sim = QuadrupedSim::standing(d);
        let now = sim.state();
        let mut robot = Self {
            velocity: now.velocity,
            sim,
            pd,
            command: RobotCommand::targets(&[]),
            state: RobotState::default(),
        };
        robot.state = robot.project(&now, Vec3::zeros());
        robot.command = RobotCommand::targets(&robot.state.q_u[..ROBOT_JOINTS]);
        robot
    }

    /// The simulation.
    pub fn sim(&self) -> &QuadrupedSim {
        &self.sim
    }

    /// The robot state of `s`, the trunk's mean acceleration over the last period `a`.
    fn project(&self, s: &QuadrupedState, a: Vec3) -> RobotState {
        let rotation = s.orientation;
        let (_, pitch, _) = rotation.euler_angles();
        let in_base = |p: Vec3| rotation.inverse() * (p - s.position);
        let stability = self.sim.stability();
        let mut state = RobotState {
            t: s.t,
            joints: ROBOT_JOINTS,
            energy: self.sim.energy(),
            base: BaseState {
                position: Vec2::new(s.position[0], s.position[2]),
                velocity: Vec2::new(s.velocity[0], s.velocity[2]),
                acceleration: Vec2::new(a[0], a[2]),
                gamma: -pitch,
                gamma_rate: -s.angular_velocity[1],
            },
            feet: LEGS,
            ..RobotState::default()
        };
        for (leg, torques) in self.sim.torques().iter().enumerate() {
            for (j, &tau) in torques.iter().enumerate() {
                let i = JOINTS * leg + j;
                state.q_a[i] = s.q_a[leg][j];
                state.qd_a[i] = self.sim.motors[leg][j].qd;
                state.q_u[i] = s.q[leg][j];
                state.qd_u[i] = s.qd[leg][j];
                state.tau_j[i] = tau;
            }
            let (foot, force) = (s.feet[leg], s.foot_forces[leg]);
            let b = in_base(foot);
            state.foot[leg] = FootState {
                contact: force[2] > 0.0,
                force: Vec2::new(force[0], force[2]),
                in_base: Vec2::new(b[0], b[2]),
                in_world: Vec2::new(foot[0], foot[2]),
                clearance: (foot[2] - self.sim.foot_radius).max(0.0),
                lateral: FootLateral {
                    force: force[1],
                    in_base: b[1],
                    in_world: foot[1],
                },
            };
        }
        let com = self.sim.centre_of_mass();
        let com_b = in_base(com);
        state.com = Vec2::new(com[0], com[2]);
        state.com_in_base = Vec2::new(com_b[0], com_b[2]);
        let q = rotation.quaternion();
        let point = |p: Option<Point>| p.map_or([f64::NAN; 2], |p| [p[0], p[1]]);
        state.spatial = Spatial {
            y: [s.position[1], s.velocity[1], a[1]],
            orientation: [q.w, q.i, q.j, q.k],
            angular_velocity: s.angular_velocity.into(),
            com_y: [com[1], com_b[1]],
            zmp: point(stability.zmp),
            cop: point(stability.cop),
            margin: stability.margin.unwrap_or(f64::NAN),
        };
        state
    }
}

impl Robot for QuadrupedRobot {
    fn joints(&self) -> usize {
        ROBOT_JOINTS
    }

    fn period(&self) -> f64 {
        self.sim.period()
    }

    fn command(&mut self, command: &RobotCommand) {
        self.command = *command;
    }

    fn step(&mut self) -> Result<&RobotState, RobotError> {
        let now = self.sim.state();
        let u = if self.command.enabled {
            let q = &self.command.q_d;
            let q_d: PerJoint =
                std::array::from_fn(|leg| std::array::from_fn(|j| q[JOINTS * leg + j]));
            self.pd.joint_torques(&self.sim, &now, &q_d)
        } else {
            [[0.0; JOINTS]; LEGS]
        };
        self.sim.step(&u).map_err(|e| match e {
            QuadrupedSimError::Diverged {
                tick,
                quantity,
                value,
            } => RobotError::Diverged {
                tick,
                t: self.state.t,
                quantity,
                value,
            },
        })?;
        let after = self.sim.state();
        let a = (after.velocity - self.velocity) / self.sim.period();
        let state = self.project(&after, a);
        // The trunk's check inside the simulation misses a joint gone wrong that has not yet
        // thrown it (a NaN target reaches the motors first): every robot's check on the state.
        super::Diverge::check(&state, self.sim.tick)?;
        self.velocity = after.velocity;
        self.state = state;
        Ok(&self.state)
    }

    fn state(&self) -> &RobotState {
        &self.state
    }

    fn ledger(&self) -> Option<Ledger> {
        Some(self.sim.ledger())
    }
}

const _: () = assert!(ROBOT_JOINTS <= MAX_JOINTS);
