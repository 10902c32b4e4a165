//! Robot description files (`robots/*.toml`, format `telerun.robot/1`).
//!
//! The `kind` key picks the schema: `hopper` ([`HopperDescription`]), `biped`
//! ([`BipedDescription`]) or `quadruped` (`super::quadruped::QuadrupedDescription`, in a module
//! of its own: its legs are 3-D and share none of the planar robots' sections). Units are in the key names (`_m`, `_kg`, `_nm_per_rad`, …); pairs
//! written `[x, z]` are in the base frame B. Sections both kinds share — `[leg]`,
//! `[workspace]`, `[mapping]`, `[lateral_lock]`, `[contact]` — have one type each here.

use std::f64::consts::PI;

use serde::Deserialize;

use super::{locate, parse, Checker, LoadError, Setting, Source};
use crate::feedback::{BipedFeedback, HopperFeedback, JacobianDamping, LateralLock};
use crate::kinematics::{Knee, TwoLink, Vec2};
use crate::mapping::{Joints, LegMapping, Overdrive, Workspace};
use crate::recording::Shape;

use super::quadruped::QuadrupedDescription;

/// The format tag every robot file carries.
pub const FORMAT: &str = "telerun.robot/1";

/// The robot files built into the binary (this repository's `robots/`).
pub const BUILTIN: &[(&str, &str)] = &[
    ("hopper", include_str!("../../robots/hopper.toml")),
    ("biped", include_str!("../../robots/biped.toml")),
    ("quadruped", include_str!("../../robots/quadruped.toml")),
];

/// A loaded and validated robot description.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotDescription {
    /// The elastic one-leg hopper (thesis chapter 3).
    Hopper(HopperDescription),
    /// The biped C-Runner (thesis chapter 4).
    Biped(BipedDescription),
    /// The quadruped of the CPG report, in 3-D.
    Quadruped(Box<QuadrupedDescription>),
}

/// A robot whose legs are not the planar two-link leg that one device drives: the quadruped's
/// three-joint legs go in pairs (`crate::mapping::pairs`), through the loop only.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the {robot} has no planar leg: two devices drive its legs in pairs \
     (`telerun run --robot {robot}`), and it walks generated gaits \
     (`telerun replay cpg:trot-slow --robot {robot}`)"
)]
pub struct NoPlanarLeg {
    /// The robot's name.
    pub robot: String,
}

/// The robot kinds telerun knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotKind {
    /// One leg, coupled joints, motor-side position control with overdrive.
    Hopper,
    /// Two legs of hip, knee and ankle, link-side control by ESπ.
    Biped,
}

/// `[leg]`: the two-link geometry shared by every leg of the robot.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegGeometry {
    /// l1, m.
    pub thigh_length_m: f64,
    /// l2, m (for the biped: knee to ankle joint, thesis 4.1).
    pub shank_length_m: f64,
    /// The IK branch.
    pub knee: Knee,
}

/// `[workspace]`: SAT's limits (eq. 3.2, appendix A `sat_cartesian_to_op_space`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceSection {
    /// r_min, m.
    pub r_min_m: f64,
    /// r_max, m.
    pub r_max_m: f64,
    /// Optional lower limit of the leg angle (from −z_B towards +x_B), rad.
    pub angle_min_rad: Option<f64>,
    /// Optional upper limit of the leg angle, rad.
    pub angle_max_rad: Option<f64>,
}

/// `[mapping]`: eq. 3.2's gain and offset.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingSection {
    /// K_S diagonal [x, z].
    pub k_s: [f64; 2],
    /// x_0, the foot position at the device's zero, [x, z] in B, m.
    pub x0_m: [f64; 2],
}

