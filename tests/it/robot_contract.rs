//! One contract for every `Robot`, written once and instantiated per robot and per transport
//! (as `device_contract.rs` is for devices): the hopper, the biped and the quadruped, each in
//! process, served over shared memory (`shm::robot::serve` on a thread of this process, the
//! loop's side a `ShmRobot`) and over Zenoh (`net::robot::serve` and `net::robot::open` on two
//! sessions joined over loopback TCP). What every robot must give:
//!
//! - the same commands give the same states in process and out of it, bit for bit (the wire
//!   carries every f64 and the simulations are deterministic);
//! - its energy ledger closes (in process: an external robot keeps none) over a scripted
//!   sway of every joint;
//! - a step nobody answers is a timeout error (`RobotError::Unresponsive`), not a hang;
//! - a diverging state (a NaN target) is an error, and the state reported stays the last good
//!   one.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

use bytemuck::bytes_of;
use telerun::config::RobotDescription;
use telerun::net::{NetConfig, Role};
use telerun::robot::sim::simulate;
use telerun::robot::{Robot, RobotCommand, RobotError, RobotState, MAX_JOINTS};
use telerun::shm::robot::ShmRobot;
use telerun::shm::wire::RobotStateMsg;

use crate::common::name;

const ROBOTS: [&str; 3] = ["hopper", "biped", "quadruped"];

/// How long a step may wait for its answer.
const STEP_TIMEOUT: Duration = Duration::from_millis(500);

/// Simulated seconds of the scripted commands.
const SECONDS: f64 = 1.0;

/// Simulated seconds of the sway the ledger is checked over.
const LEDGER_SECONDS: f64 = 3.0;

/// The sway's amplitude, rad.
const AMPLITUDE: f64 = 0.05;

/// A transport a robot can be served over, or none.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Transport {
    InProcess,
    Shm,
    Zenoh,
}

/// A robot under test and, for a served one, the thread that serves it.
struct Rig {
    robot: Box<dyn Robot>,
    server: Option<Server>,
}

struct Server {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<()>,
    /// Held: the Zenoh sessions live as long as the robot is used.
    _sessions: Vec<zenoh::Session>,
}

impl Rig {
    /// Stops the serving thread, if any (the robot stays, unanswered).
    fn stop_server(&mut self) {
        if let Some(server) = self.server.take() {
            server.stop.store(true, Ordering::Relaxed);
            server.thread.join().expect("the serving thread ends");
        }
    }
}

/// A free loopback TCP port (the listener is closed again before Zenoh binds it).
fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    listener.local_addr().unwrap().port()
}

/// A fresh simulation of `robot` on `transport`.
fn rig(robot: &str, transport: Transport) -> Rig {
    let description = RobotDescription::load(robot).unwrap();
    let period = 1.0 / description.control_rate_hz();
    if transport == Transport::InProcess {
        return Rig {
            robot: simulate(&description),
            server: None,
        };
    }
    let service = name(&format!("contract-{robot}-{transport:?}"));
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready) = mpsc::channel();
    let mut sessions = Vec::new();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let served = match transport {
        Transport::Zenoh => {
            let s = NetConfig {
                connect: vec![endpoint.clone()],
                ..NetConfig::default()
            }
            .open(Role::Connect)
            .unwrap();
            sessions.push(s.clone());
            Some(s)
        }
        _ => None,
    };
    let thread = {
        let (stop, service) = (Arc::clone(&stop), service.clone());
        std::thread::spawn(move || {
            let mut sim = simulate(&description);
            let ready = || ready_tx.send(()).unwrap();
            match served {
                Some(session) => {
                    telerun::net::robot::serve(&session, &service, sim.as_mut(), &stop, ready)
                        .unwrap();
                }
                None => {
                    let node = telerun::shm::node().unwrap();
                    telerun::shm::robot::serve(&node, &service, sim.as_mut(), &stop, ready)
                        .unwrap();
                }
            }
        })
    };
    ready
        .recv_timeout(Duration::from_secs(10))
        .expect("the robot is served");
    let first = Duration::from_secs(10);
    let robot: Box<dyn Robot> = match transport {
        Transport::Shm => Box::new(ShmRobot::open(&service, period, first, STEP_TIMEOUT).unwrap()),
        _ => {
            let session = NetConfig {
                listen: vec![endpoint],
                ..NetConfig::default()
            }
            .open(Role::Listen)
            .unwrap();
            sessions.push(session.clone());
            Box::new(
                telerun::net::robot::open(&session, &service, period, first, STEP_TIMEOUT).unwrap(),
            )
        }
    };
    Rig {
        robot,
        server: Some(Server {
            stop,
            thread,
            _sessions: sessions,
        }),
    }
}

