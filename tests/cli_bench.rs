//! `telerun bench` runs and prints its figures as JSON (the figures themselves are measured by
//! running it, not asserted here: these machines are shared and noisy).

use std::process::Command;

#[test]
fn bench_prints_a_real_time_factor_per_robot() {
    let out = Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args([
            "bench",
            "--sections",
            "sim",
            "--seconds",
            "0.2",
            "--repeats",
            "1",
        ])
        .output()
        .expect("telerun starts");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let sim = report["sim"].as_array().expect("a sim section");
    let robots: Vec<&str> = sim.iter().map(|f| f["robot"].as_str().unwrap()).collect();
    assert_eq!(robots, ["hopper", "biped"]);
    for figure in sim {
        assert_eq!(figure["control_rate_hz"], 1000.0);
        assert_eq!(figure["sim_seconds"], 0.2);
        assert!(figure["real_time_factor_median"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn bench_reports_loop_jitter_and_round_trips() {
    let out = Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args([
            "bench",
            "--sections",
            "loop,round-trip",
            "--loop-seconds",
            "0.3",
            "--round-trip-seconds",
            "0.5",
        ])
        .output()
        .expect("telerun starts");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let rates: Vec<f64> = report["loop"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["rate_hz"].as_f64().unwrap())
        .collect();
    assert_eq!(rates, [1000.0, 4000.0]);
    let clocks: Vec<&str> = report["round_trip"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["clock"].as_str().unwrap())
        .collect();
    assert_eq!(clocks, ["device", "wall"]);
    for figure in report["round_trip"].as_array().unwrap() {
        assert!(figure["answered"].as_u64().unwrap() > 100, "{figure}");
        assert!(figure["round_trip_us"]["p50"].as_f64().unwrap() > 0.0);
    }
}
