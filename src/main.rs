//! The `telerun` command: parses the command line and hands over to a subcommand in `cli/`.

mod cli;

fn main() -> anyhow::Result<()> {
    cli::run()
}
