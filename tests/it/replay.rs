//! The replay metrics against hand-computed values, and a fitted demonstration replayed.

use crate::common::telerun;
use telerun::replay::{cot_v0, K};

/// Eq. 3.10 by hand: CoT_v0 = CoT · k⁻¹ · max(k, ((v − v0)/(2 v0))²).
#[test]
fn cot_v0_by_hand() {
    assert_eq!(K, 0.01);
    // At v = v0 the velocity term saturates at k: CoT_v0 = CoT.
    assert!((cot_v0(0.25, 0.6, 0.6) - 0.25).abs() < 1e-15);
    // Within the saturation (|v − v0| ≤ 0.2 v0): still CoT. v = 0.66: ((0.06)/(1.2))² = 0.0025 < k.
    assert!((cot_v0(0.25, 0.66, 0.6) - 0.25).abs() < 1e-15);
    // Beyond: v = 0.3, v0 = 0.6 → ((−0.3)/1.2)² = 0.0625 → 0.25 × 6.25 = 1.5625.
    assert!((cot_v0(0.25, 0.3, 0.6) - 1.5625).abs() < 1e-12);
    // Hopping backwards: CoT = −0.2 → punished to +2.0, and v far from v0: v = −0.1, v0 = 0.5 →
    // ((−0.6)/1.0)² = 0.36 → 2.0 × 36 = 72.
    assert!((cot_v0(-0.2, -0.1, 0.5) - 72.0).abs() < 1e-9);
}

