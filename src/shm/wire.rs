//! The shared-memory protocol (iceoryx2 publish-subscribe and events) between telerun and the
//! processes beside it: device bridges and external robots. Version 3: the robot messages
//! carry twelve joints and four feet, each foot its lateral force and position, and a 3-D
//! base (the quadruped's). Version 2's robot messages had six joints, two feet and no 3-D
//! part, version 1's `RobotState` no base acceleration and no energy; their sizes differ, so
//! an older peer is refused when it connects. The device messages are unchanged since
//! version 1.
//!
//! Every payload is `#[repr(C)]`, native endianness, no padding holes, with an iceoryx2 type
//! name so that a C or Python peer can match it (`devices/README.md` has the C header and a
//! Python bridge). Times are `CLOCK_MONOTONIC` nanoseconds, positions m, forces N, angles rad.
//!
//! Devices (`NAME` as in `--device shm:NAME`):
//!
//! | service                       | pattern        | payload       | direction         |
//! |-------------------------------|----------------|---------------|-------------------|
//! | `telerun/device/NAME/pose`    | publish-subscribe | [`DevicePose`] | bridge → telerun |
//! | `telerun/device/NAME/pose`    | event          | —             | bridge → telerun: "a pose was published" (drives `--clock device`) |
//! | `telerun/device/NAME/force`   | publish-subscribe | [`DeviceForce`] | telerun → bridge |
//!
//! ```text
//! DevicePose  (72 bytes)  u64 seq | u64 stamp_ns | f64 position[3] | f64 velocity[3] | u32 buttons | u32 flags
//! DeviceForce (56 bytes)  u64 seq | u64 pose_seq | u64 stamp_ns | f64 force[3] | u32 enable | u32 reserved
//! ```
//!
//! `pose_seq` is the `seq` of the newest pose the force answers (round-trip measurement);
//! `enable` = 0 means "no force": the bridge must command zero. The device services keep
//! iceoryx2's default settings, so a bridge that opens them with defaults connects.
//!
//! External robots (`NAME` as in `--robot-backend shm:NAME`, served by `telerun robot-sim`):
//!
//! | service                       | pattern        | payload          | direction        |
//! |-------------------------------|----------------|------------------|------------------|
//! | `telerun/robot/NAME/command`  | publish-subscribe + event | [`RobotCommandMsg`] | telerun → robot |
//! | `telerun/robot/NAME/state`    | publish-subscribe + event | [`RobotStateMsg`]   | robot → telerun |
//!
//! ```text
//! RobotCommandMsg (112 bytes)  u64 seq | f64 q_d[12] | u32 enabled | u32 joints
//! RobotStateMsg  (1104 bytes)  u64 seq (the command it answers) | f64 t | u32 joints | u32 feet |
//!                              f64 q_a[12] | qd_a[12] | q_u[12] | qd_u[12] | tau_j[12] |
//!                              f64 energy |
//!                              f64 base[8] (x, z, vx, vz, ax, az, gamma, gamma_rate) |
//!                              f64 foot[4][11] (contact, fx, fz, x_B, z_B, x_W, z_W,
//!                                clearance, fy, y_B, y_W) |
//!                              f64 com[4] (x_W, z_W, x_B, z_B) |
//!                              f64 spatial[17] (y, vy, ay, qw, qx, qy, qz, wx, wy, wz,
//!                                com_y_W, com_y_B, zmp_x, zmp_y, cop_x, cop_y, margin) |
//!                              u64 status (0 ok, 1 diverged)
//! ```
//!
//! Joints are the robot's own order (the hopper's 2, the biped's 6, the quadruped's 12:
//! abduction, hip, knee of FR, FL, RR, RL); entries past `joints` and feet past `feet` are
//! zero. A planar robot's `spatial` and its feet's lateral values are zero (its orientation
//! quaternion too: γ alone is its attitude); a 3-D robot's `base` is its sagittal projection
//! (x, z and γ = −pitch about y).
//!
//! The robot steps once per command and answers with the state after the step. `energy` is
//! eq. 3.11's integral since the robot started (see `RobotState::energy`): a bridge integrates
//! it at its servo rate.
//!
//! # Over the network (Zenoh, `zenoh:NAME`)
//!
//! The same four payloads travel as Zenoh samples on key expressions named like the services
//! (`telerun/device/NAME/pose`, `…/force`, `telerun/robot/NAME/command`, `…/state`; no events:
//! a sample's arrival is the event). A sample is the payload's bytes as above, little-endian,
//! followed by a [`NetTrailer`]:
//!
//! ```text
//! NetTrailer (16 bytes)  u64 sent_unix_ns | f64 e_in
//! ```
//!
//! `sent_unix_ns` is the send time on `CLOCK_REALTIME` (the machines' shared time, NTP or
//! PTP; the one-way delay the loop reports is only as good as their agreement), while the
//! payload's `stamp_ns` stays the sender's `CLOCK_MONOTONIC`. `e_in` is the energy that
//! entered the channel at the sender's port so far (J, `crate::passivity`): a pose carries
//! the operator port's, a force the robot port's; robots send 0. A sample of another length is
//! refused and counted.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::kinematics::Vec2;
use crate::robot::{BaseState, FootState, RobotCommand, RobotState, Spatial, MAX_FEET, MAX_JOINTS};

/// A device pose, bridge → telerun.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("DevicePose")]
#[repr(C)]
pub struct DevicePose {
    /// Increments by one per pose.
    pub seq: u64,
    /// When the pose was read, CLOCK_MONOTONIC ns.
    pub stamp_ns: u64,
    /// x_do in Ω, m.
    pub position: [f64; 3],
    /// ẋ_do in Ω, m/s.
    pub velocity: [f64; 3],
    /// Button bits (device specific).
    pub buttons: u32,
    /// Reserved flags, 0.
    pub flags: u32,
}

