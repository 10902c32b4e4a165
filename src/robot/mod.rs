//! Robots: what the control loop drives, behind one interface ([`Robot`]).
//!
//! A robot takes a [`RobotCommand`] (motor-position targets q_da for the hopper, link-side
//! targets for the biped and the quadruped), advances one control period per [`Robot::step`]
//! and reports a [`RobotState`]: every signal the mapping and feedback code and the recorder
//! read.
//!
//! The state is sagittal first: the planar robots' x–z plane is every robot's, so the hopper's
//! and the biped's signals, feedback laws and recording columns are what they were before the
//! quadruped came. What a base moving in 3-D adds (the lateral axis, its full attitude, the
//! feet's lateral forces and positions, the ZMP and its stability margin) is in
//! [`RobotState::spatial`] and [`FootState::lateral`]: zero for the planar robots, never read
//! by their code. The
//! simulated robots live in [`sim`]; an external robot over shared memory (`crate::shm::robot`)
//! implements the same trait. Commands and states are fixed-size and `Copy`, so handing them
//! over allocates nothing (rapier2d does allocate a few small blocks inside the simulated
//! robots' step).

pub mod figure;
pub mod sim;

use serde::Serialize;

use crate::feedback::{BipedSignals, HopperSignals, MarginSignals, QuadrupedSignals};
use crate::kinematics::Vec2;
use crate::stability::{Point, Support};

/// The most joints any robot has (the quadruped's twelve).
pub const MAX_JOINTS: usize = 12;

/// The most feet any robot has (the quadruped's four).
pub const MAX_FEET: usize = 4;

/// Targets for the robot's joints, in its joint coordinates (rad): the hopper's two coupled
/// motor positions q_da, the biped's six serial link-side positions q_d,u (hip, knee, ankle
/// left, then right), or the quadruped's twelve link-side positions (abduction, hip, knee of
/// FR, FL, RR, RL). Entries past the robot's joint count are ignored.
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
    /// γ: the base's pitch, rad, positive from −z towards +x (like the joint angles): a
    /// rotation about −y, so a 3-D base's pitch about y with the sign changed.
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
    /// The lateral (y) components of a foot in 3-D: force, in B, in W (zero on the planar
    /// robots).
    pub lateral: FootLateral,
}

/// A foot's y components, for a robot moving in 3-D.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootLateral {
    /// The ground's force on the foot along y_W, N.
    pub force: f64,
    /// The foot point's y in B, m.
    pub in_base: f64,
    /// Its y in W, m.
    pub in_world: f64,
}

/// What a base moving in 3-D adds to the sagittal [`BaseState`], and its balance (the
/// quadruped's; all zero on the planar robots, whose attitude is γ alone and who carry no
/// support polygon).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spatial {
    /// y_b, ẏ_b, ÿ_b: the base's lateral position, velocity and mean acceleration over the
    /// last control period, m, m/s, m/s².
    pub y: [f64; 3],
    /// The base's orientation, W from B, as a unit quaternion (w, x, y, z).
    pub orientation: [f64; 4],
    /// Its angular velocity in W, rad/s.
    pub angular_velocity: [f64; 3],
    /// The centre of mass's y, in W and in B, m.
    pub com_y: [f64; 2],
    /// The zero moment point on the ground (x, y in W, m), NaN while the feet carry no load.
    pub zmp: [f64; 2],
    /// The centre of pressure of the feet's contact forces (x, y in W, m), NaN likewise.
    pub cop: [f64; 2],
    /// The ZMP's stability margin: its signed distance to the nearest edge of the support
    /// polygon (the convex hull of the feet in contact; with two, their line), m, positive
    /// inside; NaN with fewer than two feet down.
    pub margin: f64,
}

impl Spatial {
    /// y, ẏ, ÿ, q_w, q_x, q_y, q_z, ω_x, ω_y, ω_z, com y (W, B), ZMP x, y, CoP x, y, margin:
    /// the order the wire format and the recordings use (`crate::recording::SPATIAL` names
    /// them).
    pub fn to_array(&self) -> [f64; 17] {
        let [w, x, y, z] = self.orientation;
        let [wx, wy, wz] = self.angular_velocity;
        [
            self.y[0],
            self.y[1],
            self.y[2],
            w,
            x,
            y,
            z,
            wx,
            wy,
            wz,
            self.com_y[0],
            self.com_y[1],
            self.zmp[0],
            self.zmp[1],
            self.cop[0],
            self.cop[1],
            self.margin,
        ]
    }

    /// The inverse of [`Spatial::to_array`].
    pub fn from_array(a: [f64; 17]) -> Self {
        Self {
            y: [a[0], a[1], a[2]],
            orientation: [a[3], a[4], a[5], a[6]],
            angular_velocity: [a[7], a[8], a[9]],
            com_y: [a[10], a[11]],
            zmp: [a[12], a[13]],
            cop: [a[14], a[15]],
            margin: a[16],
        }
    }

