//! The quadruped teleoperated through virtual leg pairs (`telerun::mapping::pairs`): two
//! devices through the whole loop (guard, mapping, the simulated robot, feedback, clamp).

use std::f64::consts::PI;

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng as _};
use telerun::config::quadruped::QuadrupedDescription;
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::device::{Device, DeviceSample, ForceCommand};
use telerun::robot::sim::quadruped::QuadrupedRobot;
use telerun::robot::{Robot, RobotCommand};
use telerun::teleop::tick::Teleop;

/// A device pose as a function of loop time (`None`: nothing arrives).
type Pose = Box<dyn FnMut(f64) -> Option<Vector3<f64>>>;

/// What a test looks at every tick: the tick, the joint targets, the forces sent.
type EachTick<'a> = &'a mut dyn FnMut(u64, &[f64], &[ForceCommand; 2]);

/// A device following a [`Pose`]; it keeps the last force it was sent.
struct Track {
    pose: Pose,
    tick: u64,
    last: ForceCommand,
}

impl Device for Track {
    fn poll(&mut self) -> Option<DeviceSample> {
        let t = self.tick as f64 * 0.001;
        self.tick += 1;
        (self.pose)(t).map(|position| DeviceSample {
            seq: self.tick,
            position,
            ..DeviceSample::default()
        })
    }

    fn send(&mut self, command: &ForceCommand) {
        self.last = *command;
    }
}

/// What one run through the loop did.
#[derive(Debug, Default)]
struct Outcome {
    /// Whether the trunk or a knee touched the ground (a fall).
    fell: bool,
    /// The trunk's horizontal travel, m.
    travel: f64,
    /// Its x travel, m.
    forwards: f64,
    /// The lowest foot centre minus the foot's radius (minus the pads' compression), m.
    lowest_foot: f64,
    /// The lowest trunk origin, m.
    lowest_trunk: f64,
    /// The largest force sent to each device, N.
    peak_force: [f64; 2],
    /// Ticks on which each device was sent a force with enable on.
    enabled: [u64; 2],
}

/// Runs the quadruped (its file, with `pairs`) for `seconds` at 1 kHz with two devices of
/// `model` following `poses`; panics on a divergence (the loop's error).
fn drive(
    pairs: &str,
    model: &str,
    seconds: f64,
    poses: [Pose; 2],
    each_tick: EachTick<'_>,
) -> Outcome {
    let mut d = QuadrupedDescription::load("quadruped").unwrap();
    d.mapping.pairs = pairs.parse().unwrap();
    let radius = d.legs.foot_radius_m;
    let model = DeviceDescription::load(model).unwrap();
    let mut robot = QuadrupedRobot::new(&d);
    let description = RobotDescription::Quadruped(Box::new(d));
    let start = RobotCommand::targets(&robot.state().q_u);
    let mut teleop = Teleop::new(&description, &[model.clone(), model], start).unwrap();
    let mut devices: Vec<Box<dyn Device>> = poses
        .into_iter()
        .map(|pose| -> Box<dyn Device> {
            Box::new(Track {
                pose,
                tick: 0,
                last: ForceCommand::default(),
            })
        })
        .collect();
    let start = robot.sim().state().position;
    let mut out = Outcome {
        lowest_foot: f64::INFINITY,
        lowest_trunk: f64::INFINITY,
        ..Outcome::default()
    };
    let ticks = (seconds * 1000.0).round() as u64;
    for i in 0..ticks {
        let sample = teleop
            .tick(i as f64 * 0.001, 0.001, &mut devices, &mut robot)
            .unwrap_or_else(|e| panic!("tick {i}: {e}"));
        let forces = [0, 1].map(|k| ForceCommand {
            force: sample.device[k].force,
            enable: sample.device[k].live,
            ..ForceCommand::default()
        });
        let sample = *sample;
        let state = robot.sim().state();
        // The sim's own `fallen` also counts a trunk lowered below 0.15 m, which a crouching
        // operator does on purpose; a fall here is a knee or the trunk on the ground.
        out.fell |= state.other_contact.norm() > 0.0;
        for f in state.feet {
            out.lowest_foot = out.lowest_foot.min(f[2] - radius);
        }
        out.lowest_trunk = out.lowest_trunk.min(state.position[2]);
        for (k, f) in forces.iter().enumerate() {
            out.peak_force[k] = out.peak_force[k].max(f.force.norm());
            out.enabled[k] += u64::from(f.enable);
        }
        each_tick(i, &sample.q_da, &forces);
    }
    let moved = robot.sim().state().position - start;
    out.travel = moved[0].hypot(moved[1]);
    out.forwards = moved[0];
    out
}

