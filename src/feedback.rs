//! Force feedback laws (thesis 3.3.2 and 4.3) and the safety clamp.
//!
//! Each law turns robot and device signals into a force f_Ω in the device frame Ω
//! (x forward, y lateral, z up, N). The lateral axis Ω_y is held by a stiff virtual spring
//! (thesis 3.3.2, footnote 3), since the planar robots ignore it.
//!
//! Safety: every force leaving this module is finite and no longer than the device's rated
//! force. Non-finite inputs are refused with an error naming the signal. Finite inputs of any
//! size give a finite force: both laws are positively homogeneous of degree one in their
//! signals for a given pose (f(s·u) = s·f(u), s > 0), so they are evaluated on signals scaled
//! to at most 1 in magnitude and the result scaled back only as far as the rated force allows
//! ([`clamped_homogeneous`]). Nothing here allocates.

use nalgebra::Vector3;

use crate::kinematics::Side;
use crate::kinematics::{Mat2, TwoLink, Vec2};

/// A force in Ω (x, y, z), N.
pub type Force = Vector3<f64>;

/// Why no force could be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FeedbackError {
    /// A signal is NaN or infinite.
    #[error("{signal} is not finite")]
    NonFinite {
        /// The signal's name (`x_do`, `xd_do`, `q_u`, `tau_j`, `com_x`, `foot_x`, `f_z`).
        signal: &'static str,
    },
}

/// The stiff virtual spring and damper that lock the device's lateral axis Ω_y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralLock {
    /// Stiffness, N/m.
    pub stiffness: f64,
    /// Damping, N s/m.
    pub damping: f64,
}

impl LateralLock {
    /// f_y = −k y − d ẏ.
    pub fn force(&self, y: f64, yd: f64) -> f64 {
        -self.stiffness * y - self.damping * yd
    }
}

/// Damping of the inverse of J_Fᵀ near singular poses (damped least squares).
///
/// With σ_min the smallest singular value of J_F: above `sigma_min` the exact inverse is
/// used; below it the damping λ² = λ_max² (1 − (σ_min / threshold)²) fades in, so f_ext stays
/// bounded (|f_ext| ≤ |Q_u| / (2 λ_max) at a singular pose) and continuous in the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JacobianDamping {
    /// The σ_min threshold below which damping starts, m.
    pub sigma_min: f64,
    /// λ_max, the damping at a singular pose, m.
    pub lambda_max: f64,
}

impl JacobianDamping {
    /// Solves J_Fᵀ f = Q for f, damped near singular J_F: f = J (JᵀJ + λ² I)⁻¹ Q.
    pub fn solve_transpose(&self, j: &Mat2, q: Vec2) -> Vec2 {
        let det = j.determinant();
        let frob2 = j.norm_squared();
        // Singular values of a 2×2 matrix in closed form: σ_max² = (‖J‖² + √(‖J‖⁴ − 4 det²)) / 2.
        let sigma_max = ((frob2 + (frob2 * frob2 - 4.0 * det * det).max(0.0).sqrt()) / 2.0).sqrt();
        let sigma_min = if sigma_max > 0.0 {
            det.abs() / sigma_max
        } else {
            0.0
        };
        let lambda2 = if sigma_min >= self.sigma_min {
            0.0
        } else {
            let ratio = sigma_min / self.sigma_min;
            self.lambda_max * self.lambda_max * (1.0 - ratio * ratio)
        };
        let jtj = j.transpose() * j + Mat2::identity() * lambda2;
        // jtj is symmetric positive definite here: λ² > 0 or σ_min ≥ threshold > 0.
        let inv_det = 1.0 / jtj.determinant();
        let inv = Mat2::new(jtj[(1, 1)], -jtj[(0, 1)], -jtj[(1, 0)], jtj[(0, 0)]) * inv_det;
        j * (inv * q)
    }
}

/// The device's force limit: the rated force of its description file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceLimit {
    /// Rated force, N (> 0).
    pub rated: f64,
}