/// `[overdrive]`: eq. 3.4 (hopper only; see [`Overdrive`] for how it is read).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OverdriveSection {
    /// k_o, 1/m: the fraction of the knee's half-angle closed per metre past r_max.
    pub gain_per_m: f64,
    /// The saturation of k_o r_o, in [0, 1) (thesis 3.3.1: 0.5).
    pub limit: f64,
    /// The smallest half-knee angle a command keeps, rad: the margin to the straight leg.
    pub knee_margin_rad: f64,
}

/// `[simulation]`: how the simulated robot is integrated (not a property of the robot).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// rapier2d's step rate, Hz: a whole multiple of the control rate.
    pub physics_rate_hz: f64,
}

/// `[lateral_lock]`: the stiff spring on Ω_y.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LateralLockSection {
    /// N/m.
    pub stiffness_n_per_m: f64,
    /// N s/m.
    pub damping_n_s_per_m: f64,
}

/// `[contact]`: foot–ground contact: each foot point is a compliant pad (normal and
/// tangential spring and damper, Coulomb friction; see `robot::sim::contact`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSection {
    /// Coulomb friction coefficient μ between foot and ground.
    pub friction: f64,
    /// k, the pad's stiffness per contact point, N/m.
    pub stiffness_n_per_m: f64,
    /// c, the pad's damping per contact point, N s/m.
    pub damping_n_s_per_m: f64,
}

/// `[body]` of the hopper: masses and the base.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HopperBody {
    /// Robot mass m (table 3.1), kg; the parts below add up to it.
    pub mass_kg: f64,
    /// Base (everything above the hip), kg.
    pub base_mass_kg: f64,
    /// Link 1, kg.
    pub thigh_mass_kg: f64,
    /// Link 2 with the foot, kg.
    pub shank_mass_kg: f64,
    /// Base inertia about the hip (matters only with γ free), kg m².
    pub base_inertia_kg_m2: f64,
    /// Radius of the round foot, m.
    pub foot_radius_m: f64,
    /// Whether the base pitch γ is locked (thesis 3.3: locked for teleoperation).
    pub gamma_locked: bool,
}

/// `[boom]`: the hopper's boom (table 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoomSection {
    /// Boom radius, m.
    pub radius_m: f64,
    /// Boom inertia about its suspension, kg m².
    pub inertia_kg_m2: f64,
}

impl BoomSection {
    /// The boom as an effective mass on the base, inertia / radius² (it adds inertia to the
    /// base's motion, not weight), kg.
    pub fn effective_mass_kg(&self) -> f64 {
        self.inertia_kg_m2 / (self.radius_m * self.radius_m)
    }
}

/// `[actuators]` of the hopper: the two series elastic actuators (table 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HopperActuators {
    /// b, motor inertia per motor, kg m².
    pub motor_inertia_kg_m2: [f64; 2],
    /// K, spring stiffness per joint (coupled coordinates), N m/rad.
    pub spring_stiffness_nm_per_rad: [f64; 2],
    /// D, the springs' structural damping per joint, N m s/rad.
    pub spring_damping_nm_s_per_rad: [f64; 2],
    /// Rate of the motors' internal position controller, Hz (a multiple of the control rate).
    pub motor_controller_rate_hz: f64,
    /// Proportional gain of that controller, N m/rad.
    pub motor_kp_nm_per_rad: f64,
    /// Derivative gain of that controller, N m s/rad.
    pub motor_kd_nm_s_per_rad: f64,
    /// Motor torque limit, N m.
    pub torque_limit_nm: f64,
    /// Static (Coulomb) motor friction, N m.
    pub static_friction_nm: f64,
    /// Motor speed over which the Coulomb friction is smoothed (tanh), rad/s.
    pub friction_smoothing_rad_per_s: f64,
    /// Viscous motor friction, N m s/rad.
    pub viscous_friction_nm_s_per_rad: f64,
}