/// The scripted two-device trot (`device::operator::Script::trot`: each pair's feet ±4 cm
/// fore-aft at 2 Hz, lifted as they swing forwards) walks the quadruped forwards. Without slip
/// a pair's stance sweep of 8 cm per cycle moves the trunk 2 Hz × 0.08 m = 0.16 m/s; the
/// elastic trot makes 0.12–0.24 m/s of it (measured 0.20, with a yaw the open loop leaves
/// uncorrected), standing throughout.
#[test]
fn two_devices_trot_the_quadruped_forwards() {
    let out = crate::common::telerun_ok(&[
        "run",
        "--robot",
        "quadruped",
        "--clock",
        "sim",
        "--seconds",
        "10",
        "--json",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let v = report["mean_velocity_last_half_m_s"].as_f64().unwrap();
    assert!((0.12..0.24).contains(&v), "v = {v} m/s");
    assert!(report["error"].is_null(), "{report}");
    assert_eq!(report["stats"]["rejected_samples"], 0);
}

/// One Falcon-sized random smooth track per axis: two sines of 0.3–2 Hz, amplitudes summing
/// to at most the Falcon's half width (5.08 cm), faded in over the first second.
fn random_track(rng: &mut StdRng) -> impl Fn(f64) -> Vector3<f64> {
    let half_width = 0.0508;
    let axes: [[(f64, f64, f64); 2]; 3] = std::array::from_fn(|_| {
        let share = rng.random_range(0.0..1.0);
        std::array::from_fn(|k| {
            let amplitude = half_width * if k == 0 { share } else { 1.0 - share };
            (
                rng.random_range(0.3..2.0),
                amplitude * rng.random_range(0.0..1.0),
                rng.random_range(0.0..2.0 * PI),
            )
        })
    });
    move |t: f64| {
        let fade = (t / 1.0).min(1.0);
        Vector3::from_fn(|axis, _| {
            axes[axis]
                .iter()
                .map(|(f, a, phase)| a * (2.0 * PI * f * t + phase).sin())
                .sum::<f64>()
                * fade
        })
    }
}

/// Random smooth two-device tracks through the whole loop for 20 s each, for every pairing:
/// the second device half a cycle behind the first (its sines' phases shifted by π),
/// independent of it, or with it. None diverges (the loop's error would end the run); every
/// foot's sphere stays above the ground but for its pad's compression (under three times the
/// whole weight on one 20 kN/m pad: 19 mm) and the trunk's origin above its pads' 57 mm
/// less that. A fall (trunk or knee on the ground) is allowed and counted, as is a walk
/// (0.5 m of travel without a fall).
#[test]
fn random_two_device_tracks_never_diverge() {
    let mut rng = StdRng::seed_from_u64(26);
    let (mut walked, mut fell, mut runs) = (0, 0, 0);
    for pairs in ["trot", "pace", "bound"] {
        for family in ["antiphase", "independent", "together"] {
            let first = random_track(&mut rng);
            let second = random_track(&mut rng);
            let a = std::rc::Rc::new(first);
            let b = std::rc::Rc::clone(&a);
            let poses: [Pose; 2] = match family {
                // Every sine shifted by π: minus the track.
                "antiphase" => [
                    Box::new(move |t| Some(a(t))),
                    Box::new(move |t| Some(-b(t))),
                ],
                "independent" => [
                    Box::new(move |t| Some(a(t))),
                    Box::new(move |t| Some(second(t))),
                ],
                _ => [Box::new(move |t| Some(a(t))), Box::new(move |t| Some(b(t)))],
            };
            let out = drive(pairs, "falcon", 20.0, poses, &mut |_, _, _| {});
            runs += 1;
            assert!(out.lowest_foot > -0.019, "{pairs} {family}: {out:?}");
            assert!(
                out.lowest_trunk > 0.057 - 0.019,
                "{pairs} {family}: {out:?}"
            );
            assert!(
                out.peak_force.iter().all(|f| *f <= 8.9 * (1.0 + 1e-12)),
                "{out:?}"
            );
            fell += u32::from(out.fell);
            walked += u32::from(!out.fell && out.travel > 0.5);
            eprintln!(
                "{pairs:5} {family:11}: travel {:.2} m (x {:+.2}), fell {}, lowest foot {:+.4} m",
                out.travel, out.forwards, out.fell, out.lowest_foot
            );
        }
    }
    eprintln!("{runs} runs: {walked} walked, {fell} fell");
}

/// A device that falls silent gets zero force with enable off after the Falcon's 5 ms
/// timeout while the other goes on; its pair's joint targets hold where they were.
#[test]
fn a_silent_device_gets_zero_force_and_its_pair_holds() {
    let mut held = None;
    let out = drive(
        "trot",
        "falcon",
        2.0,
        [
            Box::new(|t| Some(Vector3::new(0.01 * (4.0 * PI * t).sin(), 0.0, 0.0))),
            Box::new(|t| (t < 1.0).then(|| Vector3::new(0.0, 0.0, 0.01 * (4.0 * PI * t).sin()))),
        ],
        &mut |i, q_da, forces| {
            // FL and RR (legs 1 and 2: joints 4–9) are the second trot pair.
            let pair: Vec<f64> = q_da[3..9].to_vec();
            if i == 1010 {
                held = Some(pair.clone());
            }
            if i > 1010 {
                assert_eq!(
                    Some(&pair),
                    held.as_ref(),
                    "tick {i}: the silent pair moved"
                );
                assert!(!forces[1].enable && forces[1].force == Vector3::zeros());
                assert!(forces[0].enable);
            }
        },
    );
    // Live for 1 s plus the 5 ms timeout, then silent.
    assert!((1000..=1006).contains(&out.enabled[1]), "{out:?}");
    assert_eq!(out.enabled[0], 2000);
}

/// `demo --robot quadruped` as the library runs it: 30 s of the scripted two-device trot
/// recorded, its joint targets fitted (a pair's two legs, which one device drives alike, as
/// one series), the fit replayed through the robot's servo. The
/// replay keeps the demonstration's speed within 25 % and each foot's phase against FR within
/// 0.05 of a cycle (the pairs' own and their half cycle apart, as far as a foot's touchdowns
/// are counted), and the gait diagrams and top views of both are written.
#[test]
fn the_scripted_trot_is_fitted_and_replayed() {
    use telerun::app::demo::demo;
    use telerun::app::record::RecordRequest;
    let dir = std::env::temp_dir().join(format!("telerun-quadruped-demo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let request = RecordRequest {
        out: Some(dir.join("trot.csv")),
        ..RecordRequest::scripted("quadruped", 30.0)
    };
    let d = demo(&request, |_| {}).unwrap();
    let replay = &d.replayed.metrics;
    let (demo_feet, replay_feet) = (
        d.footfalls_demo.as_ref().unwrap(),
        replay.footfalls.as_ref().unwrap(),
    );
    eprintln!(
        "demonstration v {:.3} m/s, CoT {:.3}, {demo_feet:?}\nreplay v {:.3} m/s, CoT {:.3}, {replay_feet:?}",
        d.v_demo, d.cot_demo, replay.v_m_s, replay.cot
    );
    assert!(d.v_demo > 0.1, "the demonstration walks: {} m/s", d.v_demo);
    assert!(
        (replay.v_m_s / d.v_demo - 1.0).abs() <= 0.25,
        "replay {} m/s against the demonstration's {}",
        replay.v_m_s,
        d.v_demo
    );
    // The trot's pairs: FL half a cycle after FR in both.
    let fl = demo_feet.phase[1].unwrap();
    assert!((fl - 0.5).abs() < 0.1, "FL at {fl} of FR's cycle");
    for (k, (a, b)) in demo_feet.phase.iter().zip(&replay_feet.phase).enumerate() {
        if let (Some(a), Some(b)) = (a, b) {
            let gap = (a - b).rem_euclid(1.0);
            assert!(gap.min(1.0 - gap) <= 0.05, "foot {k}: {a} against {b}");
        }
    }
    // One series per pair leg: FR's three joints played by RL too, FL's by RR, the
    // abductions mirrored (the mirrored hip frame's y).
    let mirrors: Vec<(usize, Vec<(usize, f64)>)> = d
        .fitted
        .trajectory
        .channels
        .iter()
        .map(|c| {
            (
                c.joint,
                c.mirrors.iter().map(|m| (m.joint, m.sign)).collect(),
            )
        })
        .collect();
    assert_eq!(
        mirrors,
        [
            (1, vec![(10, -1.0)]),
            (2, vec![(11, 1.0)]),
            (3, vec![(12, 1.0)]),
            (4, vec![(7, -1.0)]),
            (5, vec![(8, 1.0)]),
            (6, vec![(9, 1.0)]),
        ]
    );
    // A mirror onto a joint a channel drives is refused, naming what.
    let mut twice = d.fitted.trajectory.clone();
    twice.channels[0].mirrors[0].joint = 2;
    let (key, message) = twice.validate().unwrap_err();
    assert_eq!(key, "channels", "{message}");
    assert!(message.contains("joint 2 is driven twice"), "{message}");
    assert_eq!(d.figures.len(), 4, "{:?}", d.figures);
    for figure in &d.figures {
        let svg = std::fs::read_to_string(figure).unwrap();
        assert!(svg.contains("<svg"), "{}", figure.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The one-device drive (`mapping.drive = "cpg"`: the handle steers the slow trot) through
/// the loop, with the file's margin law (K_m 60 N/m below 6 cm, no centring spring, K_D
/// 2 N s/m). The handle at its zero: the robot stands square (its ZMP 0.127 m from the side
/// edges, above the reference), no step, and every force is zero. The handle held 3 cm
/// forwards: the robot walks forwards, and the force the loop sends, less the damper,
/// is 60 · (0.06 − margin)⁺ N, from the margin the loop recorded — zero while the four feet
/// stand, up to 3.6 N as a trot's diagonal swap brings the ZMP onto the support line.
#[test]
fn one_device_steers_the_trot_and_feels_the_margin() {
    let run = |x: f64, seconds: f64| {
        let mut d = QuadrupedDescription::load("quadruped").unwrap();
        d.mapping.drive = telerun::config::quadruped::DriveMode::Cpg;
        let model = DeviceDescription::load("omega3").unwrap();
        let mut robot = QuadrupedRobot::new(&d);
        let description = RobotDescription::Quadruped(Box::new(d));
        assert_eq!(description.devices(), 1);
        let start = RobotCommand::targets(&robot.state().q_u);
        let mut teleop = Teleop::new(&description, &[model], start).unwrap();
        let mut devices: Vec<Box<dyn Device>> = vec![Box::new(Track {
            pose: Box::new(move |t| Some(Vector3::new(x * (t / 0.5).min(1.0), 0.0, 0.0))),
            tick: 0,
            last: ForceCommand::default(),
        })];
        let x0 = robot.sim().state().position[0];
        let mut samples = Vec::new();
        for i in 0..(seconds * 1000.0) as u64 {
            let s = teleop
                .tick(i as f64 * 0.001, 0.001, &mut devices, &mut robot)
                .unwrap();
            samples.push((
                s.robot.spatial.margin,
                s.device[0].force,
                s.device[0].velocity,
            ));
        }
        (robot.sim().state().position[0] - x0, samples)
    };
    let (moved, standing) = run(0.0, 2.0);
    assert!(moved.abs() < 0.01, "standing, it moved {moved} m");
    for (i, (margin, force, _)) in standing.iter().enumerate().skip(100) {
        assert!(*margin > 0.1, "tick {i}: margin {margin}");
        assert_eq!(*force, Vector3::zeros(), "tick {i}");
    }
    let (moved, walking) = run(0.03, 10.0);
    assert!(moved > 0.2, "it walked {moved} m in 10 s");
    let (mut pushed, mut largest) = (0, 0.0_f64);
    for (i, (margin, force, velocity)) in walking.iter().enumerate() {
        if !margin.is_finite() {
            continue;
        }
        let push = (force + 2.0 * velocity).xy().norm();
        let law = 60.0 * (0.06 - margin).max(0.0);
        assert!(
            (push - law).abs() < 1e-9,
            "tick {i}: {push} N at margin {margin} m"
        );
        pushed += usize::from(push > 0.0);
        largest = largest.max(push);
    }
    eprintln!(
        "walking: {moved:.2} m in 10 s; pushed on {pushed} of 10000 ticks, at most {largest:.2} N"
    );
    assert!(
        pushed > 1000 && largest > 3.0,
        "{pushed} ticks, {largest} N"
    );
}

/// The file's teleoperation sections are checked as it loads, each refusal naming its key: a
/// workspace reaching the stretched knee (l1 + l2 = 0.426 m), a leg angle range up to the hip's
/// level, an abduction range past go1.xml's joint range, x_0 outside the workspace, a body
/// height range the feet cannot follow, a pairing that is none of the three.
#[test]
fn bad_teleoperation_settings_are_refused_by_key() {
    use telerun::config::Setting;
    for (setting, key) in [
        ("workspace.r_max_m=0.43", "workspace.r_max_m"),
        ("workspace.angle_rad=[-1.6, 0.6]", "workspace.angle_rad"),
        (
            "workspace.abduction_rad=[-0.3, 0.9]",
            "workspace.abduction_rad",
        ),
        ("mapping.x0_m=[0.0, 0.08, -0.40]", "mapping.x0_m"),
        (
            "cpg_drive.height_range_m=[-0.06, 0.2]",
            "cpg_drive.height_range_m",
        ),
        ("mapping.pairs=gallop", "gallop"),
    ] {
        let setting: Setting = setting.parse().unwrap();
        let error = RobotDescription::source("quadruped", &[setting])
            .and_then(|source| RobotDescription::from_source(&source))
            .unwrap_err()
            .to_string();
        assert!(error.contains(key), "{key}: {error}");
    }
}

/// The shipped file's pair mapping over each device file's whole workspace box (an 11³ grid,
/// corners included) and the box four times as large, for every pairing and both devices: the
/// feet where the joint targets put them, the knee bent at least as at r_max (cosine rule:
/// 0.94 rad, never straight) and within go1.xml's range, the abduction inside the
/// workspace's range, the hip inside go1's.
#[test]
fn the_files_pairs_never_command_a_straight_knee_over_any_device() {
    let d = QuadrupedDescription::load("quadruped").unwrap();
    let (l1, l2) = (d.legs.thigh_length_m, d.legs.calf_length_m);
    let r_max = d.workspace.r_max_m;
    let knee_at_r_max = ((l1 * l1 + l2 * l2 - r_max * r_max) / (2.0 * l1 * l2)).acos();
    let knee_bent = std::f64::consts::PI - knee_at_r_max;
    for device in ["omega3", "falcon", "virtual"] {
        let model = DeviceDescription::load(device).unwrap();
        for pairs in ["trot", "pace", "bound"] {
            let mut d = d.clone();
            d.mapping.pairs = pairs.parse().unwrap();
            let m = d.pair_mapping();
            let steps = 11;
            for i in 0..steps * steps * steps {
                let at = [i % steps, (i / steps) % steps, i / (steps * steps)];
                let x = Vector3::from_fn(|axis, _| {
                    let (lo, hi) = (model.workspace_min_m[axis], model.workspace_max_m[axis]);
                    lo + (hi - lo) * at[axis] as f64 / (steps - 1) as f64
                });
                for (pair, scale) in [(0, 1.0), (1, 1.0), (0, 4.0), (1, 4.0)] {
                    let x = x * scale;
                    let t = m.map(pair, x).unwrap();
                    for leg in t.legs {
                        let q = leg.q;
                        assert!((m.legs[leg.leg].foot(q) - leg.foot).norm() < 1e-9);
                        let [k_lo, k_hi] = d.legs.knee_range_rad;
                        assert!(
                            q[2] >= knee_bent - 1e-9 && (k_lo..=k_hi).contains(&q[2]),
                            "{device} {pairs} pair {pair} at {x:?}: knee {}",
                            q[2]
                        );
                        let outwards = if leg.leg % 2 == 1 { q[0] } else { -q[0] };
                        let [a_lo, a_hi] = d.workspace.abduction_rad;
                        assert!(
                            (a_lo - 1e-9..=a_hi + 1e-9).contains(&outwards),
                            "{outwards}"
                        );
                        let [h_lo, h_hi] = d.legs.hip_range_rad;
                        assert!((h_lo..=h_hi).contains(&q[1]), "hip {}", q[1]);
                    }
                }
            }
        }
    }
}

/// The one-device handle held 3 cm forwards for 2 s, then silent: its gait fades to standing
/// over `mapping::steer::STAND_S` (0.5 s) instead of standing at once, so no joint target
/// moves more in a tick than the walk itself moved it (standing at once jumped the feet by
/// up to a step), and once faded the targets hold still (no step, no lift).
#[test]
fn a_silent_handle_fades_the_gait_to_standing() {
    let mut d = QuadrupedDescription::load("quadruped").unwrap();
    d.mapping.drive = telerun::config::quadruped::DriveMode::Cpg;
    let model = DeviceDescription::load("omega3").unwrap();
    let mut robot = QuadrupedRobot::new(&d);
    let description = RobotDescription::Quadruped(Box::new(d));
    let start = RobotCommand::targets(&robot.state().q_u);
    let mut teleop = Teleop::new(&description, &[model], start).unwrap();
    let mut devices: Vec<Box<dyn Device>> = vec![Box::new(Track {
        pose: Box::new(|t| (t < 2.0).then(|| Vector3::new(0.03 * (t / 0.5).min(1.0), 0.0, 0.0))),
        tick: 0,
        last: ForceCommand::default(),
    })];
    let mut q = Vec::new();
    for i in 0..3000 {
        let s = teleop
            .tick(i as f64 * 0.001, 0.001, &mut devices, &mut robot)
            .unwrap();
        q.push(s.q_da);
    }
    let step = |range: std::ops::Range<usize>| {
        range
            .map(|i| {
                (0..12)
                    .map(|j| (q[i][j] - q[i - 1][j]).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    };
    let (walking, fading, standing) = (step(1000..2000), step(2000..2600), step(2600..3000));
    eprintln!("largest target step per tick: walking {walking:.5}, fading {fading:.5}, standing {standing:.2e} rad");
    assert!(
        fading <= walking,
        "fading {fading} against walking {walking}"
    );
    assert!(standing < 1e-12, "{standing}");
}
