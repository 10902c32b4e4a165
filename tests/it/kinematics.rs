//! Two-link kinematics: FK ∘ IK, the knee branch, the reach errors, the thesis's convention,
//! eq. 3.1 and the virtual-work identity of J_F.

use std::f64::consts::PI;

use telerun::config::RobotDescription;
use telerun::kinematics::{
    coupled_to_serial, coupled_to_serial_matrix, coupled_torque_to_serial, serial_to_coupled,
    serial_torque_to_coupled, thesis, Knee, SolveError, TwoLink, Vec2,
};

fn robots() -> Vec<RobotDescription> {
    ["hopper", "biped"]
        .iter()
        .map(|n| RobotDescription::load(n).expect("built-in robot loads"))
        .collect()
}

/// A dense polar grid over the robot's workspace, boundary included: 200 radii × 720 angles.
fn workspace_grid(r_min: f64, r_max: f64) -> impl Iterator<Item = Vec2> {
    (0..=199).flat_map(move |i| {
        let r = r_min + (r_max - r_min) * f64::from(i) / 199.0;
        (0..720).map(move |k| {
            let a = -PI + 2.0 * PI * f64::from(k) / 720.0;
            Vec2::new(r * a.sin(), -r * a.cos())
        })
    })
}

/// The knee lies on the chosen side of the hip–foot line: the cross product foot × knee is
/// positive for a knee ahead of the line (leg pointing down, knee at +x) and negative behind.
fn knee_side(leg: &TwoLink, q: Vec2) -> f64 {
    let (f, k) = (leg.foot(q), leg.knee(q));
    f[0] * k[1] - f[1] * k[0]
}

#[test]
fn fk_of_ik_returns_the_target_within_1e_9_over_the_workspace() {
    for robot in robots() {
        let m = robot.leg_mapping().unwrap();
        for knee in [Knee::Front, Knee::Back] {
            let mut worst: f64 = 0.0;
            for x in workspace_grid(m.workspace.r_min, m.workspace.r_max) {
                let q = m.leg.solve(x, knee).expect("inside the workspace");
                worst = worst.max((m.leg.foot(q) - x).norm());
                let side = knee_side(&m.leg, q);
                match knee {
                    Knee::Front => {
                        assert!(side > 0.0, "{}: knee not in front at {x:?}", robot.name())
                    }
                    Knee::Back => assert!(side < 0.0, "{}: knee not behind at {x:?}", robot.name()),
                }
            }
            assert!(
                worst < 1e-9,
                "{} {knee:?}: worst FK(IK(x)) error {worst} m",
                robot.name()
            );
        }
    }
}

#[test]
fn ik_reaches_just_below_the_stretched_leg() {
    let leg = TwoLink { l1: 0.12, l2: 0.12 };
    let x = Vec2::new(0.0, -(0.24 - 1e-12));
    let q = leg.solve(x, Knee::Back).expect("just inside the reach");
    assert!((leg.foot(q) - x).norm() < 1e-12);
}

#[test]
fn nominal_hopper_pose_matches_the_hand_computed_link_angle() {
    // Foot 0.22 m straight below the hip with two 0.12 m links: each link makes the angle
    // acos(0.11 / 0.12) = 0.41113786… rad with the leg axis (0.412 by hand).
    let leg = TwoLink { l1: 0.12, l2: 0.12 };
    let q = leg.solve(Vec2::new(0.0, -0.22), Knee::Back).unwrap();
    let expected = (0.11_f64 / 0.12).acos();
    assert!((q[0] + expected).abs() < 1e-12, "q1 = {}", q[0]);
    assert!((q[1] - expected).abs() < 1e-12, "q2 = {}", q[1]);
}

#[test]
fn targets_out_of_reach_and_the_singular_points_are_errors() {
    let leg = TwoLink { l1: 0.12, l2: 0.12 };
    for x in [
        Vec2::new(0.0, -0.24),
        Vec2::new(0.3, 0.0),
        Vec2::new(0.0, -1e6),
    ] {
        assert!(
            matches!(leg.solve(x, Knee::Back), Err(SolveError::OutOfReach { .. })),
            "{x:?}"
        );
    }
    assert!(matches!(
        leg.solve(Vec2::zeros(), Knee::Front),
        Err(SolveError::Folded { .. })
    ));
    // Binary-exact lengths, so that the folded radius |l1 − l2| = 0.125 m is exact too.
    let uneven = TwoLink {
        l1: 0.25,
        l2: 0.125,
    };
    assert!(matches!(
        uneven.solve(Vec2::new(0.0, -0.125), Knee::Front),
        Err(SolveError::Folded { .. })
    ));
    assert!(matches!(
        uneven.solve(Vec2::new(0.0, -0.1), Knee::Front),
        Err(SolveError::Folded { .. })
    ));
    for x in [
        Vec2::new(f64::NAN, -0.2),
        Vec2::new(0.0, f64::INFINITY),
        Vec2::new(f64::NEG_INFINITY, 0.0),
    ] {
        assert!(matches!(
            leg.solve(x, Knee::Back),
            Err(SolveError::NonFinite { .. })
        ));
    }
}

