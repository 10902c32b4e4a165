//! The biped under any smooth operator (issue: "the biped simulation must survive any
//! operator"): random smooth two-foot handle tracks played through the whole loop, and the
//! ankle torque in a drag.
//!
//! The joint-speed bound is the robot's energy, not a tuning: a joint cannot turn faster than
//! if all the mechanical energy the robot can hold went into the rotation of what lies
//! distal to it, ω_j ≤ √(2 E_max / I_j), with E_max the potential energy of the whole robot
//! raised to its standing height (69 kg · g · 0.84 m), the energy its six springs hold at
//! their torque limits (Σ τ_max² / 2K) and the kinetic energy of the robot at 2 m/s, and I_j
//! the inertia distal to joint j about it with the leg stretched (the smallest it gets: the
//! foot's about the ankle, the shank and foot about the knee, the leg about the hip).

use std::f64::consts::PI;
use std::path::PathBuf;

use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng as _};
use telerun::app::teleop::LoopSpec;
use telerun::app::{ClockKind, OperatorSpec};
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::robot::figure::Figure;
use telerun::robot::RobotCommand;

use crate::common::ringing_rms;
use telerun::teleop::sample::Sample;

/// Seconds each track plays (the issue's 20 s).
const SECONDS: f64 = 20.0;

/// Runs in the property test: a third each stepping in antiphase, with independent feet, and
/// with both feet on one track (jumping).
const RUNS: u64 = 18;

/// How the second foot's track relates to the first's.
#[derive(Debug, Clone, Copy)]
enum Feet {
    /// The first foot's track half a period later (stepping).
    Antiphase,
    /// A track of its own.
    Independent,
    /// The first foot's track (both feet together).
    Together,
}

/// How deep a body's point may sink into the compliant ground, m: the pads' k = 1e5 N/m
/// carries the whole robot's weight (677 N) on one point at 6.8 mm; three times that for
/// impacts.
const SINK_M: f64 = 0.02;

fn biped() -> (RobotDescription, DeviceDescription) {
    let robot = RobotDescription::load("biped").unwrap();
    let device = DeviceDescription::load(robot.default_device()).unwrap();
    (robot, device)
}

/// The bound on |q̇_u,j| derived in the module docs, rad/s, per joint of one leg.
fn speed_bound(robot: &RobotDescription) -> [f64; 3] {
    let RobotDescription::Biped(d) = robot else {
        unreachable!("biped.toml is a biped")
    };
    let b = &d.body;
    let (l1, l2) = (d.leg.thigh_length_m, d.leg.shank_length_m);
    let springs: f64 = (0..6)
        .map(|j| {
            d.actuators.torque_limit_nm[j].powi(2)
                / (2.0 * d.actuators.spring_stiffness_nm_per_rad[j])
        })
        .sum();
    let energy = b.mass_kg * 9.81 * (l1 + l2) + springs + 0.5 * b.mass_kg * 2.0 * 2.0;
    // The foot about the ankle: a box of the foot's length and the ankle's height, its centre
    // 0.2 of the length ahead of the ankle and half the height below it.
    let (fl, ah) = (b.foot_length_m, b.ankle_height_m);
    let foot =
        b.foot_mass_kg * ((fl * fl + ah * ah) / 12.0 + (0.2 * fl).powi(2) + (ah / 2.0).powi(2));
    let rod = |m: f64, l: f64, from: f64| m * l * l / 12.0 + m * (from + l / 2.0).powi(2);
    let knee = rod(b.shank_mass_kg, l2, 0.0) + foot + b.foot_mass_kg * l2 * l2;
    let hip = rod(b.thigh_mass_kg, l1, 0.0)
        + rod(b.shank_mass_kg, l2, l1)
        + foot
        + b.foot_mass_kg * (l1 + l2).powi(2);
    [hip, knee, foot].map(|i| (2.0 * energy / i).sqrt())
}

