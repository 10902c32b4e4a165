//! Virtual leg pairs: two devices drive the quadruped's four legs (the thesis's outlook,
//! chapter 5: "the gaits of quadrupeds may be controlled with teleoperation by the use of
//! virtual legs, where the legs operate in pairs"), the pairs those of the CPG report's phase
//! matrices (its section 2.2.1): trot FR+RL and FL+RR, pace FR+RR and FL+RL, bound FR+FL and
//! RR+RL.
//!
//! Each device's pose drives both legs of its pair through the chain the other robots use,
//! grown to three dimensions:
//!
//! ```text
//! x_do ──K_S·x + x_0──► x_in (mirrored hip frame) ──SAT₃──► x_sat ──mirror──► leg's H ──IK──► q
//! ```
//!
//! The mirrored hip frame is the leg's hip frame H with y pointing outwards (a right leg's y
//! negated), so one x_0 serves every leg and a device's +y moves both feet of its pair
//! outwards. SAT₃ is the polar SAT of appendix A in the leg's plane (the plane the abduction
//! turns), plus the abduction's range: since the thigh sits `offset` beside the abduction
//! axis, the sagittal radius r ∈ [r_min, r_max] is the sphere shell
//! |x| ∈ [√(r_min² + offset²), √(r_max² + offset²)] around the hip. With r_max below
//! l1 + l2 no command passes through a straight knee. The quadruped's joints are link-side
//! targets tracked by its servo: no overdrive.

use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::Workspace;
use crate::kinematics::leg3::{Leg3, Solve3Error, Vec3};
use crate::kinematics::{wrap_angle, Vec2};

/// Legs a quadruped has, in the CPG report's order FR, FL, RR, RL.
pub const LEGS: usize = 4;

/// Which legs each device drives: the in-phase pairs of the CPG report's gaits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pairs {
    /// FR+RL (device 0) and FL+RR (device 1): the diagonals.
    #[default]
    Trot,
    /// FR+RR and FL+RL: the right and the left side.
    Pace,
    /// FR+FL and RR+RL: the front and the rear.
    Bound,
}

impl Pairs {
    /// Every pairing.
    pub const ALL: [Pairs; 3] = [Pairs::Trot, Pairs::Pace, Pairs::Bound];

    /// The legs (0 FR, 1 FL, 2 RR, 3 RL) device 0 and device 1 drive.
    pub fn legs(self) -> [[usize; 2]; 2] {
        match self {
            Pairs::Trot => [[0, 3], [1, 2]],
            Pairs::Pace => [[0, 2], [1, 3]],
            Pairs::Bound => [[0, 1], [2, 3]],
        }
    }

    /// Its name, as files and flags spell it.
    pub fn name(self) -> &'static str {
        match self {
            Pairs::Trot => "trot",
            Pairs::Pace => "pace",
            Pairs::Bound => "bound",
        }
    }
}

impl fmt::Display for Pairs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A pairing name that is none of trot, pace, bound.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no leg pairing `{0}`: trot (FR+RL, FL+RR), pace (FR+RR, FL+RL) or bound (FR+FL, RR+RL)")]
pub struct UnknownPairs(pub String);

impl FromStr for Pairs {
    type Err = UnknownPairs;

    fn from_str(text: &str) -> Result<Self, UnknownPairs> {
        Pairs::ALL
            .into_iter()
            .find(|p| p.name() == text)
            .ok_or_else(|| UnknownPairs(text.into()))
    }
}

/// Whether leg `leg` (FR, FL, RR, RL) is on the left (+y) side.
pub fn is_left(leg: usize) -> bool {
    leg % 2 == 1
}

/// The 3-D workspace of a leg in the mirrored hip frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace3 {
    /// The polar SAT in the leg's plane (x forward, z down the leg), around the thigh's
    /// joint; its angle range keeps the foot below the hip.
    pub sagittal: Workspace,
    /// The abduction's range, rad, positive outwards.
    pub abduction: (f64, f64),
}

/// The result of SAT₃.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturated3 {
    /// The saturated point, m, in the mirrored hip frame.
    pub x: Vec3,
    /// Whether SAT₃ changed the point.
    pub saturated: bool,
}

impl Workspace3 {
    /// SAT₃: the point `x` (mirrored hip frame, m) of a leg whose thigh sits `offset` (> 0)
    /// outside the abduction axis, split into its abduction angle and its point in the leg's
    /// plane (the plane's z = −√(ρ² − offset²), ρ the distance from the abduction axis), each
    /// clamped (the plane's by [`Workspace::saturate`]), and put back together. A point closer
    /// to the abduction axis than the offset lies in the plane's z = 0 line, which the angle
    /// range then turns downwards.
    pub fn saturate(&self, offset: f64, x: Vec3) -> Saturated3 {
        let rho = x[1].hypot(x[2]);
        let z = -(rho * rho - offset * offset).max(0.0).sqrt();
        let abduction_in = wrap_angle(x[2].atan2(x[1]) - z.atan2(offset));
        let abduction = abduction_in.clamp(self.abduction.0, self.abduction.1);
        let plane = self.sagittal.saturate(Vec2::new(x[0], z));
        let saturated = plane.saturated || abduction != abduction_in;
        let x = if saturated {
            let (s, c) = abduction.sin_cos();
            let (px, pz) = (plane.x[0], plane.x[1]);
            Vec3::new(px, offset * c - pz * s, offset * s + pz * c)
        } else {
            x
        };
        Saturated3 { x, saturated }
    }
}

