//! telerun against other processes over iceoryx2: an external simulated robot, a device
//! bridge that dies and comes back, a robot that dies and comes back, and a clean stop on
//! SIGINT. Each test starts its peers itself, waits for their readiness lines (never a bare
//! sleep for readiness), and stops them; service names carry the test's process id.

use std::time::Duration;

use crate::common::{name, serial, spawn};

/// The simulator as a separate process drives the same gait as in process: the wire carries
/// every f64 exactly and the simulation is deterministic, so the distances are identical.
#[test]
fn an_external_robot_process_gives_the_in_process_result() {
    let _one_at_a_time = serial();
    let robot = name("robot");
    let server = spawn(&["robot-sim", "--robot", "hopper", "--name", &robot]);
    server.wait_for(false, "ready");
    let backend = format!("shm:{robot}");
    let run = |backend: &str| {
        let peer = spawn(&[
            "run",
            "--robot",
            "hopper",
            "--clock",
            "sim",
            "--seconds",
            "3",
            "--json",
            "--robot-backend",
            backend,
        ]);
        let (ok, json) = peer.finish();
        assert!(ok, "telerun run --robot-backend {backend} failed");
        json
    };
    let external = run(&backend);
    let internal = run("sim");
    let mut server = server;
    server.kill();
    assert!(internal["distance_m"].as_f64().unwrap() > 0.5, "{internal}");
    assert_eq!(external["distance_m"], internal["distance_m"]);
    assert_eq!(external["stats"]["robot_timeouts"], 0);
}

/// An episode is measured on the robot's own clock: two replays in a row against one
/// `telerun robot-sim` (the second starts on a robot that has already run 12 s and stands
/// somewhere else) give the in-process replay's v and CoT within 2 %.
#[test]
fn replays_on_an_external_robot_that_has_run_measure_like_in_process() {
    let _one_at_a_time = serial();
    let robot = name("replayed");
    let server = spawn(&["robot-sim", "--robot", "hopper", "--name", &robot]);
    server.wait_for(false, "ready");
    let replay = |backend: &str| {
        let peer = spawn(&["replay", "thesis", "--robot-backend", backend]);
        let (ok, json) = peer.finish();
        assert!(ok, "telerun replay --robot-backend {backend} failed");
        json
    };
    let backend = format!("shm:{robot}");
    let first = replay(&backend);
    let second = replay(&backend);
    let internal = replay("sim");
    let mut server = server;
    server.kill();
    let v = internal["v_m_s"].as_f64().unwrap();
    let cot = internal["cot"].as_f64().unwrap();
    assert!(v > 0.1, "the thesis's gait hops forwards: {internal}");
    for external in [&first, &second] {
        for (key, expected) in [("v_m_s", v), ("cot", cot)] {
            let got = external[key].as_f64().unwrap();
            assert!(
                (got - expected).abs() < 0.02 * expected.abs(),
                "{key}: {got} on the external robot, {expected} in process"
            );
        }
        let time = external["time_s"].as_f64().unwrap();
        assert!((time - internal["time_s"].as_f64().unwrap()).abs() < 1e-9);
    }
}

/// A device bridge killed mid-run: the loop counts stale samples (and sends no force) while it
/// is gone, and picks the restarted bridge up again.
#[test]
fn a_restarted_device_bridge_is_picked_up_again() {
    let _one_at_a_time = serial();
    let device = name("device");
    let mut first = spawn(&["device-sim", "--name", &device]);
    first.wait_for(false, "ready");
    let run = spawn(&[
        "run",
        "--robot",
        "hopper",
        "--device",
        &format!("shm:{device}"),
        "--clock",
        "wall",
        "--seconds",
        "4",
        "--json",
    ]);
    run.wait_for(true, "telerun: loop running");
    std::thread::sleep(Duration::from_millis(800));
    first.kill();
    std::thread::sleep(Duration::from_millis(800));
    let second = spawn(&["device-sim", "--name", &device, "--seconds", "1.5"]);
    second.wait_for(false, "ready");
    let (ok, bridge) = second.finish();
    assert!(ok);
    let (ok, summary) = run.finish();
    assert!(ok, "{summary}");
    let stale = summary["stale_samples"].as_u64().unwrap();
    assert!(stale > 500, "only {stale} stale ticks over a gap of ~0.8 s");
    // Picked up: the restarted bridge receives (enabled) forces for nearly every pose. Not
    // `answered` (forces within one period of their pose): two free-running 1 kHz clocks
    // keep whatever phase they start with, so that count is luck (366 of 1499 seen once).
    let (forces, poses) = (
        bridge["forces"].as_u64().unwrap(),
        bridge["poses"].as_u64().unwrap(),
    );
    assert!(
        forces as f64 > 0.9 * poses as f64 && bridge["last_force_enabled"] == true,
        "the restarted bridge got {forces} forces for {poses} poses: {bridge}"
    );
    assert!(bridge["all_finite"].as_bool().unwrap());
}

