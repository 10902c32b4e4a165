//! The thesis's balance task (3.5) as an environment, in Rust: the hopper with its pitch γ
//! free replays a trajectory, and an agent adds an offset to its two motor targets at 66.6 Hz
//! to keep it upright. It is the core of the Python package's Gymnasium environments and of
//! `telerun replay --policy`, and it steps the same simulator as every other command.
//!
//! - Observation, eq. 3.12, [`OBSERVATION`] values in this order (rad, rad/s, m, m/s, m/s²):
//!   traj(t) (2, the feedforward motor targets), q_u (2), q̇_u (2), q_a (2), q̇_a (2), the base
//!   height x_b,z, the base velocity (x, z), the base acceleration (x, z, as an IMU less
//!   gravity), γ, γ̇. TERMINAL is [`Step::terminated`].
//! - Action, eq. 3.13 ([`ActionMode::Joints`]): two values in [−1, 1] (clipped), scaled to
//!   ±[`ACTION_RAD`] and added to the trajectory, eq. 3.14: q_d,a = traj(t) + q_RL, held for
//!   the agent's period ([`TICKS_PER_ACTION`] control ticks at 1 kHz; the hopper's motors run
//!   at 8 kHz within). The outlook of chapter 5 ([`ActionMode::Polar`]): one value, the foot
//!   tip's polar angle about the hip turned by up to ±[`ACTION_RAD`]; the hopper's coordinates
//!   are absolute (eq. 3.1), so turning the whole leg adds the angle to both, and the leg's
//!   length, hence the foot's clearance, is the trajectory's.
//! - Reward, eq. 3.15: R = exp(−½ ((γ − γ_d)/σ)²) / (σ √(2π)), σ = 0.4, γ_d = 0.
//! - Terminated when the base comes down to [`GROUND_M`] or |γ| ≥ 40° (the hardware's
//!   threshold, 3.5.3); truncated after [`SECONDS`].
//! - The feedforward trajectory of 3.5.2 by default ([`BalanceTask::thesis`]): the thesis's Θ0
//!   with d2 = −0.3 in the thesis's convention (+0.3 rad in ours, whose coefficients are
//!   negated, see `fit::trajectory::Trajectory::thesis`), started at t = 0.75 s.
//! - Reset: the hopper stands still on its foot at the trajectory's pose at the start time, so
//!   the first targets hold it where it is (a pose off the trajectory would start every
//!   episode with a kick the agent has not caused), turned about the hip so that its centre of
//!   mass is above the foot, as the thesis's operator places the hopper on its foot (3.5.3).
//!   (Upright instead, the foot 2 cm ahead of the centre of mass, it tips over as an inverted
//!   pendulum within 0.4 s, before its first hop.) With `vary_start`, the seeded variation of
//!   `replay --episodes` (`app::replay::vary`): dropped from up to 1 cm and pushed by up to
//!   ±0.05 m/s.

use std::f64::consts::PI;
use std::path::PathBuf;

use rand::rngs::StdRng;
use rand::SeedableRng as _;

use super::describe;
use super::replay::{theta_with, vary};
use crate::config::robot::HopperDescription;
use crate::config::{LoadError, RobotDescription, Setting};
use crate::fit::trajectory::{Theta, Trajectory, TrajectoryError};
use crate::kinematics::{SolveError, Vec2};
use crate::policy::{Policy, PolicyError};
use crate::replay::{Targets, TargetsError};
use crate::robot::sim::{HopperSim, HopperStart};
use crate::robot::{Robot, RobotCommand, RobotError, RobotState};

/// Values in an observation (eq. 3.12).
pub const OBSERVATION: usize = 17;

/// The observation's values by name, in order (eq. 3.12; `x_b_z` the base height, `xd_b_*` its
/// velocity, `xdd_b_*` its acceleration).
pub const OBSERVATION_NAMES: [&str; OBSERVATION] = [
    "traj_1",
    "traj_2",
    "q_u_1",
    "q_u_2",
    "qd_u_1",
    "qd_u_2",
    "q_a_1",
    "q_a_2",
    "qd_a_1",
    "qd_a_2",
    "x_b_z",
    "xd_b_x",
    "xd_b_z",
    "xdd_b_x",
    "xdd_b_z",
    "gamma",
    "gamma_rate",
];

