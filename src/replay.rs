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
//! - per foot, its stances (ground contact) and swings (flight phases of at least
//!   [`MIN_FLIGHT_S`] rising at least [`MIN_CLEARANCE_M`]; shorter or lower ones are the foot
//!   chattering on touchdown or a sole rocking, not steps): the mean
//!   clearance (each swing's highest foot clearance), hops or steps (the swings counted, every
//!   foot's), step length (distance over steps), cadence (steps per minute), the share of the
//!   time both feet of a biped stand (double support), and the slip (each stance's travel of
//!   the ankle along the ground, |x at lift-off − x at touchdown|, averaged);
//! - for a simulated robot, the energy ledger over the measured periods ([`Ledger`]).
//!
//! - per foot, its duty factor (the share of the measured time it stands) and the phase of
//!   its touchdowns against foot 0's (the quadruped's FR), and foot 0's stride period; for a
//!   3-D base ([`RobotState::spatial`]) the roll and pitch amplitudes and the stability
//!   margin's minimum and mean ([`Footfalls`]).
//!
//! An episode plays a [`GaitSource`]: a fitted trajectory ([`Targets`]: it drives the joints
//! its channels name; a biped's ankles that no channel drives keep the feet parallel to the
//! ground, eq. 4.1/4.2 with the base's pitch, as in teleoperation) or a CPG gait on the
//! quadruped ([`CpgSource`]).
//!
//! Every episode first holds the trajectory's first targets for [`HOLD_S`]. Time, distance and
//! energy all come from the robot's own state, so an episode on a robot that has run before
//! (an external robot between trials) measures the same as one on a fresh robot. The
//! trajectory is played on the episode's time axis, from 0 (or a phase).

use serde::Serialize;

use crate::config::RobotDescription;
use crate::fit::trajectory::{Theta, Trajectory};
use crate::kinematics::Vec2;
use crate::mapping::ankle_parallel;
use crate::robot::sim::quadruped::CpgSource;
use crate::robot::sim::world::GRAVITY;
use crate::robot::{Ledger, Robot, RobotCommand, RobotError, RobotState, MAX_FEET, MAX_JOINTS};

/// The saturation k of eq. 3.10.
pub const K: f64 = 0.01;

/// The shortest flight phase counted as a hop or step, s.
pub const MIN_FLIGHT_S: f64 = 0.02;

/// The least clearance of a flight phase counted as a hop or step, m: a biped's sole rocking
/// off one of its pads for 20–60 ms rises a few millimetres; its steps rise ~2 cm.
pub const MIN_CLEARANCE_M: f64 = 0.005;

/// What an episode measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Distance travelled forwards in the measured periods, m
    /// (`robot::GroundPose::forward_to`: Δx for a planar robot).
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
    /// Mean of each swing's highest foot clearance, m.
    pub clearance_m: f64,
    /// Swings (flight phases) of all feet: hops of a hopper, steps of a biped.
    pub hops: u32,
    /// Distance per step (per hop), m.
    pub step_length_m: f64,
    /// Steps (hops) per minute.
    pub cadence_per_min: f64,
    /// The share of the measured time both feet stand (0 for one foot).
    pub double_support: f64,
    /// Mean travel of a standing foot along the ground per stance, m.
    pub slip_m: f64,
    /// Where the energy went over the measured periods (simulated robots), J.
    pub ledger: Option<Balance>,
    /// The feet's pattern and, for a 3-D base, its attitude and balance (`None` where not
    /// measured: a trial read back from a study file).
    pub footfalls: Option<Footfalls>,
}

/// The figures a legged-robot engineer reads off a gait: per foot (the robot's order) its duty
/// factor and its touchdowns' phase against foot 0's, foot 0's stride period; for a 3-D base
/// the roll and pitch amplitudes (half the range over the measured periods) and the stability
/// margin's minimum and mean (the ticks with at least two feet down).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Footfalls {
    /// The share of the measured time each foot stands.
    pub duty_factor: Vec<f64>,
    /// The mean phase of each foot's touchdowns after foot 0's latest, in cycles [0, 1) (a
    /// circular mean); `None` for a foot that never touched down after foot 0 did.
    pub phase: Vec<Option<f64>>,
    /// The mean time between foot 0's touchdowns, s (0 with fewer than two).
    pub stride_s: f64,
    /// Half the roll's range, rad (3-D bases).
    pub roll_amplitude_rad: Option<f64>,
    /// Half the pitch's range, rad (3-D bases).
    pub pitch_amplitude_rad: Option<f64>,
    /// The stability margin's smallest value, m (3-D bases).
    pub margin_min_m: Option<f64>,
    /// Its mean, m.
    pub margin_mean_m: Option<f64>,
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

