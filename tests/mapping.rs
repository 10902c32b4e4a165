//! The mapping chain: SAT's invariants, overdrive (eq. 3.4 as DESIGN §3 reads it), the
//! biped's ankle rule (eq. 4.1/4.2), and robustness against any input.

use std::f64::consts::PI;

use nalgebra::Vector3;
use proptest::prelude::*;
use telerun::config::RobotDescription;
use telerun::kinematics::{serial_to_coupled, Knee, Vec2};
use telerun::mapping::{Joints, LegMapping, MapError, Overdrive, Workspace};

fn hopper() -> LegMapping {
    RobotDescription::load("hopper").unwrap().leg_mapping()
}

fn biped() -> LegMapping {
    RobotDescription::load("biped").unwrap().leg_mapping()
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

#[test]
fn overdrive_extends_the_leg_by_hand_computed_delta() {
    let m = hopper();
    // Device 5 cm down: x_in = (0, −0.27), r_o = 0.27 − 0.235 = 0.035 m,
    // δ = k_o r_o = 5 rad/m × 0.035 m = 0.175 rad.
    let t = m.map(Vector3::new(0.0, 0.0, -0.05), 0.0).unwrap();
    assert!(t.saturated);
    assert!((t.r_o - 0.035).abs() < 1e-12);
    assert!((t.delta - 0.175).abs() < 1e-12);
    // The hopper's knee is behind the leg: extending moves q_1 forward and q_2 back.
    assert!((t.q_da - (t.q_sat + Vec2::new(0.175, -0.175))).norm() < 1e-12);
    // The motor targets stand for a longer, not a turned, leg: same direction, larger radius.
    let commanded = m.leg.foot(t.q_da);
    assert!(commanded.norm() > t.foot.norm());
    assert!(commanded[0].abs() < 1e-12, "leg turned: {commanded:?}");
}

#[test]
fn overdrive_extends_for_both_knees_and_retracts_inside_r_min() {
    let base = hopper();
    for knee in [Knee::Front, Knee::Back] {
        let m = LegMapping { knee, ..base };
        let ray = Vec2::new(0.3f64.sin(), -0.3f64.cos());
        for (x_in, longer) in [(ray * 0.25, true), (ray * 0.05, false)] {
            // Undo K_S = 1 and x_0 to hit the wanted x_in.
            let x_do = x_in - m.x0;
            let t = m.map(Vector3::new(x_do[0], 0.0, x_do[1]), 0.0).unwrap();
            let (r_sat, r_cmd) = (t.foot.norm(), m.leg.foot(t.q_da).norm());
            assert_eq!(
                r_cmd > r_sat,
                longer,
                "{knee:?}: r_sat {r_sat}, commanded {r_cmd}"
            );
            let turned = (m.leg.foot(t.q_da).normalize() - ray).norm();
            assert!(
                turned < 1e-12,
                "{knee:?}: overdrive turned the leg by {turned}"
            );
        }
    }
}

#[test]
fn overdrive_saturates_at_its_limit() {
    let od = Overdrive {
        gain: 5.0,
        limit: 0.5,
    };
    assert_eq!(od.delta(0.5), 0.5);
    assert_eq!(od.delta(-3.0), -0.5);
    assert!((od.delta(0.02) - 0.1).abs() < 1e-15);
    let t = hopper().map(Vector3::new(0.0, 0.0, -10.0), 0.0).unwrap();
    assert_eq!(t.delta, 0.5);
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
                prop_assert!(t.delta.abs() <= 0.5);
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
