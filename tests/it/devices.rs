//! The virtual device's handle, the operators and the recording reader, against hand-worked
//! numbers.

use std::f64::consts::PI;

use nalgebra::Vector3;
use telerun::config::robot::RobotKind;
use telerun::config::DeviceDescription;
use telerun::device::operator::{Operator, Replay, Script, WebTarget};
use telerun::device::virtual_device::{Drive, Hand, VirtualDevice};
use telerun::device::{Device, ForceCommand};
use telerun::kinematics::Side;
use telerun::table::{Columns, ReadError};

/// An operator holding still at the device's zero.
struct Still;

impl Operator for Still {
    fn target(&mut self, _t: f64) -> Vector3<f64> {
        Vector3::zeros()
    }
}

/// A constant 4 N upwards on a handle held by a 400 N/m hand settles where the hand's spring
/// balances it: 4 N / 400 N/m = 1 cm above the target; the handle's damping only slows it.
#[test]
fn a_steady_force_displaces_the_handle_by_force_over_hand_stiffness() {
    let omega = DeviceDescription::load("omega3").unwrap();
    let mut device =
        VirtualDevice::new(&omega, Box::new(Still), Drive::Hand(Hand::default()), 0.001);
    let push = ForceCommand {
        force: Vector3::new(0.0, 0.0, 4.0),
        pose_seq: 0,
        enable: true,
    };
    for _ in 0..3000 {
        device.poll();
        device.send(&push);
    }
    let p = device.poll().unwrap().position;
    assert!((p[2] - 0.01).abs() < 1e-6, "handle at {p:?}");
    // With enable off the force is not rendered: the handle returns to the hand.
    let off = ForceCommand {
        enable: false,
        ..push
    };
    for _ in 0..3000 {
        device.poll();
        device.send(&off);
    }
    assert!(device.poll().unwrap().position.norm() < 1e-6);
}

/// The workspace is a hard stop: a hand pulling 20 cm down leaves the omega.3's handle at its
/// −8 cm floor.
#[test]
fn the_workspace_stops_the_handle() {
    struct Down;
    impl Operator for Down {
        fn target(&mut self, _t: f64) -> Vector3<f64> {
            Vector3::new(0.0, 0.0, -0.2)
        }
    }
    let omega = DeviceDescription::load("omega3").unwrap();
    let mut device =
        VirtualDevice::new(&omega, Box::new(Down), Drive::Hand(Hand::default()), 0.001);
    for _ in 0..2000 {
        device.poll();
        device.send(&ForceCommand::default());
    }
    assert_eq!(device.poll().unwrap().position[2], -0.080);
}

#[test]
fn the_script_follows_its_sines() {
    let mut script = Script {
        frequency_hz: 2.0,
        centre: Vector3::new(0.0, 0.0, -0.01),
        amplitude: Vector3::new(0.05, 0.0, 0.03),
        phase: Vector3::new(0.0, 0.0, PI / 2.0),
    };
    // At t = 1/8 s the phase is 2π·2/8 = π/2: x = 0.05, z = −0.01 + 0.03 cos(π/2)… = −0.01.
    let p = script.target(0.125);
    assert!((p - Vector3::new(0.05, 0.0, -0.01)).norm() < 1e-12, "{p:?}");
    // The biped's feet step in antiphase.
    let (mut l, mut r) = (
        Script::preset(RobotKind::Biped, Side::Left),
        Script::preset(RobotKind::Biped, Side::Right),
    );
    for t in [0.1, 0.7, 1.3] {
        let (a, b) = (l.target(t), r.target(t));
        assert!((a[0] + b[0]).abs() < 1e-12 && (a[2] + b[2]).abs() < 1e-12);
    }
}

#[test]
fn a_web_target_ignores_non_finite_values() {
    let target = WebTarget::new();
    target.set(Vector3::new(0.01, 0.0, -0.02));
    target.set(Vector3::new(f64::NAN, 0.0, 0.0));
    let mut operator = target.clone();
    assert_eq!(operator.target(0.0), Vector3::new(0.01, 0.0, -0.02));
}

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("telerun-{}-{name}", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path
}

/// A recorded track is interpolated linearly and held at its ends; a last row cut mid-write
/// is dropped.
#[test]
fn a_replayed_track_is_interpolated_and_a_cut_row_dropped() {
    let path = write(
        "track.csv",
        "t,q_da_1,dev0_x,dev0_y,dev0_z\n0.0,9,0.00,0,0.000\n0.1,9,0.02,0,-0.010\n0.2,9,0.02,0,-0.030\n0.3,9,0.0",
    );
    let track = telerun::table::Columns::read(&path, &["t", "dev0_x", "dev0_y", "dev0_z"]).unwrap();
    assert!(track.truncated);
    let mut replay = Replay::new(track).unwrap();
    let at = |r: &mut Replay, t: f64| r.target(t);
    assert!((at(&mut replay, 0.05) - Vector3::new(0.01, 0.0, -0.005)).norm() < 1e-12);
    assert!((at(&mut replay, 0.15) - Vector3::new(0.02, 0.0, -0.02)).norm() < 1e-12);
    // The cut row (t = 0.3) is gone: the track ends at 0.2 s and is held there.
    assert!((at(&mut replay, 5.0) - Vector3::new(0.02, 0.0, -0.03)).norm() < 1e-12);
    assert!(
        (at(&mut replay, 0.0) - Vector3::zeros()).norm() < 1e-12,
        "looked back"
    );
    let columns = Columns::read(&path, &["t"]).unwrap();
    assert!(columns.truncated);
    assert_eq!(columns.columns[0], vec![0.0, 0.1, 0.2]);
    std::fs::remove_file(path).ok();
}

#[test]
fn bad_recordings_name_the_file_line_and_column() {
    let path = write("bad.csv", "t,dev0_x\n0.0,0.1\n0.1,oops\n");
    let err = Columns::read(&path, &["t", "dev0_x"]).unwrap_err();
    assert!(matches!(err, ReadError::BadValue { line: 3, .. }), "{err}");
    assert!(err.to_string().contains("dev0_x") && err.to_string().contains("oops"));
    let err = Columns::read(&path, &["t", "dev1_x"]).unwrap_err();
    assert!(err.to_string().contains("no column `dev1_x`"), "{err}");
    std::fs::remove_file(path).ok();
}