/// What an episode plays: every joint's target over the episode's time.
pub trait GaitSource {
    /// One period of the gait, s: the episode's transient and measured periods count it.
    fn period(&self) -> f64;
    /// The targets at episode time `t` (called with a time that never decreases) for the
    /// robot in `state`.
    fn targets(&mut self, t: f64, state: &RobotState) -> [f64; MAX_JOINTS];
}

impl GaitSource for Targets<'_> {
    fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.theta.omega
    }

    fn targets(&mut self, t: f64, state: &RobotState) -> [f64; MAX_JOINTS] {
        self.at(t, state.base.gamma)
    }
}

impl GaitSource for CpgSource {
    fn period(&self) -> f64 {
        self.gait().stride_s()
    }

    fn targets(&mut self, t: f64, state: &RobotState) -> [f64; MAX_JOINTS] {
        self.at(t, state)
    }
}

/// A trajectory at Θ played on a robot: every joint's target at a time.
#[derive(Debug, Clone, Copy)]
pub struct Targets<'a> {
    trajectory: &'a Trajectory,
    theta: &'a Theta,
    /// Per leg (hip, knee, ankle) whose ankle follows eq. 4.1/4.2.
    parallel: [Option<[usize; 3]>; 2],
}

/// A joint of the robot that a trajectory leaves without a target.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TargetsError {
    /// No channel drives it, and nothing else sets it.
    #[error("joint {joint} of the {robot} has no channel in the trajectory (it drives joints {driven:?}){hint}")]
    Undriven {
        /// The joint, from 1.
        joint: usize,
        /// The robot.
        robot: String,
        /// The joints the trajectory drives, from 1.
        driven: Vec<usize>,
        /// What would fix it.
        hint: &'static str,
    },
    /// Θ has not one gain, offset and phase per channel.
    #[error("Θ has {gains} gains, {offsets} offsets and {phases} phases for {channels} channels")]
    Theta {
        /// Θ's gains.
        gains: usize,
        /// Its offsets.
        offsets: usize,
        /// Its phases.
        phases: usize,
        /// The trajectory's channels.
        channels: usize,
    },
    /// A channel drives a joint the robot does not have.
    #[error("the trajectory drives joint {joint}; the {robot} has {joints}")]
    NoSuchJoint {
        /// The joint, from 1.
        joint: usize,
        /// The robot.
        robot: String,
        /// Its joints.
        joints: usize,
    },
}

impl<'a> Targets<'a> {
    /// `trajectory` at `theta` on the robot `description` stands for: every joint driven by a
    /// channel, but a biped's ankle, which follows eq. 4.1/4.2 when no channel drives it.
    pub fn new(
        trajectory: &'a Trajectory,
        theta: &'a Theta,
        description: &RobotDescription,
    ) -> Result<Self, TargetsError> {
        let channels = trajectory.channels.len();
        if [&theta.gain, &theta.offset, &theta.phase]
            .iter()
            .any(|list| list.len() != channels)
        {
            return Err(TargetsError::Theta {
                gains: theta.gain.len(),
                offsets: theta.offset.len(),
                phases: theta.phase.len(),
                channels,
            });
        }
        let joints = description.joints();
        let robot = description.name().to_string();
        let driven: Vec<usize> = trajectory.driven().collect();
        if let Some(&j) = driven.iter().find(|&&j| j >= joints) {
            return Err(TargetsError::NoSuchJoint {
                joint: j + 1,
                robot,
                joints,
            });
        }
        let biped = matches!(description, RobotDescription::Biped(_));
        let mut parallel = [None; 2];
        for j in (0..joints).filter(|j| !driven.contains(j)) {
            let leg = [3 * (j / 3), 3 * (j / 3) + 1, 3 * (j / 3) + 2];
            let ankle_of_driven_leg =
                biped && j % 3 == 2 && leg[..2].iter().all(|k| driven.contains(k));
            if !ankle_of_driven_leg {
                return Err(TargetsError::Undriven {
                    joint: j + 1,
                    robot,
                    driven: driven.iter().map(|j| j + 1).collect(),
                    hint: if biped {
                        " (a biped's hips and knees need channels; its ankles follow eq. 4.1/4.2)"
                    } else {
                        ""
                    },
                });
            }
            parallel[j / 3] = Some(leg);
        }
        Ok(Self {
            trajectory,
            theta,
            parallel,
        })
    }

