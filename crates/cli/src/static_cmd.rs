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
    /// Write the displacement field as VTK into this folder (static.vtu), with the
    /// elements' peak von Mises and transverse shear stresses as cell data.
    #[arg(long, value_name = "DIR")]
    pub vtk: Option<PathBuf>,
    /// Write every element's stresses (Gauss points and centroid, each layer's bottom and
    /// top) as CSV (docs/stress-output.md).
    #[arg(long, value_name = "FILE")]
    pub stress: Option<PathBuf>,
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
    let st = fem::stress::stresses(&model, &sol.displacements);
    let peaks = fem::stress::peaks(&st);
    if let Some(path) = &a.stress {
        let mut csv = Vec::new();
        fem::stress::write_csv(&st, &mut csv)?;
        fem::io::write_atomic(path, &csv)?;
    }
    if let Some(dir) = &a.vtk {
        let per_element = |f: &dyn Fn(&fem::stress::PointStress) -> f64| -> Vec<f64> {
            st.iter()
                .map(|p| p.iter().map(f).fold(0.0, f64::max))
                .collect()
        };
        let vm = per_element(&|p| p.peak_von_mises());
        let shear = per_element(&|p| p.shear_magnitude());
        vtk::write_vtu_with_cells(
            &dir.join("static.vtu"),
            &model.mesh,
            &[vtk::NodalField {
                name: "displacement".into(),
                values: &sol.displacements,
            }],
            &[
                vtk::CellField {
                    name: "von_mises_peak".into(),
                    values: &vm,
                },
                vtk::CellField {
                    name: "transverse_shear_peak".into(),
                    values: &shear,
                },
            ],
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
            "stress": peaks,
            "displacements": sol.displacements,
        });
        println!("{}", serde_json::to_string(&v)?);
    } else {
        println!("{} free DOFs; largest displacement {:.6e} at node {} (0-based); residual {:.2e}; {:.3} s", sol.free_dofs, max.0, max.1, sol.residual, elapsed);
        println!(
            "peak von Mises {:.6e} (element {}, layer {}); peak transverse shear {:.6e} (element {})",
            peaks.von_mises.value,
            peaks.von_mises.element,
            peaks.von_mises.layer,
            peaks.transverse_shear.value,
            peaks.transverse_shear.element
        );
    }
    Ok(())
}
