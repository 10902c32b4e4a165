//! The simulated biped C-Runner (thesis 4.1, 4.2; tables 4.1, 4.2).
//!
//! rapier2d carries a torso free in x and z (pitch γ locked by default) and two legs of thigh,
//! shank and foot, hinged in series at hip, knee and ankle; both hips sit at the base frame's
//! origin. Six series elastic actuators act on the serial joints (+τ_j on the child link, −τ_j
//! on its parent), their motors integrated by telerun at the physics rate.
//!
//! Every body touches the ground ([`super::contact`]'s compliant pads), so that a fall is a
//! fall: the torso is a box (its four corners), each foot a box (heel and toe of the sole, the
//! two corners above them) and each leg's knee a point. On flat ground a straight edge's lowest
//! point is one of its ends, so these points are every link's collider: the thigh's ends are
//! the hip (on the torso's lower edge) and the knee, the shank's the knee and the ankle (on the
//! foot's upper edge). Only the soles' pads are the feet's contact in the robot's state.
//!
//! The link-side targets are realised by the ESπ controller (eq. 4.3–4.6), evaluated once per
//! control tick:
//! - u_u = −K_p,u (q_u − q_d,u) − K_d,u q̇_u (eq. 4.4), with K_d,u diagonal:
//!   K_d,u,i = 2 ζ_i √(K_p,u,i I_i), where ζ_i are table 4.2's damping ratios and I_i the
//!   inertia of everything distal to joint i about that joint at the start pose (a diagonal,
//!   constant stand-in for the thesis's configuration-dependent K_d,u(q_u)).
//! - q̄_a = q_a − K⁻¹ u_u (eq. 4.3); u_a = −K_d,a q̄̇_a with K_d,a = c √(B K) (eq. 4.5).
//! - u = u_a + u_u + B K⁻¹ ü_u (eq. 4.6). u̇_u and ü_u come from a critically damped
//!   second-order state-variable filter on u_u (20 Hz): ẍ_f = ω² (u_u − x_f) − 2 ω ẋ_f, so
//!   ü_u ≈ ẍ_f and u̇_u ≈ ẋ_f — a differentiator that stays bounded on contact noise.

use std::f64::consts::PI;

use rapier2d_f64::prelude::{Pose, RigidBodyHandle, Vector};

use super::actuator::{Motor, MotorParams};
use super::contact::{Compliance, Point};
use super::world::{to_glam, Inertia, PlanarWorld};
use super::{fill_joints, follow_angle, rotate, Diverge};
use crate::config::robot::BipedDescription;
use crate::kinematics::Side;
use crate::kinematics::{coupled_to_serial, Vec2};
use crate::mapping::ankle_parallel;
use crate::robot::{Ledger, Robot, RobotCommand, RobotError, RobotState};

/// The biped's joints: hip, knee, ankle, left then right.
pub const JOINTS: usize = 6;

/// Corner frequency of the filter that differentiates u_u, Hz.
const DIFFERENTIATOR_HZ: f64 = 20.0;

/// One leg's bodies.
#[derive(Debug, Clone, Copy)]
struct Leg {
    thigh: RigidBodyHandle,
    shank: RigidBodyHandle,
    foot: RigidBodyHandle,
}

/// One contact point of a body with the ground.
#[derive(Debug, Clone, Copy)]
struct Pad {
    /// The body, an index into [`BipedSim::bodies`].
    body: usize,
    /// Where on the body, in its frame, m.
    at: Vec2,
    /// The leg whose sole this pad is (heel or toe): its force is that foot's contact.
    sole: Option<usize>,
    /// The pad's tangential spring.
    point: Point,
}

/// Contact points: torso 4, per leg knee and 4 foot corners.
const PADS: usize = 4 + 2 * 5;

impl Leg {
    /// The serial chain from the torso to the foot.
    fn chain(&self, torso: RigidBodyHandle) -> [RigidBodyHandle; 4] {
        [torso, self.thigh, self.shank, self.foot]
    }
}

/// The ESπ controller's gains and its differentiator state, per joint.
#[derive(Debug, Clone, Copy)]
struct Esp {
    k_pu: [f64; JOINTS],
    k_du: [f64; JOINTS],
    k_da: [f64; JOINTS],
    /// x_f and ẋ_f of the state-variable filter on u_u.
    filtered: [f64; JOINTS],
    filtered_rate: [f64; JOINTS],
    omega: f64,
}