    /// The targets at trajectory time `t` with the base pitched by `gamma`.
    pub fn at(&self, t: f64, gamma: f64) -> [f64; MAX_JOINTS] {
        let mut q = [0.0; MAX_JOINTS];
        self.trajectory.targets(t, self.theta, &mut q);
        for [hip, knee, ankle] in self.parallel.iter().flatten().copied() {
            q[ankle] = ankle_parallel(Vec2::new(q[hip], q[knee]), gamma);
        }
        q
    }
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

    /// Plays `targets` on `robot` for the transient periods, then measures the others;
    /// `observe` sees every tick (episode time, targets, state).
    pub fn run(
        &self,
        robot: &mut dyn Robot,
        targets: &mut dyn GaitSource,
        mut observe: impl FnMut(f64, &[f64; MAX_JOINTS], &RobotState),
    ) -> Result<Metrics, RobotError> {
        let joints = robot.joints();
        let period = targets.period();
        let offset = self.phase * period;
        let start = f64::from(self.transient) * period;
        let end = f64::from(self.transient + self.periods) * period;
        let ticks = (end / robot.period()).ceil() as u64;
        for _ in 0..(self.hold_s / robot.period()).round() as u64 {
            let q = targets.targets(offset, robot.state());
            robot.command(&RobotCommand::targets(&q[..joints]));
            robot.step()?;
        }
        // The robot's clock: the episode's time is its time since the episode began.
        let t0 = robot.state().t;
        let mut first: Option<(RobotState, Option<Ledger>)> = None;
        let mut gait = GaitMeter::default();
        let mut last = *robot.state();
        for _ in 0..ticks {
            let t = last.t - t0;
            let q = targets.targets(t + offset, &last);
            robot.command(&RobotCommand::targets(&q[..joints]));
            let s = *robot.step()?;
            observe(t, &q, &s);
            if s.t - t0 >= start {
                if first.is_none() {
                    first = Some((s, robot.ledger()));
                }
                gait.add(&s, robot.period());
            }
            last = s;
        }
        let (from, ledger_from) = first.unwrap_or((last, robot.ledger()));
        let distance = from.ground_pose().forward_to(&last.ground_pose());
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
            clearance_m: gait.mean_clearance(),
            hops: gait.swings,
            step_length_m: if gait.swings > 0 {
                distance / f64::from(gait.swings)
            } else {
                0.0
            },
            cadence_per_min: if time > 0.0 {
                60.0 * f64::from(gait.swings) / time
            } else {
                0.0
            },
            double_support: if gait.time > 0.0 {
                gait.double / gait.time
            } else {
                0.0
            },
            slip_m: gait.mean_slip(),
            ledger,
            footfalls: Some(gait.footfalls(last.feet)),
        })
    }
}

/// One foot's phase: a swing since it took off (its highest clearance so far, and the ankle's
/// x at the touchdown and lift-off of the stance before it), or a stance since it touched down
/// (the ankle's x there, unless it stood when the measurement began). A swing shorter than
/// [`MIN_FLIGHT_S`] or lower than [`MIN_CLEARANCE_M`] is chatter: the stance goes on.
#[derive(Debug, Clone, Copy)]
enum Phase {
    Swing {
        took_off: f64,
        peak: f64,
        stance: Option<[f64; 2]>,
    },
    Stance {
        down: Option<f64>,
    },
}

/// Every foot's swings and stances over the measured periods: what an episode's footfall
/// figures are measured with, tick by tick (and a demonstration's, from its recorded states).
#[derive(Debug, Default)]
pub struct GaitMeter {
    phases: [Option<Phase>; MAX_FEET],
    /// Per foot, the time it stood.
    standing: [f64; MAX_FEET],
    /// Per foot, its touchdowns after a swing (times, s).
    touchdowns: [Vec<f64>; MAX_FEET],
    /// Roll and pitch ranges (min, max), rad, of a 3-D base.
    roll: Option<(f64, f64)>,
    pitch: Option<(f64, f64)>,
    /// The margin's minimum, sum and count over the ticks it is defined.
    margin: Option<(f64, f64, u64)>,
    swings: u32,
    clearance_sum: f64,
    stances: u32,
    slip_sum: f64,
    /// Time measured, and with both feet on the ground, s.
    time: f64,
    double: f64,
}

