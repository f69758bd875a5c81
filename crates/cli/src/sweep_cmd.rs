//! `flexmb sweep MANIFEST.csv --index N [--cache DIR] [--json]`: one case of a sweep
//! manifest, for a cluster without Python (`sbatch --array=0-K flexmb sweep ...`; N is
//! `$SLURM_ARRAY_TASK_ID` when not given). The case runs through [`crate::sweep`], as
//! the Python package's `flexmb.sweep` runs it: same cache, same row (docs/sweeps.md).

use crate::sweep::{manifest_case, run_case, run_procedure_case, scene_with};
use crate::util::AnyResult;
use clap::Args;
use mbd::scene::Scene;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The manifest: a CSV file, first column `scene` (a scene file, relative to the
    /// manifest) or `procedure` (a procedure file), the others paths into it with a TOML
    /// value per case.
    pub manifest: PathBuf,
    /// The case: its row after the header, from 0 (default: $SLURM_ARRAY_TASK_ID).
    #[arg(long)]
    pub index: Option<usize>,
    /// The cache folder the cases run into (default: `cache` beside the manifest).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Print the case's row as one JSON object on stdout and nothing else.
    #[arg(long)]
    pub json: bool,
}

/// The case index: `--index`, else the Slurm array task's.
fn index(a: &SweepArgs) -> AnyResult<usize> {
    if let Some(i) = a.index {
        return Ok(i);
    }
    let v = std::env::var("SLURM_ARRAY_TASK_ID")
        .map_err(|_| "give --index N, or run it as a Slurm array task (SLURM_ARRAY_TASK_ID)")?;
    v.trim()
        .parse()
        .map_err(|_| format!("SLURM_ARRAY_TASK_ID = \"{v}\" is not a case index").into())
}

pub fn run(a: SweepArgs) -> AnyResult<()> {
    let i = index(&a)?;
    let case = manifest_case(&a.manifest, i)?;
    let cache = a.cache.clone().unwrap_or_else(|| {
        a.manifest
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .join("cache")
    });
    let mut params = serde_json::Map::new();
    let first = if case.procedure { "procedure" } else { "scene" };
    params.insert(first.into(), case.scene.display().to_string().into());
    for (k, v) in case.labels.iter().chain(&case.params) {
        params.insert(k.clone(), serde_json::to_value(v)?);
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed));
    }
    let at = |e: &dyn std::fmt::Display| format!("{} case {i}: {e}", a.manifest.display());
    let row = if case.procedure {
        run_procedure_case(&case.scene, &case.params, &params, &cache, stop).map_err(|e| at(&e))?
    } else {
        let base = Scene::from_file(&case.scene)?;
        let scene = scene_with(&base, &case.params).map_err(|e| at(&e))?;
        run_case(&scene, &params, &cache, stop).map_err(|e| at(&e))?
    };
    if a.json {
        println!("{row}");
    } else {
        eprintln!(
            "case {i} ({}): {} in {}",
            row["key"].as_str().unwrap_or(""),
            if row["reused"] == true {
                "reused"
            } else {
                "ran"
            },
            row["dir"].as_str().unwrap_or("")
        );
    }
    Ok(())
}
