//! The Python device bridge (`devices/bridge.py`, iceoryx2 from PyPI) against telerun: poses
//! flow in, forces flow out, every one finite and within the omega.3's rated 12 N.
//!
//! The interpreter is `$TELERUN_PYTHON` (set by `scripts/test`, which installs the bridge's
//! pinned requirements into a virtual environment) or `python3`.

use std::process::Command;
use std::time::Duration;

use serde_json::Value;
use telerun::process::{Peer, Stream};

#[test]
fn the_python_bridge_drives_telerun() {
    let python = std::env::var("TELERUN_PYTHON").unwrap_or_else(|_| "python3".into());
    let name = format!("py-{}", std::process::id());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/devices/bridge.py");
    let mut bridge =
        Peer::spawn(Command::new(&python).args([script, "--name", &name, "--seconds", "3"]))
            .unwrap_or_else(|e| panic!("{e}"));
    if let Err(e) = bridge.wait_for(Stream::Stdout, "ready", Duration::from_secs(20)) {
        let _ = bridge.child_mut().kill();
        let stderr = bridge
            .finish(Duration::from_secs(5))
            .map(|done| done.stderr.join("\n"))
            .unwrap_or_default();
        panic!(
            "the bridge did not start ({e}): {stderr}\nrun ./scripts/test, which installs devices/requirements.txt"
        );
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
    let done = bridge.finish(Duration::from_secs(20)).unwrap();
    let report: Value = serde_json::from_str(done.stdout.last().unwrap()).unwrap();
    assert!(done.status.success());
    let live_ticks =
        summary["stats"]["ticks"].as_u64().unwrap() - summary["stale_samples"].as_u64().unwrap();
    assert!(live_ticks > 1000, "{summary}");
    assert!(report["enabled"].as_u64().unwrap() > 1000, "{report}");
    assert_eq!(report["all_finite"], true);
    let max = report["max_force_n"].as_f64().unwrap();
    assert!(max > 0.0 && max <= 12.0, "max force {max} N");
}