/// A demonstration recorded, fitted and replayed at Θ0 hops on at nearly the demonstrated
/// speed (the fit reproduces the motor targets, not the start-up), with a positive CoT.
#[test]
fn a_fitted_demonstration_replays_at_its_speed() {
    let dir = std::env::temp_dir();
    let csv = dir.join(format!("telerun-replay-{}.csv", std::process::id()));
    let traj = dir.join(format!("telerun-replay-{}-traj.json", std::process::id()));
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_telerun"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        out.stdout
    };
    run(&[
        "record",
        "--seconds",
        "20",
        "--force",
        "--out",
        csv.to_str().unwrap(),
    ]);
    run(&[
        "fit",
        csv.to_str().unwrap(),
        "--force",
        "--out",
        traj.to_str().unwrap(),
    ]);
    let report: serde_json::Value =
        serde_json::from_slice(&run(&["replay", traj.to_str().unwrap()])).unwrap();
    let (v, v0) = (
        report["v_m_s"].as_f64().unwrap(),
        report["v0_m_s"].as_f64().unwrap(),
    );
    assert!(
        (v - v0).abs() < 0.15 * v0,
        "replayed at {v} m/s, demonstrated {v0} m/s"
    );
    let cot = report["cot"].as_f64().unwrap();
    assert!(cot > 0.0 && cot < 5.0, "CoT {cot}");
    let hops = report["hops"].as_u64().unwrap();
    assert!((18..=22).contains(&hops), "{hops} hops in 20 periods");
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args(["replay", traj.to_str().unwrap(), "--theta", "A3=1"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown parameter `A3`"));
    for f in [&csv, &csv.with_extension("json"), &traj] {
        std::fs::remove_file(f).ok();
    }
}

fn replay(args: &[&str]) -> serde_json::Value {
    let out = telerun(&[&["replay"], args].concat());
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The thesis's own gait (appendix B at table 3.4's Θ0, converted to our convention) hops
/// forwards, one hop per period, and the report carries table 3.5's Θ0 row beside it.
#[test]
fn the_thesis_gait_hops_forwards_beside_table_3_5() {
    let r = replay(&["thesis"]);
    assert!(r["v_m_s"].as_f64().unwrap() > 0.1, "{r}");
    assert!(r["cot"].as_f64().unwrap() > 0.0, "{r}");
    assert_eq!(r["hops"], 20);
    assert_eq!(r["theta"]["phase"][1], 0.195);
    assert!(
        (r["theta"]["omega"].as_f64().unwrap() - 2.0 * std::f64::consts::PI * 2.038).abs() < 1e-12
    );
    assert_eq!(r["thesis"]["cot"], serde_json::json!([0.2467, 0.0214]));
    assert_eq!(r["thesis"]["v_m_s"], serde_json::json!([0.6268, 0.0283]));
    // The ledger closes over the episode.
    let ledger = &r["ledger"];
    let work = ledger["motor_work"].as_f64().unwrap();
    assert!(
        ledger["residual"].as_f64().unwrap().abs() < 0.01 * work,
        "{ledger}"
    );
    assert_eq!(ledger["spring_input"], r["energy_j"]);
}

/// `--episodes N` adds the spread of N episodes from varied starts and leaves the nominal
/// episode as it is; the spread's figures order as they must (min ≤ mean ≤ max, std ≥ 0) and
/// the starts do vary.
#[test]
fn episodes_report_a_spread_and_keep_the_nominal_episode() {
    let short = ["thesis", "--transient", "2", "--periods", "4"];
    let nominal = replay(&short);
    let varied = replay(&[&short[..], &["--episodes", "3", "--seed", "5"]].concat());
    assert_eq!(varied["v_m_s"], nominal["v_m_s"]);
    let spread = &varied["spread"];
    assert_eq!(spread["episodes"], 3);
    for figure in ["v_m_s", "cot", "clearance_m"] {
        let s = &spread[figure];
        let (min, mean, max, std) = (
            s["min"].as_f64().unwrap(),
            s["mean"].as_f64().unwrap(),
            s["max"].as_f64().unwrap(),
            s["std"].as_f64().unwrap(),
        );
        assert!(min <= mean && mean <= max && std >= 0.0, "{figure}: {s}");
    }
    assert!(
        spread["v_m_s"]["max"].as_f64() > spread["v_m_s"]["min"].as_f64(),
        "{spread}"
    );
}

/// `--set KEY=VALUE` changes the robot for one run: a softer foot changes the episode; a key
/// the file does not have, or a value of another type, is refused by name.
#[test]
fn set_changes_the_robot_for_one_run_and_refuses_bad_keys() {
    let short = ["thesis", "--transient", "2", "--periods", "4"];
    let stiff = replay(&short);
    let soft = replay(&[&short[..], &["--set", "contact.stiffness_n_per_m=2000"]].concat());
    assert_ne!(soft["distance_m"], stiff["distance_m"]);
    for (set, message) in [
        ("contact.stiffness=1", "contact.stiffness"),
        ("contact.friction=true", "is a boolean"),
        ("contact.friction=-1", "contact.friction"),
    ] {
        let out = telerun(&[&["replay"], &short[..], &["--set", set]].concat());
        assert!(!out.status.success(), "{set} accepted");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(message), "{set}: {stderr}");
    }
}

/// A replay's recording is never overwritten without --force, and the refusal says how
/// (regression: the hint was lost when the replay's error wrapped the recorder's).
#[test]
fn a_replay_recording_is_not_overwritten_and_the_refusal_names_force() {
    let csv = std::env::temp_dir().join(format!("telerun-replay-rec-{}.csv", std::process::id()));
    let args = [
        "replay",
        "thesis",
        "--periods",
        "1",
        "--transient",
        "1",
        "--record",
        csv.to_str().unwrap(),
    ];
    crate::common::telerun_ok(&args);
    let again = telerun(&args);
    assert!(!again.status.success());
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(stderr.contains("(use --force to overwrite)"), "{stderr}");
    crate::common::telerun_ok(&[&args[..], &["--force"]].concat());
    for ext in ["csv", "json", "rrd"] {
        std::fs::remove_file(csv.with_extension(ext)).ok();
    }
}

