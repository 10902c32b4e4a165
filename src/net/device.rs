//! A haptic device across the network: [`NetDevice`] on the loop's machine, [`relay`] on the
//! operator's, between the device's shared-memory bridge (unchanged: the C and Python bridges
//! of `devices/`) and Zenoh.
//!
//! The relay owns the channel's operator port, the loop's device its robot port
//! ([`crate::passivity`]). The relay renders zero force when no force has arrived for its
//! timeout (the device's `stale_timeout_s`), so a cut link leaves the operator with nothing
//! pushing; the loop's guard makes the device stale on its side, holds the robot's target and
//! blends back in when poses return, as for any device.
//!
//! [`Impairment`] puts a network emulator into the relay's path: delay, jitter and loss in
//! both directions, seeded, for tests and for training operators under delay.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng as _};
use serde::Serialize;
use zenoh::Session;

use super::{Arrived, Inbox, NetError, Outbox};
use crate::device::{Device, DeviceSample, ForceCommand, LinkReport};
use crate::feedback::ForceLimit;
use crate::passivity::{Energies, OperatorPort, RobotPort};
use crate::shm::wire::{
    device_force_service, device_pose_service, DeviceForce, DevicePose, NetTrailer,
};
use crate::shm::{ShmDevice, ShmError};
use crate::time::{monotonic_ns, realtime_ns, Histogram};

/// Messages each queue holds (poses arrive at up to a few kHz; the loop takes the newest).
const QUEUE: usize = 256;

/// The delay histogram's range: 1 µs buckets up to 2 s.
const DELAY_RANGE_US: usize = 2_000_000;

/// A seq this far below the newest is a restarted peer's, not a late one (at 1 kHz, 10 s).
const RESTART_GAP: u64 = 10_000;

/// A device on the network, as the loop sees it: poses in, forces out, both through queues.
pub struct NetDevice {
    poses: Inbox<DevicePose>,
    forces: Outbox<DeviceForce>,
    port: RobotPort,
    period: f64,
    seq: u64,
    newest_seq: Option<u64>,
    delay: Histogram,
    last_transit_ns: Option<i64>,
    jitter_ns: f64,
    lost: u64,
    reordered: u64,
    /// Ticks since the robot port last moved.
    ticks: u32,
}

impl NetDevice {
    /// Device `name` through `session`, polled every `period` s; the robot port's passivity
    /// controller acts if `passive`.
    pub fn open(
        session: &Session,
        name: &str,
        period: f64,
        passive: bool,
    ) -> Result<Self, NetError> {
        Ok(Self {
            poses: Inbox::open(session, &device_pose_service(name), QUEUE, None)?,
            forces: Outbox::open(session, &device_force_service(name), QUEUE)?,
            port: RobotPort::new(passive),
            period,
            seq: 0,
            newest_seq: None,
            delay: Histogram::new(DELAY_RANGE_US),
            last_transit_ns: None,
            jitter_ns: 0.0,
            lost: 0,
            reordered: 0,
            ticks: 0,
        })
    }

    /// Books one arrival's delay, loss and order; whether it is newer than all before it.
    fn book(&mut self, arrived: &Arrived<DevicePose>) -> bool {
        let seq = arrived.payload.seq;
        match self.newest_seq {
            // Far behind the newest: the bridge restarted and counts from 1 again.
            Some(newest) if seq + RESTART_GAP < newest => {}
            Some(newest) if seq <= newest => {
                self.reordered += 1;
                return false;
            }
            Some(newest) => self.lost += seq - newest - 1,
            None => {}
        }
        self.newest_seq = Some(seq);
        let transit = arrived.arrived_unix_ns as i64 - arrived.trailer.sent_unix_ns as i64;
        self.delay.record(transit.max(0) as u64);
        // RFC 3550's interarrival jitter: J += (|D| − J) / 16.
        if let Some(previous) = self.last_transit_ns {
            let d = (transit - previous).unsigned_abs() as f64;
            self.jitter_ns += (d - self.jitter_ns) / 16.0;
        }
        self.last_transit_ns = Some(transit);
        true
    }
}

impl Device for NetDevice {
    fn poll(&mut self) -> Option<DeviceSample> {
        self.ticks = self.ticks.saturating_add(1);
        let mut newest = None;
        while let Some(arrived) = self.poses.pop() {
            if self.book(&arrived) {
                newest = Some(arrived);
            }
        }
        let arrived = newest?;
        let p = arrived.payload;
        let dt = f64::from(self.ticks) * self.period;
        self.ticks = 0;
        Some(DeviceSample {
            seq: p.seq,
            stamp_ns: p.stamp_ns,
            position: self
                .port
                .position(p.position.into(), arrived.trailer.e_in, dt),
            velocity: p.velocity.into(),
            buttons: p.buttons,
        })
    }

