//! The feet's contact with the ground (z = 0), telerun's own rather than rapier's.
//!
//! rapier resolves contacts as rigid constraints and corrects penetration by moving bodies,
//! which has no stiffness to set and keeps no energy balance (a resting ball slowly "sinks"
//! at a velocity its position never shows). Here every contact point is a compliant foot pad:
//!
//! - normal: a spring and damper into the ground (Kelvin–Voigt), never pulling:
//!   F_n = max(0, k p + c ṗ), p the depth of the point below the ground;
//! - tangential: a spring and damper on the material point's travel along the ground since it
//!   touched, s = ∫ ṡ dt (elasto-plastic Coulomb friction): F_t = −k s − c ṡ while
//!   |F_t| ≤ μ F_n; past that the point slides, F_t is cut back to μ F_n along itself and s is
//!   reset so that the spring holds the friction force. A rolling round foot's material
//!   contact point does not travel, so rolling costs nothing.
//!
//! The law is written once for any number of tangential directions ([`law`]): one on the
//! planar robots' ground line ([`Point`]), two on the quadruped's ground plane ([`Point3`]).
//!
//! The forces are computed from the state before each physics step and applied during it. An
//! element's losses are what the ground's force did on the foot minus the change of its
//! springs' energy ([`Element`]): normal losses are the impacts and the pad's damping, the
//! tangential ones the slip, the damping and a spring left loaded at lift-off.
//!
//! Stability of this explicit coupling needs k dt² / m and c dt / m below 1 for the lightest
//! mass m behind a foot point (the hopper's shank turning about the knee: m/3 ≈ 16 g, where the
//! robot file's values give 0.31 and 0.63 at 2 kHz).

use nalgebra::{SVector, Vector2, Vector3};

use crate::config::robot::ContactSection;
use crate::kinematics::Vec2;

/// A foot pad's compliance on the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compliance {
    /// k, N/m, normal and tangential.
    pub stiffness: f64,
    /// c, N s/m, normal and tangential.
    pub damping: f64,
    /// μ, the Coulomb friction coefficient.
    pub friction: f64,
}

impl From<&ContactSection> for Compliance {
    /// The robot file's `[contact]` section.
    fn from(c: &ContactSection) -> Self {
        Self {
            stiffness: c.stiffness_n_per_m,
            damping: c.damping_n_s_per_m,
            friction: c.friction,
        }
    }
}

/// One contact point of a foot: the tangential spring's stretch, if it touches.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    /// s, m: the material point's travel along the ground since it stuck.
    stretch: Option<f64>,
}

/// The ground's force on one foot point and the energy in its springs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Element {
    /// The force on the foot, N, world x–z.
    pub force: Vec2,
    /// Energy in the normal spring, J.
    pub normal_energy: f64,
    /// Energy in the tangential spring, J.
    pub tangential_energy: f64,
}

/// The ground's force on a pad point `depth` m deep (≤ 0: not touching) whose material point
/// moves at `normal_speed` (up) and `tangential` (along the ground), for a step of `dt` s,
/// with `stretch` the tangential spring's (updated): the tangential force, the normal force
/// and the energy in the normal and tangential springs.
fn law<const N: usize>(
    stretch: &mut Option<SVector<f64, N>>,
    c: &Compliance,
    depth: f64,
    normal_speed: f64,
    tangential: SVector<f64, N>,
    dt: f64,
) -> (SVector<f64, N>, f64, f64, f64) {
    if depth <= 0.0 {
        *stretch = None;
        return (SVector::zeros(), 0.0, 0.0, 0.0);
    }
    let normal = (c.stiffness * depth - c.damping * normal_speed).max(0.0);
    // The travel with the velocity the last step ended at, as rapier moves the bodies.
    let mut s = stretch.map_or_else(SVector::zeros, |s| s + tangential * dt);
    let mut force = -s * c.stiffness - tangential * c.damping;
    let limit = c.friction * normal;
    let size = force.norm();
    if size > limit {
        // Divided first: with one direction f / |f| is exactly ±1, so this is the clamp to
        // ±μ F_n to the last bit.
        force = force / size * limit;
        // Slide: the spring holds the friction force.
        s = -(force + tangential * c.damping) / c.stiffness;
    }
    *stretch = Some(s);
    (
        force,
        normal,
        0.5 * c.stiffness * depth * depth,
        0.5 * c.stiffness * s.norm_squared(),
    )
}

impl Point {
    /// The ground's force on the point at `x` whose material point moves at `v` (world), for a
    /// step of `dt` s; updates the stretch with the travel since the last step.
    pub fn force(&mut self, c: &Compliance, x: Vec2, v: Vec2, dt: f64) -> Element {
        let mut stretch = self.stretch.map(SVector::<f64, 1>::new);
        let (tangential, normal, normal_energy, tangential_energy) = law(
            &mut stretch,
            c,
            -x[1],
            v[1],
            SVector::<f64, 1>::new(v[0]),
            dt,
        );
        self.stretch = stretch.map(|s| s[0]);
        Element {
            force: Vec2::new(tangential[0], normal),
            normal_energy,
            tangential_energy,
        }
    }

    /// The energy in the point's springs at `x`, J: normal, tangential.
    pub fn energy(&self, c: &Compliance, x: Vec2) -> (f64, f64) {
        let depth = (-x[1]).max(0.0);
        let stretch = if depth > 0.0 {
            self.stretch.unwrap_or(0.0)
        } else {
            0.0
        };
        (
            0.5 * c.stiffness * depth * depth,
            0.5 * c.stiffness * stretch * stretch,
        )
    }
}

/// One contact point on the ground plane (z = 0) in 3-D: the tangential spring's stretch in
/// x and y, if it touches.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point3 {
    stretch: Option<Vector2<f64>>,
}

/// The ground's force on one point in 3-D and the energy in its springs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Element3 {
    /// The force on the point, N, world.
    pub force: Vector3<f64>,
    /// Energy in the normal spring, J.
    pub normal_energy: f64,
    /// Energy in the tangential springs, J.
    pub tangential_energy: f64,
}

impl Point3 {
    /// The ground's force on the point at `x` whose material point moves at `v` (world, z
    /// up), for a step of `dt` s; updates the stretch with the travel since the last step.
    pub fn force(&mut self, c: &Compliance, x: Vector3<f64>, v: Vector3<f64>, dt: f64) -> Element3 {
        let (tangential, normal, normal_energy, tangential_energy) = law(
            &mut self.stretch,
            c,
            -x[2],
            v[2],
            Vector2::new(v[0], v[1]),
            dt,
        );
        Element3 {
            force: Vector3::new(tangential[0], tangential[1], normal),
            normal_energy,
            tangential_energy,
        }
    }

    /// The energy in the point's springs at `x`, J: normal, tangential.
    pub fn energy(&self, c: &Compliance, x: Vector3<f64>) -> (f64, f64) {
        let depth = (-x[2]).max(0.0);
        let stretch = if depth > 0.0 {
            self.stretch.map_or(0.0, |s| s.norm_squared())
        } else {
            0.0
        };
        (
            0.5 * c.stiffness * depth * depth,
            0.5 * c.stiffness * stretch,
        )
    }
}
