//! Feedback laws against hand-computed forces, the damped inverse near singular poses, the
//! Ω_y lock, and the force clamp under any input.

use nalgebra::Vector3;
use proptest::prelude::*;
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::feedback::{
    support_distance, BipedFeedback, BipedSignals, DeviceMotion, FeedbackError, Force, ForceLimit,
    HopperFeedback, HopperSignals, JacobianDamping, QuadrupedFeedback, QuadrupedSignals,
};
use telerun::kinematics::Side;
use telerun::kinematics::{Mat2, TwoLink, Vec2};
use telerun::robot::RobotState;

const G: f64 = 9.81;

fn hopper() -> (TwoLink, HopperFeedback) {
    let RobotDescription::Hopper(d) = RobotDescription::load("hopper").unwrap() else {
        unreachable!("hopper.toml is a hopper")
    };
    (d.leg.two_link(), d.feedback())
}

fn biped() -> BipedFeedback {
    let RobotDescription::Biped(d) = RobotDescription::load("biped").unwrap() else {
        unreachable!("biped.toml is a biped")
    };
    d.feedback()
}

fn quadruped() -> QuadrupedFeedback {
    let RobotDescription::Quadruped(d) = RobotDescription::load("quadruped").unwrap() else {
        unreachable!("quadruped.toml is a quadruped")
    };
    d.feedback()
}

fn at_rest(position: Vector3<f64>) -> DeviceMotion {
    DeviceMotion {
        position,
        velocity: Vector3::zeros(),
    }
}

fn omega3() -> ForceLimit {
    DeviceDescription::load("omega3").unwrap().force_limit()
}

#[test]
fn standing_hopper_feels_half_its_weight_by_hand() {
    // Nominal pose: links at ∓θ, cos θ = 0.11 / 0.12. The ground pushes the foot up with the
    // weight F = 0.987 kg × 9.81 m/s² = 9.6825 N. Statics of the links: τ_j = −Q_u = −J_Fᵀ f,
    // with J_F columns l(cos q_i, sin q_i): τ_j = (l sin θ F, −l sin θ F) = (0.46435, −0.46435) N m.
    let (leg, law) = hopper();
    let theta = (0.11_f64 / 0.12).acos();
    let weight = 0.987 * G;
    let tau = 0.12 * theta.sin() * weight;
    assert!((tau - 0.464_35).abs() < 1e-5, "hand value of τ: {tau}");
    let robot = HopperSignals {
        q_u: Vec2::new(-theta, theta),
        tau_j: Vec2::new(tau, -tau),
    };
    let f_ext = law.foot_force(&leg, robot.q_u, robot.tau_j);
    assert!(
        (f_ext - Vec2::new(0.0, weight)).norm() < 1e-9,
        "f_ext = {f_ext:?}"
    );
    // Device at its zero and at rest: f_Ω = K_F f_ext = 0.5 × 9.6825 N upwards.
    let f = law
        .force(&leg, &robot, &at_rest(Vector3::zeros()), omega3())
        .unwrap();
    assert!(
        (f - Vector3::new(0.0, 0.0, 0.5 * weight)).norm() < 1e-9,
        "f_Ω = {f:?}"
    );
}

#[test]
fn device_spring_damper_and_lateral_lock_by_hand() {
    let (leg, law) = hopper();
    let theta = (0.11_f64 / 0.12).acos();
    let unloaded = HopperSignals {
        q_u: Vec2::new(-theta, theta),
        tau_j: Vec2::zeros(),
    };
    // x_do = (0.02, 0.001, −0.01) m, ẋ_do = (0.1, 0.01, 0) m/s with K_P = 50 N/m, K_D = 2 N s/m,
    // lateral 1500 N/m and 5 N s/m:
    // f_x = −50 × 0.02 − 2 × 0.1 = −1.2 N; f_y = −1500 × 0.001 − 5 × 0.01 = −1.55 N;
    // f_z = −50 × (−0.01) = 0.5 N.
    let device = DeviceMotion {
        position: Vector3::new(0.02, 0.001, -0.01),
        velocity: Vector3::new(0.1, 0.01, 0.0),
    };
    let f = law.force(&leg, &unloaded, &device, omega3()).unwrap();
    assert!((f - Vector3::new(-1.2, -1.55, 0.5)).norm() < 1e-12, "{f:?}");
}