/// The largest offset an action adds to a motor target, rad (3.5.1: ±0.2).
pub const ACTION_RAD: f64 = 0.2;

/// Control ticks per agent step: 1 kHz over 66.6 Hz.
pub const TICKS_PER_ACTION: u32 = 15;

/// σ of eq. 3.15.
pub const SIGMA: f64 = 0.4;

/// The base height at which the hopper has fallen, m: its hip down to the ground.
pub const GROUND_M: f64 = 0.05;

/// The pitch at which an episode ends, rad (40°, 3.5.3).
pub const MAX_GAMMA_RAD: f64 = 40.0 * PI / 180.0;

/// Episode length, s (Figure 3.27's 20 s).
pub const SECONDS: f64 = 20.0;

/// Eq. 3.15: the reward of a pitch `gamma` (γ_d = 0, σ = [`SIGMA`]).
pub fn reward(gamma: f64) -> f64 {
    (-0.5 * (gamma / SIGMA).powi(2)).exp() / (SIGMA * (2.0 * PI).sqrt())
}

/// What an action moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActionMode {
    /// Eq. 3.13/3.14: an offset on each motor target (two values).
    #[default]
    Joints,
    /// Chapter 5's outlook: the foot tip's polar angle about the hip (one value).
    Polar,
}

impl ActionMode {
    /// Values in an action.
    pub fn size(self) -> usize {
        match self {
            Self::Joints => 2,
            Self::Polar => 1,
        }
    }

    /// The offsets on the two motor targets of `action` (clipped to [−1, 1], scaled to
    /// ±[`ACTION_RAD`]); `None` when it has the wrong number of values.
    pub fn offsets(self, action: &[f64]) -> Option<[f64; 2]> {
        let a = |i: usize| ACTION_RAD * action[i].clamp(-1.0, 1.0);
        (action.len() == self.size()).then(|| match self {
            Self::Joints => [a(0), a(1)],
            Self::Polar => [a(0), a(0)],
        })
    }
}

/// What is balanced: the hopper (γ free) and the feedforward trajectory.
#[derive(Debug, Clone)]
pub struct BalanceTask {
    /// The hopper; its `body.gamma_locked` is set false.
    pub hopper: HopperDescription,
    /// The feedforward trajectory.
    pub trajectory: Trajectory,
    /// Θ it is played at.
    pub theta: Theta,
    /// Trajectory time at the episode's start, s.
    pub start_s: f64,
    /// What the agent's action moves.
    pub action: ActionMode,
    /// Vary each episode's start (seeded).
    pub vary_start: bool,
}

impl BalanceTask {
    /// 3.5.2's task on `hopper`: the thesis's Θ0 with d2 = −0.3 (thesis convention), from
    /// t = 0.75 s.
    pub fn thesis(mut hopper: HopperDescription) -> Self {
        hopper.body.gamma_locked = false;
        let mut trajectory = Trajectory::thesis();
        trajectory.theta.offset[1] = 0.3;
        let theta = trajectory.theta.clone();
        Self {
            hopper,
            trajectory,
            theta,
            start_s: 0.75,
            action: ActionMode::Joints,
            vary_start: false,
        }
    }
}

/// A balance task as the commands and the Python package name it.
#[derive(Debug, Clone)]
pub struct TaskSpec {
    /// A trajectory file, or `thesis`: 3.5.2's gait ([`BalanceTask::thesis`]).
    pub trajectory: PathBuf,
    /// Θ's parameters changed (names as `Theta::names`).
    pub theta: Vec<(String, f64)>,
    /// The start time, s (0.75 when `None`).
    pub start_s: Option<f64>,
    /// What an action moves.
    pub action: ActionMode,
    /// Vary each episode's start.
    pub vary_start: bool,
    /// The robot description (a hopper; γ is unlocked).
    pub robot: String,
    /// Keys of it changed.
    pub set: Vec<Setting>,
}

