//! `flexmb linearize SCENE.toml --at T [--json] [--out DIR]` (= `cargo xtask linearize`):
//! the small-motion modes of the scene's system about its state at time T, at rest (a
//! static equilibrium), in independent coordinates (mbd::linearize; docs/linearize.md).

use crate::util::{write_text, AnyResult};
use clap::Args;
use mbd::linearize::{linearize_scene, Linearization};
use mbd::scene::Scene;
use serde_json::json;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct LinearizeArgs {
    /// Scene file (TOML).
    pub scene: PathBuf,
    /// The time of the state to linearise about (the scene simulated to it; 0: the
    /// initial state).
    #[arg(long, default_value_t = 0.0)]
    pub at: f64,
    /// Print the result as one JSON object on stdout and nothing else.
    #[arg(long)]
    pub json: bool,
    /// Write `A.mtx` (Matrix Market, the state matrix of `[z; z_dot]`), `B.mtx`, `C.mtx`,
    /// `D.mtx` (the named inputs and outputs), `N.mtx` (the independent coordinates'
    /// basis) and `modes.json` into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// The JSON object of `--json` and `modes.json`.
pub fn to_json(lin: &Linearization) -> serde_json::Value {
    json!({
        "t": lin.t,
        "dofs": lin.dofs,
        "coordinates": lin.coordinates,
        "rigid_modes": lin.rigid_modes,
        "residual_acceleration": lin.residual_acceleration,
        "unsteadiness": lin.unsteadiness,
        "constraint_rate": lin.constraint_rate,
        "inputs": lin.inputs,
        "outputs": lin.outputs,
        "modes": lin.modes,
    })
}

/// A dense matrix as Matrix Market text (`array real general`, column by column).
fn mtx(a: &faer::Mat<f64>, note: &str) -> String {
    let mut s = format!(
        "%%MatrixMarket matrix array real general\n% {note}\n{} {}\n",
        a.nrows(),
        a.ncols()
    );
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            s += &format!("{:.17e}\n", a[(i, j)]);
        }
    }
    s
}

pub fn run(a: LinearizeArgs) -> AnyResult<()> {
    if !(a.at >= 0.0) {
        return Err(format!("--at {}: expected a time >= 0", a.at).into());
    }
    let scene = Scene::from_file(&a.scene)?;
    let lin = linearize_scene(&scene, &a.scene.display().to_string(), a.at)?;
    let v = to_json(&lin);
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)?;
        let src = a.scene.display();
        write_text(
            &dir.join("A.mtx"),
            &mtx(
                &lin.a,
                &format!(
                    "flexmb linearize {src} --at {}: [z; z_dot]' = A [z; z_dot]",
                    a.at
                ),
            ),
        )?;
        write_text(
            &dir.join("N.mtx"),
            &mtx(
                &lin.null_space,
                &format!("flexmb linearize {src}: generalised velocities = N z_dot"),
            ),
        )?;
        for (file, m, what) in [
            (
                "B.mtx",
                &lin.b,
                "[z; z_dot]' = A [z; z_dot] + B u, u = the inputs of modes.json",
            ),
            (
                "C.mtx",
                &lin.c,
                "y = C [z; z_dot] + D u, y = the outputs of modes.json",
            ),
            (
                "D.mtx",
                &lin.d,
                "y = C [z; z_dot] + D u (zero: the outputs are positions and velocities)",
            ),
        ] {
            write_text(
                &dir.join(file),
                &mtx(m, &format!("flexmb linearize {src} --at {}: {what}", a.at)),
            )?;
        }
        write_text(&dir.join("modes.json"), &serde_json::to_string_pretty(&v)?)?;
    }
    if a.json {
        println!("{v}");
        return Ok(());
    }
    println!(
        "{} generalised coordinates, {} independent; {} rigid-body modes; residual acceleration {:.2e}",
        lin.dofs, lin.coordinates, lin.rigid_modes, lin.residual_acceleration
    );
    println!(
        "{:>5} {:>16} {:>16} {:>12}",
        "mode", "frequency [Hz]", "damped [Hz]", "damping"
    );
    for (i, m) in lin.modes.iter().enumerate() {
        println!(
            "{:>5} {:>16.6} {:>16.6} {:>12.6}",
            i + 1,
            m.frequency_hz,
            m.damped_frequency_hz,
            m.damping_ratio
        );
    }
    if lin.unsteadiness > 1e-6 * lin.residual_acceleration.max(1.0) {
        eprintln!("warning: the state at t = {} is neither an equilibrium nor a steady motion (body-axes velocities changing at up to {:.3e}): the modes are those of the linearisation about a passing state", a.at, lin.unsteadiness);
    }
    if lin.constraint_rate > 1e-6 {
        eprintln!("warning: at t = {} the velocities break the constraints (|Phi_dot| up to {:.3e}): initial velocities that do not match the joints and drivers (a driven body's angular_velocity), still settling", a.at, lin.constraint_rate);
    }
    Ok(())
}
