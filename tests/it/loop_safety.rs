//! Safety of the loop, in process: stale devices, rejected poses, force limits.

use std::cell::RefCell;
use std::rc::Rc;

use nalgebra::Vector3;
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::device::{Device, DeviceSample, ForceCommand};
use telerun::robot::sim::simulate;
use telerun::robot::RobotCommand;
use telerun::teleop::tick::Teleop;

type PoseScript = Box<dyn FnMut(u64) -> Option<Vector3<f64>>>;

/// A device whose poses come from a closure of the tick index (`None`: nothing arrives) and
/// which logs every force it is sent.
struct Scripted {
    pose: PoseScript,
    tick: u64,
    log: Rc<RefCell<Vec<ForceCommand>>>,
}

impl Device for Scripted {
    fn poll(&mut self) -> Option<DeviceSample> {
        let tick = self.tick;
        self.tick += 1;
        (self.pose)(tick).map(|position| DeviceSample {
            seq: tick,
            position,
            ..DeviceSample::default()
        })
    }

    fn send(&mut self, command: &ForceCommand) {
        self.log.borrow_mut().push(*command);
    }
}

/// What a run of the hopper with one scripted device did, tick by tick.
struct Run {
    q_da: Vec<[f64; 2]>,
    forces: Vec<ForceCommand>,
    stale: u64,
    rejected: u64,
    rated: f64,
}

/// The loop time of tick `i` at 1 kHz, every deadline met.
fn on_time(i: u64) -> f64 {
    i as f64 * 0.001
}

/// Runs the hopper at 1 kHz for `ticks` with one scripted omega.3, tick `i` at loop time
/// `clock(i)` (a wall-clock loop that wakes late skips deadlines: its time jumps).
fn drive(ticks: u64, pose: PoseScript, clock: fn(u64) -> f64) -> Run {
    let robot = RobotDescription::load("hopper").unwrap();
    let model = DeviceDescription::load("omega3").unwrap();
    let mut sim = simulate(&robot);
    let start = RobotCommand::targets(&sim.state().q_a[..2]);
    let mut teleop = Teleop::new(&robot, std::slice::from_ref(&model), start).unwrap();
    let log = Rc::new(RefCell::new(Vec::new()));
    let mut devices: Vec<Box<dyn Device>> = vec![Box::new(Scripted {
        pose,
        tick: 0,
        log: Rc::clone(&log),
    })];
    let mut q_da = Vec::new();
    for i in 0..ticks {
        let sample = teleop
            .tick(clock(i), 0.001, &mut devices, sim.as_mut())
            .unwrap();
        q_da.push([sample.q_da[0], sample.q_da[1]]);
    }
    let (stale, rejected) = teleop.totals();
    let forces = log.borrow().clone();
    Run {
        q_da,
        forces,
        stale,
        rejected,
        rated: model.rated_force_n,
    }
}

fn step(q: &[[f64; 2]], i: usize) -> f64 {
    (q[i][0] - q[i - 1][0])
        .abs()
        .max((q[i][1] - q[i - 1][1]).abs())
}

/// The device sends poses for 1 s, falls silent for 0.5 s, and comes back 4 cm away. With the
/// omega.3's 3 ms timeout: the force stays on for the 3 ticks after the last pose, then is zero
/// with enable off; the robot's targets stay exactly as they were; when the poses return, the
/// targets move over RESUME_S = 0.2 s instead of jumping (the jump would be ≈ 0.17 rad: the
/// leg turned to put the foot 4 cm further forward).
#[test]
fn a_silent_device_gets_zero_force_and_the_robot_holds_then_resumes_smoothly() {
    let before = Vector3::new(-0.02, 0.0, -0.01);
    let after = Vector3::new(0.02, 0.0, -0.01);
    let run = drive(
        2000,
        Box::new(move |i| match i {
            0..1000 => Some(before),
            1000..1500 => None,
            _ => Some(after),
        }),
        on_time,
    );
    for (i, f) in run.forces.iter().enumerate().take(1500).skip(1000) {
        if i < 1003 {
            assert!(f.enable, "tick {i}: force off within the timeout");
        } else {
            assert!(!f.enable && f.force == Vector3::zeros(), "tick {i}: {f:?}");
        }
    }
    assert_eq!(run.stale, 497, "stale ticks: 1003..1500");
    let held = run.q_da[999];
    assert!(
        run.q_da[1000..1500].iter().all(|q| *q == held),
        "the target moved while stale"
    );
    let jump = (run.q_da[1999][0] - held[0]).abs();
    assert!(jump > 0.1, "the test needs a large move: {jump} rad");
    let worst = (1500..2000).map(|i| step(&run.q_da, i)).fold(0.0, f64::max);
    assert!(
        worst < jump / 50.0,
        "resumed with a step of {worst} rad (full move {jump} rad)"
    );
    assert!(run.forces[1500..].iter().all(|f| f.enable));
}

