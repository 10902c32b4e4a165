//! The replay metrics against hand-computed values, and a fitted demonstration replayed.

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
