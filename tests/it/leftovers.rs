//! The CI guard against processes a test run leaves behind: `scripts/leftovers MARK`, which
//! `scripts/test` runs at its end with the mark it exported to everything it started. It names
//! a deliberately leaked child, kills it and fails; it passes once nothing is left; it leaves
//! out its caller and the caller's ancestors, which carry the mark too.

use std::os::unix::process::ExitStatusExt;
use std::process::{Child, Command};

use crate::common::leftovers;

/// A child the test reaps whatever happens to the assertions in between.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_guard_fails_on_a_leaked_child_names_it_and_kills_it() {
    let mark = format!("guard-{}", std::process::id());
    // A child in a session of its own, as a daemon or an orphaned viewer is: its process
    // group is not the test's, only the mark in its environment finds it.
    let mut leaked = Reaped(
        Command::new("setsid")
            .args(["sleep", "300"])
            .env("TELERUN_TEST_RUN", &mark)
            .spawn()
            .expect("setsid (util-linux) runs"),
    );
    let pid = leaked.0.id();
    let out = leftovers(false, &mark);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains(&format!("pid {pid} sleep: sleep 300")),
        "{stdout}"
    );
    // Killed, so that nothing piles up on the machine.
    let status = leaked.0.wait().unwrap();
    assert_eq!(status.signal(), Some(libc::SIGKILL), "{status:?}");
    let again = leftovers(false, &mark);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stdout)
    );
}

#[test]
fn the_guard_leaves_out_its_caller_and_the_callers_ancestors() {
    let mark = format!("caller-{}", std::process::id());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/leftovers");
    // sh and the guard both carry the mark, as scripts/test's shell and the guard do; the
    // command after the guard keeps sh from exec'ing it, so sh stays its parent.
    let out = Command::new("sh")
        .args(["-c", &format!("{script} {mark}; exit $?")])
        .env("TELERUN_TEST_RUN", &mark)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}
