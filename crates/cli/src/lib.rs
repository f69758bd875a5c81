//! The flexmb command line: the user commands of the `flexmb` binary
//! (`cargo install --path crates/cli`), which `cargo xtask` runs too, with the same
//! arguments and outputs. Every command writes its outputs atomically; with `--json`
//! stdout carries one JSON object and nothing else (logs go to stderr).
//!
//! The developer tasks (`pipeline`, `study`, `bench`, `fuzz-scenes`) stay in `xtask`,
//! which uses this crate's helpers ([`util`], [`vtk_series`], the procedure report's
//! shared parts in [`procedure_cmd`]).

pub mod eigen_cmd;
pub mod linearize_cmd;
pub mod modes_cmd;
pub mod procedure_cmd;
pub mod simulate_cmd;
pub mod static_cmd;
pub mod sweep;
pub mod sweep_cmd;
pub mod util;
pub mod vtk_series;

use util::AnyResult;

/// The user commands, as `flexmb` and `cargo xtask` parse them.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Lowest modes of a shell model (MODEL.toml) or of external K and M matrices.
    Eigen(eigen_cmd::EigenArgs),
    /// Reduce a body (BODY.toml) to a modal body file: normal + static modes, invariants.
    Modes(modes_cmd::ModesArgs),
    /// Print the summary of a modal body file.
    Inspect(modes_cmd::InspectArgs),
    /// Simulate a multibody scene: results.csv and summary.json.
    Simulate(simulate_cmd::SimulateArgs),
    /// Linear static solve K u = f of a model's loads.
    Static(static_cmd::StaticArgs),
    /// The paper's Fig. 2 procedure on the structure of a procedure file (docs/procedure-file.md).
    Procedure(procedure_cmd::ProcedureArgs),
    /// Small-motion modes of a scene about its state at rest at a time (docs/linearize.md).
    Linearize(linearize_cmd::LinearizeArgs),
    /// One case of a sweep manifest (a Slurm array task), into the sweep's cache.
    Sweep(sweep_cmd::SweepArgs),
}

impl Command {
    /// Runs the command.
    pub fn run(self) -> AnyResult<()> {
        match self {
            Command::Eigen(a) => eigen_cmd::run(a),
            Command::Modes(a) => modes_cmd::run_modes(a),
            Command::Inspect(a) => modes_cmd::run_inspect(a),
            Command::Static(a) => static_cmd::run(a),
            Command::Simulate(a) => simulate_cmd::run_simulate(a),
            Command::Procedure(a) => procedure_cmd::run(a),
            Command::Sweep(a) => sweep_cmd::run(a),
            Command::Linearize(a) => linearize_cmd::run(a),
        }
    }
}

/// Ends the process the way every flexmb command does: on an error, `error: ...` on
/// stderr and exit status 1.
pub fn exit_on_error(result: AnyResult<()>) {
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
