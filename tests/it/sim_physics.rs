//! Physics of the simulated robots, each against a number derived by hand in its doc comment.

use std::f64::consts::PI;

use rapier2d_f64::prelude::{Pose, RigidBodyBuilder, Vector};
use telerun::config::robot::RobotKind;
use telerun::config::robot::{BipedDescription, HopperDescription};
use telerun::config::RobotDescription;
use telerun::device::operator::{Operator as _, Script};
use telerun::kinematics::Side;
use telerun::kinematics::{Knee, TwoLink, Vec2};
use telerun::robot::sim::actuator::{Motor, MotorParams};
use telerun::robot::sim::contact::{Compliance, Point};
use telerun::robot::sim::world::{Inertia, PlanarWorld, GRAVITY};
use telerun::robot::sim::{exercise, BipedSim, HopperSim, HopperStart};
use telerun::robot::{Robot, RobotCommand, RobotError, RobotState};

fn hopper() -> HopperDescription {
    match RobotDescription::load("hopper").unwrap() {
        RobotDescription::Hopper(d) => d,
        _ => unreachable!("hopper.toml is a hopper"),
    }
}

fn biped() -> BipedDescription {
    match RobotDescription::load("biped").unwrap() {
        RobotDescription::Biped(d) => d,
        _ => unreachable!("biped.toml is a biped"),
    }
}

/// Runs `robot` for `seconds`, commanding `command(t)` before each step, and returns every state.
fn run(
    robot: &mut dyn Robot,
    seconds: f64,
    mut command: impl FnMut(f64) -> Option<RobotCommand>,
) -> Vec<RobotState> {
    let ticks = (seconds / robot.period()).round() as usize;
    (0..ticks)
        .map(|i| {
            if let Some(c) = command(i as f64 * robot.period()) {
                robot.command(&c);
            }
            *robot.step().expect("the simulation stays finite")
        })
        .collect()
}

fn hop(q0: [f64; 2], swing: f64) -> impl FnMut(f64) -> Option<RobotCommand> {
    let mut command = exercise::hop(q0, Knee::Back, swing);
    move |t| Some(command(t))
}

/// A single elastic joint on a fixed base: the hopper's thigh (0.09 kg, 0.12 m rod) on its
/// spring K = 2.95 N m/rad against a motor held still, no gravity. About the hinge
/// I = m l² / 3 = 0.09 × 0.0144 / 3 = 4.32e-4 kg m², so ω = √(K / I) = 82.64 rad/s and the
/// period is 2π / ω = 76.03 ms. Nothing dissipates: after 10 s (130 periods) the amplitude is
/// still the initial 0.1 rad (regression: rapier's multibody damping and solver substeps once
/// drained or pumped it).
#[test]
fn single_elastic_joint_oscillates_at_sqrt_k_over_i() {
    let dt = 1.0 / 2000.0;
    let mut world = PlanarWorld::new(dt);
    world.physics.gravity = Vector::ZERO;
    let top = Vector::new(0.0, 1.0);
    let fixed = world
        .physics
        .insert_body(RigidBodyBuilder::fixed().translation(top));
    let link = world.add_hinged(
        fixed,
        Pose::new(top, 0.0),
        Vec2::zeros(),
        &Inertia::rod(0.09, 0.12),
        0.1,
    );
    let spring = MotorParams {
        inertia: 0.02,
        stiffness: 2.95,
        damping: 0.0,
        coulomb: 0.0,
        smoothing: 1.0,
        viscous: 0.0,
        torque_limit: 10.0,
    };
    let held = Motor { q: 0.0, qd: 0.0 };
    let (mut last, mut crossings, mut late_peak) = (0.1, Vec::new(), 0.0_f64);
    for i in 0..20_000 {
        let ((_, q_u), (_, qd_u)) = (world.pose(link), world.velocity(link));
        world.reset_forces(&[link]);
        world.physics.bodies[link].add_torque(spring.spring_torque(&held, q_u, qd_u), false);
        world.step();
        let (_, q) = world.pose(link);
        if last < 0.0 && q >= 0.0 {
            crossings.push(f64::from(i) * dt);
        }
        if i >= 18_000 {
            late_peak = late_peak.max(q.abs());
        }
        last = q;
    }
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let expected = 2.0 * PI / (2.95_f64 / 4.32e-4).sqrt();
    assert!((expected - 0.076_03).abs() < 1e-5, "hand value {expected}");
    assert!(
        (period / expected - 1.0).abs() < 0.02,
        "period {period} s, expected {expected} s"
    );
    assert!(
        (late_peak - 0.1).abs() < 0.01,
        "amplitude after 10 s: {late_peak} rad"
    );
}