/// The walking handle track (both feet stepping in antiphase at 0.8 Hz, 3.5 cm
/// forward and back, 1.5 cm up and down, a quarter period apart: x = a sin(2πft + s),
/// z = b sin(2πft + s + π/2), s = 0 left, π right) recorded in teleoperation on the biped,
/// fitted (hips and knees; the ankles follow eq. 4.1/4.2) and replayed through ESπ: the replay
/// walks at the demonstration's speed within 25 %, never falls (the hip stays above half its
/// standing height), and steps at the track's rhythm: two steps per period, 96 per minute
/// (within 10 %), each the distance over the steps.
#[test]
fn a_biped_handle_track_demonstration_replays_walking_at_its_speed() {
    let dir = std::env::temp_dir().join(format!("telerun-biped-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let track = dir.join("track.csv");
    let (f, a, b) = (0.8, 0.035, 0.015);
    let mut text = String::from("t,dev0_x,dev0_y,dev0_z,dev1_x,dev1_y,dev1_z\n");
    for i in 0..=30_000 {
        let t = f64::from(i) / 1000.0;
        let foot = |s: f64| {
            let w = 2.0 * std::f64::consts::PI * f * t + s;
            (a * w.sin(), b * (w + std::f64::consts::FRAC_PI_2).sin())
        };
        let ((lx, lz), (rx, rz)) = (foot(0.0), foot(std::f64::consts::PI));
        text.push_str(&format!("{t},{lx},0,{lz},{rx},0,{rz}\n"));
    }
    std::fs::write(&track, text).unwrap();
    let csv = dir.join("walk.csv");
    let operator = format!("file:{}", track.display());
    crate::common::telerun_ok(&[
        "record",
        "--robot",
        "biped",
        "--operator",
        &operator,
        "--seconds",
        "30",
        "--out",
        csv.to_str().unwrap(),
        "--force",
    ]);
    let traj = dir.join("walk-traj.json");
    crate::common::telerun_ok(&[
        "fit",
        csv.to_str().unwrap(),
        "--out",
        traj.to_str().unwrap(),
        "--force",
    ]);
    let t = telerun::fit::trajectory::Trajectory::load(&traj).unwrap();
    assert_eq!(t.source.channels, ["q_da_1", "q_da_2", "q_da_4", "q_da_5"]);
    assert!(
        (t.omega0 / (2.0 * std::f64::consts::PI) - f).abs() < 0.01,
        "ω0 {}",
        t.omega0
    );
    let v_demo = t.source.v0_m_s.unwrap();
    let replay = dir.join("replay.csv");
    let out = crate::common::telerun_ok(&[
        "replay",
        traj.to_str().unwrap(),
        "--robot",
        "biped",
        "--record",
        replay.to_str().unwrap(),
        "--force",
    ]);
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let v = m["v_m_s"].as_f64().unwrap();
    println!("demonstration {v_demo:.3} m/s, replay {v:.3} m/s; {m}");
    assert!(v_demo > 0.2, "the demonstration walked at {v_demo} m/s");
    assert!(
        (v / v_demo - 1.0).abs() < 0.25,
        "replay {v} m/s, demo {v_demo} m/s"
    );
    let hip = telerun::table::Columns::read(&replay, &["base_z"])
        .unwrap()
        .columns
        .remove(0);
    let lowest = hip.iter().fold(f64::INFINITY, |m, z| m.min(*z));
    assert!(lowest > 0.42, "the hip came down to {lowest} m");
    let cadence = m["cadence_per_min"].as_f64().unwrap();
    assert!((cadence / 96.0 - 1.0).abs() < 0.1, "cadence {cadence}/min");
    let steps = m["hops"].as_f64().unwrap();
    let step = m["step_length_m"].as_f64().unwrap();
    assert!((step * steps - m["distance_m"].as_f64().unwrap()).abs() < 1e-9);
    std::fs::remove_dir_all(&dir).ok();
}

/// A trajectory that leaves a joint without a target is refused before anything plays, naming
/// the joint: a biped's ankles may follow eq. 4.1/4.2, its hips and knees may not; a hopper's
/// joints all need channels; Θ needs a gain, offset and phase per channel.
#[test]
fn a_trajectory_must_drive_the_robots_joints() {
    use telerun::config::RobotDescription;
    use telerun::replay::{Targets, TargetsError};
    let thesis = telerun::fit::trajectory::Trajectory::thesis();
    let biped = RobotDescription::load("biped").unwrap();
    let hopper = RobotDescription::load("hopper").unwrap();
    // Joints 1 and 2 on the biped: the right leg has no hip or knee.
    let e = Targets::new(&thesis, &thesis.theta, &biped).unwrap_err();
    assert!(matches!(e, TargetsError::Undriven { joint: 4, .. }), "{e}");
    // Only the left ankle driven on the hopper's joint 2's place: joint 1 is left out.
    let mut ankle = thesis.clone();
    ankle.channels.remove(0);
    ankle.channels[0].joint = 2;
    let mut theta = thesis.theta.clone();
    for list in [&mut theta.gain, &mut theta.offset, &mut theta.phase] {
        list.truncate(1);
    }
    let e = Targets::new(&ankle, &theta, &hopper).unwrap_err();
    assert!(matches!(e, TargetsError::Undriven { joint: 1, .. }), "{e}");
    // A channel on the hopper's joint 3, which it does not have.
    let mut third = thesis.clone();
    third.channels[1].joint = 3;
    let e = Targets::new(&third, &thesis.theta, &hopper).unwrap_err();
    assert!(
        matches!(
            e,
            TargetsError::NoSuchJoint {
                joint: 3,
                joints: 2,
                ..
            }
        ),
        "{e}"
    );
    // Θ of one channel for two.
    let e = Targets::new(&thesis, &theta, &hopper).unwrap_err();
    assert!(matches!(e, TargetsError::Theta { channels: 2, .. }), "{e}");
    assert!(Targets::new(&thesis, &thesis.theta, &hopper).is_ok());
}

/// `fit` refuses channels that cannot make a trajectory, naming them: none in the recording,
/// or two on one joint.
#[test]
fn fit_refuses_channels_without_a_joint_of_their_own() {
    let dir = std::env::temp_dir().join(format!("telerun-fit-channels-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("other.csv");
    let mut text = String::from("t,hip,knee\n");
    for i in 0..2000 {
        let t = f64::from(i) / 100.0;
        text.push_str(&format!("{t},{},{}\n", (6.0 * t).sin(), (6.0 * t).cos()));
    }
    std::fs::write(&csv, text).unwrap();
    let out = telerun(&["fit", csv.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("channels: none to fit"),
        "{stderr}"
    );
    let out = telerun(&["fit", csv.to_str().unwrap(), "--channels", "hip,hip"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("`hip` given twice"), "{stderr}");
    // `hip` as channel 1 drives joint 1, which `q_da_1` names too.
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(&csv, text.replacen("knee", "q_da_1", 1)).unwrap();
    let out = telerun(&["fit", csv.to_str().unwrap(), "--channels", "hip,q_da_1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("`hip` and `q_da_1` would both drive joint 1"),
        "{stderr}"
    );
    let traj = dir.join("other-traj.json");
    crate::common::telerun_ok(&[
        "fit",
        csv.to_str().unwrap(),
        "--channels",
        "q_da_1,hip",
        "--out",
        traj.to_str().unwrap(),
    ]);
    let t = telerun::fit::trajectory::Trajectory::load(&traj).unwrap();
    assert_eq!(t.joints().collect::<Vec<_>>(), [0, 1]);
    std::fs::remove_dir_all(&dir).ok();
}

/// A scripted biped for the gait metrics: its base moves at 0.5 m/s, each foot stands for
/// 0.6 s and swings for 0.4 s of a 1 s period (2 cm up at mid-swing), the right half a period
/// after the left, and a standing foot slides 1 cm forward over its stance. It ignores its
/// commands.
struct Scripted {
    state: telerun::robot::RobotState,
    tick: u64,
}

impl Scripted {
    const DT: f64 = 0.001;

    fn new() -> Self {
        let mut s = Self {
            state: telerun::robot::RobotState {
                joints: 6,
                feet: 2,
                ..Default::default()
            },
            tick: 0,
        };
        s.set();
        s
    }

    /// The state at the current tick.
    fn set(&mut self) {
        let t = self.tick as f64 * Self::DT;
        self.state.t = t;
        self.state.base.position[0] = 0.5 * t;
        for (k, foot) in self.state.foot.iter_mut().enumerate() {
            // The phase in the foot's own period: stance in [0, 0.6), swing in [0.6, 1).
            let phase = (t - 0.5 * k as f64).rem_euclid(1.0);
            let step = (t - 0.5 * k as f64).div_euclid(1.0);
            foot.contact = phase < 0.6;
            foot.clearance = if foot.contact {
                0.0
            } else {
                0.02 * (std::f64::consts::PI * (phase - 0.6) / 0.4).sin()
            };
            // Where it touched down this period, plus the slide while it stands.
            foot.in_world[0] = step + 0.01 * (phase.min(0.6) / 0.6);
        }
    }
}

impl telerun::robot::Robot for Scripted {
    fn joints(&self) -> usize {
        6
    }
    fn period(&self) -> f64 {
        Self::DT
    }
    fn command(&mut self, _: &telerun::robot::RobotCommand) {}
    fn step(&mut self) -> Result<&telerun::robot::RobotState, telerun::robot::RobotError> {
        self.tick += 1;
        self.set();
        Ok(&self.state)
    }
    fn state(&self) -> &telerun::robot::RobotState {
        &self.state
    }
}

/// The gait metrics against the script's own numbers: 2 steps a second (120 per minute),
/// 0.25 m each (0.5 m/s over 2 steps/s), both feet standing 0.2 of the time (two overlaps of
/// 0.1 s in each second: stances of 0.6 s half a period apart), 2 cm of clearance and 1 cm of
/// slip per stance, each foot's duty factor 0.6 and the right's phase 0.5 of the 1 s stride;
/// 20 periods of 1 s measured after 5 (the biped trajectory's period is set to 1 s).
#[test]
fn the_gait_metrics_match_a_scripted_walk() {
    use telerun::replay::{Episode, Targets};
    let biped = telerun::config::RobotDescription::load("biped").unwrap();
    let mut trajectory = telerun::fit::trajectory::Trajectory::thesis();
    trajectory.channels[1].joint = 2;
    let mut right = trajectory.channels.clone();
    right[0].joint = 4;
    right[1].joint = 5;
    trajectory.channels.extend(right);
    let theta = telerun::fit::trajectory::Theta::nominal(2.0 * std::f64::consts::PI, vec![0.0; 4]);
    let mut targets = Targets::new(&trajectory, &theta, &biped).unwrap();
    let episode = Episode {
        hold_s: 0.0,
        ..Episode::thesis(69.0, 0.5)
    };
    let m = episode
        .run(&mut Scripted::new(), &mut targets, |_, _, _| {})
        .unwrap();
    let close =
        |a: f64, b: f64, tol: f64, what: &str| assert!((a - b).abs() <= tol, "{what}: {a} vs {b}");
    close(m.v_m_s, 0.5, 1e-3, "v");
    close(f64::from(m.hops), 40.0, 1.0, "steps");
    close(m.cadence_per_min, 120.0, 3.0, "cadence");
    close(m.step_length_m, 0.25, 0.01, "step length");
    close(m.double_support, 0.2, 0.002, "double support");
    close(m.clearance_m, 0.02, 1e-4, "clearance");
    close(m.slip_m, 0.01, 1e-4, "slip");
    // Each foot stands 0.6 s of every 1 s stride, the right one half a stride after the left;
    // a planar base has no attitude or margin figures.
    let f = m.footfalls.expect("an episode measures its footfalls");
    for duty in &f.duty_factor {
        close(*duty, 0.6, 2e-3, "duty factor");
    }
    close(f.stride_s, 1.0, 1e-3, "stride");
    close(
        f.phase[0].unwrap(),
        0.0,
        1e-9,
        "the left foot against itself",
    );
    close(f.phase[1].unwrap(), 0.5, 2e-3, "the right foot's phase");
    assert_eq!((f.roll_amplitude_rad, f.margin_min_m), (None, None));
}
