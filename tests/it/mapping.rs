//! The mapping chain: SAT's invariants, overdrive (eq. 3.4, read as `mapping::Overdrive` says), the
//! biped's ankle rule (eq. 4.1/4.2), and robustness against any input.

use std::f64::consts::PI;

use nalgebra::Vector3;
use proptest::prelude::*;
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::kinematics::{serial_to_coupled, Knee, Vec2};
use telerun::mapping::{half_knee, Joints, LegMapping, MapError, Overdrive, Workspace};

fn hopper() -> LegMapping {
    RobotDescription::load("hopper")
        .unwrap()
        .leg_mapping()
        .unwrap()
}

fn biped() -> LegMapping {
    RobotDescription::load("biped")
        .unwrap()
        .leg_mapping()
        .unwrap()
}

/// Points on a grid around the hip reaching well past the workspace: 121 × 121 over ±0.4 m.
fn plane_grid(half: f64) -> impl Iterator<Item = Vec2> {
    (0..=120).flat_map(move |i| {
        (0..=120).map(move |k| {
            Vec2::new(
                -half + 2.0 * half * f64::from(i) / 120.0,
                -half + 2.0 * half * f64::from(k) / 120.0,
            )
        })
    })
}

fn limited() -> Workspace {
    Workspace {
        r_min: 0.10,
        r_max: 0.235,
        angle: Some((-0.6, 0.8)),
    }
}

#[test]
fn sat_output_lies_in_the_workspace_and_sat_is_idempotent() {
    let workspaces = [hopper().workspace, biped().workspace, limited()];
    for ws in workspaces {
        for x in plane_grid(1.0).chain([Vec2::zeros()]) {
            let once = ws.saturate(x);
            let r = once.x.norm();
            assert!(
                r >= ws.r_min - 1e-12 && r <= ws.r_max + 1e-12,
                "{ws:?}: SAT({x:?}) at r = {r}"
            );
            if let Some((lo, hi)) = ws.angle {
                let a = once.x[0].atan2(-once.x[1]);
                assert!(
                    a >= lo - 1e-12 && a <= hi + 1e-12,
                    "angle {a} outside limits"
                );
            }
            let twice = ws.saturate(once.x);
            assert!(
                (twice.x - once.x).norm() < 1e-12,
                "SAT not idempotent at {x:?}"
            );
        }
    }
}

#[test]
fn unsaturated_inputs_pass_unchanged() {
    for ws in [hopper().workspace, limited()] {
        let mut inside = 0;
        for x in plane_grid(0.3).filter(|x| ws.contains(*x)) {
            let s = ws.saturate(x);
            assert!(!s.saturated, "{x:?} inside but flagged saturated");
            assert_eq!(s.x, x, "inside point moved");
            inside += 1;
        }
        assert!(inside > 1000, "grid hit only {inside} inside points");
    }
}

#[test]
fn sat_keeps_the_direction_and_clamps_the_radius() {
    let ws = hopper().workspace;
    // 0.3 m straight ahead-down at 45°: clamped to 0.235 m along the same ray.
    let x = Vec2::new(0.3, -0.3) / 2f64.sqrt();
    let s = ws.saturate(x);
    assert!(s.saturated);
    assert!((s.r_in - 0.3).abs() < 1e-15 && (s.r_sat - 0.235).abs() < 1e-15);
    assert!((s.x - Vec2::new(0.235, -0.235) / 2f64.sqrt()).norm() < 1e-15);
    // At the hip itself the direction is the leg axis: straight down at r_min.
    let origin = ws.saturate(Vec2::zeros());
    assert!(origin.saturated);
    assert!((origin.x - Vec2::new(0.0, -0.10)).norm() < 1e-15);
}

#[test]
fn angle_limits_clamp_the_direction_only() {
    let ws = limited();
    // 1.2 rad forward of the axis at r = 0.2: clamped to 0.8 rad, radius kept.
    let x = Vec2::new(0.2 * 1.2f64.sin(), -0.2 * 1.2f64.cos());
    let s = ws.saturate(x);
    assert!(s.saturated);
    assert!((s.x - Vec2::new(0.2 * 0.8f64.sin(), -0.2 * 0.8f64.cos())).norm() < 1e-15);
    assert_eq!(s.r_in, s.r_sat);
}

/// κ_sat at r_max for the hopper's 0.12 m links: cos κ = (r_max / 2) / l.
fn half_knee_at_r_max() -> f64 {
    (0.235f64 / 2.0 / 0.12).acos()
}