/// Why a device pose could not be mapped onto its pair.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PairMapError {
    /// The pair index is not 0 or 1.
    #[error("no leg pair {0}: a quadruped has pairs 0 and 1")]
    NoPair(usize),
    /// A coordinate of the device pose is NaN or infinite.
    #[error("x_do is not finite")]
    NonFinite,
    /// The scaled pose overflowed.
    #[error("x_in = K_S x_do + x_0 overflows for x_do = ({x}, {y}, {z})")]
    Overflow {
        /// x_do,x, m.
        x: f64,
        /// x_do,y, m.
        y: f64,
        /// x_do,z, m.
        z: f64,
    },
    /// The inverse kinematics failed on a saturated target; only possible when the
    /// workspace reaches past the leg (the description's checks refuse such a file).
    #[error(transparent)]
    Solve(#[from] Solve3Error),
}

/// The two-device mapping of a quadruped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairMapping {
    /// Each leg's kinematics (FR, FL, RR, RL; a right leg's offset negative).
    pub legs: [Leg3; LEGS],
    /// Which legs each device drives.
    pub pairs: Pairs,
    /// K_S, the positive diagonal input gain (x, y, z).
    pub k_s: Vec3,
    /// x_0, the nominal foot in the mirrored hip frame, m.
    pub x0: Vec3,
    /// The workspace SAT₃ clamps to.
    pub workspace: Workspace3,
}

/// One leg's stage of the chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegTarget {
    /// The leg (0 FR, 1 FL, 2 RR, 3 RL).
    pub leg: usize,
    /// x_sat in the leg's own hip frame H, m.
    pub foot: Vec3,
    /// Its joint targets (abduction, hip, knee), link side, rad.
    pub q: Vec3,
}

/// Every stage of the chain for one device pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairTargets {
    /// x_in = K_S x_do + x_0, m, in the mirrored hip frame.
    pub x_in: Vec3,
    /// x_sat = SAT₃(x_in), m, in the mirrored hip frame.
    pub x_sat: Vec3,
    /// Whether SAT₃ changed x_in.
    pub saturated: bool,
    /// The pair's two legs.
    pub legs: [LegTarget; 2],
}

impl PairMapping {
    /// x_in = K_S x_do + x_0 in the mirrored hip frame, for a device pose in Ω.
    pub fn scale(&self, x_do: Vector3<f64>) -> Vec3 {
        self.k_s.component_mul(&x_do) + self.x0
    }

