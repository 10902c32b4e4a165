//! `robots/quadruped.toml`: the quadruped (kind `quadruped`), its trunk, four three-joint
//! legs in the CPG report's order FR, FL, RR, RL, series elastic actuators that a flag per
//! joint makes rigid, and the ground's pads.
//!
//! [`super::RobotDescription::Quadruped`] carries it where every robot goes (replay,
//! `robot-sim`, the recordings, the loop): two devices drive it through virtual leg pairs
//! (`[mapping]`, `[workspace]`, `[feedback]`; `crate::mapping::pairs`), or one device steers
//! its CPG gait (`mapping.drive = "cpg"`, `[cpg_drive]`; `crate::mapping::steer`).

use serde::Deserialize;

use super::robot::{ContactSection, BUILTIN, FORMAT};
use super::{locate, parse, Checker, LoadError, Source};
use crate::feedback::{MarginFeedback, QuadrupedFeedback};
use crate::gait::cpg::{Gains, Preset};
use crate::kinematics::leg3::{Leg3, Vec3};
use crate::kinematics::{Knee, TwoLink};
use crate::mapping::pairs::{PairMapping, Pairs, Workspace3};
use crate::mapping::steer::SteerMapping;
use crate::mapping::Workspace;

pub use crate::mapping::pairs::{is_left, LEGS};

/// The `kind` of a quadruped's file.
pub const KIND: &str = "quadruped";

/// `[trunk]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trunk {
    /// Its mass, kg.
    pub mass_kg: f64,
    /// Its centre of mass in T, m.
    pub com_m: [f64; 3],
    /// Its principal moments of inertia about T's axes at its centre of mass, kg m².
    pub inertia_kg_m2: [f64; 3],
    /// The points of the trunk that meet the ground in a fall, in T, m.
    pub pads_m: Vec<[f64; 3]>,
}

/// `[legs]`: where the legs are and what they are made of (every leg alike, the left ones
/// mirrored in y).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Legs {
    /// Each hip (the abduction axis) in T, m: FR, FL, RR, RL.
    pub hips_m: [[f64; 3]; LEGS],
    /// The thigh's sideways offset from the abduction axis, m (outwards).
    pub thigh_offset_m: f64,
    /// l1, m.
    pub thigh_length_m: f64,
    /// l2, to the foot's centre, m.
    pub calf_length_m: f64,
    /// The foot sphere's radius, m.
    pub foot_radius_m: f64,
    /// The IK branch.
    pub knee: Knee,
    /// h: the feet's centres below the hips when standing (eq. 2.4's robot height), m.
    pub height_m: f64,
    /// The abduction's range, rad.
    pub abduction_range_rad: [f64; 2],
    /// The hip's range, rad.
    pub hip_range_rad: [f64; 2],
    /// The knee's range, rad.
    pub knee_range_rad: [f64; 2],
}

/// `[links]`: each leg's three bodies (the right legs'; the left ones mirror y).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Links {
    /// The abduction body, kg.
    pub hip_mass_kg: f64,
    /// The thigh, kg.
    pub thigh_mass_kg: f64,
    /// The calf with its foot, kg.
    pub calf_mass_kg: f64,
    /// Centres of mass in each body's frame (origin at its joint), m.
    pub hip_com_m: [f64; 3],
    /// The thigh's.
    pub thigh_com_m: [f64; 3],
    /// The calf's.
    pub calf_com_m: [f64; 3],
    /// Principal moments of inertia about each body's axes, kg m².
    pub hip_inertia_kg_m2: [f64; 3],
    /// The thigh's.
    pub thigh_inertia_kg_m2: [f64; 3],
    /// The calf's.
    pub calf_inertia_kg_m2: [f64; 3],
}

/// `[actuators]`: per joint of a leg (abduction, hip, knee), the same on every leg.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuators {
    /// u_max, N m.
    pub torque_limit_nm: [f64; 3],
    /// b, the motor's inertia at the joint, kg m².
    pub motor_inertia_kg_m2: [f64; 3],
    /// K, the series spring, N m/rad.
    pub spring_stiffness_nm_per_rad: [f64; 3],
    /// D, the spring's damping, N m s/rad.
    pub spring_damping_nm_s_per_rad: [f64; 3],
    /// Whether the joint is a stiff position servo on the link instead (no spring).
    pub rigid: [bool; 3],
}

