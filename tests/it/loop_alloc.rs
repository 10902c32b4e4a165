//! The control tick allocates nothing: a counting allocator counts every allocation the loop
//! thread makes during 2 000 ticks after a warm-up.
//!
//! Two set-ups: the virtual device with the in-process simulated hopper, whose rapier2d step
//! does allocate (six small blocks per physics step, rapier's own bookkeeping) and is
//! therefore excluded by a wrapper; and the shared-memory path end to end — a shm device and a
//! shm robot served by threads of this process — where the only allocations are iceoryx2's
//! own, one per published sample. A learned policy's action (`telerun replay --policy`, at
//! 66.6 Hz inside the balance task's steps) allocates nothing either.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use telerun::config::{DeviceDescription, RobotDescription};
use telerun::device::operator::Script;
use telerun::device::virtual_device::{Drive, Hand, VirtualDevice};
use telerun::device::Device;
use telerun::kinematics::Side;
use telerun::robot::sim::{simulate, HopperSim};
use telerun::robot::{Robot, RobotCommand, RobotError, RobotState};
use telerun::shm::emulator;
use telerun::shm::robot::{serve, ShmRobot};
use telerun::shm::{node, ShmDevice};
use telerun::teleop::tick::Teleop;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static COUNT_HERE: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if COUNT_HERE.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator unchanged; counting touches only an atomic and a
// const-initialised thread-local, neither of which allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Counts the allocations `f` makes on this thread.
fn allocations_in(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNT_HERE.with(|c| c.set(true));
    f();
    COUNT_HERE.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

/// A robot whose step is not counted (rapier allocates inside it).
struct Uncounted<R: Robot>(R);

impl<R: Robot> Robot for Uncounted<R> {
    fn joints(&self) -> usize {
        self.0.joints()
    }
    fn period(&self) -> f64 {
        self.0.period()
    }
    fn command(&mut self, command: &RobotCommand) {
        self.0.command(command);
    }
    fn step(&mut self) -> Result<&RobotState, RobotError> {
        let counting = COUNT_HERE.with(|c| c.replace(false));
        let result = self.0.step();
        COUNT_HERE.with(|c| c.set(counting));
        result
    }
    fn state(&self) -> &RobotState {
        self.0.state()
    }
}

/// Runs 500 ticks of warm-up, then counts the allocations of 2000 more; every tick must find
/// device 0 live.
fn count_ticks(tick: &mut dyn FnMut(u64) -> Result<bool, RobotError>) -> u64 {
    for i in 0..500 {
        assert_eq!(tick(i), Ok(true));
    }
    allocations_in(|| {
        for i in 500..2500 {
            assert_eq!(tick(i), Ok(true));
        }
    })
}

#[test]
fn the_tick_allocates_nothing_with_a_virtual_device() {
    let robot = RobotDescription::load("hopper").unwrap();
    let RobotDescription::Hopper(d) = &robot else {
        unreachable!("hopper.toml is a hopper")
    };
    let model = DeviceDescription::load("omega3").unwrap();
    let mut sim = Uncounted(HopperSim::new(d));
    let start = RobotCommand::targets(&sim.state().q_a[..2]);
    let mut teleop = Teleop::new(&robot, std::slice::from_ref(&model), start).unwrap();
    let script = Script::preset(telerun::config::robot::RobotKind::Hopper, Side::Left);
    let mut devices: Vec<Box<dyn Device>> = vec![Box::new(VirtualDevice::new(
        &model,
        Box::new(script),
        Drive::Hand(Hand::default()),
        0.001,
    ))];
    let counted = count_ticks(&mut |i| {
        teleop
            .tick(i as f64 * 0.001, 0.001, &mut devices, &mut sim)
            .map(|s| s.device[0].live)
    });
    assert_eq!(counted, 0, "{counted} allocations in 2000 ticks");
}

/// The quadruped's two drives, each on virtual devices and the in-process simulation (its
/// rapier3d step uncounted): the leg pairs (mapping, IK, the support polygon's signals) and
/// the one device steering the CPG network (its Euler steps, IK, the margin's gradient).
#[test]
fn the_quadrupeds_ticks_allocate_nothing() {
    use telerun::config::quadruped::{DriveMode, QuadrupedDescription};
    use telerun::robot::sim::quadruped::QuadrupedRobot;
    for drive in [DriveMode::Pairs, DriveMode::Cpg] {
        let mut d = QuadrupedDescription::load("quadruped").unwrap();
        d.mapping.drive = drive;
        let model = DeviceDescription::load("omega3").unwrap();
        let mut sim = Uncounted(QuadrupedRobot::new(&d));
        let robot = RobotDescription::Quadruped(Box::new(d));
        let start = RobotCommand::targets(&sim.state().q_u);
        let models = vec![model.clone(); robot.devices()];
        let mut teleop = Teleop::new(&robot, &models, start).unwrap();
        let mut devices: Vec<Box<dyn Device>> = (0..robot.devices())
            .map(|pair| -> Box<dyn Device> {
                Box::new(VirtualDevice::new(
                    &model,
                    Box::new(Script::trot(pair)),
                    Drive::Hand(Hand::default()),
                    0.001,
                ))
            })
            .collect();
        let counted = count_ticks(&mut |i| {
            teleop
                .tick(i as f64 * 0.001, 0.001, &mut devices, &mut sim)
                .map(|s| s.device[0].live)
        });
        assert_eq!(counted, 0, "{drive:?}: {counted} allocations in 2000 ticks");
    }
}

#[test]
fn the_tick_allocates_nothing_over_shared_memory() {
    let stop = Arc::new(AtomicBool::new(false));
    let name = format!("alloc-{}", std::process::id());
    let robot = RobotDescription::load("hopper").unwrap();
    let served = {
        let (stop, name, robot) = (stop.clone(), name.clone(), robot.clone());
        std::thread::spawn(move || {
            let node = node().unwrap();
            let mut sim = simulate(&robot);
            serve(&node, &name, sim.as_mut(), &stop, || {}).unwrap()
        })
    };
    let bridge = {
        let (stop, name) = (stop.clone(), name.clone());
        std::thread::spawn(move || {
            let node = node().unwrap();
            emulator::run(
                &node,
                &name,
                1000.0,
                None,
                emulator::Pattern::Circle,
                &stop,
                || {},
            )
            .unwrap()
        })
    };
    let node = node().unwrap();
    let model = DeviceDescription::load("omega3").unwrap();
    let mut shm_robot = ShmRobot::open(
        &name,
        0.001,
        Duration::from_secs(10),
        Duration::from_secs(1),
    )
    .unwrap();
    let start = RobotCommand::targets(&shm_robot.state().q_a[..2]);
    let mut teleop = Teleop::new(&robot, &[model], start).unwrap();
    let mut devices: Vec<Box<dyn Device>> = vec![Box::new(ShmDevice::open(&node, &name).unwrap())];
    let mut live = 0;
    let mut run = |from: u64, to: u64, live: &mut u64| {
        for i in from..to {
            let sample = teleop
                .tick(i as f64 * 0.001, 0.001, &mut devices, &mut shm_robot)
                .unwrap();
            *live += u64::from(sample.device[0].live);
            std::thread::sleep(Duration::from_micros(500));
        }
    };
    run(0, 500, &mut live);
    let counted = allocations_in(|| run(500, 2500, &mut live));
    stop.store(true, Ordering::Relaxed);
    served.join().unwrap();
    bridge.join().unwrap();
    assert!(live > 2000, "the shm device was live in only {live} ticks");
    // iceoryx2 0.10 allocates one small block per published sample (the shared state of the
    // loaned chunk, `ChunkMutSharedState`); a tick publishes two (the force, the robot
    // command). Anything of telerun's own would show above that.
    assert_eq!(
        counted,
        2 * 2000,
        "{counted} allocations in 2000 ticks over shared memory"
    );
}

#[test]
fn a_policy_acts_without_allocating() {
    let dir = std::env::temp_dir().join(format!("telerun-alloc-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.safetensors");
    let hidden = vec![vec![0.01f32; 17]; 64];
    let layers = [
        (hidden, vec![0.0; 64]),
        (vec![vec![0.01f32; 64]; 64], vec![0.0; 64]),
        (vec![vec![0.01f32; 64]; 2], vec![0.0; 2]),
    ];
    crate::balance::policy_file(&path, &layers, "telerun.policy/1");
    let mut policy = telerun::policy::Policy::open(&path).unwrap();
    let observation = [0.5; 17];
    let mut action = [0.0; 2];
    policy.act(&observation, &mut action).unwrap();
    let counted = allocations_in(|| {
        for _ in 0..1000 {
            policy.act(&observation, &mut action).unwrap();
        }
    });
    assert_eq!(counted, 0, "{counted} allocations in 1000 actions");
    std::fs::remove_dir_all(&dir).unwrap();
}
