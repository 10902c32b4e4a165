//! The `telerun` command: parses the command line and hands over to a subcommand in `cli/`;
//! an error is printed with its causes and, where the user can act on it, the flag to use.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    // A closed stdout ends telerun quietly, as it ends any Unix tool (`telerun fit … | head`),
    // instead of a panic in `println!`: Rust starts with SIGPIPE ignored. Sockets are not
    // affected: the standard library (and so tokio) writes them with MSG_NOSIGNAL, so a peer
    // that goes away is still an error to handle, not a signal.
    // SAFETY: signal(2) with SIG_DFL, before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {e:#}{}", cli::hint(&e));
            ExitCode::FAILURE
        }
    }
}