/// `[simulation]`: how the quadruped is integrated (not a property of the robot).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// rapier3d's step rate, Hz: a whole multiple of the control rate.
    pub physics_rate_hz: f64,
    /// rapier's solver iterations per step: the joints' accuracy against speed.
    pub solver_iterations: usize,
}

/// `[servo]`: the controller that tracks joint targets (the CPG report's eqs. 1.3–1.5).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Servo {
    /// Joint K_p (abduction, hip, knee), N m/rad.
    pub kp_nm_per_rad: [f64; 3],
    /// Joint K_d, N m s/rad.
    pub kd_nm_s_per_rad: [f64; 3],
    /// K_p,c, N/m.
    pub cartesian_kp_n_per_m: f64,
    /// K_d,c, N s/m.
    pub cartesian_kd_n_s_per_m: f64,
}

impl From<Servo> for Gains {
    fn from(s: Servo) -> Self {
        Self {
            kp: s.kp_nm_per_rad,
            kd: s.kd_nm_s_per_rad,
            kp_c: s.cartesian_kp_n_per_m,
            kd_c: s.cartesian_kd_n_s_per_m,
        }
    }
}

/// How devices drive the quadruped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DriveMode {
    /// Two devices, a virtual leg pair each (`crate::mapping::pairs`).
    Pairs,
    /// One device steering a CPG gait (`crate::mapping::steer`, `[cpg_drive]`).
    Cpg,
}

/// `[mapping]`: how the devices drive the legs, which legs each device drives and eq. 3.2's
/// gain and offset in three dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingSection {
    /// `pairs` (two devices) or `cpg` (one).
    pub drive: DriveMode,
    /// The leg pairs: `trot`, `pace` or `bound`.
    pub pairs: Pairs,
    /// K_S (x, y, z).
    pub k_s: [f64; 3],
    /// x_0 in the mirrored hip frame (y outwards), m.
    pub x0_m: [f64; 3],
}

/// `[workspace]`: SAT₃'s limits.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceSection {
    /// r_min in the leg's plane, m.
    pub r_min_m: f64,
    /// r_max in the leg's plane, m.
    pub r_max_m: f64,
    /// The leg angle's range in its plane (from −z towards +x), rad.
    pub angle_rad: [f64; 2],
    /// The abduction's range, positive outwards, rad.
    pub abduction_rad: [f64; 2],
}

/// `[feedback]`: eq. 4.7–4.9 for the leg pairs.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedbackSection {
    /// K_F on s, N/m.
    pub k_f_s_n_per_m: f64,
    /// K_F on s_y, N/m.
    pub k_f_y_n_per_m: f64,
    /// K_F on the pair's vertical ground force, N/N.
    pub k_f_z: f64,
    /// K_D (x, y, z), N s/m.
    pub k_d_n_s_per_m: [f64; 3],
}

/// `[cpg_drive]`: one device steering a CPG gait.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CpgDriveSection {
    /// The gait steered.
    pub preset: Preset,
    /// The handle's x for full speed, m.
    pub speed_full_m: f64,
    /// Its y for a full turn, m.
    pub turn_full_m: f64,
    /// Body height per handle z, m/m.
    pub height_gain: f64,
    /// The body height's range, m.
    pub height_range_m: [f64; 2],
    /// The margin below which the handle is pushed, m.
    pub margin_ref_m: f64,
    /// K_m, N/m.
    pub k_m_n_per_m: f64,
    /// K_P, the centring spring (x, y, z), N/m.
    pub k_p_n_per_m: [f64; 3],
    /// K_D (x, y, z), N s/m.
    pub k_d_n_s_per_m: [f64; 3],
}

