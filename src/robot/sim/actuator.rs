//! The motor side of a series elastic actuator, integrated by telerun (rapier only sees the
//! spring torque acting on the links).
//!
//! Eq. 2.3/2.4 per joint: b q̈_a + τ_j = u + Q_a, τ_j = K (q_a − q_u) + D (q̇_a − q̇_u), with
//! Q_a the motor friction (smoothed Coulomb plus viscous), u the motor torque, limited to
//! ±u_max, and D the spring's own (structural) damping, which the thesis's eq. 2.4 leaves out
//! and real carbon or steel springs have.

/// The state of one motor: position q_a (rad) and velocity q̇_a (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motor {
    /// q_a, rad.
    pub q: f64,
    /// q̇_a, rad/s.
    pub qd: f64,
}

/// The parameters of one motor and its spring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorParams {
    /// b (or B_ii), motor inertia, kg m².
    pub inertia: f64,
    /// K_ii, spring stiffness, N m/rad.
    pub stiffness: f64,
    /// D_ii, the spring's structural damping, N m s/rad.
    pub damping: f64,
    /// Coulomb friction, N m.
    pub coulomb: f64,
    /// Speed over which the Coulomb term is smoothed (tanh), rad/s.
    pub smoothing: f64,
    /// Viscous friction, N m s/rad.
    pub viscous: f64,
    /// u_max, the torque limit, N m.
    pub torque_limit: f64,
}

impl MotorParams {
    /// Motors without friction, one per joint (the biped's and the quadruped's: their files
    /// give none): inertia, spring stiffness and damping, torque limit per joint.
    pub fn frictionless<const N: usize>(
        inertia: &[f64; N],
        stiffness: &[f64; N],
        damping: &[f64; N],
        torque_limit: &[f64; N],
    ) -> [Self; N] {
        std::array::from_fn(|j| Self {
            inertia: inertia[j],
            stiffness: stiffness[j],
            damping: damping[j],
            coulomb: 0.0,
            smoothing: 1.0,
            viscous: 0.0,
            torque_limit: torque_limit[j],
        })
    }

    /// τ_j = K (q_a − q_u) + D (q̇_a − q̇_u): eq. 2.4 with the spring's damping.
    pub fn spring_torque(&self, motor: &Motor, q_u: f64, qd_u: f64) -> f64 {
        self.stiffness * (motor.q - q_u) + self.damping * (motor.qd - qd_u)
    }

    /// Q_a: the friction torque on the motor, opposing its motion, N m.
    pub fn friction(&self, qd: f64) -> f64 {
        -(self.coulomb * (qd / self.smoothing).tanh() + self.viscous * qd)
    }

    /// Eq. 2.3 over `h` seconds by semi-implicit Euler, with the motor torque `u` (clamped to
    /// the torque limit) and the link at `q_u` moving at `qd_u`. Returns the spring torque at
    /// the start of the step, the one the links feel over it, and the step's energy flows.
    ///
    /// The flows are the torques times the step's mean motor speed (q̇_a + q̇_a') / 2: with
    /// that speed, motor work − spring input − friction equals the change of ½ b q̇_a² to
    /// rounding, so the motor side of the ledger closes exactly whatever the step.
    pub fn advance(&self, motor: &mut Motor, u: f64, q_u: f64, qd_u: f64, h: f64) -> Step {
        let tau_j = self.spring_torque(motor, q_u, qd_u);
        let u = u.clamp(-self.torque_limit, self.torque_limit);
        let friction = self.friction(motor.qd);
        let qd_before = motor.qd;
        motor.qd += h * (u - tau_j + friction) / self.inertia;
        motor.q += h * motor.qd;
        let travel = h * (qd_before + motor.qd) / 2.0;
        let damping = self.damping * (qd_before - qd_u);
        Step {
            tau_j,
            motor_work: u * travel,
            spring_input: tau_j * travel,
            friction: -friction * travel,
            damping: damping * (travel - h * qd_u),
        }
    }

    /// ½ K (q_a − q_u)²: the spring's elastic energy, J.
    pub fn elastic_energy(&self, motor: &Motor, q_u: f64) -> f64 {
        0.5 * self.stiffness * (motor.q - q_u).powi(2)
    }

    /// ½ b q̇_a²: the motor's kinetic energy, J.
    pub fn kinetic_energy(&self, motor: &Motor) -> f64 {
        0.5 * self.inertia * motor.qd.powi(2)
    }
}

/// One motor step: the spring torque the links feel and the step's energy flows, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    /// τ_j at the start of the step, N m.
    pub tau_j: f64,
    /// u times the motor's travel.
    pub motor_work: f64,
    /// τ_j times the motor's travel (eq. 3.11's integrand).
    pub spring_input: f64,
    /// The friction's loss, ≥ 0.
    pub friction: f64,
    /// The spring damper's loss, D (q̇_a − q̇_u) times the relative travel.
    pub damping: f64,
}

/// The motors' internal position controller (the hopper's, thesis 3.3.1): a PD law run at
/// the motor controller's rate, u = k_p (q_d − q_a) − k_d q̇_a.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionServo {
    /// k_p, N m/rad.
    pub kp: f64,
    /// k_d, N m s/rad.
    pub kd: f64,
}

impl PositionServo {
    /// The commanded motor torque for target `q_d`.
    pub fn torque(&self, motor: &Motor, q_d: f64) -> f64 {
        self.kp * (q_d - motor.q) - self.kd * motor.qd
    }
}
