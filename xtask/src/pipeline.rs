//! `cargo xtask pipeline`: the main job. Today it runs stage 1 of the paper's procedure
//! that exists so far, the `fem` modal analysis of the default satellite panel, and says
//! so in its report; the modal body file, the multibody runs and the studies join as the
//! crates join the pipeline (issues 5 and 6: flexible bodies in `mbd`, the deployment).

use crate::util::{write_text, AnyResult};
use clap::Args;
use fem::analysis::{modal_analysis, EigenReport};
use fem::eigen::EigenOptions;
use fem::io::vtk;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args, Debug)]
pub struct PipelineArgs {
    /// Output folder.
    #[arg(long, default_value = "out/pipeline")]
    pub out: PathBuf,
    /// Panel mesh: the built-in mesher or the gmsh mesh in fixtures/satellite.
    #[arg(long, value_parser = ["built-in", "gmsh"], default_value = "built-in")]
    pub mesh: String,
    /// Normal modes of the panel.
    #[arg(long, default_value_t = 30)]
    pub modes: usize,
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/satellite")
}

pub fn run(a: PipelineArgs) -> AnyResult<()> {
    let t0 = Instant::now();
    let model_file = fixtures().join(if a.mesh == "gmsh" {
        "panel-gmsh.toml"
    } else {
        "panel.toml"
    });
    let stages = ["panel mesh and sections", "panel modes (fem)", "report"];
    let bar = ProgressBar::new(stages.len() as u64);
    bar.set_style(ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}").unwrap());
    let mut times = Vec::new();

    bar.set_message(stages[0]);
    let t = Instant::now();
    let model = fem::Model::from_file(&model_file)?;
    times.push(t.elapsed().as_secs_f64());
    bar.inc(1);

    bar.set_message(stages[1]);
    let t = Instant::now();
    let opts = EigenOptions {
        modes: a.modes,
        ..Default::default()
    };
    let r = modal_analysis(&model, &opts)?;
    let report = EigenReport::new(
        &r.solution,
        r.system.dofs.free,
        r.assembly_s,
        r.total_s,
        &model.units,
    );
    write_text(
        &a.out.join("panel_modes.json"),
        &serde_json::to_string_pretty(&report)?,
    )?;
    write_text(&a.out.join("panel_modes.csv"), &report.to_csv())?;
    let mut entries = Vec::new();
    for c in 0..r.solution.vectors.ncols().min(10) {
        let col: Vec<f64> = (0..r.solution.vectors.nrows())
            .map(|i| r.solution.vectors[(i, c)])
            .collect();
        let full = r.system.dofs.expand(&col);
        let name = format!("mode_{:03}.vtu", c + 1);
        vtk::write_vtu(
            &a.out.join("vtk").join(&name),
            &model.mesh,
            &[vtk::NodalField {
                name: "mode".into(),
                values: &full,
            }],
        )?;
        entries.push(((c + 1) as f64, name));
    }
    vtk::write_pvd(&a.out.join("vtk/modes.pvd"), &entries)?;
    times.push(t.elapsed().as_secs_f64());
    bar.inc(1);

    bar.set_message(stages[2]);
    let t = Instant::now();
    let mut md = String::new();
    md.push_str("# flexmb pipeline report\n\n");
    md.push_str("**Status:** only stage 1 of the paper's procedure (Fig. 2) runs today: the `fem` modal analysis of the default panel with its hinge nodes held (fixed-interface normal modes). The modal body file (`cargo xtask modes`) and rigid multibody simulation (`cargo xtask simulate`) exist as commands; the rigid and flexible satellite runs, static-mode selection and the convergence test join the pipeline with issues 5 and 6.\n\n");
    md.push_str(&format!(
        "Model: `{}` ({} nodes, {} elements, {} free DOFs, units {}).\n\n",
        model_file.display(),
        model.mesh.nodes.len(),
        model.mesh.elements.len(),
        report.dofs,
        model.units
    ));
    md.push_str("| mode | frequency [Hz] | residual |\n|---:|---:|---:|\n");
    for (i, m) in report.modes.iter().enumerate() {
        md.push_str(&format!(
            "| {} | {:.3} | {:.1e} |\n",
            i + 1,
            m.frequency_hz,
            m.residual
        ));
    }
    md.push_str("\nThe paper reports panel modes at 53.0 Hz and 61.5 Hz; it gives no panel dimensions, hinge positions or boundary conditions for them, so the model's assumptions (fixtures/satellite/README.md) decide the comparison; nothing was tuned to match.\n\n");
    if let Some(s) = &report.sturm {
        md.push_str(&format!(
            "Sturm check: {} eigenvalues below {:.4e}, {} returned ({}).\n\n",
            s.below,
            s.tau,
            s.returned,
            if s.ok { "complete" } else { "MISMATCH" }
        ));
    }
    md.push_str("| stage | time [s] |\n|---|---:|\n");
    times.push(t.elapsed().as_secs_f64());
    for (s, t) in stages.iter().zip(&times) {
        md.push_str(&format!("| {s} | {t:.3} |\n"));
    }
    write_text(&a.out.join("report.md"), &md)?;
    bar.inc(1);
    bar.finish_and_clear();
    for (s, t) in stages.iter().zip(&times) {
        eprintln!("{s:<28} {t:8.3} s");
    }
    eprintln!(
        "first panel modes: {}",
        report
            .modes
            .iter()
            .take(4)
            .map(|m| format!("{:.2} Hz", m.frequency_hz))
            .collect::<Vec<_>>()
            .join(", ")
    );
    eprintln!(
        "wrote {} (total {:.2} s)",
        a.out.join("report.md").display(),
        t0.elapsed().as_secs_f64()
    );
    eprintln!("note: only the fem modal stage exists so far; the satellite multibody stages join with issues 5-6");
    Ok(())
}
