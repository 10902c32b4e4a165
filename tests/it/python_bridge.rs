//! The Python device bridge (`devices/bridge.py`, iceoryx2 from PyPI) against telerun: poses
//! flow in, forces flow out, every one finite and within the omega.3's rated 12 N.
//!
//! The interpreter is `$TELERUN_PYTHON` (set by `scripts/test`, which installs the bridge's
//! pinned requirements into a virtual environment) or `python3`.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use serde_json::Value;
use telerun::process::ChildGroup;

#[test]
fn the_python_bridge_drives_telerun() {
    let python = std::env::var("TELERUN_PYTHON").unwrap_or_else(|_| "python3".into());
    let name = format!("py-{}", std::process::id());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/devices/bridge.py");
    let mut bridge = ChildGroup::spawn(
        Command::new(&python)
            .args([script, "--name", &name, "--seconds", "3"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut lines = BufReader::new(bridge.child_mut().stdout.take().unwrap()).lines();
    match lines.next() {
        Some(Ok(line)) if line.starts_with("ready") => {}
        other => {
            let _ = bridge.kill();
            let mut err = Vec::new();
            if let Some(mut stderr) = bridge.child_mut().stderr.take() {
                let _ = std::io::Read::read_to_end(&mut stderr, &mut err);
            }
            panic!(
                "the bridge did not start ({other:?}): {}\nrun ./scripts/test, which installs devices/requirements.txt",
                String::from_utf8_lossy(&err)
            );
        }
    }
    let run = Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args([
            "run",
            "--robot",
            "hopper",
            "--device",
            &format!("shm:{name}"),
            "--seconds",
            "1.5",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    let report: Value = serde_json::from_str(&lines.last().unwrap().unwrap()).unwrap();
    assert!(bridge.wait().unwrap().success());
    let live_ticks =
        summary["stats"]["ticks"].as_u64().unwrap() - summary["stale_samples"].as_u64().unwrap();
    assert!(live_ticks > 1000, "{summary}");
    assert!(report["enabled"].as_u64().unwrap() > 1000, "{report}");
    assert_eq!(report["all_finite"], true);
    let max = report["max_force_n"].as_f64().unwrap();
    assert!(max > 0.0 && max <= 12.0, "max force {max} N");
}
