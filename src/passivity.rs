//! Force feedback that stays passive under delay: the time-domain passivity approach (Ryu,
//! Kwon & Hannaford, "Stable teleoperation with time-domain passivity control", 2004) in the
//! network representation of Artigas, Ryu, Preusche & Hirzinger ("Network representation and
//! passivity of delayed teleoperation systems", 2011), the scheme DLR used for its ISS
//! force-feedback experiments.
//!
//! The communication channel between the operator's device and the loop is a two-port. Each
//! of its ports keeps the energy that entered the channel there (`E_in`) and the energy that
//! left it there (`E_out`), from the power of the force and the velocity crossing it:
//!
//! ```text
//!            operator port                                     robot port
//! operator ── v, F ──►│ ───── pose, E_in(op) ────── delay ────►│── x_r ──► loop, robot
//!          ◄── F' ────│ ◄──── force, E_in(robot) ── delay ─────│◄── F ───
//!     p_op = −F'·v  (into the channel)                  p_r = F·v_r  (into the channel)
//! ```
//!
//! The channel is split into two one-ports, one per direction. The energy it can hand out at
//! one port is what entered at the other, as far as that port has heard (the other side's
//! `E_in` travels with every message, so it arrives delayed):
//!
//! - operator port (observer of the robot-to-operator flow): `W = E_in(robot)(t − T) − E_out(op)(t)`;
//! - robot port (observer of the operator-to-robot flow): `W = E_in(op)(t − T) − E_out(robot)(t)`.
//!
//! Wherever a step would take `W` below zero, that port's passivity controller dissipates
//! exactly the excess: at the operator port (impedance type: velocity in, force out) it
//! subtracts a damping force `α v` from the force rendered; at the robot port (admittance type:
//! force in, motion out) it adds `β F` to the motion handed to the loop, which leaves the
//! commanded position offset from the device's by a drift that is paid back whenever the
//! observer has energy to spare. Neither port can therefore hand out more energy than the
//! other put in, whatever the delay, jitter or loss: the channel stays passive, and a stable
//! operator and a passive robot side make a stable system.
//!
//! What it costs is transparency: while the controller acts, the operator feels damping
//! that the robot does not have (operator port), or the foot lags the handle (robot port).
//! The less the delay, the less there is to correct (the ports pair force and motion a tick
//! apart, so even without delay the controllers may act a little).
//!
//! Forces and velocities are the device's (frame Ω, N and m/s); the power is frame-invariant.
//! Each step pairs the force held over the step with the velocity of the step.

use nalgebra::Vector3;
use serde::Serialize;

use crate::feedback::ForceLimit;

/// Smaller velocities or forces than these leave the controller nothing to act through.
const TINY: f64 = 1e-9;

/// A remote `E_in` as booked: a non-finite one (a corrupt or hostile sample) counts as none.
fn energy_or_none(e_in: f64) -> f64 {
    if e_in.is_finite() {
        e_in
    } else {
        0.0
    }
}

/// The energy bookkeeping of one port, J.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Energies {
    /// Energy that entered the channel at this port.
    pub e_in: f64,
    /// Energy that left the channel at this port (after the controller).
    pub e_out: f64,
    /// Energy the controller dissipated.
    pub dissipated: f64,
    /// The observer after the latest step: what this port may still hand out, J (negative:
    /// the channel has generated energy here).
    pub observed: f64,
    /// The lowest the observer went before the controller acted (≤ 0 when it had to act).
    pub observed_min: f64,
}

impl Energies {
    /// Books power `p` (into the channel, W) over `dt` s.
    fn book(&mut self, p: f64, dt: f64) {
        if p >= 0.0 {
            self.e_in += p * dt;
        } else {
            self.e_out -= p * dt;
        }
    }
}

/// The operator's end of the channel: renders the force that arrives, passively.
#[derive(Debug, Clone, Default)]
pub struct OperatorPort {
    /// Whether the controller acts (the observer always runs).
    pub control: bool,
    energies: Energies,
}

impl OperatorPort {
    /// A port whose controller acts if `control`.
    pub fn new(control: bool) -> Self {
        Self {
            control,
            energies: Energies::default(),
        }
    }

