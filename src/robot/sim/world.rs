//! The rapier2d side of the simulated robots: a planar world of rigid links joined by revolute
//! impulse joints (the ground is [`super::contact`]'s), and the conversions between rapier's glam vectors and
//! telerun's nalgebra ones.
//!
//! The world's x–y plane is telerun's x–z plane (x forward, z up). A link body's frame has its
//! origin at the joint to its parent and the link along the body's −y axis, so a body's
//! rotation angle is the link's absolute angle in telerun's convention (from −z towards +x);
//! telerun reads joint angles from the bodies' rotations.
//!
//! Two choices keep the light, lightly damped links honest (both measured on a lone elastic
//! link, `tests/it/sim_physics.rs`):
//! - impulse joints, not rapier's multibodies: a multibody joint carries a default damping of
//!   0.1 N m s/rad (it stopped a 13 Hz link oscillation within a second) and, even without it,
//!   its semi-implicit integration lost 96 % of the amplitude in 10 s;
//! - one solver iteration per step: the spring torques are computed once per step, and
//!   rapier's substeps integrate them against positions they were not computed for, which
//!   pumped that link's amplitude up twentyfold in 10 s at the default four.

use rapier2d_f64::prelude::{
    MassProperties, PhysicsWorld, Pose, RevoluteJointBuilder, RigidBodyBuilder, RigidBodyHandle,
    Vector,
};

use crate::kinematics::Vec2;
use crate::robot::BaseState;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// Inertial properties of one rigid link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass, kg (inertia and, scaled by `weight_fraction`, weight).
    pub mass: f64,
    /// Moment of inertia about the centre of mass, kg m².
    pub inertia: f64,
    /// Centre of mass in the body frame, m.
    pub com: Vec2,
    /// The fraction of `mass` that gravity acts on (< 1 for the hopper's base, which carries
    /// the boom's inertia without its weight).
    pub weight_fraction: f64,
}

impl Inertia {
    /// A uniform rod of `mass` and `length` hanging from its joint along −y.
    pub fn rod(mass: f64, length: f64) -> Self {
        Self {
            mass,
            inertia: mass * length * length / 12.0,
            com: Vec2::new(0.0, -length / 2.0),
            weight_fraction: 1.0,
        }
    }
}

pub(crate) fn to_glam(v: Vec2) -> Vector {
    Vector::new(v[0], v[1])
}

pub(crate) fn from_glam(v: Vector) -> Vec2 {
    Vec2::new(v.x, v.y)
}

/// A rigid body's velocity field at one moment: its centre of mass's velocity and its
/// angular velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Velocity of the centre of mass, m/s.
    pub linvel: Vec2,
    /// Angular velocity, rad/s.
    pub angvel: f64,
    /// The centre of mass, m.
    pub com: Vec2,
}

impl Motion {
    /// The velocity of the body's material point at `arm` from its centre of mass, m/s.
    pub fn velocity(&self, arm: Vec2) -> Vec2 {
        self.linvel + Vec2::new(-self.angvel * arm[1], self.angvel * arm[0])
    }
}

/// A planar rapier world of rigid links and joints; the ground (z = 0) is not rapier's but
/// [`super::contact`]'s, applied as forces.
pub struct PlanarWorld {
    /// rapier's state.
    pub physics: PhysicsWorld,
}

impl PlanarWorld {
    /// A world stepping at `dt` seconds.
    pub fn new(dt: f64) -> Self {
        let mut physics = PhysicsWorld {
            gravity: Vector::new(0.0, -GRAVITY),
            ..PhysicsWorld::default()
        };
        physics.integration_parameters.dt = dt;
        physics.integration_parameters.num_solver_iterations = 1;
        Self { physics }
    }

    fn body(inertia: &Inertia, pose: Pose) -> RigidBodyBuilder {
        RigidBodyBuilder::dynamic()
            .pose(pose)
            .additional_mass_properties(MassProperties::new(
                to_glam(inertia.com),
                inertia.mass,
                inertia.inertia,
            ))
            .gravity_scale(inertia.weight_fraction)
            .can_sleep(false)
    }

