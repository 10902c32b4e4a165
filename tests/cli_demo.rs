//! `telerun demo`: the headless pipeline end to end.

use std::process::Command;

#[test]
fn the_demo_records_fits_replays_and_reports() {
    let csv = std::env::temp_dir().join(format!("telerun-demo-{}.csv", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args(["demo", "--out", csv.to_str().unwrap(), "--force"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "omega0",
        "v [m/s]",
        "CoT",
        "clearance [m]",
        "0.2467 ± 0.0214",
        "0.6268",
    ] {
        assert!(report.contains(needle), "no `{needle}` in:\n{report}");
    }
    let traj = csv.with_file_name(format!(
        "{}-traj.json",
        csv.file_stem().unwrap().to_string_lossy()
    ));
    for f in [&csv, &csv.with_extension("json"), &traj] {
        assert!(f.exists(), "{} not written", f.display());
        assert!(
            report.contains(&f.display().to_string()),
            "the report does not name {}",
            f.display()
        );
        std::fs::remove_file(f).ok();
    }
}