/// `[feedback]` of the hopper: eq. 3.5/3.6's gains.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HopperFeedbackSection {
    /// K_F [x, z], N/N.
    pub k_f: [f64; 2],
    /// K_P [x, z], N/m.
    pub k_p_n_per_m: [f64; 2],
    /// K_D [x, z], N s/m.
    pub k_d_n_s_per_m: [f64; 2],
    /// Smallest singular value of J_F below which (J_Fᵀ)⁻¹ is damped, m.
    pub jacobian_sigma_min_m: f64,
    /// Damping λ at a singular pose, m.
    pub jacobian_damping_m: f64,
}

/// `robots/hopper.toml`: the elastic one-leg hopper.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HopperDescription {
    /// Must be [`FORMAT`].
    pub format: String,
    /// `hopper`.
    pub kind: RobotKind,
    /// A display name.
    pub name: String,
    /// Dotted keys of every value that is an assumption rather than from the thesis.
    pub assumed: Vec<String>,
    /// The control loop's rate, Hz.
    pub control_rate_hz: f64,
    /// The device file used when none is named.
    pub default_device: String,
    /// Masses and the base.
    pub body: HopperBody,
    /// The boom.
    pub boom: BoomSection,
    /// The leg's geometry.
    pub leg: LegGeometry,
    /// The actuators.
    pub actuators: HopperActuators,
    /// Foot–ground contact.
    pub contact: ContactSection,
    /// Integration in simulation.
    pub simulation: SimulationSection,
    /// SAT's limits.
    pub workspace: WorkspaceSection,
    /// Eq. 3.2's gain and offset.
    pub mapping: MappingSection,
    /// Eq. 3.4.
    pub overdrive: OverdriveSection,
    /// Eq. 3.5/3.6's gains.
    pub feedback: HopperFeedbackSection,
    /// The Ω_y lock.
    pub lateral_lock: LateralLockSection,
}

/// `[body]` of the biped: segment masses and sizes.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BipedBody {
    /// Robot mass m (table 4.1), kg; the parts below add up to it.
    pub mass_kg: f64,
    /// Torso (the base), kg.
    pub torso_mass_kg: f64,
    /// Height of the torso's CoM above the hip joint, m.
    pub torso_com_height_m: f64,
    /// Torso inertia about its CoM, kg m².
    pub torso_inertia_kg_m2: f64,
    /// Width of the torso's box (x), centred on the hips, m: its collider.
    pub torso_width_m: f64,
    /// Height of the torso's box above the hips, m: its collider.
    pub torso_height_m: f64,
    /// Each thigh, kg.
    pub thigh_mass_kg: f64,
    /// Each shank, kg.
    pub shank_mass_kg: f64,
    /// Each foot, kg.
    pub foot_mass_kg: f64,
    /// Foot length, m.
    pub foot_length_m: f64,
    /// Height of the ankle joint above the sole, m.
    pub ankle_height_m: f64,
    /// Whether the base pitch γ is locked (thesis 4.1: locked for teleoperated walking).
    pub gamma_locked: bool,
}

/// `[actuators]` of the biped: six series elastic joints (table 4.1), order hip, knee,
/// ankle of the left leg, then of the right.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BipedActuators {
    /// B, motor inertia per joint, kg m².
    pub motor_inertia_kg_m2: [f64; 6],
    /// K, spring stiffness per joint, N m/rad.
    pub spring_stiffness_nm_per_rad: [f64; 6],
    /// D, the springs' own (structural) damping per joint, N m s/rad.
    pub spring_damping_nm_s_per_rad: [f64; 6],
    /// Motor torque limit per joint, N m.
    pub torque_limit_nm: [f64; 6],
}

/// `[esp]`: the ESπ controller (eq. 4.3–4.6, table 4.2).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EspSection {
    /// K_p,u, link-side stiffness, N m/rad.
    pub link_stiffness_nm_per_rad: [f64; 6],
    /// Damping ratios of the link-side damping K_d,u(q_u).
    pub link_damping_ratio: [f64; 6],
    /// c in the motor-side damping K_d,a = c √(B K).
    pub motor_damping_factor: f64,
}

