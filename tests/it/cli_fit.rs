//! `telerun fit` on a recorded demonstration, and its refusals.

use crate::common::{telerun, telerun_ok};

use telerun::fit::trajectory::{Trajectory, TrajectoryError};
use telerun::table::Columns;

fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("telerun-clifit-{}-{name}", std::process::id()))
}

/// Record → fit → the trajectory at Θ0 reproduces the recording on its own time axis.
#[test]
fn a_fitted_trajectory_reproduces_its_recording() {
    let csv = temp("demo.csv");
    let traj = temp("demo-traj.json");
    telerun_ok(&[
        "record",
        "--seconds",
        "20",
        "--force",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let fitted = telerun_ok(&[
        "fit",
        csv.to_str().unwrap(),
        "--out",
        traj.to_str().unwrap(),
        "--force",
    ]);
    let summary = String::from_utf8_lossy(&fitted.stdout);
    assert!(
        summary.contains("omega0") && summary.contains("whole periods"),
        "{summary}"
    );
    let t = Trajectory::load(&traj).unwrap();
    assert_eq!(t.format, "telerun.trajectory/2");
    assert_eq!(t.order, 4);
    assert_eq!(t.source.channels, ["q_da_1", "q_da_2"]);
    assert_eq!(
        (t.theta.gain[0], t.theta.offset[1], t.theta.omega),
        (1.0, 0.0, t.omega0)
    );
    let read = Columns::read(&csv, &["t", "q_da_1", "q_da_2"]).unwrap();
    let (mut sum, mut n) = ([0.0; 2], 0);
    for i in 0..read.columns[0].len() {
        let ti = read.columns[0][i];
        if ti < t.fit.window[0] {
            continue;
        }
        let q = [0, 1].map(|j| t.value(j, ti, &t.theta));
        for j in 0..2 {
            sum[j] += (q[j] - read.columns[j + 1][i]).powi(2);
        }
        n += 1;
    }
    for (j, sum) in sum.iter().enumerate() {
        let rmse = (sum / n as f64).sqrt();
        assert!(
            (rmse - t.fit.rmse_raw[j]).abs() < 1e-9,
            "joint {}: {rmse} vs {}",
            j + 1,
            t.fit.rmse_raw[j]
        );
        assert!(rmse < 0.05, "joint {}: RMSE {rmse} rad", j + 1);
    }
    let again = telerun(&[
        "fit",
        csv.to_str().unwrap(),
        "--out",
        traj.to_str().unwrap(),
    ]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists (use --force"));
    for f in [&csv, &csv.with_extension("json"), &traj] {
        std::fs::remove_file(f).ok();
    }
}

#[test]
fn bad_recordings_and_trajectories_are_refused_naming_the_problem() {
    let csv = temp("short.csv");
    let short = telerun(&[
        "record",
        "--seconds",
        "1",
        "--force",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(short.status.success());
    let out = telerun(&["fit", csv.to_str().unwrap(), "--channels", "q_da_1,q_da_9"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no column `q_da_9`"));
    let out = telerun(&["fit", csv.to_str().unwrap(), "--force"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("whole periods"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let empty = temp("empty.csv");
    std::fs::write(&empty, "t,q_da_1,q_da_2\n").unwrap();
    let out = telerun(&["fit", empty.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no data rows"));
    let other = temp("other.json");
    std::fs::write(&other, r#"{"format": "telerun.trajectory/0", "omega0": 1}"#).unwrap();
    assert!(matches!(
        Trajectory::load(&other),
        Err(TrajectoryError::Format { .. })
    ));
    for f in [&csv, &csv.with_extension("json"), &empty, &other] {
        std::fs::remove_file(f).ok();
    }
}