    /// Whether a robot moving in 3-D filled it in: a planar robot leaves the orientation an
    /// all-zero quaternion, which no attitude is.
    pub fn is_filled(&self) -> bool {
        self.orientation != [0.0; 4]
    }

    /// Roll, pitch and yaw of the orientation (Z-Y-X Euler angles, rad); zero for a planar
    /// robot's.
    pub fn roll_pitch_yaw(&self) -> [f64; 3] {
        let [w, x, y, z] = self.orientation;
        if !self.is_filled() {
            return [0.0; 3];
        }
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let (roll, pitch, yaw) = q.euler_angles();
        [roll, pitch, yaw]
    }
}

/// How far a 3-D base may tilt before [`RobotState::fallen`] says it fell, rad (60°): the
/// quadruped's gaits stay within 0.16 rad of level, and one that rolls over passes π.
pub const FALLEN_TILT_RAD: f64 = std::f64::consts::FRAC_PI_3;

/// Where a base stands on the ground, for measuring its travel: x and y in W, m, and its
/// heading (yaw), rad; a planar robot's y and yaw are zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundPose {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Yaw, rad.
    pub yaw: f64,
}

impl GroundPose {
    /// The distance travelled forwards from `self` to `to`, m: the horizontal displacement
    /// along the mean of the two headings. For a planar robot that is Δx; for a quadruped
    /// that turns (its open-loop gaits do, by up to 1.5 rad in 30 s) it is its way along the
    /// chord of its path, which Δx alone would shrink by the cosine of its heading.
    pub fn forward_to(&self, to: &GroundPose) -> f64 {
        let heading = (self.yaw.sin() + to.yaw.sin()).atan2(self.yaw.cos() + to.yaw.cos());
        (to.x - self.x) * heading.cos() + (to.y - self.y) * heading.sin()
    }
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
    /// contact (0/1), f_x, f_z, x_B, z_B, x_W, z_W, clearance, then the lateral f_y, y_B,
    /// y_W: the order the wire format and the recordings use (a planar robot's recording
    /// keeps the first eight).
    pub fn to_array(&self) -> [f64; 11] {
        [
            f64::from(u8::from(self.contact)),
            self.force[0],
            self.force[1],
            self.in_base[0],
            self.in_base[1],
            self.in_world[0],
            self.in_world[1],
            self.clearance,
            self.lateral.force,
            self.lateral.in_base,
            self.lateral.in_world,
        ]
    }

    /// The inverse of [`FootState::to_array`].
    pub fn from_array(f: [f64; 11]) -> Self {
        Self {
            contact: f[0] != 0.0,
            force: Vec2::new(f[1], f[2]),
            in_base: Vec2::new(f[3], f[4]),
            in_world: Vec2::new(f[5], f[6]),
            clearance: f[7],
            lateral: FootLateral {
                force: f[8],
                in_base: f[9],
                in_world: f[10],
            },
        }
    }
}

/// Everything a robot reports after a step. Joint arrays hold `joints` valid entries.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Time since the robot started, s.
    pub t: f64,
    /// Number of valid joint entries (2, 6 or 12).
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
    /// Number of valid feet (1, 2 or 4).
    pub feet: usize,
    /// Per foot, indexed like [`crate::kinematics::Side`] (the hopper's one foot is index 0;
    /// the quadruped's FR, FL, RR, RL).
    pub foot: [FootState; MAX_FEET],
    /// The robot's centre of mass in W, m (x, z).
    pub com: Vec2,
    /// The centre of mass in B, m (x, z).
    pub com_in_base: Vec2,
    /// What a 3-D base adds (zero on the planar robots).
    pub spatial: Spatial,
}

impl RobotState {
    /// What the hopper's feedback law (eq. 3.5/3.6) reads.
    pub fn hopper_signals(&self) -> HopperSignals {
        HopperSignals {
            q_u: Vec2::new(self.q_u[0], self.q_u[1]),
            tau_j: Vec2::new(self.tau_j[0], self.tau_j[1]),
        }
    }

    /// Whether a 3-D base has fallen: tilted past [`FALLEN_TILT_RAD`] in roll or pitch, on its
    /// side or its back. A planar robot never is (its studies score whatever it does).
    pub fn fallen(&self) -> bool {
        let [roll, pitch, _] = self.spatial.roll_pitch_yaw();
        self.spatial.is_filled() && (roll.abs() > FALLEN_TILT_RAD || pitch.abs() > FALLEN_TILT_RAD)
    }

