//! The simulated elastic one-leg hopper (thesis 3.1, 3.2; table 3.1).
//!
//! rapier2d carries the rigid part: a base free in x and z (pitch γ locked or free) with the
//! boom's effective mass as inertia but not weight, a thigh and a shank hinged at hip and knee,
//! and a round foot with ground friction. telerun adds the two series elastic actuators in
//! coupled coordinates (eq. 3.1): motor 1 drives link 1's angle against the base, motor 2
//! drives link 2's *absolute* angle against the base through a belt, so spring j's torque acts
//! between link j and the base — in serial terms the hip feels τ_1 + τ_2 and the knee τ_2.
//! Each motor runs its internal position controller and its own dynamics at the motor
//! controller's rate (8 kHz); rapier steps at the physics rate with the springs' mean torque
//! over its step.

use rapier2d_f64::prelude::{Pose, RigidBodyHandle};

use super::actuator::{Motor, MotorParams, PositionServo};
use super::contact::{Compliance, Point};
use super::world::{to_glam, Inertia, PlanarWorld};
use super::{fill_joints, follow_angle, rotate, Diverge};
use crate::config::robot::HopperDescription;
use crate::kinematics::{SolveError, TwoLink, Vec2};
use crate::robot::{Ledger, Robot, RobotCommand, RobotError, RobotState};

/// Where the hopper starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopperStart {
    /// Foot position in B the motors and links start at (and are commanded to), m.
    pub foot: Vec2,
    /// Height of the foot's lowest point above the ground, m (0: standing on it).
    pub height: f64,
    /// Base x in the world, m.
    pub x: f64,
    /// The base's velocity at the start (a push), m/s, world x–z.
    pub velocity: Vec2,
    /// The base's pitch γ at the start, rad (the whole robot turned about the hip; only with
    /// γ free: a locked base starts upright).
    pub pitch: f64,
}

impl HopperStart {
    /// Standing still at `foot` (in B) on the ground at x = 0.
    pub fn standing(foot: Vec2) -> Self {
        Self {
            foot,
            height: 0.0,
            x: 0.0,
            velocity: Vec2::zeros(),
            pitch: 0.0,
        }
    }
}

/// The hopper in simulation.
pub struct HopperSim {
    world: PlanarWorld,
    base: RigidBodyHandle,
    thigh: RigidBodyHandle,
    shank: RigidBodyHandle,
    /// The foot tip's pad on the ground, at the round foot's lowest point.
    pad: Point,
    compliance: Compliance,
    /// Base, thigh, shank.
    inertia: [Inertia; 3],
    leg: TwoLink,
    foot_radius: f64,
    motors: [Motor; 2],
    /// The link angles q_u, continuous ([`HopperSim::track_links`]).
    q_u: [f64; 2],
    params: [MotorParams; 2],
    servo: PositionServo,
    command: RobotCommand,
    physics_steps: usize,
    motor_steps: usize,
    period: f64,
    tick: u64,
    state: RobotState,
    /// The ledger's flows since the start (its stored parts are filled when asked).
    flows: Ledger,
}

impl HopperSim {
    /// The hopper standing on its nominal pose (the mapping's x_0), motors commanded there.
    pub fn new(d: &HopperDescription) -> Self {
        let start = HopperStart::standing(Vec2::from(d.mapping.x0_m));
        Self::with_start(d, start).expect("a validated description's x_0 lies in the workspace")
    }