    /// The force to render for `dt` s while the handle moves at `v`, given the force `f` that
    /// arrived and the robot port's `E_in` that came with it (J).
    ///
    /// Observer `W = E_in(robot) − E_out(op) − max(f·v, 0)·dt`; if `W < 0` and the controller
    /// acts, the force becomes `f − α v` with `α = −W / (|v|² dt)` (at most what cancels the
    /// step's own output), which hands out exactly what is left. The result is clamped to
    /// `limit` before it is booked: scaling a force down never hands out more, and the input
    /// booked is the input rendered.
    pub fn render(
        &mut self,
        f: Vector3<f64>,
        v: Vector3<f64>,
        remote_e_in: f64,
        dt: f64,
        limit: &ForceLimit,
    ) -> Vector3<f64> {
        // Nothing finite to act through: render nothing (the device's own guard sees it).
        if !(f.iter().chain(v.iter()).all(|x| x.is_finite()) && dt.is_finite()) {
            return Vector3::zeros();
        }
        let remote_e_in = energy_or_none(remote_e_in);
        let out = f.dot(&v).max(0.0) * dt;
        let w = remote_e_in - self.energies.e_out - out;
        self.energies.observed_min = self.energies.observed_min.min(w);
        let v2 = v.norm_squared();
        let controlled = if self.control && w < 0.0 && v2 > TINY && dt > 0.0 {
            // At most what cancels this step's own output (see `RobotPort::position`).
            let held = (-w).min(out);
            let alpha = held / (v2 * dt);
            self.energies.dissipated += held;
            f - v * alpha
        } else {
            f
        };
        let rendered = limit.clamp(controlled);
        self.energies.book(-rendered.dot(&v), dt);
        self.energies.observed = remote_e_in - self.energies.e_out;
        rendered
    }

    /// The energy that entered the channel here: what the robot port may hand out.
    pub fn e_in(&self) -> f64 {
        self.energies.e_in
    }

    /// The bookkeeping so far.
    pub fn energies(&self) -> Energies {
        self.energies
    }
}

/// The robot's end of the channel: hands the device's motion to the loop, passively.
#[derive(Debug, Clone, Default)]
pub struct RobotPort {
    /// Whether the controller acts (the observer always runs).
    pub control: bool,
    energies: Energies,
    /// The force the loop computed last, held over the next step, N.
    force: Vector3<f64>,
    /// The position handed out last, m (`None` before the first).
    handed: Option<Vector3<f64>>,
    /// Handed-out position minus the device's, m: what the controller has held back.
    drift: Vector3<f64>,
}

/// How fast the robot port pays back its drift when it has energy to, m/s.
pub const DRIFT_RETURN_M_PER_S: f64 = 0.05;

impl RobotPort {
    /// A port whose controller acts if `control`.
    pub fn new(control: bool) -> Self {
        Self {
            control,
            ..Self::default()
        }
    }

    /// The position to hand to the loop for the device's position `x` (m), given the
    /// operator port's `E_in` that came with it (J), over a step of `dt` s.
    ///
    /// The motion `x_r − x_r(prev)` against the held force `F` puts `F·Δx_r` into the channel
    /// (negative: out of it). Observer `W = E_in(op) − E_out(robot) + min(F·Δx_r, 0)`; if
    /// `W < 0` and the controller acts, the step gets `β F` added with `β = −W / |F|²` (at
    /// most what cancels the step's own output), which hands out exactly what is left.
    /// Otherwise a drift is paid back by up to [`DRIFT_RETURN_M_PER_S`]·dt, as far as `W`
    /// allows.
    pub fn position(&mut self, x: Vector3<f64>, remote_e_in: f64, dt: f64) -> Vector3<f64> {
        // A non-finite pose is the guard's to reject; a non-finite energy counts as none.
        if !x.iter().all(|v| v.is_finite()) {
            return x;
        }
        let remote_e_in = energy_or_none(remote_e_in);
        let Some(previous) = self.handed else {
            self.handed = Some(x);
            return x;
        };
        let f = self.force;
        let available = remote_e_in - self.energies.e_out;
        let mut step = x + self.drift - previous;
        let out = -f.dot(&step).min(0.0);
        let w = available - out;
        self.energies.observed_min = self.energies.observed_min.min(w);
        let f2 = f.norm_squared();
        if self.control && w < 0.0 && f2 > TINY {
            // Hold back at most this step's own output: if the other side's E_in restarted
            // (a relay restarted), `available` is below zero and holding still is enough.
            let held = (-w).min(out);
            let beta = held / f2;
            step += f * beta;
            self.drift += f * beta;
            self.energies.dissipated += held;
        } else if self.control && w >= 0.0 && self.drift.norm() > TINY {
            // Pay back towards the device as far as the spare energy allows (free when no
            // force acts).
            let back = -self.drift.normalize() * self.drift.norm().min(DRIFT_RETURN_M_PER_S * dt);
            let cost = -f.dot(&back).min(0.0);
            let share = if cost > TINY {
                (w / cost).min(1.0)
            } else {
                1.0
            };
            step += back * share;
            self.drift += back * share;
        }
        self.energies.book(f.dot(&step), 1.0);
        self.energies.observed = remote_e_in - self.energies.e_out;
        let handed = previous + step;
        self.handed = Some(handed);
        handed
    }

    /// Takes the force the loop computed for this step (held over the next one).
    pub fn force(&mut self, f: Vector3<f64>) {
        self.force = f;
    }

    /// The energy that entered the channel here: what the operator port may hand out.
    pub fn e_in(&self) -> f64 {
        self.energies.e_in
    }

    /// The bookkeeping so far.
    pub fn energies(&self) -> Energies {
        self.energies
    }

    /// Handed-out position minus the device's, m.
    pub fn drift(&self) -> Vector3<f64> {
        self.drift
    }
}