#[test]
fn overdrive_closes_the_knee_by_the_hand_computed_fraction() {
    let m = hopper();
    // Device 1 cm down: x_in = (0, −0.23), inside r_max: no overdrive.
    let t = m.map(Vector3::new(0.0, 0.0, -0.01), 0.0).unwrap();
    assert!(!t.saturated);
    assert_eq!((t.r_o, t.delta), (0.0, 0.0));
    // Device 3.3 cm down: x_in = (0, −0.253), r_o = 0.253 − 0.235 = 0.018 m,
    // s = k_o r_o = 25 /m × 0.018 m = 0.45 of κ_sat = acos(0.1175 / 0.12) = 0.20448 rad.
    let t = m.map(Vector3::new(0.0, 0.0, -0.033), 0.0).unwrap();
    assert!((t.r_o - 0.018).abs() < 1e-12);
    let kappa = half_knee_at_r_max();
    assert!((kappa - 0.204_48).abs() < 1e-5);
    assert!((t.delta - 0.45 * kappa).abs() < 1e-12, "delta {}", t.delta);
    // The hopper's knee is behind the leg: extending moves q_1 forward and q_2 back.
    assert!((t.q_da - (t.q_sat + Vec2::new(t.delta, -t.delta))).norm() < 1e-12);
    // The motor targets stand for a longer, not a turned, leg: same direction, larger radius.
    let commanded = m.leg.foot(t.q_da);
    assert!(commanded.norm() > t.foot.norm());
    assert!(commanded[0].abs() < 1e-12, "leg turned: {commanded:?}");
}

/// The case: 8 cm down on the omega.3 used to command (+0.1205, −0.1205), the knee
/// folded the other way through the straight leg.
#[test]
fn overdrive_never_folds_the_knee_through_the_straight_leg() {
    let m = hopper();
    let t = m.map(Vector3::new(0.0, 0.0, -0.08), 0.0).unwrap();
    assert!((t.q_sat - Vec2::new(-0.2045, 0.2045)).norm() < 1e-4);
    // s saturates at 0.5: half of κ_sat closes, the knee stays behind.
    let kappa = half_knee_at_r_max();
    assert!((t.delta - 0.5 * kappa).abs() < 1e-12);
    assert!(
        t.q_da[0] < 0.0 && t.q_da[1] > 0.0,
        "knee flipped: {:?}",
        t.q_da
    );
    assert!((t.q_da[1] - t.q_da[0]) / 2.0 >= 0.05);
}

#[test]
fn the_knee_margin_holds_when_the_limit_would_straighten_the_leg() {
    let base = hopper();
    let Joints::CoupledMotor(od) = base.joints else {
        panic!("the hopper commands its motors")
    };
    assert_eq!((od.limit, od.knee_margin), (0.5, 0.05));
    let od = Overdrive { limit: 0.99, ..od };
    let m = LegMapping {
        joints: Joints::CoupledMotor(od),
        ..base
    };
    let t = m.map(Vector3::new(0.0, 0.0, -0.08), 0.0).unwrap();
    // 0.99 of κ_sat would leave 0.002 rad; the margin stops the knee at 0.05 rad.
    assert!((t.delta - (half_knee_at_r_max() - 0.05)).abs() < 1e-12);
    assert!(((t.q_da[1] - t.q_da[0]) / 2.0 - 0.05).abs() < 1e-12);
}

#[test]
fn overdrive_extends_for_both_knees_and_not_inside_r_min() {
    let base = hopper();
    for knee in [Knee::Front, Knee::Back] {
        let m = LegMapping { knee, ..base };
        let ray = Vec2::new(0.3f64.sin(), -0.3f64.cos());
        for (x_in, longer) in [(ray * 0.25, true), (ray * 0.05, false)] {
            // Undo K_S = 1 and x_0 to hit the wanted x_in.
            let x_do = x_in - m.x0;
            let t = m.map(Vector3::new(x_do[0], 0.0, x_do[1]), 0.0).unwrap();
            let (r_sat, r_cmd) = (t.foot.norm(), m.leg.foot(t.q_da).norm());
            if longer {
                assert!(r_cmd > r_sat, "{knee:?}: r_sat {r_sat}, commanded {r_cmd}");
            } else {
                assert_eq!(t.delta, 0.0, "{knee:?}: overdrive inside r_min");
                assert_eq!(t.q_da, t.q_sat);
            }
            let turned = (m.leg.foot(t.q_da).normalize() - ray).norm();
            assert!(
                turned < 1e-12,
                "{knee:?}: overdrive turned the leg by {turned}"
            );
        }
    }
}

/// Every pose in every device's workspace box (a 25³ grid), both knees, both robots: the
/// command keeps q_sat's knee side with the margin and is never shorter than the saturated leg.
#[test]
fn overdrive_keeps_the_knee_side_over_every_device_workspace() {
    let margin: f64 = 0.05;
    for device in ["omega3", "falcon", "virtual"] {
        let d = DeviceDescription::load(device).unwrap();
        for robot in [hopper(), biped()] {
            for knee in [Knee::Front, Knee::Back] {
                let m = LegMapping { knee, ..robot };
                let mut overdriven = 0;
                for x_do in box_grid(d.workspace_min_m, d.workspace_max_m, 24) {
                    let t = m.map(x_do, 0.0).unwrap();
                    // Both in coupled (absolute) angles; the biped's are serial hip and knee.
                    let (sat, cmd) = match m.joints {
                        Joints::CoupledMotor(_) => (t.q_sat, t.q_da),
                        Joints::SerialWithAnkle => {
                            (serial_to_coupled(t.q_sat), serial_to_coupled(t.q_da))
                        }
                    };
                    let side = |q: Vec2| (q[1] - q[0]).signum();
                    let what = format!("{device}, {knee:?}, x_do {x_do:?}: {sat:?} -> {cmd:?}");
                    assert_eq!(side(cmd), side(sat), "knee side changed: {what}");
                    assert!(
                        half_knee(cmd) >= margin.min(half_knee(sat)) - 1e-12,
                        "inside the margin: {what}"
                    );
                    let (r_sat, r_cmd) = (m.leg.foot(sat).norm(), m.leg.foot(cmd).norm());
                    assert!(r_cmd >= r_sat - 1e-12, "leg shortened: {what}");
                    overdriven += usize::from(t.delta > 0.0);
                }
                if matches!(m.joints, Joints::CoupledMotor(_)) {
                    assert!(
                        overdriven > 100,
                        "{device}: only {overdriven} overdriven poses"
                    );
                }
            }
        }
    }
}

