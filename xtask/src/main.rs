//! `cargo xtask`: the flexmb command line. Every command writes its outputs atomically;
//! with `--json` stdout carries one JSON object and nothing else (logs go to stderr).

mod analytic;
mod bench;
mod bench_flex;
mod bench_kernels;
mod eigen_cmd;
mod modes_cmd;
mod pipeline;
mod plot;
mod procedure_cmd;
mod satellite;
mod simulate_cmd;
mod static_cmd;
mod study;
mod util;
mod vtk_series;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "xtask",
    about = "flexmb: flexible multibody dynamics by component mode synthesis",
    version
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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
    /// The main job: mesh -> modes -> (simulation, as the crates grow) -> report.
    Pipeline(pipeline::PipelineArgs),
    /// The paper's Fig. 2 procedure on the structure of a procedure file (docs/procedure-file.md).
    Procedure(procedure_cmd::ProcedureArgs),
    /// Studies of what accuracy costs in time: tables and PNG plots.
    Study(study::StudyArgs),
    /// Benchmarks with tables (eigen: flexmb vs scipy/ARPACK on the same matrices).
    Bench(bench::BenchArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eigen(a) => eigen_cmd::run(a),
        Command::Modes(a) => modes_cmd::run_modes(a),
        Command::Inspect(a) => modes_cmd::run_inspect(a),
        Command::Static(a) => static_cmd::run(a),
        Command::Simulate(a) => simulate_cmd::run_simulate(a),
        Command::Pipeline(a) => pipeline::run(a),
        Command::Procedure(a) => procedure_cmd::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Study(a) => study::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