impl ForceLimit {
    /// Clamps a force to the rated force, keeping its direction; a non-finite force becomes
    /// zero (the safe output when a caller hands on something broken).
    pub fn clamp(&self, f: Force) -> Force {
        if !f.iter().all(|v| v.is_finite()) {
            return Force::zeros();
        }
        let scale = f.amax().max(1.0);
        self.clamp_scaled(f / scale, scale)
    }

    /// Clamps the force `unit · scale` (scale ≥ 1) without forming it first, so that a huge
    /// finite force cannot overflow on the way to its norm.
    fn clamp_scaled(&self, unit: Force, scale: f64) -> Force {
        // ‖unit‖ by way of its largest component: squaring tiny components would underflow.
        let largest = unit.amax();
        if largest == 0.0 {
            return Force::zeros();
        }
        let norm = largest * (unit / largest).norm();
        if norm <= self.rated / scale {
            unit * scale
        } else {
            unit * (self.rated / norm)
        }
    }
}

/// Evaluates a law that is positively homogeneous of degree one in `signals` and clamps the
/// result to `limit` without overflow, whatever the magnitude of the (finite) signals.
pub fn clamped_homogeneous<const N: usize>(
    signals: [f64; N],
    limit: ForceLimit,
    law: impl Fn(&[f64; N]) -> Force,
) -> Force {
    let scale = signals.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
    limit.clamp_scaled(law(&signals.map(|v| v / scale)), scale)
}

fn require_finite(signal: &'static str, values: &[f64]) -> Result<(), FeedbackError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(FeedbackError::NonFinite { signal })
    }
}

/// The device's pose as the feedback laws see it: position x_do and velocity ẋ_do in Ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceMotion {
    /// x_do, m.
    pub position: Vector3<f64>,
    /// ẋ_do, m/s.
    pub velocity: Vector3<f64>,
}

/// The hopper's feedback law, eq. 3.5 and 3.6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopperFeedback {
    /// K_F, the gain on the estimated foot force (x, z), N/N.
    pub k_f: Vec2,
    /// K_P, the spring pulling the device to its zero (x, z), N/m.
    pub k_p: Vec2,
    /// K_D, the damper on the device's velocity (x, z), N s/m.
    pub k_d: Vec2,
    /// The Ω_y lock.
    pub lateral: LateralLock,
    /// Damping of (J_Fᵀ)⁻¹ near singular poses.
    pub damping: JacobianDamping,
}

/// The robot signals the hopper's law reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HopperSignals {
    /// q_u, link positions in coupled coordinates, rad.
    pub q_u: Vec2,
    /// τ_j = K (q_a − q_u), spring torques in coupled coordinates, N m.
    pub tau_j: Vec2,
}

impl HopperFeedback {
    /// Eq. 3.5 with Q_u ≈ −τ_j: the external force on the foot, f_ext = (J_Fᵀ)⁻¹ (−τ_j), in B
    /// (x, z), N; damped near singular poses.
    pub fn foot_force(&self, leg: &TwoLink, q_u: Vec2, tau_j: Vec2) -> Vec2 {
        self.damping.solve_transpose(&leg.jacobian(q_u), -tau_j)
    }

    /// Eq. 3.6: f_Ω = K_F f_ext − K_P x_do − K_D ẋ_do, plus the Ω_y lock, clamped to `limit`.
    pub fn force(
        &self,
        leg: &TwoLink,
        robot: &HopperSignals,
        device: &DeviceMotion,
        limit: ForceLimit,
    ) -> Result<Force, FeedbackError> {
        require_finite("q_u", robot.q_u.as_slice())?;
        require_finite("tau_j", robot.tau_j.as_slice())?;
        require_finite("x_do", device.position.as_slice())?;
        require_finite("xd_do", device.velocity.as_slice())?;
        let j = leg.jacobian(robot.q_u);
        let (p, v) = (device.position, device.velocity);
        let signals = [
            robot.tau_j[0],
            robot.tau_j[1],
            p[0],
            p[1],
            p[2],
            v[0],
            v[1],
            v[2],
        ];
        Ok(clamped_homogeneous(signals, limit, |u| {
            let f_ext = self.damping.solve_transpose(&j, -Vec2::new(u[0], u[1]));
            Force::new(
                self.k_f[0] * f_ext[0] - self.k_p[0] * u[2] - self.k_d[0] * u[5],
                self.lateral.force(u[3], u[6]),
                self.k_f[1] * f_ext[1] - self.k_p[1] * u[4] - self.k_d[1] * u[7],
            )
        }))
    }
}