    /// The hopper at a chosen start, springs unloaded, motors commanded to hold that pose.
    pub fn with_start(d: &HopperDescription, start: HopperStart) -> Result<Self, SolveError> {
        let leg = d.leg.two_link();
        let q = leg.solve(start.foot, d.leg.knee)?;
        let b = &d.body;
        let boom = d.boom.effective_mass_kg();
        let base_inertia = Inertia {
            mass: b.base_mass_kg + boom,
            inertia: b.base_inertia_kg_m2,
            com: Vec2::zeros(),
            weight_fraction: b.base_mass_kg / (b.base_mass_kg + boom),
        };
        let thigh_inertia = Inertia::rod(b.thigh_mass_kg, leg.l1);
        let shank_inertia = Inertia::rod(b.shank_mass_kg, leg.l2);
        let dt = 1.0 / d.simulation.physics_rate_hz;
        let mut world = PlanarWorld::new(dt);
        let pitch = if b.gamma_locked { 0.0 } else { start.pitch };
        let foot = rotate(leg.foot(q), pitch);
        let hip = Vec2::new(start.x, -foot[1] + b.foot_radius_m + start.height);
        let base = world.add_base(&base_inertia, hip, pitch, b.gamma_locked);
        let base_pose = Pose::new(to_glam(hip), pitch);
        let thigh = world.add_hinged(base, base_pose, Vec2::zeros(), &thigh_inertia, q[0] + pitch);
        let thigh_pose = Pose::new(to_glam(hip), q[0] + pitch);
        let shank = world.add_hinged(
            thigh,
            thigh_pose,
            Vec2::new(0.0, -leg.l1),
            &shank_inertia,
            q[1] + pitch,
        );
        for body in [base, thigh, shank] {
            world.push(body, start.velocity);
        }
        let a = &d.actuators;
        let params = [0, 1].map(|j| MotorParams {
            inertia: a.motor_inertia_kg_m2[j],
            stiffness: a.spring_stiffness_nm_per_rad[j],
            damping: a.spring_damping_nm_s_per_rad[j],
            coulomb: a.static_friction_nm,
            smoothing: a.friction_smoothing_rad_per_s,
            viscous: a.viscous_friction_nm_s_per_rad,
            torque_limit: a.torque_limit_nm,
        });
        let physics_steps = (d.simulation.physics_rate_hz / d.control_rate_hz).round() as usize;
        let motor_steps =
            (a.motor_controller_rate_hz / d.simulation.physics_rate_hz).round() as usize;
        let mut sim = Self {
            world,
            base,
            thigh,
            shank,
            pad: Point::default(),
            compliance: Compliance::from(&d.contact),
            inertia: [base_inertia, thigh_inertia, shank_inertia],
            leg,
            foot_radius: b.foot_radius_m,
            motors: [0, 1].map(|j| Motor { q: q[j], qd: 0.0 }),
            params,
            servo: PositionServo {
                kp: a.motor_kp_nm_per_rad,
                kd: a.motor_kd_nm_s_per_rad,
            },
            command: RobotCommand::targets(&[q[0], q[1]]),
            physics_steps,
            motor_steps,
            period: 1.0 / d.control_rate_hz,
            tick: 0,
            state: RobotState::default(),
            flows: Ledger::default(),
            q_u: [0.0; 2],
        };
        sim.track_links();
        sim.state = sim.observe(None, Vec2::zeros());
        Ok(sim)
    }

    /// Link angles (as last tracked, [`HopperSim::track_links`]) and rates in coupled
    /// coordinates (each link against the base).
    fn links(&self) -> ([f64; 2], [f64; 2]) {
        let (_, gamma_rate) = self.world.velocity(self.base);
        let rate = |b| self.world.velocity(b).1 - gamma_rate;
        (self.q_u, [rate(self.thigh), rate(self.shank)])
    }

    /// Follows the link angles from the bodies' rotations, continuously ([`follow_angle`]).
    fn track_links(&mut self) {
        let (_, gamma) = self.world.pose(self.base);
        for (q, body) in self.q_u.iter_mut().zip([self.thigh, self.shank]) {
            follow_angle(q, self.world.pose(body).1 - gamma);
        }
    }

    /// The centre of the round foot in the world, m.
    fn foot_centre(&self) -> Vec2 {
        let (knee, shank_angle) = self.world.pose(self.shank);
        knee + Vec2::new(shank_angle.sin(), -shank_angle.cos()) * self.leg.l2
    }

    /// The foot's lowest point, where its pad touches the ground, m.
    fn pad_point(&self) -> Vec2 {
        self.foot_centre() - Vec2::new(0.0, self.foot_radius)
    }

    /// The robot state from the world and the motors; `force` is the mean ground force over
    /// the last tick, if the foot touched the ground, `acceleration` the base's over it.
    fn observe(&self, force: Option<Vec2>, acceleration: Vec2) -> RobotState {
        let (q_u, qd_u) = self.links();
        let (hip, gamma) = self.world.pose(self.base);
        let foot_world = self.foot_centre();
        let mut state = RobotState {
            t: self.tick as f64 * self.period,
            joints: 2,
            feet: 1,
            ..RobotState::default()
        };
        fill_joints(&mut state, &self.motors, &self.params, &q_u, &qd_u);
        state.energy = self.flows.spring_input;
        state.base = self.world.base_state(self.base);
        state.base.acceleration = acceleration;
        let foot = &mut state.foot[0];
        foot.contact = force.is_some();
        foot.force = force.unwrap_or_else(Vec2::zeros);
        foot.in_world = foot_world;
        foot.in_base = rotate(foot_world - hip, -gamma);
        foot.clearance = (foot_world[1] - self.foot_radius).max(0.0);
        // The robot's own CoM: the boom's share of the base is not part of the robot.
        let bodies = [self.base, self.thigh, self.shank];
        state.com = bodies
            .iter()
            .zip(&self.inertia)
            .map(|(&b, i)| self.world.center_of_mass(b, i) * i.mass * i.weight_fraction)
            .sum::<Vec2>()
            / self.mass();
        state.com_in_base = rotate(state.com - hip, -gamma);
        state
    }