    fn send(&mut self, command: &ForceCommand) {
        let force = command.rendered();
        self.port.force(force);
        self.seq += 1;
        self.forces.push(
            DeviceForce {
                seq: self.seq,
                pose_seq: command.pose_seq,
                stamp_ns: monotonic_ns(),
                force: force.into(),
                enable: u32::from(command.enable),
                reserved: 0,
            },
            self.port.e_in(),
        );
    }

    fn transport_errors(&self) -> u64 {
        self.poses.malformed() + self.forces.failed()
    }

    fn link(&self) -> Option<LinkReport> {
        Some(LinkReport {
            delay_us: Some((&self.delay).into()),
            jitter_us: self.jitter_ns / 1000.0,
            lost: self.lost,
            reordered: self.reordered,
            operator: None,
            robot: self.port.energies(),
        })
    }
}

/// A network emulator in the relay's path, both directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impairment {
    /// Round-trip delay, s: half on the poses, half on the forces.
    pub delay: f64,
    /// Each message's delay varies uniformly by up to ± this, s (so messages may reorder).
    pub jitter: f64,
    /// Probability that a message is dropped, each direction.
    pub loss: f64,
    /// The seed of the drops and the jitter (one stream for both directions, drawn as the
    /// traffic comes: a run repeats only as far as its traffic does).
    pub seed: u64,
}

/// Why an [`Impairment`] was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImpairmentError {
    /// The delay or the jitter (named), s, outside [0, 10] s.
    #[error("{what} {value} s: must lie in [0, 10] s")]
    Time {
        /// `delay` or `jitter`.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// The loss outside [0, 1].
    #[error("loss {0}: must lie in [0, 1]")]
    Loss(f64),
}

impl Impairment {
    /// An emulator of `delay` and `jitter` (s) and `loss`, or `None` when all three are zero.
    pub fn new(
        delay: f64,
        jitter: f64,
        loss: f64,
        seed: u64,
    ) -> Result<Option<Self>, ImpairmentError> {
        for (what, value) in [("delay", delay), ("jitter", jitter)] {
            if !(value.is_finite() && (0.0..=10.0).contains(&value)) {
                return Err(ImpairmentError::Time { what, value });
            }
        }
        if !(0.0..=1.0).contains(&loss) {
            return Err(ImpairmentError::Loss(loss));
        }
        let impaired = delay > 0.0 || jitter > 0.0 || loss > 0.0;
        Ok(impaired.then_some(Self {
            delay,
            jitter,
            loss,
            seed,
        }))
    }
}

/// Messages an [`Impairment`] holds back, with the monotonic time each is due.
struct Held<T> {
    due: Vec<(u64, T)>,
}

impl<T> Held<T> {
    fn new() -> Self {
        Self { due: Vec::new() }
    }

    /// Holds `message` (or drops it) as `impairment` says, from `now_ns`.
    fn hold(&mut self, message: T, impairment: &Impairment, rng: &mut StdRng, now_ns: u64) -> bool {
        if rng.random_range(0.0..1.0) < impairment.loss {
            return false;
        }
        let one_way =
            impairment.delay / 2.0 + impairment.jitter * (2.0 * rng.random_range(0.0..1.0) - 1.0);
        let due = now_ns + (one_way.max(0.0) * 1e9) as u64;
        self.due.push((due, message));
        true
    }

    /// The messages due by `now_ns`, in the order they fall due.
    fn release(&mut self, now_ns: u64) -> Vec<T> {
        self.due.sort_by_key(|(due, _)| *due);
        let split = self.due.partition_point(|(due, _)| *due <= now_ns);
        self.due.drain(..split).map(|(_, m)| m).collect()
    }
}

/// What the relay puts between the device and the network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaySpec {
    /// Render zero force when no force arrived for this long, s.
    pub timeout: f64,
    /// Whether the operator port's passivity controller acts.
    pub passive: bool,
    /// The device's rated force.
    pub limit: ForceLimit,
    /// A network emulator, if any.
    pub impairment: Option<Impairment>,
}

/// What a relay did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RelayReport {
    /// Poses read from the bridge and sent on (or dropped by the emulator).
    pub poses_sent: u64,
    /// Poses the relay never saw (gaps in the bridge's seq: its shared-memory buffer was
    /// overwritten before the relay read it).
    pub skipped: u64,
    /// Forces that arrived from the network.
    pub forces_received: u64,
    /// Poses the emulator dropped.
    pub dropped_poses: u64,
    /// Forces the emulator dropped.
    pub dropped_forces: u64,
    /// Times the relay went to zero force because no force arrived for its timeout.
    pub timeouts: u64,
    /// The operator port's energies, J.
    pub operator: Energies,
}