/// Standing on the nominal pose (foot 0.22 m below the hip, motors held there), the hopper
/// sinks onto its springs and settles. Its weight is m g = 0.987 kg × 9.81 m/s² = 9.682 N (the
/// boom adds inertia, not weight), and in equilibrium the ground carries exactly that.
/// By hand (massless links, motors at their targets): the link angle θ solves
/// K (θ − 0.411) = l m g sin θ, i.e. θ ≈ 0.649 rad for K = 2.95 and 0.632 rad for K = 3.1.
#[test]
fn standing_hopper_settles_and_carries_its_weight() {
    let d = hopper();
    let mut sim = HopperSim::new(&d);
    let states = run(&mut sim, 15.0, |_| None);
    let last_second = &states[states.len() - 1000..];
    let weight = 0.987 * GRAVITY;
    assert!((weight - 9.682).abs() < 1e-3);
    let grf = last_second.iter().map(|s| s.foot[0].force[1]).sum::<f64>() / 1000.0;
    assert!(
        (grf / weight - 1.0).abs() < 0.02,
        "ground force {grf} N vs weight {weight} N"
    );
    assert!(last_second.iter().all(|s| s.foot[0].contact));
    let z: Vec<f64> = last_second.iter().map(|s| s.base.position[1]).collect();
    let range =
        z.iter().cloned().fold(f64::MIN, f64::max) - z.iter().cloned().fold(f64::MAX, f64::min);
    assert!(range < 2e-3, "still bouncing by {range} m after 14 s");
    let s = states.last().unwrap();
    for (j, theta) in [(0, 0.649), (1, 0.632)] {
        let q = s.q_u[j].abs();
        assert!(
            (q / theta - 1.0).abs() < 0.05,
            "link {}: {q} rad vs {theta} rad by hand",
            j + 1
        );
    }
}

/// With the motors unpowered and locked (inertia 1e9 kg m², so the springs see fixed motor
/// positions), every friction off and the hopper dropped from 5 cm, the system of bodies,
/// gravity and springs is conservative up to the inelastic foot impact: its energy may only
/// fall. Initially it is all potential: the hip at z = 0.22 + 0.01 (foot radius) + 0.05 m,
/// the thigh's midpoint 0.06 cos 0.411 = 0.055 m below it, the shank's 0.165 m, so
/// Σ m_i g z_i = 9.81 × (0.85 × 0.28 + 0.09 × 0.225 + 0.047 × 0.115) = 2.587 J.
fn stored(sim: &HopperSim) -> f64 {
    sim.ledger().expect("the simulator keeps a ledger").stored()
}

#[test]
fn dropped_hopper_never_gains_energy() {
    let mut d = hopper();
    d.actuators.static_friction_nm = 0.0;
    d.actuators.viscous_friction_nm_s_per_rad = 0.0;
    d.actuators.spring_damping_nm_s_per_rad = [0.0, 0.0];
    d.actuators.motor_inertia_kg_m2 = [1e9, 1e9];
    d.contact.friction = 0.0;
    let start = HopperStart {
        height: 0.05,
        ..HopperStart::standing(Vec2::new(0.0, -0.22))
    };
    let mut sim = HopperSim::with_start(&d, start).unwrap();
    sim.command(&RobotCommand {
        q_d: [0.0; telerun::robot::MAX_JOINTS],
        enabled: false,
    });
    let e0 = stored(&sim);
    assert!((e0 - 2.587).abs() < 1e-3, "initial energy {e0} J");
    let mut worst = f64::MIN;
    for _ in 0..5000 {
        sim.step().unwrap();
        worst = worst.max(stored(&sim));
    }
    assert!(worst <= 1.01 * e0, "energy rose to {worst} J from {e0} J");
}