/// A smooth random track per foot inside the device's workspace: per axis (x, z) the sum of
/// two sines of random frequency in 0.3–2 Hz and random phase, amplitudes summing up to at
/// most the workspace's half width, faded in over the first second (the handle rests at its
/// zero when the loop starts). The second foot's track follows `feet`.
fn track(rng: &mut StdRng, half_width: f64, feet: Feet) -> Vec<[[f64; 2]; 2]> {
    let axis = |rng: &mut StdRng| {
        let total: f64 = rng.random_range(0.2..1.0) * half_width;
        let share: f64 = rng.random_range(0.5..1.0);
        [(total * share), (total * (1.0 - share))].map(|a| {
            (
                a,
                rng.random_range(0.3..2.0),
                rng.random_range(0.0..2.0 * PI),
            )
        })
    };
    let left = [axis(rng), axis(rng)];
    let right = match feet {
        Feet::Independent => [axis(rng), axis(rng)],
        Feet::Antiphase | Feet::Together => left,
    };
    let shift = if matches!(feet, Feet::Antiphase) {
        PI
    } else {
        0.0
    };
    let at = |sines: &[(f64, f64, f64); 2], t: f64, shift: f64| {
        let fade = (t.min(1.0) * PI / 2.0).sin().powi(2);
        fade * sines
            .iter()
            .map(|(a, f, p)| a * (2.0 * PI * f * t + p + shift).sin())
            .sum::<f64>()
    };
    (0..=(SECONDS * 1000.0) as usize)
        .map(|k| {
            let t = k as f64 / 1000.0;
            [
                [at(&left[0], t, 0.0), at(&left[1], t, 0.0)],
                [at(&right[0], t, shift), at(&right[1], t, shift)],
            ]
        })
        .collect()
}

fn write_track(path: &PathBuf, points: &[[[f64; 2]; 2]]) {
    let mut text = String::from("t,dev0_x,dev0_y,dev0_z,dev1_x,dev1_y,dev1_z\n");
    for (k, [l, r]) in points.iter().enumerate() {
        text.push_str(&format!(
            "{},{},0,{},{},0,{}\n",
            k as f64 / 1000.0,
            l[0],
            l[1],
            r[0],
            r[1]
        ));
    }
    std::fs::write(path, text).unwrap();
}

/// What one run showed.
#[derive(Debug, Default)]
struct Run {
    /// The largest |q̇_u| per joint of a leg, rad/s.
    speed: [f64; 3],
    /// The lowest point of any body, m (its sole's, its knee's, its torso's).
    lowest: f64,
    /// The lowest the hip came, m.
    lowest_hip: f64,
    /// Distance walked, m.
    distance: f64,
}

fn play(operator: OperatorSpec) -> Result<Run, String> {
    let (robot, device) = biped();
    let figure = Figure::new(&robot);
    let spec = LoopSpec {
        operator,
        duration: Some(SECONDS),
        queue: (SECONDS * 1000.0) as usize + 1000,
        ..LoopSpec::simulated(robot, device, ClockKind::Sim)
    };
    let mut run = Run {
        lowest: f64::INFINITY,
        lowest_hip: f64::INFINITY,
        ..Run::default()
    };
    let mut first_x = None;
    let outcome = spec
        .start(|_| {})
        .map_err(|e| e.to_string())?
        .drain(
            |samples: &mut dyn Iterator<Item = Sample>| -> Result<(), std::io::Error> {
                for s in samples {
                    let r = &s.robot;
                    for j in 0..6 {
                        run.speed[j % 3] = run.speed[j % 3].max(r.qd_u[j].abs());
                    }
                    for strip in figure.draw(r).strips() {
                        for p in strip.points() {
                            run.lowest = run.lowest.min(p[1]);
                        }
                    }
                    run.lowest_hip = run.lowest_hip.min(r.base.position[1]);
                    let x = r.base.position[0];
                    run.distance = x - *first_x.get_or_insert(x);
                }
                Ok(())
            },
        )
        .map_err(|e| e.to_string())?;
    match outcome.error {
        Some(e) => Err(e.to_string()),
        None => Ok(run),
    }
}