/// `[feedback]` of the biped: eq. 4.8/4.9's gains.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BipedFeedbackSection {
    /// K_F on s, N/m.
    pub k_f_s_n_per_m: f64,
    /// K_F on the vertical ground reaction, N/N.
    pub k_f_z: f64,
    /// K_D [x, z], N s/m.
    pub k_d_n_s_per_m: [f64; 2],
}

/// `robots/biped.toml`: the biped C-Runner.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BipedDescription {
    /// Must be [`FORMAT`].
    pub format: String,
    /// `biped`.
    pub kind: RobotKind,
    /// A display name.
    pub name: String,
    /// Dotted keys of every value that is an assumption rather than from the thesis.
    pub assumed: Vec<String>,
    /// The control loop's rate, Hz.
    pub control_rate_hz: f64,
    /// The device file used when none is named (one device per leg).
    pub default_device: String,
    /// Segment masses and sizes.
    pub body: BipedBody,
    /// Both legs' geometry.
    pub leg: LegGeometry,
    /// The six actuators.
    pub actuators: BipedActuators,
    /// The ESπ controller.
    pub esp: EspSection,
    /// Foot–ground contact.
    pub contact: ContactSection,
    /// Integration in simulation.
    pub simulation: SimulationSection,
    /// SAT's limits.
    pub workspace: WorkspaceSection,
    /// Eq. 3.2's gain and offset.
    pub mapping: MappingSection,
    /// Eq. 4.8/4.9's gains.
    pub feedback: BipedFeedbackSection,
    /// The Ω_y lock.
    pub lateral_lock: LateralLockSection,
}

/// What every robot file says first: its kind, read as text so that a kind the loop does not
/// take yet (the quadruped) gets its own answer.
#[derive(Deserialize)]
struct Header {
    kind: String,
}

impl RobotDescription {
    /// Loads a robot by name (`hopper`, `biped`, or any `robots/NAME.toml`) or by path.
    pub fn load(name_or_path: &str) -> Result<Self, LoadError> {
        Self::from_source(&locate("robot", "robots", BUILTIN, name_or_path)?)
    }

    /// The source of a robot by name or path with `settings` applied (see [`Source::with`]).
    pub fn source(name_or_path: &str, settings: &[Setting]) -> Result<Source, LoadError> {
        locate("robot", "robots", BUILTIN, name_or_path)?.with(settings)
    }

    /// Parses and validates a robot description.
    pub fn from_source(source: &Source) -> Result<Self, LoadError> {
        let header: Header = parse(source)?;
        let check = Checker::new(source);
        match header.kind.as_str() {
            "hopper" => {
                let d: HopperDescription = parse(source)?;
                d.validate(&check)?;
                check.assumed_keys_exist(&d.assumed)?;
                Ok(Self::Hopper(d))
            }
            "biped" => {
                let d: BipedDescription = parse(source)?;
                d.validate(&check)?;
                check.assumed_keys_exist(&d.assumed)?;
                Ok(Self::Biped(d))
            }
            super::quadruped::KIND => Ok(Self::Quadruped(Box::new(
                QuadrupedDescription::from_source(source)?,
            ))),
            kind => Err(LoadError::Invalid {
                source_name: source.name.clone(),
                key: "kind".into(),
                reason: format!("`{kind}`: expected `hopper`, `biped` or `quadruped`"),
            }),
        }
    }

    /// The display name.
    pub fn name(&self) -> &str {
        match self {
            Self::Hopper(d) => &d.name,
            Self::Biped(d) => &d.name,
            Self::Quadruped(d) => &d.name,
        }
    }

    /// Number of actuated joints (hopper 2, biped 6, quadruped 12).
    pub fn joints(&self) -> usize {
        match self {
            Self::Hopper(_) => 2,
            Self::Biped(_) => 6,
            Self::Quadruped(_) => super::quadruped::LEGS * 3,
        }
    }