fn box_grid(lo: [f64; 3], hi: [f64; 3], steps: u32) -> impl Iterator<Item = Vector3<f64>> {
    let at = move |axis: usize, i: u32| {
        lo[axis] + (hi[axis] - lo[axis]) * f64::from(i) / f64::from(steps)
    };
    (0..=steps).flat_map(move |i| {
        (0..=steps)
            .flat_map(move |j| (0..=steps).map(move |k| Vector3::new(at(0, i), at(1, j), at(2, k))))
    })
}

#[test]
fn device_zero_maps_to_the_nominal_pose() {
    let t = hopper().map(Vector3::zeros(), 0.0).unwrap();
    assert!(!t.saturated);
    assert_eq!(t.x_in, Vec2::new(0.0, -0.22));
    assert_eq!(t.delta, 0.0);
    assert_eq!(t.q_da, t.q_sat);
    assert!((t.foot - Vec2::new(0.0, -0.22)).norm() < 1e-12);
    assert_eq!(t.ankle, None);
}

#[test]
fn biped_ankle_keeps_the_foot_parallel_to_the_ground() {
    let m = biped();
    assert_eq!(m.joints, Joints::SerialWithAnkle);
    for gamma in [-0.2, 0.0, 0.15] {
        for x_do in [Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.03, 0.01, -0.02)] {
            let t = m.map(x_do, gamma).unwrap();
            let ankle = t.ankle.expect("the biped has ankles");
            // World angle of the foot = γ + hip + knee + ankle (serial) must be zero.
            assert!((gamma + t.q_da[0] + t.q_da[1] + ankle).abs() < 1e-12);
            assert_eq!(t.delta, 0.0, "the biped has no overdrive");
            // Serial hip/knee put the ankle joint where SAT asked.
            let foot = m.leg.foot(serial_to_coupled(t.q_sat));
            assert!((foot - t.x_sat).norm() < 1e-12);
        }
    }
}

#[test]
fn non_finite_and_overflowing_inputs_are_errors() {
    let m = hopper();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for axis in 0..3 {
            let mut x = Vector3::zeros();
            x[axis] = bad;
            assert_eq!(m.map(x, 0.0), Err(MapError::NonFinite { quantity: "x_do" }));
        }
        assert_eq!(
            m.map(Vector3::zeros(), bad),
            Err(MapError::NonFinite { quantity: "gamma" })
        );
    }
    let huge = LegMapping {
        k_s: Vec2::new(1e300, 1e300),
        ..m
    };
    assert!(matches!(
        huge.map(Vector3::new(1e300, 0.0, 0.0), 0.0),
        Err(MapError::Overflow { .. })
    ));
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -0.5..0.5f64,
        2 => proptest::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(0.0),
    ]
}

proptest! {
    // Failures found here become named regression tests below, not a regressions file.
    #![proptest_config(ProptestConfig { cases: 4000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mapping_never_panics_and_never_returns_nan(
        x in any_f64(), y in any_f64(), z in any_f64(), gamma in any_f64(), biped_robot in any::<bool>()
    ) {
        let m = if biped_robot { biped() } else { hopper() };
        match m.map(Vector3::new(x, y, z), gamma) {
            Ok(t) => {
                let all = [t.x_in[0], t.x_in[1], t.x_sat[0], t.x_sat[1], t.r_o, t.delta,
                    t.q_sat[0], t.q_sat[1], t.q_da[0], t.q_da[1], t.foot[0], t.foot[1],
                    t.ankle.unwrap_or(0.0)];
                prop_assert!(all.iter().all(|v| v.is_finite()), "{t:?}");
                prop_assert!(m.workspace.contains(t.x_sat) || (t.x_sat.norm() - m.workspace.r_max).abs() < 1e-12
                    || (t.x_sat.norm() - m.workspace.r_min).abs() < 1e-12);
                prop_assert!((0.0..=0.5).contains(&t.delta));
                prop_assert!(t.q_da.iter().all(|q| q.abs() < 4.0 * PI));
            }
            Err(e) => prop_assert!(
                !(x.is_finite() && y.is_finite() && z.is_finite() && gamma.is_finite())
                    || matches!(e, MapError::Overflow { .. }),
                "finite input refused: {e}"
            ),
        }
    }
}