/// `robots/quadruped.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadrupedDescription {
    /// Must be [`FORMAT`].
    pub format: String,
    /// [`KIND`].
    pub kind: String,
    /// A display name.
    pub name: String,
    /// Dotted keys of every value that is an assumption rather than from a source.
    pub assumed: Vec<String>,
    /// The control loop's rate, Hz.
    pub control_rate_hz: f64,
    /// The device file used when none is named.
    pub default_device: String,
    /// The trunk.
    pub trunk: Trunk,
    /// The legs' placement and geometry.
    pub legs: Legs,
    /// The legs' bodies.
    pub links: Links,
    /// The joints' actuators.
    pub actuators: Actuators,
    /// The joint-target servo.
    pub servo: Servo,
    /// The ground's pads.
    pub contact: ContactSection,
    /// Integration in simulation.
    pub simulation: Simulation,
    /// The two devices' leg pairs and scaling.
    pub mapping: MappingSection,
    /// Where the devices may put a foot.
    pub workspace: WorkspaceSection,
    /// The devices' forces.
    pub feedback: FeedbackSection,
    /// One device steering a CPG gait.
    pub cpg_drive: CpgDriveSection,
}

impl QuadrupedDescription {
    /// Loads a quadruped by name (`quadruped`, or any `robots/NAME.toml`) or by path.
    pub fn load(name_or_path: &str) -> Result<Self, LoadError> {
        Self::from_source(&locate("robot", "robots", BUILTIN, name_or_path)?)
    }

    /// Parses and validates a quadruped description.
    pub fn from_source(source: &Source) -> Result<Self, LoadError> {
        let d: Self = parse(source)?;
        let check = Checker::new(source);
        d.validate(&check)?;
        check.assumed_keys_exist(&d.assumed)?;
        Ok(d)
    }

    fn validate(&self, check: &Checker<'_>) -> Result<(), LoadError> {
        check.require(self.format == FORMAT, "format", || {
            format!("`{}`: expected `{FORMAT}`", self.format)
        })?;
        check.require(self.kind == KIND, "kind", || {
            format!("`{}`: expected `{KIND}`", self.kind)
        })?;
        check.positive("control_rate_hz", self.control_rate_hz)?;
        check.positive("trunk.mass_kg", self.trunk.mass_kg)?;
        check.all_positive("trunk.inertia_kg_m2", &self.trunk.inertia_kg_m2)?;
        let l = &self.legs;
        for (key, v) in [
            ("legs.thigh_offset_m", l.thigh_offset_m),
            ("legs.thigh_length_m", l.thigh_length_m),
            ("legs.calf_length_m", l.calf_length_m),
            ("legs.foot_radius_m", l.foot_radius_m),
            ("legs.height_m", l.height_m),
        ] {
            check.positive(key, v)?;
        }
        // Within the sagittal leg's reach, so that the standing pose has a solution.
        check.require(
            l.height_m < l.thigh_length_m + l.calf_length_m
                && l.height_m > (l.thigh_length_m - l.calf_length_m).abs(),
            "legs.height_m",
            || format!("{} m is beyond the stretched or the folded leg", l.height_m),
        )?;
        for (key, [lo, hi]) in [
            ("legs.abduction_range_rad", l.abduction_range_rad),
            ("legs.hip_range_rad", l.hip_range_rad),
            ("legs.knee_range_rad", l.knee_range_rad),
        ] {
            check.require(lo.is_finite() && hi.is_finite() && lo < hi, key, || {
                format!("[{lo}, {hi}] must be finite and increasing")
            })?;
        }
        for (i, hip) in l.hips_m.iter().enumerate() {
            // FR, FL, RR, RL: front legs ahead, left legs to the left.
            let (front, left) = (i < 2, i % 2 == 1);
            check.require(
                (hip[0] > 0.0) == front && (hip[1] > 0.0) == left,
                &format!("legs.hips_m[{i}]"),
                || format!("{hip:?} is not where leg {i} of FR, FL, RR, RL belongs"),
            )?;
        }
        let k = &self.links;
        for (key, v) in [
            ("links.hip_mass_kg", k.hip_mass_kg),
            ("links.thigh_mass_kg", k.thigh_mass_kg),
            ("links.calf_mass_kg", k.calf_mass_kg),
        ] {
            check.positive(key, v)?;
        }
        check.all_positive("links.hip_inertia_kg_m2", &k.hip_inertia_kg_m2)?;
        check.all_positive("links.thigh_inertia_kg_m2", &k.thigh_inertia_kg_m2)?;
        check.all_positive("links.calf_inertia_kg_m2", &k.calf_inertia_kg_m2)?;
        let a = &self.actuators;
        check.all_positive("actuators.torque_limit_nm", &a.torque_limit_nm)?;
        check.all_positive("actuators.motor_inertia_kg_m2", &a.motor_inertia_kg_m2)?;
        check.all_positive(
            "actuators.spring_stiffness_nm_per_rad",
            &a.spring_stiffness_nm_per_rad,
        )?;
        check.all_non_negative(
            "actuators.spring_damping_nm_s_per_rad",
            &a.spring_damping_nm_s_per_rad,
        )?;
        check.all_non_negative("servo.kp_nm_per_rad", &self.servo.kp_nm_per_rad)?;
        check.all_non_negative("servo.kd_nm_s_per_rad", &self.servo.kd_nm_s_per_rad)?;
        check.non_negative(
            "servo.cartesian_kp_n_per_m",
            self.servo.cartesian_kp_n_per_m,
        )?;
        check.non_negative(
            "servo.cartesian_kd_n_s_per_m",
            self.servo.cartesian_kd_n_s_per_m,
        )?;
        check.non_negative("contact.friction", self.contact.friction)?;
        check.positive("contact.stiffness_n_per_m", self.contact.stiffness_n_per_m)?;
        check.non_negative("contact.damping_n_s_per_m", self.contact.damping_n_s_per_m)?;
        check.require(
            (1..=64).contains(&self.simulation.solver_iterations),
            "simulation.solver_iterations",
            || format!("{}: must be 1 to 64", self.simulation.solver_iterations),
        )?;
        let ratio = self.simulation.physics_rate_hz / self.control_rate_hz;
        check.require(
            ratio >= 1.0 && (ratio - ratio.round()).abs() < 1e-9,
            "simulation.physics_rate_hz",
            || format!("{ratio} steps per tick: must be a whole number >= 1"),
        )?;
        self.validate_teleop(check)
    }