impl TaskSpec {
    /// 3.5.2's task on the hopper.
    pub fn thesis() -> Self {
        Self {
            trajectory: PathBuf::from("thesis"),
            theta: Vec::new(),
            start_s: None,
            action: ActionMode::Joints,
            vary_start: false,
            robot: "hopper".into(),
            set: Vec::new(),
        }
    }
}

impl BalanceTask {
    /// The task `spec` names: a trajectory other than the built-in one plays its own Θ.
    pub fn open(spec: &TaskSpec) -> Result<Self, BalanceError> {
        let source = RobotDescription::source(&spec.robot, &spec.set)?;
        let RobotDescription::Hopper(hopper) = RobotDescription::from_source(&source)? else {
            return Err(BalanceError::NotHopper(spec.robot.clone()));
        };
        let mut task = Self::thesis(hopper);
        if spec.trajectory.as_os_str() != "thesis" || spec.trajectory.exists() {
            task.trajectory = Trajectory::open(&spec.trajectory)?;
        }
        task.theta = theta_with(&task.trajectory, &spec.theta)
            .map_err(|e| BalanceError::Theta(describe(&e)))?;
        if let Some(start) = spec.start_s {
            if !start.is_finite() {
                return Err(BalanceError::StartTime(start));
            }
            task.start_s = start;
        }
        task.action = spec.action;
        task.vary_start = spec.vary_start;
        Ok(task)
    }
}

/// What an agent step returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The observation after it (eq. 3.12).
    pub observation: [f64; OBSERVATION],
    /// Eq. 3.15 at its end.
    pub reward: f64,
    /// The hopper fell (base down, or |γ| ≥ 40°).
    pub terminated: bool,
    /// The episode's time is up.
    pub truncated: bool,
}

/// Why the task could not be set up or stepped.
#[derive(Debug, thiserror::Error)]
pub enum BalanceError {
    /// The robot description could not be loaded.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The robot is not a hopper.
    #[error("`{0}` is not a hopper: the balance task is the hopper's (3.5)")]
    NotHopper(String),
    /// The trajectory file could not be read.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// A change of Θ names no parameter or is not finite.
    #[error("theta: {0}")]
    Theta(String),
    /// The start time is not finite.
    #[error("start_s = {0} is not finite")]
    StartTime(f64),
    /// The policy file could not be read.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// No episodes were asked for.
    #[error("episodes must be at least 1")]
    NoEpisodes,
    /// A vector of no environments was asked for.
    #[error("a vector of no environments")]
    NoEnvironments,
    /// The trajectory does not drive the hopper's two joints.
    #[error(transparent)]
    Targets(#[from] TargetsError),
    /// The simulation failed.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The trajectory's pose at the start time is out of the leg's reach.
    #[error("the trajectory's pose at t = {t} s")]
    Start {
        /// The start time, s.
        t: f64,
        /// Why.
        #[source]
        source: SolveError,
    },
    /// An action of the wrong size.
    #[error("an action of {got} values; this task's actions have {expected}")]
    ActionSize {
        /// Values given.
        got: usize,
        /// Values expected.
        expected: usize,
    },
    /// The policy does not fit the task's observation and action.
    #[error(
        "the policy maps {observation} values to {action}; this task's observations have \
         {OBSERVATION} values and its actions {expected}"
    )]
    PolicySize {
        /// The policy's observation size.
        observation: usize,
        /// The policy's action size.
        action: usize,
        /// The task's action size.
        expected: usize,
    },
    /// A value that is not finite (NaN, ±inf) in an action.
    #[error("action[{index}] = {value} is not finite")]
    ActionValue {
        /// Where.
        index: usize,
        /// What.
        value: f64,
    },
}

/// The balance environment: one episode at a time on a fresh simulated hopper.
pub struct BalanceEnv {
    task: BalanceTask,
    robot: HopperSim,
    /// The start without variation: at the trajectory's pose at `start_s`, balanced on the
    /// foot.
    start: HopperStart,
    rng: StdRng,
    /// Trajectory time, s.
    t: f64,
}

