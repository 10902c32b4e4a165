//! The mapping chain from a device position to joint targets (thesis 3.3.1, 4.2, appendix A):
//!
//! ```text
//! x_do ──K_S·x + x_0──► x_in ──SAT──► x_sat ──SOLVE──► q_sat ──overdrive / ankle──► q_da
//! ```
//!
//! Everything here is a plain function of its inputs: no allocation, no I/O, so the control
//! tick can call it directly. [`pairs`] grows the chain to the quadruped's three-joint legs,
//! two devices driving a pair of legs each; [`steer`] lets one device steer its CPG gait.

pub mod pairs;
pub mod steer;

use nalgebra::Vector3;

use crate::kinematics::{coupled_to_serial, Knee, SolveError, TwoLink, Vec2};

/// The foot workspace in polar coordinates around the hip (appendix A
/// `sat_cartesian_to_op_space`), with optional limits on the leg angle.
///
/// The leg angle α of a point x is measured like a link angle: from −z_B towards +x_B,
/// α = atan2(x, −z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    /// r_min, m: the smallest hip–foot distance, above |l1 − l2|.
    pub r_min: f64,
    /// r_max, m: the largest hip–foot distance, strictly below l1 + l2.
    pub r_max: f64,
    /// Optional (α_min, α_max), rad, within (−π, π].
    pub angle: Option<(f64, f64)>,
}

/// The result of SAT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturated {
    /// x_sat, the saturated point in B, m.
    pub x: Vec2,
    /// |x_in|, m.
    pub r_in: f64,
    /// |x_sat|, m.
    pub r_sat: f64,
    /// Whether SAT changed the point (radius or angle limit active).
    pub saturated: bool,
}

impl Workspace {
    /// SAT (eq. 3.2, appendix A): clamp the radius to [r_min, r_max] and the angle to its
    /// limits, keeping the direction otherwise.
    ///
    /// At the hip itself (x = 0) the direction is undefined; SAT then takes the leg's axis
    /// (α = 0, clamped to the angle limits), the pose the device's zero maps to.
    pub fn saturate(&self, x: Vec2) -> Saturated {
        let r_in = x[0].hypot(x[1]);
        let alpha_in = if r_in > 0.0 { x[0].atan2(-x[1]) } else { 0.0 };
        let alpha = match self.angle {
            Some((lo, hi)) => alpha_in.clamp(lo, hi),
            None => alpha_in,
        };
        let r_sat = r_in.clamp(self.r_min, self.r_max);
        let saturated = r_sat != r_in || alpha != alpha_in || r_in == 0.0;
        let x_sat = if saturated {
            Vec2::new(r_sat * alpha.sin(), -r_sat * alpha.cos())
        } else {
            x
        };
        Saturated {
            x: x_sat,
            r_in,
            r_sat,
            saturated,
        }
    }

    /// Whether `x` lies in the workspace (boundary included).
    pub fn contains(&self, x: Vec2) -> bool {
        let r = x[0].hypot(x[1]);
        let angle_ok = match self.angle {
            Some((lo, hi)) => {
                let a = x[0].atan2(-x[1]);
                (lo..=hi).contains(&a)
            }
            None => true,
        };
        (self.r_min..=self.r_max).contains(&r) && angle_ok
    }
}