/// A force command, telerun → bridge.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Pod, Zeroable)]
#[type_name("DeviceForce")]
#[repr(C)]
pub struct DeviceForce {
    /// Increments by one per force.
    pub seq: u64,
    /// The seq of the newest pose this force answers.
    pub pose_seq: u64,
    /// When the force was computed, CLOCK_MONOTONIC ns.
    pub stamp_ns: u64,
    /// f_Ω, N: finite and within the device's rated force.
    pub force: [f64; 3],
    /// 1: apply `force`; 0: command zero force.
    pub enable: u32,
    /// 0.
    pub reserved: u32,
}

/// A robot command, telerun → robot.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("RobotCommand")]
#[repr(C)]
pub struct RobotCommandMsg {
    /// Increments by one per command; the state answering it carries the same seq.
    pub seq: u64,
    /// Targets, rad (see [`RobotCommand`]).
    pub q_d: [f64; MAX_JOINTS],
    /// 1: motors powered.
    pub enabled: u32,
    /// Number of valid targets.
    pub joints: u32,
}

/// A robot state, robot → telerun.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Pod, Zeroable)]
#[type_name("RobotState")]
#[repr(C)]
pub struct RobotStateMsg {
    /// The seq of the command this state answers.
    pub seq: u64,
    /// Robot time, s.
    pub t: f64,
    /// Valid joints.
    pub joints: u32,
    /// Valid feet.
    pub feet: u32,
    /// q_a, rad.
    pub q_a: [f64; MAX_JOINTS],
    /// q̇_a, rad/s.
    pub qd_a: [f64; MAX_JOINTS],
    /// q_u, rad.
    pub q_u: [f64; MAX_JOINTS],
    /// q̇_u, rad/s.
    pub qd_u: [f64; MAX_JOINTS],
    /// τ_j, N m.
    pub tau_j: [f64; MAX_JOINTS],
    /// E of eq. 3.11 since the robot started, J.
    pub energy: f64,
    /// x, z, vx, vz, ax, az, γ, γ̇ of the base in W.
    pub base: [f64; 8],
    /// Per foot: contact (0/1), f_x, f_z, x and z in B, x and z in W, clearance, f_y, y in
    /// B, y in W.
    pub foot: [[f64; 11]; MAX_FEET],
    /// CoM x, z in W, then in B.
    pub com: [f64; 4],
    /// A 3-D base's part (`robot::Spatial::to_array`).
    pub spatial: [f64; 17],
    /// 0: ok; 1: the robot diverged or faulted.
    pub status: u64,
}

impl RobotCommandMsg {
    /// The message for `command`.
    pub fn new(seq: u64, command: &RobotCommand, joints: usize) -> Self {
        Self {
            seq,
            q_d: command.q_d,
            enabled: u32::from(command.enabled),
            joints: joints as u32,
        }
    }

    /// The command it carries.
    pub fn command(&self) -> RobotCommand {
        RobotCommand {
            q_d: self.q_d,
            enabled: self.enabled != 0,
        }
    }
}

impl RobotStateMsg {
    /// The message for `state`, answering command `seq`.
    pub fn new(seq: u64, s: &RobotState, status: u64) -> Self {
        Self {
            seq,
            t: s.t,
            joints: s.joints as u32,
            feet: s.feet as u32,
            q_a: s.q_a,
            qd_a: s.qd_a,
            q_u: s.q_u,
            qd_u: s.qd_u,
            tau_j: s.tau_j,
            energy: s.energy,
            base: s.base.to_array(),
            foot: s.foot.map(|f| f.to_array()),
            com: [s.com[0], s.com[1], s.com_in_base[0], s.com_in_base[1]],
            spatial: s.spatial.to_array(),
            status,
        }
    }

    /// The state it carries.
    pub fn state(&self) -> RobotState {
        RobotState {
            t: self.t,
            joints: (self.joints as usize).min(MAX_JOINTS),
            q_a: self.q_a,
            qd_a: self.qd_a,
            q_u: self.q_u,
            qd_u: self.qd_u,
            tau_j: self.tau_j,
            energy: self.energy,
            base: BaseState::from_array(self.base),
            feet: (self.feet as usize).min(MAX_FEET),
            foot: self.foot.map(FootState::from_array),
            com: Vec2::new(self.com[0], self.com[1]),
            com_in_base: Vec2::new(self.com[2], self.com[3]),
            spatial: Spatial::from_array(self.spatial),
        }
    }
}

/// What a network sample carries after its payload.
#[derive(Debug, Clone, Copy, PartialEq, Default, Pod, Zeroable)]
#[repr(C)]
pub struct NetTrailer {
    /// When the sample was sent, CLOCK_REALTIME ns.
    pub sent_unix_ns: u64,
    /// Energy that entered the channel at the sender's port, J.
    pub e_in: f64,
}

/// The service names of device `name`.
pub fn device_pose_service(name: &str) -> String {
    format!("telerun/device/{name}/pose")
}

/// The force service of device `name`.
pub fn device_force_service(name: &str) -> String {
    format!("telerun/device/{name}/force")
}

/// The command service of external robot `name`.
pub fn robot_command_service(name: &str) -> String {
    format!("telerun/robot/{name}/command")
}

/// The state service of external robot `name`.
pub fn robot_state_service(name: &str) -> String {
    format!("telerun/robot/{name}/state")
}
