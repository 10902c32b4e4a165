//! A three-joint leg, as on the Unitree Go1 (MuJoCo Menagerie's `unitree_go1`): a hip
//! abduction about the trunk's x axis, then, offset sideways, the sagittal two-link leg of
//! [`super::TwoLink`] (hip and knee about the leg's y axis).
//!
//! Frames and angles, in telerun's convention (the planar robots' seen from the side): the
//! hip frame H sits on the abduction axis, x forward, y left, z up, metres. Joint angles are
//! serial, q = (abduction, hip, knee): the abduction turns the leg about +x (positive moves
//! the foot towards +y when it hangs below the hip); the hip is the thigh's angle from −z
//! towards +x in the leg's plane; the knee the shank's angle relative to the thigh, the same
//! way round. Menagerie's Go1 turns hip and knee about +y instead, so its angles are these
//! with the sign changed (its "home" hip 0.9, knee −1.8 is q = (0, −0.9, 1.8) here).

use nalgebra::{Matrix3, Vector3};

use super::{Knee, SolveError, TwoLink, Vec2};

/// A 3-vector: a position in H, m, or the three joint angles, rad.
pub type Vec3 = Vector3<f64>;

/// A 3×3 matrix.
pub type Mat3 = Matrix3<f64>;

/// Why a foot target has no joint angles.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Solve3Error {
    /// A coordinate is NaN or infinite.
    #[error("foot target is not finite: ({x}, {y}, {z})")]
    NonFinite {
        /// x in H.
        x: f64,
        /// y in H.
        y: f64,
        /// z in H.
        z: f64,
    },
    /// The target is closer to the abduction axis than the thigh's sideways offset: no
    /// abduction angle reaches it.
    #[error(
        "foot target {rho} m from the abduction axis is inside the hip's offset of {offset} m"
    )]
    InsideOffset {
        /// Its distance from the abduction axis, m.
        rho: f64,
        /// |offset|, m.
        offset: f64,
    },
    /// The sagittal two-link leg cannot reach it.
    #[error(transparent)]
    Sagittal(#[from] SolveError),
}

/// A three-joint leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg3 {
    /// The thigh's sideways offset from the abduction axis, m, along +y for a left leg and −y
    /// for a right one (Go1: ±0.08).
    pub offset: f64,
    /// Thigh and shank.
    pub links: TwoLink,
    /// Which side of the hip–foot line the knee bends to.
    pub knee: Knee,
}

impl Leg3 {
    /// The foot (the shank's end) in the leg's plane before abduction: (x', z').
    fn sagittal(&self, q: Vec3) -> Vec2 {
        self.links.foot(Vec2::new(q[1], q[1] + q[2]))
    }

    /// A point (x', z') of the leg's plane turned by the abduction `q0` into H.
    fn abducted(&self, p: Vec2, q0: f64) -> Vec3 {
        let (s, c) = q0.sin_cos();
        Vec3::new(p[0], self.offset * c - p[1] * s, self.offset * s + p[1] * c)
    }

    /// Forward kinematics: the foot in H for joint angles `q`.
    pub fn foot(&self, q: Vec3) -> Vec3 {
        self.abducted(self.sagittal(q), q[0])
    }

    /// The knee in H for joint angles `q`.
    pub fn knee(&self, q: Vec3) -> Vec3 {
        self.abducted(self.links.knee(Vec2::new(q[1], q[1] + q[2])), q[0])
    }

