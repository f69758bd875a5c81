//! `flexmb`: the command-line tool (`cargo install --path crates/cli`). `flexmb COMMAND`
//! is `cargo xtask COMMAND` for eigen, static, modes, inspect, simulate and procedure.

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "flexmb",
    about = "flexmb: flexible multibody dynamics by component mode synthesis",
    version
)]
struct Cli {
    #[command(subcommand)]
    command: flexmb_cli::Command,
}

fn main() {
    flexmb_cli::exit_on_error(Cli::parse().command.run());
}
