//! `cargo xtask`: the flexmb command line. Every command writes its outputs atomically;
//! with `--json` stdout carries one JSON object and nothing else (logs go to stderr).
//! The user commands (eigen, modes, inspect, simulate, static, procedure) are
//! `flexmb_cli`'s, the same code as the `flexmb` binary's (`crates/cli`); the satellite
//! pipeline and the developer tasks (study, bench, fuzz-scenes) are here.

use xtask::{bench, fuzz_scenes, pipeline, study};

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
    // eigen, modes, inspect, simulate, static, procedure: the `flexmb` tool's commands.
    #[command(flatten)]
    User(flexmb_cli::Command),
    /// The main job: mesh -> modes -> (simulation, as the crates grow) -> report.
    Pipeline(pipeline::PipelineArgs),
    /// Studies of what accuracy costs in time: tables and PNG plots.
    Study(study::StudyArgs),
    /// Benchmarks with tables (eigen: flexmb vs scipy/ARPACK on the same matrices).
    Bench(bench::BenchArgs),
    /// Random scenes of every kind against the invariants (docs/scene-fuzzing.md).
    FuzzScenes(fuzz_scenes::FuzzScenesArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::User(c) => c.run(),
        Command::Pipeline(a) => pipeline::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Study(a) => study::run(a),
        Command::FuzzScenes(a) => fuzz_scenes::run(a),
    };
    flexmb_cli::exit_on_error(result);
}
