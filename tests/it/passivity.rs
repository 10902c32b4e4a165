//! Time-domain passivity: the ports' bookkeeping against energies worked out by hand, and the
//! stability experiment (the hopper's foot pressed into the ground through 100 ms of round
//! trip) with and without the controllers.

use nalgebra::Vector3;
use telerun::app::press::{press, PressSpec};
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::feedback::ForceLimit;
use telerun::passivity::{OperatorPort, RobotPort};

const DT: f64 = 1e-3;
const LIMIT: ForceLimit = ForceLimit { rated: 12.0 };

fn z(v: f64) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, v)
}

#[test]
fn the_operator_port_hands_out_no_more_than_the_robot_port_put_in() {
    // 1 N along a handle moving at 1 m/s for 1 ms would hand out 1 mJ.
    let mut free = OperatorPort::new(false);
    assert_eq!(free.render(z(1.0), z(1.0), 0.0, DT, &LIMIT), z(1.0));
    assert!((free.energies().observed + 1e-3).abs() < 1e-12);

    // With nothing in, the controller's damping α = 1 mJ / (1 m²/s² · 1 ms) = 1 N s/m takes
    // the whole force away.
    let mut none_in = OperatorPort::new(true);
    assert!(none_in.render(z(1.0), z(1.0), 0.0, DT, &LIMIT).norm() < 1e-12);
    assert!((none_in.energies().dissipated - 1e-3).abs() < 1e-12);

    // With 0.4 mJ in, α = 0.6 and 0.4 N is left: 0.4 mJ out, the observer at zero.
    let mut some_in = OperatorPort::new(true);
    let f = some_in.render(z(1.0), z(1.0), 0.4e-3, DT, &LIMIT);
    assert!((f[2] - 0.4).abs() < 1e-12, "{f}");
    assert!(some_in.energies().observed.abs() < 1e-12);

    // Pushing against the force puts energy in: 1 N against −1 m/s for 1 ms, 1 mJ.
    let mut pushed = OperatorPort::new(true);
    assert_eq!(pushed.render(z(1.0), z(-1.0), 0.0, DT, &LIMIT), z(1.0));
    assert!((pushed.e_in() - 1e-3).abs() < 1e-12);
}

#[test]
fn the_operator_port_clamps_before_it_books() {
    // 20 N clamped to 12 N, against −0.5 m/s for 1 ms: 6 mJ in, not 10.
    let mut port = OperatorPort::new(true);
    assert_eq!(port.render(z(20.0), z(-0.5), 0.0, DT, &LIMIT), z(12.0));
    assert!((port.e_in() - 6e-3).abs() < 1e-12);
}

#[test]
fn the_robot_port_holds_back_motion_it_has_no_energy_for_and_pays_it_back() {
    let mut port = RobotPort::new(true);
    assert_eq!(port.position(z(0.0), 0.0, DT), z(0.0));
    port.force(z(1.0));
    // 1 mm down against 1 N up would hand out 1 mJ; 0.4 mJ came in, so β = 0.6 mJ / 1 N² and
    // the step is 0.4 mm, 0.6 mm held back.
    let x = port.position(z(-1e-3), 0.4e-3, DT);
    assert!((x[2] + 0.4e-3).abs() < 1e-12, "{x}");
    assert!((port.drift()[2] - 0.6e-3).abs() < 1e-12);
    assert!(port.energies().observed.abs() < 1e-12);
    // 10 mJ more in: the drift comes back at 0.05 m/s, 50 µm per 1 ms tick, 12 ticks for
    // 0.6 mm.
    for k in 1..=12 {
        let x = port.position(z(-1e-3), 10.4e-3, DT);
        let drift = (0.6e-3 - 50e-6 * k as f64).max(0.0);
        assert!(
            (port.drift()[2] - drift).abs() < 1e-12,
            "tick {k}: {}",
            port.drift()[2]
        );
        assert!((x[2] - (-1e-3 + drift)).abs() < 1e-12);
    }
    // Handed out: 1 N over the 1 mm the position went down in all.
    assert!((port.energies().e_out - 1e-3).abs() < 1e-12);
}

#[test]
fn the_robot_port_pays_its_drift_back_for_free_when_no_force_acts() {
    let mut port = RobotPort::new(true);
    port.position(z(0.0), 0.0, DT);
    port.force(z(1.0));
    // Nothing in: the whole 1 mm step is held back.
    assert!(port.position(z(-1e-3), 0.0, DT).norm() < 1e-15);
    assert!((port.drift()[2] - 1e-3).abs() < 1e-15);
    // No force: moving costs nothing, 50 µm back per tick, 20 ticks for 1 mm.
    port.force(z(0.0));
    for _ in 0..20 {
        port.position(z(-1e-3), 0.0, DT);
    }
    assert!(port.drift().norm() < 1e-12, "{}", port.drift());
}

#[test]
fn a_restarted_peer_makes_the_robot_port_hold_still_not_jump() {
    let mut port = RobotPort::new(true);
    port.position(z(0.0), 1.0, DT);
    port.force(z(1.0));
    // 0.5 mJ handed out against 1 J in.
    port.position(z(-0.5e-3), 1.0, DT);
    // The peer restarted: its E_in is 0 again, below what was handed out. A further 1 mm step
    // is held back exactly (no output), not reversed.
    let x = port.position(z(-1.5e-3), 0.0, DT);
    assert!((x[2] + 0.5e-3).abs() < 1e-12, "{x}");
}

#[test]
fn without_its_controller_the_robot_port_follows_the_device() {
    let mut port = RobotPort::new(false);
    port.position(z(0.0), 0.0, DT);
    port.force(z(1.0));
    assert_eq!(port.position(z(-1e-3), 0.0, DT), z(-1e-3));
    assert!((port.energies().observed + 1e-3).abs() < 1e-12);
}

fn stiff_hopper() -> (RobotDescription, DeviceDescription) {
    let robot = RobotDescription::load("hopper").expect("the built-in hopper");
    let device = DeviceDescription::load(robot.default_device()).expect("its device");
    (robot, device)
}

#[test]
fn pressing_through_a_delayed_channel_is_unstable_without_the_controllers_and_settles_with_them() {
    let (robot, device) = stiff_hopper();
    let free = press(&robot, &device, &PressSpec::standard(false, 6.0)).expect("a hopper press");
    let passive = press(&robot, &device, &PressSpec::standard(true, 6.0)).expect("a hopper press");
    let at = |trace: &telerun::app::press::PressTrace, t: f64| {
        trace.generated[(t * 1000.0) as usize - 1]
    };
    // Without the controllers the channel generates energy, more and more, and the handle
    // keeps swinging by centimetres.
    assert!(at(&free, 2.0) < at(&free, 4.0) && at(&free, 4.0) < at(&free, 6.0));
    assert!(at(&free, 6.0) > 1.0);
    assert!(free.observed_min() < -1.0);
    assert!(free.swing(1.0) > 0.02);
    // With them the operator port's observer never goes below zero by more than 1 nJ, the
    // channel as a whole generates nothing, and the handle settles.
    assert!(passive.observed_min() > -1e-9);
    assert!(passive.generated.iter().all(|g| *g < 1e-9));
    assert!(passive.swing(1.0) < 0.005);
    assert!(passive.swing(1.0) < free.swing(1.0) / 10.0);
}
