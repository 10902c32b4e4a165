//! The `telerun` command: parses the command line and hands over to a subcommand in `cli/`;
//! an error is printed with its causes and, where the user can act on it, the flag to use.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {e:#}{}", cli::hint(&e));
            ExitCode::FAILURE
        }
    }
}