impl BalanceEnv {
    /// The environment of `task`, reset (seed 0).
    pub fn new(task: BalanceTask) -> Result<Self, BalanceError> {
        let description = RobotDescription::Hopper(task.hopper.clone());
        Targets::new(&task.trajectory, &task.theta, &description)?;
        let mut q = [0.0; 2];
        task.trajectory.targets(task.start_s, &task.theta, &mut q);
        let foot = task.hopper.leg.two_link().foot(Vec2::from(q));
        let source = |source| BalanceError::Start {
            t: task.start_s,
            source,
        };
        // Balanced on the foot: the robot turned about the hip until its centre of mass is
        // above the round foot's centre (so above the contact).
        let upright =
            HopperSim::with_start(&task.hopper, HopperStart::standing(foot)).map_err(source)?;
        let lever = upright.state().com_in_base - upright.state().foot[0].in_base;
        let start = HopperStart {
            pitch: lever[0].atan2(lever[1]),
            ..HopperStart::standing(foot)
        };
        let robot = HopperSim::with_start(&task.hopper, start).map_err(source)?;
        let t = task.start_s;
        Ok(Self {
            task,
            robot,
            start,
            rng: StdRng::seed_from_u64(0),
            t,
        })
    }

    /// The task.
    pub fn task(&self) -> &BalanceTask {
        &self.task
    }

    /// Starts a new episode on a fresh hopper; the first observation. `seed` restarts the
    /// variation's random numbers (as Gymnasium's `reset(seed=…)`); without it they go on.
    pub fn reset(&mut self, seed: Option<u64>) -> [f64; OBSERVATION] {
        if let Some(seed) = seed {
            self.rng = StdRng::seed_from_u64(seed);
        }
        let start = if self.task.vary_start {
            vary(&mut self.rng, self.start)
        } else {
            self.start
        };
        // `new` built this start's pose; a drop or a push does not change it.
        self.robot = HopperSim::with_start(&self.task.hopper, start)
            .expect("the start pose was solved when the environment was made");
        self.t = self.task.start_s;
        self.observe(self.robot.state())
    }

    /// The feedforward targets at trajectory time `t` (eq. 3.8; `BalanceEnv::new` checked
    /// that the trajectory drives both joints).
    fn feedforward(&self, t: f64) -> [f64; 2] {
        let mut q = [0.0; 2];
        self.task.trajectory.targets(t, &self.task.theta, &mut q);
        q
    }

    /// Eq. 3.12 of `state` at the current trajectory time.
    fn observe(&self, s: &RobotState) -> [f64; OBSERVATION] {
        let traj = self.feedforward(self.t);
        let b = &s.base;
        [
            traj[0],
            traj[1],
            s.q_u[0],
            s.q_u[1],
            s.qd_u[0],
            s.qd_u[1],
            s.q_a[0],
            s.q_a[1],
            s.qd_a[0],
            s.qd_a[1],
            b.position[1],
            b.velocity[0],
            b.velocity[1],
            b.acceleration[0],
            b.acceleration[1],
            b.gamma,
            b.gamma_rate,
        ]
    }

    /// One agent step: `action` (eq. 3.13, each in [−1, 1], clipped; [`ActionMode`]) added
    /// to the trajectory for [`TICKS_PER_ACTION`] ticks (eq. 3.14).
    pub fn step(&mut self, action: &[f64]) -> Result<Step, BalanceError> {
        if let Some((index, &value)) = action.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(BalanceError::ActionValue { index, value });
        }
        let offset = self
            .task
            .action
            .offsets(action)
            .ok_or(BalanceError::ActionSize {
                got: action.len(),
                expected: self.task.action.size(),
            })?;
        let dt = self.robot.period();
        for _ in 0..TICKS_PER_ACTION {
            let q = self.feedforward(self.t);
            self.robot.command(&RobotCommand::targets(&[
                q[0] + offset[0],
                q[1] + offset[1],
            ]));
            self.robot.step()?;
            self.t += dt;
        }
        let s = *self.robot.state();
        let fell = s.base.position[1] <= GROUND_M || s.base.gamma.abs() >= MAX_GAMMA_RAD;
        Ok(Step {
            observation: self.observe(&s),
            reward: reward(s.base.gamma),
            terminated: fell,
            truncated: !fell && self.t - self.task.start_s >= SECONDS,
        })
    }

    /// The robot's state now.
    pub fn state(&self) -> &RobotState {
        self.robot.state()
    }
}