    /// Number of haptic devices that drive the robot: one per leg (hopper 1, biped 2), one
    /// per virtual leg pair (quadruped 2) or one steering its CPG gait.
    pub fn devices(&self) -> usize {
        match self {
            Self::Hopper(_) => 1,
            Self::Biped(_) => 2,
            Self::Quadruped(d) => d.devices(),
        }
    }

    /// Number of feet (hopper 1, biped 2, quadruped 4).
    pub fn feet(&self) -> usize {
        match self {
            Self::Hopper(_) => 1,
            Self::Biped(_) => 2,
            Self::Quadruped(_) => super::quadruped::LEGS,
        }
    }

    /// What a recording of this robot driven by its devices holds.
    pub fn shape(&self) -> Shape {
        Shape {
            joints: self.joints(),
            devices: self.devices(),
            feet: self.feet(),
            spatial: matches!(self, Self::Quadruped(_)),
        }
    }

    /// The robot's mass m (for the cost of transport), kg.
    pub fn mass_kg(&self) -> f64 {
        match self {
            Self::Hopper(d) => d.body.mass_kg,
            Self::Biped(d) => d.body.mass_kg,
            Self::Quadruped(d) => d.mass_kg(),
        }
    }

    /// The control rate, Hz.
    pub fn control_rate_hz(&self) -> f64 {
        match self {
            Self::Hopper(d) => d.control_rate_hz,
            Self::Biped(d) => d.control_rate_hz,
            Self::Quadruped(d) => d.control_rate_hz,
        }
    }

    /// The device used when none is named.
    pub fn default_device(&self) -> &str {
        match self {
            Self::Hopper(d) => &d.default_device,
            Self::Biped(d) => &d.default_device,
            Self::Quadruped(d) => &d.default_device,
        }
    }

    /// The mapping of one planar leg (every leg of a robot maps alike); the quadruped's
    /// three-joint legs have none (they map in pairs: `QuadrupedDescription::pair_mapping`).
    pub fn leg_mapping(&self) -> Result<LegMapping, NoPlanarLeg> {
        match self {
            Self::Hopper(d) => Ok(d.leg_mapping()),
            Self::Biped(d) => Ok(d.leg_mapping()),
            Self::Quadruped(d) => Err(NoPlanarLeg {
                robot: d.name.clone(),
            }),
        }
    }

    /// The keys marked as assumed.
    pub fn assumed(&self) -> &[String] {
        match self {
            Self::Hopper(d) => &d.assumed,
            Self::Biped(d) => &d.assumed,
            Self::Quadruped(d) => &d.assumed,
        }
    }
}

impl LegGeometry {
    /// The leg as a kinematic chain.
    pub fn two_link(&self) -> TwoLink {
        TwoLink {
            l1: self.thigh_length_m,
            l2: self.shank_length_m,
        }
    }
}

fn workspace(ws: &WorkspaceSection) -> Workspace {
    Workspace {
        r_min: ws.r_min_m,
        r_max: ws.r_max_m,
        angle: ws.angle_min_rad.zip(ws.angle_max_rad),
    }
}

fn lateral(lock: &LateralLockSection) -> LateralLock {
    LateralLock {
        stiffness: lock.stiffness_n_per_m,
        damping: lock.damping_n_s_per_m,
    }
}

fn leg_mapping(
    leg: &LegGeometry,
    ws: &WorkspaceSection,
    mapping: &MappingSection,
    joints: Joints,
) -> LegMapping {
    LegMapping {
        leg: leg.two_link(),
        knee: leg.knee,
        k_s: Vec2::from(mapping.k_s),
        x0: Vec2::from(mapping.x0_m),
        workspace: workspace(ws),
        joints,
    }
}