#[test]
fn damped_inverse_stays_bounded_at_the_stretched_leg() {
    let leg = TwoLink { l1: 0.12, l2: 0.12 };
    let damping = JacobianDamping {
        sigma_min: 0.02,
        lambda_max: 0.02,
    };
    let tau = Vec2::new(0.3, -0.2);
    for gap in [0.0, 1e-9, 1e-5, 1e-3] {
        let q = Vec2::new(-gap, gap);
        let f = damping.solve_transpose(&leg.jacobian(q), tau);
        assert!(f.iter().all(|v| v.is_finite()));
        // Each singular direction is amplified by σ / (σ² + λ²). With λ_max equal to the
        // threshold σ_t, in the fade-in λ² = σ_t² − σ² and the gain is σ / σ_t² ≤ 1 / σ_t;
        // without damping (σ ≥ σ_t) it is 1 / σ ≤ 1 / σ_t. So ‖f‖ ≤ ‖τ‖ / 0.02 m.
        assert!(
            f.norm() <= tau.norm() / 0.02 + 1e-9,
            "gap {gap}: |f| = {}",
            f.norm()
        );
    }
}

#[test]
fn damped_inverse_is_exact_away_from_singularities_and_continuous_at_the_threshold() {
    let damping = JacobianDamping {
        sigma_min: 0.02,
        lambda_max: 0.02,
    };
    let j = Mat2::new(0.11, 0.11, -0.05, 0.05);
    let q = Vec2::new(0.4, -0.1);
    let exact = j.transpose().try_inverse().unwrap() * q;
    assert!((damping.solve_transpose(&j, q) - exact).norm() < 1e-12);
    // Just above and just below the threshold σ_min = 0.02 the answers agree.
    let at = |s: f64| Mat2::new(0.1, 0.0, 0.0, s);
    let above = damping.solve_transpose(&at(0.02 + 1e-9), q);
    let below = damping.solve_transpose(&at(0.02 - 1e-9), q);
    assert!((above - below).norm() < 1e-5, "{above:?} vs {below:?}");
}

#[test]
fn biped_feedback_by_hand() {
    let law = biped();
    // CoM at 0.05 m, feet at −0.1 and 0.2 m: s = 0.05 − 0.2 = −0.15 m (CoM behind the front foot).
    assert!((support_distance(0.05, [-0.1, 0.2]) + 0.15).abs() < 1e-15);
    let robot = BipedSignals {
        com_x: 0.05,
        foot_x: [-0.1, 0.2],
        f_z: [340.0, 0.0],
    };
    let falcon = DeviceDescription::load("falcon").unwrap().force_limit();
    // Left: f_x = 30 N/m × (−0.15 m) = −4.5 N; f_z = 0.01 × 340 N = 3.4 N; device at rest.
    let left = law
        .force(Side::Left, &robot, &at_rest(Vector3::zeros()), falcon)
        .unwrap();
    assert!(
        (left - Vector3::new(-4.5, 0.0, 3.4)).norm() < 1e-12,
        "{left:?}"
    );
    // Right foot unloaded, device moving up at 0.5 m/s: f_z = −2 N s/m × 0.5 m/s = −1 N.
    let moving = DeviceMotion {
        position: Vector3::zeros(),
        velocity: Vector3::new(0.0, 0.0, 0.5),
    };
    let right = law.force(Side::Right, &robot, &moving, falcon).unwrap();
    assert!(
        (right - Vector3::new(-4.5, 0.0, -1.0)).norm() < 1e-12,
        "{right:?}"
    );
}

#[test]
fn forces_are_clamped_to_the_rated_force_keeping_direction() {
    let limit = ForceLimit { rated: 12.0 };
    let f = limit.clamp(Force::new(30.0, 0.0, 40.0));
    assert!((f - Force::new(7.2, 0.0, 9.6)).norm() < 1e-12);
    assert_eq!(
        limit.clamp(Force::new(1.0, -2.0, 3.0)),
        Force::new(1.0, -2.0, 3.0)
    );
    assert_eq!(limit.clamp(Force::new(f64::NAN, 0.0, 0.0)), Force::zeros());
    let huge = limit.clamp(Force::new(f64::MAX, f64::MAX, 0.0));
    assert!((huge - Force::new(1.0, 1.0, 0.0) * (12.0 / 2f64.sqrt())).norm() < 1e-12);
    // A hopper pressed hard into the ground: the law's output is clamped too.
    let (leg, law) = hopper();
    let theta = (0.11_f64 / 0.12).acos();
    let robot = HopperSignals {
        q_u: Vec2::new(-theta, theta),
        tau_j: Vec2::new(50.0, -50.0),
    };
    let f = law
        .force(&leg, &robot, &at_rest(Vector3::zeros()), limit)
        .unwrap();
    assert!((f.norm() - 12.0).abs() < 1e-12);
    assert!(f[2] > 0.0 && f[0].abs() < 1e-9);
}