/// The loop itself wakes 6 ms late at tick 1000 (five deadlines skipped, longer than the
/// omega.3's 3 ms timeout) and the handle has moved 4 cm meanwhile. The pose it then reads is
/// fresh, so nothing is stale and the force stays on, but the loop did not hear from the device
/// for longer than the timeout: the targets blend over RESUME_S as after a silent device.
/// On time, the same 4 cm move between two ticks is followed at once.
#[test]
fn a_late_loop_blends_the_move_it_missed() {
    let before = Vector3::new(-0.02, 0.0, -0.01);
    let after = Vector3::new(0.02, 0.0, -0.01);
    let pose = || -> PoseScript { Box::new(move |i| Some(if i < 1000 { before } else { after })) };
    let late = drive(2000, pose(), |i| on_time(if i < 1000 { i } else { i + 6 }));
    assert_eq!(late.stale, 0);
    assert!(late.forces.iter().all(|f| f.enable));
    let held = late.q_da[999];
    let jump = (late.q_da[1999][0] - held[0]).abs();
    assert!(jump > 0.1, "the test needs a large move: {jump} rad");
    let worst = (1000..2000)
        .map(|i| step(&late.q_da, i))
        .fold(0.0, f64::max);
    assert!(
        worst < jump / 50.0,
        "resumed with a step of {worst} rad (full move {jump} rad)"
    );
    let on_time = drive(2000, pose(), on_time);
    assert!(
        step(&on_time.q_da, 1000) > 0.9 * jump,
        "on time the move is followed in one tick"
    );
}

/// Non-finite poses and poses outside the device's workspace are rejected and counted, and
/// never reach the mapping: once the start-up blend is over (RESUME_S), the target stays
/// where the last good pose put it.
#[test]
fn bad_poses_are_rejected_and_never_mapped() {
    let good = Vector3::new(0.01, 0.0, -0.02);
    let run = drive(
        500,
        Box::new(move |i| match i {
            300 => Some(Vector3::new(f64::NAN, 0.0, 0.0)),
            350 => Some(Vector3::new(0.0, f64::INFINITY, 0.0)),
            400 => Some(Vector3::new(0.5, 0.0, 0.0)),
            450 => Some(Vector3::new(0.0, 0.0, -0.2)),
            _ => Some(good),
        }),
        on_time,
    );
    assert_eq!(run.rejected, 4);
    for i in [300, 350, 400, 450] {
        assert_eq!(run.q_da[i], run.q_da[i - 1], "tick {i} moved the target");
        assert!(run.forces[i].force.iter().all(|v| v.is_finite()));
    }
}

/// Whatever the device does — here random poses all over and beyond its workspace, with
/// non-finite ones mixed in — every force sent is finite and within the rated force.
#[test]
fn every_force_sent_is_finite_and_within_the_rated_force() {
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut uniform = move || {
        // xorshift64*: a fixed, reproducible sequence.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    };
    let run = drive(
        5000,
        Box::new(move |i| {
            let p = Vector3::from_fn(|_, _| 0.2 * (uniform() - 0.5));
            match i % 97 {
                0 => Some(Vector3::new(f64::NAN, 0.0, 0.0)),
                1 => None,
                _ => Some(p),
            }
        }),
        on_time,
    );
    assert_eq!(run.forces.len(), 5000);
    for (i, f) in run.forces.iter().enumerate() {
        assert!(f.force.iter().all(|v| v.is_finite()), "tick {i}: {f:?}");
        assert!(
            f.force.norm() <= run.rated * (1.0 + 1e-12),
            "tick {i}: {} N",
            f.force.norm()
        );
    }
    assert!(
        run.rejected > 100,
        "the random poses should often leave the workspace"
    );
}

/// Regression: a rejected pose still reached the feedback law (the loop used the polled
/// position instead of the guard's last valid one), which refused the NaN and counted the pose
/// twice.
#[test]
fn a_rejected_pose_does_not_reach_the_feedback() {
    let run = drive(
        20,
        Box::new(|i| match i {
            10 => Some(Vector3::new(f64::NAN, 0.0, 0.0)),
            _ => Some(Vector3::new(0.0, 0.0, -0.01)),
        }),
        on_time,
    );
    assert_eq!(run.rejected, 1);
    assert!(run.forces[10].enable, "the last valid pose is still fresh");
}

/// A device whose forces fail to send from the 41st on, as a transport that broke would: the
/// loop runs on and its report counts each failure.
struct Lossy {
    pose: Vector3<f64>,
    sent: u64,
    errors: u64,
}

impl Device for Lossy {
    fn poll(&mut self) -> Option<DeviceSample> {
        Some(DeviceSample {
            seq: self.sent,
            position: self.pose,
            ..DeviceSample::default()
        })
    }

    fn send(&mut self, _command: &ForceCommand) {
        self.sent += 1;
        if self.sent > 40 {
            self.errors += 1;
        }
    }

    fn transport_errors(&self) -> u64 {
        self.errors
    }
}

#[test]
fn a_devices_transport_errors_reach_the_loop_report() {
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    use telerun::teleop::clock::SimClock;
    use telerun::teleop::runner::Loop;
    use telerun::teleop::stats::LiveStats;
    let robot = RobotDescription::load("hopper").unwrap();
    let model = DeviceDescription::load("omega3").unwrap();
    let sim = simulate(&robot);
    let start = RobotCommand::targets(&sim.state().q_a[..2]);
    let teleop = Teleop::new(&robot, std::slice::from_ref(&model), start).unwrap();
    let outcome = Loop {
        teleop,
        devices: vec![Box::new(Lossy {
            pose: Vector3::zeros(),
            sent: 0,
            errors: 0,
        })],
        robot: sim,
        clock: Box::new(SimClock::new(1000.0)),
        queue: None,
        stop: Arc::new(AtomicBool::new(false)),
        live: Arc::new(LiveStats::default()),
        duration: Some(0.1),
    }
    .run();
    assert!(outcome.error.is_none());
    let ticks = outcome.report.ticks;
    assert_eq!(ticks, 100);
    // Every tick sends one force and the release at the end one more: 101 sends, 61 failed.
    assert_eq!(outcome.report.device_errors, 61);
}