/// The biped's feedback law, eq. 4.7–4.9, one device per foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BipedFeedback {
    /// K_F: the gain on s (N/m) and on the foot's vertical ground reaction (N/N).
    pub k_f: Vec2,
    /// K_D, the damper on the device's velocity (x, z), N s/m.
    pub k_d: Vec2,
    /// The Ω_y lock.
    pub lateral: LateralLock,
}

/// The robot signals the biped's law reads, all in the base frame B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BipedSignals {
    /// C_x, the CoM's x in B, m.
    pub com_x: f64,
    /// x of each foot (the ankle joint, thesis 4.1) in B, m, indexed by [`Side`].
    pub foot_x: [f64; 2],
    /// f_ext,z of each foot, the vertical ground reaction, N, indexed by [`Side`].
    pub f_z: [f64; 2],
}

/// Eq. 4.7: s = C_x − max(x_f,left,x, x_f,right,x), the CoM's lead over the forward foot.
pub fn support_distance(com_x: f64, foot_x: [f64; 2]) -> f64 {
    com_x - foot_x[0].max(foot_x[1])
}

impl BipedFeedback {
    /// Eq. 4.8 (left) or 4.9 (right): f_Ω = K_F (s, f_ext,z) − K_D ẋ_do, plus the Ω_y lock,
    /// clamped to `limit`.
    pub fn force(
        &self,
        side: Side,
        robot: &BipedSignals,
        device: &DeviceMotion,
        limit: ForceLimit,
    ) -> Result<Force, FeedbackError> {
        require_finite("com_x", &[robot.com_x])?;
        require_finite("foot_x", &robot.foot_x)?;
        require_finite("f_z", &robot.f_z)?;
        require_finite("x_do", device.position.as_slice())?;
        require_finite("xd_do", device.velocity.as_slice())?;
        let (p, v) = (device.position, device.velocity);
        let signals = [
            robot.com_x,
            robot.foot_x[0],
            robot.foot_x[1],
            robot.f_z[side.index()],
            p[1],
            v[0],
            v[1],
            v[2],
        ];
        Ok(clamped_homogeneous(signals, limit, |u| {
            let s = support_distance(u[0], [u[1], u[2]]);
            Force::new(
                self.k_f[0] * s - self.k_d[0] * u[5],
                self.lateral.force(u[4], u[6]),
                self.k_f[1] * u[3] - self.k_d[1] * u[7],
            )
        }))
    }
}

/// The quadruped's feedback law: eq. 4.7–4.9 for four legs driven in pairs (one device per
/// pair). Along x the CoM's lead over the support polygon's front edge, s (eq. 4.7's, shared by
/// both devices); along y the CoM's lateral offset from the middle of the support polygon,
/// s_y (how much of the lateral margin it uses; zero standing square); along z the vertical
/// ground force on the device's pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrupedFeedback {
    /// K_F: the gains on s (N/m), s_y (N/m) and the pair's vertical ground force (N/N).
    pub k_f: Vector3<f64>,
    /// K_D, the damper on the device's velocity (x, y, z), N s/m.
    pub k_d: Vector3<f64>,
}