impl HopperDescription {
    /// The leg's mapping: coupled motor targets with overdrive.
    pub fn leg_mapping(&self) -> LegMapping {
        let overdrive = Overdrive {
            gain: self.overdrive.gain_per_m,
            limit: self.overdrive.limit,
            knee_margin: self.overdrive.knee_margin_rad,
        };
        leg_mapping(
            &self.leg,
            &self.workspace,
            &self.mapping,
            Joints::CoupledMotor(overdrive),
        )
    }

    /// The feedback law of eq. 3.5/3.6 with this file's gains.
    pub fn feedback(&self) -> HopperFeedback {
        let f = &self.feedback;
        HopperFeedback {
            k_f: Vec2::from(f.k_f),
            k_p: Vec2::from(f.k_p_n_per_m),
            k_d: Vec2::from(f.k_d_n_s_per_m),
            lateral: lateral(&self.lateral_lock),
            damping: JacobianDamping {
                sigma_min: f.jacobian_sigma_min_m,
                lambda_max: f.jacobian_damping_m,
            },
        }
    }

    fn validate(&self, c: &Checker) -> Result<(), LoadError> {
        Common {
            format: &self.format,
            control_rate_hz: self.control_rate_hz,
            leg: &self.leg,
            workspace: &self.workspace,
            mapping: &self.mapping,
            lateral_lock: &self.lateral_lock,
            contact: &self.contact,
            simulation: &self.simulation,
        }
        .validate(c)?;
        let b = &self.body;
        c.positive("body.mass_kg", b.mass_kg)?;
        c.positive("body.base_mass_kg", b.base_mass_kg)?;
        c.positive("body.thigh_mass_kg", b.thigh_mass_kg)?;
        c.positive("body.shank_mass_kg", b.shank_mass_kg)?;
        c.positive("body.base_inertia_kg_m2", b.base_inertia_kg_m2)?;
        c.positive("body.foot_radius_m", b.foot_radius_m)?;
        parts_add_up(
            c,
            b.mass_kg,
            b.base_mass_kg + b.thigh_mass_kg + b.shank_mass_kg,
        )?;
        c.positive("boom.radius_m", self.boom.radius_m)?;
        c.non_negative("boom.inertia_kg_m2", self.boom.inertia_kg_m2)?;
        let a = &self.actuators;
        c.all_positive("actuators.motor_inertia_kg_m2", &a.motor_inertia_kg_m2)?;
        c.all_positive(
            "actuators.spring_stiffness_nm_per_rad",
            &a.spring_stiffness_nm_per_rad,
        )?;
        c.all_non_negative(
            "actuators.spring_damping_nm_s_per_rad",
            &a.spring_damping_nm_s_per_rad,
        )?;
        substep_rate(
            c,
            "actuators.motor_controller_rate_hz",
            a.motor_controller_rate_hz,
            self.simulation.physics_rate_hz,
        )?;
        c.positive("actuators.motor_kp_nm_per_rad", a.motor_kp_nm_per_rad)?;
        c.non_negative("actuators.motor_kd_nm_s_per_rad", a.motor_kd_nm_s_per_rad)?;
        c.positive("actuators.torque_limit_nm", a.torque_limit_nm)?;
        c.non_negative("actuators.static_friction_nm", a.static_friction_nm)?;
        c.positive(
            "actuators.friction_smoothing_rad_per_s",
            a.friction_smoothing_rad_per_s,
        )?;
        c.non_negative(
            "actuators.viscous_friction_nm_s_per_rad",
            a.viscous_friction_nm_s_per_rad,
        )?;
        let o = &self.overdrive;
        c.non_negative("overdrive.gain_per_m", o.gain_per_m)?;
        c.require(
            o.limit.is_finite() && (0.0..1.0).contains(&o.limit),
            "overdrive.limit",
            || {
                format!(
                    "{} must lie in [0, 1): the fraction of the knee closed",
                    o.limit
                )
            },
        )?;
        c.positive("overdrive.knee_margin_rad", o.knee_margin_rad)?;
        let f = &self.feedback;
        c.all_non_negative("feedback.k_f", &f.k_f)?;
        c.all_non_negative("feedback.k_p_n_per_m", &f.k_p_n_per_m)?;
        c.all_non_negative("feedback.k_d_n_s_per_m", &f.k_d_n_s_per_m)?;
        c.positive("feedback.jacobian_sigma_min_m", f.jacobian_sigma_min_m)?;
        c.positive("feedback.jacobian_damping_m", f.jacobian_damping_m)
    }
}

