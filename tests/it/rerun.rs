//! The rerun side of recordings: `telerun record` writes an `.rrd` beside the CSV that the
//! official rerun tools of the crate's version (pip rerun-sdk==0.36.3, installed by
//! `scripts/test`, found as `$TELERUN_RERUN`) verify and that holds the entities the docs of
//! `telerun::record::rerun_stream` promise; `--rerun save=PATH` on a loop command does the
//! same; bad `--rerun` values and existing files are refused with a message that names them.

use crate::common::{leftovers, telerun};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use telerun::process::ChildGroup;

/// `telerun run` on the sim clock for `seconds` with `--rerun TARGET` (and `--json`).
fn sim_run(seconds: &str, target: &str, json: bool) -> Output {
    let mut args = vec![
        "run",
        "--clock",
        "sim",
        "--seconds",
        seconds,
        "--rerun",
        target,
    ];
    if json {
        args.push("--json");
    }
    telerun(&args)
}

fn rerun(args: &[&str], file: &Path) -> Output {
    let tool = std::env::var("TELERUN_RERUN").unwrap_or_else(|_| "rerun".into());
    Command::new(&tool)
        .args(args)
        .arg(file)
        .output()
        .unwrap_or_else(|e| panic!("{tool} ({e}): run scripts/test, which installs rerun-sdk"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("telerun-rrd-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The recording's .rrd passes `rerun rrd verify` and carries a scalar per CSV column, the
/// robot drawing and the device arrows.
#[test]
fn a_recording_has_an_rrd_that_the_rerun_tools_verify() {
    let dir = temp("record");
    let csv = dir.join("demo.csv");
    let csv_text = csv.to_str().unwrap();
    assert_ok(&telerun(&[
        "record",
        "--robot",
        "hopper",
        "--seconds",
        "2",
        "--out",
        csv_text,
    ]));
    let rrd = csv.with_extension("rrd");
    assert!(rrd.is_file(), "no {}", rrd.display());
    assert_ok(&rerun(&["rrd", "verify"], &rrd));
    let printed = rerun(&["rrd", "print", "--verbose"], &rrd);
    assert_ok(&printed);
    let text = String::from_utf8_lossy(&printed.stdout);
    let header = std::fs::read_to_string(&csv).unwrap();
    let columns: Vec<&str> = header.lines().next().unwrap().split(',').collect();
    for column in &columns[1..] {
        assert!(
            text.contains(&format!("/signals/{column}")),
            "no entity for column {column}"
        );
    }
    for entity in [
        "/world/robot",
        "/world/ground",
        "/device/0/position",
        "/device/0/force",
    ] {
        assert!(text.contains(entity), "no {entity} in the .rrd");
    }
    // Nothing is overwritten without --force, the .rrd included.
    std::fs::remove_file(&csv).unwrap();
    std::fs::remove_file(csv.with_extension("json")).unwrap();
    let again = telerun(&["record", "--seconds", "1", "--out", csv_text]);
    assert!(!again.status.success());
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(
        stderr.contains("demo.rrd") && stderr.contains("--force"),
        "{stderr}"
    );
    assert!(!csv.exists(), "refused, yet the CSV was written");
}

/// A replayed quadruped's stream holds its 3-D scene beside its side view, and the rerun
/// tools verify the file.
#[test]
fn a_quadrupeds_replay_streams_its_3d_scene() {
    let dir = temp("quadruped");
    let rrd = dir.join("trot.rrd");
    let target = format!("save={}", rrd.display());
    assert_ok(&telerun(&[
        "replay",
        "cpg:trot-slow",
        "--periods",
        "3",
        "--transient",
        "1",
        "--rerun",
        &target,
    ]));
    assert_ok(&rerun(&["rrd", "verify"], &rrd));
    let printed = rerun(&["rrd", "print", "--verbose"], &rrd);
    assert_ok(&printed);
    let text = String::from_utf8_lossy(&printed.stdout);
    for entity in [
        "/world/robot",
        "/world3d/robot",
        "/world3d/feet",
        "/world3d/support",
        "/world3d/com",
        "/world3d/zmp",
        "/signals/margin",
        "/signals/q_u_12",
    ] {
        assert!(text.contains(entity), "no {entity} in the .rrd");
    }
}

/// `--rerun save=PATH` on `telerun run` writes a file the rerun tools verify.
#[test]
fn run_saves_a_live_stream_to_a_file() {
    let dir = temp("save");
    let rrd = dir.join("live.rrd");
    let target = format!("save={}", rrd.display());
    assert_ok(&sim_run("1", &target, true));
    assert_ok(&rerun(&["rrd", "verify"], &rrd));
    // The same path again is refused: run never overwrites.
    let again = sim_run("1", &target, false);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("live.rrd"));
}

/// A bad `--rerun` names the accepted forms; a bad address names itself.
#[test]
fn bad_rerun_targets_are_refused_by_name() {
    let out = sim_run("1", "bogus", false);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bogus") && stderr.contains("connect[=ADDR]"),
        "{stderr}"
    );
    let out = sim_run("1", "connect=not a host", false);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a host"));
}

/// `connect` where no viewer listens is refused at once with a message that says so (rerun's
/// own client would wait for it forever and stall the logging; regression).
#[test]
fn connect_without_a_viewer_is_refused_at_once() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let target = format!("connect=127.0.0.1:{port}");
    let started = std::time::Instant::now();
    let out = sim_run("1", &target, false);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no rerun viewer listens"), "{stderr}");
    assert!(started.elapsed() < std::time::Duration::from_secs(30));
}

/// The official `rerun` serving gRPC on a free loopback port, listening: rerun's Python
/// launcher and the viewer binary it runs (`rerun_sdk/rerun_cli/rerun`), one process group,
/// stopped together when dropped. `mark` goes into their environment as `TELERUN_TEST_RUN`,
/// for `scripts/leftovers`.
struct Viewer {
    /// Held for its `Drop`.
    _process: ChildGroup,
    port: u16,
}

impl Viewer {
    fn start(mark: Option<&str>) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let tool = std::env::var("TELERUN_RERUN").unwrap_or_else(|_| "rerun".into());
        let mut command = Command::new(&tool);
        command
            .args([
                "--serve-grpc",
                "--bind",
                "127.0.0.1",
                "--port",
                &port.to_string(),
                "--server-memory-limit",
                "100MB",
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        if let Some(mark) = mark {
            command.env("TELERUN_TEST_RUN", mark);
        }
        let process = ChildGroup::spawn(&mut command)
            .unwrap_or_else(|e| panic!("{e}: run scripts/test, which installs rerun-sdk"));
        // Ready when it accepts connections.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                std::time::Instant::now() < deadline,
                "rerun did not listen within 30 s"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        Self {
            _process: process,
            port,
        }
    }
}

/// `connect` to a listening viewer: the run streams to it and ends cleanly (what arrives in
/// the viewer is not read back here; the same stream's file form is verified above).
#[test]
fn connect_streams_to_a_running_viewer() {
    let viewer = Viewer::start(None);
    let out = sim_run("2", &format!("connect=127.0.0.1:{}", viewer.port), true);
    drop(viewer);
    assert_ok(&out);
}

/// Regression (the viewer outlived the tests): a viewer test that fails half-way leaves
/// nothing of the viewer running. Killing the launcher alone, as the test once did, left the
/// viewer binary it runs reparented to init, one per test run.
#[test]
fn a_failed_viewer_test_leaves_no_viewer_behind() {
    let mark = format!("viewer-{}", std::process::id());
    let failed = std::thread::spawn({
        let mark = mark.clone();
        move || {
            let _viewer = Viewer::start(Some(&mark));
            // Two processes run: the launcher and the viewer binary under it.
            let running = leftovers(true, &mark);
            let listed = String::from_utf8_lossy(&running.stdout);
            assert!(
                listed.lines().count() >= 2 && listed.contains("rerun_cli/rerun"),
                "the launcher and its viewer binary: {listed}"
            );
            panic!("the run against the viewer failed");
        }
    })
    .join();
    assert!(failed.is_err(), "the failure path ran");
    let out = leftovers(false, &mark);
    assert!(
        out.status.success(),
        "the failed test left: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}