#[test]
fn non_finite_signals_are_errors_naming_the_signal() {
    let (leg, law) = hopper();
    let ok = HopperSignals {
        q_u: Vec2::new(-0.4, 0.4),
        tau_j: Vec2::zeros(),
    };
    let bad_tau = HopperSignals {
        tau_j: Vec2::new(f64::NAN, 0.0),
        ..ok
    };
    assert_eq!(
        law.force(&leg, &bad_tau, &at_rest(Vector3::zeros()), omega3()),
        Err(FeedbackError::NonFinite { signal: "tau_j" })
    );
    let bad_device = DeviceMotion {
        position: Vector3::zeros(),
        velocity: Vector3::new(0.0, f64::INFINITY, 0.0),
    };
    assert_eq!(
        law.force(&leg, &ok, &bad_device, omega3()),
        Err(FeedbackError::NonFinite { signal: "xd_do" })
    );
    let robot = BipedSignals {
        com_x: f64::NAN,
        foot_x: [0.0, 0.0],
        f_z: [0.0, 0.0],
    };
    assert_eq!(
        biped().force(Side::Left, &robot, &at_rest(Vector3::zeros()), omega3()),
        Err(FeedbackError::NonFinite { signal: "com_x" })
    );
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -20.0..20.0f64,
        3 => proptest::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => Just(f64::MAX),
    ]
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

proptest! {
    // Failures found here become named regression tests below, not a regressions file.
    #![proptest_config(ProptestConfig { cases: 4000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn hopper_force_is_finite_and_within_the_rated_force(
        s in proptest::collection::vec(any_f64(), 10), rated in 0.1..50.0f64, uneven in any::<bool>()
    ) {
        let (leg, law) = hopper();
        // Unequal links fold at r = |l1 − l2| > 0: a second kind of singular pose.
        let leg = if uneven { TwoLink { l1: leg.l1, l2: leg.l2 * 1.5 } } else { leg };
        let robot = HopperSignals { q_u: Vec2::new(s[0], s[1]), tau_j: Vec2::new(s[2], s[3]) };
        let device = DeviceMotion {
            position: Vector3::new(s[4], s[5], s[6]),
            velocity: Vector3::new(s[7], s[8], s[9]),
        };
        match law.force(&leg, &robot, &device, ForceLimit { rated }) {
            Ok(f) => {
                prop_assert!(all_finite(&s), "accepted a non-finite signal");
                prop_assert!(all_finite(f.as_slice()), "{f:?}");
                prop_assert!(f.norm() <= rated * (1.0 + 1e-12), "|f| = {} > {rated}", f.norm());
            }
            Err(FeedbackError::NonFinite { .. }) => prop_assert!(!all_finite(&s)),
        }
    }

    #[test]
    fn biped_force_is_finite_and_within_the_rated_force(
        s in proptest::collection::vec(any_f64(), 11), rated in 0.1..50.0f64, right in any::<bool>()
    ) {
        let robot = BipedSignals { com_x: s[0], foot_x: [s[1], s[2]], f_z: [s[3], s[4]] };
        let device = DeviceMotion {
            position: Vector3::new(s[5], s[6], s[7]),
            velocity: Vector3::new(s[8], s[9], s[10]),
        };
        let side = if right { Side::Right } else { Side::Left };
        match biped().force(side, &robot, &device, ForceLimit { rated }) {
            Ok(f) => {
                prop_assert!(all_finite(&s));
                prop_assert!(all_finite(f.as_slice()), "{f:?}");
                prop_assert!(f.norm() <= rated * (1.0 + 1e-12));
            }
            Err(FeedbackError::NonFinite { .. }) => prop_assert!(!all_finite(&s)),
        }
    }

    #[test]
    fn quadruped_force_is_finite_and_within_the_rated_force(
        s in proptest::collection::vec(any_f64(), 7), rated in 0.1..50.0f64, pair in 0..2usize
    ) {
        let robot = QuadrupedSignals { s: s[0], s_y: s[1], f_z: [s[2], s[3]] };
        let device = DeviceMotion {
            position: Vector3::zeros(),
            velocity: Vector3::new(s[4], s[5], s[6]),
        };
        match quadruped().force(pair, &robot, &device, ForceLimit { rated }) {
            Ok(f) => {
                prop_assert!(all_finite(&s));
                prop_assert!(all_finite(f.as_slice()), "{f:?}");
                prop_assert!(f.norm() <= rated * (1.0 + 1e-12));
            }
            Err(FeedbackError::NonFinite { .. }) => prop_assert!(!all_finite(&s)),
        }
    }

    #[test]
    fn clamp_of_any_vector_is_finite_and_within_the_rated_force(
        x in any_f64(), y in any_f64(), z in any_f64(), rated in 0.1..50.0f64
    ) {
        let f = ForceLimit { rated }.clamp(Force::new(x, y, z));
        prop_assert!(all_finite(f.as_slice()));
        prop_assert!(f.norm() <= rated * (1.0 + 1e-12));
    }
}