/// One episode played to its end.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Rollout {
    /// How long the hopper stayed up, s.
    pub seconds: f64,
    /// Whether it fell (terminated) rather than ran out of time.
    pub fell: bool,
    /// Base x at the end less at the start, m.
    pub distance_m: f64,
    /// `distance_m` over `seconds`, m/s.
    pub speed_m_s: f64,
    /// The sum of the rewards (eq. 3.15).
    #[serde(rename = "return")]
    pub return_: f64,
    /// Agent steps played.
    pub steps: u64,
}

/// Plays one episode from `reset(seed)`: the policy's action each agent step, or zero without
/// one (the feedforward gait alone). Allocates nothing per step.
pub fn roll_out(
    env: &mut BalanceEnv,
    mut policy: Option<&mut Policy>,
    seed: Option<u64>,
) -> Result<Rollout, BalanceError> {
    let expected = env.task.action.size();
    if let Some(p) = policy.as_deref() {
        if p.observation_size() != OBSERVATION || p.action_size() != expected {
            return Err(BalanceError::PolicySize {
                observation: p.observation_size(),
                action: p.action_size(),
                expected,
            });
        }
    }
    let mut observation = env.reset(seed);
    let x0 = env.state().base.position[0];
    let mut action = [0.0; 2];
    let mut rollout = Rollout {
        seconds: 0.0,
        fell: false,
        distance_m: 0.0,
        speed_m_s: 0.0,
        return_: 0.0,
        steps: 0,
    };
    loop {
        if let Some(p) = policy.as_deref_mut() {
            p.act(&observation, &mut action[..expected])
                .expect("the sizes were checked above");
        }
        let step = env.step(&action[..expected])?;
        observation = step.observation;
        rollout.steps += 1;
        rollout.return_ += step.reward;
        if step.terminated || step.truncated {
            rollout.fell = step.terminated;
            break;
        }
    }
    rollout.seconds = env.t - env.task.start_s;
    rollout.distance_m = env.state().base.position[0] - x0;
    rollout.speed_m_s = rollout.distance_m / rollout.seconds;
    Ok(rollout)
}

/// `n` balance environments stepped together (the Python package's vector environment), with
/// Gymnasium's next-step autoreset: the step after an episode ended resets that environment,
/// ignores its action and returns its first observation with reward 0, neither terminated nor
/// truncated. Environment `i` of `reset(Some(seed))` is seeded `seed + i`.
pub struct BalanceVec {
    envs: Vec<BalanceEnv>,
    /// The episode ended on the last step: reset on the next.
    ended: Vec<bool>,
}

/// Where [`BalanceVec::step`] writes, one row per environment.
pub struct VecStepOut<'a> {
    /// `n × OBSERVATION`, row-major.
    pub observations: &'a mut [f64],
    /// `n`.
    pub rewards: &'a mut [f64],
    /// `n`.
    pub terminated: &'a mut [bool],
    /// `n`.
    pub truncated: &'a mut [bool],
}

impl BalanceVec {
    /// `n` environments of `task`, environment i's variation seeded i until a seeded reset.
    pub fn new(task: &BalanceTask, n: usize) -> Result<Self, BalanceError> {
        if n == 0 {
            return Err(BalanceError::NoEnvironments);
        }
        let envs = (0..n)
            .map(|i| {
                let mut env = BalanceEnv::new(task.clone())?;
                env.rng = StdRng::seed_from_u64(i as u64);
                Ok(env)
            })
            .collect::<Result<Vec<_>, BalanceError>>()?;
        Ok(Self {
            envs,
            ended: vec![false; n],
        })
    }

    /// Environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The task.
    pub fn task(&self) -> &BalanceTask {
        self.envs[0].task()
    }

