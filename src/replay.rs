//! Replaying a trajectory on a robot and measuring the gait like the thesis (3.4.2): n0
//! periods of transient, then n periods measured.
//!
//! - distance d and time → mean velocity v;
//! - mechanical motor energy, eq. 3.11: E = ∫ Σ_j τ_j q̇_a,j dt (signed: energy the springs
//!   return counts against the energy put in), as the robot integrates it at its motor rate
//!   ([`RobotState::energy`]);
//! - cost of transport, eq. 2.1: CoT = E / (m g d), m the robot's mass;
//! - eq. 3.10: CoT_v0 = CoT · k⁻¹ · max(k, ((v − v0) / (2 v0))²), k = 0.01, where a negative
//!   CoT (hopping backwards, harmful to the springs) is first punished by the factor −10;
//! - mean foot clearance: the highest foot clearance of each flight phase, averaged; hops: the
//!   flight phases counted, those of at least [`MIN_FLIGHT_S`] (shorter ones are the foot
//!   chattering on touchdown, not hops);
//! - for a simulated robot, the energy ledger over the measured periods ([`Ledger`]).
//!
//! Every episode first holds the trajectory's first targets for [`HOLD_S`]. Time, distance and
//! energy all come from the robot's own state, so an episode on a robot that has run before
//! (an external robot between trials) measures the same as one on a fresh robot. The
//! trajectory is played on the episode's time axis, from 0 (or a phase).

use serde::Serialize;

use crate::fit::trajectory::{Theta, Trajectory};
use crate::robot::sim::world::GRAVITY;
use crate::robot::{Ledger, Robot, RobotCommand, RobotError, RobotState};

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
    /// Where the energy went over the measured periods (simulated robots), J.
    pub ledger: Option<Balance>,
}

/// An episode's energy ledger and what it leaves unexplained, J.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Balance {
    /// The flows, the stored parts as their changes.
    #[serde(flatten)]
    pub ledger: Ledger,
    /// motor work − Δstored − losses ([`Ledger::residual`]).
    pub residual: f64,
}

/// Eq. 2.1: CoT = E / (m g d).
pub fn cost_of_transport(energy_j: f64, mass_kg: f64, distance_m: f64) -> f64 {
    energy_j / (mass_kg * GRAVITY * distance_m)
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
    /// Where in its period the trajectory starts, as a fraction of the period in [0, 1).
    pub phase: f64,
    /// Seconds held at the trajectory's first targets before the transient ([`HOLD_S`]).
    pub hold_s: f64,
}

/// How long an episode first holds the trajectory's first targets, s. A robot that has just
/// run (an external robot after the previous episode) comes to rest, and a fresh one settles
/// onto its springs at that pose, so every episode starts alike; without it a gait with two
/// stable speeds can reach either (the thesis's own gait in this simulation: 0.24 m/s from
/// the nominal standing pose, 0.61 m/s from the held first targets).
pub const HOLD_S: f64 = 2.0;

impl Episode {
    /// The thesis's episode (3.4.2): 5 transient periods, 20 measured, from the trajectory's
    /// start after the hold.
    pub fn thesis(mass_kg: f64, v0: f64) -> Self {
        Self {
            transient: 5,
            periods: 20,
            mass_kg,
            v0,
            phase: 0.0,
            hold_s: HOLD_S,
        }
    }

    /// Plays `trajectory` at `theta` on `robot` as motor targets (both joints) for the
    /// transient periods, then measures the others; `observe` sees every tick (episode time,
    /// targets, state).
    pub fn run(
        &self,
        robot: &mut dyn Robot,
        trajectory: &Trajectory,
        theta: &Theta,
        mut observe: impl FnMut(f64, &[f64; 2], &RobotState),
    ) -> Result<Metrics, RobotError> {
        let period = 2.0 * std::f64::consts::PI / theta.omega;
        let offset = self.phase * period;
        let start = f64::from(self.transient) * period;
        let end = f64::from(self.transient + self.periods) * period;
        let ticks = (end / robot.period()).ceil() as u64;
        let first_targets = RobotCommand::targets(&trajectory.eval(offset, theta));
        for _ in 0..(self.hold_s / robot.period()).round() as u64 {
            robot.command(&first_targets);
            robot.step()?;
        }
        // The robot's clock: the episode's time is its time since the episode began.
        let t0 = robot.state().t;
        let mut first: Option<(RobotState, Option<Ledger>)> = None;
        let mut flights = Flights::default();
        let mut last = *robot.state();
        for _ in 0..ticks {
            let t = last.t - t0;
            let q = trajectory.eval(t + offset, theta);
            robot.command(&RobotCommand::targets(&q));
            let s = *robot.step()?;
            observe(t, &q, &s);
            if s.t - t0 >= start {
                if first.is_none() {
                    first = Some((s, robot.ledger()));
                }
                flights.add(&s);
            }
            last = s;
        }
        let (from, ledger_from) = first.unwrap_or((last, robot.ledger()));
        let distance = last.base.position[0] - from.base.position[0];
        let time = last.t - from.t;
        let energy = last.energy - from.energy;
        let v = if time > 0.0 { distance / time } else { 0.0 };
        let cot = cost_of_transport(energy, self.mass_kg, distance);
        let ledger = robot.ledger().zip(ledger_from).map(|(b, a)| {
            let ledger = b.since(&a);
            Balance {
                ledger,
                residual: ledger.residual(),
            }
        });
        Ok(Metrics {
            distance_m: distance,
            time_s: time,
            v_m_s: v,
            energy_j: energy,
            cot,
            cot_v0: cot_v0(cot, v, self.v0),
            v0_m_s: self.v0,
            clearance_m: flights.mean_clearance(),
            hops: flights.hops,
            ledger,
        })
    }
}

/// The flight phases of foot 0 and their highest clearance.
#[derive(Debug, Default)]
struct Flights {
    hops: u32,
    clearance_sum: f64,
    /// The current flight's take-off time and highest clearance so far.
    current: Option<(f64, f64)>,
}

impl Flights {
    fn add(&mut self, s: &RobotState) {
        let foot = &s.foot[0];
        match (foot.contact, self.current) {
            (false, None) => self.current = Some((s.t, foot.clearance)),
            (false, Some((took_off, peak))) => {
                self.current = Some((took_off, peak.max(foot.clearance)));
            }
            (true, Some((took_off, peak))) => {
                if s.t - took_off >= MIN_FLIGHT_S {
                    self.hops += 1;
                    self.clearance_sum += peak;
                }
                self.current = None;
            }
            (true, None) => {}
        }
    }

    fn mean_clearance(&self) -> f64 {
        if self.hops > 0 {
            self.clearance_sum / f64::from(self.hops)
        } else {
            0.0
        }
    }
}

/// The mean and spread of a figure over several episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// The mean.
    pub mean: f64,
    /// The sample standard deviation (0 for one episode).
    pub std: f64,
    /// The smallest value.
    pub min: f64,
    /// The largest value.
    pub max: f64,
}

impl Spread {
    /// The spread of `values` (at least one).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = if values.len() > 1 {
            values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        Self {
            mean,
            std: var.sqrt(),
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}
