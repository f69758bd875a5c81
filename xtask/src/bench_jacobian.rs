//! `cargo xtask bench jacobian`: the implicit integrators' two Jacobians
//! (`[simulation] jacobian`, `mbd::jacobian`) side by side on the same scenes in one run:
//! the deployment-like scene of `bench deploy` (built here) and, when the pipeline has
//! run, its satellite scenes (`out/pipeline/runs/*/scene.toml`: the 43-mode static-mode
//! orbit run at the finest shift and the 12 m ground test), structured with and without
//! the interface reduction of the modal columns. Machine-independent counts
//! (steps, evaluations, Jacobians, evaluations per Jacobian) beside the wall time.

use crate::bench_flex::{deployment_scene, prepare_deploy_panel, simulate};
use crate::util::AnyResult;
use std::path::{Path, PathBuf};

/// The pipeline's runs the table takes when present.
const PIPELINE_RUNS: [&str; 2] = ["orbit_s30", "ground_12m"];

/// The scene text with `integrator` and `jacobian` set (the scene's own tolerances and
/// step control kept; a fixed-step scene becomes adaptive only if it was).
fn with_settings(text: &str, integrator: &str, jacobian: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("integrator") || line.trim_start().starts_with("jacobian")
        {
            continue;
        }
        out.push_str(line);
        out.push('\n');
        if line.trim() == "[simulation]" {
            out.push_str(&format!(
                "integrator = \"{integrator}\"\njacobian = \"{jacobian}\"\n"
            ));
        }
    }
    out
}

/// The scenes: (name, scene text, the folder its relative paths start from).
fn scenes(out: &Path) -> AnyResult<Vec<(String, String, PathBuf)>> {
    let dir = out.join("jacobian");
    prepare_deploy_panel(&dir)?;
    let mut list = vec![(
        "deploy (4 panels x 6 modes)".to_string(),
        deployment_scene("sdirk2-adaptive", 10.0, 2),
        dir.clone(),
    )];
    let runs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../out/pipeline/runs");
    for run in PIPELINE_RUNS {
        let scene = runs.join(run).join("scene.toml");
        if let Ok(text) = std::fs::read_to_string(&scene) {
            // The run's modal paths are relative to the pipeline's folder.
            list.push((format!("satellite {run}"), text, runs.join("..")));
        } else {
            eprintln!(
                "bench jacobian: {} absent (run `cargo xtask pipeline` first); skipped",
                scene.display()
            );
        }
    }
    Ok(list)
}

pub fn bench_jacobian(out: &Path) -> AnyResult<String> {
    let exe = std::env::current_exe()?;
    let mut table = String::from("| scene | integrator | Jacobian | steps | rejected | evaluations | Jacobians | evaluations per Jacobian | own-term evaluations per Jacobian | wall s | evaluations vs differences | wall vs differences |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (name, text, base) in scenes(out)? {
        for integrator in ["sdirk2", "esdirk4"] {
            let mut reference: Option<(f64, f64)> = None;
            for jacobian in ["differences", "structured-coordinates", "structured"] {
                let tag = format!(
                    "{}-{integrator}-{jacobian}",
                    name.split(' ').nth(1).unwrap_or("deploy")
                );
                let scene = base.join(format!("bench-jacobian-{tag}.toml"));
                std::fs::write(&scene, with_settings(&text, integrator, jacobian))?;
                let run = simulate(&exe, &scene, &out.join("jacobian").join(&tag));
                let _ = std::fs::remove_file(&scene);
                let (v, _, _) = run?;
                let num = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
                let (evals, wall) = (num("evaluations"), num("wall_s"));
                // Differences: one evaluation per position and velocity.
                let per = match jacobian {
                    "differences" => "nq + nv".into(),
                    _ => format!("{}", num("jacobian_colours")),
                };
                let own = num("jacobian_own_evaluations");
                let (re, rw) = *reference.get_or_insert((evals, wall));
                table.push_str(&format!(
                    "| {name} | {integrator} | {jacobian} | {} | {} | {evals} | {} | {} | {own} | {wall:.2} | {:.2} | {:.2} |\n",
                    v["steps"],
                    v["rejected_steps"],
                    v["jacobians"],
                    per,
                    evals / re,
                    wall / rw,
                ));
            }
        }
    }
    Ok(table)
}