impl GaitMeter {
    /// Adds the state `s` of a tick lasting `dt`, s.
    pub fn add(&mut self, s: &RobotState, dt: f64) {
        let feet = s.feet.min(MAX_FEET);
        self.time += dt;
        if feet == 2 && s.foot[0].contact && s.foot[1].contact {
            self.double += dt;
        }
        if s.spatial.is_filled() {
            let [roll, pitch, _] = s.spatial.roll_pitch_yaw();
            let widen = |range: Option<(f64, f64)>, v: f64| {
                Some(range.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))))
            };
            self.roll = widen(self.roll, roll);
            self.pitch = widen(self.pitch, pitch);
            let m = s.spatial.margin;
            if m.is_finite() {
                self.margin = Some(
                    self.margin
                        .map_or((m, m, 1), |(lo, sum, n)| (lo.min(m), sum + m, n + 1)),
                );
            }
        }
        for (k, foot) in s.foot[..feet].iter().enumerate() {
            if foot.contact {
                self.standing[k] += dt;
            }
            let x = foot.in_world[0];
            self.phases[k] = Some(match (foot.contact, self.phases[k]) {
                (
                    false,
                    Some(Phase::Swing {
                        took_off,
                        peak,
                        stance,
                    }),
                ) => Phase::Swing {
                    took_off,
                    peak: peak.max(foot.clearance),
                    stance,
                },
                (false, stance) => Phase::Swing {
                    took_off: s.t,
                    peak: foot.clearance,
                    stance: match stance {
                        Some(Phase::Stance { down: Some(down) }) => Some([down, x]),
                        _ => None,
                    },
                },
                (
                    true,
                    Some(Phase::Swing {
                        took_off,
                        peak,
                        stance,
                    }),
                ) => {
                    if s.t - took_off >= MIN_FLIGHT_S && peak >= MIN_CLEARANCE_M {
                        self.swings += 1;
                        self.touchdowns[k].push(s.t);
                        self.clearance_sum += peak;
                        if let Some([down, up]) = stance {
                            self.stances += 1;
                            self.slip_sum += (up - down).abs();
                        }
                        Phase::Stance { down: Some(x) }
                    } else {
                        Phase::Stance {
                            down: Some(stance.map_or(x, |[down, _]| down)),
                        }
                    }
                }
                (true, Some(stance)) => stance,
                // Standing when the measurement starts: where it touched down is not known.
                (true, None) => Phase::Stance { down: None },
            });
        }
    }

    fn mean_clearance(&self) -> f64 {
        if self.swings > 0 {
            self.clearance_sum / f64::from(self.swings)
        } else {
            0.0
        }
    }

    /// The footfall figures of the first `feet` feet.
    pub fn footfalls(&self, feet: usize) -> Footfalls {
        let feet = feet.min(MAX_FEET);
        let reference = &self.touchdowns[0];
        let stride_s = match (reference.first(), reference.last()) {
            (Some(a), Some(b)) if reference.len() > 1 => (b - a) / (reference.len() - 1) as f64,
            _ => 0.0,
        };
        let phase = |k: usize| -> Option<f64> {
            if stride_s <= 0.0 {
                return None;
            }
            // A circular mean: phases near 0 and near 1 are the same phase.
            let (mut c, mut s, mut n) = (0.0, 0.0, 0);
            for &t in &self.touchdowns[k] {
                let Some(&before) = reference.iter().rev().find(|&&r| r <= t) else {
                    continue;
                };
                let angle = 2.0 * std::f64::consts::PI * (t - before) / stride_s;
                c += angle.cos();
                s += angle.sin();
                n += 1;
            }
            (n > 0).then(|| {
                s.atan2(c).rem_euclid(2.0 * std::f64::consts::PI) / (2.0 * std::f64::consts::PI)
            })
        };
        let half = |range: Option<(f64, f64)>| range.map(|(lo, hi)| (hi - lo) / 2.0);
        Footfalls {
            duty_factor: self.standing[..feet]
                .iter()
                .map(|t| if self.time > 0.0 { t / self.time } else { 0.0 })
                .collect(),
            phase: (0..feet).map(phase).collect(),
            stride_s,
            roll_amplitude_rad: half(self.roll),
            pitch_amplitude_rad: half(self.pitch),
            margin_min_m: self.margin.map(|m| m.0),
            margin_mean_m: self.margin.map(|(_, sum, n)| sum / n as f64),
        }
    }

    fn mean_slip(&self) -> f64 {
        if self.stances > 0 {
            self.slip_sum / f64::from(self.stances)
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