/// Our SOLVE against appendix A's `x2joint` for l1 = l2 = 0.12 m. The expected angles are
/// the appendix's own code evaluated by hand (its frame, after its +π/2), e.g. for the foot
/// at (0, −0.22) in configuration 1: temp_1 = (0.0484)(0.0092) = 4.4528e-4, √ = 0.0211017;
/// temp_2 = 0.0484; q1 = 2 atan2(2·0.12·(−0.22) + 0.0211017, 0.0484) + π/2
/// = 2 (−0.579829) + 1.570796 = 0.411138; q2 = 2 atan2(−0.0528 − 0.0211017, 0.0484) + π/2
/// = −0.411138. Ours reaches them only through the documented conversion
/// (x_thesis = −x, q_thesis = −q, configuration 1 = knee back).
#[test]
fn solve_agrees_with_the_appendix_x2joint_by_hand() {
    let leg = TwoLink { l1: 0.12, l2: 0.12 };
    // (foot in the thesis's frame, configuration, x2joint's q1, q2)
    let cases = [
        ((0.0, -0.22), 1, (0.411138, -0.411138)),
        ((0.0, -0.22), 2, (-0.411138, 0.411138)),
        ((0.05, -0.2), 1, (0.782500, -0.292543)),
        ((0.05, -0.2), 2, (-0.292543, 0.782500)),
        ((-0.04, -0.21), 1, (0.283623, -0.660066)),
        ((-0.04, -0.21), 2, (-0.660066, 0.283623)),
    ];
    for ((x, z), configuration, (q1, q2)) in cases {
        let knee = thesis::knee(configuration).unwrap();
        let ours = leg.solve(thesis::position(Vec2::new(x, z)), knee).unwrap();
        let theirs = thesis::angles(ours);
        assert!(
            (theirs - Vec2::new(q1, q2)).norm() < 2e-6,
            "({x}, {z}) configuration {configuration}: {theirs:?}"
        );
    }
    assert_eq!(thesis::knee(3), None);
}

/// Appendix B's mean motor angles (a0 = 0.3905, −0.1428 rad) in our convention stand for the
/// thesis's hopper as it is drawn: the knee behind the leg (q_2 > q_1 in ours) and the foot
/// a little behind the hip, against the direction of travel (the mean leg angle is
/// (−0.3905 + 0.1428) / 2 = −0.124 rad).
#[test]
fn appendix_b_means_are_a_back_knee_pose_behind_the_hip() {
    let q = thesis::angles(Vec2::new(0.3905, -0.1428));
    assert_eq!(q, Vec2::new(-0.3905, 0.1428));
    let leg = TwoLink { l1: 0.12, l2: 0.12 };
    assert!(knee_side(&leg, q) < 0.0, "knee in front");
    let foot = leg.foot(q);
    assert!(foot[0] < 0.0 && foot[1] < -0.2, "foot at {foot:?}");
    assert!(((q[0] + q[1]) / 2.0 + 0.12385).abs() < 1e-5);
}

#[test]
fn eq_3_1_coupled_and_serial_coordinates_convert_both_ways() {
    let q = Vec2::new(-0.41, 0.37);
    let serial = coupled_to_serial(q);
    // By hand: q̆ = (q_1, q_2 − q_1) = (−0.41, 0.78).
    assert!((serial - Vec2::new(-0.41, 0.78)).norm() < 1e-15);
    assert!((coupled_to_serial_matrix() * q - serial).norm() < 1e-15);
    assert!((serial_to_coupled(serial) - q).norm() < 1e-15);
    // The hip feels τ_1 + τ_2, the knee τ_2.
    let tau = Vec2::new(0.3, -0.5);
    assert!((coupled_torque_to_serial(tau) - Vec2::new(-0.2, -0.5)).norm() < 1e-15);
    assert!((serial_torque_to_coupled(coupled_torque_to_serial(tau)) - tau).norm() < 1e-15);
    // Power is the same in both coordinates: τ̆ · q̆̇ = τ · q̇.
    let qd = Vec2::new(1.7, -2.3);
    let p_serial = coupled_torque_to_serial(tau).dot(&coupled_to_serial(qd));
    assert!((p_serial - tau.dot(&qd)).abs() < 1e-14);
}

#[test]
fn jacobian_transpose_does_the_virtual_work_of_a_foot_force() {
    let leg = TwoLink { l1: 0.12, l2: 0.12 };
    let f = Vec2::new(1.3, 9.7);
    for (q1, q2) in [(-0.41, 0.41), (0.2, 0.9), (-1.0, -0.3), (0.05, 0.06)] {
        let q = Vec2::new(q1, q2);
        let tau = leg.jacobian(q).transpose() * f;
        for dq in [
            Vec2::new(1e-6, 0.0),
            Vec2::new(0.0, 1e-6),
            Vec2::new(-7e-7, 4e-7),
        ] {
            let dx = leg.foot(q + dq) - leg.foot(q);
            let work_foot = f.dot(&dx);
            let work_joints = tau.dot(&dq);
            // Second-order remainder: |f| · (l1 + l2) · |δq|² ≈ 1e-11.
            assert!(
                (work_foot - work_joints).abs() < 1e-11,
                "q = {q:?}, δq = {dq:?}: {work_foot} vs {work_joints}"
            );
        }
    }
}
