//! Recordings in other tools' formats (`telerun::formats`): the CDR bytes of a message
//! against ones worked out by hand, MCAP files (live and exported) that read back into the
//! CSV's values rounded to `float32`, a killed MCAP recorder's file read up to its last chunk,
//! `fit` and a file operator reading MCAP as they read the CSV, and the LeRobot frames'
//! resampling. The official readers (the `mcap` package, pyarrow, rerun) are in
//! `python/tests/test_formats.py`.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use telerun::formats::lerobot::resample;
use telerun::formats::mcap::{read_rows, FLUSH};
use telerun::formats::ros2::{channels, Layout};
use telerun::table::Columns;

use crate::common::{telerun_ok, telerun_running};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("telerun-formats-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every value of `csv` against the MCAP rows: `float32`-rounded equal, `t` to the ns.
fn assert_rows_match(csv: &Path, mcap: &Path, whole: bool) {
    let header = Columns::header(csv).unwrap();
    let wanted: Vec<&str> = header.iter().map(String::as_str).collect();
    let table = Columns::read(csv, &wanted).unwrap().columns;
    let m = read_rows(mcap).unwrap();
    assert_eq!(m.columns, header, "the MCAP file's columns are the CSV's");
    let rows = table[0].len();
    if whole {
        assert_eq!(m.rows.len(), rows);
        assert!(!m.truncated);
    }
    assert!(m.rows.len() <= rows && !m.rows.is_empty());
    for (k, row) in m.rows.iter().enumerate() {
        assert!((row[0] - table[0][k]).abs() <= 1e-9, "t of row {k}");
        for (i, column) in table.iter().enumerate().skip(1) {
            assert_eq!(
                row[i],
                f64::from(column[k] as f32),
                "{} of row {k}",
                header[i]
            );
        }
    }
}

/// A `JointState` of two joints encodes to the bytes ROS 2's CDR gives, worked out by hand:
/// encapsulation, stamp, frame_id "", names, then the doubles aligned to 8.
#[test]
fn a_joint_state_is_the_cdr_ros_2_writes() {
    let columns: Vec<String> = [
        "t", "q_u_1", "q_u_2", "qd_u_1", "qd_u_2", "tau_j_1", "tau_j_2", "q_da_1", "q_da_2",
    ]
    .map(String::from)
    .to_vec();
    let channel = channels(&columns)
        .into_iter()
        .find(|c| c.topic == "/joint_states")
        .unwrap();
    let layout = Layout::new(channel, &columns).unwrap();
    let row = [0.0, 1.5, -2.0, 0.25, 0.0, 3.0, -0.5, 0.0, 0.0];
    let mut bytes = Vec::new();
    layout.encode(&row, 7_000_000_003, &mut bytes);
    let mut expected: Vec<u8> = vec![0, 1, 0, 0];
    expected.extend(7u32.to_le_bytes()); // sec
    expected.extend(3u32.to_le_bytes()); // nanosec
    expected.extend([1, 0, 0, 0, 0]); // frame_id: length 1, the NUL
    expected.extend([0, 0, 0]); // to 4
    expected.extend(2u32.to_le_bytes()); // name: 2 strings
    for name in ["joint_1", "joint_2"] {
        expected.extend(8u32.to_le_bytes());
        expected.extend(name.as_bytes());
        expected.push(0);
    }
    // 44 bytes after the encapsulation now: position's count at 44, its doubles at 48; the
    // next counts end at 68 and 92, each followed by 4 bytes of padding.
    for pair in [[1.5, -2.0], [0.25, 0.0], [3.0, -0.5]] {
        expected.extend(2u32.to_le_bytes());
        while !(expected.len() - 4).is_multiple_of(8) {
            expected.push(0);
        }
        for v in pair {
            expected.extend(f64::to_le_bytes(v));
        }
    }
    assert_eq!(bytes, expected);
    assert_eq!(bytes.len(), 4 + 112, "the message ends at 112");
    let mut back = [0.0; 9];
    layout.decode(&bytes, &mut back).unwrap();
    assert_eq!(back[1..7], row[1..7]);
    assert!(layout.decode(&bytes[..bytes.len() - 3], &mut back).is_err());
}

/// `record --mcap` writes an MCAP file beside the CSV whose every row reads back as the CSV's,
/// rounded to float32; `export --to mcap` writes the same rows.
#[test]
fn mcap_recordings_read_back_as_the_csv() {
    let dir = temp("mcap");
    for robot in ["hopper", "biped"] {
        let csv = dir.join(format!("{robot}.csv"));
        telerun_ok(&[
            "record",
            "--robot",
            robot,
            "--seconds",
            "2",
            "--mcap",
            "--out",
            csv.to_str().unwrap(),
        ]);
        let live = csv.with_extension("mcap");
        assert_rows_match(&csv, &live, true);
        let exported = dir.join(format!("{robot}-exported.mcap"));
        telerun_ok(&[
            "export",
            csv.to_str().unwrap(),
            "--to",
            "mcap",
            "--out",
            exported.to_str().unwrap(),
        ]);
        assert_eq!(read_rows(&exported).unwrap(), read_rows(&live).unwrap());
        // --compact leaves out the message indexes: 16 bytes (log time, offset) for each of
        // the file's messages, one per channel per row, and reads the same.
        let compact = dir.join(format!("{robot}-compact.mcap"));
        telerun_ok(&[
            "export",
            csv.to_str().unwrap(),
            "--to",
            "mcap",
            "--compact",
            "--out",
            compact.to_str().unwrap(),
        ]);
        let rows = read_rows(&compact).unwrap();
        assert_eq!(rows, read_rows(&live).unwrap());
        let messages = rows.rows.len() * channels(&rows.columns).len();
        let size = |p: &Path| std::fs::metadata(p).unwrap().len() as usize;
        assert!(size(&exported) >= size(&compact) + 16 * messages);
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A recorder killed with SIGKILL leaves an MCAP file that reads up to its last chunk, at
/// most [`FLUSH`] before the kill, and what it holds is the CSV's.
#[test]
fn a_killed_mcap_recorder_leaves_a_readable_file() {
    let dir = temp("killed");
    let csv = dir.join("killed.csv");
    let out = csv.to_str().unwrap();
    let args = [
        "record",
        "--clock",
        "wall",
        "--seconds",
        "30",
        "--mcap",
        "--out",
        out,
    ];
    let mut child = telerun_running(&args);
    let started = Instant::now();
    std::thread::sleep(Duration::from_millis(2500));
    let running_for = started.elapsed().as_secs_f64();
    child.kill();
    let mcap = csv.with_extension("mcap");
    let m = read_rows(&mcap).unwrap();
    assert!(m.truncated, "a killed recorder's file has no summary");
    let last = m.rows.last().unwrap()[0];
    assert!(
        last >= running_for - FLUSH.as_secs_f64() - 0.05,
        "the file ends at {last} s, killed at {running_for} s"
    );
    assert_rows_match(&csv, &mcap, false);
    std::fs::remove_dir_all(&dir).ok();
}

/// `fit` reads an MCAP recording as it reads the CSV (the same gait to float32's precision),
/// and a file operator follows the device track of an MCAP file as of the CSV.
#[test]
fn fit_and_the_file_operator_read_mcap() {
    let dir = temp("fit");
    let csv = dir.join("demo.csv");
    let csv_text = csv.to_str().unwrap();
    telerun_ok(&["record", "--seconds", "6", "--mcap", "--out", csv_text]);
    let mcap = csv.with_extension("mcap");
    let omega = |recording: &Path, out: &str| -> f64 {
        let out = dir.join(out);
        let printed = telerun_ok(&[
            "fit",
            recording.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let text = String::from_utf8_lossy(&printed.stdout).to_string();
        text.split_whitespace().nth(1).unwrap().parse().unwrap()
    };
    let (from_csv, from_mcap) = (omega(&csv, "csv.json"), omega(&mcap, "mcap.json"));
    assert!(
        (from_csv - from_mcap).abs() <= 1e-4 * from_csv,
        "omega0 {from_csv} from the CSV, {from_mcap} from the MCAP file"
    );
    let followed = |operator: &Path, name: &str| -> Vec<f64> {
        let out = dir.join(name);
        telerun_ok(&[
            "record",
            "--seconds",
            "2",
            "--operator",
            &format!("file:{}", operator.display()),
            "--out",
            out.to_str().unwrap(),
        ]);
        Columns::read(&out, &["dev0_x"]).unwrap().columns.remove(0)
    };
    let (a, b) = (followed(&csv, "a.csv"), followed(&mcap, "b.csv"));
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "the device tracks differ by {worst} m");
    std::fs::remove_dir_all(&dir).ok();
}

/// A frame holds the last loop sample at or before k / fps: from 1 kHz, every 20th row at 50
/// fps; at 300 fps rows ⌊k · 1000 / 300⌋ (0, 3, 6, 10, 13, 16, 20), worked out by hand.
#[test]
fn lerobot_frames_hold_the_last_sample_before_their_time() {
    let t: Vec<f64> = (0..=100).map(|k| f64::from(k) * 0.001).collect();
    assert_eq!(resample(&t, 50.0), vec![0, 20, 40, 60, 80, 100]);
    assert_eq!(resample(&t[..21], 300.0), vec![0, 3, 6, 10, 13, 16, 20]);
    // Times summed from periods (0.001 added up) land on the same rows.
    let mut summed = vec![0.0];
    for _ in 0..100 {
        summed.push(summed.last().unwrap() + 0.001);
    }
    assert_eq!(resample(&summed, 50.0), vec![0, 20, 40, 60, 80, 100]);
}

/// `export --to lerobot` refuses a rate above the loop's and recordings of two robots.
#[test]
fn lerobot_export_refuses_what_it_cannot_write() {
    let dir = temp("refuse");
    let (hopper, biped) = (dir.join("hopper.csv"), dir.join("biped.csv"));
    for (robot, csv) in [("hopper", &hopper), ("biped", &biped)] {
        telerun_ok(&[
            "record",
            "--robot",
            robot,
            "--seconds",
            "1",
            "--out",
            csv.to_str().unwrap(),
        ]);
    }
    let out = dir.join("dataset");
    let export = |args: &[&str]| {
        let mut all = vec!["export", "--to", "lerobot", "--out", out.to_str().unwrap()];
        all.extend(args);
        crate::common::telerun(&all)
    };
    let fast = export(&[hopper.to_str().unwrap(), "--fps", "2000"]);
    assert!(!fast.status.success());
    assert!(String::from_utf8_lossy(&fast.stderr).contains("--fps 2000"));
    let mixed = export(&[hopper.to_str().unwrap(), biped.to_str().unwrap()]);
    assert!(!mixed.status.success());
    assert!(String::from_utf8_lossy(&mixed.stderr).contains("biped.csv"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `fit DATASET --episode N` fits a LeRobot dataset's episode: the gait of the recording it
/// was made from (50 frames a second instead of 1000 samples); a missing episode is named.
#[test]
fn fit_reads_a_lerobot_episode() {
    let dir = temp("lerobot-fit");
    let (short, long) = (dir.join("short.csv"), dir.join("long.csv"));
    telerun_ok(&["record", "--seconds", "2", "--out", short.to_str().unwrap()]);
    telerun_ok(&["record", "--seconds", "8", "--out", long.to_str().unwrap()]);
    let dataset = dir.join("dataset");
    telerun_ok(&[
        "export",
        short.to_str().unwrap(),
        long.to_str().unwrap(),
        "--to",
        "lerobot",
        "--out",
        dataset.to_str().unwrap(),
    ]);
    let omega = |args: &[&str]| -> f64 {
        let printed = telerun_ok(args);
        let text = String::from_utf8_lossy(&printed.stdout).to_string();
        text.split_whitespace().nth(1).unwrap().parse().unwrap()
    };
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let from_csv = omega(&["fit", long.to_str().unwrap(), "--out", &out("a.json")]);
    let dataset_text = dataset.to_str().unwrap();
    let from_dataset = omega(&[
        "fit",
        dataset_text,
        "--episode",
        "1",
        "--out",
        &out("b.json"),
    ]);
    assert!(
        (from_csv - from_dataset).abs() <= 1e-3 * from_csv,
        "omega0 {from_csv} from the CSV, {from_dataset} from the dataset's episode"
    );
    let missing = crate::common::telerun(&["fit", dataset_text, "--episode", "2"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no episode 2"));
    // Written again with --force from one recording: nothing of the old dataset stays.
    telerun_ok(&[
        "export",
        short.to_str().unwrap(),
        "--to",
        "lerobot",
        "--force",
        "--out",
        dataset_text,
    ]);
    let gone = crate::common::telerun(&["fit", dataset_text, "--episode", "1"]);
    assert!(String::from_utf8_lossy(&gone.stderr).contains("no episode 1"));
    let on_a_csv = crate::common::telerun(&["fit", long.to_str().unwrap(), "--episode", "1"]);
    assert!(String::from_utf8_lossy(&on_a_csv.stderr).contains("only a LeRobot dataset"));
    std::fs::remove_dir_all(&dir).ok();
}