/// A 2 Hz leg-length oscillation of 0.15 rad in motor space, near the bounce frequency of
/// ≈ 2 Hz (by hand: 200 N/m vertical stiffness, 1.29 kg → 12.4 rad/s), makes the hopper leave the ground with
/// at least 1 cm of foot clearance. Throughout, the rapier joints hold: the foot found from the
/// link angles by FK sits where the shank's body puts it (within 1 mm).
#[test]
fn two_hertz_leg_oscillation_lifts_the_foot() {
    let d = hopper();
    let mut sim = HopperSim::new(&d);
    let q0 = [sim.state().q_a[0], sim.state().q_a[1]];
    let leg: TwoLink = d.leg.two_link();
    let states = run(&mut sim, 10.0, hop(q0, 0.0));
    let clearance = states
        .iter()
        .map(|s| s.foot[0].clearance)
        .fold(0.0, f64::max);
    assert!(clearance >= 0.01, "foot clearance only {clearance} m");
    for s in &states {
        let fk = leg.foot(Vec2::new(s.q_u[0], s.q_u[1]));
        assert!(
            (fk - s.foot[0].in_base).norm() < 1e-3,
            "joint drift at t = {}",
            s.t
        );
    }
}

/// During stance the foot's contact point does not slide more than 5 mm at μ = 0.8, hopping
/// forwards with the leg swinging back as it lands (leg angle 0.1 rad half a period behind the
/// leg length). The foot is a ball of radius r on the shank, so the contact point moves by
/// Δx_centre + r Δθ_shank (a rolling ball's centre moves by −r Δθ with no slip).
#[test]
fn foot_does_not_slip_in_stance() {
    let d = hopper();
    assert_eq!(d.contact.friction, 0.8);
    let r = d.body.foot_radius_m;
    let mut sim = HopperSim::new(&d);
    let q0 = [sim.state().q_a[0], sim.state().q_a[1]];
    let states = run(&mut sim, 10.0, hop(q0, 0.1));
    assert!(
        states.last().unwrap().base.position[0] > 0.5,
        "did not hop forwards"
    );
    let mut stances = 0;
    let mut worst: f64 = 0.0;
    let mut start: Option<&RobotState> = None;
    for s in &states {
        match (s.foot[0].contact, start) {
            (true, None) => start = Some(s),
            (true, Some(s0)) => {
                let slip = (s.foot[0].in_world[0] - s0.foot[0].in_world[0])
                    + r * (s.base.gamma + s.q_u[1] - s0.base.gamma - s0.q_u[1]);
                worst = worst.max(slip.abs());
            }
            (false, Some(_)) => {
                stances += 1;
                start = None;
            }
            (false, None) => {}
        }
    }
    assert!(stances >= 5, "only {stances} stance phases");
    assert!(worst < 5e-3, "the foot slipped {worst} m in stance");
}

/// The biped under ESπ (table 4.2 gains) with its targets at the standing pose: it sinks onto
/// its springs within the first half second, then stands for 10 s with its base height within
/// 2 cm of where it settled, both feet down carrying its weight, 69 kg × 9.81 m/s² = 676.9 N.
#[test]
fn biped_stands_under_esp() {
    let d = biped();
    let mut sim = BipedSim::new(&d);
    let start_height = sim.state().base.position[1];
    let states = run(&mut sim, 10.5, |_| None);
    let settled = states[499].base.position[1];
    for s in &states[500..] {
        let dz = s.base.position[1] - settled;
        assert!(dz.abs() < 0.02, "base moved {dz} m at t = {}", s.t);
        assert!(
            s.foot[0].contact && s.foot[1].contact,
            "a foot lifted at t = {}",
            s.t
        );
    }
    assert!(
        start_height - settled < 0.05,
        "sank {} m",
        start_height - settled
    );
    let last = &states[states.len() - 1000..];
    let load = last
        .iter()
        .map(|s| s.foot[0].force[1] + s.foot[1].force[1])
        .sum::<f64>()
        / 1000.0;
    let weight = 69.0 * GRAVITY;
    assert!((weight - 676.9).abs() < 0.1);
    assert!(
        (load / weight - 1.0).abs() < 0.02,
        "feet carry {load} N of {weight} N"
    );
}

/// The reported ground force is the one rapier applied: over any half second of hopping, the
/// change of the bodies' momentum equals the impulse of the ground force less the weight,
/// Δp = ∫ (f_ground − m g ẑ) dt, in both x (friction) and z (normal force).
#[test]
fn ground_force_accounts_for_the_momentum() {
    let d = hopper();
    let mut sim = HopperSim::new(&d);
    let q0 = [sim.state().q_a[0], sim.state().q_a[1]];
    let mut command = hop(q0, 0.1);
    let weight = Vec2::new(0.0, sim.mass() * GRAVITY);
    for _ in 0..12 {
        let p0 = sim.momentum();
        let mut impulse = Vec2::zeros();
        for _ in 0..500 {
            sim.command(&command(sim.state().t).unwrap());
            let s = sim.step().unwrap();
            impulse += (s.foot[0].force - weight) * 0.001;
        }
        let dp = sim.momentum() - p0;
        assert!(
            (dp - impulse).norm() < 1e-6,
            "Δp {dp:?} vs impulse {impulse:?}"
        );
    }
}