    /// `[mapping]`, `[workspace]`, `[feedback]`: a workspace the leg reaches without
    /// stretching its knee, below its hip, within the abduction's range, and x_0 inside it.
    fn validate_teleop(&self, check: &Checker<'_>) -> Result<(), LoadError> {
        let (l, ws) = (&self.legs, &self.workspace);
        check.leg_radii(
            (ws.r_min_m, ws.r_max_m),
            (l.thigh_length_m, l.calf_length_m),
        )?;
        let [lo, hi] = ws.angle_rad;
        let half = std::f64::consts::FRAC_PI_2;
        check.require(
            lo.is_finite() && hi.is_finite() && -half < lo && lo < hi && hi < half,
            "workspace.angle_rad",
            || format!("[{lo}, {hi}] must increase within (-pi/2, pi/2): the foot below the hip"),
        )?;
        let [a_lo, a_hi] = ws.abduction_rad;
        let [j_lo, j_hi] = l.abduction_range_rad;
        check.require(
            a_lo.is_finite() && a_hi.is_finite() && a_lo < a_hi && a_lo >= j_lo && a_hi <= j_hi,
            "workspace.abduction_rad",
            || format!("[{a_lo}, {a_hi}] must increase within legs.abduction_range_rad [{j_lo}, {j_hi}]"),
        )?;
        check.all_positive("mapping.k_s", &self.mapping.k_s)?;
        let x0 = Vec3::from(self.mapping.x0_m);
        check.require(
            x0.iter().all(|v| v.is_finite())
                && !self
                    .pair_mapping()
                    .workspace
                    .saturate(l.thigh_offset_m, x0)
                    .saturated,
            "mapping.x0_m",
            || format!("{x0:?} must lie inside the workspace, so that the devices' zero maps to a reachable pose"),
        )?;
        let f = &self.feedback;
        check.non_negative("feedback.k_f_s_n_per_m", f.k_f_s_n_per_m)?;
        check.non_negative("feedback.k_f_y_n_per_m", f.k_f_y_n_per_m)?;
        check.non_negative("feedback.k_f_z", f.k_f_z)?;
        check.all_non_negative("feedback.k_d_n_s_per_m", &f.k_d_n_s_per_m)?;
        let c = &self.cpg_drive;
        check.positive("cpg_drive.speed_full_m", c.speed_full_m)?;
        check.positive("cpg_drive.turn_full_m", c.turn_full_m)?;
        check.finite("cpg_drive.height_gain", c.height_gain)?;
        let [lo, hi] = c.height_range_m;
        // The body raised at most so far that the feet still reach down (r_max) and lowered
        // at most so far that they still fold up (r_min).
        check.require(
            lo <= 0.0
                && hi >= 0.0
                && l.height_m + hi < ws.r_max_m
                && l.height_m + lo > ws.r_min_m,
            "cpg_drive.height_range_m",
            || {
                format!(
                    "[{lo}, {hi}] must hold 0 and keep h = {} m within the workspace's r [{}, {}] m",
                    l.height_m, ws.r_min_m, ws.r_max_m
                )
            },
        )?;
        check.non_negative("cpg_drive.margin_ref_m", c.margin_ref_m)?;
        check.non_negative("cpg_drive.k_m_n_per_m", c.k_m_n_per_m)?;
        check.all_non_negative("cpg_drive.k_p_n_per_m", &c.k_p_n_per_m)?;
        check.all_non_negative("cpg_drive.k_d_n_s_per_m", &c.k_d_n_s_per_m)
    }

