//! Recordings: the format keeps every value, `telerun record` writes what it says, a killed
//! recorder leaves a readable file, nothing is overwritten without --force.

use crate::common::{telerun, telerun_ok, telerun_running};
use std::time::{Duration, Instant};

use telerun::record::recorder::Recorder;
use telerun::recording::{columns, Metadata, Shape};
use telerun::table::Columns;
use telerun::teleop::sample::Sample;

fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("telerun-rec-{}-{name}", std::process::id()))
}

fn metadata(joints: usize, devices: usize) -> Metadata {
    Metadata {
        format: "telerun.recording/1".into(),
        robot: "hopper".into(),
        robot_file: ("test".into(), String::new()),
        device_files: vec![],
        rate_hz: 1000.0,
        start_utc: "2026-12-14T00:00:00Z".into(),
        telerun_version: "test".into(),
        git_revision: None,
        columns: columns(Shape::planar(joints, devices)),
    }
}

/// Awkward doubles survive the text format bit for bit.
#[test]
fn a_record_read_round_trip_keeps_every_value() {
    let path = temp("roundtrip.csv");
    let mut recorder = Recorder::create(&path, &metadata(2, 1), true).unwrap();
    let values = [
        1.0 / 3.0,
        -0.0,
        1e-300,
        -2.5e17,
        std::f64::consts::PI,
        0.1 + 0.2,
    ];
    for (i, v) in values.iter().enumerate() {
        let mut s = Sample {
            t: i as f64 * 1e-3,
            devices: 1,
            ..Sample::default()
        };
        s.q_da[1] = *v;
        s.robot.tau_j[0] = -v;
        s.robot.base.position[0] = v * 7.0;
        s.device[0].force[2] = *v;
        s.robot.foot[0].contact = i % 2 == 0;
        recorder.write(&s).unwrap();
    }
    recorder.finish().unwrap();
    let read = Columns::read(
        &path,
        &[
            "t",
            "q_da_2",
            "tau_j_1",
            "base_x",
            "dev0_fz",
            "foot0_contact",
        ],
    )
    .unwrap();
    assert!(!read.truncated);
    for (i, v) in values.iter().enumerate() {
        assert_eq!(read.columns[0][i], i as f64 * 1e-3);
        assert_eq!(read.columns[1][i].to_bits(), v.to_bits());
        assert_eq!(read.columns[2][i].to_bits(), (-v).to_bits());
        assert_eq!(read.columns[3][i].to_bits(), (v * 7.0).to_bits());
        assert_eq!(read.columns[4][i].to_bits(), v.to_bits());
        assert_eq!(read.columns[5][i], if i % 2 == 0 { 1.0 } else { 0.0 });
    }
    let sidecar: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path.with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(sidecar["format"], "telerun.recording/1");
    assert_eq!(sidecar["columns"][0], "t");
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(path.with_extension("json")).ok();
}

/// `telerun record` on the sim clock: one row per tick, none dropped, the robot's and device's
/// files in the sidecar; a second run to the same file is refused unless --force.
#[test]
fn telerun_record_writes_every_tick_and_refuses_to_overwrite() {
    let path = temp("demo.csv");
    let out = path.to_str().unwrap();
    telerun_ok(&[
        "record",
        "--robot",
        "hopper",
        "--seconds",
        "2",
        "--out",
        out,
    ]);
    let read = Columns::read(&path, &["t", "dev0_x", "q_da_1", "base_x"]).unwrap();
    assert_eq!(read.columns[0].len(), 2000);
    assert_eq!(read.columns[0][0], 0.0);
    assert!((read.columns[0][1999] - 1.999).abs() < 1e-12);
    assert!(
        read.columns[3][1999] > read.columns[3][0],
        "the hopper moved forwards"
    );
    let sidecar: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path.with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(sidecar["robot"], "hopper");
    assert_eq!(sidecar["rate_hz"], 1000.0);
    assert!(sidecar["robot_file"][1]
        .as_str()
        .unwrap()
        .contains("telerun.robot/1"));
    assert!(sidecar["device_files"][0][1]
        .as_str()
        .unwrap()
        .contains("omega"));
    let again = telerun(&[
        "record",
        "--robot",
        "hopper",
        "--seconds",
        "1",
        "--out",
        out,
    ]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists (use --force"));
    let forced = telerun(&[
        "record",
        "--robot",
        "hopper",
        "--seconds",
        "1",
        "--out",
        out,
        "--force",
    ]);
    assert!(forced.status.success());
    assert_eq!(Columns::read(&path, &["t"]).unwrap().columns[0].len(), 1000);
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(path.with_extension("json")).ok();
}

/// A recorder killed with SIGKILL on the wall clock leaves a file that reads back (a cut last
/// row dropped) up to at most 100 ms before the kill.
#[test]
fn a_killed_recorder_loses_at_most_the_last_100_ms() {
    let path = temp("killed.csv");
    let out = path.to_str().unwrap();
    let args = ["record", "--clock", "wall", "--seconds", "30", "--out", out];
    let mut child = telerun_running(&args);
    let started = Instant::now();
    std::thread::sleep(Duration::from_millis(1500));
    let running_for = started.elapsed().as_secs_f64();
    child.kill();
    let read = Columns::read(&path, &["t", "q_da_1"]).unwrap();
    let last = *read.columns[0].last().unwrap();
    // The loop's time started just before its readiness line; allow 20 ms for that.
    assert!(
        last >= running_for - 0.1 - 0.02,
        "file ends at {last} s, killed at {running_for} s"
    );
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(path.with_extension("json")).ok();
}