/// The same commands give bit-identical states after 10 s.
#[test]
fn simulation_is_deterministic() {
    let d = hopper();
    let mut a = HopperSim::new(&d);
    let mut b = HopperSim::new(&d);
    let q0 = [a.state().q_a[0], a.state().q_a[1]];
    let sa = run(&mut a, 10.0, hop(q0, 0.15));
    let sb = run(&mut b, 10.0, hop(q0, 0.15));
    assert_eq!(sa.last(), sb.last());
    let bd = biped();
    let mut a = BipedSim::new(&bd);
    let mut b = BipedSim::new(&bd);
    let q0 = a.state().q_u;
    let mut sway_a = exercise::sway(q0, 0.1);
    let mut sway_b = exercise::sway(q0, 0.1);
    let sa = run(&mut a, 10.0, |t| Some(sway_a(t)));
    let sb = run(&mut b, 10.0, |t| Some(sway_b(t)));
    assert_eq!(sa.last(), sb.last());
}

/// A diverging simulation (here: a NaN target reaching the motor controller) is an error that
/// names the tick and the quantity, never a panic or NaN handed on.
#[test]
fn divergence_is_an_error_not_a_panic() {
    let mut sim = HopperSim::new(&hopper());
    sim.step().unwrap();
    let before = *sim.state();
    sim.command(&RobotCommand::targets(&[f64::NAN, 0.0]));
    match sim.step() {
        Err(RobotError::Diverged {
            tick,
            quantity,
            value,
            ..
        }) => {
            assert_eq!(tick, 2);
            assert_eq!(quantity, "q_a_1");
            assert!(value.is_nan());
        }
        other => panic!("expected divergence, got {other:?}"),
    }
    assert_eq!(*sim.state(), before, "the last good state stays");
}

/// With the pitch γ unlocked the hopper is an inverted pendulum on its foot (the base's CoM
/// sits above the hip, the knee behind): standing still, it tips over. It falls, it is not
/// kicked: with a pendulum length of ≈ 0.2 m the time constant is √(0.2 / 9.81) = 0.14 s, and
/// growing from an offset of ~1 cm to 0.3 rad takes ≈ 0.14 s × ln(30) ≈ 0.5 s.
#[test]
fn hopper_with_free_pitch_tips_over() {
    let mut d = hopper();
    d.body.gamma_locked = false;
    let mut sim = HopperSim::new(&d);
    let mut tipped_at = None;
    for _ in 0..5000 {
        let s = sim.step().expect("falls without diverging");
        if s.base.gamma.abs() > 0.3 {
            tipped_at = Some(s.t);
            break;
        }
    }
    let t = tipped_at.unwrap_or_else(|| panic!("γ stayed at {} rad", sim.state().base.gamma));
    assert!(t > 0.2, "tipped within {t} s: a kick, not a fall");
}

/// The energy ledger closes: over 10 s of hopping (the hopper) and of walking (the biped,
/// its feet on the device preset's stepping path, after 2 s to settle onto its springs), the
/// motors' work equals the change of everything stored plus every loss to within 1 % of the
/// work: nothing is created or lost that the ledger does not name.
#[test]
fn the_energy_ledger_closes_for_the_hopper_and_the_biped() {
    let d = hopper();
    let mut sim = HopperSim::new(&d);
    let q0 = [sim.state().q_a[0], sim.state().q_a[1]];
    let start = sim.ledger().unwrap();
    run(&mut sim, 10.0, hop(q0, 0.15));
    let hopper = sim.ledger().unwrap().since(&start);
    let bd = biped();
    let mapping = bd.leg_mapping();
    let mut sim = BipedSim::new(&bd);
    run(&mut sim, 2.0, |_| None);
    let start = sim.ledger().unwrap();
    let mut feet = Side::BOTH.map(|side| Script::preset(RobotKind::Biped, side));
    let states = run(&mut sim, 10.0, |t| {
        let mut q = [0.0; 6];
        for (side, script) in feet.iter_mut().enumerate() {
            let targets = mapping.map(script.target(t), 0.0).unwrap();
            q[3 * side..3 * side + 3].copy_from_slice(&[
                targets.q_da[0],
                targets.q_da[1],
                targets.ankle.unwrap(),
            ]);
        }
        Some(RobotCommand::targets(&q))
    });
    let walked = states.last().unwrap().base.position[0];
    assert!(walked > 1.0, "the biped walked {walked} m");
    let biped = sim.ledger().unwrap().since(&start);
    for (name, l) in [("hopper", hopper), ("biped", biped)] {
        eprintln!(
            "{name}: residual {:.4} J of {:.3} J motor work ({:.2} %)",
            l.residual(),
            l.motor_work,
            100.0 * l.residual() / l.motor_work
        );
        assert!(l.motor_work > 0.0, "{name}: {l:?}");
        assert!(
            l.residual().abs() < 0.01 * l.motor_work,
            "{name}: residual {} J of {} J motor work: {l:?}",
            l.residual(),
            l.motor_work
        );
    }
}