    /// How many devices drive it: two for the leg pairs, one for the CPG drive.
    pub fn devices(&self) -> usize {
        match self.mapping.drive {
            DriveMode::Pairs => 2,
            DriveMode::Cpg => 1,
        }
    }

    /// The one-device drive's handle mapping.
    pub fn steer_mapping(&self) -> SteerMapping {
        let c = &self.cpg_drive;
        SteerMapping {
            speed_full_m: c.speed_full_m,
            turn_full_m: c.turn_full_m,
            height_gain: c.height_gain,
            height_range_m: (c.height_range_m[0], c.height_range_m[1]),
        }
    }

    /// The one-device drive's feedback law.
    pub fn margin_feedback(&self) -> MarginFeedback {
        let c = &self.cpg_drive;
        MarginFeedback {
            margin_ref_m: c.margin_ref_m,
            k_m: c.k_m_n_per_m,
            k_p: Vec3::from(c.k_p_n_per_m),
            k_d: Vec3::from(c.k_d_n_s_per_m),
        }
    }

    /// The two devices' mapping onto the leg pairs.
    pub fn pair_mapping(&self) -> PairMapping {
        let ws = &self.workspace;
        PairMapping {
            legs: [0, 1, 2, 3].map(|leg| self.leg(leg)),
            pairs: self.mapping.pairs,
            k_s: Vec3::from(self.mapping.k_s),
            x0: Vec3::from(self.mapping.x0_m),
            workspace: Workspace3 {
                sagittal: Workspace {
                    r_min: ws.r_min_m,
                    r_max: ws.r_max_m,
                    angle: Some((ws.angle_rad[0], ws.angle_rad[1])),
                },
                abduction: (ws.abduction_rad[0], ws.abduction_rad[1]),
            },
        }
    }

    /// The leg pairs' feedback law with this file's gains.
    pub fn feedback(&self) -> QuadrupedFeedback {
        let f = &self.feedback;
        QuadrupedFeedback {
            k_f: Vec3::new(f.k_f_s_n_per_m, f.k_f_y_n_per_m, f.k_f_z),
            k_d: Vec3::from(f.k_d_n_s_per_m),
        }
    }

    /// The robot's mass, kg.
    pub fn mass_kg(&self) -> f64 {
        let k = &self.links;
        self.trunk.mass_kg + LEGS as f64 * (k.hip_mass_kg + k.thigh_mass_kg + k.calf_mass_kg)
    }

    /// Leg `leg`'s kinematics in its hip frame.
    pub fn leg(&self, leg: usize) -> Leg3 {
        let side = if is_left(leg) { 1.0 } else { -1.0 };
        Leg3 {
            offset: side * self.legs.thigh_offset_m,
            links: TwoLink {
                l1: self.legs.thigh_length_m,
                l2: self.legs.calf_length_m,
            },
            knee: self.legs.knee,
        }
    }

    /// Leg `leg`'s hip in T, m.
    pub fn hip(&self, leg: usize) -> Vec3 {
        Vec3::from(self.legs.hips_m[leg])
    }
}