/// Every joint swayed by [`AMPLITUDE`] at 1 Hz about where the robot started (the hopper's motors,
/// the others' links: what each commands).
fn sway(robot: &str, start: &RobotState, t: f64) -> RobotCommand {
    let q0 = if robot == "hopper" {
        start.q_a
    } else {
        start.q_u
    };
    let mut q = [0.0; MAX_JOINTS];
    for j in 0..start.joints {
        q[j] = q0[j] + AMPLITUDE * (2.0 * std::f64::consts::PI * t).sin();
    }
    RobotCommand::targets(&q[..start.joints])
}

/// The states of `seconds` of the sway, each as its wire bytes (so that NaNs compare too).
fn run(robot: &str, r: &mut dyn Robot, seconds: f64) -> Vec<Vec<u8>> {
    let start = *r.state();
    let ticks = (seconds / r.period()).round() as usize;
    (0..ticks)
        .map(|_| {
            r.command(&sway(robot, &start, r.state().t - start.t));
            let s = r.step().expect("the sway steps");
            bytes_of(&RobotStateMsg::new(0, s, 0)).to_vec()
        })
        .collect()
}

fn same_states_in_process_and_over(transport: Transport) {
    for robot in ROBOTS {
        let mut here = rig(robot, Transport::InProcess);
        let mut there = rig(robot, transport);
        assert_eq!(
            bytes_of(&RobotStateMsg::new(0, here.robot.state(), 0)),
            bytes_of(&RobotStateMsg::new(0, there.robot.state(), 0)),
            "the {robot}'s first state over {transport:?}"
        );
        let a = run(robot, here.robot.as_mut(), SECONDS);
        let b = run(robot, there.robot.as_mut(), SECONDS);
        assert_eq!(a.len(), b.len());
        let first_difference = a.iter().zip(&b).position(|(x, y)| x != y);
        assert_eq!(
            first_difference, None,
            "the {robot}'s states over {transport:?} part at that tick"
        );
        there.stop_server();
    }
}

#[test]
fn the_same_commands_give_the_same_states_over_shared_memory() {
    same_states_in_process_and_over(Transport::Shm);
}

#[test]
fn the_same_commands_give_the_same_states_over_zenoh() {
    same_states_in_process_and_over(Transport::Zenoh);
}

/// Over the sway the ledger leaves unexplained at most 1 % of the energy that moved: the
/// motor work or the potential energy released, whichever is larger (the biped sinks onto its
/// springs as its ankles sway: the ground and gravity do more work there than its motors).
#[test]
fn every_robots_ledger_closes() {
    for robot in ROBOTS {
        let mut r = rig(robot, Transport::InProcess).robot;
        let before = r.ledger().expect("a simulator keeps a ledger");
        run(robot, r.as_mut(), LEDGER_SECONDS);
        let balance = r.ledger().unwrap().since(&before);
        let moved = balance.motor_work.abs().max(balance.potential.abs());
        assert!(moved > 0.1, "the {robot} moved: {balance:?}");
        let share = balance.residual().abs() / moved;
        assert!(
            share <= 0.01,
            "the {robot}'s ledger: {share:.4} unexplained, {balance:?}"
        );
        eprintln!("{robot}: {share:.5} of {moved:.3} J unexplained");
    }
}

/// A robot whose server has stopped leaves the step unanswered: an error within the step's
/// timeout, naming the command.
#[test]
fn an_unanswered_step_is_a_timeout_error() {
    for transport in [Transport::Shm, Transport::Zenoh] {
        for robot in ROBOTS {
            let mut rig = rig(robot, transport);
            rig.robot.step().expect("a served robot steps");
            rig.stop_server();
            let started = std::time::Instant::now();
            match rig.robot.step() {
                Err(RobotError::Unresponsive { seq, waited }) => {
                    assert!(seq > 1, "{seq}");
                    assert_eq!(waited, STEP_TIMEOUT);
                }
                other => panic!("the {robot} over {transport:?}: {other:?}"),
            }
            assert!(started.elapsed() >= STEP_TIMEOUT);
        }
    }
}

/// A NaN target makes every robot diverge: an error, in process and out, and the state it
/// reports stays the last good one.
#[test]
fn a_diverging_state_is_an_error() {
    for transport in [Transport::InProcess, Transport::Shm, Transport::Zenoh] {
        for robot in ROBOTS {
            let mut rig = rig(robot, transport);
            let good = *rig.robot.step().expect("a first step");
            let joints = rig.robot.joints();
            rig.robot
                .command(&RobotCommand::targets(&[f64::NAN; MAX_JOINTS][..joints]));
            let diverged = (0..100).find_map(|_| rig.robot.step().err());
            assert!(
                matches!(diverged, Some(RobotError::Diverged { .. })),
                "the {robot} over {transport:?}: {diverged:?}"
            );
            let last = *rig.robot.state();
            assert!(last.t >= good.t && last.t.is_finite(), "{last:?}");
            assert!(
                last.q_u[..joints].iter().all(|q| q.is_finite()),
                "the {robot} over {transport:?} reports {last:?}"
            );
            rig.stop_server();
        }
    }
}
