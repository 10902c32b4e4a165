//! One contract for every `Device` whose far end a test can drive, written once and run for
//! each implementation (in the manner of iceoryx2's `publisher_tests.rs`): the device and the
//! far end of its transport (what a bridge, a relay or a real device does on the operator's
//! side) in a [`Rig`], the loop's tick (`Teleop::tick`, the simulated hopper, an omega.3, 1 kHz)
//! between them. What every device must give:
//!
//! - live poses in → forces out, finite and never above the rated 12 N;
//! - silence → zero force at the far end, once the omega.3's 3 ms timeout has passed;
//! - a non-finite pose is rejected: counted, never mapped, the targets held;
//! - a far end that goes away and comes back (a bridge restarted) is picked up again.
//!
//! Instantiated for the shared-memory device (`ShmDevice` against an iceoryx2 far end in this
//! process) and for a device behind a simulated delayed channel (`Delayed` over it, 5 ticks
//! each way, the passivity controllers on). Not here: the virtual device, whose poses come
//! from its own simulated handle (finite and in its workspace by construction; its operators
//! are tested in `devices.rs`), and the network device, whose far end is a `telerun relay`
//! process (the same rules over Zenoh are tested across namespaces in `net.rs`).

use nalgebra::Vector3;
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::device::delayed::Delayed;
use telerun::device::Device;
use telerun::robot::sim::simulate;
use telerun::robot::{Robot, RobotCommand};
use telerun::shm::wire::{device_force_service, device_pose_service, DeviceForce, DevicePose};
use telerun::shm::{node, publisher, subscriber, ShmDevice};
use telerun::teleop::tick::Teleop;

use iceoryx2::prelude::*;

/// A force as it arrived at the far end: the force, N, and whether it is enabled.
type Arrived = (Vector3<f64>, bool);

/// The far end of a device's transport.
trait FarEnd {
    /// Sends pose `seq` at `position` (m, in Ω).
    fn pose(&mut self, seq: u64, position: [f64; 3]);
    /// The forces that arrived since the last call: the force, N, and whether it is enabled
    /// (a bridge turns the device's motors off when it is not).
    fn forces(&mut self) -> Vec<Arrived>;
    /// Goes away and comes back, as a restarted bridge does.
    fn restart(&mut self);
}

/// A device under test and the far end of its transport.
struct Rig {
    device: Box<dyn Device>,
    far: Box<dyn FarEnd>,
    /// Held: the device's iceoryx2 node lives as long as its ports do.
    _node: Node<ipc::Service>,
}

/// An iceoryx2 bridge in this process: the services a bridge process opens.
struct ShmFar {
    /// Held: the ports' node lives as long as they do.
    _node: Node<ipc::Service>,
    name: String,
    poses: iceoryx2::port::publisher::Publisher<ipc::Service, DevicePose, ()>,
    forces: iceoryx2::port::subscriber::Subscriber<ipc::Service, DeviceForce, ()>,
}

impl ShmFar {
    fn open(node: Node<ipc::Service>, name: &str) -> Self {
        Self {
            poses: publisher(&node, &device_pose_service(name)).unwrap(),
            forces: subscriber(&node, &device_force_service(name)).unwrap(),
            name: name.to_string(),
            _node: node,
        }
    }
}

impl FarEnd for ShmFar {
    fn pose(&mut self, seq: u64, position: [f64; 3]) {
        self.poses
            .send_copy(DevicePose {
                seq,
                position,
                ..DevicePose::default()
            })
            .unwrap();
    }

    fn forces(&mut self) -> Vec<Arrived> {
        let mut out = Vec::new();
        while let Ok(Some(sample)) = self.forces.receive() {
            let f: &DeviceForce = &sample;
            out.push((Vector3::from(f.force), f.enable != 0));
        }
        out
    }

    fn restart(&mut self) {
        // A new bridge's ports on a node of its own; the old ones close as it replaces them.
        let name = self.name.clone();
        *self = Self::open(node().unwrap(), &name);
    }
}

fn shm_rig(tag: &str) -> Rig {
    let name = format!("contract-{tag}-{}", std::process::id());
    let device_node = node().unwrap();
    Rig {
        device: Box::new(ShmDevice::open(&device_node, &name).unwrap()),
        far: Box::new(ShmFar::open(node().unwrap(), &name)),
        _node: device_node,
    }
}

fn delayed_rig(tag: &str) -> Rig {
    let inner = shm_rig(tag);
    let model = DeviceDescription::load("omega3").unwrap();
    Rig {
        device: Box::new(Delayed::new(
            inner.device,
            (5, 5),
            0.001,
            true,
            model.force_limit(),
        )),
        far: inner.far,
        _node: inner._node,
    }
}