    /// The chain for device `pair`'s pose `x_do` (Ω, m): both legs' foot targets and joint
    /// targets.
    pub fn map(&self, pair: usize, x_do: Vector3<f64>) -> Result<PairTargets, PairMapError> {
        let legs = *self
            .pairs
            .legs()
            .get(pair)
            .ok_or(PairMapError::NoPair(pair))?;
        if !x_do.iter().all(|v| v.is_finite()) {
            return Err(PairMapError::NonFinite);
        }
        let x_in = self.scale(x_do);
        if !x_in.iter().all(|v| v.is_finite()) {
            return Err(PairMapError::Overflow {
                x: x_do[0],
                y: x_do[1],
                z: x_do[2],
            });
        }
        let target = |leg: usize, x_sat: Vec3| -> Result<LegTarget, PairMapError> {
            let side = if is_left(leg) { 1.0 } else { -1.0 };
            let foot = Vec3::new(x_sat[0], side * x_sat[1], x_sat[2]);
            Ok(LegTarget {
                leg,
                foot,
                q: self.legs[leg].solve(foot)?,
            })
        };
        // Every leg alike: one offset serves the mirrored frame.
        let sat = self.workspace.saturate(self.legs[0].offset.abs(), x_in);
        Ok(PairTargets {
            x_in,
            x_sat: sat.x,
            saturated: sat.saturated,
            legs: [target(legs[0], sat.x)?, target(legs[1], sat.x)?],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{Knee, TwoLink};

    fn go1_leg(leg: usize) -> Leg3 {
        Leg3 {
            offset: if is_left(leg) { 0.08 } else { -0.08 },
            links: TwoLink {
                l1: 0.213,
                l2: 0.213,
            },
            knee: Knee::Back,
        }
    }

    fn mapping(pairs: Pairs) -> PairMapping {
        PairMapping {
            legs: [0, 1, 2, 3].map(go1_leg),
            pairs,
            k_s: Vec3::new(2.0, 1.0, 2.0),
            x0: Vec3::new(0.0, 0.08, -0.25),
            workspace: Workspace3 {
                sagittal: Workspace {
                    r_min: 0.15,
                    r_max: 0.38,
                    angle: Some((-0.6, 0.6)),
                },
                abduction: (-0.3, 0.4),
            },
        }
    }

    /// The pairs are the CPG report's, every leg driven exactly once.
    #[test]
    fn each_pairing_drives_every_leg_once() {
        assert_eq!(Pairs::Trot.legs(), [[0, 3], [1, 2]]);
        assert_eq!(Pairs::Pace.legs(), [[0, 2], [1, 3]]);
        assert_eq!(Pairs::Bound.legs(), [[0, 1], [2, 3]]);
        for p in Pairs::ALL {
            let mut legs: Vec<usize> = p.legs().concat();
            legs.sort();
            assert_eq!(legs, [0, 1, 2, 3], "{p}");
            assert_eq!(p.name().parse::<Pairs>(), Ok(p));
        }
        assert!("gallop"
            .parse::<Pairs>()
            .unwrap_err()
            .to_string()
            .contains("gallop"));
    }

    /// The device at its zero puts both feet of a pair at x_0: straight below the thigh
    /// (y = ±0.08 in each hip frame, mirrored), h = 0.25 m down; the IK puts them back there.
    /// A device +y of 2 cm moves each foot 2 cm outwards: −y for the right leg, +y for the left.
    #[test]
    fn the_zero_pose_stands_and_lateral_moves_outwards() {
        let m = mapping(Pairs::Trot);
        let t = m.map(0, Vector3::zeros()).unwrap();
        assert!(!t.saturated);
        let [fr, rl] = t.legs;
        assert_eq!((fr.leg, rl.leg), (0, 3));
        assert!((fr.foot - Vec3::new(0.0, -0.08, -0.25)).norm() < 1e-12);
        assert!((rl.foot - Vec3::new(0.0, 0.08, -0.25)).norm() < 1e-12);
        for l in t.legs {
            assert!((m.legs[l.leg].foot(l.q) - l.foot).norm() < 1e-9);
            assert!(l.q[0].abs() < 1e-12, "abduction {}", l.q[0]);
        }
        let t = m.map(0, Vector3::new(0.0, 0.02, 0.0)).unwrap();
        assert!((t.legs[0].foot[1] - (-0.10)).abs() < 1e-12);
        assert!((t.legs[1].foot[1] - 0.10).abs() < 1e-12);
    }

    /// SAT₃ by hand: straight down to 0.5 m, the shell's outside, comes back to r_max in the
    /// leg's plane (|x| = √(0.38² + 0.08²) from the hip, y = offset); a point 1 rad outwards
    /// is turned back to the abduction's 0.4 rad at the same plane radius.
    #[test]
    fn sat3_clamps_the_radius_and_the_abduction() {
        let ws = mapping(Pairs::Trot).workspace;
        let s = ws.saturate(0.08, Vec3::new(0.0, 0.08, -0.5));
        assert!(s.saturated);
        assert!(
            (s.x - Vec3::new(0.0, 0.08, -0.38)).norm() < 1e-12,
            "{}",
            s.x
        );
        // The plane's z of 0.3 at abduction 1 rad: (0.08 cos 1 + 0.3 sin 1, 0.08 sin 1 − 0.3 cos 1).
        let (s1, c1) = 1.0_f64.sin_cos();
        let s = ws.saturate(
            0.08,
            Vec3::new(0.0, 0.08 * c1 + 0.3 * s1, 0.08 * s1 - 0.3 * c1),
        );
        let (s4, c4) = 0.4_f64.sin_cos();
        let expected = Vec3::new(0.0, 0.08 * c4 + 0.3 * s4, 0.08 * s4 - 0.3 * c4);
        assert!(s.saturated);
        assert!((s.x - expected).norm() < 1e-12, "{} vs {expected}", s.x);
        // Inside: unchanged.
        let inside = Vec3::new(0.05, 0.1, -0.25);
        assert_eq!(ws.saturate(0.08, inside).x, inside);
    }

    /// A pose that is not finite is refused by name; a huge one saturates, it does not fail.
    #[test]
    fn broken_poses_are_refused() {
        let m = mapping(Pairs::Pace);
        assert_eq!(
            m.map(0, Vector3::new(f64::NAN, 0.0, 0.0)),
            Err(PairMapError::NonFinite)
        );
        assert!(matches!(
            m.map(1, Vector3::new(f64::MAX, 0.0, 0.0)),
            Err(PairMapError::Overflow { .. })
        ));
        assert_eq!(m.map(2, Vector3::zeros()), Err(PairMapError::NoPair(2)));
        assert!(m.map(1, Vector3::new(1e6, -1e6, 1e6)).unwrap().saturated);
    }
}