impl BipedDescription {
    /// Each leg's mapping: serial link-side targets with the ankle rule.
    pub fn leg_mapping(&self) -> LegMapping {
        leg_mapping(
            &self.leg,
            &self.workspace,
            &self.mapping,
            Joints::SerialWithAnkle,
        )
    }

    /// The feedback law of eq. 4.7–4.9 with this file's gains.
    pub fn feedback(&self) -> BipedFeedback {
        let f = &self.feedback;
        BipedFeedback {
            k_f: Vec2::new(f.k_f_s_n_per_m, f.k_f_z),
            k_d: Vec2::from(f.k_d_n_s_per_m),
            lateral: lateral(&self.lateral_lock),
        }
    }

    fn validate(&self, c: &Checker) -> Result<(), LoadError> {
        Common {
            format: &self.format,
            control_rate_hz: self.control_rate_hz,
            leg: &self.leg,
            workspace: &self.workspace,
            mapping: &self.mapping,
            lateral_lock: &self.lateral_lock,
            contact: &self.contact,
            simulation: &self.simulation,
        }
        .validate(c)?;
        let b = &self.body;
        c.positive("body.mass_kg", b.mass_kg)?;
        c.positive("body.torso_mass_kg", b.torso_mass_kg)?;
        c.finite("body.torso_com_height_m", b.torso_com_height_m)?;
        c.positive("body.torso_inertia_kg_m2", b.torso_inertia_kg_m2)?;
        c.positive("body.thigh_mass_kg", b.thigh_mass_kg)?;
        c.positive("body.shank_mass_kg", b.shank_mass_kg)?;
        c.positive("body.foot_mass_kg", b.foot_mass_kg)?;
        c.positive("body.foot_length_m", b.foot_length_m)?;
        c.positive("body.ankle_height_m", b.ankle_height_m)?;
        c.positive("body.torso_width_m", b.torso_width_m)?;
        c.positive("body.torso_height_m", b.torso_height_m)?;
        let legs = 2.0 * (b.thigh_mass_kg + b.shank_mass_kg + b.foot_mass_kg);
        parts_add_up(c, b.mass_kg, b.torso_mass_kg + legs)?;
        let a = &self.actuators;
        c.all_positive("actuators.motor_inertia_kg_m2", &a.motor_inertia_kg_m2)?;
        c.all_positive(
            "actuators.spring_stiffness_nm_per_rad",
            &a.spring_stiffness_nm_per_rad,
        )?;
        c.all_non_negative(
            "actuators.spring_damping_nm_s_per_rad",
            &a.spring_damping_nm_s_per_rad,
        )?;
        c.all_positive("actuators.torque_limit_nm", &a.torque_limit_nm)?;
        let e = &self.esp;
        c.all_positive(
            "esp.link_stiffness_nm_per_rad",
            &e.link_stiffness_nm_per_rad,
        )?;
        c.all_non_negative("esp.link_damping_ratio", &e.link_damping_ratio)?;
        c.non_negative("esp.motor_damping_factor", e.motor_damping_factor)?;
        let f = &self.feedback;
        c.non_negative("feedback.k_f_s_n_per_m", f.k_f_s_n_per_m)?;
        c.non_negative("feedback.k_f_z", f.k_f_z)?;
        c.all_non_negative("feedback.k_d_n_s_per_m", &f.k_d_n_s_per_m)
    }
}