    /// The ledger now: the flows since the start and the energy stored at this moment.
    fn balance(&self) -> Ledger {
        let bodies = [self.base, self.thigh, self.shank];
        let (q_u, _) = self.links();
        let each = |f: &dyn Fn(&MotorParams, &Motor, f64) -> f64| -> f64 {
            (0..2)
                .map(|j| f(&self.params[j], &self.motors[j], q_u[j]))
                .sum()
        };
        Ledger {
            motor_kinetic: each(&|p, m, _| p.kinetic_energy(m)),
            spring: each(&|p, m, q| p.elastic_energy(m, q)),
            kinetic: bodies
                .iter()
                .zip(&self.inertia)
                .map(|(&b, i)| self.world.kinetic_energy(b, i))
                .sum(),
            potential: bodies
                .iter()
                .zip(&self.inertia)
                .map(|(&b, i)| self.world.potential_energy(b, i))
                .sum(),
            ..self.flows
        }
        .with_pads(&[self.pad.energy(&self.compliance, self.pad_point())])
    }

    /// Linear momentum of all bodies (the boom's effective mass included), kg m/s.
    pub fn momentum(&self) -> Vec2 {
        [self.base, self.thigh, self.shank]
            .iter()
            .zip(&self.inertia)
            .map(|(&b, i)| self.world.linear_velocity(b) * i.mass)
            .sum()
    }

    /// The robot's mass (the boom's effective mass excluded), kg.
    pub fn mass(&self) -> f64 {
        self.inertia
            .iter()
            .map(|i| i.mass * i.weight_fraction)
            .sum()
    }
}

impl Robot for HopperSim {
    fn joints(&self) -> usize {
        2
    }

    fn period(&self) -> f64 {
        self.period
    }

    fn command(&mut self, command: &RobotCommand) {
        self.command = *command;
    }

    fn step(&mut self) -> Result<&RobotState, RobotError> {
        let dt = self.world.physics.integration_parameters.dt;
        let h = dt / self.motor_steps as f64;
        let mut impulse = Vec2::zeros();
        let mut touched = false;
        let mut flows = self.flows;
        let velocity = self.world.velocity(self.base).0;
        for _ in 0..self.physics_steps {
            let (q_u, qd_u) = self.links();
            let mut tau = [0.0; 2];
            for _ in 0..self.motor_steps {
                for j in 0..2 {
                    let u = if self.command.enabled {
                        self.servo.torque(&self.motors[j], self.command.q_d[j])
                    } else {
                        0.0
                    };
                    let step = self.params[j].advance(&mut self.motors[j], u, q_u[j], qd_u[j], h);
                    tau[j] += step.tau_j;
                    flows.motor_work += step.motor_work;
                    flows.spring_input += step.spring_input;
                    flows.spring_input_positive += step.spring_input.max(0.0);
                    flows.motor_friction += step.friction;
                    flows.spring_damping += step.damping;
                }
            }
            let tau = tau.map(|t| t / self.motor_steps as f64);
            self.world
                .reset_forces(&[self.base, self.thigh, self.shank]);
            self.world
                .add_internal_torque(self.thigh, self.base, tau[0]);
            self.world
                .add_internal_torque(self.shank, self.base, tau[1]);
            let bodies = [self.base, self.thigh, self.shank];
            let motion = bodies.map(|b| self.world.motion(b));
            let shank = &motion[2];
            let point = self.pad_point();
            let v = shank.velocity(point - shank.com);
            let pad = self.pad.force(&self.compliance, point, v, dt);
            self.world.apply_force(self.shank, pad.force, point);
            self.world.step();
            // The bodies moved: follow their angles (q_u stays continuous and current).
            self.track_links();
            let normal = Vec2::new(0.0, pad.force[1]);
            let ground =
                [normal, pad.force - normal].map(|f| self.world.work(self.shank, shank, point, f));
            flows.contact -= ground[0];
            flows.slip -= ground[1];
            let springs: f64 = (0..2)
                .map(|j| {
                    let link = (bodies[j + 1], &motion[j + 1]);
                    self.world
                        .torque_work(tau[j], link, (self.base, &motion[0]))
                })
                .sum();
            let parts: [_; 3] = std::array::from_fn(|i| (bodies[i], &self.inertia[i], &motion[i]));
            flows.joints -= self
                .world
                .joint_work(&parts, springs + ground[0] + ground[1]);
            if pad.force[1] > 0.0 {
                impulse += pad.force;
                touched = true;
            }
        }
        self.tick += 1;
        let force = touched.then(|| impulse / self.physics_steps as f64);
        let acceleration = (self.world.velocity(self.base).0 - velocity) / self.period;
        self.flows = flows;
        let state = self.observe(force, acceleration);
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