/// Why the relay stopped or could not start.
#[derive(Debug, thiserror::Error)]
pub enum RelayError {
    /// The local device's shared memory.
    #[error(transparent)]
    Shm(#[from] ShmError),
    /// The network.
    #[error(transparent)]
    Net(#[from] NetError),
}

/// How often the relay looks at the device and the network.
const RELAY_POLL: Duration = Duration::from_micros(100);

/// Puts the local shared-memory device `local` on the network as device `remote` until
/// `stop` is set; `ready` is called once both sides are open.
pub fn relay(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    session: &Session,
    (local, remote): (&str, &str),
    spec: &RelaySpec,
    stop: &AtomicBool,
    ready: impl FnOnce(),
) -> Result<RelayReport, RelayError> {
    let mut device = ShmDevice::open(node, local)?;
    let poses: Outbox<DevicePose> = Outbox::open(session, &device_pose_service(remote), QUEUE)?;
    let forces: Inbox<DeviceForce> =
        Inbox::open(session, &device_force_service(remote), QUEUE, None)?;
    ready();
    let mut port = OperatorPort::new(spec.passive);
    let mut report = RelayReport::default();
    let mut rng = StdRng::seed_from_u64(spec.impairment.map_or(0, |i| i.seed));
    let (mut up, mut down) = (Held::new(), Held::new());
    // The newest force, the robot port's energy with it, and when it arrived (monotonic).
    let mut newest: Option<(DeviceForce, f64, u64)> = None;
    let mut timed_out = true;
    let mut last_render: Option<u64> = None;
    let mut last_seq: Option<u64> = None;
    let timeout_ns = (spec.timeout * 1e9) as u64;
    while !stop.load(Ordering::Relaxed) {
        let now = monotonic_ns();
        let mut pose = None;
        device.receive_each(|sample| {
            let payload = DevicePose {
                seq: sample.seq,
                stamp_ns: sample.stamp_ns,
                position: sample.position.into(),
                velocity: sample.velocity.into(),
                buttons: sample.buttons,
                flags: 0,
            };
            let trailer = NetTrailer {
                sent_unix_ns: realtime_ns(),
                e_in: port.e_in(),
            };
            match &spec.impairment {
                Some(i) if !up.hold((payload, trailer), i, &mut rng, now) => {
                    report.dropped_poses += 1
                }
                Some(_) => {}
                None => poses.push_stamped(payload, trailer),
            }
            report.poses_sent += 1;
            if let Some(last) = last_seq {
                report.skipped += sample.seq.saturating_sub(last + 1);
            }
            last_seq = Some(sample.seq);
            pose = Some(sample);
        });
        for (payload, trailer) in up.release(now) {
            poses.push_stamped(payload, trailer);
        }
        while let Some(arrived) = forces.pop() {
            report.forces_received += 1;
            match &spec.impairment {
                Some(i) => {
                    if !down.hold(arrived, i, &mut rng, now) {
                        report.dropped_forces += 1;
                    }
                }
                None => newest = newer(newest, &arrived, now),
            }
        }
        for arrived in down.release(now) {
            newest = newer(newest, &arrived, now);
        }
        if let Some(sample) = pose {
            let dt = last_render.map_or(0.0, |t| (now - t) as f64 * 1e-9);
            last_render = Some(now);
            let command = match newest {
                Some((force, e_in, at)) if now - at <= timeout_ns && force.enable != 0 => {
                    timed_out = false;
                    let f = port.render(force.force.into(), sample.velocity, e_in, dt, &spec.limit);
                    ForceCommand {
                        force: f,
                        pose_seq: force.pose_seq,
                        enable: true,
                    }
                }
                stale => {
                    if !timed_out && stale.is_some_and(|(_, _, at)| now - at > timeout_ns) {
                        report.timeouts += 1;
                    }
                    timed_out = true;
                    let e_in = stale.map_or(0.0, |(_, e_in, _)| e_in);
                    port.render(Vector3::zeros(), sample.velocity, e_in, dt, &spec.limit);
                    ForceCommand::default()
                }
            };
            device.send(&command);
        }
        std::thread::sleep(RELAY_POLL);
    }
    device.send(&ForceCommand::default());
    report.operator = port.energies();
    Ok(report)
}

/// The newer of the force held and one that arrived (forces can reorder under jitter).
fn newer(
    held: Option<(DeviceForce, f64, u64)>,
    arrived: &Arrived<DeviceForce>,
    now: u64,
) -> Option<(DeviceForce, f64, u64)> {
    match held {
        // Newer than this one, unless the loop restarted and counts from 1 again.
        Some((force, _, _))
            if force.seq >= arrived.payload.seq
                && arrived.payload.seq + RESTART_GAP >= force.seq =>
        {
            held
        }
        _ => Some((arrived.payload, arrived.trailer.e_in, now)),
    }
}
