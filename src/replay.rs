//! Replaying a trajectory on a robot and measuring the gait like the thesis (3.4.2, DESIGN §6):
//! n0 periods of transient, then n periods measured.
//!
//! - distance d and time → mean velocity v;
//! - mechanical motor energy, eq. 3.11: E = ∫ Σ_j τ_j q̇_a,j dt (signed: energy the springs
//!   return counts against the energy put in);
//! - cost of transport, eq. 2.1: CoT = E / (m g d), m the robot's mass;
//! - eq. 3.10: CoT_v0 = CoT · k⁻¹ · max(k, ((v − v0) / (2 v0))²), k = 0.01, where a negative
//!   CoT (hopping backwards, harmful to the springs) is first punished by the factor −10;
//! - mean foot clearance: the highest foot clearance of each flight phase, averaged; hops: the
//!   flight phases counted, those of at least [`MIN_FLIGHT_S`] (shorter ones are the foot
//!   chattering on touchdown, not hops).

use serde::Serialize;

use crate::fit::trajectory::{Theta, Trajectory};
use crate::robot::sim::world::GRAVITY;
use crate::robot::{Robot, RobotCommand, RobotError, RobotState};

/// The saturation k of eq. 3.10.
pub const K: f64 = 0.01;

/// The shortest flight phase counted as a hop, s.
pub const MIN_FLIGHT_S: f64 = 0.02;

/// What an episode measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Distance travelled in the measured periods, m.
    pub distance_m: f64,
    /// Their duration, s.
    pub time_s: f64,
    /// Mean forward velocity, m/s.
    pub v_m_s: f64,
    /// Mechanical motor energy, J (eq. 3.11).
    pub energy_j: f64,
    /// Cost of transport (eq. 2.1).
    pub cot: f64,
    /// Eq. 3.10 with the v0 given.
    pub cot_v0: f64,
    /// v0, m/s.
    pub v0_m_s: f64,
    /// Mean of each flight phase's highest foot clearance, m.
    pub clearance_m: f64,
    /// Flight phases.
    pub hops: u32,
}

/// Eq. 2.1: CoT = E / (m g d).
pub fn cost_of_transport(energy_j: f64, mass_kg: f64, distance_m: f64) -> f64 {
    energy_j / (mass_kg * GRAVITY * distance_m)
}

/// Eq. 3.11 over sampled signals: E = Σ_k Σ_j τ_j q̇_a,j Δt, with Δt the sample spacing.
pub fn motor_energy(t: &[f64], tau: [&[f64]; 2], qd_a: [&[f64]; 2]) -> f64 {
    (1..t.len())
        .map(|k| (0..2).map(|j| tau[j][k] * qd_a[j][k]).sum::<f64>() * (t[k] - t[k - 1]))
        .sum()
}

/// Eq. 3.10 (with the −10 rule for negative CoT).
pub fn cot_v0(cot: f64, v: f64, v0: f64) -> f64 {
    let cot = if cot < 0.0 { -10.0 * cot } else { cot };
    let deviation = ((v - v0) / (2.0 * v0)).powi(2);
    cot / K * deviation.max(K)
}

/// How an episode is run and scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Episode {
    /// n0: periods of transient, not measured (thesis: 5).
    pub transient: u32,
    /// n: periods measured (thesis: 20).
    pub periods: u32,
    /// The robot's mass for the CoT, kg.
    pub mass_kg: f64,
    /// v0 of eq. 3.10, m/s.
    pub v0: f64,
}

impl Episode {
    /// Plays `trajectory` at `theta` on `robot` as motor targets (both joints) for the
    /// transient periods, then measures the others; `observe` sees every tick (time, targets,
    /// state).
    pub fn run(
        &self,
        robot: &mut dyn Robot,
        trajectory: &Trajectory,
        theta: &Theta,
        observe: impl FnMut(f64, &[f64; 2], &RobotState),
    ) -> Result<Metrics, RobotError> {
        episode(robot, trajectory, theta, self, observe)
    }
}

fn episode(
    robot: &mut dyn Robot,
    trajectory: &Trajectory,
    theta: &Theta,
    e: &Episode,
    mut observe: impl FnMut(f64, &[f64; 2], &RobotState),
) -> Result<Metrics, RobotError> {
    let (transient, periods, mass_kg, v0) = (e.transient, e.periods, e.mass_kg, e.v0);
    let period = 2.0 * std::f64::consts::PI / theta.omega;
    let dt = robot.period();
    let start = transient as f64 * period;
    let end = (transient + periods) as f64 * period;
    let ticks = (end / dt).ceil() as u64;
    let (mut x0, mut energy, mut t_start) = (None, 0.0, 0.0);
    let (mut hops, mut flight_peak, mut clearance_sum) = (0u32, 0.0_f64, 0.0);
    let mut flight_since: Option<f64> = None;
    let mut last = *robot.state();
    for i in 0..ticks {
        let t = i as f64 * dt;
        let q = trajectory.eval(t, theta);
        robot.command(&RobotCommand::targets(&q));
        let s = *robot.step()?;
        observe(t, &q, &s);
        if t >= start {
            if x0.is_none() {
                x0 = Some(s.base.position[0]);
                t_start = t;
            }
            energy += (0..2).map(|j| s.tau_j[j] * s.qd_a[j]).sum::<f64>() * dt;
            match (s.foot[0].contact, flight_since) {
                (false, None) => {
                    flight_since = Some(t);
                    flight_peak = s.foot[0].clearance;
                }
                (false, Some(_)) => flight_peak = flight_peak.max(s.foot[0].clearance),
                (true, Some(took_off)) => {
                    if t - took_off >= MIN_FLIGHT_S {
                        hops += 1;
                        clearance_sum += flight_peak;
                    }
                    flight_since = None;
                }
                (true, None) => {}
            }
        }
        last = s;
    }
    let distance = last.base.position[0] - x0.unwrap_or(last.base.position[0]);
    let time = last.t - t_start;
    let v = if time > 0.0 { distance / time } else { 0.0 };
    let cot = cost_of_transport(energy, mass_kg, distance);
    Ok(Metrics {
        distance_m: distance,
        time_s: time,
        v_m_s: v,
        energy_j: energy,
        cot,
        cot_v0: cot_v0(cot, v, v0),
        v0_m_s: v0,
        clearance_m: if hops > 0 {
            clearance_sum / hops as f64
        } else {
            0.0
        },
        hops,
    })
}