    /// Resets every environment into `observations` (`n × OBSERVATION`).
    pub fn reset(&mut self, seed: Option<u64>, observations: &mut [f64]) {
        for (i, (env, row)) in self
            .envs
            .iter_mut()
            .zip(observations.chunks_exact_mut(OBSERVATION))
            .enumerate()
        {
            row.copy_from_slice(&env.reset(seed.map(|s| s.wrapping_add(i as u64))));
        }
        self.ended.fill(false);
    }

    /// One step of every environment with its row of `actions` (`n × action size`).
    pub fn step(&mut self, actions: &[f64], out: VecStepOut<'_>) -> Result<(), BalanceError> {
        let size = self.task().action.size();
        if actions.len() != self.envs.len() * size {
            return Err(BalanceError::ActionSize {
                got: actions.len(),
                expected: self.envs.len() * size,
            });
        }
        // Checked before any environment steps, so a bad value leaves them all as they were.
        if let Some((index, &value)) = actions.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(BalanceError::ActionValue { index, value });
        }
        for (i, env) in self.envs.iter_mut().enumerate() {
            let row = &mut out.observations[i * OBSERVATION..(i + 1) * OBSERVATION];
            if self.ended[i] {
                row.copy_from_slice(&env.reset(None));
                out.rewards[i] = 0.0;
                out.terminated[i] = false;
                out.truncated[i] = false;
                self.ended[i] = false;
                continue;
            }
            let step = env.step(&actions[i * size..(i + 1) * size])?;
            row.copy_from_slice(&step.observation);
            out.rewards[i] = step.reward;
            out.terminated[i] = step.terminated;
            out.truncated[i] = step.truncated;
            self.ended[i] = step.terminated || step.truncated;
        }
        Ok(())
    }
}

/// What `telerun replay --policy` plays: `episodes` episodes of the task, seeded `seed`,
/// `seed + 1`, …, each from `reset(seed + i)`.
#[derive(Debug, Clone)]
pub struct PolicyRequest {
    /// The task (`vary_start` makes the seeds matter).
    pub task: TaskSpec,
    /// The policy file (`telerun.policy/1`); `None`: zero actions, the gait alone.
    pub policy: Option<PathBuf>,
    /// Episodes.
    pub episodes: u32,
    /// The first seed.
    pub seed: u64,
}

/// What the episodes of a [`PolicyRequest`] gave.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PolicyReport {
    /// The policy file, if any.
    pub policy: Option<PathBuf>,
    /// Each episode, in seed order.
    pub episodes: Vec<Rollout>,
    /// Episodes that ran their time without falling.
    pub upright: u32,
    /// The mean distance, m.
    pub distance_m: f64,
    /// The mean speed, m/s.
    pub speed_m_s: f64,
}

/// Plays `request` in Rust (the policy's MLP at 66.6 Hz, no allocation per step).
pub fn play_policy(request: &PolicyRequest) -> Result<PolicyReport, BalanceError> {
    if request.episodes == 0 {
        return Err(BalanceError::NoEpisodes);
    }
    let mut task = BalanceTask::open(&request.task)?;
    let mut policy = request.policy.as_deref().map(Policy::open).transpose()?;
    if let Some(p) = &policy {
        // A policy of one output moves the polar angle (the task's action follows it).
        if p.action_size() == ActionMode::Polar.size() {
            task.action = ActionMode::Polar;
        }
    }
    let mut env = BalanceEnv::new(task)?;
    let episodes = (0..request.episodes)
        .map(|i| {
            let seed = request.seed.wrapping_add(u64::from(i));
            roll_out(&mut env, policy.as_mut(), Some(seed))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let n = episodes.len() as f64;
    Ok(PolicyReport {
        policy: request.policy.clone(),
        upright: episodes.iter().filter(|e| !e.fell).count() as u32,
        distance_m: episodes.iter().map(|e| e.distance_m).sum::<f64>() / n,
        speed_m_s: episodes.iter().map(|e| e.speed_m_s).sum::<f64>() / n,
        episodes,
    })
}