/// The rig with the loop around it: the hopper simulated, one omega.3, 1 kHz.
struct Bench {
    far: Box<dyn FarEnd>,
    _node: Node<ipc::Service>,
    teleop: Teleop,
    robot: Box<dyn Robot>,
    devices: Vec<Box<dyn Device>>,
    tick: u64,
    seq: u64,
    rated: f64,
}

impl Bench {
    fn new(rig: Rig) -> Self {
        let description = RobotDescription::load("hopper").unwrap();
        let model = DeviceDescription::load("omega3").unwrap();
        let robot = simulate(&description);
        let start = RobotCommand::targets(&robot.state().q_a[..2]);
        let teleop = Teleop::new(&description, std::slice::from_ref(&model), start).unwrap();
        Self {
            far: rig.far,
            _node: rig._node,
            teleop,
            robot,
            devices: vec![rig.device],
            tick: 0,
            seq: 0,
            rated: model.rated_force_n,
        }
    }

    /// `ticks` ticks; before each the far end sends `pose` if given. The forces rendered at
    /// the far end meanwhile, and the targets commanded.
    fn run(&mut self, ticks: u64, pose: Option<[f64; 3]>) -> (Vec<Arrived>, Vec<[f64; 2]>) {
        let mut forces = Vec::new();
        let mut targets = Vec::new();
        for _ in 0..ticks {
            if let Some(p) = pose {
                self.seq += 1;
                self.far.pose(self.seq, p);
            }
            let t = self.tick as f64 * 0.001;
            let sample = self
                .teleop
                .tick(t, 0.001, &mut self.devices, self.robot.as_mut())
                .unwrap();
            self.tick += 1;
            targets.push([sample.q_da[0], sample.q_da[1]]);
            forces.extend(self.far.forces());
        }
        (forces, targets)
    }
}

/// The handle pressed down 6 cm: the foot pushed into the ground, a force to feel.
const PRESSED: [f64; 3] = [0.01, 0.0, -0.06];

/// The contract, for one implementation.
fn contract(make: fn(&str) -> Rig, tag: &str) {
    let mut bench = Bench::new(make(tag));
    // Live: forces arrive, finite, within the rated force, and some of them felt.
    let (forces, _) = bench.run(1500, Some(PRESSED));
    assert!(forces.len() > 1400, "{tag}: {} forces", forces.len());
    for (f, _) in &forces {
        assert!(f.iter().all(|v| v.is_finite()), "{tag}: {f:?}");
        assert!(f.norm() <= bench.rated + 1e-9, "{tag}: |f| = {}", f.norm());
    }
    assert!(
        forces.iter().any(|(f, on)| *on && f.norm() > 0.5),
        "{tag}: no force felt while pressing"
    );
    // Silence: past the timeout (3 ms) and the channel's own delay, only zero force with
    // enable off arrives.
    let (forces, held) = bench.run(100, None);
    assert!(forces.len() >= 90, "{tag}: the loop goes on sending");
    assert!(
        forces[20..].iter().all(|(f, on)| !on && f.norm() == 0.0),
        "{tag}: force while stale: {:?}",
        &forces[20..25]
    );
    assert!(
        held.windows(2).all(|w| w[0] == w[1]),
        "{tag}: targets moved while stale"
    );
    // A non-finite pose: rejected, counted, never mapped.
    let (_, rejected_before) = bench.teleop.totals();
    let (forces, targets) = bench.run(20, Some([f64::NAN, 0.0, -0.06]));
    let (_, rejected) = bench.teleop.totals();
    assert!(rejected > rejected_before, "{tag}: NaN poses not rejected");
    assert!(targets.iter().flatten().all(|q| q.is_finite()), "{tag}");
    assert!(
        forces.iter().all(|(f, on)| !on && f.norm() == 0.0),
        "{tag}: force for a NaN pose"
    );
    // The far end restarts: picked up, forces felt again.
    bench.far.restart();
    let (forces, _) = bench.run(1000, Some(PRESSED));
    assert!(
        forces
            .iter()
            .rev()
            .take(200)
            .all(|(f, on)| *on && f.norm() > 0.5),
        "{tag}: not picked up after a restart"
    );
}

#[test]
fn the_shared_memory_device_keeps_the_contract() {
    contract(shm_rig, "shm");
}

#[test]
fn a_delayed_device_keeps_the_contract() {
    contract(delayed_rig, "delayed");
}