/// Random smooth two-foot tracks (0.3–2 Hz, amplitudes up to the Falcon's workspace) for 20 s
/// each, stepping, with independent feet or with the feet together: every run ends without divergence, every body
/// above the ground (within the pads' compliance), every joint slower than the energy bound.
/// Prints each run's figures.
#[test]
fn random_smooth_operators_never_break_the_biped() {
    let (robot, device) = biped();
    let bound = speed_bound(&robot);
    let half_width = device.workspace_max_m[0];
    let dir = std::env::temp_dir().join(format!("telerun-biped-ops-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = StdRng::seed_from_u64(16);
    let mut worst = [0.0_f64; 3];
    let (mut walked, mut fell) = (0, 0);
    for k in 0..RUNS {
        let path = dir.join(format!("track-{k}.csv"));
        let feet = [Feet::Antiphase, Feet::Independent, Feet::Together][k as usize % 3];
        write_track(&path, &track(&mut rng, half_width, feet));
        let run = play(OperatorSpec::File(path.clone()))
            .unwrap_or_else(|e| panic!("run {k} ({}): {e}", path.display()));
        // Standing height of the hip is 0.84 m less the bent knee: below half, it fell.
        let outcome = if run.lowest_hip < 0.4 {
            fell += 1;
            "fell"
        } else if run.distance.abs() > 1.0 {
            walked += 1;
            "walked"
        } else {
            "stood"
        };
        println!(
            "run {k:2} ({feet:?}): {outcome:6} {:+6.2} m, lowest point {:+.4} m, hip ≥ {:.3} m, |q̇| hip {:.1} knee {:.1} ankle {:.1} rad/s",
            run.distance, run.lowest, run.lowest_hip, run.speed[0], run.speed[1], run.speed[2]
        );
        assert!(
            run.lowest > -SINK_M,
            "run {k}: a body sank to {} m",
            run.lowest
        );
        for j in 0..3 {
            assert!(
                run.speed[j] < bound[j],
                "run {k}: joint {} at {} rad/s, bound {}",
                j + 1,
                run.speed[j],
                bound[j]
            );
            worst[j] = worst[j].max(run.speed[j]);
        }
    }
    println!(
        "{RUNS} runs: {walked} walked, {} stood, {fell} fell; worst |q̇| hip {:.1} knee {:.1} ankle {:.1} rad/s against bounds {:.0} / {:.0} / {:.0}",
        RUNS - walked - fell,
        worst[0],
        worst[1],
        worst[2],
        bound[0],
        bound[1],
        bound[2]
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The issue's own tracks, which diverged before (x = a sin(2πft + s), z = b sin(2πft + s + p),
/// s = 0 left, π right): each now plays its 20 s.
#[test]
fn the_issues_diverging_tracks_play_through() {
    let dir = std::env::temp_dir().join(format!("telerun-biped-issue-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (k, (f, a, b, p)) in [
        (0.8, 0.04, 0.02, PI / 2.0),
        (1.0, 0.035, 0.015, PI / 2.0),
        (1.0, 0.04, 0.02, PI / 2.0),
        (0.8, 0.04, 0.02, 0.0),
    ]
    .into_iter()
    .enumerate()
    {
        let points: Vec<[[f64; 2]; 2]> = (0..=(SECONDS * 1000.0) as usize)
            .map(|i| {
                let t = i as f64 / 1000.0;
                [0.0, PI].map(|s| {
                    let w = 2.0 * PI * f * t + s;
                    [a * w.sin(), b * (w + p).sin()]
                })
            })
            .collect();
        let path = dir.join(format!("issue-{k}.csv"));
        write_track(&path, &points);
        let run = play(OperatorSpec::File(path)).unwrap_or_else(|e| panic!("track {k}: {e}"));
        println!("issue track {k}: {:+.2} m in {SECONDS} s", run.distance);
        assert!(
            run.lowest > -SINK_M,
            "track {k}: a body sank to {}",
            run.lowest
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The ankle's torque over the last 2 of 6 s after the left leg's targets step from standing
/// to a deeply bent knee (the first targets of a study's trial, held from the standing pose):
/// its ringing RMS, or the divergence.
fn ringing_after_a_step(robot: &RobotDescription) -> Result<f64, String> {
    let mut sim = telerun::robot::sim::simulate(robot);
    let standing = sim.state().q_a;
    let mut q = standing;
    q[..3].copy_from_slice(&[0.52, -1.49, 0.97]);
    sim.command(&RobotCommand::targets(&q[..6]));
    let mut tau = Vec::new();
    for k in 0..6000 {
        let s = sim.step().map_err(|e| e.to_string())?;
        if k >= 4000 {
            tau.push(s.tau_j[2]);
        }
    }
    Ok(ringing_rms(&tau))
}

/// Regression: the foot rang on its ankle spring at 30 Hz (√(K/I) of 423 N m/rad against the
/// foot's 0.012 kg m²), a mode the 1.6 kg m² motor cannot follow and ESπ therefore cannot
/// damp; a step of the targets set it ringing at ±300 N m for good, and random Θ of a study
/// diverged within seconds (qd_u_3 ≈ 1000 rad/s; the ringing folded the ankle past ±π, where
/// the wrapped link angle stepped the spring torque by 2πK). With the springs' own damping
/// (biped.toml) the ringing dies out; without it, it does not.
#[test]
fn a_step_of_the_targets_rings_down() {
    let (robot, _) = biped();
    let damped = ringing_after_a_step(&robot).expect("the damped biped never diverges");
    println!("ankle ringing 4–6 s after the step: {damped:.4} N m RMS");
    assert!(damped < 0.5, "{damped} N m RMS");
    let RobotDescription::Biped(mut undamped) = robot else {
        unreachable!()
    };
    undamped.actuators.spring_damping_nm_s_per_rad = [0.0; 6];
    match ringing_after_a_step(&RobotDescription::Biped(undamped)) {
        Ok(rms) => {
            println!("undamped: {rms:.1} N m RMS");
            assert!(rms > 10.0, "undamped: {rms} N m RMS");
        }
        Err(diverged) => println!("undamped: {diverged}"),
    }
}

/// A fall is a fall: with its knees folded as far as the targets go (the motors at their
/// torque limits) the biped sinks onto its knees and stays there, every body above the ground
/// within the pads' compliance, the knees carrying it (before the knees had colliders, a
/// collapsed leg passed through the floor).
#[test]
fn a_collapsed_biped_rests_on_its_knees() {
    let (robot, _) = biped();
    let figure = Figure::new(&robot);
    let mut sim = telerun::robot::sim::simulate(&robot);
    let mut q = sim.state().q_a;
    for leg in 0..2 {
        q[3 * leg..3 * leg + 3].copy_from_slice(&[1.2, -2.6, 1.4]);
    }
    sim.command(&RobotCommand::targets(&q[..6]));
    let mut lowest = f64::INFINITY;
    let mut knee_down = false;
    for _ in 0..5000 {
        let s = sim.step().expect("a collapse does not diverge");
        for strip in figure.draw(s).strips() {
            for p in strip.points() {
                lowest = lowest.min(p[1]);
            }
        }
        // The knee is each leg strip's second point.
        knee_down |= figure.draw(s).strips()[1..]
            .iter()
            .any(|leg| leg.points()[1][1] < 0.01);
    }
    let hip = sim.state().base.position[1];
    println!("collapsed: hip at {hip:.3} m, lowest point {lowest:+.4} m");
    assert!(
        knee_down,
        "the knees never reached the ground (hip at {hip} m)"
    );
    assert!(lowest > -SINK_M, "a body sank to {lowest} m");
    assert!(hip > 0.1, "the hip came down to {hip} m");
}