/// The biped in simulation.
pub struct BipedSim {
    world: PlanarWorld,
    torso: RigidBodyHandle,
    legs: [Leg; 2],
    /// Torso, then per leg thigh, shank, foot.
    inertia: [Inertia; 4],
    motors: [Motor; JOINTS],
    params: [MotorParams; JOINTS],
    esp: Esp,
    /// Every body's contact points with the ground.
    pads: [Pad; PADS],
    compliance: Compliance,
    /// Motor torques u for the current tick.
    u: [f64; JOINTS],
    /// The serial link angles q_u, continuous ([`BipedSim::track_links`]).
    q_u: [f64; JOINTS],
    command: RobotCommand,
    physics_steps: usize,
    period: f64,
    tick: u64,
    state: RobotState,
    /// The ledger's flows since the start (its stored parts are filled when asked).
    flows: Ledger,
}

impl BipedSim {
    /// The biped standing with both ankles at the mapping's x_0, feet flat, γ = 0.
    pub fn new(d: &BipedDescription) -> Self {
        let leg = d.leg.two_link();
        let b = &d.body;
        let q_abs = leg
            .solve(Vec2::from(d.mapping.x0_m), d.leg.knee)
            .expect("a validated description's x_0 lies in the workspace");
        let q_serial = coupled_to_serial(q_abs);
        let ankle = ankle_parallel(q_serial, 0.0);
        let q_leg = [q_serial[0], q_serial[1], ankle];
        let torso_inertia = Inertia {
            mass: b.torso_mass_kg,
            inertia: b.torso_inertia_kg_m2,
            com: Vec2::new(0.0, b.torso_com_height_m),
            weight_fraction: 1.0,
        };
        let thigh_inertia = Inertia::rod(b.thigh_mass_kg, leg.l1);
        let shank_inertia = Inertia::rod(b.shank_mass_kg, leg.l2);
        // The foot: a box under the ankle reaching further forward than back.
        let (half_length, half_height) = (b.foot_length_m / 2.0, b.ankle_height_m / 2.0);
        let foot_center = Vec2::new(half_length - 0.3 * b.foot_length_m, -half_height);
        let foot_inertia = Inertia {
            mass: b.foot_mass_kg,
            inertia: b.foot_mass_kg * (b.foot_length_m.powi(2) + b.ankle_height_m.powi(2)) / 12.0,
            com: foot_center,
            weight_fraction: 1.0,
        };
        let dt = 1.0 / d.simulation.physics_rate_hz;
        let mut world = PlanarWorld::new(dt);
        let hip = Vec2::new(0.0, -leg.foot(q_abs)[1] + b.ankle_height_m);
        let torso = world.add_base(&torso_inertia, hip, 0.0, b.gamma_locked);
        let torso_pose = Pose::new(to_glam(hip), 0.0);
        let legs = Side::BOTH.map(|_| {
            let thigh =
                world.add_hinged(torso, torso_pose, Vec2::zeros(), &thigh_inertia, q_abs[0]);
            let thigh_pose = Pose::new(to_glam(hip), q_abs[0]);
            let shank = world.add_hinged(
                thigh,
                thigh_pose,
                Vec2::new(0.0, -leg.l1),
                &shank_inertia,
                q_abs[1],
            );
            let shank_pose = Pose::new(
                thigh_pose.transform_point(Vector::new(0.0, -leg.l1)),
                q_abs[1],
            );
            let foot = world.add_hinged(
                shank,
                shank_pose,
                Vec2::new(0.0, -leg.l2),
                &foot_inertia,
                0.0,
            );
            Leg { thigh, shank, foot }
        });
        let pad = |body: usize, at: Vec2, sole: Option<usize>| Pad {
            body,
            at,
            sole,
            point: Point::default(),
        };
        let (half_width, height) = (b.torso_width_m / 2.0, b.torso_height_m);
        let torso_pads = [(-1.0, 0.0), (1.0, 0.0), (-1.0, 1.0), (1.0, 1.0)]
            .map(|(x, z)| pad(0, Vec2::new(x * half_width, z * height), None));
        let leg_pads = |side: usize| {
            let corner = |x: f64, z: f64| foot_center + Vec2::new(x * half_length, z * half_height);
            [
                pad(2 + 3 * side, Vec2::zeros(), None),
                pad(3 + 3 * side, corner(-1.0, -1.0), Some(side)),
                pad(3 + 3 * side, corner(1.0, -1.0), Some(side)),
                pad(3 + 3 * side, corner(-1.0, 1.0), None),
                pad(3 + 3 * side, corner(1.0, 1.0), None),
            ]
        };
        let [left, right] = [0, 1].map(leg_pads);
        let pads: [Pad; PADS] = std::array::from_fn(|k| match k {
            0..4 => torso_pads[k],
            4..9 => left[k - 4],
            _ => right[k - 9],
        });
        let a = &d.actuators;
        let params = MotorParams::frictionless(
            &a.motor_inertia_kg_m2,
            &a.spring_stiffness_nm_per_rad,
            &a.spring_damping_nm_s_per_rad,
            &a.torque_limit_nm,
        );
        // Inertia distal to hip, knee and ankle about each joint at the start pose.
        let knee_point = leg.knee(q_abs);
        let ankle_point = leg.foot(q_abs);
        let about =
            |i: &Inertia, com: Vec2, joint: Vec2| i.inertia + i.mass * (com - joint).norm_squared();
        let thigh_com = knee_point / 2.0;
        let shank_com = (knee_point + ankle_point) / 2.0;
        let foot_com = ankle_point + foot_center;
        let distal = [
            about(&thigh_inertia, thigh_com, Vec2::zeros())
                + about(&shank_inertia, shank_com, Vec2::zeros())
                + about(&foot_inertia, foot_com, Vec2::zeros()),
            about(&shank_inertia, shank_com, knee_point)
                + about(&foot_inertia, foot_com, knee_point),
            about(&foot_inertia, foot_com, ankle_point),
        ];
        let e = &d.esp;
        let esp = Esp {
            k_pu: e.link_stiffness_nm_per_rad,
            k_du: std::array::from_fn(|j| {
                2.0 * e.link_damping_ratio[j]
                    * (e.link_stiffness_nm_per_rad[j] * distal[j % 3]).sqrt()
            }),
            k_da: std::array::from_fn(|j| {
                e.motor_damping_factor
                    * (a.motor_inertia_kg_m2[j] * a.spring_stiffness_nm_per_rad[j]).sqrt()
            }),
            filtered: [0.0; JOINTS],
            filtered_rate: [0.0; JOINTS],
            omega: 2.0 * PI * DIFFERENTIATOR_HZ,
        };
        let start: [f64; JOINTS] = std::array::from_fn(|j| q_leg[j % 3]);
        let mut sim = Self {
            world,
            torso,
            legs,
            inertia: [torso_inertia, thigh_inertia, shank_inertia, foot_inertia],
            motors: start.map(|q| Motor { q, qd: 0.0 }),
            params,
            esp,
            pads,
            compliance: Compliance::from(&d.contact),
            u: [0.0; JOINTS],
            q_u: start,
            command: RobotCommand::targets(&start),
            physics_steps: (d.simulation.physics_rate_hz / d.control_rate_hz).round() as usize,
            period: 1.0 / d.control_rate_hz,
            tick: 0,
            state: RobotState::default(),
            flows: Ledger::default(),
        };
        sim.state = sim.observe([None, None], Vec2::zeros());
        sim
    }

