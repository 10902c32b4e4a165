//! Teleoperation across two hosts simulated on this machine: two network namespaces joined by
//! a veth pair, which each test makes and removes itself. The loop and `robot-sim --zenoh` run
//! in one (the robot's machine), the device bridge (`device-sim`) and `relay` in the other
//! (the operator's), over Zenoh TCP between the namespaces' addresses only.

use std::time::Duration;

use serde_json::Value;
use telerun::process::netns::Hosts;

use crate::common::{serial, spawn_in, Peer};

/// The hosts' subnet: the robot at `.1`, the operator at `.2`.
const SUBNET: &str = "10.201.0";

/// The robot's and the operator's hosts for test `tag`.
fn hosts(tag: &str) -> Hosts {
    Hosts::new(&format!("tr-{tag}"), SUBNET).unwrap_or_else(|e| panic!("{e}"))
}

/// Starts `telerun ARGS` on host `ns`.
fn on(ns: &str, args: &[&str]) -> Peer {
    spawn_in(&Hosts::exec(ns), args)
}

/// Cuts (`false`) or restores the robot's side of the link.
fn link(hosts: &Hosts, up: bool) {
    hosts.link(up).unwrap_or_else(|e| panic!("{e}"));
}

fn endpoint() -> String {
    format!("tcp/{SUBNET}.1:7447")
}

/// What one session across the hosts gave: the loop's summary, the bridge's and the relay's
/// reports.
struct Session {
    run: Value,
    bridge: Value,
    relay: Value,
}

/// Extra arguments of the three processes (a Zenoh configuration replaces the default
/// endpoint).
#[derive(Default)]
struct Extra<'a> {
    relay: &'a [&'a str],
    run: &'a [&'a str],
    robot: &'a [&'a str],
}

/// `args` with `flag endpoint` unless they carry a Zenoh configuration.
fn with_endpoint<'a>(
    mut args: Vec<&'a str>,
    extra: &[&'a str],
    flag: &'a str,
    endpoint: &'a str,
) -> Vec<&'a str> {
    args.extend_from_slice(extra);
    if !extra.contains(&"--zenoh-config") {
        args.extend([flag, endpoint]);
    }
    args
}

/// The loop (wall clock, `seconds`) with a network device `op` and robot `hop` on the robot
/// host, the bridge and relay on the operator host; `during` runs while the bridge is live.
fn session(hosts: &Hosts, seconds: f64, extra: &Extra, during: impl FnOnce()) -> Session {
    let listen = endpoint();
    let duration = seconds.to_string();
    let args = vec![
        "run",
        "--robot",
        "hopper",
        "--device-model",
        "omega3",
        "--device",
        "zenoh:op",
        "--robot-backend",
        "zenoh:hop",
        "--seconds",
        &duration,
        "--json",
    ];
    let run = on(
        &hosts.robot,
        &with_endpoint(args, extra.run, "--listen", &listen),
    );
    let robot_args = vec!["robot-sim", "--zenoh", "--name", "hop"];
    let mut robot = on(
        &hosts.robot,
        &with_endpoint(robot_args, extra.robot, "--connect", &listen),
    );
    robot.wait_for(false, "ready");
    run.wait_for(true, "telerun: loop running");
    let device = format!("netdev-{}", std::process::id());
    let bridge_seconds = (seconds - 1.5).to_string();
    let bridge = on(
        &hosts.operator,
        &[
            "device-sim",
            "--name",
            &device,
            "--seconds",
            &bridge_seconds,
        ],
    );
    bridge.wait_for(false, "ready");
    let relay_args = vec!["relay", "--device", &device, "--as", "op"];
    let relay = on(
        &hosts.operator,
        &with_endpoint(relay_args, extra.relay, "--connect", &listen),
    );
    relay.wait_for(false, "ready");
    during();
    let (ok, bridge) = bridge.finish();
    assert!(ok, "device-sim failed");
    let (ok, run, stderr) = run.finish_with_stderr();
    assert!(ok, "telerun run failed: {run} {stderr:?}");
    relay.interrupt();
    let (ok, relay) = relay.finish();
    assert!(ok, "relay failed");
    robot.interrupt();
    robot.kill();
    Session { run, bridge, relay }
}