/// A robot process killed mid-run: the loop reports timeouts but keeps running, and drives the
/// restarted robot.
#[test]
fn a_restarted_robot_process_is_picked_up_again() {
    let _one_at_a_time = serial();
    let robot = name("rerobot");
    let mut first = spawn(&["robot-sim", "--robot", "hopper", "--name", &robot]);
    first.wait_for(false, "ready");
    let run = spawn(&[
        "run",
        "--robot",
        "hopper",
        "--robot-backend",
        &format!("shm:{robot}"),
        "--clock",
        "wall",
        "--seconds",
        "4",
        "--json",
    ]);
    run.wait_for(true, "telerun: loop running");
    std::thread::sleep(Duration::from_millis(800));
    first.kill();
    std::thread::sleep(Duration::from_millis(500));
    let second = spawn(&["robot-sim", "--robot", "hopper", "--name", &robot]);
    second.wait_for(false, "ready");
    let (ok, summary) = run.finish();
    second.interrupt();
    let served = second.wait_for(true, "robot-sim");
    assert!(ok, "{summary}");
    assert!(summary["error"].is_null(), "{summary}");
    assert!(
        summary["stats"]["robot_timeouts"].as_u64().unwrap() > 100,
        "{summary}"
    );
    let steps: u64 = served
        .split_whitespace()
        .find_map(|w| w.parse().ok())
        .unwrap_or(0);
    // Picked up, and kept: more than a few steps. Not a rate (about 2.5 s of lockstep is left
    // after the restart, ~2500 steps unloaded; CI's load once allowed 166); rates are the
    // bench's.
    assert!(
        steps > 50,
        "the restarted robot served {steps} steps: {served}"
    );
}

/// SIGINT stops the loop cleanly: it exits successfully, prints its statistics, and its last
/// force to the device has `enable` off.
#[test]
fn sigint_stops_the_loop_and_releases_the_device() {
    let _one_at_a_time = serial();
    let device = name("sigint");
    let bridge = spawn(&["device-sim", "--name", &device, "--seconds", "3"]);
    bridge.wait_for(false, "ready");
    let run = spawn(&[
        "run",
        "--robot",
        "hopper",
        "--device",
        &format!("shm:{device}"),
        "--json",
    ]);
    run.wait_for(true, "telerun: loop running");
    std::thread::sleep(Duration::from_millis(500));
    run.interrupt();
    let (ok, summary) = run.finish();
    assert!(ok, "telerun run did not exit cleanly on SIGINT");
    assert!(
        summary["stats"]["ticks"].as_u64().unwrap() > 300,
        "{summary}"
    );
    let (ok, report) = bridge.finish();
    assert!(ok);
    assert!(report["forces"].as_u64().unwrap() > 300, "{report}");
    assert_eq!(report["last_force_enabled"], false, "{report}");
}

/// `telerun optimize` against an external robot: trials one after the other (with a hold in
/// between), and SIGINT during the study stops it cleanly, keeping every finished trial.
#[test]
fn a_study_on_an_external_robot_stops_cleanly_on_sigint() {
    let _one_at_a_time = serial();
    let dir = std::env::temp_dir().join(format!("telerun-shm-opt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (csv, traj) = (dir.join("demo.csv"), dir.join("demo-traj.json"));
    for args in [
        vec!["record", "--seconds", "12", "--out", csv.to_str().unwrap()],
        vec![
            "fit",
            csv.to_str().unwrap(),
            "--out",
            traj.to_str().unwrap(),
        ],
    ] {
        let (ok, _) = spawn(&args).finish();
        assert!(ok, "{args:?}");
    }
    let robot = name("optrobot");
    let server = spawn(&["robot-sim", "--robot", "hopper", "--name", &robot]);
    server.wait_for(false, "ready");
    let study = dir.join("study");
    let optimize = spawn(&[
        "optimize",
        traj.to_str().unwrap(),
        "--robot-backend",
        &format!("shm:{robot}"),
        "--trials",
        "12",
        "--transient",
        "1",
        "--periods",
        "2",
        "--out",
        study.to_str().unwrap(),
    ]);
    // Not a terminal: one plain line per trial.
    optimize.wait_for(true, "trial 3/12");
    optimize.interrupt();
    let (ok, report) = optimize.finish();
    server.interrupt();
    assert!(ok, "{report}");
    assert_eq!(report["interrupted"], true, "{report}");
    assert_eq!(report["jobs"], 1);
    let trials = report["trials"].as_u64().unwrap();
    assert!((3..12).contains(&trials), "{report}");
    let rows = std::fs::read_to_string(study.join("study.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(rows as u64, trials, "every finished trial is in the CSV");
    assert!(study.join("best.json").is_file());
}

#[test]
fn an_absent_robot_and_a_bad_service_name_are_errors_with_iceoryx2_causes() {
    use std::error::Error;
    use telerun::shm::{robot::ShmRobot, ShmError};
    let _guard = serial();
    let wait = Duration::from_millis(200);
    let absent = name("absent");
    match ShmRobot::open(&absent, 1e-3, wait, wait) {
        Err(ShmError::NoAnswer { name, timeout }) => {
            assert_eq!(name, absent);
            assert_eq!(timeout, wait);
        }
        Err(other) => panic!("expected no answer, got {other}"),
        Ok(_) => panic!("nobody serves `{absent}`, yet it answered"),
    }
    // iceoryx2 refuses service names longer than its maximum (255 bytes).
    let long = "x".repeat(300);
    match ShmRobot::open(&long, 1e-3, wait, wait) {
        Err(e @ ShmError::Name { .. }) => {
            let cause = e.source().expect("iceoryx2's error is the source");
            assert!(
                cause.to_string().contains("ExceedsMaximumLength"),
                "{cause}"
            );
        }
        Err(other) => panic!("expected a bad service name, got {other}"),
        Ok(_) => panic!("a 300-character service name was accepted"),
    }
}