/// The base's acceleration is what an IMU would read less gravity: dropped from 1 m with its
/// motors holding, the hopper falls as one body whose weight is the robot's 0.987 kg and whose
/// inertia adds the boom's 0.296 kg, so the base accelerates at −9.81 × 0.987 / 1.283 =
/// −7.55 m/s² (averaged over the first 0.3 s, while the links settle on their springs).
#[test]
fn the_base_acceleration_of_a_falling_hopper_is_weight_over_inertia() {
    let d = hopper();
    let start = HopperStart {
        height: 1.0,
        ..HopperStart::standing(Vec2::new(0.0, -0.22))
    };
    let mut sim = HopperSim::with_start(&d, start).unwrap();
    let states = run(&mut sim, 0.3, |_| None);
    let mean: f64 =
        states.iter().map(|s| s.base.acceleration[1]).sum::<f64>() / states.len() as f64;
    let expected = -GRAVITY * 0.987 / (0.987 + 0.547 / 1.36_f64.powi(2));
    assert!(
        (mean - expected).abs() < 0.03 * expected.abs(),
        "{mean} m/s², expected {expected}"
    );
    // Integrated over the fall it is the velocity's change.
    let dv: f64 = states.iter().map(|s| s.base.acceleration[1] * 1e-3).sum();
    assert!((dv - states.last().unwrap().base.velocity[1]).abs() < 1e-12);
}

/// The foot pad by hand (k = 20 kN/m, c = 20 N s/m, μ = 0.8): 1 mm deep at rest pushes
/// k p = 20 N and stores ½ k p² = 10 mJ; rising at 2 m/s it would pull (20 − 40 N) and pushes
/// nothing; pushed sideways it holds at most μ F_n, then slides.
#[test]
fn the_foot_pad_pushes_never_pulls_and_slides_at_the_friction_limit() {
    let c = Compliance::from(&hopper().contact);
    assert_eq!((c.stiffness, c.damping, c.friction), (20_000.0, 20.0, 0.8));
    let mut pad = Point::default();
    let at_rest = pad.force(&c, Vec2::new(0.0, -0.001), Vec2::zeros(), 5e-4);
    assert!((at_rest.force - Vec2::new(0.0, 20.0)).norm() < 1e-9);
    assert!((at_rest.normal_energy - 0.01).abs() < 1e-12);
    let rising = pad.force(&c, Vec2::new(0.0, -0.001), Vec2::new(0.0, 2.0), 5e-4);
    assert_eq!(rising.force, Vec2::zeros());
    let mut pad = Point::default();
    pad.force(&c, Vec2::new(0.0, -0.001), Vec2::zeros(), 5e-4);
    // Sliding at 0.1 m/s: the damper alone would ask 2 N, within μ F_n = 16 N: it sticks...
    let stuck = pad.force(&c, Vec2::new(0.0, -0.001), Vec2::new(0.1, 0.0), 5e-4);
    assert!((stuck.force[0] + 20_000.0 * 0.1 * 5e-4 + 20.0 * 0.1).abs() < 1e-9);
    // ...and after 2 cm of travel the spring would hold 400 N: it slides at 16 N.
    let mut slid = stuck;
    for _ in 0..400 {
        slid = pad.force(&c, Vec2::new(0.0, -0.001), Vec2::new(0.1, 0.0), 5e-4);
    }
    assert!((slid.force[0] + 16.0).abs() < 1e-9, "{slid:?}");
    // Off the ground: nothing, and the stretch is forgotten.
    assert_eq!(
        pad.force(&c, Vec2::new(0.0, 0.001), Vec2::zeros(), 5e-4)
            .force,
        Vec2::zeros()
    );
}
