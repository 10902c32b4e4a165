//! External robots over iceoryx2 (wire format in [`crate::shm::wire`]): [`ShmRobot`] is the
//! loop's side, behind the same [`Robot`] trait as the simulators (a [`LockstepRobot`], which
//! the network's robot shares); [`serve`] is the robot's
//! side, which `telerun robot-sim` runs around a simulator (a real robot's bridge would do the
//! same around its hardware).
//!
//! Lockstep: the robot steps once per command and answers with the state after the step,
//! carrying the command's seq. A command with `joints = 0` is a query: the robot answers with
//! its state without stepping (the loop reads the start pose this way).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ipc, Node};

use crate::robot::{Robot, RobotCommand, RobotError, RobotState};
use crate::shm::wire::{
    robot_command_service, robot_state_service, RobotCommandMsg, RobotStateMsg,
};
use crate::shm::{listener, notifier, publisher, subscriber, ShmError};

/// Waits shorter than this poll for the answer rather than block on the event.
const SPIN_BELOW: Duration = Duration::from_millis(5);

/// The transport under a lockstep robot: sends a command and waits for the state that
/// answers it (the same seq).
pub trait Lockstep {
    /// Sends `message` and waits up to `timeout` for its answer; `None` if none came.
    fn exchange(&mut self, message: RobotCommandMsg, timeout: Duration) -> Option<RobotStateMsg>;
}

/// An external robot behind a [`Lockstep`] transport, as the loop sees it: the same for
/// shared memory ([`ShmRobot`]) and the network (`crate::net::NetRobot`).
pub struct LockstepRobot<L> {
    link: L,
    seq: u64,
    command: RobotCommand,
    state: RobotState,
    period: f64,
    step_timeout: Duration,
}

impl<L: Lockstep> LockstepRobot<L> {
    /// The robot behind `link`, once it answered a query within `first` (`None` if it did
    /// not); each later step waits up to `step_timeout`.
    pub fn connect(link: L, period: f64, first: Duration, step_timeout: Duration) -> Option<Self> {
        let mut robot = Self {
            link,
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
                Some(answer) => break answer,
                None if started.elapsed() >= first => return None,
                None => {}
            }
        };
        robot.step_timeout = step_timeout;
        robot.state = answer.state();
        robot.command = RobotCommand::targets(&robot.state.q_a[..robot.state.joints]);
        Some(robot)
    }

    /// Sends the current command (or a query, `joints` = 0) and waits for its answer.
    fn exchange(&mut self, joints: u32) -> Option<RobotStateMsg> {
        self.seq += 1;
        let mut message = RobotCommandMsg::new(self.seq, &self.command, joints as usize);
        message.joints = joints;
        self.link.exchange(message, self.step_timeout)
    }
}

impl<L: Lockstep> Robot for LockstepRobot<L> {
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

/// An external robot over iceoryx2.
pub type ShmRobot = LockstepRobot<ShmLink>;

/// The shared-memory ports of an external robot.
pub struct ShmLink {
    commands: Publisher<ipc::Service, RobotCommandMsg, ()>,
    command_event: Notifier<ipc::Service>,
    states: Subscriber<ipc::Service, RobotStateMsg, ()>,
    state_event: Listener<ipc::Service>,
    /// The iceoryx2 node the ports belong to (dropped after them).
    _node: Node<ipc::Service>,
}

impl Lockstep for ShmLink {
    fn exchange(&mut self, message: RobotCommandMsg, timeout: Duration) -> Option<RobotStateMsg> {
        if self.commands.send_copy(message).is_err() || self.command_event.notify().is_err() {
            return None;
        }
        let deadline = Instant::now() + timeout;
        loop {
            while let Ok(Some(sample)) = self.states.receive() {
                if sample.seq == message.seq {
                    return Some(*sample);
                }
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            // The event's timed wait has the kernel's timer granularity (a 1 ms timeout can
            // take several): within a tick's budget, poll instead.
            if left < SPIN_BELOW {
                std::hint::spin_loop();
            } else {
                let _ = self.state_event.timed_wait(|_| {}, left);
            }
        }
    }
}

impl ShmRobot {
    /// Connects to robot `name` on a node of its own, waiting up to `first` for it to answer a
    /// query; each later step waits up to `step_timeout` for the answer.
    pub fn open(
        name: &str,
        period: f64,
        first: Duration,
        step_timeout: Duration,
    ) -> Result<Self, ShmError> {
        let node = crate::shm::node()?;
        let command_service = robot_command_service(name);
        let state_service = robot_state_service(name);
        let link = ShmLink {
            commands: publisher(&node, &command_service)?,
            command_event: notifier(&node, &command_service)?,
            states: subscriber(&node, &state_service)?,
            state_event: listener(&node, &state_service)?,
            _node: node,
        };
        Self::connect(link, period, first, step_timeout).ok_or_else(|| ShmError::NoAnswer {
            name: name.to_string(),
            timeout: first,
        })
    }
}

/// Serves `robot` as external robot `name` until `stop` is set: one step per command, the
/// state back after each. `ready` is called once the services exist.
pub fn serve(
    node: &Node<ipc::Service>,
    name: &str,
    robot: &mut dyn Robot,
    stop: &AtomicBool,
    ready: impl FnOnce(),
) -> Result<u64, ShmError> {
    let command_service = robot_command_service(name);
    let state_service = robot_state_service(name);
    let commands: Subscriber<ipc::Service, RobotCommandMsg, ()> =
        subscriber(node, &command_service)?;
    let command_event = listener(node, &command_service)?;
    let states: Publisher<ipc::Service, RobotStateMsg, ()> = publisher(node, &state_service)?;
    let state_event = notifier(node, &state_service)?;
    ready();
    let mut steps = 0;
    let mut status = 0;
    while !stop.load(Ordering::Relaxed) {
        let _ = command_event.timed_wait(|_| {}, Duration::from_millis(50));
        while let Ok(Some(sample)) = commands.receive() {
            let message = *sample;
            if message.joints > 0 && status == 0 {
                robot.command(&message.command());
                if robot.step().is_err() {
                    status = 1;
                }
                steps += 1;
            }
            let answer = RobotStateMsg::new(message.seq, robot.state(), status);
            // A peer gone between its command and our answer is not our failure.
            let _ = states.send_copy(answer);
            let _ = state_event.notify();
        }
    }
    Ok(steps)
}
