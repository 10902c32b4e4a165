//! Regression: a command whose stdout is closed early (`telerun fit … | head`) ends quietly,
//! as a Unix tool does (by SIGPIPE), instead of panicking with "failed printing to stdout".

use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Stdio};

/// `telerun ARGS` with its stdout a pipe whose reading end is closed before it prints.
fn with_stdout_closed(args: &[&str]) -> (std::process::ExitStatus, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("telerun starts");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("telerun ends");
    (
        out.status,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_closed_stdout_ends_a_command_quietly() {
    for args in [
        &["map", "--pos", "0,0,-0.05"][..],
        &["replay", "thesis", "--transient", "1", "--periods", "1"][..],
        &["--help"][..],
    ] {
        let (status, stderr) = with_stdout_closed(args);
        assert!(!stderr.contains("panicked"), "telerun {args:?}: {stderr}");
        assert!(
            status.success() || status.signal() == Some(libc::SIGPIPE),
            "telerun {args:?}: {status:?} {stderr}"
        );
    }
}