/// The robot signals the quadruped's law reads, in the trunk frame's ground plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QuadrupedSignals {
    /// s = C_x − x_front, m: the CoM's lead over the front edge of the support polygon at the
    /// CoM's y (negative while the CoM is behind it).
    pub s: f64,
    /// s_y = C_y − y_mid, m: the CoM's offset from the middle of the support polygon's chord
    /// along y through it (for a support line, the line's y there).
    pub s_y: f64,
    /// The vertical ground force on each device's pair, N.
    pub f_z: [f64; 2],
}

impl QuadrupedFeedback {
    /// Eq. 4.8/4.9 for pair `pair`: f_Ω = K_F (s, s_y, f_z,pair) − K_D ẋ_do, clamped to
    /// `limit`.
    pub fn force(
        &self,
        pair: usize,
        robot: &QuadrupedSignals,
        device: &DeviceMotion,
        limit: ForceLimit,
    ) -> Result<Force, FeedbackError> {
        require_finite("s", &[robot.s])?;
        require_finite("s_y", &[robot.s_y])?;
        require_finite("f_z", &robot.f_z)?;
        require_finite("xd_do", device.velocity.as_slice())?;
        let v = device.velocity;
        let f_z = robot.f_z[pair.min(1)];
        let signals = [robot.s, robot.s_y, f_z, v[0], v[1], v[2]];
        Ok(clamped_homogeneous(signals, limit, |u| {
            Force::new(u[0], u[1], u[2]).component_mul(&self.k_f)
                - Force::new(u[3], u[4], u[5]).component_mul(&self.k_d)
        }))
    }
}

/// The one-device drive's law (`crate::mapping::steer`): the handle pushed along the stability
/// margin's gradient as the margin falls below a reference (the robot leaning towards an edge
/// of its support pushes the handle the way that moves it back), a centring spring and a
/// damper. Zero with the robot standing square (its margin above the reference) and the
/// handle at rest at its zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarginFeedback {
    /// The margin below which the handle is pushed, m.
    pub margin_ref_m: f64,
    /// K_m, N per metre of margin lost below the reference.
    pub k_m: f64,
    /// K_P, the centring spring (x, y, z), N/m.
    pub k_p: Vector3<f64>,
    /// K_D, the damper (x, y, z), N s/m.
    pub k_d: Vector3<f64>,
}

/// What the margin law reads.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MarginSignals {
    /// The ZMP's stability margin, m (NaN without support: no push).
    pub margin: f64,
    /// The margin's gradient, a unit vector in the trunk's heading frame (x forward, y left);
    /// zero where no direction gains.
    pub gradient: [f64; 2],
}

impl MarginFeedback {
    /// The margin's push alone, N (x, y in Ω): K_m (m_ref − m)⁺ along the gradient, at most
    /// `limit`'s rated force.
    pub fn push(&self, robot: &MarginSignals, limit: ForceLimit) -> [f64; 2] {
        if !robot.margin.is_finite() {
            return [0.0; 2];
        }
        let magnitude = (self.k_m * (self.margin_ref_m - robot.margin).max(0.0)).min(limit.rated);
        robot.gradient.map(|g| magnitude * g)
    }

    /// f_Ω = push − K_P x_do − K_D ẋ_do, clamped to `limit`.
    pub fn force(
        &self,
        robot: &MarginSignals,
        device: &DeviceMotion,
        limit: ForceLimit,
    ) -> Result<Force, FeedbackError> {
        require_finite("gradient", &robot.gradient)?;
        require_finite("x_do", device.position.as_slice())?;
        require_finite("xd_do", device.velocity.as_slice())?;
        let (p, v) = (device.position, device.velocity);
        let spring = clamped_homogeneous([p[0], p[1], p[2], v[0], v[1], v[2]], limit, |u| {
            -Force::new(u[0], u[1], u[2]).component_mul(&self.k_p)
                - Force::new(u[3], u[4], u[5]).component_mul(&self.k_d)
        });
        let [x, y] = self.push(robot, limit);
        Ok(limit.clamp(spring + Force::new(x, y, 0.0)))
    }
}
