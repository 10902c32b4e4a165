//! `telerun serve`'s hub in process (`telerun::app::hub`), without the WebSocket: control,
//! recording, fitting and replaying as the hub decides them, every answer read from what
//! `handle` and `poll` return.
//!
//! Every hub here runs on a mock clock with its jobs inline: the test advances the time and
//! the loop runs exactly the ticks that time covers; a job is done when its request returns.
//! Nothing sleeps, so the counts below are exact on any machine.

use std::path::PathBuf;
use std::time::Duration;

use telerun::app::hub::{Event, Hub, HubClock, HubConfig, Inline, MockTime, Outgoing, Recipient};
use telerun::record::rerun_stream::RerunTarget;
use telerun::server::protocol::{ClientMessage, Fitted, Ghost, ReplyDetail, ServerMessage, State};
use telerun::table::Columns;

use crate::common::{ringing_rms, telerun};

fn dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("telerun-hub-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn hub_config(dir: &std::path::Path) -> HubConfig {
    HubConfig {
        robot: "hopper".into(),
        devices: Vec::new(),
        device_model: None,
        rate: None,
        rerun: RerunTarget::Off,
        mcap: false,
        dir: dir.to_path_buf(),
        announce: |_| {},
    }
}

/// A hub of `config` on a mock clock, its jobs inline, and the hand of its clock.
fn mock_hub(config: HubConfig) -> (Hub, MockTime) {
    let (clock, time) = HubClock::mock();
    (Hub::new(config, clock, Box::new(Inline)).unwrap(), time)
}

fn hub(dir: &std::path::Path) -> (Hub, MockTime) {
    mock_hub(hub_config(dir))
}

/// Moves the time on by `by` in steps of `step`, polling after each; returns what was sent.
fn run_for(hub: &mut Hub, time: &MockTime, by: Duration, step: Duration) -> Vec<Outgoing> {
    let mut out = Vec::new();
    let mut passed = Duration::ZERO;
    while passed < by {
        time.advance(step);
        passed += step;
        out.extend(hub.poll());
    }
    out
}

fn say(hub: &mut Hub, client: u64, message: ClientMessage) -> Vec<Outgoing> {
    hub.handle(Event::Message(client, message))
}

/// The error `out` sends `client`, if any.
fn error_to(out: &[Outgoing], client: u64) -> Option<(Option<&'static str>, String)> {
    out.iter().find_map(|o| match (&o.to, &o.message) {
        (Recipient::Client(c), ServerMessage::Error { re, message }) if *c == client => {
            Some((*re, message.clone()))
        }
        _ => None,
    })
}

/// The message for everyone that the next poll sends and `wanted` matches (an inline job's
/// result goes out at the first poll after its request).
fn polled(hub: &mut Hub, wanted: impl Fn(&ServerMessage) -> bool) -> ServerMessage {
    hub.poll()
        .into_iter()
        .find(|o| o.to == Recipient::Everyone && wanted(&o.message))
        .expect("the message at the next poll")
        .message
}

/// The file a `record` request's reply names.
fn recording_file(out: &[Outgoing]) -> String {
    out.iter()
        .find_map(|o| match &o.message {
            ServerMessage::Reply {
                re: "record",
                detail: ReplyDetail::File { file },
            } => Some(file.clone()),
            _ => None,
        })
        .expect("the recording's file")
}

/// The next fit's result.
fn fitted(hub: &mut Hub) -> Fitted {
    match polled(hub, |m| matches!(m, ServerMessage::Fitted(_))) {
        ServerMessage::Fitted(f) => f,
        _ => unreachable!("polled matched a fit"),
    }
}

/// Replays the newest trajectory as client 1: its name, metrics and ghost.
fn replay_newest(hub: &mut Hub) -> (String, serde_json::Value, Ghost) {
    say(
        hub,
        1,
        ClientMessage::Replay {
            trajectory: None,
            theta: Default::default(),
        },
    );
    match polled(hub, |m| matches!(m, ServerMessage::Replayed { .. })) {
        ServerMessage::Replayed {
            trajectory,
            metrics,
            ghost,
        } => (trajectory, metrics, ghost),
        _ => unreachable!("polled matched a replay"),
    }
}

