//! `flexmb static` (= `cargo xtask static`): K u = f with the model's `[[load]]` and
//! `[[pressure]]` tables.

use crate::util::AnyResult;
use clap::Args;
use fem::io::vtk;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct StaticArgs {
    /// Model file (TOML) with [[load]] and/or [[pressure]] tables.
    pub model: PathBuf,
    /// Print one JSON object on stdout and nothing else.
    #[arg(long)]
    pub json: bool,
    /// Write the displacement field as VTK into this folder (static.vtu).
    #[arg(long, value_name = "DIR")]
    pub vtk: Option<PathBuf>,
}

pub fn run(a: StaticArgs) -> AnyResult<()> {
    let model = fem::Model::from_file(&a.model)?;
    if model.nodal_loads.is_empty() && model.pressures.is_empty() {
        return Err(format!(
            "{}: no [[load]] or [[pressure]] table: nothing to solve",
            a.model.display()
        )
        .into());
    }
    let t = std::time::Instant::now();
    let sol = fem::static_solve::solve_static(&model)?;
    let elapsed = t.elapsed().as_secs_f64();
    let mut max = (0.0f64, 0usize);
    for (n, w) in sol.displacements.chunks(6).enumerate() {
        let mag = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        if mag > max.0 {
            max = (mag, n);
        }
    }
    if let Some(dir) = &a.vtk {
        vtk::write_vtu(
            &dir.join("static.vtu"),
            &model.mesh,
            &[vtk::NodalField {
                name: "displacement".into(),
                values: &sol.displacements,
            }],
        )?;
    }
    if a.json {
        let v = serde_json::json!({
            "dofs": sol.free_dofs,
            "max_displacement": max.0,
            "max_displacement_node": max.1,
            "residual": sol.residual,
            "backward_error": sol.backward_error,
            "units": model.units,
            "timing_s": { "total": elapsed },
            "displacements": sol.displacements,
        });
        println!("{}", serde_json::to_string(&v)?);
    } else {
        println!("{} free DOFs; largest displacement {:.6e} at node {} (0-based); residual {:.2e}; {:.3} s", sol.free_dofs, max.0, max.1, sol.residual, elapsed);
    }
    Ok(())
}
