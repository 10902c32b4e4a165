//! Planar two-link leg kinematics: forward kinematics, the analytic inverse (SOLVE), the
//! link-side foot Jacobian J_F and the coupled ↔ serial transformation of eq. 3.1.
//!
//! Conventions: positions are in the base frame B, x forward, z up, metres. A
//! link's *absolute* angle is measured from the base's downward axis (−z_B), positive towards
//! +x_B. The hopper's joint coordinates are coupled: both are absolute angles (eq. 3.1), so
//! in this module "coupled" and "absolute" are the same pair `q = (q_1, q_2)`. Serial
//! coordinates are `q̆ = (q_1, q_2 − q_1)`, hip and knee as on an ordinary serial leg.
//!
//! The thesis's x axis points against the direction of travel, ours along it; [`thesis`]
//! converts at that boundary.
//!
//! [`leg3`] grows the two-link leg into the quadruped's three joints (a hip abduction in
//! front of the same sagittal pair).

pub mod leg3;

use std::f64::consts::PI;

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// A 2-vector in the x–z plane (position in m, force in N, or a pair of joint values).
pub type Vec2 = Vector2<f64>;
/// A 2×2 matrix.
pub type Mat2 = Matrix2<f64>;

/// The side of the hip–foot line the knee lies on, seen along the direction of travel.
///
/// Appendix A calls these configuration 2 (front) and 1 (back) in its own frame (see
/// [`thesis`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Knee {
    /// Knee ahead of the hip–foot line (+x_B side), as on a human leg.
    Front,
    /// Knee behind the hip–foot line (−x_B side), as on the thesis's hopper (figure 3.1).
    Back,
}

/// A leg of the biped, and the haptic device that drives it (thesis 4.1: joints 1–3 are the
/// left leg, 4–6 the right).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The left leg (joints 1, 2, 3) and device 0.
    Left,
    /// The right leg (joints 4, 5, 6) and device 1.
    Right,
}

impl Side {
    /// Both sides in device order.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// 0 for the left side, 1 for the right: the index into per-foot arrays.
    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }
}

/// Why the inverse kinematics has no solution.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// The target is at or beyond the stretched leg (r ≥ l1 + l2): out of reach, or on the
    /// stretched-leg singularity.
    #[error("foot target at r = {r} m is out of reach (stretched leg at {reach} m)")]
    OutOfReach {
        /// Distance of the target from the hip, m.
        r: f64,
        /// l1 + l2, m.
        reach: f64,
    },
    /// The target is at or inside the folded leg (r ≤ |l1 − l2|); for equal links this is
    /// the singular point at the hip itself.
    #[error("foot target at r = {r} m is inside the folded leg (|l1 - l2| = {fold} m)")]
    Folded {
        /// Distance of the target from the hip, m.
        r: f64,
        /// |l1 − l2|, m.
        fold: f64,
    },
    /// A coordinate of the target is NaN or infinite.
    #[error("foot target is not finite: ({x}, {z})")]
    NonFinite {
        /// x_B of the target.
        x: f64,
        /// z_B of the target.
        z: f64,
    },
}

/// A planar two-link leg: hip at the origin of B, link 1 (thigh) then link 2 (shank).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLink {
    /// l1, thigh length, m.
    pub l1: f64,
    /// l2, shank length, m.
    pub l2: f64,
}

impl TwoLink {
    /// The knee position in B for absolute link angles `q`.
    pub fn knee(&self, q: Vec2) -> Vec2 {
        Vec2::new(self.l1 * q[0].sin(), -self.l1 * q[0].cos())
    }

    /// Forward kinematics: foot x_f in B for absolute (coupled) link angles `q`.
    pub fn foot(&self, q: Vec2) -> Vec2 {
        Vec2::new(
            self.l1 * q[0].sin() + self.l2 * q[1].sin(),
            -self.l1 * q[0].cos() - self.l2 * q[1].cos(),
        )
    }

    /// SOLVE (eq. 3.3, appendix A `x2joint`): absolute link angles that put the foot at `x`
    /// with the knee on the given side.
    ///
    /// The half-angles at the hip and at the foot come from the triangle (l1, l2, r) through
    /// `atan2(4·area, …)` rather than `acos`, which keeps full precision near the stretched
    /// leg. The result's angles lie in (−2π, 2π) and are continuous across the workspace.
    pub fn solve(&self, x: Vec2, knee: Knee) -> Result<Vec2, SolveError> {
        if !(x[0].is_finite() && x[1].is_finite()) {
            return Err(SolveError::NonFinite { x: x[0], z: x[1] });
        }
        let (l1, l2) = (self.l1, self.l2);
        let r = x[0].hypot(x[1]);
        let reach = l1 + l2;
        let fold = (l1 - l2).abs();
        if r >= reach {
            return Err(SolveError::OutOfReach { r, reach });
        }
        if r <= fold {
            return Err(SolveError::Folded { r, fold });
        }
        // 4 × area of the triangle (Heron), the appendix's `temp_1` under its square root.
        let area4 = ((l1 + l2 + r) * (-l1 + l2 + r) * (l1 - l2 + r) * (l1 + l2 - r)).sqrt();
        let at_hip = area4.atan2(l1 * l1 + r * r - l2 * l2);
        let at_foot = area4.atan2(l2 * l2 + r * r - l1 * l1);
        let direction = x[0].atan2(-x[1]);
        Ok(match knee {
            Knee::Front => Vec2::new(direction + at_hip, direction - at_foot),
            Knee::Back => Vec2::new(direction - at_hip, direction + at_foot),
        })
    }

