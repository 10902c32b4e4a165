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
//!   |F_t| ≤ μ F_n; past that the point slides, F_t = ∓μ F_n and s is reset so that the spring
//!   holds the friction force. A rolling round foot's material contact point does not travel,
//!   so rolling costs nothing.
//!
//! The forces are computed from the state before each physics step and applied during it. An
//! element's losses are what the ground's force did on the foot minus the change of its
//! springs' energy ([`Element`]): normal losses are the impacts and the pad's damping, the
//! tangential ones the slip, the damping and a spring left loaded at lift-off.
//!
//! Stability of this explicit coupling needs k dt² / m and c dt / m below 1 for the lightest
//! mass m behind a foot point (the hopper's shank turning about the knee: m/3 ≈ 16 g, where the
//! robot file's values give 0.31 and 0.63 at 2 kHz).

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

impl Point {
    /// The ground's force on the point at `x` whose material point moves at `v` (world), for a
    /// step of `dt` s; updates the stretch with the travel since the last step.
    pub fn force(&mut self, c: &Compliance, x: Vec2, v: Vec2, dt: f64) -> Element {
        let depth = -x[1];
        if depth <= 0.0 {
            self.stretch = None;
            return Element::default();
        }
        let normal = (c.stiffness * depth - c.damping * v[1]).max(0.0);
        // The travel with the velocity the last step ended at, as rapier moves the bodies.
        let stretch = self.stretch.map_or(0.0, |s| s + v[0] * dt);
        let mut tangential = -c.stiffness * stretch - c.damping * v[0];
        let limit = c.friction * normal;
        let stretch = if tangential.abs() > limit {
            tangential = tangential.clamp(-limit, limit);
            // Slide: the spring holds the friction force.
            -(tangential + c.damping * v[0]) / c.stiffness
        } else {
            stretch
        };
        self.stretch = Some(stretch);
        Element {
            force: Vec2::new(tangential, normal),
            normal_energy: 0.5 * c.stiffness * depth * depth,
            tangential_energy: 0.5 * c.stiffness * stretch * stretch,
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