/// A 4 s session with the relay on Zenoh configuration `relay`.
fn session_with(hosts: &Hosts, relay: &str, run: &[&str], robot: &[&str]) -> Session {
    let relay = ["--zenoh-config", relay];
    let extra = Extra {
        relay: &relay,
        run,
        robot,
    };
    session(hosts, 4.0, &extra, || {})
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Poses cross to the loop, forces come back, the robot steps over the network, and the
/// delay the loop measures is the veth's plus at most a tick.
#[test]
fn a_device_and_a_robot_on_other_hosts_over_zenoh() {
    let _one_at_a_time = serial();
    let hosts = hosts("ok");
    let s = session(&hosts, 5.0, &Extra::default(), || {});
    let stats = &s.run["stats"];
    let ticks = u(&stats["ticks"]);
    let stale = u(&stats["stale_samples"]);
    // The bridge ran 3.5 s of the 5: at least a second of live ticks and of enabled forces
    // (under CI's load some forces arrive after the omega3's 3 ms and the relay renders zero
    // instead, as it should).
    assert!(ticks - stale > 1000, "{}", s.run);
    // Lockstep over the network: most steps answered (on a loaded 2-core machine a step may
    // miss its 1 ms; that is a benchmark's figure, not this test's).
    assert!(ticks - u(&stats["robot_timeouts"]) > ticks / 2, "{}", s.run);
    let link = &stats["links"][0];
    // Measured, and a veth's, not a continent's (the figure itself is the bench's).
    let p50 = f(&link["delay_us"]["p50"]);
    assert!(p50 > 0.0 && p50 < 100_000.0, "{link}");
    // Lost: what the relay never saw (the bridge's buffer overwritten while the relay was
    // late) and, on a loaded machine, a few poses its queues dropped rather than block.
    let (lost, skipped) = (u(&link["lost"]), u(&s.relay["skipped"]));
    let sent = u(&s.relay["poses_sent"]);
    assert!(
        lost >= skipped && lost - skipped < sent / 20,
        "{link} {}",
        s.relay
    );
    // Forces with enable on reached the bridge.
    assert!(
        u(&s.bridge["forces"]) - u(&s.bridge["disabled"]) > 1000,
        "{}",
        s.bridge
    );
    assert!(s.bridge["all_finite"].as_bool().unwrap_or(false));
    assert!(u(&s.relay["forces_received"]) > 1000, "{}", s.relay);
}

/// With the relay's emulator at 100 ms round trip and 1 % loss, the loop reports a one-way
/// delay of 50 ms, and every pose the emulator dropped as lost.
#[test]
fn the_loop_reports_the_delay_and_loss_injected_between_the_hosts() {
    let _one_at_a_time = serial();
    let hosts = hosts("dl");
    let relay = ["--delay-ms", "100", "--loss", "0.01", "--seed", "7"];
    let extra = Extra {
        relay: &relay,
        ..Extra::default()
    };
    let s = session(&hosts, 5.0, &extra, || {});
    let link = &s.run["stats"]["links"][0];
    let p50 = f(&link["delay_us"]["p50"]);
    assert!((p50 - 50_000.0).abs() < 2_000.0, "{link}");
    let (lost, sent) = (u(&link["lost"]), u(&s.relay["poses_sent"]));
    let dropped = u(&s.relay["dropped_poses"]);
    let share = dropped as f64 / sent as f64;
    assert!(
        (0.005..0.015).contains(&share),
        "dropped {dropped} of {sent}"
    );
    // Lost: most of what the emulator dropped (those before the loop's first pose leave no
    // gap) and at most that, what the relay never saw and a few more on a loaded machine.
    let skipped = u(&s.relay["skipped"]);
    assert!(
        lost as f64 >= 0.7 * dropped as f64 && lost <= dropped + skipped + sent / 20,
        "lost {lost}: {link} {}",
        s.relay
    );
}

/// The link cut for a second mid-run: the relay renders zero force (the bridge sees forces
/// with enable off), and the run goes on without a robot failure or a panic; restored,
/// forces with enable on come back.
#[test]
fn a_cut_link_gives_zero_force_and_control_resumes_when_it_is_restored() {
    let _one_at_a_time = serial();
    let hosts = hosts("cut");
    let s = session(&hosts, 8.0, &Extra::default(), || {
        std::thread::sleep(Duration::from_millis(1500));
        link(&hosts, false);
        std::thread::sleep(Duration::from_millis(1000));
        link(&hosts, true);
    });
    let stats = &s.run["stats"];
    assert!(s.run["error"].is_null(), "{}", s.run);
    let stale = u(&stats["stale_samples"]);
    let ticks = u(&stats["ticks"]);
    // The cut shows at the operator's side (the loop's stale ticks include the bridge's
    // absence before and after, so they say little about the cut itself).
    assert!(u(&s.relay["timeouts"]) >= 1, "{}", s.relay);
    // About a second of poses answered with zero force, enable off, at the bridge.
    assert!(u(&s.bridge["disabled"]) >= 900, "{}", s.bridge);
    // Before the cut and after the restore: live ticks, forces with enable on.
    assert!(ticks - stale > 1000, "{}", s.run);
    assert!(
        u(&s.bridge["forces"]) - u(&s.bridge["disabled"]) > 1000,
        "{}",
        s.bridge
    );
}

/// Zenoh's user/password authentication: a relay with the wrong password gets no force and
/// never makes the device live (so it moves nothing); with the right one it works.
#[test]
fn a_peer_with_the_wrong_password_is_refused() {
    let _one_at_a_time = serial();
    let hosts = hosts("pw");
    let dir = std::env::temp_dir().join(format!("telerun-net-pw-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a temporary directory");
    let users = dir.join("users.txt");
    std::fs::write(&users, "operator:op-secret\nrobot:robot-secret\n").expect("writes");
    let config = |name: &str, user: &str, password: &str, endpoints: &str| {
        let path = dir.join(name);
        std::fs::write(
            &path,
            format!(
                r#"{{
  mode: "peer",
  {endpoints},
  scouting: {{ multicast: {{ enabled: false }} }},
  transport: {{ auth: {{ usrpwd: {{ user: "{user}", password: "{password}", dictionary_file: "{}" }} }} }},
}}"#,
                users.display()
            ),
        )
        .expect("writes");
        path.to_string_lossy().into_owned()
    };
    let listen = format!(r#"listen: {{ endpoints: ["{}"] }}"#, endpoint());
    let connect = format!(
        r#"connect: {{ endpoints: ["{}"], retry: {{ period_init_ms: 100, period_max_ms: 500 }} }}"#,
        endpoint()
    );
    let robot_side = config("robot.json5", "robot", "robot-secret", &listen);
    let robot_sim = config("robot-sim.json5", "robot", "robot-secret", &connect);
    let wrong = config("wrong.json5", "operator", "guess", &connect);
    let right = config("right.json5", "operator", "op-secret", &connect);
    let (run, robot) = (
        ["--zenoh-config", robot_side.as_str()],
        ["--zenoh-config", robot_sim.as_str()],
    );
    let with = |relay: &str| session_with(&hosts, relay, &run, &robot);
    let refused = with(&wrong);
    let stats = &refused.run["stats"];
    assert_eq!(
        u(&stats["stale_samples"]),
        u(&stats["ticks"]),
        "{}",
        refused.run
    );
    assert_eq!(u(&refused.relay["forces_received"]), 0, "{}", refused.relay);
    assert_eq!(u(&refused.bridge["disabled"]), u(&refused.bridge["forces"]));
    let admitted = with(&right);
    let stats = &admitted.run["stats"];
    assert!(
        u(&stats["ticks"]) - u(&stats["stale_samples"]) > 1000,
        "{}",
        admitted.run
    );
    let _ = std::fs::remove_dir_all(&dir);
}