/// Eq. 3.4, the overdrive: the radial excess r_o drives the motors past the saturated pose,
/// closing the commanded knee, so that the springs load while the foot is on the ground.
///
/// How we read it: eq. 3.4 as printed, q_da = diag(−k_o r_o, k_o r_o) q_sat, lost its identity
/// term, and its factor k_o r_o multiplies an angle, so it is a fraction ("saturated to 0.5").
/// Applied to the joint angles themselves it would turn the leg rather than lengthen it
/// (for a symmetric pose it only rotates it), so we apply it to the knee: with
/// κ = |q_2 − q_1| / 2 the knee's half-angle in coupled coordinates (the straight leg at
/// κ = 0), the command closes κ by the fraction s = clamp(k_o r_o, 0, limit):
///
/// q_da = q_sat + δ e,  δ = min(s κ_sat, max(0, κ_sat − margin)),
///
/// e the unit direction that moves the two absolute link angles towards each other
/// ([`Overdrive::extension`]). So eq. 3.4's 0.5 means "at most half of the knee's half-angle
/// closes"; the knee margin keeps the command on q_sat's knee side whatever the limit, and the
/// commanded leg is never shorter than the saturated one. Inside r_min (r_o < 0) there is no
/// overdrive: folding past r_min would only bring the knee towards the base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overdrive {
    /// k_o, 1/m: the fraction of the knee's half-angle closed per metre of radial excess.
    pub gain: f64,
    /// The saturation of k_o r_o, in [0, 1) (thesis: 0.5).
    pub limit: f64,
    /// The smallest half-knee angle a command keeps, rad.
    pub knee_margin: f64,
}

impl Overdrive {
    /// Eq. 3.4: s = clamp(k_o r_o, 0, limit), the fraction of the knee's half-angle closed.
    pub fn fraction(&self, r_o: f64) -> f64 {
        (self.gain * r_o).clamp(0.0, self.limit)
    }

    /// Eq. 3.4: δ, rad, for the radial excess `r_o` at the saturated angles `q_sat`
    /// (coupled): the fraction of κ_sat, stopped at the knee margin.
    pub fn delta(&self, r_o: f64, q_sat: Vec2) -> f64 {
        let kappa = half_knee(q_sat);
        (self.fraction(r_o) * kappa).min((kappa - self.knee_margin).max(0.0))
    }

    /// The unit direction e in coupled coordinates that extends the leg: the two absolute
    /// link angles move towards each other. q_da = q_sat + δ · e.
    pub fn extension(knee: Knee) -> Vec2 {
        match knee {
            Knee::Front => Vec2::new(-1.0, 1.0),
            Knee::Back => Vec2::new(1.0, -1.0),
        }
    }
}

/// κ = |q_2 − q_1| / 2: the knee's half-angle of absolute (coupled) link angles, rad; zero for
/// the straight leg.
pub fn half_knee(q: Vec2) -> f64 {
    (q[1] - q[0]).abs() / 2.0
}

/// How the solved angles become joint targets: the robot's joint coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Joints {
    /// Coupled coordinates commanded on the motor side, with overdrive (the hopper).
    CoupledMotor(Overdrive),
    /// Serial link-side targets for hip, knee and an ankle kept parallel to the ground
    /// (the biped, eq. 4.1/4.2; no overdrive).
    SerialWithAnkle,
}

/// Why a device position could not be mapped.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MapError {
    /// An input is NaN or infinite.
    #[error("{quantity} is not finite")]
    NonFinite {
        /// The input's name (`x_do`, `gamma`).
        quantity: &'static str,
    },
    /// The scaled input overflowed (a device position of absurd magnitude).
    #[error("x_in = K_S x_do + x_0 overflows for x_do = ({x}, {z})")]
    Overflow {
        /// x_do,x, m.
        x: f64,
        /// x_do,z, m.
        z: f64,
    },
    /// SOLVE failed; only possible when the workspace reaches past the leg.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// The mapping of one leg, from the device frame Ω to joint targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegMapping {
    /// The leg's geometry.
    pub leg: TwoLink,
    /// Which IK branch to use.
    pub knee: Knee,
    /// K_S, the positive diagonal input gain (x, z).
    pub k_s: Vec2,
    /// x_0, the nominal foot position in B, m (hopper: 0.22 m below the base).
    pub x0: Vec2,
    /// The workspace SAT clamps to.
    pub workspace: Workspace,
    /// The robot's joint coordinates.
    pub joints: Joints,
}