    /// The base's [`GroundPose`].
    pub fn ground_pose(&self) -> GroundPose {
        GroundPose {
            x: self.base.position[0],
            y: self.spatial.y[0],
            yaw: self.spatial.roll_pitch_yaw()[2],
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

    /// The support polygon of the feet in contact, in W's ground plane (x, y): what the
    /// margin, the page's top view and the figures draw. Allocates nothing.
    pub fn support(&self) -> Support {
        let mut points = [Point::zeros(); MAX_FEET];
        let mut n = 0;
        for f in self.foot[..self.feet.min(MAX_FEET)]
            .iter()
            .filter(|f| f.contact)
        {
            points[n] = Point::new(f.in_world[0], f.lateral.in_world);
            n += 1;
        }
        Support::of(&points[..n])
    }

    /// What the one-device drive's margin law reads: the ZMP's margin in the support of the
    /// feet in contact (W) and its gradient turned into the trunk's heading frame.
    pub fn margin_signals(&self) -> MarginSignals {
        let support = self.support();
        let zmp = Point::from(self.spatial.zmp);
        let yaw = self.spatial.roll_pitch_yaw()[2];
        let (s, c) = yaw.sin_cos();
        let gradient = zmp
            .iter()
            .all(|v| v.is_finite())
            .then(|| support.gradient(zmp))
            .flatten()
            .map_or([0.0; 2], |g| [c * g[0] + s * g[1], -s * g[0] + c * g[1]]);
        MarginSignals {
            margin: self.spatial.margin,
            gradient,
        }
    }

    /// What the quadruped's feedback law reads, its legs driven in the pairs `pairs` (leg
    /// indices per device): the support polygon of the feet in contact (of every foot while
    /// none is: in a flight phase the operator still feels where the feet are, as the biped's
    /// eq. 4.7 takes both feet) and the CoM, in the trunk frame's x–y plane. Where the line
    /// through the CoM misses the polygon, s measures from the foremost foot and s_y from the
    /// feet's mean y.
    pub fn quadruped_signals(&self, pairs: [[usize; 2]; 2]) -> QuadrupedSignals {
        let mut points = [Point::zeros(); MAX_FEET];
        let feet = &self.foot;
        let down = feet.iter().filter(|f| f.contact).count();
        let mut n = 0;
        for f in feet.iter().filter(|f| f.contact || down == 0) {
            points[n] = Point::new(f.in_base[0], f.lateral.in_base);
            n += 1;
        }
        let points = &points[..n];
        let support = Support::of(points);
        let com = Point::new(self.com_in_base[0], self.spatial.com_y[1]);
        let front = support.chord(com, 0).map_or_else(
            || {
                points
                    .iter()
                    .map(|p| p[0])
                    .fold(f64::NEG_INFINITY, f64::max)
            },
            |(_, hi)| hi,
        );
        let middle = support.chord(com, 1).map_or_else(
            || points.iter().map(|p| p[1]).sum::<f64>() / n as f64,
            |(lo, hi)| (lo + hi) / 2.0,
        );
        QuadrupedSignals {
            s: com[0] - front,
            s_y: com[1] - middle,
            f_z: pairs.map(|[a, b]| self.foot[a].force[1] + self.foot[b].force[1]),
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
    /// Number of joints (2 for the hopper, 6 for the biped, 12 for the quadruped).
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

#[cfg(test)]
mod tests {
    use super::{GroundPose, RobotState};

    /// A 3-D base rolled by 1.2 rad (past 60°) or pitched by −1.1 rad has fallen; one rolled
    /// by 0.5 rad has not; a planar robot's state, its orientation all zero, never has.
    #[test]
    fn a_base_past_sixty_degrees_has_fallen() {
        let tilted = |roll: f64, pitch: f64| {
            let q = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, 0.3);
            let mut s = RobotState::default();
            s.spatial.orientation = [q.w, q.i, q.j, q.k];
            s
        };
        assert!(tilted(1.2, 0.0).fallen());
        assert!(tilted(0.0, -1.1).fallen());
        assert!(!tilted(0.5, 0.2).fallen());
        assert!(!RobotState::default().fallen());
    }

    fn pose(x: f64, y: f64, yaw: f64) -> GroundPose {
        GroundPose { x, y, yaw }
    }

    /// By hand: a planar robot's travel is Δx, backwards negative; a base that turned a
    /// quarter left while reaching (1, 1) went √2 along its mean heading (π/4); one that went
    /// sideways without turning went nowhere forwards.
    #[test]
    fn travel_is_measured_along_the_mean_heading() {
        let start = pose(0.0, 0.0, 0.0);
        assert_eq!(start.forward_to(&pose(2.0, 0.0, 0.0)), 2.0);
        assert_eq!(start.forward_to(&pose(-1.0, 0.0, 0.0)), -1.0);
        let turned = start.forward_to(&pose(1.0, 1.0, std::f64::consts::FRAC_PI_2));
        assert!((turned - 2.0_f64.sqrt()).abs() < 1e-12, "{turned}");
        assert!(start.forward_to(&pose(0.0, 0.5, 0.0)).abs() < 1e-12);
    }
}