/// Regression (proptest): CoM and front foot both at f64::MAX left only the device's velocity
/// after scaling, so small that its squared norm underflowed to zero and the clamp let a 19 N
/// force through to a 0.1 N device.
#[test]
fn tiny_scaled_forces_are_still_clamped() {
    let robot = BipedSignals {
        com_x: f64::MAX,
        foot_x: [0.0, f64::MAX],
        f_z: [0.0, 0.0],
    };
    let device = DeviceMotion {
        position: Vector3::zeros(),
        velocity: Vector3::new(0.0, -3.820390772463178, 8.585997923164026),
    };
    let f = biped()
        .force(Side::Left, &robot, &device, ForceLimit { rated: 0.1 })
        .unwrap();
    assert!(f.norm() <= 0.1 * (1.0 + 1e-12), "|f| = {}", f.norm());
}

/// A quadruped's state by hand: feet at the corners of a 0.38 × 0.26 m rectangle (FR, FL, RR,
/// RL at (±0.19, ∓0.13) in B), the CoM at (0.02, 0.01), each foot pressing `f_z`.
fn quadruped_state(contact: [bool; 4], f_z: [f64; 4]) -> RobotState {
    let mut state = RobotState::default();
    for (i, foot) in state.foot.iter_mut().enumerate() {
        let (x, y) = ([0.19, 0.19, -0.19, -0.19][i], [-0.13, 0.13, -0.13, 0.13][i]);
        foot.contact = contact[i];
        foot.in_base = Vec2::new(x, -0.25);
        foot.lateral.in_base = y;
        foot.force = Vec2::new(0.0, f_z[i]);
    }
    state.com_in_base = Vec2::new(0.02, 0.0);
    state.spatial.com_y = [0.01, 0.01];
    state
}

/// The signals of eq. 4.7–4.9 for four legs, worked by hand. On four feet: s = 0.02 − 0.19 =
/// −0.17 m, s_y = 0.01 − 0 (the rectangle's middle); each trot pair (FR+RL, FL+RR) carries its
/// feet's 30 + 32 and 31 + 33 N. On the diagonal FR–RL alone (the line y = −(0.13/0.19) x):
/// the line through the CoM along x meets it at x = −0.01 · 0.19/0.13, so s = 0.02 + 0.0146 m;
/// along y at y = −0.02 · 0.13/0.19, so s_y = 0.01 + 0.0137 m. In flight every foot counts.
#[test]
fn quadruped_signals_by_hand() {
    let trot = [[0, 3], [1, 2]];
    let f_z = [30.0, 31.0, 33.0, 32.0];
    let four = quadruped_state([true; 4], f_z).quadruped_signals(trot);
    assert!((four.s + 0.17).abs() < 1e-12, "{four:?}");
    assert!((four.s_y - 0.01).abs() < 1e-12, "{four:?}");
    assert_eq!(four.f_z, [62.0, 64.0]);
    let diagonal = quadruped_state([true, false, false, true], f_z).quadruped_signals(trot);
    assert!(
        (diagonal.s - (0.02 + 0.01 * 0.19 / 0.13)).abs() < 1e-12,
        "{diagonal:?}"
    );
    assert!(
        (diagonal.s_y - (0.01 + 0.02 * 0.13 / 0.19)).abs() < 1e-12,
        "{diagonal:?}"
    );
    let flight = quadruped_state([false; 4], [0.0; 4]).quadruped_signals(trot);
    assert_eq!((flight.s, flight.s_y), (four.s, four.s_y));
    // Bound pairs (FR+FL, RR+RL): the front pair's and the rear pair's loads.
    let bound = quadruped_state([true; 4], f_z).quadruped_signals([[0, 1], [2, 3]]);
    assert_eq!(bound.f_z, [61.0, 65.0]);
}

/// The quadruped's law with its file's gains (K_F 10 N/m, 50 N/m, 0.05; K_D 2 N s/m) on the
/// four-feet signals above: f = (10 · −0.17, 50 · 0.01, 0.05 · 62) = (−1.7, 0.5, 3.1) N for the
/// first pair at rest, the damper's −2 v added when the handle moves.
#[test]
fn quadruped_force_by_hand() {
    let signals = QuadrupedSignals {
        s: -0.17,
        s_y: 0.01,
        f_z: [62.0, 64.0],
    };
    let still = DeviceMotion {
        position: Vector3::zeros(),
        velocity: Vector3::zeros(),
    };
    let f = quadruped().force(0, &signals, &still, omega3()).unwrap();
    assert!((f - Force::new(-1.7, 0.5, 3.1)).norm() < 1e-12, "{f}");
    let moving = DeviceMotion {
        velocity: Vector3::new(0.1, -0.2, 0.3),
        ..still
    };
    let f = quadruped().force(1, &signals, &moving, omega3()).unwrap();
    assert!((f - Force::new(-1.9, 0.9, 3.2 - 0.6)).norm() < 1e-12, "{f}");
}