    /// Serial link angles (as last tracked, [`BipedSim::track_links`]) and rates, hip, knee,
    /// ankle left then right.
    fn links(&self) -> ([f64; JOINTS], [f64; JOINTS]) {
        let mut qd = [0.0; JOINTS];
        for (side, leg) in self.legs.iter().enumerate() {
            let chain = leg.chain(self.torso);
            for i in 0..3 {
                let (parent, child) = (chain[i], chain[i + 1]);
                qd[3 * side + i] = self.world.velocity(child).1 - self.world.velocity(parent).1;
            }
        }
        (self.q_u, qd)
    }

    /// Follows the link angles from the bodies' rotations, continuously ([`follow_angle`]).
    fn track_links(&mut self) {
        for (side, leg) in self.legs.iter().enumerate() {
            let chain = leg.chain(self.torso);
            for i in 0..3 {
                let (parent, child) = (chain[i], chain[i + 1]);
                let wrapped = self.world.pose(child).1 - self.world.pose(parent).1;
                follow_angle(&mut self.q_u[3 * side + i], wrapped);
            }
        }
    }

    /// Eq. 4.3–4.6: the motor torques for this tick from the link state and the targets.
    fn esp_torques(&mut self, q_u: &[f64; JOINTS], qd_u: &[f64; JOINTS]) {
        let dt = self.period;
        let e = &mut self.esp;
        for j in 0..JOINTS {
            let u_u = -e.k_pu[j] * (q_u[j] - self.command.q_d[j]) - e.k_du[j] * qd_u[j];
            let u_u_ddot =
                e.omega * e.omega * (u_u - e.filtered[j]) - 2.0 * e.omega * e.filtered_rate[j];
            e.filtered_rate[j] += dt * u_u_ddot;
            e.filtered[j] += dt * e.filtered_rate[j];
            let p = &self.params[j];
            let qbar_rate = self.motors[j].qd - e.filtered_rate[j] / p.stiffness;
            let u_a = -e.k_da[j] * qbar_rate;
            self.u[j] = if self.command.enabled {
                u_a + u_u + p.inertia / p.stiffness * u_u_ddot
            } else {
                0.0
            };
        }
    }

