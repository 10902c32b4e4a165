//! The rapier2d side of the simulated robots: a planar world with the ground, rigid links
//! joined by revolute impulse joints, and the conversions between rapier's glam vectors and
//! telerun's nalgebra ones.
//!
//! The world's x–y plane is telerun's x–z plane (x forward, z up). A link body's frame has its
//! origin at the joint to its parent and the link along the body's −y axis, so a body's
//! rotation angle is the link's absolute angle in telerun's convention (from −z towards +x);
//! telerun reads joint angles from the bodies' rotations.
//!
//! Two choices keep the light, lightly damped links honest (both measured on a lone elastic
//! link, `tests/sim_physics.rs`):
//! - impulse joints, not rapier's multibodies: a multibody joint carries a default damping of
//!   0.1 N m s/rad (it stopped a 13 Hz link oscillation within a second) and, even without it,
//!   its semi-implicit integration lost 96 % of the amplitude in 10 s;
//! - one solver iteration per step: the spring torques are computed once per step, and
//!   rapier's substeps integrate them against positions they were not computed for, which
//!   pumped that link's amplitude up twentyfold in 10 s at the default four.

use rapier2d_f64::prelude::{
    ColliderBuilder, ColliderHandle, Group, InteractionGroups, InteractionTestMode, MassProperties,
    PhysicsWorld, Pose, RevoluteJointBuilder, RigidBodyBuilder, RigidBodyHandle,
    SpringCoefficients, Vector,
};

use crate::kinematics::Vec2;
use crate::robot::BaseState;

/// Collision group of the ground; robot parts are in another and collide only with it.
const GROUND: Group = Group::GROUP_1;
const ROBOT: Group = Group::GROUP_2;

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

/// A planar rapier world with a flat ground at z = 0 and one robot multibody.
pub struct PlanarWorld {
    /// rapier's state.
    pub physics: PhysicsWorld,
    /// The ground's collider.
    pub ground: ColliderHandle,
}

impl PlanarWorld {
    /// A world stepping at `dt` seconds with a ground of friction coefficient `friction`.
    pub fn new(dt: f64, friction: f64) -> Self {
        let mut physics = PhysicsWorld {
            gravity: Vector::new(0.0, -GRAVITY),
            ..PhysicsWorld::default()
        };
        physics.integration_parameters.dt = dt;
        physics.integration_parameters.num_solver_iterations = 1;
        // rapier's contact softness is a natural frequency, so its stiffness scales with the
        // mass behind the contact: the default 60 Hz let the hopper's 47 g shank sink 7 mm into
        // the ground under the spring's 20 N. 1 kHz keeps it under 0.1 mm.
        physics.integration_parameters.static_contact_softness =
            SpringCoefficients::new(1000.0, 1.0);
        let (_, ground) = physics.insert(
            RigidBodyBuilder::fixed(),
            ColliderBuilder::cuboid(1000.0, 1.0)
                .translation(Vector::new(0.0, -1.0))
                .friction(friction)
                .restitution(0.0)
                .collision_groups(InteractionGroups::new(
                    GROUND,
                    ROBOT,
                    InteractionTestMode::And,
                )),
        );
        Self { physics, ground }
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
    /// with zero pitch.
    pub fn add_base(
        &mut self,
        inertia: &Inertia,
        position: Vec2,
        pitch_locked: bool,
    ) -> RigidBodyHandle {
        let mut body = Self::body(inertia, Pose::new(to_glam(position), 0.0));
        if pitch_locked {
            body = body.lock_rotations();
        }
        self.physics.insert_body(body)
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

    /// Attaches a collider to a robot body; it collides with the ground only.
    pub fn add_collider(
        &mut self,
        body: RigidBodyHandle,
        collider: ColliderBuilder,
    ) -> ColliderHandle {
        let collider = collider
            .density(0.0)
            .collision_groups(InteractionGroups::new(
                ROBOT,
                GROUND,
                InteractionTestMode::And,
            ));
        let bodies = &mut self.physics.bodies;
        self.physics
            .colliders
            .insert_with_parent(collider, body, bodies)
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

    /// A base body's pose and velocity at its frame origin, as the robot state reports them.
    pub fn base_state(&self, body: RigidBodyHandle) -> BaseState {
        let (position, gamma) = self.pose(body);
        let (velocity, gamma_rate) = self.velocity(body);
        BaseState {
            position,
            velocity,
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

    /// Clears the torques applied for the previous physics step.
    pub fn reset_torques(&mut self, bodies: &[RigidBodyHandle]) {
        for &b in bodies {
            self.physics.bodies[b].reset_torques(false);
        }
    }

    /// The ground's force on `foot` during the last step (N, world x–z: normal and friction),
    /// if it pushed: a contact pair within rapier's prediction distance but without force is
    /// no contact.
    pub fn ground_force(&self, foot: ColliderHandle) -> Option<Vec2> {
        let pair = self.physics.narrow_phase.contact_pair(self.ground, foot)?;
        let mut on_first = Vec2::zeros();
        for manifold in pair.solver_manifolds() {
            // rapier applies a contact's impulses to the pair's first collider along
            // −normal and along that direction's orthonormal (−n_y, n_x) rotated: (n_y, −n_x).
            let n = from_glam(manifold.data.normal);
            let tangent = Vec2::new(n[1], -n[0]);
            for point in &manifold.points {
                on_first += -n * point.data.impulse + tangent * point.data.tangent_impulse[0];
            }
        }
        let on_foot = if pair.collider1 == foot {
            on_first
        } else {
            -on_first
        };
        let force = on_foot / self.physics.integration_parameters.dt;
        (force[1] > 0.0).then_some(force)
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