/// The keys and sections every robot file has, for their checks.
struct Common<'a> {
    format: &'a str,
    control_rate_hz: f64,
    leg: &'a LegGeometry,
    workspace: &'a WorkspaceSection,
    mapping: &'a MappingSection,
    lateral_lock: &'a LateralLockSection,
    contact: &'a ContactSection,
    simulation: &'a SimulationSection,
}

impl Common<'_> {
    fn validate(&self, c: &Checker) -> Result<(), LoadError> {
        let Common {
            format,
            control_rate_hz,
            leg,
            workspace: ws,
            mapping,
            lateral_lock: lock,
            contact,
            simulation,
        } = *self;
        c.require(format == FORMAT, "format", || {
            format!("`{format}` is not `{FORMAT}`")
        })?;
        c.require(
            control_rate_hz.is_finite() && control_rate_hz > 0.0 && control_rate_hz <= 20_000.0,
            "control_rate_hz",
            || format!("{control_rate_hz} must lie in (0, 20000] Hz"),
        )?;
        c.positive("leg.thigh_length_m", leg.thigh_length_m)?;
        c.positive("leg.shank_length_m", leg.shank_length_m)?;
        c.leg_radii(
            (ws.r_min_m, ws.r_max_m),
            (leg.thigh_length_m, leg.shank_length_m),
        )?;
        match (ws.angle_min_rad, ws.angle_max_rad) {
            (None, None) => {}
            (Some(lo), Some(hi)) => {
                c.require(
                    lo.is_finite() && lo >= -PI,
                    "workspace.angle_min_rad",
                    || format!("{lo} must be finite and >= -pi"),
                )?;
                c.require(
                    hi.is_finite() && hi <= PI && hi > lo,
                    "workspace.angle_max_rad",
                    || format!("{hi} must be <= pi and above angle_min_rad = {lo}"),
                )?;
            }
            (Some(_), None) => {
                c.require(false, "workspace.angle_max_rad", || {
                    "missing: angle limits come in pairs".into()
                })?;
            }
            (None, Some(_)) => {
                c.require(false, "workspace.angle_min_rad", || {
                    "missing: angle limits come in pairs".into()
                })?;
            }
        }
        c.all_positive("mapping.k_s", &mapping.k_s)?;
        c.finite("mapping.x0_m[0]", mapping.x0_m[0])?;
        c.finite("mapping.x0_m[1]", mapping.x0_m[1])?;
        let x0 = Vec2::from(mapping.x0_m);
        c.require(workspace(ws).contains(x0), "mapping.x0_m", || {
        format!(
            "[{}, {}] (r = {} m) must lie inside the workspace, so that the device's zero maps to a reachable pose",
            x0[0],
            x0[1],
            x0.norm()
        )
    })?;
        c.non_negative("lateral_lock.stiffness_n_per_m", lock.stiffness_n_per_m)?;
        c.non_negative("lateral_lock.damping_n_s_per_m", lock.damping_n_s_per_m)?;
        c.non_negative("contact.friction", contact.friction)?;
        c.positive("contact.stiffness_n_per_m", contact.stiffness_n_per_m)?;
        c.non_negative("contact.damping_n_s_per_m", contact.damping_n_s_per_m)?;
        substep_rate(
            c,
            "simulation.physics_rate_hz",
            simulation.physics_rate_hz,
            control_rate_hz,
        )
    }
}

fn parts_add_up(c: &Checker, total: f64, parts: f64) -> Result<(), LoadError> {
    c.require(
        (parts - total).abs() <= 1e-6 * total,
        "body.mass_kg",
        || format!("{total} kg differs from the sum of the parts, {parts} kg"),
    )
}

/// `rate` must be a whole multiple of `control` (the rate it substeps).
fn substep_rate(c: &Checker, key: &str, rate: f64, control: f64) -> Result<(), LoadError> {
    let ratio = rate / control;
    c.require(
        rate.is_finite() && ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-9,
        key,
        || format!("{rate} Hz must be a whole multiple of {control} Hz"),
    )
}