    /// The base: free to move in x and z, its pitch locked or free, starting at `position`
    /// and `pitch` (rad).
    pub fn add_base(
        &mut self,
        inertia: &Inertia,
        position: Vec2,
        pitch: f64,
        pitch_locked: bool,
    ) -> RigidBodyHandle {
        let mut body = Self::body(inertia, Pose::new(to_glam(position), pitch));
        if pitch_locked {
            body = body.lock_rotations();
        }
        self.physics.insert_body(body)
    }

    /// Sets a body's linear velocity (a push at the start), m/s.
    pub fn push(&mut self, body: RigidBodyHandle, velocity: Vec2) {
        self.physics.bodies[body].set_linvel(to_glam(velocity), true);
    }

    /// A link hinged to `parent` at `anchor` (parent frame), its own frame origin at the hinge,
    /// starting at absolute angle `angle` (rad). `parent_pose` is the parent's start pose.
    pub fn add_hinged(
        &mut self,
        parent: RigidBodyHandle,
        parent_pose: Pose,
        anchor: Vec2,
        inertia: &Inertia,
        angle: f64,
    ) -> RigidBodyHandle {
        let origin = parent_pose.transform_point(to_glam(anchor));
        let child = self
            .physics
            .insert_body(Self::body(inertia, Pose::new(origin, angle)));
        let joint = RevoluteJointBuilder::new()
            .local_anchor1(to_glam(anchor))
            .local_anchor2(Vector::ZERO)
            .contacts_enabled(false);
        self.physics
            .impulse_joints
            .insert(parent, child, joint, true);
        child
    }

    /// A body's pose: frame origin in the world (m) and rotation (rad).
    pub fn pose(&self, body: RigidBodyHandle) -> (Vec2, f64) {
        let b = &self.physics.bodies[body];
        (from_glam(b.translation()), b.rotation().angle())
    }

    /// A body's velocity at its frame origin (m/s) and its angular velocity (rad/s).
    pub fn velocity(&self, body: RigidBodyHandle) -> (Vec2, f64) {
        let b = &self.physics.bodies[body];
        (from_glam(b.velocity_at_point(b.translation())), b.angvel())
    }

    /// The velocity of a body's centre of mass, m/s.
    pub fn linear_velocity(&self, body: RigidBodyHandle) -> Vec2 {
        from_glam(self.physics.bodies[body].linvel())
    }

    /// A base body's pose and velocity at its frame origin, as the robot state reports them
    /// (the acceleration is the robot's to fill: it spans a control period).
    pub fn base_state(&self, body: RigidBodyHandle) -> BaseState {
        let (position, gamma) = self.pose(body);
        let (velocity, gamma_rate) = self.velocity(body);
        BaseState {
            position,
            velocity,
            acceleration: Vec2::zeros(),
            gamma,
            gamma_rate,
        }
    }

    /// A body's centre of mass in the world, m (from its pose, so it holds before the first
    /// step too).
    pub fn center_of_mass(&self, body: RigidBodyHandle, inertia: &Inertia) -> Vec2 {
        from_glam(
            self.physics.bodies[body]
                .position()
                .transform_point(to_glam(inertia.com)),
        )
    }

    /// Applies a torque that acts between two bodies: +τ on `on`, −τ on `from`.
    pub fn add_internal_torque(&mut self, on: RigidBodyHandle, from: RigidBodyHandle, tau: f64) {
        self.physics.bodies[on].add_torque(tau, false);
        self.physics.bodies[from].add_torque(-tau, false);
    }

    /// Clears the forces and torques applied for the previous physics step.
    pub fn reset_forces(&mut self, bodies: &[RigidBodyHandle]) {
        for &b in bodies {
            let body = &mut self.physics.bodies[b];
            body.reset_torques(false);
            body.reset_forces(false);
        }
    }