/// Every stage of the mapping chain for one device position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegTargets {
    /// x_in = K_S x_do + x_0, m, in B (x, z).
    pub x_in: Vec2,
    /// x_sat = SAT(x_in), m, in B (x, z).
    pub x_sat: Vec2,
    /// Whether SAT changed x_in.
    pub saturated: bool,
    /// r_o = |x_in| − |x_sat|, the signed radial excess, m.
    pub r_o: f64,
    /// δ, the overdrive (eq. 3.4), rad; zero for link-side robots.
    pub delta: f64,
    /// q_sat = SOLVE(x_sat) in the robot's joint coordinates (coupled for the hopper,
    /// serial hip and knee for the biped), rad.
    pub q_sat: Vec2,
    /// q_da, the hip and knee targets, rad: motor side for the hopper (q_sat + δ e), link side
    /// for the biped (= q_sat).
    pub q_da: Vec2,
    /// The ankle's link-side target (eq. 4.1/4.2), rad; `None` for a leg without ankle.
    pub ankle: Option<f64>,
    /// Forward kinematics of q_sat: the foot position the targets stand for, m, in B.
    pub foot: Vec2,
}

impl LegMapping {
    /// Eq. 3.2's argument of SAT: x_in = K_S (x, z) + x_0 in B for a device position in Ω
    /// (y dropped).
    pub fn scale(&self, x_do: Vector3<f64>) -> Vec2 {
        self.k_s.component_mul(&Vec2::new(x_do[0], x_do[2])) + self.x0
    }

    /// The device displacement (x, z in Ω) that moves x_in by `d` in B: eq. 3.2 inverted for
    /// a step, d / K_S.
    pub fn unscale_step(&self, d: Vec2) -> Vec2 {
        d.component_div(&self.k_s)
    }

    /// Whether the targets include an ankle (eq. 4.1/4.2).
    pub fn has_ankle(&self) -> bool {
        matches!(self.joints, Joints::SerialWithAnkle)
    }

    /// Eq. 3.2–3.4 (hopper) or eq. 3.2, 3.3, 4.1/4.2 (biped) for one device position
    /// `x_do` in Ω (m; the lateral y is dropped) and the base pitch γ (rad; used by the
    /// ankle rule only).
    pub fn map(&self, x_do: Vector3<f64>, gamma: f64) -> Result<LegTargets, MapError> {
        if !x_do.iter().all(|v| v.is_finite()) {
            return Err(MapError::NonFinite { quantity: "x_do" });
        }
        if !gamma.is_finite() {
            return Err(MapError::NonFinite { quantity: "gamma" });
        }
        let planar = Vec2::new(x_do[0], x_do[2]);
        let x_in = self.scale(x_do);
        if !(x_in[0].is_finite() && x_in[1].is_finite()) {
            return Err(MapError::Overflow {
                x: planar[0],
                z: planar[1],
            });
        }
        let sat = self.workspace.saturate(x_in);
        let r_o = sat.r_in - sat.r_sat;
        let q_abs = self.leg.solve(sat.x, self.knee)?;
        let foot = self.leg.foot(q_abs);
        let (q_sat, delta, q_da, ankle) = match self.joints {
            Joints::CoupledMotor(overdrive) => {
                let delta = overdrive.delta(r_o, q_abs);
                let q_da = q_abs + Overdrive::extension(self.knee) * delta;
                (q_abs, delta, q_da, None)
            }
            Joints::SerialWithAnkle => {
                let q_serial = coupled_to_serial(q_abs);
                (
                    q_serial,
                    0.0,
                    q_serial,
                    Some(ankle_parallel(q_serial, gamma)),
                )
            }
        };
        Ok(LegTargets {
            x_in,
            x_sat: sat.x,
            saturated: sat.saturated,
            r_o,
            delta,
            q_sat,
            q_da,
            ankle,
            foot,
        })
    }
}

/// Eq. 4.1/4.2: the ankle angle that keeps the foot parallel to the ground,
/// q_3 = −q_1 − q_2 − γ, with hip and knee in serial coordinates and γ the base pitch.
pub fn ankle_parallel(q_serial: Vec2, gamma: f64) -> f64 {
    -q_serial[0] - q_serial[1] - gamma
}
