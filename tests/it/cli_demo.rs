//! `telerun demo`: the headless pipeline end to end, judged by what it measured.

use telerun::fit::periods::index_range;
use telerun::fit::trajectory::Trajectory;
use telerun::table::Columns;

/// The numbers of the report's row `label`: demonstration, replay (and the thesis's).
fn row(report: &str, label: &str) -> Vec<f64> {
    let line = report
        .lines()
        .find(|l| l.starts_with(label))
        .unwrap_or_else(|| panic!("no row `{label}` in:\n{report}"));
    line[label.len()..]
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect()
}

/// The scripted operator pushes at 2 Hz (`device::operator::Script::preset`), so the fit finds
/// 2 Hz; the hopper hops forwards (an independent model of this hopper reached 0.25–0.3 m/s
/// open loop with such a pattern; the test asks for at least 0.2) and its fitted gait replays within 15 % of the
/// demonstrated speed; the CoT is positive and within a factor of 2.5 of the thesis's hardware
/// figure (0.2467, table 3.5), and the demonstration's CoT is the recording's own: its energy
/// counter and distance over the fitted window, E / (m g d) with m = 0.987 kg.
#[test]
fn the_demo_records_fits_replays_and_reports() {
    let csv = std::env::temp_dir().join(format!("telerun-demo-{}.csv", std::process::id()));
    let out = crate::common::telerun_ok(&["demo", "--out", csv.to_str().unwrap(), "--force"]);
    let report = String::from_utf8_lossy(&out.stdout).to_string();
    let traj = csv.with_file_name(format!(
        "{}-traj.json",
        csv.file_stem().unwrap().to_string_lossy()
    ));
    let trajectory = Trajectory::load(&traj).unwrap();
    let hz = trajectory.omega0 / (2.0 * std::f64::consts::PI);
    assert!((hz - 2.0).abs() < 0.04, "fitted {hz} Hz");
    let (v, cot) = (row(&report, "v [m/s]"), row(&report, "CoT"));
    let (v_demo, v_replay, cot_demo, cot_replay) = (v[0], v[1], cot[0], cot[1]);
    assert!(v_demo > 0.2, "demonstrated at {v_demo} m/s");
    assert!(
        (v_replay - v_demo).abs() < 0.15 * v_demo,
        "replayed at {v_replay} m/s"
    );
    for c in [cot_demo, cot_replay] {
        assert!(0.2467 / 2.5 < c && c < 0.2467 * 2.5, "CoT {c}:\n{report}");
    }
    let clearance = row(&report, "clearance [m]")[0];
    assert!((0.01..0.15).contains(&clearance), "clearance {clearance} m");
    let c = Columns::read(&csv, &["t", "base_x", "energy"])
        .unwrap()
        .columns;
    let window = trajectory.fit.window;
    let rows = index_range(&c[0], window[0], window[1]);
    let (from, to) = (rows.start, rows.end - 1);
    let distance = c[1][to] - c[1][from];
    let cot_recorded = (c[2][to] - c[2][from]) / (0.987 * 9.81 * distance);
    assert!(
        (cot_recorded - cot_demo).abs() < 1e-3,
        "the report's {cot_demo} against the recording's {cot_recorded}"
    );
    let v0 = trajectory.source.v0_m_s.unwrap();
    let v_window = distance / (c[0][to] - c[0][from]);
    assert!(
        (v0 - v_window).abs() < 1e-5 * v0,
        "v0 {v0}, over the window {v_window}"
    );
    for f in [&csv, &csv.with_extension("json"), &traj] {
        assert!(
            report.contains(&f.display().to_string()),
            "the report does not name {}",
            f.display()
        );
        std::fs::remove_file(f).ok();
    }
    std::fs::remove_file(csv.with_extension("rrd")).ok();
}

/// `demo --robot biped`: the biped's scripted operator steps at 0.8 Hz, so the fit finds
/// 0.8 Hz over the hips and knees; the replay walks within 25 % of the demonstrated speed at
/// two steps per period (96 per minute, within 15 %), and the figures after the thesis's 4.8
/// and 4.9 are written beside the trajectory, drawing the robot and the three paths.
#[test]
fn the_biped_demo_walks_and_draws_its_gait() {
    let dir = std::env::temp_dir().join(format!("telerun-demo-biped-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("walk.csv");
    let out = crate::common::telerun_ok(&[
        "demo",
        "--robot",
        "biped",
        "--out",
        csv.to_str().unwrap(),
        "--force",
    ]);
    let report = String::from_utf8_lossy(&out.stdout).to_string();
    let trajectory = Trajectory::load(&dir.join("walk-traj.json")).unwrap();
    let hz = trajectory.omega0 / (2.0 * std::f64::consts::PI);
    assert!((hz - 0.8).abs() < 0.01, "fitted {hz} Hz");
    assert_eq!(trajectory.channels.len(), 4);
    let v = row(&report, "v [m/s]");
    assert!(v[0] > 0.2, "demonstrated at {} m/s:\n{report}", v[0]);
    assert!(
        (v[1] / v[0] - 1.0).abs() < 0.25,
        "replayed at {} m/s:\n{report}",
        v[1]
    );
    let cadence = row(&report, "cadence [1/min]")[0];
    assert!(
        (cadence / 96.0 - 1.0).abs() < 0.15,
        "cadence {cadence}:\n{report}"
    );
    for (name, paths) in [("walk-traj-walk.svg", 20), ("walk-traj-paths.svg", 3)] {
        let svg = std::fs::read_to_string(dir.join(name)).unwrap();
        assert!(svg.matches("<path").count() >= paths, "{name}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
