//! A robot across the network, lockstep as over shared memory (`crate::shm::robot`): the loop
//! sends a command, the robot steps once and answers with the state carrying the command's
//! seq; a command with `joints = 0` is a query. [`NetRobot`] is the loop's side, [`serve`]
//! the robot's (`telerun robot-sim --zenoh`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use zenoh::Session;

use super::{Inbox, NetError, Outbox};
use crate::robot::{Robot, RobotCommand, RobotError, RobotState};
use crate::shm::wire::{
    robot_command_service, robot_state_service, RobotCommandMsg, RobotStateMsg,
};

/// Messages each queue holds: lockstep has one in flight.
const QUEUE: usize = 16;

/// The loop's handle on a robot across the network.
pub struct NetRobot {
    commands: Outbox<RobotCommandMsg>,
    states: Inbox<RobotStateMsg>,
    seq: u64,
    command: RobotCommand,
    state: RobotState,
    period: f64,
    step_timeout: Duration,
}

impl NetRobot {
    /// Connects to robot `name` through `session`, waiting up to `first` for it to answer a
    /// query; each later step waits up to `step_timeout`. Call it on the thread that will
    /// step the robot: that thread is woken by the answers.
    pub fn open(
        session: &Session,
        name: &str,
        period: f64,
        first: Duration,
        step_timeout: Duration,
    ) -> Result<Self, NetError> {
        let mut robot = Self {
            commands: Outbox::open(session, &robot_command_service(name), QUEUE)?,
            states: Inbox::open(
                session,
                &robot_state_service(name),
                QUEUE,
                Some(std::thread::current()),
            )?,
            seq: 0,
            command: RobotCommand::targets(&[]),
            state: RobotState::default(),
            period,
            // Queries are repeated: one sent before the robot subscribed is lost.
            step_timeout: Duration::from_millis(50),
        };
        let started = Instant::now();
        let answer = loop {
            match robot.exchange(0) {
                Some(answer) => break Some(answer),
                None if started.elapsed() >= first => break None,
                None => {}
            }
        };
        robot.step_timeout = step_timeout;
        let state = answer.ok_or_else(|| NetError::NoAnswer {
            name: name.to_string(),
            timeout: first,
        })?;
        robot.state = state.state();
        robot.command = RobotCommand::targets(&robot.state.q_a[..robot.state.joints]);
        Ok(robot)
    }

    /// Sends the current command (or a query, `joints` = 0) and waits for its answer.
    fn exchange(&mut self, joints: u32) -> Option<RobotStateMsg> {
        self.seq += 1;
        let mut message = RobotCommandMsg::new(self.seq, &self.command, joints as usize);
        message.joints = joints;
        self.commands.push(message, 0.0);
        let deadline = Instant::now() + self.step_timeout;
        loop {
            while let Some(arrived) = self.states.pop() {
                if arrived.payload.seq == self.seq {
                    return Some(arrived.payload);
                }
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            std::thread::park_timeout(left);
        }
    }
}

impl Robot for NetRobot {
    fn joints(&self) -> usize {
        self.state.joints
    }

    fn period(&self) -> f64 {
        self.period
    }

    fn command(&mut self, command: &RobotCommand) {
        self.command = *command;
    }

    fn step(&mut self) -> Result<&RobotState, RobotError> {
        let joints = self.state.joints as u32;
        match self.exchange(joints) {
            Some(answer) if answer.status == 0 => {
                self.state = answer.state();
                Ok(&self.state)
            }
            Some(answer) => Err(RobotError::Diverged {
                tick: self.seq,
                t: answer.t,
                quantity: "external robot",
                value: f64::NAN,
            }),
            None => Err(RobotError::Unresponsive {
                seq: self.seq,
                waited: self.step_timeout,
            }),
        }
    }

    fn state(&self) -> &RobotState {
        &self.state
    }
}

/// Serves `robot` as robot `name` through `session` until `stop` is set: one step per
/// command, the state back after each. `ready` is called once the keys are declared.
pub fn serve(
    session: &Session,
    name: &str,
    robot: &mut dyn Robot,
    stop: &AtomicBool,
    ready: impl FnOnce(),
) -> Result<u64, NetError> {
    let commands: Inbox<RobotCommandMsg> = Inbox::open(
        session,
        &robot_command_service(name),
        QUEUE,
        Some(std::thread::current()),
    )?;
    let states: Outbox<RobotStateMsg> = Outbox::open(session, &robot_state_service(name), QUEUE)?;
    ready();
    let mut steps = 0;
    let mut status = 0;
    while !stop.load(Ordering::Relaxed) {
        while let Some(arrived) = commands.pop() {
            let message = arrived.payload;
            if message.joints > 0 && status == 0 {
                robot.command(&message.command());
                if robot.step().is_err() {
                    status = 1;
                }
                steps += 1;
            }
            states.push(RobotStateMsg::new(message.seq, robot.state(), status), 0.0);
        }
        std::thread::park_timeout(Duration::from_millis(50));
    }
    Ok(steps)
}