    /// Where `pad` is in the world, m.
    fn pad_point(&self, pad: &Pad) -> Vec2 {
        let (origin, angle) = self.world.pose(self.bodies()[pad.body]);
        origin + rotate(pad.at, angle)
    }

    /// The inertia of body `k` of [`BipedSim::bodies`].
    fn inertia_of(&self, k: usize) -> &Inertia {
        &self.inertia[if k == 0 { 0 } else { 1 + (k - 1) % 3 }]
    }

    /// Every body: torso, then thigh, shank and foot of each leg.
    fn bodies(&self) -> [RigidBodyHandle; 7] {
        let [l, r] = self.legs;
        [
            self.torso, l.thigh, l.shank, l.foot, r.thigh, r.shank, r.foot,
        ]
    }

    /// The ledger now: the flows since the start and the energy stored at this moment.
    fn balance(&self) -> Ledger {
        let (q_u, _) = self.links();
        let bodies = self.bodies();
        let inertia = |k: usize| self.inertia_of(k);
        Ledger {
            motor_kinetic: (0..JOINTS)
                .map(|j| self.params[j].kinetic_energy(&self.motors[j]))
                .sum(),
            spring: (0..JOINTS)
                .map(|j| self.params[j].elastic_energy(&self.motors[j], q_u[j]))
                .sum(),
            kinetic: (0..bodies.len())
                .map(|k| self.world.kinetic_energy(bodies[k], inertia(k)))
                .sum(),
            potential: (0..bodies.len())
                .map(|k| self.world.potential_energy(bodies[k], inertia(k)))
                .sum(),
            ..self.flows
        }
        .with_pads(
            &self
                .pads
                .map(|pad| pad.point.energy(&self.compliance, self.pad_point(&pad))),
        )
    }

    fn observe(&self, forces: [Option<Vec2>; 2], acceleration: Vec2) -> RobotState {
        let (q_u, qd_u) = self.links();
        let (hip, gamma) = self.world.pose(self.torso);
        let mut state = RobotState {
            t: self.tick as f64 * self.period,
            joints: JOINTS,
            feet: 2,
            ..RobotState::default()
        };
        fill_joints(&mut state, &self.motors, &self.params, &q_u, &qd_u);
        state.energy = self.flows.spring_input;
        state.base = self.world.base_state(self.torso);
        state.base.acceleration = acceleration;
        let mut weighted =
            self.world.center_of_mass(self.torso, &self.inertia[0]) * self.inertia[0].mass;
        let mut total = self.inertia[0].mass;
        for (side, leg) in self.legs.iter().enumerate() {
            let (ankle, _) = self.world.pose(leg.foot);
            let foot = &mut state.foot[side];
            foot.contact = forces[side].is_some();
            foot.force = forces[side].unwrap_or_else(Vec2::zeros);
            foot.in_world = ankle;
            foot.in_base = rotate(ankle - hip, -gamma);
            // The lowest of the foot's corners above the ground.
            foot.clearance = self
                .pads
                .iter()
                .filter(|p| p.body == 3 + 3 * side)
                .map(|p| self.pad_point(p)[1])
                .fold(f64::INFINITY, f64::min)
                .max(0.0);
            for (body, inertia) in [leg.thigh, leg.shank, leg.foot]
                .iter()
                .zip(&self.inertia[1..])
            {
                weighted += self.world.center_of_mass(*body, inertia) * inertia.mass;
                total += inertia.mass;
            }
        }
        state.com = weighted / total;
        state.com_in_base = rotate(state.com - hip, -gamma);
        state
    }
}