    /// Inverse kinematics: the joint angles that put the foot at `p` (in H), the foot below
    /// the abduction axis and the knee on the leg's side. The abduction angle lies in
    /// (−π, π]; the sagittal angles are [`TwoLink::solve`]'s, made serial.
    pub fn solve(&self, p: Vec3) -> Result<Vec3, Solve3Error> {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(Solve3Error::NonFinite {
                x: p[0],
                y: p[1],
                z: p[2],
            });
        }
        let rho = p[1].hypot(p[2]);
        let offset = self.offset.abs();
        if rho <= offset {
            return Err(Solve3Error::InsideOffset { rho, offset });
        }
        // In the leg's plane the foot is (x', z') with z' below the hip; turned by the
        // abduction, (offset, z') becomes (y, z).
        let z = -(rho * rho - offset * offset).sqrt();
        let abduction = super::wrap_angle(p[2].atan2(p[1]) - z.atan2(self.offset));
        let absolute = self.links.solve(Vec2::new(p[0], z), self.knee)?;
        Ok(Vec3::new(abduction, absolute[0], absolute[1] - absolute[0]))
    }

    /// J = ∂p/∂q, the foot's Jacobian in H for serial joint angles `q`; Jᵀ f is the joint
    /// torque that holds a force f on the foot.
    pub fn jacobian(&self, q: Vec3) -> Mat3 {
        let p = self.sagittal(q);
        let (s, c) = q[0].sin_cos();
        // TwoLink's Jacobian is in absolute angles (a1, a2) = (q1, q1 + q2).
        let abs = self.links.jacobian(Vec2::new(q[1], q[1] + q[2]));
        let serial = [abs.column(0) + abs.column(1), abs.column(1).into()];
        let mut j = Mat3::zeros();
        j.set_column(
            0,
            &Vec3::new(0.0, -self.offset * s - p[1] * c, self.offset * c - p[1] * s),
        );
        for (k, d) in serial.iter().enumerate() {
            j.set_column(k + 1, &Vec3::new(d[0], -s * d[1], c * d[1]));
        }
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Menagerie's Go1 leg: 0.08 m offset, thigh and calf 0.213 m, the knee behind.
    fn go1(side: f64) -> Leg3 {
        Leg3 {
            offset: 0.08 * side,
            links: TwoLink {
                l1: 0.213,
                l2: 0.213,
            },
            knee: Knee::Back,
        }
    }

    /// Stretched straight down, the foot is l1 + l2 below the thigh; Menagerie's "home" pose
    /// (hip 0.9, knee −1.8 about +y) puts it 2 × 0.213 × cos 0.9 = 0.2648 m straight below;
    /// abducted by π/2, a left leg's offset points up and its stretched leg along +y.
    #[test]
    fn forward_kinematics_by_hand() {
        let left = go1(1.0);
        let down = left.foot(Vec3::zeros());
        assert!(
            (down - Vec3::new(0.0, 0.08, -0.426)).norm() < 1e-12,
            "{down}"
        );
        let home = left.foot(Vec3::new(0.0, -0.9, 1.8));
        let depth = 2.0 * 0.213 * 0.9_f64.cos();
        assert!(
            (home - Vec3::new(0.0, 0.08, -depth)).norm() < 1e-12,
            "{home}"
        );
        let abducted = left.foot(Vec3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0));
        assert!(
            (abducted - Vec3::new(0.0, 0.426, 0.08)).norm() < 1e-12,
            "{abducted}"
        );
        let right = go1(-1.0).foot(Vec3::zeros());
        assert!(
            (right - Vec3::new(0.0, -0.08, -0.426)).norm() < 1e-12,
            "{right}"
        );
    }

    /// Over a grid of the Go1's joint ranges (abduction ±0.863, hip and knee as Menagerie's
    /// with the sign changed, the knee kept bent), solve(foot(q)) = q on both sides, with the
    /// knee behind the hip–foot line, wherever the foot is below the abduction axis.
    #[test]
    fn inverse_kinematics_undoes_forward_kinematics() {
        for side in [1.0, -1.0] {
            let leg = go1(side);
            for i in 0..=8 {
                for j in 0..=8 {
                    for k in 0..=8 {
                        let q = Vec3::new(
                            -0.863 + 1.726 * f64::from(i) / 8.0,
                            -1.4 + 2.0 * f64::from(j) / 8.0,
                            0.9 + 1.9 * f64::from(k) / 8.0,
                        );
                        // The solution keeps the foot below the abduction axis.
                        if leg.sagittal(q)[1] > -0.02 {
                            continue;
                        }
                        let back = leg.solve(leg.foot(q)).unwrap();
                        assert!((back - q).norm() < 1e-9, "{q} -> {back}");
                    }
                }
            }
        }
    }

    /// J against central differences of the forward kinematics.
    #[test]
    fn the_jacobian_is_the_derivative_of_the_foot() {
        let leg = go1(-1.0);
        let h = 1e-6;
        for q in [
            Vec3::new(0.1, -0.9, 1.8),
            Vec3::new(-0.5, 0.3, 1.2),
            Vec3::new(0.7, -1.2, 2.5),
        ] {
            let j = leg.jacobian(q);
            for k in 0..3 {
                let mut dq = Vec3::zeros();
                dq[k] = h;
                let numeric = (leg.foot(q + dq) - leg.foot(q - dq)) / (2.0 * h);
                assert!((numeric - j.column(k)).norm() < 1e-8, "{q} column {k}");
            }
        }
    }

    #[test]
    fn targets_out_of_reach_are_refused_with_their_reason() {
        let leg = go1(1.0);
        assert!(matches!(
            leg.solve(Vec3::new(0.0, 0.05, 0.0)),
            Err(Solve3Error::InsideOffset { .. })
        ));
        assert!(matches!(
            leg.solve(Vec3::new(0.0, 0.08, -0.5)),
            Err(Solve3Error::Sagittal(SolveError::OutOfReach { .. }))
        ));
        assert!(matches!(
            leg.solve(Vec3::new(f64::NAN, 0.0, -0.2)),
            Err(Solve3Error::NonFinite { .. })
        ));
    }
}