    /// J_F = ∂x_f/∂q, the link-side foot Jacobian in coupled (absolute) coordinates.
    ///
    /// Its transpose maps a foot force to the generalised forces conjugate to the coupled
    /// coordinates: Q = J_Fᵀ f (the virtual-work identity that eq. 3.5 inverts).
    pub fn jacobian(&self, q: Vec2) -> Mat2 {
        Mat2::new(
            self.l1 * q[0].cos(),
            self.l2 * q[1].cos(),
            self.l1 * q[0].sin(),
            self.l2 * q[1].sin(),
        )
    }
}

/// Eq. 3.1: T̆, the matrix that turns coupled coordinates into serial ones (q̆ = T̆ q).
pub fn coupled_to_serial_matrix() -> Mat2 {
    Mat2::new(1.0, 0.0, -1.0, 1.0)
}

/// Eq. 3.1: serial coordinates q̆ = T̆ q = (q_1, q_2 − q_1) from coupled ones.
pub fn coupled_to_serial(q: Vec2) -> Vec2 {
    Vec2::new(q[0], q[1] - q[0])
}

/// Inverse of eq. 3.1: coupled coordinates q = T̆⁻¹ q̆ = (q̆_1, q̆_1 + q̆_2).
pub fn serial_to_coupled(q_serial: Vec2) -> Vec2 {
    Vec2::new(q_serial[0], q_serial[0] + q_serial[1])
}

/// Torques conjugate to eq. 3.1's coordinates, by virtual work: τ̆ = T̆⁻ᵀ τ = (τ_1 + τ_2, τ_2).
///
/// This is why, on the hopper, the hip feels τ_1 + τ_2 and the knee τ_2.
pub fn coupled_torque_to_serial(tau: Vec2) -> Vec2 {
    Vec2::new(tau[0] + tau[1], tau[1])
}

/// Inverse of [`coupled_torque_to_serial`]: τ = T̆ᵀ τ̆ = (τ̆_1 − τ̆_2, τ̆_2).
pub fn serial_torque_to_coupled(tau_serial: Vec2) -> Vec2 {
    Vec2::new(tau_serial[0] - tau_serial[1], tau_serial[1])
}

/// Wraps an angle into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w - 2.0 * PI
    } else {
        w
    }
}

/// The thesis's convention and ours, converted at that boundary.
///
/// Appendix A's `x2joint` solves `x = l1 sin q1 + l2 sin q2`, `z = −l1 cos q1 − l2 cos q2`
/// (its `cos`/`sin` form with the "+π/2, rotate for initial position" folded in): angles from
/// the downward axis towards +x, like ours, and standing near zero (appendix B's means are
/// (0.39, −0.14) rad). But the thesis draws the hopper with its knee on the right (figure 3.1,
/// configuration 1, q1 > q2) travelling leftwards (figure 3.13), so its x points against the
/// direction of travel, while ours points along it. Hence, for the hopper:
///
/// - positions: x_thesis = −x_B, z_thesis = z_B;
/// - every absolute link (or motor) angle, and so every offset d of eq. 3.8: q_thesis = −q;
///   a joint's Fourier series (eq. 3.7, appendix B) is negated, coefficient by coefficient;
/// - gains A, ω (or T) and φ are the same in both;
/// - configuration 1 is [`Knee::Back`], configuration 2 [`Knee::Front`].
pub mod thesis {
    use super::{Knee, Vec2};

    /// A position in the thesis's frame expressed in B (and back: the map is its own inverse).
    pub fn position(x: Vec2) -> Vec2 {
        Vec2::new(-x[0], x[1])
    }

    /// Link angles (or offsets) in the thesis's convention expressed in ours (and back).
    pub fn angles(q: Vec2) -> Vec2 {
        -q
    }

    /// The knee side of appendix A's `configuration` (1 or 2).
    pub fn knee(configuration: u8) -> Option<Knee> {
        match configuration {
            1 => Some(Knee::Back),
            2 => Some(Knee::Front),
            _ => None,
        }
    }
}
