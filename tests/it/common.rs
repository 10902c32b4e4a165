//! What the test modules share: running the `telerun` binary as a user would.

use std::process::{Command, Output};

/// `telerun ARGS` from the repository's root (so that `robots/` and `devices/` are found),
/// waited for.
pub fn telerun(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("telerun starts")
}

/// [`telerun`], asserted to succeed (its stderr in the failure).
pub fn telerun_ok(args: &[&str]) -> Output {
    let out = telerun(args);
    assert!(
        out.status.success(),
        "telerun {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}