    /// The work a force did on `body` over the last step, J: the force (applied at `point` before
    /// the step, [`PlanarWorld::apply_force`]) times the mean velocity of that material point,
    /// `before` (the body's motion before the step) and now. rapier changes a body's velocity
    /// by the force's impulse F dt, and F dt (v + v') / 2 is exactly the kinetic energy that
    /// adds, so this is the work that the ledger can balance.
    pub fn work(&self, body: RigidBodyHandle, before: &Motion, point: Vec2, force: Vec2) -> f64 {
        let after = self.motion(body);
        let arm = point - before.com;
        let v = (before.velocity(arm) + after.velocity(arm)) / 2.0;
        force.dot(&v) * self.physics.integration_parameters.dt
    }

    /// The work a torque `tau` acting between `on` (+τ) and `from` (−τ) did over the last step,
    /// J, with the bodies' mean angular velocities (see [`PlanarWorld::work`]).
    pub fn torque_work(
        &self,
        tau: f64,
        on: (RigidBodyHandle, &Motion),
        from: (RigidBodyHandle, &Motion),
    ) -> f64 {
        let mean = |(body, before): (RigidBodyHandle, &Motion)| {
            (before.angvel + self.physics.bodies[body].angvel()) / 2.0
        };
        tau * (mean(on) - mean(from)) * self.physics.integration_parameters.dt
    }

    /// The work the joints did on `bodies` over the last step, J: the change of their kinetic
    /// energy (each body with its motion `before`) that neither gravity nor the `applied` work
    /// (of the springs' torques and the pads' forces, [`PlanarWorld::work`],
    /// [`PlanarWorld::torque_work`]) accounts for. Ideal joints do none; rapier's, solved by one
    /// iteration per step, take a little in every step under load (their position correction),
    /// less at a higher physics rate.
    pub fn joint_work(&self, bodies: &[(RigidBodyHandle, &Inertia, &Motion)], applied: f64) -> f64 {
        let dt = self.physics.integration_parameters.dt;
        let change: f64 = bodies
            .iter()
            .map(|(body, inertia, before)| {
                let after = self.motion(*body);
                let kinetic = |m: &Motion| {
                    0.5 * inertia.mass * m.linvel.norm_squared()
                        + 0.5 * inertia.inertia * m.angvel.powi(2)
                };
                let weight = inertia.mass * inertia.weight_fraction * GRAVITY;
                let gravity = -weight * dt * (before.linvel[1] + after.linvel[1]) / 2.0;
                kinetic(&after) - kinetic(before) - gravity
            })
            .sum();
        change - applied
    }

    /// Applies `force` (N, world) at `point` (world) of `body` for the next step.
    pub fn apply_force(&mut self, body: RigidBodyHandle, force: Vec2, point: Vec2) {
        self.physics.bodies[body].add_force_at_point(to_glam(force), to_glam(point), false);
    }

    /// A body's velocity field now.
    pub fn motion(&self, body: RigidBodyHandle) -> Motion {
        let b = &self.physics.bodies[body];
        Motion {
            linvel: from_glam(b.linvel()),
            angvel: b.angvel(),
            com: from_glam(b.center_of_mass()),
        }
    }

    /// Kinetic energy of a body (translation of its centre of mass and rotation), J.
    pub fn kinetic_energy(&self, body: RigidBodyHandle, inertia: &Inertia) -> f64 {
        let b = &self.physics.bodies[body];
        let v = from_glam(b.linvel());
        0.5 * inertia.mass * v.norm_squared() + 0.5 * inertia.inertia * b.angvel().powi(2)
    }

    /// Potential energy of a body in gravity (its weight only), J.
    pub fn potential_energy(&self, body: RigidBodyHandle, inertia: &Inertia) -> f64 {
        inertia.mass * inertia.weight_fraction * GRAVITY * self.center_of_mass(body, inertia)[1]
    }

    /// Advances rapier one step.
    pub fn step(&mut self) {
        self.physics.step();
    }
}