/// One client controls at a time: the second is refused control, targets and resets until the
/// first leaves; everyone hears who controls.
#[test]
fn one_client_controls_at_a_time() {
    let dir = dir("control");
    let (mut hub, _) = hub(&dir);
    for client in [1, 2] {
        let out = hub.handle(Event::Connect(client));
        match &out[0].message {
            ServerMessage::Hello(h) => {
                assert_eq!((h.client, h.protocol, h.legs), (client, "telerun.ws/1", 1));
                assert_eq!(h.mapping.x0, [0.0, -0.22]);
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(out[1].message, ServerMessage::Lists { .. }));
    }
    let out = say(&mut hub, 1, ClientMessage::TakeControl {});
    assert!(out.contains(&Outgoing {
        to: Recipient::Everyone,
        message: ServerMessage::Control {
            controller: Some(1)
        }
    }));
    assert!(out.iter().any(|o| o.message
        == ServerMessage::Reply {
            re: "take_control",
            detail: ReplyDetail::Controller { controller: 1 }
        }));
    for (message, re) in [
        (ClientMessage::TakeControl {}, "take_control"),
        (
            ClientMessage::Target {
                device: 0,
                pos: [0.01, 0.0, 0.0],
            },
            "target",
        ),
        (ClientMessage::Reset {}, "reset"),
        (ClientMessage::Record {}, "record"),
    ] {
        let out = say(&mut hub, 2, message);
        let (got, text) = error_to(&out, 2).expect("refused");
        assert_eq!(got, Some(re));
        assert!(
            text.contains("holds control") || text.contains("take control"),
            "{text}"
        );
    }
    // The controller's own target is taken; a device the hopper does not have is refused.
    assert!(say(
        &mut hub,
        1,
        ClientMessage::Target {
            device: 0,
            pos: [0.01, 0.0, 0.0]
        }
    )
    .is_empty());
    let out = say(
        &mut hub,
        1,
        ClientMessage::Target {
            device: 1,
            pos: [0.0; 3],
        },
    );
    assert!(error_to(&out, 1)
        .unwrap()
        .1
        .contains("device 1: the hopper has 1"));
    // The controller leaves: control is free, and the other client takes it.
    let out = hub.handle(Event::Disconnect(1));
    assert_eq!(out[0].message, ServerMessage::Control { controller: None });
    let out = say(&mut hub, 2, ClientMessage::TakeControl {});
    assert!(error_to(&out, 2).is_none());
    hub.shutdown().unwrap();
}

/// A recording starts and stops on request; it holds every tick between (0.5 s of the
/// hopper's 1 kHz loop: 500 rows, t from 0 to 0.499 s), and its rows are the rows in its file;
/// stopping what does not run and starting twice are refused; the file is listed when it ends.
#[test]
fn a_recording_holds_what_the_hub_reports() {
    let dir = dir("record");
    let (mut hub, time) = hub(&dir);
    hub.handle(Event::Connect(1));
    let out = say(&mut hub, 1, ClientMessage::Stop {});
    assert_eq!(error_to(&out, 1).unwrap().1, "not recording");
    let out = say(&mut hub, 1, ClientMessage::Record {});
    let file = recording_file(&out);
    let out = say(&mut hub, 1, ClientMessage::Record {});
    assert_eq!(error_to(&out, 1).unwrap().1, "already recording");
    run_for(
        &mut hub,
        &time,
        Duration::from_millis(500),
        Duration::from_millis(5),
    );
    let out = say(&mut hub, 1, ClientMessage::Stop {});
    let rows = out
        .iter()
        .find_map(|o| match &o.message {
            ServerMessage::Recording(r) if !r.active => Some(r.rows),
            _ => None,
        })
        .expect("the recording ended");
    assert_eq!(rows, 500, "rows in 0.5 s at 1 kHz");
    let csv = dir.join("recordings").join(&file);
    let t = Columns::read(&csv, &["t"]).unwrap().columns.remove(0);
    assert_eq!(t.len() as u64, rows);
    assert!(t[0].abs() < 1e-9 && (t[499] - 0.499).abs() < 1e-9, "{t:?}");
    assert!(out.iter().any(|o| matches!(&o.message,
        ServerMessage::Lists { recordings, .. } if recordings == &vec![file.clone()])));
    hub.shutdown().unwrap();
}

/// With `mcap` (`serve --mcap`) a recording is also written as MCAP, row for row the CSV's
/// (0.3 s at 1 kHz: 300 rows).
#[test]
fn a_recording_is_also_written_as_mcap_when_asked() {
    let dir = dir("record-mcap");
    let (mut hub, time) = mock_hub(HubConfig {
        mcap: true,
        ..hub_config(&dir)
    });
    hub.handle(Event::Connect(1));
    let out = say(&mut hub, 1, ClientMessage::Record {});
    let file = recording_file(&out);
    run_for(
        &mut hub,
        &time,
        Duration::from_millis(300),
        Duration::from_millis(5),
    );
    say(&mut hub, 1, ClientMessage::Stop {});
    let csv = dir.join("recordings").join(&file);
    let t = Columns::read(&csv, &["t"]).unwrap().columns.remove(0);
    let mcap = telerun::formats::mcap::read_rows(&csv.with_extension("mcap")).unwrap();
    assert!(t.len() == 300 && !mcap.truncated, "{} rows", t.len());
    let mcap_t: Vec<f64> = mcap.rows.iter().map(|r| r[0]).collect();
    assert_eq!(mcap_t.len(), t.len());
    assert!(mcap_t.iter().zip(&t).all(|(a, b)| (a - b).abs() <= 1e-9));
    hub.shutdown().unwrap();
}

/// Fit and replay run as jobs: one at a time (the next is refused until the first's result
/// went out), names checked against the folder, and their results come as events: the
/// demonstration's 2 Hz found, the fitted gait hopping.
#[test]
fn fit_and_replay_run_as_jobs_one_at_a_time() {
    let dir = dir("jobs");
    let (mut hub, _) = hub(&dir);
    hub.handle(Event::Connect(1));
    let out = say(&mut hub, 1, ClientMessage::Fit { recording: None });
    assert!(error_to(&out, 1).unwrap().1.contains("no recording yet"));
    let out = say(
        &mut hub,
        1,
        ClientMessage::Replay {
            trajectory: None,
            theta: Default::default(),
        },
    );
    assert!(error_to(&out, 1).unwrap().1.contains("no trajectory yet"));
    let out = say(
        &mut hub,
        1,
        ClientMessage::Fit {
            recording: Some("../secrets.csv".into()),
        },
    );
    assert!(error_to(&out, 1)
        .unwrap()
        .1
        .contains("give a .csv file name"));
    let csv = dir.join("recordings").join("demo.csv");
    let recorded = telerun(&["record", "--seconds", "12", "--out", csv.to_str().unwrap()]);
    assert!(recorded.status.success());
    let out = say(&mut hub, 1, ClientMessage::Fit { recording: None });
    assert!(out.iter().any(|o| o.message
        == ServerMessage::Reply {
            re: "fit",
            detail: ReplyDetail::Started { started: true }
        }));
    let out = say(
        &mut hub,
        1,
        ClientMessage::Replay {
            trajectory: None,
            theta: Default::default(),
        },
    );
    assert!(error_to(&out, 1).unwrap().1.contains("a fit is running"));
    let f = fitted(&mut hub);
    assert_eq!(
        (f.recording.as_str(), f.trajectory.as_str()),
        ("demo.csv", "demo.json")
    );
    assert!(
        (f.omega0 / (2.0 * std::f64::consts::PI) - 2.0).abs() < 0.04,
        "{f:?}"
    );
    let (trajectory, metrics, _) = replay_newest(&mut hub);
    assert_eq!(trajectory, "demo.json");
    assert!(metrics["v_m_s"].as_f64().unwrap() > 0.2, "{metrics}");
    assert_eq!(metrics["hops"], 20);
    hub.shutdown().unwrap();
}

/// The page's fit and replay on the biped: a walking demonstration (the biped's scripted
/// operator, 0.8 Hz) fitted over its hips and knees, replayed on the biped the page drives,
/// two steps in each of the 20 measured periods, and its ghost: every 40 ms of the 25 periods
/// played (31.25 s: 781 frames), each the torso and both legs.
#[test]
fn the_biped_is_fitted_and_replayed_with_its_ghost() {
    let dir = dir("biped-jobs");
    let (mut hub, _) = mock_hub(HubConfig {
        robot: "biped".into(),
        ..hub_config(&dir)
    });
    hub.handle(Event::Connect(1));
    let csv = dir.join("recordings").join("walk.csv");
    let recorded = telerun(&[
        "record",
        "--robot",
        "biped",
        "--seconds",
        "20",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(recorded.status.success());
    say(&mut hub, 1, ClientMessage::Fit { recording: None });
    let f = fitted(&mut hub);
    assert_eq!(f.channels, ["q_da_1", "q_da_2", "q_da_4", "q_da_5"]);
    assert!(
        (f.omega0 / (2.0 * std::f64::consts::PI) - 0.8).abs() < 0.01,
        "{f:?}"
    );
    let (_, metrics, ghost) = replay_newest(&mut hub);
    assert_eq!(metrics["hops"], 40, "{metrics}");
    assert!(metrics["v_m_s"].as_f64().unwrap() > 0.2, "{metrics}");
    assert!(
        (ghost.frames.len() as i64 - 781).abs() <= 1,
        "{}",
        ghost.frames.len()
    );
    assert!(ghost.frames.iter().all(|f| f.len() == 3));
    hub.shutdown().unwrap();
}

/// `state` goes out when due, at 60 Hz, each with the loop's latest tick: polled every 1 ms
/// for 1 s, the first at 1 ms (the loop's first tick, t = 0, ends one period in), then one
/// every 16 or 17 ms (1/60 s on a 1 ms grid), the last at 985 ms: 60 in all, none missed or doubled,
/// each showing the tick that ended at the poll (t = poll − 1 ms).
#[test]
fn state_goes_out_at_sixty_hertz_with_the_latest_tick() {
    let dir = dir("state");
    let (mut hub, time) = hub(&dir);
    let mut sent = Vec::new();
    for ms in 1..=1000 {
        time.advance(Duration::from_millis(1));
        for o in hub.poll() {
            if let ServerMessage::State(s) = o.message {
                sent.push((ms, s.t));
            }
        }
    }
    assert_eq!(sent.len(), 60, "{sent:?}");
    assert_eq!((sent[0].0, sent[59].0), (1, 985), "{sent:?}");
    assert!(
        sent.windows(2).all(|w| matches!(w[1].0 - w[0].0, 16 | 17)),
        "{sent:?}"
    );
    for (ms, t) in sent {
        assert!(
            (t - f64::from(ms - 1) * 1e-3).abs() < 1e-9,
            "{ms} ms: t = {t}"
        );
    }
    hub.shutdown().unwrap();
}

/// The `state` sent after 17 ms more (one is due every 1/60 s).
fn next_state(hub: &mut Hub, time: &MockTime) -> State {
    time.advance(Duration::from_millis(17));
    match polled(hub, |m| matches!(m, ServerMessage::State(_))) {
        ServerMessage::State(s) => *s,
        _ => unreachable!("polled matched a state"),
    }
}

/// The page's drag: a displacement seen in the view moves the biped's hands by it, turned back
/// through the base's pitch γ, over K_S (5 in biped.toml: 5 cm in the view is 1 cm on the
/// Falcon), as far as the Falcon's stops (±50.8 mm); the state draws the hand and the target
/// in W, 5× their distance in Ω apart.
#[test]
fn a_drag_moves_the_hand_by_the_view_displacement_over_k_s_up_to_its_stops() {
    let dir = dir("drag");
    let (mut hub, time) = mock_hub(HubConfig {
        robot: "biped".into(),
        ..hub_config(&dir)
    });
    hub.handle(Event::Connect(1));
    say(&mut hub, 1, ClientMessage::TakeControl {});
    let drag = |hub: &mut Hub, device, delta| {
        let out = say(hub, 1, ClientMessage::Drag { device, delta });
        assert!(error_to(&out, 1).is_none(), "{out:?}");
    };
    // The hub maps a drag through the pitch of the state it last sent: undo it, then K_S.
    let gamma = next_state(&mut hub, &time).base[2];
    drag(&mut hub, 0, [0.05, -0.025]);
    drag(&mut hub, 0, [0.01, 0.0]);
    let (dx, dz) = (0.06, -0.025);
    let (c, s) = (gamma.cos(), gamma.sin());
    let expected = [(c * dx + s * dz) / 5.0, (-s * dx + c * dz) / 5.0];
    let s = next_state(&mut hub, &time);
    let t = s.devices[0].target;
    assert!(
        (t[0] - expected[0]).abs() < 1e-12 && t[1] == 0.0,
        "{t:?} vs {expected:?}"
    );
    assert!((t[2] - expected[1]).abs() < 1e-12, "{t:?} vs {expected:?}");
    assert_eq!(s.devices[1].target, [0.0; 3]);
    for d in &s.devices {
        let apart = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        let in_omega = (d.target[0] - d.pos[0]).hypot(d.target[2] - d.pos[2]);
        let in_w = apart(d.target_w, d.handle_w);
        assert!(
            (in_w - 5.0 * in_omega).abs() < 1e-9,
            "{in_w} vs 5 × {in_omega}"
        );
    }
    drag(&mut hub, 1, [-10.0, 10.0]);
    let s = next_state(&mut hub, &time);
    assert_eq!(s.devices[1].target, [-0.0508, 0.0, 0.0508]);
    let out = say(
        &mut hub,
        1,
        ClientMessage::Drag {
            device: 2,
            delta: [0.0; 2],
        },
    );
    assert!(error_to(&out, 1)
        .unwrap()
        .1
        .contains("device 2: the biped has 2"));
}

/// The bound on the ankle's high-frequency torque in a drag, N m RMS: under 1 % of the
/// 200 N m the ankle's motor can give (the bursts once seen in the browser were ±190 N m).
const RINGING_NM: f64 = 2.0;

/// The page's drag of a biped's foot, as the page sends it (a pointer event every 1/60 s of
/// the loop's time): the left foot 20 cm forward and 10 cm up in the view over a second (4 and
/// 2 cm on the Falcon), held, and back; recorded by the hub at 1 kHz (5 s: 5000 rows). The left ankle's spring
/// torque carries no ringing: its content above 10 Hz (`ringing_rms`) stays below
/// [`RINGING_NM`] RMS, through the hand's impedance, the force feedback and the ESπ
/// controller together.
#[test]
fn a_dragged_biped_foot_does_not_ring_the_ankle() {
    let dir = dir("ringing");
    let (mut hub, time) = mock_hub(HubConfig {
        robot: "biped".into(),
        ..hub_config(&dir)
    });
    hub.handle(Event::Connect(1));
    say(&mut hub, 1, ClientMessage::TakeControl {});
    let out = say(&mut hub, 1, ClientMessage::Record {});
    let file = recording_file(&out);
    let event = Duration::from_secs_f64(1.0 / 60.0);
    // Held, forward and up, held, back, held: 60 events each.
    for phase in [0.0, 1.0, 0.0, -1.0, 0.0] {
        for _ in 0..60 {
            let out = say(
                &mut hub,
                1,
                ClientMessage::Drag {
                    device: 0,
                    delta: [phase * 0.2 / 60.0, phase * 0.1 / 60.0],
                },
            );
            assert!(error_to(&out, 1).is_none(), "{out:?}");
            time.advance(event);
            hub.poll();
        }
    }
    say(&mut hub, 1, ClientMessage::Stop {});
    hub.shutdown().unwrap();
    let csv = dir.join("recordings").join(&file);
    let tau = Columns::read(&csv, &["tau_j_3"]).unwrap().columns.remove(0);
    assert_eq!(tau.len(), 5000, "rows in 5 s");
    let rms = ringing_rms(&tau);
    let range = tau.iter().fold(0.0_f64, |m, t| m.max(t.abs()));
    println!("ankle τ_j: |τ| ≤ {range:.2} N m; above 10 Hz: RMS {rms:.3} N m");
    assert!(rms < RINGING_NM, "ankle ringing RMS {rms} N m");
}

/// Values a client may not send: a drag that is not finite, a study of no or too many trials.
#[test]
fn drags_and_studies_out_of_range_are_refused_at_parse() {
    for (frame, wanted) in [
        // JSON has no infinity: the number itself is out of range.
        (
            r#"{"type":"drag","device":0,"delta":[1e999,0]}"#,
            "number out of range",
        ),
        (r#"{"type":"optimize","trials":0}"#, "1..=1000"),
        (r#"{"type":"optimize","trials":1001}"#, "1..=1000"),
    ] {
        let error = ClientMessage::parse(frame).unwrap_err();
        assert!(error.contains(wanted), "{frame}: {error}");
    }
    assert_eq!(
        ClientMessage::parse(r#"{"type":"optimize","trials":1000}"#),
        Ok(ClientMessage::Optimize {
            trajectory: None,
            trials: Some(1000)
        })
    );
}

/// The page drives the quadruped with one pointer: its one-device drive. After the switch its
/// hello names one device and the handle's view (K 4, drawn h = 0.25 m under the trunk);
/// standing, the state's top view shows four feet down, their support polygon a quadrilateral
/// around the CoM; a drag of 12 cm forwards in the view is 3 cm of handle (×4), three
/// quarters of full speed, and the robot walks forwards; a recording's sidecar keeps the
/// drive; a CPG preset replays as its ghost.
#[test]
fn the_page_steers_the_quadruped_with_one_pointer() {
    let dir = dir("quadruped");
    let (mut hub, time) = hub(&dir);
    hub.handle(Event::Connect(1));
    let out = say(
        &mut hub,
        1,
        ClientMessage::SwitchRobot {
            robot: "quadruped".into(),
        },
    );
    assert!(error_to(&out, 1).is_none(), "{out:?}");
    let hello = out
        .iter()
        .find_map(|o| match &o.message {
            ServerMessage::Hello(h) => Some(h.clone()),
            _ => None,
        })
        .expect("a hello after the switch");
    assert_eq!((hello.kind, hello.legs), ("quadruped", 1));
    assert_eq!(
        (hello.mapping.k_s, hello.mapping.x0),
        ([4.0, 4.0], [0.0, -0.25])
    );
    run_for(
        &mut hub,
        &time,
        Duration::from_millis(500),
        Duration::from_millis(5),
    );
    let standing = next_state(&mut hub, &time);
    let top = standing.top.expect("the quadruped's top view");
    assert_eq!((top.feet.len(), top.support.len()), (4, 4), "{top:?}");
    assert!(top.margin.unwrap() > 0.1, "{top:?}");
    let x0 = standing.base[0];
    say(&mut hub, 1, ClientMessage::TakeControl {});
    say(
        &mut hub,
        1,
        ClientMessage::Drag {
            device: 0,
            delta: [0.12, 0.0],
        },
    );
    let out = say(&mut hub, 1, ClientMessage::Record {});
    let file = recording_file(&out);
    run_for(
        &mut hub,
        &time,
        Duration::from_secs(4),
        Duration::from_millis(5),
    );
    let walking = next_state(&mut hub, &time);
    // The drag is turned back through the trunk's pitch, a few mrad.
    assert!(
        (walking.devices[0].target[0] - 0.03).abs() < 1e-4,
        "{:?}",
        walking.devices
    );
    assert!(
        walking.base[0] - x0 > 0.1,
        "walked {} m",
        walking.base[0] - x0
    );
    say(&mut hub, 1, ClientMessage::Stop {});
    let sidecar =
        std::fs::read_to_string(dir.join("recordings").join(&file).with_extension("json")).unwrap();
    assert!(sidecar.contains(r#"drive = \"cpg\""#), "{sidecar}");
    say(
        &mut hub,
        1,
        ClientMessage::Replay {
            trajectory: Some("cpg:trot-slow".into()),
            theta: Default::default(),
        },
    );
    match polled(&mut hub, |m| matches!(m, ServerMessage::Replayed { .. })) {
        ServerMessage::Replayed {
            trajectory, ghost, ..
        } => {
            assert_eq!(trajectory, "cpg:trot-slow");
            // 2 s held, 25 strides of 0.417 s: over 11 s at 25 frames a second.
            assert!(ghost.frames.len() > 250, "{}", ghost.frames.len());
        }
        _ => unreachable!("polled matched a replay"),
    }
    hub.shutdown().unwrap();
}
