//! What the test modules share: running the `telerun` binary as a user would, and measuring
//! ringing.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Output, Stdio};

/// `telerun ARGS` from the repository's root (so that `robots/` and `devices/` are found),
/// waited for.
pub fn telerun(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("telerun starts")
}

/// `telerun ARGS` started, returned once its loop runs (its stderr's readiness line).
pub fn telerun_running(args: &[&str]) -> Child {
    let mut child = Command::new(env!("CARGO_BIN_EXE_telerun"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("telerun starts");
    let mut stderr = BufReader::new(child.stderr.take().expect("piped")).lines();
    loop {
        match stderr.next() {
            Some(Ok(line)) if line.starts_with("telerun: loop running") => return child,
            Some(Ok(_)) => {}
            other => panic!(
                "telerun {}: its loop did not start: {other:?}",
                args.join(" ")
            ),
        }
    }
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

/// The RMS of `tau`'s content above 10 Hz, N m: the signal less its 50 ms centred moving
/// average.
pub fn ringing_rms(tau: &[f64]) -> f64 {
    let half = 25;
    let n = tau.len() - 2 * half;
    let sum: f64 = (half..tau.len() - half)
        .map(|k| {
            let mean = tau[k - half..=k + half].iter().sum::<f64>() / (2 * half + 1) as f64;
            (tau[k] - mean).powi(2)
        })
        .sum();
    (sum / n as f64).sqrt()
}
