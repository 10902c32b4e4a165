//! A robot across the network, lockstep as over shared memory (`crate::shm::robot`): the loop
//! sends a command, the robot steps once and answers with the state carrying the command's
//! seq; a command with `joints = 0` is a query. [`NetRobot`] (from [`open`]) is the loop's
//! side, the same `LockstepRobot` as over shared memory; [`serve`] is the robot's (`telerun
//! robot-sim --zenoh`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use zenoh::Session;

use super::{Inbox, NetError, Outbox};
use crate::robot::Robot;
use crate::shm::robot::{Lockstep, LockstepRobot};
use crate::shm::wire::{
    robot_command_service, robot_state_service, RobotCommandMsg, RobotStateMsg,
};

/// Messages each queue holds: lockstep has one in flight.
const QUEUE: usize = 16;

/// A robot across the network, as the loop sees it.
pub type NetRobot = LockstepRobot<NetLink>;

/// The Zenoh keys of a robot across the network.
pub struct NetLink {
    commands: Outbox<RobotCommandMsg>,
    states: Inbox<RobotStateMsg>,
}

impl Lockstep for NetLink {
    fn exchange(&mut self, message: RobotCommandMsg, timeout: Duration) -> Option<RobotStateMsg> {
        self.commands.push(message, 0.0);
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(arrived) = self.states.pop() {
                if arrived.payload.seq == message.seq {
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

/// Connects to robot `name` through `session`, waiting up to `first` for it to answer a
/// query; each later step waits up to `step_timeout`. Call it on the thread that will step
/// the robot: that thread is woken by the answers.
pub fn open(
    session: &Session,
    name: &str,
    period: f64,
    first: Duration,
    step_timeout: Duration,
) -> Result<NetRobot, NetError> {
    let link = NetLink {
        commands: Outbox::open(session, &robot_command_service(name), QUEUE)?,
        states: Inbox::open(
            session,
            &robot_state_service(name),
            QUEUE,
            Some(std::thread::current()),
        )?,
    };
    LockstepRobot::connect(link, period, first, step_timeout).ok_or_else(|| NetError::NoAnswer {
        name: name.to_string(),
        timeout: first,
    })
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
