//! `telerun map` as a user runs it: one position, a JSON-lines stream with bad lines in it,
//! the biped's legs, and refused arguments.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn telerun(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("telerun starts");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn lines(out: &Output) -> Vec<Value> {
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("every output line is JSON"))
        .collect()
}

fn pair(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

#[test]
fn one_position_prints_the_whole_chain() {
    let out = telerun(&["map", "--robot", "hopper", "--pos", "0,0,-0.05"], "");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = &lines(&out)[0];
    // By hand: x_in = (0, −0.27), SAT to r_max = 0.235, r_o = 0.035 m; k_o r_o = 25 × 0.035
    // saturates at 0.5, so δ is half the knee's half-angle θ = acos(0.1175 / 0.12).
    assert_eq!(pair(&v["x_in"]), [0.0, -0.27]);
    let x_sat = pair(&v["x_sat"]);
    assert!((x_sat[1] + 0.235).abs() < 1e-12 && x_sat[0] == 0.0);
    assert_eq!(v["saturated"], true);
    assert!((v["r_o"].as_f64().unwrap() - 0.035).abs() < 1e-12);
    // q_sat for r = 0.235: links at ∓θ.
    let theta = (0.1175_f64 / 0.12).acos();
    assert!((v["delta"].as_f64().unwrap() - theta / 2.0).abs() < 1e-12);
    let q_sat = pair(&v["q_sat"]);
    assert!((q_sat[0] + theta).abs() < 1e-12 && (q_sat[1] - theta).abs() < 1e-12);
    let q_da = pair(&v["q_da"]);
    assert!((q_da[0] + theta / 2.0).abs() < 1e-12 && (q_da[1] - theta / 2.0).abs() < 1e-12);
    let foot = pair(&v["foot"]);
    assert!(foot[0].abs() < 1e-12 && (foot[1] + 0.235).abs() < 1e-12);
    assert_eq!(v["joints"], serde_json::json!(["q_da_1", "q_da_2"]));
}

#[test]
fn a_stream_answers_every_line_and_survives_bad_ones() {
    let input = "{\"pos\": [0, 0, 0]}\nnot json\n{\"pos\": [1, 2]}\n\n{\"pos\": [0.01, 0, 0.02]}\n{\"pos\": [1e999, 0, 0]}\n";
    let out = telerun(&["map"], input);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = lines(&out);
    assert_eq!(v.len(), 5, "one answer per non-empty line");
    assert_eq!(pair(&v[0]["x_sat"]), [0.0, -0.22]);
    for (i, line) in [(1, 2), (2, 3), (4, 6)] {
        assert!(v[i]["error"].is_string(), "{}", v[i]);
        assert_eq!(v[i]["line"], line);
    }
    assert_eq!(pair(&v[3]["x_in"]), [0.01, -0.2]);
    assert_eq!(v[3]["saturated"], false);
}

#[test]
fn biped_legs_map_to_their_own_joints_with_the_ankle() {
    let out = telerun(
        &[
            "map",
            "--robot",
            "biped",
            "--leg",
            "right",
            "--gamma",
            "0.1",
            "--pos",
            "0.01,0,0.02",
        ],
        "",
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = &lines(&out)[0];
    assert_eq!(
        v["joints"],
        serde_json::json!(["q_da_4", "q_da_5", "q_da_6"])
    );
    // K_S = 5, x_0 = (0, −0.76): x_in = (0.05, −0.66).
    let x_in = pair(&v["x_in"]);
    assert!((x_in[0] - 0.05).abs() < 1e-12 && (x_in[1] + 0.66).abs() < 1e-12);
    let q: Vec<f64> = v["q_da"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(q.len(), 3);
    // Foot parallel to the ground: γ + hip + knee + ankle = 0.
    assert!((0.1 + q[0] + q[1] + q[2]).abs() < 1e-12);
}

#[test]
fn refused_arguments_say_why() {
    let out = telerun(&["map", "--leg", "left", "--pos", "0,0,0"], "");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("one leg"));
    let out = telerun(&["map", "--robot", "nosuch", "--pos", "0,0,0"], "");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nosuch"));
    let out = telerun(&["map", "--pos", "0,0"], "");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("X,Y,Z"));
}