impl Robot for BipedSim {
    fn joints(&self) -> usize {
        JOINTS
    }

    fn period(&self) -> f64 {
        self.period
    }

    fn command(&mut self, command: &RobotCommand) {
        self.command = *command;
    }

    fn step(&mut self) -> Result<&RobotState, RobotError> {
        let (q_u, qd_u) = self.links();
        self.esp_torques(&q_u, &qd_u);
        let h = self.world.physics.integration_parameters.dt;
        let mut impulse = [Vec2::zeros(); 2];
        let mut touched = [false; 2];
        let mut flows = self.flows;
        let velocity = self.world.velocity(self.torso).0;
        for _ in 0..self.physics_steps {
            let (q_u, qd_u) = self.links();
            let mut tau = [0.0; JOINTS];
            for j in 0..JOINTS {
                let step =
                    self.params[j].advance(&mut self.motors[j], self.u[j], q_u[j], qd_u[j], h);
                tau[j] = step.tau_j;
                flows.motor_work += step.motor_work;
                flows.spring_input += step.spring_input;
                flows.spring_input_positive += step.spring_input.max(0.0);
                flows.motor_friction += step.friction;
                flows.spring_damping += step.damping;
            }
            self.world.reset_forces(&self.bodies());
            for (side, leg) in self.legs.iter().enumerate() {
                let chain = leg.chain(self.torso);
                for i in 0..3 {
                    self.world
                        .add_internal_torque(chain[i + 1], chain[i], tau[3 * side + i]);
                }
            }
            // Every pad: where, how its body moves, the ground's force.
            let bodies = self.bodies();
            let motion = bodies.map(|b| self.world.motion(b));
            let mut pads = [(Vec2::zeros(), Vec2::zeros()); PADS];
            for k in 0..PADS {
                let point = self.pad_point(&self.pads[k]);
                let m = &motion[self.pads[k].body];
                let v = m.velocity(point - m.com);
                let force = self.pads[k]
                    .point
                    .force(&self.compliance, point, v, h)
                    .force;
                self.world
                    .apply_force(bodies[self.pads[k].body], force, point);
                pads[k] = (point, force);
            }
            self.world.step();
            // The bodies moved: follow their angles (q_u stays continuous and current).
            self.track_links();
            let mut applied = 0.0;
            for (pad, (point, force)) in self.pads.iter().zip(pads) {
                let body = bodies[pad.body];
                let normal = Vec2::new(0.0, force[1]);
                let ground = [normal, force - normal]
                    .map(|f| self.world.work(body, &motion[pad.body], point, f));
                flows.contact -= ground[0];
                flows.slip -= ground[1];
                applied += ground[0] + ground[1];
                if let (Some(side), true) = (pad.sole, force[1] > 0.0) {
                    impulse[side] += force;
                    touched[side] = true;
                }
            }
            for side in 0..2 {
                // Torso, thigh, shank, foot of this leg: indices into `bodies`.
                let chain = [0, 1 + 3 * side, 2 + 3 * side, 3 + 3 * side];
                for i in 0..3 {
                    let (parent, child) = (chain[i], chain[i + 1]);
                    applied += self.world.torque_work(
                        tau[3 * side + i],
                        (bodies[child], &motion[child]),
                        (bodies[parent], &motion[parent]),
                    );
                }
            }
            let parts: [_; 7] =
                std::array::from_fn(|k| (bodies[k], self.inertia_of(k), &motion[k]));
            flows.joints -= self.world.joint_work(&parts, applied);
        }
        self.tick += 1;
        self.flows = flows;
        let n = self.physics_steps as f64;
        let forces = [0, 1].map(|s| touched[s].then(|| impulse[s] / n));
        let acceleration = (self.world.velocity(self.torso).0 - velocity) / self.period;
        let state = self.observe(forces, acceleration);
        Diverge::check(&state, self.tick)?;
        self.state = state;
        Ok(&self.state)
    }

    fn ledger(&self) -> Option<Ledger> {
        Some(self.balance())
    }

    fn state(&self) -> &RobotState {
        &self.state
    }
}
